"""DAgger: the shortest-path expert's labels, the β schedule, expert-mixed rollouts, the loss."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gmn.envs.episodes import candidate_starts, candidate_targets
from gmn.envs.objectnav import ObjectNavEnv
from gmn.models.build import build_policy
from gmn.observation import DONE
from gmn.rl import update as upd
from gmn.rl.config import AlgoConfig
from gmn.rl.losses import dagger_loss
from gmn.rl.rollout import RolloutCollector
from gmn.rl.vec_env import make_vector_env

def test_expert_actions_follow_a_shortest_path_then_done(tiny_bench):
    env = ObjectNavEnv(str(tiny_bench), split="train")
    scene = env.scenes[env.scene_names[0]]
    for target in candidate_targets(scene)[:3]:
        d = scene.distances(target)
        expert = scene.expert_actions(target)
        table = scene.transition_table
        assert np.all(expert[d == 0] == DONE)
        moving = d > 0
        # Every expert move from a reachable non-goal state gets one action closer.
        assert np.all(d[table[np.flatnonzero(moving), expert[moving]]] == d[moving] - 1)
        start = int(candidate_starts(scene, target)[0])
        obs, info = env.reset(options={"episode": {"scene": scene.name, "target": target, "start": scene.states[start]}})
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(info["expert_action"])
            done = term or trunc
        assert info["success"] and info["steps"] == int(d[start]) + 1  # d moves, then Done


def test_expert_mix_schedule():
    algo = AlgoConfig(algorithm="dagger", imitation_coef=1.0, expert_mix_start=1.0, expert_mix_end=0.2, expert_mix_steps=100)
    assert algo.expert_mix(0) == 1.0 and algo.expert_mix(50) == pytest.approx(0.6) and algo.expert_mix(10**6) == pytest.approx(0.2)
    assert AlgoConfig().expert_mix(0) == 0.0  # a2c: never mixed
    with pytest.raises(ValueError, match="imitation_coef"):
        AlgoConfig(algorithm="dagger")
    with pytest.raises(ValueError, match="expert_mix_end"):
        AlgoConfig(algorithm="dagger", imitation_coef=1.0, expert_mix_end=1.5)


def test_rollout_with_full_expert_mix_takes_the_expert_actions(tiny_bench, tiny_config):
    policy = build_policy(tiny_config).eval()
    envs = make_vector_env({"data_dir": str(tiny_bench), "split": "train", "max_steps": 12}, 2, seed=0)
    try:
        col = RolloutCollector(envs, policy, 10, "cpu", seed=0)
        st, _, _, episodes = col.collect(expert_mix=1.0)
        assert torch.equal(st.actions, st.expert)
        assert episodes and all(e["success"] for e in episodes)  # the expert always succeeds
        st, _, _, _ = col.collect(expert_mix=0.0)  # the policy's own samples; labels still stored
        assert (st.expert >= 0).all() and (st.expert < 6).all()
    finally:
        envs.close()


def test_dagger_update_fits_the_expert(expert_rollout, tiny_config):
    """DAgger updates on one fixed rollout lower the CE and raise the greedy agreement with the expert."""
    torch.manual_seed(0)
    policy = build_policy(tiny_config).eval()
    st, next_value, next_done, _ = expert_rollout(policy)
    algo = AlgoConfig(algorithm="dagger", imitation_coef=1.0, num_envs=2, rollout_steps=12)
    _, ret = upd.advantages(st, next_value, next_done, algo)
    opt = torch.optim.Adam(policy.parameters(), lr=1e-2)
    first, first_agreement = upd.dagger_step(policy, st, ret, algo)
    for _ in range(60):
        terms, agreement = upd.dagger_step(policy, st, ret, algo)
        opt.zero_grad()
        terms.loss.backward()
        opt.step()
    # Not to zero: where the target is out of view the expert's turn direction is not in the frame.
    assert terms.policy < 0.8 * first.policy and agreement > first_agreement + 0.15


def test_dagger_loss_is_the_expert_cross_entropy():
    logits = torch.randn(3, 2, 6)
    expert = torch.randint(0, 6, (3, 2))
    values, returns = torch.zeros(3, 2), torch.ones(3, 2)
    terms = dagger_loss(logits, values, expert, returns, imitation_coef=2.0, value_coef=0.5)
    ce = torch.nn.functional.cross_entropy(logits.reshape(-1, 6), expert.reshape(-1))
    torch.testing.assert_close(terms.policy, ce)
    torch.testing.assert_close(terms.loss, 2.0 * ce + 0.5 * 0.5)


def test_optimal_set_loss_counts_any_optimal_action():
    logits = torch.tensor([[[0.0, 5.0, 5.0, -5.0, -5.0, -5.0]]])  # (1, 1, 6): mass on both turns
    expert = torch.tensor([[1]])
    both_turns = torch.tensor([[0b110]])
    set_loss = dagger_loss(logits, torch.zeros(1, 1), expert, torch.zeros(1, 1), 1.0, 0.0, both_turns).policy
    one_loss = dagger_loss(logits, torch.zeros(1, 1), expert, torch.zeros(1, 1), 1.0, 0.0).policy
    assert set_loss < 0.01 < one_loss  # ~log 2 for the single label, ~0 for the set
    p = torch.softmax(logits[0, 0], -1)
    torch.testing.assert_close(set_loss, -torch.log(p[1] + p[2]))


def test_optimal_masks_contain_the_expert_action(tiny_bench):
    env = ObjectNavEnv(str(tiny_bench), split="train")
    scene = env.scenes[env.scene_names[0]]
    target = candidate_targets(scene)[0]
    masks, expert = scene.optimal_actions(target), scene.expert_actions(target)
    assert np.all((masks >> expert) & 1)
    d, table = scene.distances(target), scene.transition_table
    for s in np.flatnonzero(d > 0)[:50]:
        for a in range(5):
            assert bool((masks[s] >> a) & 1) == (d[table[s, a]] == d[s] - 1)


def test_approach_labels_add_moveahead_within_the_goal_region_only(tiny_bench):
    env = ObjectNavEnv(str(tiny_bench), split="train", expert_labels="approach")
    scene = env.scenes[env.scene_names[0]]
    done_bit, ahead_bit = 1 << DONE, 1 << 0
    added = 0
    for target in candidate_targets(scene):
        strict, approach = scene.optimal_actions(target), scene.approach_actions(target)
        d, ahead = scene.distances(target), scene.transition_table[:, 0]
        assert np.all(approach[d != 0] == strict[d != 0])  # outside the goal region: the shortest-path set
        goal = np.flatnonzero(d == 0)
        assert np.all(approach[goal] & done_bit)  # Done stays allowed at every goal state
        walks_on = (ahead[goal] != goal) & (d[ahead[goal]] == 0)
        assert np.array_equal((approach[goal] & ahead_bit) > 0, walks_on)
        added += int(walks_on.sum())
        # the expert (and so the oracle) still stops at the first goal state
        assert np.all(scene.expert_actions(target)[goal] == DONE)
    assert added > 0  # the tiny scene has goal states with a goal state ahead
    target = candidate_targets(scene)[0]
    start = scene.states[int(candidate_starts(scene, target)[0])]
    _, info = env.reset(options={"episode": {"scene": scene.name, "target": target, "start": start}})
    assert info["expert_mask"] == int(scene.approach_actions(target)[scene.state_index(start)])
    with pytest.raises(ValueError, match="expert_labels"):
        ObjectNavEnv(str(tiny_bench), split="train", expert_labels="nearest")


def test_linear_lr_schedule_reaches_zero_at_the_budget():
    algo = AlgoConfig(lr=1e-3, total_env_steps=1000, lr_schedule="linear")
    assert algo.lr_at(0) == pytest.approx(1e-3) and algo.lr_at(500) == pytest.approx(5e-4) and algo.lr_at(1000) == 0.0
    assert AlgoConfig(lr=1e-3).lr_at(10**6) == pytest.approx(1e-3)
    with pytest.raises(ValueError, match="lr_schedule"):
        AlgoConfig(lr_schedule="cosine")


def test_false_done_loss_penalises_done_only_where_it_is_wrong():
    from gmn.rl.losses import false_done_loss

    logits = torch.zeros(1, 2, 6)
    logits[0, :, 5] = 3.0  # both rows lean to Done
    wrong = false_done_loss(logits, torch.tensor([[0, 0]]), 5)  # the expert moves: Done is wrong
    right = false_done_loss(logits, torch.tensor([[5, 5]]), 5)  # the expert says Done
    p_done = torch.softmax(logits[0, 0], -1)[5]
    torch.testing.assert_close(wrong, -torch.log(1 - p_done))
    assert right == 0.0
    terms = dagger_loss(logits, torch.zeros(1, 2), torch.tensor([[0, 0]]), torch.zeros(1, 2), 1.0, 0.0,
                        false_done_coef=2.0)
    ce = torch.nn.functional.cross_entropy(logits.reshape(-1, 6), torch.tensor([0, 0]))
    torch.testing.assert_close(terms.policy, ce + 2.0 * wrong)
