"""Generalised advantage estimation (Schulman et al. 2016), vectorised over environments.

Convention (cleanrl): ``dones[t] = 1`` means the observation at step t is the first of a new
episode, so the value of step t must not be bootstrapped into step t-1. ``next_done`` plays that
role for the observation after the rollout. With ``lam = 1`` this is the A3C n-step return the
field uses (GAE λ 1.0, docs/task.md).
"""

from __future__ import annotations

import torch


def gae(
    rewards: torch.Tensor,  # (S, E)
    values: torch.Tensor,  # (S, E)
    dones: torch.Tensor,  # (S, E) float, 1 where step t starts a new episode
    next_value: torch.Tensor,  # (E,)
    next_done: torch.Tensor,  # (E,)
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Return (advantages, returns), both (S, E). One reverse pass over time, vectorised over E."""
    if rewards.shape != values.shape or rewards.shape != dones.shape:
        raise ValueError(
            f"gae: rewards {tuple(rewards.shape)}, values {tuple(values.shape)} and dones "
            f"{tuple(dones.shape)} must share the shape (steps, envs)"
        )
    num_steps = rewards.shape[0]
    advantages = torch.zeros_like(rewards)
    last = torch.zeros_like(next_value)
    for t in reversed(range(num_steps)):
        if t == num_steps - 1:
            not_done_next, value_next = 1.0 - next_done, next_value
        else:
            not_done_next, value_next = 1.0 - dones[t + 1], values[t + 1]
        delta = rewards[t] + gamma * value_next * not_done_next - values[t]
        last = delta + gamma * lam * not_done_next * last
        advantages[t] = last
    return advantages, advantages + values
