"""The auxiliary distance head: its labels from the env, its loss, its training, its guard rails."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from gmn.models.build import build_policy
from gmn.observation import DONE
from gmn.rl import update as upd
from gmn.rl.config import AlgoConfig
from gmn.rl.losses import distance_loss


def test_distance_loss_caps_scales_and_skips_unknown_states():
    distance = torch.tensor([[1, 3, 25, -1]])  # nodes: a goal state, 2 steps, far, unknown
    pred = torch.tensor([[0.0, 0.2, 1.0, 123.0]])  # exact for the three known states
    assert distance_loss(pred, distance, cap=10) == 0.0
    off = distance_loss(torch.tensor([[0.5, 0.2, 1.0, 0.0]]), distance, cap=10)
    torch.testing.assert_close(off, torch.tensor(0.25 / 3))  # one of three known states off by 0.5
    assert distance_loss(pred, torch.full((1, 4), -1), cap=10) == 0.0  # nothing known: no loss


def test_rollouts_store_each_visited_states_distance(expert_rollout, tiny_config):
    st, _, _, _ = expert_rollout(build_policy(tiny_config).eval())  # the expert walks: one node closer per move
    assert (st.distance >= 1).all()
    assert (st.distance[st.expert == DONE] == 1).all() and (st.distance[st.expert != DONE] > 1).all()
    for t in range(st.num_steps - 1):
        moved = (st.expert[t] != DONE) & (st.dones[t + 1] == 0)
        assert torch.equal(st.distance[t + 1][moved], st.distance[t][moved] - 1)


def test_distance_head_learns_and_is_only_trained_when_weighted(expert_rollout, tiny_config):
    torch.manual_seed(0)
    policy = build_policy(dataclasses.replace(tiny_config, distance_head=True)).eval()
    st, next_value, next_done, _ = expert_rollout(policy)
    off = AlgoConfig(algorithm="dagger", imitation_coef=1.0, num_envs=2, rollout_steps=12)
    _, ret = upd.advantages(st, next_value, next_done, off)
    terms, _ = upd.dagger_step(policy, st, ret, off)
    terms.loss.backward()
    assert terms.distance is None and policy.distance_head.weight.grad is None  # coef 0: the head is untouched
    on = dataclasses.replace(off, distance_coef=1.0)
    opt = torch.optim.Adam(policy.parameters(), lr=1e-2)
    first, _ = upd.dagger_step(policy, st, ret, on)
    for _ in range(40):
        terms, _ = upd.dagger_step(policy, st, ret, on)
        opt.zero_grad()
        terms.loss.backward()
        opt.step()
    assert terms.distance < 0.5 * first.distance
    torch.testing.assert_close(terms.loss, on.imitation_coef * terms.policy + on.value_coef * terms.value
                               + terms.distance, rtol=1e-5, atol=1e-6)


def test_the_head_changes_nothing_the_policy_outputs(tiny_config):
    """step and forward_sequence are the same function of the same weights with the head added."""
    torch.manual_seed(0)
    plain = build_policy(tiny_config).eval()
    torch.manual_seed(0)
    headed = build_policy(dataclasses.replace(tiny_config, distance_head=True)).eval()
    headed.load_state_dict({**plain.state_dict(), **{k: v for k, v in headed.state_dict().items() if "distance_head" in k}})
    n = plain.num_nodes
    obs = {"resnet": torch.randn(3, 2, 512, 7, 7), "det_features": torch.randn(3, 2, n, 256),
           "det_boxes": torch.rand(3, 2, n, 4), "det_scores": torch.rand(3, 2, n), "target": torch.randint(0, n, (3, 2))}
    actions, dones = torch.randint(0, 6, (3, 2)), torch.zeros(3, 2)
    a = plain.forward_sequence(obs, actions, dones, plain.initial_state(2))
    b = headed.forward_sequence(obs, actions, dones, headed.initial_state(2), features=True)
    torch.testing.assert_close(a[0], b[0])
    torch.testing.assert_close(a[1], b[1])
    assert b[3].shape == (3, 2, tiny_config.lstm_hidden)


def test_a_distance_weight_without_the_head_is_refused():
    from gmn.models.config import ModelConfig
    from gmn.train.module import NavigationModule

    with pytest.raises(ValueError, match="distance_head"):
        NavigationModule(config=ModelConfig(d_model=16, attention_heads=2), algo=AlgoConfig(distance_coef=0.5))
    with pytest.raises(ValueError, match="distance_coef"):
        AlgoConfig(distance_coef=-1.0)
