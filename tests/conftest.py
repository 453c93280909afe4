"""Fixtures shared by every test folder."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def tiny_bench(tmp_path_factory) -> Path:
    """One small generated kitchen (~200 states, with images) from the built-in benchmark, made
    once per test session and shared by the training, evaluation and trajectory tests."""
    from gmn.envs.synth.generate import synth

    root = tmp_path_factory.mktemp("tiny_bench")
    synth(out=str(root), scenes_per_type=1, seed=0, room_types=["kitchen"], room_size=(2.5, 3.0), images=True,
          progress=False)
    return root
