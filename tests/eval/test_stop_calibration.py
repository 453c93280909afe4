"""``evaluation.sample_done_offset``: a test-time shift of the sampled policy's Done logit."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest
import torch

from eval_helpers import tiny_module
from gmn.eval.config import EvalConfig
from gmn.eval.evaluate import fixed_episodes
from gmn.eval.run_results import run_markdown
from gmn.eval.runner import run_episodes
from gmn.observation import DONE


def _key(res):
    return [(r["episode_index"], r["steps"], r["success"], r["state"]) for r in res]


def test_the_offset_moves_only_the_sampled_done(eval_data, tmp_path):
    policy = tiny_module(eval_data, tmp_path).policy
    with torch.no_grad():
        policy.actor.bias[DONE] += 3.0  # an untrained policy that stops often
    episodes = fixed_episodes(str(eval_data), "test", 4, 0, "ai2thor")
    make_env = lambda: gym.make("gmn/ObjectNav-v0", disable_env_checker=True, data_dir=str(eval_data), split="test")  # noqa: E731
    play = lambda **kw: run_episodes(make_env, episodes, policy, num_envs=2, seed=1, **kw)  # noqa: E731

    base = play()
    assert any(r["steps"] < r["max_steps"] for r in base)  # some episodes end in a Done
    assert _key(play(sample_done_offset=0.0)) == _key(base)  # 0: the very same draws
    never = play(sample_done_offset=-1e4)  # Done practically never drawn: every episode runs to its limit
    assert all(r["steps"] == r["max_steps"] and not r["success"] for r in never)
    assert _key(play(greedy=True, sample_done_offset=-1e4)) == _key(play(greedy=True))  # greedy ignores it


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "-2", True])
def test_a_bad_offset_is_refused_naming_the_field(bad):
    with pytest.raises(ValueError, match="evaluation.sample_done_offset"):
        EvalConfig(sample_done_offset=bad)


def test_the_results_say_which_offset_the_sampled_row_played(two_runs):
    res = json.loads((two_runs["full"] / "test_results.json").read_text())
    assert res["sample_done_offset"] == 0.0 and "Done logit" not in run_markdown(res)
    res["sample_done_offset"] = -2.0
    assert "(sampled actions, Done logit -2.0)" in run_markdown(res)
