"""Where the exported policy step spends its time, op by op: onnxruntime's own profiler.

    python scripts/profile_onnx_step.py [--memory_mode stream] [--quantize all] [--steps 200] [--threads 1]

Builds the paper-size policy (``ModelConfig()`` with ``--memory_mode``; random weights), writes
``policy.onnx`` with ``gmn export``'s own ``export_policy`` (and ``--quantize``'s int8 rewrite), runs
``--steps`` steady-state steps (full memory, ``gmn.models.info.steady_state``) in one onnxruntime
session with profiling on, and prints the kernel time per step by op type and the slowest nodes.
Kernel time excludes onnxruntime's per-run overhead (input binding, output allocation), so the
total is a little below ``scripts/bench_latency.py``'s step time.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import gmn  # noqa: F401  first, before torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gmn.export.onnx_export import QUANTIZE, _quantize_dynamic, export_policy  # noqa: E402
from gmn.models.build import build_policy  # noqa: E402
from gmn.models.config import ModelConfig  # noqa: E402
from gmn.models.info import steady_state  # noqa: E402
from gmn.observation import OBS_KEYS  # noqa: E402


def kernel_times(config: ModelConfig, quantize: str | None, steps: int, threads: int):
    """Export a random policy of ``config``, run ``steps`` steady-state steps with onnxruntime's profiler.

    Returns (by_op, calls, by_node): kernel microseconds per op type, node runs per op type, and
    kernel microseconds per node name, all summed over the ``steps`` runs.
    """
    import onnxruntime as ort

    torch.manual_seed(0)
    policy = build_policy(config).eval()
    obs, state = steady_state(policy, 1)
    with tempfile.TemporaryDirectory() as tmp:
        path, entries, _ = export_policy(policy, Path(tmp))
        if quantize is not None:
            _quantize_dynamic(path, QUANTIZE[quantize], reduce_range=True)  # as gmn export --quantize
        so = ort.SessionOptions()
        so.intra_op_num_threads, so.inter_op_num_threads = threads, 1
        so.enable_profiling, so.profile_file_prefix = True, os.path.join(tmp, "profile")
        sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
        inputs = {i.name for i in sess.get_inputs()}
        feed = {k: obs[k].numpy() for k in OBS_KEYS if k in inputs}
        for entry in entries:  # the state as the edge runtime feeds it
            if entry["input"] in inputs:
                feed[entry["input"]] = getattr(state, entry["name"]).numpy().astype(np.float32)
        for _ in range(steps):
            sess.run(None, feed)
        with open(sess.end_profiling()) as f:
            events = json.load(f)
    by_op, calls, by_node = collections.Counter(), collections.Counter(), collections.Counter()
    for e in events:
        if e.get("cat") == "Node" and e["name"].endswith("_kernel_time"):
            op = e["args"].get("op_name")
            by_op[op] += e["dur"]
            calls[op] += 1
            by_node[e["name"][: -len("_kernel_time")]] += e["dur"]
    return by_op, calls, by_node


def profile(memory_mode: str, quantize: str | None, steps: int, threads: int, top: int) -> None:
    by_op, calls, by_node = kernel_times(ModelConfig(memory_mode=memory_mode), quantize, steps, threads)
    total = sum(by_op.values())
    label = f"{memory_mode}, {'float32' if quantize is None else '--quantize ' + quantize}, {threads} thread(s)"
    print(f"\n{label}: kernel time {total / steps / 1e3:.2f} ms per step, "
          f"{sum(calls.values()) / steps:.0f} nodes per step; load average {os.getloadavg()[0]:.2f}\n")
    print("| op type | ms per step | share | nodes per step |")
    print("|---|---|---|---|")
    for op, t in by_op.most_common(top):
        print(f"| {op} | {t / steps / 1e3:.3f} | {t / total:.0%} | {calls[op] / steps:.0f} |")
    print("\n| slowest nodes | ms per step |")
    print("|---|---|")
    for name, t in by_node.most_common(top // 2):
        print(f"| `{name}` | {t / steps / 1e3:.3f} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--memory_mode", default="stream", choices=["stream", "window", "write_back"])
    p.add_argument("--quantize", default=None, choices=[None, *QUANTIZE], help="int8 export as gmn export --quantize")
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--top", type=int, default=16, help="rows of the op-type table")
    args = p.parse_args()
    import logging

    logging.getLogger().setLevel(logging.ERROR)  # onnxruntime.quantization's pre-processing hint
    profile(args.memory_mode, args.quantize, args.steps, args.threads, args.top)


if __name__ == "__main__":
    main()
