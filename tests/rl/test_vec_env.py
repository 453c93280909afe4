"""Vector envs for rollouts: SAME_STEP autoreset, finished-episode infos, spawned async workers."""

from __future__ import annotations

import numpy as np
import pytest

from gmn.rl.vec_env import finished_episodes, make_vector_env


@pytest.mark.parametrize("vectorization", ["sync", "async"])
def test_episode_end_returns_next_episode_and_final_info(tiny_bench, vectorization):
    envs = make_vector_env({"data_dir": str(tiny_bench), "split": "train", "max_steps": 3}, 2, 0, vectorization)
    try:
        ended = []
        for t in range(3):  # RotateLeft never succeeds: both episodes are truncated at step 3
            obs, reward, terminated, truncated, infos = envs.step(np.array([1, 1]))
            ended.extend(finished_episodes(infos))
        assert truncated.all() and not terminated.any()
        assert sorted(e["env_index"] for e in ended) == [0, 1]
        for e in ended:
            assert e["path_length"] == 3 and e["success"] is False and e["scene"] == "FloorPlan1"
        assert obs["resnet"].shape == (2, 512, 7, 7)  # SAME_STEP: already the next episode's first frame
        _, _, _, _, infos = envs.step(np.array([1, 1]))
        assert finished_episodes(infos) == []
    finally:
        envs.close()


def test_unknown_vectorization_is_an_error(tiny_bench):
    with pytest.raises(ValueError, match="vectorization"):
        make_vector_env({"data_dir": str(tiny_bench)}, 1, 0, "threads")
