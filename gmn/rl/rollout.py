"""Collect rollouts: step the vector env with the batched policy, fill RolloutStorage.

The loop is cleanrl's: ``obs[t]`` and ``done[t]`` are stored, the state is reset by
``state × (1 − done[t])``, the policy steps, the chosen action is written into the state, the envs
step. ``forward_sequence`` in the update replays exactly this, so rollout and update cannot drift.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch.distributions import Categorical

from gmn.rl.storage import RolloutStorage
from gmn.rl.vec_env import finished_episodes


def _obs_spec(space: gym.spaces.Dict) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    out = {}
    for k, s in space.spaces.items():
        dtype = np.dtype(np.int64) if isinstance(s, gym.spaces.Discrete) else np.dtype(s.dtype)
        out[k] = (tuple(s.shape), dtype)
    return out


class RolloutCollector:
    """Owns the vector env, the storage and the live recurrent state between rollouts."""

    def __init__(self, envs: gym.vector.VectorEnv, policy: torch.nn.Module, num_steps: int,
                 device: torch.device | str, seed: int) -> None:
        self.envs, self.policy, self.device = envs, policy, device
        self.num_envs = envs.num_envs
        self.storage = RolloutStorage(num_steps, self.num_envs, _obs_spec(envs.single_observation_space), device)
        obs, infos = envs.reset(seed=seed)
        self.next_obs = self._to_tensors(obs)
        self.next_expert, self.next_mask, self.next_distance = self._expert(infos)
        self.next_done = torch.ones(self.num_envs, device=device)  # every env starts an episode
        self.state = policy.initial_state(self.num_envs, device=device)
        self.generator = torch.Generator(device="cpu").manual_seed(seed)

    def _expert(self, infos: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(E,) the shortest-path expert's action at each env's current observation (-1: none given),
        (E,) the bit masks of all optimal actions there (0: none given) and (E,) the shortest-path
        length to the target in nodes (info ``distance``; -1: none given or unreachable)."""
        def get(key, missing):
            if key not in infos:
                return torch.full((self.num_envs,), missing, dtype=torch.long, device=self.device)
            return torch.as_tensor(np.asarray(infos[key], dtype=np.int64), device=self.device)
        return get("expert_action", -1), get("expert_mask", 0), get("distance", -1)

    def _to_tensors(self, obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
        return {k: torch.as_tensor(np.asarray(v), device=self.device) for k, v in obs.items()}

    @torch.no_grad()
    def collect(self, expert_mix: float = 0.0) -> tuple[RolloutStorage, torch.Tensor, torch.Tensor, list[dict[str, Any]]]:
        """One rollout. Returns (storage, next_value (E,), next_done (E,), finished episode infos).

        ``expert_mix`` β (DAgger): each env at each step takes the expert's action with probability β,
        else the policy's sample; the expert's action at every visited state is stored either way.
        """
        st = self.storage
        st.state0 = self.state
        state = self.state
        episodes: list[dict[str, Any]] = []
        for t in range(st.num_steps):
            obs_t, done_t = self.next_obs, self.next_done
            state = state.reset(done_t)
            logits, value, state = self.policy.step(obs_t, state)
            probs = torch.softmax(logits.float().cpu(), dim=-1)
            action = torch.multinomial(probs, 1, generator=self.generator).squeeze(-1)  # (E,)
            expert_t, mask_t, distance_t = self.next_expert, self.next_mask, self.next_distance
            if expert_mix > 0.0:
                expert_cpu = expert_t.cpu()
                use = (torch.rand(self.num_envs, generator=self.generator) < expert_mix) & (expert_cpu >= 0)
                action = torch.where(use, expert_cpu, action)
            logp = Categorical(probs=probs).log_prob(action)
            action = action.to(self.device)
            state = state.with_action(action)
            obs, reward, terminated, truncated, infos = self.envs.step(action.cpu().numpy())
            st.insert(t, obs_t, done_t, action, logp.to(self.device), value,
                      torch.as_tensor(reward, dtype=torch.float32, device=self.device), expert_t, mask_t, distance_t)
            self.next_expert, self.next_mask, self.next_distance = self._expert(infos)
            self.next_obs = self._to_tensors(obs)
            self.next_done = torch.as_tensor(np.logical_or(terminated, truncated), dtype=torch.float32, device=self.device)
            episodes.extend(finished_episodes(infos))
        self.state = state
        _, next_value, _ = self.policy.step(self.next_obs, state.reset(self.next_done))
        return st, next_value, self.next_done, episodes
