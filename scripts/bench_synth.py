"""Benchmark generation: the ResNet-18 trunk in torch (eager fp32) against onnxruntime, side by side.

    python scripts/bench_synth.py [--rooms kitchen,bedroom] [--room_size 2.0,3.0] [--reps 2] [--threads 2]

Generates the same rooms (seed 0) with ``gmn data synth --runtime torch`` and ``--runtime onnxruntime``,
alternating the two ``--reps`` times so load drifts hit both, then checks that the two feature maps agree.
Prints per rep the ResNet time (trunk + ROI features), the render time and the whole generation, with
the load average (docs/benchmark.md, *Runtime*).
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from pathlib import Path

import h5py
import numpy as np
import torch

from gmn.envs.synth.generate import synth


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rooms", default="kitchen,bedroom")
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
        for rep in range(args.reps):
            for runtime in ("torch", "onnxruntime"):
                out = tmp / runtime
                shutil.rmtree(out, ignore_errors=True)
                st = synth(str(out), scenes_per_type=1, room_types=rooms, room_size=size, images=False,
                           progress=False, runtime=runtime)
                rows.append((rep, runtime, sum(s["states"] for s in st), sum(s["net_s"] for s in st),
                             sum(s["render_s"] for s in st), sum(s["seconds"] for s in st)))
        worst = 0.0
        for scene in sorted(p.name for p in (tmp / "torch").iterdir() if p.is_dir()):
            with h5py.File(tmp / "torch" / scene / "resnet18_featuremap.hdf5") as a, \
                 h5py.File(tmp / "onnxruntime" / scene / "resnet18_featuremap.hdf5") as b:
                worst = max(worst, max(float(np.abs(a[k][()] - b[k][()]).max() / np.abs(a[k][()]).max()) for k in a))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"rooms {rooms}, side {size} m, {args.threads} thread(s), load average {os.getloadavg()[0]:.2f} "
          f"(at the end)\n")
    print("| rep | runtime | states | ResNet (s) | render (s) | whole (s) |")
    print("|---|---|---|---|---|---|")
    for rep, runtime, n, net, render, whole in rows:
        print(f"| {rep} | {runtime} | {n} | {net:.1f} | {render:.1f} | {whole:.1f} |")
    print(f"\nfeature maps, onnxruntime vs torch: max |diff| / max |torch| = {worst:.2e}")


if __name__ == "__main__":
    main()
