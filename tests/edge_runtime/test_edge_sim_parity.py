"""Sim-in-the-loop: the edge runtime's loop + ONNX policy take the PyTorch policy's greedy actions
step for step on the benchmark, and report SR/SPL like `gmn test`."""

from __future__ import annotations

import gymnasium as gym
import pytest
import torch

from gmn.edge_sim import edge_sim
from gmn.eval.runner import obs_to_tensors
from gmn.models.checkpoint import load_policy_from_checkpoint


def pytorch_greedy_actions(policy, data_dir, episode, max_steps, seed):
    import gmn  # noqa: F401

    env = gym.make("gmn/ObjectNav-v0", disable_env_checker=True, data_dir=str(data_dir), split="test",
                   max_steps=max_steps)
    obs, info = env.reset(seed=seed, options={"episode": episode})
    state = policy.initial_state(1)
    actions = []
    with torch.no_grad():
        while True:
            batch = {k: v.unsqueeze(0) for k, v in obs_to_tensors(obs).items()}
            logits, _, state = policy.step(batch, state)
            a = int(logits.argmax(-1))
            actions.append(a)
            state = state.with_action(torch.tensor([a]))
            obs, _, terminated, truncated, info = env.step(a)
            if terminated or truncated:
                break
    env.close()
    return actions, info


@pytest.mark.parametrize("mode", ["stream", pytest.param("window", marks=pytest.mark.slow)])
def test_edge_sim_actions_equal_pytorch_greedy(tmp_path, mode, policy_dirs, edge_checkpoints, scene_root, capsys):
    out = tmp_path / "edge_sim.json"
    summary = edge_sim(model=str(policy_dirs[mode]), data_dir=str(scene_root), split="test",
                       episodes_per_room_type=2, max_steps=12, out=str(out))
    assert "SR" in capsys.readouterr().out and out.is_file()
    policy, _ = load_policy_from_checkpoint(edge_checkpoints[mode])
    episodes = summary["episodes"]
    assert len(episodes) == 4
    from gmn.eval.evaluate import fixed_episodes

    listed = fixed_episodes(str(scene_root), "test", 2, 0, "ai2thor")
    all_actions = set()
    for i, ep in enumerate(episodes):
        expected, info = pytorch_greedy_actions(policy, scene_root, listed[i], 12, seed=i)
        assert ep["actions"] == expected, f"episode {i}"
        assert ep["path_length"] == info["path_length"] and ep["success"] == info["success"]
        all_actions.update(expected)
    assert len(all_actions) > 1  # the comparison is not over a constant action
    overall = summary["overall"]["ALL"]
    assert overall["n"] == 4 and overall["SR"] is not None and 0 <= overall["SPL"] <= 100


def test_edge_sim_sampled_actions_are_seeded(policy_dirs, scene_root):
    kw = dict(model=str(policy_dirs["stream"]), data_dir=str(scene_root), split="test", episodes_per_room_type=2, max_steps=12)
    greedy = [e["actions"] for e in edge_sim(**kw)["episodes"]]
    first = [e["actions"] for e in edge_sim(**kw, sample=True, seed=5)["episodes"]]
    again = [e["actions"] for e in edge_sim(**kw, sample=True, seed=5)["episodes"]]
    other = [e["actions"] for e in edge_sim(**kw, sample=True, seed=6)["episodes"]]
    assert first == again and first != other and first != greedy
