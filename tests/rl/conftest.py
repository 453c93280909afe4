"""Fixtures of the RL tests."""

from __future__ import annotations

import pytest

from gmn.rl.rollout import RolloutCollector
from gmn.rl.vec_env import make_vector_env


@pytest.fixture
def expert_rollout(tiny_bench):
    """A function: policy -> (storage, next_value, next_done, episodes) of one rollout of 2 envs ×
    ``steps`` on the tiny benchmark's train split, the shortest-path expert driving (β = 1)."""
    def collect(policy, steps: int = 12):
        envs = make_vector_env({"data_dir": str(tiny_bench), "split": "train", "max_steps": 12}, 2, seed=0)
        try:
            return RolloutCollector(envs, policy, steps, "cpu", seed=0).collect(expert_mix=1.0)
        finally:
            envs.close()
    return collect
