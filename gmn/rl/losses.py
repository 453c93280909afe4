"""Actor-critic losses as pure functions of tensors (no module state, no optimiser)."""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch.distributions import Categorical


class LossTerms(NamedTuple):
    loss: torch.Tensor  # scalar, what is back-propagated
    policy: torch.Tensor
    value: torch.Tensor
    entropy: torch.Tensor
    approx_kl: torch.Tensor  # 0 for A2C
    clip_fraction: torch.Tensor  # 0 for A2C
    distance: torch.Tensor | None = None  # the auxiliary distance loss, when algo.distance_coef > 0


def a2c_loss(
    logits: torch.Tensor,  # (S, E, A)
    values: torch.Tensor,  # (S, E)
    actions: torch.Tensor,  # (S, E) int64
    advantages: torch.Tensor,  # (S, E)
    returns: torch.Tensor,  # (S, E)
    entropy_coef: float,
    value_coef: float,
    mask: torch.Tensor | None = None,  # (S, E) 1 = counts
) -> LossTerms:
    """The A3C objective of the field (Mnih et al. 2016), synchronous: −logπ·A + c_v·½(R−V)² − c_e·H.

    The field's A3C code sums over the rollout; we average so the learning rate does not depend on
    the rollout length or env count (the grad-norm clip at 100 rarely binds either way).
    """
    dist = Categorical(logits=logits)
    logp = dist.log_prob(actions)
    if mask is None:
        mask = torch.ones_like(values)
    denom = mask.sum().clamp_min(1.0)
    policy = -(logp * advantages.detach() * mask).sum() / denom
    value = 0.5 * (((returns.detach() - values) ** 2) * mask).sum() / denom
    entropy = (dist.entropy() * mask).sum() / denom
    zero = torch.zeros((), device=logits.device)
    return LossTerms(policy + value_coef * value - entropy_coef * entropy, policy, value, entropy, zero, zero)


def ppo_loss(
    logits: torch.Tensor,  # (S, E, A) recomputed by the update
    values: torch.Tensor,  # (S, E)
    actions: torch.Tensor,  # (S, E)
    old_logp: torch.Tensor,  # (S, E) from the rollout
    advantages: torch.Tensor,  # (S, E)
    returns: torch.Tensor,  # (S, E)
    clip: float,
    entropy_coef: float,
    value_coef: float,
    normalize_advantages: bool = True,
) -> LossTerms:
    """Clipped surrogate objective (Schulman et al. 2017) with an unclipped value loss."""
    dist = Categorical(logits=logits)
    logp = dist.log_prob(actions)
    adv = advantages.detach()
    if normalize_advantages:
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    log_ratio = logp - old_logp.detach()
    ratio = log_ratio.exp()
    policy = torch.max(-adv * ratio, -adv * ratio.clamp(1 - clip, 1 + clip)).mean()
    value = 0.5 * ((returns.detach() - values) ** 2).mean()
    entropy = dist.entropy().mean()
    with torch.no_grad():
        approx_kl = ((ratio - 1) - log_ratio).mean()
        clip_fraction = ((ratio - 1).abs() > clip).float().mean()
    return LossTerms(policy + value_coef * value - entropy_coef * entropy, policy, value, entropy, approx_kl, clip_fraction)


def imitation_loss(logits: torch.Tensor, expert: torch.Tensor, optimal_mask: torch.Tensor | None = None) -> torch.Tensor:
    """Cross-entropy of the policy against the shortest-path expert: logits (S, E, A), expert
    (S, E) int64 -> scalar mean. DAgger's loss (Ross et al. 2011) on the visited states.

    With ``optimal_mask`` (S, E) int64 bit masks, the target is the SET of optimal actions:
    −log Σ_{a optimal} π(a). *Why*: where the target is out of view, turning left and right are
    often equally short, and one fixed tie-break is a label the frame cannot predict."""
    logits = logits.float()
    if optimal_mask is None:
        return torch.nn.functional.cross_entropy(logits.reshape(-1, logits.shape[-1]), expert.reshape(-1))
    actions = torch.arange(logits.shape[-1], device=logits.device)
    # The optimal set, always with the expert's own action in it (a mask of 0: no set was given).
    allowed = ((optimal_mask.unsqueeze(-1) >> actions) & 1).bool() | (actions == expert.unsqueeze(-1))  # (S, E, A)
    masked = logits.masked_fill(~allowed, float("-inf"))
    return (torch.logsumexp(logits, -1) - torch.logsumexp(masked, -1)).mean()


def false_done_loss(logits: torch.Tensor, expert: torch.Tensor, done_action: int) -> torch.Tensor:
    """−log(1 − π(Done)) averaged over the states where Done is not the expert's action, 0 elsewhere.

    *Why*: the costs are asymmetric — a Done one step early ends the episode as a failure, a Done one
    step late costs one step of SPL — while the CE weighs every wrong action alike."""
    logp = torch.log_softmax(logits.float(), -1)  # (S, E, A)
    not_done = torch.log1p(-logp[..., done_action].exp().clamp(max=1.0 - 1e-6))  # log(1 − π(Done))
    weight = (expert != done_action).float()
    return -(not_done * weight).sum() / weight.numel()


def dagger_loss(
    logits: torch.Tensor,  # (S, E, A)
    values: torch.Tensor,  # (S, E)
    expert: torch.Tensor,  # (S, E) int64, the expert's action at each visited state
    returns: torch.Tensor,  # (S, E)
    imitation_coef: float,
    value_coef: float,
    optimal_mask: torch.Tensor | None = None,  # (S, E) int64 bit masks of all optimal actions
    false_done_coef: float = 0.0,
) -> LossTerms:
    """DAgger with a critic kept on the side: c_i·CE(π, expert) + c_d·false-Done + c_v·½(R−V)².

    The critic does not act; it is trained on the behaviour's returns so that an RL fine-tune (or
    the auxiliary-loss mode of a2c/ppo) starts from a fitted value. ``policy`` holds the CE term."""
    ce = imitation_loss(logits, expert, optimal_mask)
    if false_done_coef > 0:
        ce = ce + false_done_coef * false_done_loss(logits, expert, logits.shape[-1] - 1)
    value = 0.5 * ((returns.detach() - values) ** 2).mean()
    entropy = Categorical(logits=logits).entropy().mean().detach()
    zero = torch.zeros((), device=logits.device)
    return LossTerms(imitation_coef * ce + value_coef * value, ce, value, entropy, zero, zero)


def distance_loss(pred: torch.Tensor, distance: torch.Tensor, cap: int) -> torch.Tensor:
    """Squared error of the distance head: pred (S, E) against min(distance − 1, cap) / cap, the
    steps left to the target (``distance`` is the shortest path in nodes, 1 at a goal state; −1:
    unknown, left out) -> scalar mean over the known states (0 if none)."""
    known = (distance >= 1).float()
    target = (distance - 1).clamp(0, cap).float() / cap
    return (((pred.float() - target) ** 2) * known).sum() / known.sum().clamp_min(1.0)
