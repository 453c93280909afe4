"""``evaluation.sample_temperature``: the sampled policy draws from softmax(logits / temperature)."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest
import torch

from eval_helpers import tiny_module
from gmn.edge_sim import edge_sim
from gmn.eval.config import EvalConfig
from gmn.eval.evaluate import fixed_episodes
from gmn.eval.run_results import run_markdown, sampling_note
from gmn.eval.runner import run_episodes


def _key(res):
    return [(r["episode_index"], r["steps"], r["success"], r["state"]) for r in res]


def test_the_temperature_moves_only_the_sampled_choice(eval_data, tmp_path):
    policy = tiny_module(eval_data, tmp_path).policy
    episodes = fixed_episodes(str(eval_data), "test", 4, 0, "ai2thor")
    make_env = lambda: gym.make("gmn/ObjectNav-v0", disable_env_checker=True, data_dir=str(eval_data), split="test")  # noqa: E731
    play = lambda **kw: run_episodes(make_env, episodes, policy, num_envs=2, seed=1, **kw)  # noqa: E731

    base, greedy = play(), play(greedy=True)
    assert _key(base) != _key(greedy)  # an untrained policy: sampling and argmax walk apart
    assert _key(play(sample_temperature=1.0)) == _key(base)  # 1: the very same draws
    assert _key(play(sample_temperature=1e-6)) == _key(greedy)  # towards 0 the draw is the argmax
    assert _key(play(sample_temperature=0.5)) not in (_key(base), _key(greedy))  # in between: its own draws
    assert _key(play(greedy=True, sample_temperature=1e-6)) == _key(greedy)  # greedy ignores it


@pytest.mark.parametrize("bad", [0.0, -0.4, float("nan"), float("inf"), "0.4", True])
def test_a_bad_temperature_is_refused_naming_the_field(bad):
    with pytest.raises(ValueError, match="evaluation.sample_temperature"):
        EvalConfig(sample_temperature=bad)


def test_the_results_say_which_temperature_the_sampled_row_played(two_runs):
    res = json.loads((two_runs["full"] / "test_results.json").read_text())
    assert res["sample_temperature"] == 1.0 and "temperature" not in run_markdown(res)
    res["sample_temperature"] = 0.4
    assert "(sampled actions, temperature 0.4)" in run_markdown(res)
    res["sample_done_offset"] = -2.0
    assert "(sampled actions, Done logit -2.0, temperature 0.4)" in run_markdown(res)
    assert sampling_note() == sampling_note(0.0, 1.0) == ""  # results written before the option: no note


@pytest.mark.parametrize("kw, match", [({"sample_temperature": 0.4}, "needs sample=True"),
                                       ({"sample": True, "sample_temperature": 0.0}, "finite number > 0")])
def test_edge_sim_refuses_a_temperature_it_would_not_apply(kw, match, tmp_path):
    with pytest.raises(ValueError, match=match):  # before the model folder is even opened
        edge_sim(str(tmp_path / "no_model"), str(tmp_path), **kw)
