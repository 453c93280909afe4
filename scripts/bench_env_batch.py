"""The quickstart's DAgger training step at several env batch sizes (the "larger env batches" lever).

    python scripts/bench_env_batch.py --data_dir data/quickstart [--num_envs 16 32 64] [--threads 2] [--iters 5]

For each number of envs E (rollouts of the quickstart's 16 steps, expert mix 0.5, the quickstart's
model and DAgger loss): the vector env alone (random actions, a second vector env warmed up by 300 steps), one ``policy.step`` at batch E, the
whole rollout, and one DAgger forward + backward + fused Adam step on it; then env steps/s of a
training step with one update and with two (the quickstart's ``dagger_replay: 1``). Medians over
``--iters`` recorded iterations after 3 unrecorded ones. The sizes run one after the other, so a
change of load between them shows in the table: print it with the load average and rerun.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import torch
import yaml

from gmn.models.build import build_policy
from gmn.models.config import ModelConfig
from gmn.rl import update as upd
from gmn.rl.config import AlgoConfig
from gmn.rl.rollout import RolloutCollector
from gmn.rl.vec_env import make_vector_env

STEPS = 16  # the quickstart's rollout_steps


def bench(config: ModelConfig, data_dir: str, num_envs: int, iters: int) -> dict:
    torch.manual_seed(0)
    policy = build_policy(config)
    envs = make_vector_env({"data_dir": data_dir, "split": "train", "max_steps": 30}, num_envs, seed=0)
    col = RolloutCollector(envs, policy, STEPS, "cpu", seed=0)
    opt = torch.optim.Adam(policy.parameters(), lr=1e-4, fused=True)
    algo = AlgoConfig(algorithm="dagger", imitation_coef=1.0, imitation_target="optimal_set",
                      num_envs=num_envs, rollout_steps=STEPS)
    rng = np.random.default_rng(0)
    alone = make_vector_env({"data_dir": data_dir, "split": "train", "max_steps": 30}, num_envs, seed=1)
    for _ in range(300):  # the vector env alone, warmed until its envs have met their scenes
        alone.step(rng.integers(0, config.num_actions, num_envs))
    t_env, t_step, t_roll, t_upd = [], [], [], []
    for i in range(iters + 3):
        t0 = time.perf_counter()
        st, next_value, next_done, _ = col.collect(expert_mix=0.5)
        t1 = time.perf_counter()
        _, ret = upd.advantages(st, next_value, next_done, algo)
        loss = upd.dagger_step(policy, st, ret, algo)[0].loss
        opt.zero_grad()
        loss.backward()
        opt.step()
        t2 = time.perf_counter()
        with torch.no_grad():
            obs, state = {k: v[0] for k, v in st.obs.items()}, policy.initial_state(num_envs)
            t3 = time.perf_counter()
            for _ in range(10):
                policy.step(obs, state)
            t4 = time.perf_counter()
        t5 = time.perf_counter()
        for _ in range(STEPS):
            alone.step(rng.integers(0, config.num_actions, num_envs))
        t6 = time.perf_counter()
        if i >= 3:
            t_roll.append(t1 - t0)
            t_upd.append(t2 - t1)
            t_step.append((t4 - t3) / 10)
            t_env.append((t6 - t5) / STEPS)
    envs.close()
    alone.close()
    n = num_envs * STEPS
    roll, update = statistics.median(t_roll), statistics.median(t_upd)
    return {"E": num_envs, "env_ms": 1e3 * statistics.median(t_env), "step_ms": 1e3 * statistics.median(t_step),
            "rollout_sps": n / roll, "update_ms": 1e3 * update, "update_sps": n / update,
            "one": n / (roll + update), "two": n / (roll + 2 * update)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data_dir", default="data/quickstart")
    ap.add_argument("--num_envs", type=int, nargs="+", default=[16, 32, 64])
    ap.add_argument("--threads", type=int, default=torch.get_num_threads())
    ap.add_argument("--iters", type=int, default=5)
    args = ap.parse_args()
    if any(e < 1 for e in args.num_envs):
        ap.error(f"--num_envs {args.num_envs}: expected positive env counts")
    torch.set_num_threads(args.threads)
    config = ModelConfig(**yaml.safe_load(open("configs/quickstart.yaml"))["model"]["config"])
    load0 = os.getloadavg()[0]
    rows = [bench(config, args.data_dir, e, args.iters) for e in args.num_envs]
    print(f"\ntorch {torch.__version__}, {args.threads} thread(s), load average {load0:.2f} before, "
          f"{os.getloadavg()[0]:.2f} after, data {args.data_dir}, rollouts of {STEPS} steps\n")
    print("| envs | vector env step (ms) | policy.step (ms) | rollout (env steps/s) | DAgger fwd + bwd + Adam (ms) "
          "| update alone (env steps/s) | training step, 1 update | 2 updates (dagger_replay 1) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['E']} | {r['env_ms']:.2f} | {r['step_ms']:.1f} | {r['rollout_sps']:.0f} | {r['update_ms']:.0f} "
              f"| {r['update_sps']:.0f} | {r['one']:.0f} | {r['two']:.0f} |")


if __name__ == "__main__":
    main()
