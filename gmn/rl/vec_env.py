"""Vector environments for rollouts: gymnasium's Sync/AsyncVectorEnv in SAME_STEP autoreset mode.

SAME_STEP (not gymnasium's default NEXT_STEP) makes the step that ends an episode return the first
observation of the next one, with the ending step's info under ``final_info``. Then every action the
policy takes is a real action, no transition has to be masked, and ``done[t]`` simply means "obs[t]
starts a new episode" — the one convention the recurrent state uses (state × (1 − done)).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv


def make_vector_env(env_kwargs: dict[str, Any], num_envs: int, seed: int, vectorization: str = "sync") -> gym.vector.VectorEnv:
    """``num_envs`` copies of gmn/ObjectNav-v0; 'async' steps them in worker processes (shared memory)."""
    if vectorization not in ("sync", "async"):
        raise ValueError(f"env vectorization={vectorization!r}: expected 'sync' or 'async'")
    fns = [lambda: gym.make("gmn:gmn/ObjectNav-v0", disable_env_checker=True, **env_kwargs) for _ in range(num_envs)]
    if vectorization == "async":
        envs = AsyncVectorEnv(fns, shared_memory=True, autoreset_mode=AutoresetMode.SAME_STEP, context="spawn")
    else:
        envs = SyncVectorEnv(fns, autoreset_mode=AutoresetMode.SAME_STEP)
    envs.reset(seed=seed)
    return envs


def finished_episodes(infos: dict[str, Any]) -> list[dict[str, Any]]:
    """The final infos of the episodes that ended at this vector step, one plain dict each."""
    if "final_info" not in infos:
        return []
    final, mask = infos["final_info"], infos["_final_info"]
    out = []
    for i in np.flatnonzero(mask):
        ep = {}
        for k, v in final.items():
            if k.startswith("_") or not final.get(f"_{k}", np.ones(len(mask), bool))[i]:
                continue
            x = v[i]
            ep[k] = x.item() if isinstance(x, np.generic) else x
        ep["env_index"] = int(i)
        out.append(ep)
    return out
