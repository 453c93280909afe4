"""Run an agent — a policy or a baseline — over a list of episodes, batched over several env copies.

Each env copy walks its own share of the episode list; when an episode ends the copy is reset to
its next episode and that row of the recurrent state is reset (the one convention:
state × (1 − done)). Results do not depend on the number of copies: every episode starts from a
fresh state and, for sampled actions, uses its own seeded generator.

A policy (``torch.nn.Module`` with ``initial_state``/``step``) is stepped batched over the copies; a
baseline (``gmn.eval.baselines``: ``reset(obs, info, seed)``, ``act(obs, info)``) is copied once per
env copy and asked for one action per copy.
"""

from __future__ import annotations

import copy
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
import torch

from gmn.eval.baselines import RandomAgent
from gmn.observation import DONE


def obs_to_tensors(obs: dict[str, np.ndarray], device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
    return {k: torch.as_tensor(np.asarray(v), device=device) for k, v in obs.items()}


def _stack(obs_list: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    return {k: np.stack([np.asarray(o[k]) for o in obs_list]) for k in obs_list[0]}


@torch.no_grad()
def run_episodes(
    make_env: Callable[[], gym.Env],
    episodes: Sequence[dict],
    agent: Any,
    greedy: bool = False,
    num_envs: int = 4,
    seed: int = 0,
    device: torch.device | str = "cpu",
    on_step: Callable[[int, dict, dict], None] | None = None,
    sample_done_offset: float = 0.0,
    sample_temperature: float = 1.0,
) -> list[dict]:
    """Play every episode once; return the final ``info`` of each, in episode-list order.

    ``agent`` is a policy (``greedy``: argmax, else sampled from its softmax) or a baseline
    (``gmn.eval.baselines``); ``None`` plays the uniform random agent (paper Table II "Random").
    Episodes are passed to ``env.reset(options={"episode": ep})``. ``on_step(episode_index, obs,
    info)`` is called for every step (used for trajectory pictures). ``sample_done_offset`` is added
    to the Done logit before a sampled choice (``evaluation.sample_done_offset``), which then draws from
    softmax(logits / ``sample_temperature``) (``evaluation.sample_temperature``); greedy choices and
    baselines ignore both.
    """
    if not episodes:
        return []
    if agent is None:
        agent = RandomAgent()
    policy = agent if isinstance(agent, torch.nn.Module) else None
    num_envs = max(1, min(num_envs, len(episodes)))
    envs = [make_env() for _ in range(num_envs)]
    # A baseline keeps its episode memory in its attributes: one copy per env copy.
    baselines = None if policy is not None else [copy.deepcopy(agent) for _ in range(num_envs)]
    results: list[dict | None] = [None] * len(episodes)
    queue = list(range(len(episodes)))
    current: list[int | None] = [None] * num_envs
    gens: list[torch.Generator | None] = [None] * num_envs
    obs_rows: list[dict | None] = [None] * num_envs
    info_rows: list[dict | None] = [None] * num_envs

    def start(slot: int) -> bool:
        if not queue:
            current[slot] = None
            return False
        ep_idx = queue.pop(0)
        obs, info = envs[slot].reset(seed=seed + ep_idx, options={"episode": episodes[ep_idx]})
        current[slot], obs_rows[slot], info_rows[slot] = ep_idx, obs, info
        if policy is not None:
            gens[slot] = torch.Generator().manual_seed(seed * 1_000_003 + ep_idx)
        else:
            baselines[slot].reset(obs, info, seed * 1_000_003 + ep_idx)
        if on_step is not None:
            on_step(ep_idx, obs, info)
        return True

    for slot in range(num_envs):
        start(slot)
    state = policy.initial_state(num_envs, device=device) if policy is not None else None
    while any(c is not None for c in current):
        active = [i for i in range(num_envs) if current[i] is not None]
        actions = torch.zeros(num_envs, dtype=torch.long)
        if policy is not None:
            # Finished slots keep stepping on their last observation; their outputs are ignored.
            filler = obs_rows[active[0]]
            batch = _stack([obs_rows[i] if current[i] is not None else filler for i in range(num_envs)])
            logits, _, state = policy.step(obs_to_tensors(batch, device), state)
            logits = logits.float().cpu()
            if sample_done_offset and not greedy:
                logits[:, DONE] += sample_done_offset  # the stop calibration (docs/evaluation.md)
            if sample_temperature != 1.0 and not greedy:
                logits = logits / sample_temperature  # the sampling temperature (docs/evaluation.md)
            for i in active:
                if greedy:
                    actions[i] = int(logits[i].argmax())
                else:
                    actions[i] = int(torch.multinomial(torch.softmax(logits[i], -1), 1, generator=gens[i]))
            state = state.with_action(actions.to(device))
        else:
            for i in active:
                actions[i] = int(baselines[i].act(obs_rows[i], info_rows[i]))
        done = torch.zeros(num_envs)
        for i in active:
            obs, reward, terminated, truncated, info = envs[i].step(int(actions[i]))
            obs_rows[i], info_rows[i] = obs, info
            if on_step is not None:
                on_step(current[i], obs, info)
            if terminated or truncated:
                results[current[i]] = dict(info, episode_index=current[i])
                done[i] = 1.0
                start(i)
        if policy is not None:
            state = state.reset(done.to(device))
    for env in envs:
        env.close()
    return [r for r in results if r is not None]
