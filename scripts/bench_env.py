"""Env steps/s of one gmn/ObjectNav-v0 env with random actions (no policy), per observation source.

    python scripts/bench_env.py --data_dir data/quickstart [--steps 3000] [--rounds 5]

``memory`` reads each scene's observation table once per process (the training default); ``hdf5``
reads every observation from the scene's HDF5 files. Rounds of both alternate; medians are printed
with the load average (docs/training.md, *Throughput*).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import gymnasium as gym
import numpy as np

import gmn  # noqa: F401  (registers gmn/ObjectNav-v0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data_dir", default="data/quickstart")
    p.add_argument("--split", default="train")
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--rounds", type=int, default=5)
    args = p.parse_args()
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
