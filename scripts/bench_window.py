"""The eager policy step at paper size (Table I's setting): Mamba window and stream memory, each with
Mamba's fused inference passes off (old) and on (new), beside the Transformer variant, one run.

    python scripts/bench_window.py [--batches 1 12] [--threads 2] [--rounds 7] [--steps 10]

*old* is Mamba's PyTorch path around the fused recurrence (conv, SiLU, softplus, D skip and z gate
as separate tensor ops), the recurrence split over Python threads; *new* is what ``torch.no_grad()``
inference runs now: two fused C passes (``gmn.models.selective_scan.conv_silu`` and ``mamba_inner``)
on torch's own OpenMP team (docs/training.md, *Throughput*).
Every variant is built at ``configs/ai2thor.yaml``'s size with random weights and fed a steady-state
(full memory) input, as ``gmn complexity`` does; the variants take their rounds of ``--steps`` steps
in turn, so a change of load hits them alike. Prints per batch size the median step time over the
rounds, [min–max] of the rounds, steps/s and the ratio to the Transformer, with the load average.
Batch 12 is the paper config's rollout batch (12 envs).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import gmn  # noqa: F401  first, before torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gmn.models import selective_scan as fused  # noqa: E402
from gmn.models.build import build_policy  # noqa: E402
from gmn.models.info import load_model_config, steady_state  # noqa: E402
from gmn.models.mamba import Mamba  # noqa: E402

VARIANTS = [  # (name, sequence_model, memory_mode, fused inference)
    ("Transformer, window", "transformer", "window", None),
    ("Mamba window, old", "mamba", "window", False),
    ("Mamba window, new", "mamba", "window", True),
    ("Mamba stream, old", "mamba", "stream", False),
    ("Mamba stream, new", "mamba", "stream", True),
]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default=str(ROOT / "configs" / "ai2thor.yaml"))
    p.add_argument("--memory_length", type=int, default=35)
    p.add_argument("--batches", type=int, nargs="+", default=[1, 12])
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--steps", type=int, default=10, help="timed steps per round")
    args = p.parse_args()
    if not fused.available():
        raise SystemExit("bench_window: the fused kernels cannot be built here (no C compiler, or GMN_FUSED_SCAN=0)")
    torch.set_num_threads(args.threads)
    base = load_model_config(args.config)
    fused_ok, omp, scan_fused = Mamba._fused_inference_ok, fused._omp, Mamba._scan_fused
    old_scan = lambda self, x, state, valid, keep: Mamba.scan(self, x, state, valid, keep=keep, method="fused")  # noqa: E731
    load_before = os.getloadavg()
    tables = []
    for batch in args.batches:
        runs = {}
        for name, model, mode, _ in VARIANTS:
            policy = build_policy(replace(base, memory_length=args.memory_length, sequence_model=model,
                                          memory_mode=mode)).eval()
            obs, state = steady_state(policy, batch)
            runs[name] = [policy, obs, state]
        action = torch.zeros(batch, dtype=torch.long)
        times = {name: [] for name in runs}
        with torch.no_grad():
            for r in range(args.rounds + 1):  # round 0 warms up
                for name, _, _, on in VARIANTS:
                    Mamba._fused_inference_ok = fused_ok if on in (None, True) else (lambda self, x: False)
                    Mamba._scan_fused = scan_fused if on in (None, True) else old_scan  # the window rescan
                    fused._omp = omp and on in (None, True)
                    policy, obs, state = runs[name]
                    t0 = time.perf_counter()
                    for _ in range(args.steps):
                        _, _, state = policy.step(obs, state)
                        state = state.with_action(action)
                    dt = (time.perf_counter() - t0) / args.steps
                    runs[name][2] = state
                    if r:
                        times[name].append(dt * 1e3)
        Mamba._fused_inference_ok, fused._omp, Mamba._scan_fused = fused_ok, omp, scan_fused
        ref = statistics.median(times["Transformer, window"])
        lines = [f"batch {batch}, {args.threads} thread(s), T = {args.memory_length}, {args.rounds} rounds × "
                 f"{args.steps} steps:", "",
                 "| variant | ms / step, median [min–max] | steps/s | × Transformer |", "|---|---|---|---|"]
        for name in runs:
            med = statistics.median(times[name])
            lines.append(f"| {name} | {med:.1f} [{min(times[name]):.1f}–{max(times[name]):.1f}] | "
                         f"{batch * 1e3 / med:.1f} | {ref / med:.2f} |")
        tables.append("\n".join(lines))
    print("\n\n".join(tables))
    la, lb = load_before, os.getloadavg()
    print(f"\nload average before {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}, after {lb[0]:.2f} {lb[1]:.2f} {lb[2]:.2f}; "
          f"torch {torch.__version__}, {os.cpu_count()} CPUs, kernels on torch's OpenMP team: {omp}")


if __name__ == "__main__":
    main()
