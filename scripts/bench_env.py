"""Environment throughput of gmn/ObjectNav-v0: steps/s and resets/s of one env, random actions.

    .venv/bin/python scripts/bench_env.py --data_dir data/quickstart --split train
    .venv/bin/python scripts/bench_env.py            # the tests' tiny hand-built scene, in a temp dir

Reports the env alone (HDF5 reads + detection post-processing + bookkeeping), not the policy.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import gmn  # noqa: F401  (registers gmn/ObjectNav-v0)


def bench(data_dir: str, split: str, steps: int, seed: int) -> dict:
    env = gym.make("gmn/ObjectNav-v0", data_dir=data_dir, split=split, disable_env_checker=True)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    env.step(0)  # open the files before timing
    t0 = time.perf_counter()
    episodes = 0
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(int(rng.integers(6)))
        if term or trunc:
            env.reset()
            episodes += 1
    step_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    n_resets = max(1, steps // 10)
    for i in range(n_resets):
        env.reset(seed=seed + i)
    reset_s = time.perf_counter() - t0
    env.close()
    return {"steps_per_s": steps / step_s, "resets_per_s": n_resets / reset_s, "episodes": episodes}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data_dir", default=None, help="offline data root; default: the tests' tiny scene")
    p.add_argument("--split", default="train")
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    data_dir = args.data_dir
    if data_dir is None:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "envs"))
        from tiny_scene import KITCHEN_VISIBILITY, write_scene

        data_dir = tempfile.mkdtemp(prefix="gmn_bench_env_")
        write_scene(Path(data_dir), "FloorPlan1", KITCHEN_VISIBILITY)
    r = bench(data_dir, args.split, args.steps, args.seed)
    print(f"data_dir={data_dir} split={args.split}: {r['steps_per_s']:.0f} steps/s, "
          f"{r['resets_per_s']:.0f} resets/s ({args.steps} random steps, {r['episodes']} episodes)")


if __name__ == "__main__":
    main()
