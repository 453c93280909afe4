"""In-process A/B of the training step before and after Mamba's fused training passes (2026-12-25):
one process, the two variants alternating iteration by iteration on their own runners (so load
drifts hit both).

    python docs/results/fused_training/ab.py [--threads 2] [--iters 8] [--rows quickstart paper:mamba:stream:4x8 ...]

*before* = ``Mamba.scan``'s previous training path: the conv, SiLU, softplus, D skip and gate as
PyTorch ops around the fused selective scan (``method="fused"``, what ``"auto"`` chose before; the
no-grad rollout keeps the fused inference passes either way);
*after* = this checkout's ``Mamba._scan_fused`` (in the update ``selective_scan.conv_silu_train``
and ``mamba_inner_train``, fused passes with their own backward). Rows: the quickstart's DAgger step
(16 envs × 16 steps, one replay) and paper-size A2C steps at E envs × L steps
(``scripts/bench_train.py``'s runner); ``paper:transformer:window:...`` has no Mamba block, so its
two columns measure the noise. Prints a Markdown table with the load average (docs/training.md,
*Throughput*).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import gmn  # noqa: F401  first, before torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)
import torch
import yaml

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "scripts"))

from bench_train import _Runner, print_ab_table, scan_before_fused_training  # noqa: E402

from gmn.models import selective_scan  # noqa: E402
from gmn.models.config import ModelConfig  # noqa: E402
from gmn.models.mamba import Mamba  # noqa: E402


_SCAN_FUSED = Mamba._scan_fused


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--iters", type=int, default=8, help="recorded iterations per variant (after one warm-up)")
    ap.add_argument("--rows", nargs="+", default=["quickstart", "paper:mamba:stream:4x8", "paper:mamba:window:4x8",
                                                  "paper:transformer:window:4x8"])
    ap.add_argument("--data_dir", default="data/quickstart")
    args = ap.parse_args()
    if not selective_scan.available():
        raise SystemExit("the fused scan could not be built (a C compiler is needed)")
    torch.set_num_threads(args.threads)
    load_before = os.getloadavg()
    variants = {"before": scan_before_fused_training(_SCAN_FUSED), "after": _SCAN_FUSED}
    rows = []
    for name in args.rows:
        if name == "quickstart":
            qs = yaml.safe_load(open(ROOT / "configs/quickstart.yaml"))["model"]
            config, envs, steps, replay = ModelConfig(**qs["config"]), 16, 16, qs["algo"]["dagger_replay"]
            label = f"quickstart DAgger step (16 envs × 16 steps, {replay} replay)"
        else:
            _, model, mode, shape = name.split(":")
            envs, steps = map(int, shape.split("x"))
            config, replay = ModelConfig(sequence_model=model, memory_mode=mode), None
            label = f"paper {model} {mode} A2C step ({envs} envs × {steps} steps)"
        runners = {k: _Runner(config, args.data_dir, envs, steps, old=False, dagger_replay=replay) for k in variants}
        iters = args.iters if envs * steps <= 256 else max(2, args.iters // 4)
        for i in range(iters + 1):
            for k, runner in runners.items():
                Mamba._scan_fused = variants[k]
                runner.iteration(record=i >= 1)
        Mamba._scan_fused = variants["after"]
        rows.append((label, {k: r.row(k) for k, r in runners.items()}, iters))
    print_ab_table(rows, args.threads, load_before)


if __name__ == "__main__":
    main()
