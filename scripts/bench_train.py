"""Training throughput (env steps/s of rollout + update) for the quickstart and the paper configs.

    python scripts/bench_train.py --data_dir data/quickstart [--iters 3] [--warmup 4] [--threads 2]

Each row builds the policy of a config, steps ``num_envs`` in-process envs for ``rollout_steps``
steps, replays the rollout with backprop through time and steps Adam — exactly one training step of
`gmn fit` — and reports the median over ``--iters`` iterations (after one warm-up). The paper rows
use fewer envs and shorter rollouts than training would (CPU time), which the table states;
``--paper_envs 12 --paper_steps 50`` runs them at configs/ai2thor.yaml's own rollout shape
(``--paper_models mamba:stream --skip_quickstart``: that row alone).

Old and new side by side, in one run and interleaved iteration by iteration: ``old`` replays the
rollout as the literal step loop (``forward_sequence_steps``), reads every observation from
HDF5 (``env.obs_source='hdf5'``) and runs Mamba's recurrence as PyTorch ops (``GMN_FUSED_SCAN=0``);
``new`` runs the encoder over all L·B steps at once and the stream memory as one scan per layer
(``forward_sequence``), reads the in-memory observation table, uses the fused CPU selective
scan (``gmn.models.selective_scan``, on torch's OpenMP team; in the no-grad rollout Mamba's fused
inference passes, in the update its fused training passes with their backward) and steps a fused Adam, as ``gmn fit`` does (``old``: the per-tensor Adam
loop). To compare two versions of the code, run this script from a git worktree of each with
``PYTHONPATH=<that worktree>`` (the editable install points at one checkout), alternating.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import gmn  # noqa: F401  first, before torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)
import torch
import yaml

from gmn.models.build import build_policy
from gmn.models.config import ModelConfig
from gmn.rl import update as upd
from gmn.rl.config import AlgoConfig
from gmn.rl.losses import a2c_loss
from gmn.rl.rollout import RolloutCollector
from gmn.rl.vec_env import make_vector_env


class _Runner:
    """One config's policy, envs and optimiser; ``old`` = step-loop replay + HDF5 reads."""

    def __init__(self, config: ModelConfig, data_dir: str, num_envs: int, steps: int, old: bool,
                 dagger_replay: int | None = None) -> None:
        torch.manual_seed(0)
        self.old = old
        self.dagger_replay = dagger_replay  # None: the A2C step; K: a DAgger step + K replayed rollouts
        self.policy = build_policy(config)
        kw = {"data_dir": data_dir, "split": "train", "max_steps": 30, "obs_source": "hdf5" if old else "memory"}
        self.envs = make_vector_env(kw, num_envs, seed=0)
        if not old:  # every train scene in the process-wide observation cache first: the steady state of a run
            for env in self.envs.envs:  # (else the runner that meets a scene first pays its load for both)
                for scene in env.unwrapped.scenes.values():
                    scene.preload()
        self.col = RolloutCollector(self.envs, self.policy, steps, "cpu", seed=0)
        self.algo = AlgoConfig(num_envs=num_envs, rollout_steps=steps)
        self.opt = torch.optim.Adam(self.policy.parameters(), lr=1e-4, fused=not old)  # gmn fit's Adam is fused
        self.replay = self.policy.forward_sequence_steps if old else self.policy.forward_sequence
        self.per = num_envs * steps
        self.times, self.t_roll, self.t_upd = [], [], []

    def iteration(self, record: bool) -> None:
        os.environ["GMN_FUSED_SCAN"] = "0" if self.old else "1"  # read by Mamba at every call
        t0 = time.perf_counter()
        st, next_value, next_done, _ = self.col.collect(expert_mix=0.0 if self.dagger_replay is None else 0.5)
        t1 = time.perf_counter()
        adv, ret = upd.advantages(st, next_value, next_done, self.algo)
        algo = AlgoConfig(algorithm="dagger", imitation_coef=1.0, imitation_target="optimal_set")
        for _ in range(1 if self.dagger_replay is None else 1 + self.dagger_replay):  # a replay: one more fwd + bwd
            if self.dagger_replay is None:
                logits, values, _ = self.replay(st.obs, st.actions, st.dones, st.state0)
                loss = a2c_loss(logits, values, st.actions, adv, ret, self.algo.entropy_coef, self.algo.value_coef).loss
            else:
                loss = upd.dagger_step(self.policy, st, ret, algo)[0].loss
            self.opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.policy.parameters(), 100.0)
            self.opt.step()
        t2 = time.perf_counter()
        if record:  # the first iteration warms up allocators and caches
            self.times.append(t2 - t0)
            self.t_roll.append(t1 - t0)
            self.t_upd.append(t2 - t1)

    def row(self, name: str) -> dict:
        self.envs.close()
        return {"name": name, "params_M": sum(p.numel() for p in self.policy.parameters()) / 1e6,
                "sps": self.per / statistics.median(self.times), "rollout_sps": self.per / statistics.median(self.t_roll),
                "update_s": statistics.median(self.t_upd)}




