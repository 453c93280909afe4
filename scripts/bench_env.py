"""Env steps/s of one gmn/ObjectNav-v0 env with random actions (no policy), per observation source.

    python scripts/bench_env.py --data_dir data/quickstart [--steps 3000] [--rounds 5] [--warmup_envs 16]

``memory`` reads each scene's observation table once per process (the training default); ``hdf5``
reads every observation from the scene's HDF5 files. Rounds of both alternate; medians are printed
with the load average (docs/training.md, *Throughput*).

``--warmup_envs E`` also times the start of a training vector env: E envs built and stepped until
each has reset ``--warmup_resets`` times (the first visits parse graphs and run BFS), with every env
parsing its own scenes (old) and with the process-wide ``shared_scene`` (new), old first.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import gymnasium as gym
import numpy as np

import gmn  # noqa: F401  (registers gmn/ObjectNav-v0)
from gmn.envs import offline


def warmup(data_dir: str, split: str, num_envs: int, resets: int, shared: bool, obs_source: str) -> float:
    """Seconds to build ``num_envs`` envs and step them (random actions) until each reset ``resets`` times."""
    offline._SHARED.clear()
    offline._OBS_CACHE.clear()  # the in-memory observation tables are per process already: both start cold
    t = time.perf_counter()
    envs = []
    for _ in range(num_envs):
        if not shared:
            offline._SHARED.clear()  # the old behaviour: each env parses its own scenes
        envs.append(gym.make("gmn:gmn/ObjectNav-v0", data_dir=data_dir, split=split, max_steps=30,
                             obs_source=obs_source, disable_env_checker=True))
    rng = np.random.default_rng(0)
    for i, env in enumerate(envs):
        env.reset(seed=i)
        done = 0
        while done < resets:
            _, _, term, trunc, _ = env.step(int(rng.integers(6)))
            if term or trunc:
                env.reset()
                done += 1
    dt = time.perf_counter() - t
    for env in envs:
        env.close()
    offline._SHARED.clear()
    return dt


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data_dir", default="data/quickstart")
    p.add_argument("--split", default="train")
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--warmup_envs", type=int, default=0, help="also time a vector env's start (0: skip)")
    p.add_argument("--warmup_resets", type=int, default=20)
    p.add_argument("--warmup_obs_source", default="hdf5", choices=("memory", "hdf5"))
    args = p.parse_args()
    if args.warmup_envs:
        load0 = os.getloadavg()[0]
        old = warmup(args.data_dir, args.split, args.warmup_envs, args.warmup_resets, False, args.warmup_obs_source)
        new = warmup(args.data_dir, args.split, args.warmup_envs, args.warmup_resets, True, args.warmup_obs_source)
        print(f"# {args.warmup_envs} envs, each until {args.warmup_resets} resets, obs_source "
              f"{args.warmup_obs_source}, {args.data_dir} {args.split}; load average {load0:.2f} → {os.getloadavg()[0]:.2f}\n")
        print("| scenes | start (s) |\n|---|---|")
        print(f"| each env parses its own (old) | {old:.1f} |\n| shared per process (new) | {new:.1f} |\n")
    envs = {src: gym.make("gmn:gmn/ObjectNav-v0", data_dir=args.data_dir, split=args.split, max_steps=30,
                          obs_source=src, disable_env_checker=True) for src in ("memory", "hdf5")}
    rng = np.random.default_rng(0)

    def run(env, n: int) -> float:
        t = time.perf_counter()
        for _ in range(n):
            _, _, term, trunc, _ = env.step(int(rng.integers(5)))
            if term or trunc:
                env.reset()
        return n / (time.perf_counter() - t)

    for env in envs.values():
        env.reset(seed=0)
        run(env, args.steps)  # warm-up: every scene's graph, distances and (memory) table loaded
    load0 = os.getloadavg()
    rates = {src: [run(env, args.steps) for _ in range(1)] for src, env in envs.items()}
    for _ in range(args.rounds - 1):
        for src, env in envs.items():
            rates[src].append(run(env, args.steps))
    print(f"# one env, random actions, {args.steps} steps x {args.rounds} rounds; load average before "
          f"{'/'.join(f'{x:.1f}' for x in load0)}, after {'/'.join(f'{x:.1f}' for x in os.getloadavg())}\n")
    print("| obs_source | env steps/s (median) |\n|---|---|")
    for src, r in rates.items():
        print(f"| {src} | {statistics.median(r):,.0f} |")


if __name__ == "__main__":
    main()
