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
import sys
import time
from pathlib import Path

import numpy as np
import gmn  # noqa: F401  first, before torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)
import torch
import yaml

from gmn.models.config import ModelConfig
from gmn.rl.vec_env import make_vector_env

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_train import _Runner  # noqa: E402  (the training step bench_train times, reused)

STEPS = 16  # the quickstart's rollout_steps


def bench(config: ModelConfig, data_dir: str, num_envs: int, iters: int) -> dict:
    # bench_train's "new (DAgger, 0 replay)" runner: one rollout (expert mix 0.5) and one DAgger update
    runner = _Runner(config, data_dir, num_envs, STEPS, old=False, dagger_replay=0)
    rng = np.random.default_rng(0)
    alone = make_vector_env({"data_dir": data_dir, "split": "train", "max_steps": 30}, num_envs, seed=1)
    for _ in range(300):  # the vector env alone, warmed until its envs have met their scenes
        alone.step(rng.integers(0, config.num_actions, num_envs))
    t_env, t_step = [], []
    for i in range(iters + 3):
        runner.iteration(record=i >= 3)
        obs = {k: v[0] for k, v in runner.col.storage.obs.items()}  # the rollout's first observations
        with torch.no_grad():
            state = runner.policy.initial_state(num_envs)
            t0 = time.perf_counter()
            for _ in range(10):
                runner.policy.step(obs, state)
            t1 = time.perf_counter()
        for _ in range(STEPS):
            alone.step(rng.integers(0, config.num_actions, num_envs))
        t2 = time.perf_counter()
        if i >= 3:
            t_step.append((t1 - t0) / 10)
            t_env.append((t2 - t1) / STEPS)
    runner.envs.close()
    alone.close()
    n = num_envs * STEPS
    roll, update = statistics.median(runner.t_roll), statistics.median(runner.t_upd)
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
