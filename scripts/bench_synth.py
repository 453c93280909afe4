"""Benchmark generation side by side: the ResNet-18 trunk's runtime, or the number of worker processes.

    python scripts/bench_synth.py [--compare runtime|workers] [--rooms kitchen,bedroom] [--room_size 2.0,3.0]
                                  [--scenes_per_type 1] [--reps 2] [--threads 2]

``--compare runtime`` generates the same rooms (seed 0) with ``gmn data synth --runtime torch`` and
``--runtime onnxruntime`` in this process; ``--compare workers`` with ``--workers 1`` (this process,
``--threads`` ResNet threads) and ``--workers <threads>`` (1-thread spawned workers). The two
alternate ``--reps`` times so load drifts hit both; then the feature maps of the two are compared.
Prints per rep the ResNet time (trunk + ROI features) and the render time, summed over scenes (with
workers they overlap), the whole generation's wall, and the load average (docs/benchmark.md,
*Runtime* and *Workers*).
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
import gmn  # noqa: F401  first, before torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)
import torch

from gmn.envs.synth.generate import synth


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--compare", choices=("runtime", "workers"), default="runtime")
    ap.add_argument("--rooms", default="kitchen,bedroom")
    ap.add_argument("--scenes_per_type", type=int, default=1)
    ap.add_argument("--room_size", default="2.0,3.0")
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    rooms = args.rooms.split(",")
    size = tuple(float(v) for v in args.room_size.split(","))
    tmp = Path(tempfile.mkdtemp(prefix="bench_synth."))
    rows = []
    try:
        if args.compare == "runtime":
            arms = {"torch": {"runtime": "torch", "workers": 1}, "onnxruntime": {"runtime": "onnxruntime", "workers": 1}}
        else:
            arms = {"1 worker": {"workers": 1}, f"{args.threads} workers": {"workers": args.threads}}
        for rep in range(args.reps):
            for i, (name, kw) in enumerate(arms.items()):
                out = tmp / str(i)
                shutil.rmtree(out, ignore_errors=True)
                t0 = time.perf_counter()
                st = synth(str(out), scenes_per_type=args.scenes_per_type, room_types=rooms, room_size=size,
                           images=False, progress=False, **kw)
                rows.append((rep, name, sum(s["states"] for s in st), sum(s["net_s"] for s in st),
                             sum(s["render_s"] for s in st), time.perf_counter() - t0))
        worst = 0.0
        for scene in sorted(p.name for p in (tmp / "0").iterdir() if p.is_dir()):
            with h5py.File(tmp / "0" / scene / "resnet18_featuremap.hdf5") as a, \
                 h5py.File(tmp / "1" / scene / "resnet18_featuremap.hdf5") as b:
                worst = max(worst, max(float(np.abs(a[k][()] - b[k][()]).max() / np.abs(a[k][()]).max()) for k in a))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"rooms {rooms}, side {size} m, {args.threads} thread(s), load average {os.getloadavg()[0]:.2f} "
          f"(at the end)\n")
    print(f"| rep | {args.compare} | states | ResNet (s) | render (s) | whole (s) |")
    print("|---|---|---|---|---|---|")
    for rep, runtime, n, net, render, whole in rows:
        print(f"| {rep} | {runtime} | {n} | {net:.1f} | {render:.1f} | {whole:.1f} |")
    a, b = arms
    print(f"\nfeature maps, {b} vs {a}: max |diff| / max |{a}| = {worst:.2e}")


if __name__ == "__main__":
    main()
