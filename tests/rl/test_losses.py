import torch

from gmn.rl.losses import a2c_loss, ppo_loss


def test_a2c_loss_terms():
    logits = torch.zeros(2, 3, 6, requires_grad=True)  # uniform policy
    values = torch.zeros(2, 3, requires_grad=True)
    actions = torch.zeros(2, 3, dtype=torch.long)
    adv = torch.ones(2, 3)
    ret = torch.full((2, 3), 2.0)
    t = a2c_loss(logits, values, actions, adv, ret, entropy_coef=0.01, value_coef=0.5)
    logp = -torch.log(torch.tensor(6.0))
    torch.testing.assert_close(t.policy, -logp)
    torch.testing.assert_close(t.value, torch.tensor(2.0))  # ½ (2 − 0)²
    torch.testing.assert_close(t.entropy, -logp)
    torch.testing.assert_close(t.loss, t.policy + 0.5 * t.value - 0.01 * t.entropy)
    t.loss.backward()
    assert logits.grad is not None and values.grad is not None


def test_ppo_loss_equals_a2c_policy_gradient_at_ratio_one():
    g = torch.Generator().manual_seed(1)
    logits = torch.randn(4, 2, 6, generator=g, requires_grad=True)
    actions = torch.randint(0, 6, (4, 2), generator=g)
    old = torch.log_softmax(logits.detach(), -1).gather(-1, actions[..., None])[..., 0]
    adv = torch.randn(4, 2, generator=g)
    values = torch.zeros(4, 2)
    t = ppo_loss(logits, values, actions, old, adv, adv, clip=0.2, entropy_coef=0.0, value_coef=0.0,
                 normalize_advantages=False)
    assert abs(float(t.approx_kl)) < 1e-7 and float(t.clip_fraction) == 0.0
    (g_ppo,) = torch.autograd.grad(t.policy, logits)
    a = a2c_loss(logits, values, actions, adv, adv, 0.0, 0.0)
    (g_a2c,) = torch.autograd.grad(a.policy, logits)
    torch.testing.assert_close(g_ppo, g_a2c)
