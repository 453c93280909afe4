"""The baseline agents on real fixed episodes: the oracle is exact (SR = SPL = 100), the rule agent
is deterministic and better than random, the random agent is the runner's former policy=None path."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import gmn  # noqa: F401  (registers gmn/ObjectNav-v0)
from gmn.eval.baselines import OracleAgent, RandomAgent, RuleAgent
from gmn.eval.evaluate import fixed_episodes
from gmn.eval.metrics import BUCKETS, summarize
from gmn.eval.runner import run_episodes


def _make_env(data_dir, split="test"):
    return lambda: gym.make("gmn/ObjectNav-v0", disable_env_checker=True, data_dir=str(data_dir), split=split)


def _episodes(data_dir, n=12):
    return fixed_episodes(str(data_dir), "test", n, 0, "ai2thor")


def test_oracle_is_exact_on_the_fixed_test_episodes(eval_data):
    episodes = _episodes(eval_data)
    res = run_episodes(_make_env(eval_data), episodes, OracleAgent(), num_envs=3)
    assert len(res) == len(episodes)
    for r, ep in zip(res, episodes):
        # d moves then Done: P = d + 1 = L, the field's convention (SAVN compute_spl)
        assert r["success"] and r["path_length"] == r["shortest_path_length"] == ep["shortest_path_length"]
    overall = summarize(res)["overall"]
    for b in BUCKETS:
        if overall[b]["n"]:
            assert overall[b]["SR"] == 100.0 and overall[b]["SPL"] == 100.0, b


def test_rule_agent_is_deterministic_and_beats_random(eval_data):
    episodes = _episodes(eval_data)
    key = lambda res: [(r["episode_index"], r["path_length"], r["success"], r["state"]) for r in res]  # noqa: E731
    a = run_episodes(_make_env(eval_data), episodes, RuleAgent(), num_envs=1, seed=3)
    b = run_episodes(_make_env(eval_data), episodes, RuleAgent(), num_envs=4, seed=3)
    assert key(a) == key(b)  # same seed: same episodes, whatever the number of env copies

    rule = [summarize(run_episodes(_make_env(eval_data), episodes, RuleAgent(), num_envs=4, seed=s))["overall"]["ALL"]
            for s in range(2)]
    rand = [summarize(run_episodes(_make_env(eval_data), episodes, None, num_envs=4, seed=s))["overall"]["ALL"]
            for s in range(2)]
    assert np.mean([r["SR"] for r in rule]) > np.mean([r["SR"] for r in rand]) + 20
    assert np.mean([r["SPL"] for r in rule]) > np.mean([r["SPL"] for r in rand])


def test_rule_agent_reads_only_the_observation():
    """The rule's steps on hand-made observations: search turn, centre, walk, Done (large or blocked)."""
    n = 22

    def obs(box=None, view=0.0):
        o = {"resnet": np.full((512, 7, 7), view, np.float32), "det_features": np.zeros((n, 256), np.float32),
             "det_boxes": np.zeros((n, 4), np.float32), "det_scores": np.zeros(n, np.float32), "target": np.int64(3)}
        if box is not None:
            o["det_boxes"][3], o["det_scores"][3] = box, 0.9
        return o

    agent = RuleAgent()
    agent.reset(obs(), None, seed=0)
    assert agent.act(obs(), None) == 2  # nothing detected: the search circle turns right
    assert agent.act(obs((0.0, 0.4, 0.1, 0.5), view=1), None) == 1  # target far left: RotateLeft
    assert agent.act(obs((0.85, 0.4, 0.95, 0.5), view=2), None) == 2  # far right: RotateRight
    assert agent.act(obs((0.45, 0.4, 0.55, 0.5), view=3), None) == 0  # centred and small: MoveAhead
    assert agent.act(obs((0.45, 0.4, 0.55, 0.5), view=3), None) == 5  # the move was blocked: Done
    agent.reset(obs(), None, seed=0)
    assert agent.act(obs((0.3, 0.3, 0.7, 0.7)), None) == 5  # a large box: Done


def test_random_agent_is_the_former_policy_none_path(eval_data):
    episodes = _episodes(eval_data, 4)
    key = lambda res: [(r["path_length"], r["success"], r["state"]) for r in res]  # noqa: E731
    assert key(run_episodes(_make_env(eval_data), episodes, None, seed=1)) == \
        key(run_episodes(_make_env(eval_data), episodes, RandomAgent(), seed=1))
    # The draws are those of the former runner: multinomial over softmax(zeros) from the per-episode generator.
    agent = RandomAgent()
    agent.reset({}, {}, seed=7)
    g = torch.Generator().manual_seed(7)
    expected = [int(torch.multinomial(torch.softmax(torch.zeros(6), -1), 1, generator=g)) for _ in range(20)]
    assert [agent.act({}, {}) for _ in range(20)] == expected


@pytest.mark.parametrize("name", ["ours", "ours_greedy", "random", "rule", "oracle"])
def test_run_test_writes_every_row(two_runs, name):
    import json

    res = json.loads((two_runs["full"] / "test_results.json").read_text())
    assert res["greedy"] is False  # configs/debug.yaml samples: the greedy row is there too
    ov = res[name]["overall"]["ALL"]
    assert ov["n"] == res["episodes"] > 0 and len(res[name]["runs"]) == res["runs"]
    if name == "oracle":
        assert ov["SR"] == {"mean": 100.0, "std": 0.0} and ov["SPL"] == {"mean": 100.0, "std": 0.0}
    if name in ("ours_greedy", "oracle"):
        assert res[name]["runs"][0] == res[name]["runs"][-1]  # deterministic: run once


def test_a_cached_episode_list_of_another_split_is_sampled_again(eval_data, tmp_path):
    """The fixed-episode cache is derived data: one naming scenes no longer in the split (the data
    was regenerated with another split) is replaced, not replayed on scenes the env does not have."""
    import json
    import shutil

    data = tmp_path / "data"
    shutil.copytree(eval_data, data, ignore=shutil.ignore_patterns("episodes_*.json"))
    episodes = fixed_episodes(str(data), "test", 3, 0, "ai2thor")
    path = data / "episodes_test_3per_room_seed0.json"
    doc = json.loads(path.read_text())
    for e in doc["episodes"]:
        e["scene"] = "FloorPlan999"
    path.write_text(json.dumps(doc))
    again = fixed_episodes(str(data), "test", 3, 0, "ai2thor")
    assert again == episodes
    assert json.loads(path.read_text())["episodes"] == episodes
