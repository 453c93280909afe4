import torch

from gmn.rl.gae import gae


def gae_plain(rewards, values, dones, next_value, next_done, gamma, lam):
    """Reference: a plain double loop, one environment and one step at a time."""
    S, E = rewards.shape
    adv = torch.zeros(S, E)
    for e in range(E):
        last = 0.0
        for t in reversed(range(S)):
            if t == S - 1:
                nd, nv = float(next_done[e]), float(next_value[e])
            else:
                nd, nv = float(dones[t + 1, e]), float(values[t + 1, e])
            delta = float(rewards[t, e]) + gamma * nv * (1 - nd) - float(values[t, e])
            last = delta + gamma * lam * (1 - nd) * last
            adv[t, e] = last
    return adv, adv + values


def test_gae_matches_plain_loop_with_episode_ends():
    g = torch.Generator().manual_seed(0)
    S, E = 23, 5
    rewards = torch.randn(S, E, generator=g)
    values = torch.randn(S, E, generator=g)
    dones = (torch.rand(S, E, generator=g) < 0.2).float()
    next_value, next_done = torch.randn(E, generator=g), torch.tensor([0.0, 1.0, 0.0, 1.0, 0.0])
    for gamma, lam in [(0.99, 1.0), (0.99, 0.95), (0.5, 0.0)]:
        a, r = gae(rewards, values, dones, next_value, next_done, gamma, lam)
        a_ref, r_ref = gae_plain(rewards, values, dones, next_value, next_done, gamma, lam)
        torch.testing.assert_close(a, a_ref)
        torch.testing.assert_close(r, r_ref)


def test_gae_lambda_one_is_discounted_return_until_episode_end():
    # One env, episode ends after step 2 (obs 3 starts a new one): returns must not leak across.
    rewards = torch.tensor([[1.0], [0.0], [2.0], [5.0]])
    values = torch.zeros(4, 1)
    dones = torch.tensor([[0.0], [0.0], [0.0], [1.0]])
    _, ret = gae(rewards, values, dones, torch.tensor([10.0]), torch.tensor([0.0]), 0.5, 1.0)
    assert ret[:, 0].tolist() == [1.5, 1.0, 2.0, 10.0]


def test_gae_shape_mismatch_is_an_error():
    import pytest

    with pytest.raises(ValueError, match="rewards"):
        gae(torch.zeros(3, 2), torch.zeros(3, 2), torch.zeros(4, 2), torch.zeros(2), torch.zeros(2), 0.9, 1.0)
