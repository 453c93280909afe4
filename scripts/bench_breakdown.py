"""Where the exported paper-size ``stream`` step spends its time: the step with parts of the encoder
switched off (the ablation switches of ``ModelConfig``), float32 and int8-LSTM exports, onnxruntime on
one thread (``--quantize lstm`` / ``all`` exports beside float32), calls of all variants interleaved so the ratios come from one run on a noisy machine.

    nice -n 10 .venv/bin/python scripts/bench_breakdown.py [--calls 200]

Each variant is built at the paper's size with random weights, exported with ``gmn export``'s own
``export`` and fed a steady-state (full memory) input.
"cost" is the variant's time minus the next smaller one's: what that part of the model costs.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

KINDS = (("float32", None), ("int8 LSTM", "lstm"), ("int8 all", "all"))  # gmn export --quantize

VARIANTS = [  # (name, ModelConfig overrides), largest first
    ("full (LS + GS + TS)", {}),
    ("TS off (no temporal scan)", {"temporal_scan": False}),
    ("TS, GS off (LS only)", {"temporal_scan": False, "global_scan": False}),
    ("no graph (V + action -> LSTM)", {"graph": False}),
]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--calls", type=int, default=200, help="timed calls per model")
    args = p.parse_args()

    from bench_latency import save_checkpoint, timed_interleaved
    from gmn.export.onnx_export import export
    from gmn.models.config import ModelConfig
    from gmn.models.info import steady_state
    from gmn.models.checkpoint import load_policy_from_checkpoint
    from gmn_edge.model import EdgeModel

    load_before = os.getloadavg()
    work = Path(tempfile.mkdtemp(prefix="gmn_breakdown_"))
    fns = {}  # (variant, kind) -> step fn
    for i, (name, delta) in enumerate(VARIANTS):
        ckpt = work / f"v{i}.ckpt"
        save_checkpoint(ckpt, ModelConfig(memory_mode="stream", **delta))
        policy, _ = load_policy_from_checkpoint(ckpt)
        obs, state = steady_state(policy, 1)
        np_obs = {k: v.numpy() for k, v in obs.items()}
        np_state = {k: v.numpy() for k, v in state.to_dict().items()}
        for kind, quantize in KINDS:
            out = work / f"v{i}_{kind.replace(' ', '_')}"
            export(str(ckpt), str(out), resnet=False, verify=False, quantize=quantize)
            runner = EdgeModel(out, threads=1, perception=False).policy
            fns[(name, kind)] = lambda r=runner, o=np_obs, s=np_state: r.step(o, s)
    # one call per model per round: every call finds its weights cold, but the ratios come from one run
    med = {k: t[0] for k, t in timed_interleaved(fns, 10, 1, args.calls).items()}
    load_after = os.getloadavg()

    print(f"\n# paper size, stream, onnxruntime {__import__('onnxruntime').__version__}, 1 thread, "
          f"median of {args.calls} interleaved calls; load average before "
          f"{'/'.join(f'{x:.1f}' for x in load_before)}, after {'/'.join(f'{x:.1f}' for x in load_after)}\n")
    print("| variant | " + " | ".join(f"{k} (ms) | cost" for k, _ in KINDS) + " |")
    print("|---|" + "---|---|" * len(KINDS))
    names = [n for n, _ in VARIANTS]
    for i, n in enumerate(names):
        cells = []
        for kind, _ in KINDS:
            t = med[(n, kind)]
            cost = t - med[(names[i + 1], kind)] if i + 1 < len(names) else t
            cells += [f"{t:.2f}", f"{cost:.2f}"]
        print(f"| {n} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