def scan_before_fused_training(scan_fused):
    """``Mamba._scan_fused`` as it ran before the fused training passes (2026-12-25), for the in-process
    A/B scripts of docs/results: the fused inference passes where nothing needs a gradient and no reset
    comes, else the PyTorch ops around the fused recurrence (``method="fused"``). ``scan_fused``: the
    current ``Mamba._scan_fused``."""
    def scan(self, x, state, valid, keep):
        if keep is None and self._fused_inference_ok(x):
            return scan_fused(self, x, state, valid, keep)
        return type(self).scan(self, x, state, valid, keep=keep, method="fused")
    return scan

def print_ab_table(rows: list, threads: int, load_before: tuple, rollout: bool = False) -> None:
    """The Markdown table of an in-process before/after run (docs/results/*/ab.py): rows of
    (label, {"before": row, "after": row} as ``_Runner.row`` gives them, iterations), with the load average;
    ``rollout`` adds the rollout-only env steps/s of both."""
    print(f"\ntorch {torch.__version__}, {threads} thread(s), load average {load_before[0]:.2f} before, "
          f"{os.getloadavg()[0]:.2f} after; medians of the recorded iterations; MKL dispatch {gmn.mkl_dispatch.status()}\n")
    extra = " before: rollout only (steps/s) | after: rollout only (steps/s) |" if rollout else ""
    print("| step | iterations | before: env steps/s | after: env steps/s | before: update (s) | after: update (s) |" + extra)
    print("|---|---|---|---|---|---|" + ("---|---|" if rollout else ""))
    for label, r, iters in rows:
        b, a = r["before"], r["after"]
        cells = f" {b['rollout_sps']:.1f} | {a['rollout_sps']:.1f} |" if rollout else ""
        print(f"| {label} | {iters} | {b['sps']:.1f} | {a['sps']:.1f} | {b['update_s']:.3f} | {a['update_s']:.3f} |" + cells)

def bench(name: str, config: ModelConfig, data_dir: str, num_envs: int, steps: int, iters: int,
          dagger_replay: int | None = None, warmup: int = 1) -> list[dict]:
    """Old and new training step of one config, alternating iterations so load drifts hit both;
    with ``dagger_replay`` also the DAgger step the quickstart trains with."""
    runners = {"old (A2C)": _Runner(config, data_dir, num_envs, steps, old=True),
               "new (A2C)": _Runner(config, data_dir, num_envs, steps, old=False)}
    if dagger_replay is not None:
        runners[f"new (DAgger, {dagger_replay} replay)"] = _Runner(config, data_dir, num_envs, steps, old=False,
                                                                   dagger_replay=dagger_replay)
    for i in range(iters + warmup):
        for r in runners.values():
            r.iteration(record=i >= warmup)
    return [r.row(f"{name}, {tag}") for tag, r in runners.items()]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data_dir", default="data/quickstart")
    ap.add_argument("--iters", type=int, default=3)
    ap.add_argument("--threads", type=int, default=torch.get_num_threads())
    ap.add_argument("--warmup", type=int, default=4,
                    help="unrecorded quickstart iterations first (each env parses every scene it meets once)")
    ap.add_argument("--skip_paper", action="store_true", help="only the quickstart row")
    ap.add_argument("--skip_quickstart", action="store_true", help="only the paper rows")
    ap.add_argument("--paper_envs", type=int, default=4, help="envs of the paper rows (configs/ai2thor.yaml trains 12)")
    ap.add_argument("--paper_steps", type=int, default=8, help="rollout steps of the paper rows (configs/ai2thor.yaml: 50)")
    ap.add_argument("--paper_models", nargs="+", default=["mamba:window", "mamba:stream", "transformer:window"],
                    help="paper rows as sequence_model:memory_mode")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    qs = yaml.safe_load(open("configs/quickstart.yaml"))["model"]
    a = qs["algo"]
    rows = []
    if not args.skip_quickstart:
        rows += bench(f"quickstart ({a['num_envs']} envs × {a['rollout_steps']} steps)", ModelConfig(**qs["config"]),
                      args.data_dir, a["num_envs"], a["rollout_steps"], args.iters,
                      dagger_replay=a.get("dagger_replay", 0), warmup=args.warmup)
    if not args.skip_paper:
        envs, steps = args.paper_envs, args.paper_steps
        for spec in args.paper_models:
            seq, mode = spec.split(":")
            cfg = ModelConfig(sequence_model=seq, memory_mode=mode)  # paper size: d 256, T 35, LSTM 2×512
            rows += bench(f"paper {seq} {mode} ({envs} envs × {steps} steps)", cfg, args.data_dir, envs, steps,
                          max(1, args.iters - 1))
    load = os.getloadavg()[0]
    print(f"\ntorch {torch.__version__}, {args.threads} thread(s), load average {load:.2f}, CPU, data {args.data_dir}; "
          f"MKL dispatch {gmn.mkl_dispatch.status()}\n")
    print("| config | params (M) | env steps/s (rollout + update) | rollout only (steps/s) | update (s) |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['name']} | {r['params_M']:.2f} | {r['sps']:.1f} | {r['rollout_sps']:.1f} | {r['update_s']:.2f} |")


if __name__ == "__main__":
    main()
