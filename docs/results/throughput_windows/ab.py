"""In-process A/B of the training update before and after 2026-12-24 (latest): one process, the two
variants alternating iteration by iteration on their own runners (so load drifts hit both).

    python docs/results/throughput_windows/ab.py [--threads 2] [--iters 8] [--rows quickstart paper:stream:4x8 paper:stream:12x50]

*before* = 6d14f81's fused-scan module (library and wrappers) and its ``forward_sequence`` / ``_temporal_sequence``
(every step's memory reset, pushed and stacked: (L·B, N, T, d), then ``TargetAttention.forward``),
both read from git; *after* = this checkout's (the backward keeps the recompute's decays;
the stream memory read as windows of one sequence, ``TargetAttention.forward_windows``). Rows:
the quickstart's DAgger step (16 envs × 16 steps, one replay) and the paper-size stream model's
A2C step at E envs × L steps (``scripts/bench_train.py``'s runner). Both sides train Mamba as it
was then (``bench_train.scan_before_fused_training``: the fused training passes came later). Prints
a Markdown table with the load average (docs/training.md, *Throughput*).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import gmn  # noqa: F401  first, before torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)
import torch
import yaml

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "scripts"))

from bench_train import _Runner, print_ab_table, scan_before_fused_training  # noqa: E402

from gmn.models import mamba as mamba_module  # noqa: E402
from gmn.models import policy as policy_module  # noqa: E402
from gmn.models import selective_scan  # noqa: E402
from gmn.models.config import ModelConfig  # noqa: E402

BEFORE = "6d14f81"


def module_before(path: str, tmp: Path):
    """The module at ``path`` as of 6d14f81, loaded from git beside the current one."""
    src = subprocess.run(["git", "show", f"{BEFORE}:{path}"], cwd=ROOT, check=True, capture_output=True, text=True).stdout
    name = Path(path).stem + "_before"
    (tmp / f"{name}.py").write_text(src)
    spec = importlib.util.spec_from_file_location(name, tmp / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def old_scan_module(tmp: Path):
    """6d14f81's fused-scan module (its own C source, compiled into the kernel cache, and the wrappers
    that match it)."""
    module = module_before("gmn/models/selective_scan.py", tmp)
    if not (module.available() and selective_scan.available()):
        raise SystemExit("the fused scan could not be built (a C compiler is needed)")
    return module


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--iters", type=int, default=8, help="recorded iterations per variant (after one warm-up)")
    ap.add_argument("--rows", nargs="+", default=["quickstart", "paper:stream:4x8", "paper:stream:12x50"])
    ap.add_argument("--data_dir", default="data/quickstart")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    load_before = os.getloadavg()
    cls = policy_module.GraphMambaNavPolicy
    with tempfile.TemporaryDirectory() as tmp:
        libs = {"before": old_scan_module(Path(tmp)), "after": selective_scan}
        old_cls = module_before("gmn/models/policy.py", Path(tmp)).GraphMambaNavPolicy
    # 6d14f81's replay: its forward_sequence and _temporal_sequence (which stacks every step's memory)
    methods = {"before": (old_cls.forward_sequence, old_cls._temporal_sequence),
               "after": (cls.forward_sequence, cls._temporal_sequence)}
    # Mamba's training path as both sides had it (the fused training passes came later, 2026-12-25)
    scan_fused = mamba_module.Mamba._scan_fused
    mamba_module.Mamba._scan_fused = scan_before_fused_training(scan_fused)
    rows = []
    for name in args.rows:
        if name == "quickstart":
            qs = yaml.safe_load(open(ROOT / "configs/quickstart.yaml"))["model"]
            config, envs, steps, replay = ModelConfig(**qs["config"]), 16, 16, qs["algo"]["dagger_replay"]
            label = f"quickstart DAgger step (16 envs × 16 steps, {replay} replay)"
        else:
            _, mode, shape = name.split(":")
            envs, steps = map(int, shape.split("x"))
            config, replay = ModelConfig(memory_mode=mode), None
            label = f"paper {mode} A2C step ({envs} envs × {steps} steps)"
        runners = {k: _Runner(config, args.data_dir, envs, steps, old=False, dagger_replay=replay) for k in libs}
        iters = args.iters if envs * steps <= 256 else max(2, args.iters // 4)
        for i in range(iters + 1):
            for k, runner in runners.items():
                mamba_module.fused_scan = libs[k]
                cls.forward_sequence, cls._temporal_sequence = methods[k]
                runner.replay = runner.policy.forward_sequence  # the A2C rows bound it at construction
                runner.iteration(record=i >= 1)
        rows.append((label, {k: r.row(k) for k, r in runners.items()}, iters))
    mamba_module.Mamba._scan_fused, mamba_module.fused_scan = scan_fused, selective_scan
    print_ab_table(rows, args.threads, load_before)


if __name__ == "__main__":
    main()
