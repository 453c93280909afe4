"""Preallocated rollout storage (cleanrl layout: ``(num_steps, num_envs, ...)`` tensors).

Besides the per-step tensors it keeps ``state0``, the recurrent state at the start of the rollout
(before the reset of step 0), so the update replays each environment's whole sequence with
backprop through time through the same ``forward_sequence`` that equals the rollout's step loop.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from gmn.models.state import PolicyState


class RolloutStorage:
    def __init__(
        self,
        num_steps: int,
        num_envs: int,
        obs_spec: dict[str, tuple[tuple[int, ...], np.dtype]],
        device: torch.device | str = "cpu",
    ) -> None:
        self.num_steps, self.num_envs = num_steps, num_envs
        s, e = num_steps, num_envs
        self.obs = {
            k: torch.zeros((s, e, *shape), dtype=torch.from_numpy(np.zeros((), dtype)).dtype, device=device)
            for k, (shape, dtype) in obs_spec.items()
        }  # each (S, E, ...)
        self.actions = torch.zeros((s, e), dtype=torch.long, device=device)
        self.logp = torch.zeros((s, e), device=device)
        self.values = torch.zeros((s, e), device=device)
        self.rewards = torch.zeros((s, e), device=device)
        self.dones = torch.zeros((s, e), device=device)  # 1: obs[t] starts a new episode
        self.expert = torch.zeros((s, e), dtype=torch.long, device=device)  # the expert's action at obs[t]
        self.expert_mask = torch.zeros((s, e), dtype=torch.long, device=device)  # bit a: a is optimal at obs[t]
        self.distance = torch.full((s, e), -1, dtype=torch.long, device=device)  # nodes to the target from obs[t], -1: unknown
        self.state0: PolicyState | None = None

    def insert(self, t: int, obs: dict[str, torch.Tensor], done: torch.Tensor, action: torch.Tensor,
               logp: torch.Tensor, value: torch.Tensor, reward: torch.Tensor,
               expert: torch.Tensor | None = None, expert_mask: torch.Tensor | None = None,
               distance: torch.Tensor | None = None) -> None:
        for k, v in obs.items():
            self.obs[k][t] = v
        self.dones[t] = done
        self.actions[t] = action
        self.logp[t] = logp
        self.values[t] = value
        self.rewards[t] = reward
        if expert is not None:
            self.expert[t] = expert
        if expert_mask is not None:
            self.expert_mask[t] = expert_mask
        if distance is not None:
            self.distance[t] = distance

    def snapshot(self) -> "RolloutStorage":
        """A copy that the next rollout does not overwrite (for DAgger's replay of past rollouts)."""
        new = RolloutStorage.__new__(RolloutStorage)
        new.__dict__.update({k: v for k, v in self.__dict__.items()})
        new.obs = {k: v.clone() for k, v in self.obs.items()}
        for name in ("actions", "logp", "values", "rewards", "dones", "expert", "expert_mask", "distance"):
            setattr(new, name, getattr(self, name).clone())
        new.state0 = self.state0.clone()
        return new

    def env_slice(self, envs: torch.Tensor) -> dict[str, Any]:
        """The rollout of a subset of environments, sequences kept whole (for PPO minibatches)."""
        return {
            "obs": {k: v[:, envs] for k, v in self.obs.items()},
            "actions": self.actions[:, envs],
            "logp": self.logp[:, envs],
            "values": self.values[:, envs],
            "dones": self.dones[:, envs],
            "expert": self.expert[:, envs],
            "expert_mask": self.expert_mask[:, envs],
            "distance": self.distance[:, envs],
            "state0": self.state0.index(envs),
        }
