"""The fused selective scan: the vectorised build against the scalar build it replaced, side by side.

    python scripts/bench_scan.py [--data_dir data/quickstart] [--iters 5] [--threads 1]

Until 2026-12-21 the kernel was compiled without ``-fno-trapping-math``; gcc then kept the clamp
of ``exp_neg`` as a branch and vectorised none of the token loops (``-fopt-info-vec``: "control
flow in loop"), so every (token, state, channel) element ran scalar. This script builds both (the
current flags, and the same flags without ``-fno-trapping-math``) and alternates them call by call
on the same inputs, so load drifts hit both:

- the kernel alone at the sizes the framework calls it with (ms per call, min over ``--iters``);
- the quickstart's whole training iteration (rollout + DAgger update with one replay, as `gmn fit`
  runs it; ``scripts/bench_train.py``'s runner) in env steps/s, median over ``--iters``.

Prints a table with the load average (docs/training.md, *Throughput*).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import time
from pathlib import Path

import gmn  # noqa: F401  first, before torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)
import torch
import yaml

from gmn.models import selective_scan as fused
from gmn.models.config import ModelConfig

SHAPES = {  # name: (sequences, length, d_state, d_inner, backward too)
    "node scan, quickstart update (256 graphs × 22 nodes, d_inner 128), fwd + bwd": (256, 22, 16, 128, True),
    "stream memory, quickstart update (16 envs × 22 tracks, 16 steps), fwd + bwd": (352, 16, 16, 128, True),
    "rollout step, quickstart (16 envs × 22 tracks, 1 token), fwd": (352, 1, 16, 128, False),
    "window rescan, paper size (22 tracks × T 35, d_inner 512), fwd": (22, 35, 16, 512, False),
}


def build(flags: list[str]):
    """Load the kernel compiled with ``flags`` (cached by source + flags, as ``available()`` does)."""
    saved, fused._FLAGS = fused._FLAGS, flags
    try:
        return fused._build()
    finally:
        fused._FLAGS = saved


def kernel_rows(libs: dict, iters: int) -> list[tuple[str, dict]]:
    g = torch.Generator().manual_seed(0)
    rows = []
    for name, (b, length, s, d, grad) in SHAPES.items():
        ts = [torch.randn(b, length, d, generator=g), torch.rand(b, length, d, generator=g) * 0.1,
              -torch.rand(s, d, generator=g) * 16, torch.randn(b, length, s, generator=g),
              torch.randn(b, length, s, generator=g)]
        best = {k: float("inf") for k in libs}
        for _ in range(iters):
            for k, lib in libs.items():
                fused._lib = lib
                xs = [t.detach().requires_grad_(grad) for t in ts]
                t0 = time.perf_counter()
                y, h = fused.selective_scan(*xs)
                if grad:
                    (y.sum() + h.sum()).backward()
                best[k] = min(best[k], (time.perf_counter() - t0) * 1e3)
        rows.append((name, best))
    return rows


def training_row(libs: dict, data_dir: str, iters: int) -> dict:
    spec = importlib.util.spec_from_file_location("bench_train", Path(__file__).with_name("bench_train.py"))
    bt = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bt)
    qs = yaml.safe_load(open("configs/quickstart.yaml"))["model"]
    a = qs["algo"]
    runners = {k: bt._Runner(ModelConfig(**qs["config"]), data_dir, a["num_envs"], a["rollout_steps"], old=False,
                             dagger_replay=a.get("dagger_replay", 0)) for k in libs}
    for i in range(iters + 2):  # two warm-up iterations (scene parsing, allocators)
        for k, r in runners.items():
            fused._lib = libs[k]
            r.iteration(record=i >= 2)
    return {k: r.per / statistics.median(r.times) for k, r in runners.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data_dir", default="data/quickstart")
    ap.add_argument("--iters", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--skip_training", action="store_true", help="only the kernel rows")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if not fused.available():
        raise SystemExit("bench_scan: the fused scan cannot be built here (no C compiler, or GMN_FUSED_SCAN=0)")
    libs = {"scalar (old flags)": build([f for f in fused._FLAGS if f != "-fno-trapping-math"]),
            "vectorised (now)": build(fused._FLAGS)}
    rows = kernel_rows(libs, args.iters)
    train = None if args.skip_training else training_row(libs, args.data_dir, args.iters)
    old, new = libs
    print(f"\ntorch {torch.__version__}, {args.threads} thread(s), load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}, CC {os.environ.get('CC', 'cc')}\n")
    print(f"| what | {old} | {new} | speed-up |")
    print("|---|---|---|---|")
    for name, t in rows:
        print(f"| {name} (ms) | {t[old]:.2f} | {t[new]:.2f} | {t[old] / t[new]:.1f}× |")
    if train:
        print(f"| quickstart training iteration, rollout + DAgger update (env steps/s) | {train[old]:.0f} | "
              f"{train[new]:.0f} | {train[new] / train[old]:.2f}× |")


if __name__ == "__main__":
    main()
