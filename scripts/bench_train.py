"""Training throughput (env steps/s of rollout + update) for the quickstart and the paper configs.

    python scripts/bench_train.py --data_dir data/quickstart [--iters 3] [--threads 2]

Each row builds the policy of a config, steps ``num_envs`` in-process envs for ``rollout_steps``
steps, replays the rollout with backprop through time and steps Adam — exactly one training step of
`gmn fit` — and reports the median over ``--iters`` iterations (after one warm-up). The paper rows
use fewer envs and shorter rollouts than training would (CPU time), which the table states.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import torch
import yaml

from gmn.models.build import build_policy
from gmn.models.config import ModelConfig
from gmn.rl import update as upd
from gmn.rl.rollout import RolloutCollector
from gmn.rl.vec_env import make_vector_env
from gmn.train.config import AlgoConfig


def bench(name: str, config: ModelConfig, data_dir: str, num_envs: int, steps: int, iters: int) -> dict:
    policy = build_policy(config)
    envs = make_vector_env({"data_dir": data_dir, "split": "train", "max_steps": 30}, num_envs, seed=0)
    col = RolloutCollector(envs, policy, steps, "cpu", seed=0)
    algo = AlgoConfig(num_envs=num_envs, rollout_steps=steps)
    opt = torch.optim.Adam(policy.parameters(), lr=1e-4)
    times, t_roll, t_upd = [], [], []
    for i in range(iters + 1):
        t0 = time.perf_counter()
        storage, next_value, next_done, _ = col.collect()
        t1 = time.perf_counter()
        adv, ret = upd.advantages(storage, next_value, next_done, algo)
        terms, _ = upd.a2c_step(policy, storage, adv, ret, algo)
        opt.zero_grad()
        terms.loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), 100.0)
        opt.step()
        t2 = time.perf_counter()
        if i:  # the first iteration warms up allocators and caches
            times.append(t2 - t0)
            t_roll.append(t1 - t0)
            t_upd.append(t2 - t1)
    envs.close()
    per = num_envs * steps
    return {"name": name, "envs": num_envs, "steps": steps,
            "params_M": sum(p.numel() for p in policy.parameters()) / 1e6,
            "sps": per / statistics.median(times), "rollout_sps": per / statistics.median(t_roll),
            "update_s": statistics.median(t_upd)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data_dir", default="data/quickstart")
    ap.add_argument("--iters", type=int, default=3)
    ap.add_argument("--threads", type=int, default=torch.get_num_threads())
    ap.add_argument("--skip_paper", action="store_true", help="only the quickstart row")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    qs = yaml.safe_load(open("configs/quickstart.yaml"))["model"]
    rows = [bench("quickstart (A2C, 16 envs × 16 steps)", ModelConfig(**qs["config"]), args.data_dir,
                  qs["algo"]["num_envs"], qs["algo"]["rollout_steps"], args.iters)]
    if not args.skip_paper:
        for seq, mode in [("mamba", "window"), ("mamba", "stream"), ("transformer", "window")]:
            cfg = ModelConfig(sequence_model=seq, memory_mode=mode)  # paper size: d 256, T 35, LSTM 2×512
            rows.append(bench(f"paper {seq} {mode} (4 envs × 8 steps)", cfg, args.data_dir, 4, 8, max(1, args.iters - 1)))
    load = os.getloadavg()[0]
    print(f"\ntorch {torch.__version__}, {args.threads} thread(s), load average {load:.2f}, CPU, data {args.data_dir}\n")
    print("| config | params (M) | env steps/s (rollout + update) | rollout only (steps/s) | update (s) |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['name']} | {r['params_M']:.2f} | {r['sps']:.1f} | {r['rollout_sps']:.1f} | {r['update_s']:.2f} |")


if __name__ == "__main__":
    main()
