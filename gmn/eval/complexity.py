"""``gmn complexity``: paper Table I — params, GFLOPs per step, peak memory and steps/s.

The Mamba model and the Transformer variant (Transformer layers in place of MambaNode and
MambaTime) are built from the same config at the same T and measured on the current device, which
the table names. What is measured, per variant, for one policy ``step`` at batch 1 in the steady
state of an episode (every memory slot filled, ``gmn.models.info.steady_state``):

- params: trainable parameters (``gmn.models.info.count_parameters``);
- GFLOPs / step: ``torch.utils.flop_counter`` over one step (matmuls and convolutions,
  ``gmn.models.info.step_flops``); perception (ResNet-18, detector) is excluded for both;
- peak memory: on CUDA ``torch.cuda.max_memory_allocated`` over the timed steps (weights, state,
  activations). On CPU torch has no allocator statistics, so the peak of live tensor bytes is
  tracked with a dispatch mode (every op output's storage counted until its last tensor dies)
  plus the weights, inputs and state — the same quantity, measured by hand;
- steps/s: steady-state policy steps per second (the paper's FPS counts whole agent steps
  including perception on its GPU, so absolute numbers differ; the ratio is the comparison).
"""

from __future__ import annotations

import json
import platform
import time
import weakref
from dataclasses import replace
from pathlib import Path
from typing import Optional

import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_leaves

from gmn.models.config import ModelConfig


class LiveTensorBytes(TorchDispatchMode):
    """Peak bytes of tensor storage created by ops run under this mode and still alive.

    Storages of ``static`` tensors (weights, inputs) are never counted. A storage is counted once,
    however many views point to it, and released when its last tracked tensor is garbage collected.
    """

    def __init__(self, static: list[torch.Tensor]):
        super().__init__()
        self.static = {t.untyped_storage().data_ptr() for t in static}
        self.live: dict[int, list[int]] = {}  # storage ptr -> [bytes, tracked tensors]
        self.current = 0
        self.peak = 0

    def _release(self, ptr: int) -> None:
        entry = self.live.get(ptr)
        if entry is None:
            return
        entry[1] -= 1
        if entry[1] == 0:
            self.current -= entry[0]
            del self.live[ptr]

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        out = func(*args, **(kwargs or {}))
        for t in tree_leaves(out):
            if not isinstance(t, torch.Tensor) or t.device.type == "meta":
                continue
            st = t.untyped_storage()
            ptr = st.data_ptr()
            if ptr == 0 or ptr in self.static:
                continue
            if ptr in self.live:
                self.live[ptr][1] += 1
            else:
                self.live[ptr] = [st.nbytes(), 1]
                self.current += st.nbytes()
                self.peak = max(self.peak, self.current)
            weakref.finalize(t, self._release, ptr)
        return out


def _tensors(x) -> list[torch.Tensor]:
    return [t for t in tree_leaves(x) if isinstance(t, torch.Tensor)]


def _nbytes(ts: list[torch.Tensor]) -> int:
    return sum({t.untyped_storage().data_ptr(): t.untyped_storage().nbytes() for t in ts}.values())


def device_name(device: torch.device) -> str:
    if device.type == "cuda":
        return f"{torch.cuda.get_device_name(device)} (CUDA {torch.version.cuda})"
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"CPU {cpu}, {torch.get_num_threads()} threads"


def measure_variant(config: ModelConfig, device: torch.device, steps: int = 30, warmup: int = 5) -> dict:
    """Params, FLOPs per step, peak memory (bytes) and steps/s of one configured policy."""
    from gmn.models.build import build_policy
    from gmn.models.info import count_parameters, steady_state, step_flops

    policy = build_policy(config).eval()
    params = count_parameters(policy)
    flops = step_flops(policy)  # on CPU: FLOPs do not depend on the device
    policy = policy.to(device)
    obs, state = steady_state(policy)
    obs = {k: v.to(device) for k, v in obs.items()}
    state = type(state)(*[t.to(device) for t in state])
    action = torch.zeros(1, dtype=torch.long, device=device)

    def run(n: int, s):
        for _ in range(n):
            _, _, s = policy.step(obs, s)
            s = s.with_action(action)
        return s

    static = _tensors(list(policy.parameters()) + list(policy.buffers())) + _tensors(obs)
    with torch.no_grad():
        s = run(warmup, state)
        if device.type == "cuda":
            torch.cuda.synchronize(device)
            torch.cuda.reset_peak_memory_stats(device)
        t0 = time.perf_counter()
        s = run(steps, s)
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        dt = time.perf_counter() - t0
        if device.type == "cuda":
            peak = torch.cuda.max_memory_allocated(device)
            method = "torch.cuda.max_memory_allocated"
        else:
            tracker = LiveTensorBytes(static + _tensors(s))
            with tracker:
                run(2, s)  # two steps: the second frees the first's outputs, as in an episode
            peak = _nbytes(static) + _nbytes(_tensors(s)) + tracker.peak
            method = "weights + inputs + state + peak live activations (dispatch-mode tracking)"
    return {"sequence_model": config.sequence_model, "memory_mode": config.memory_mode, "T": config.memory_length,
            "num_nodes": policy.num_nodes, "params": params["trainable"], "flops": flops, "peak_bytes": int(peak),
            "memory_method": method, "steps_per_s": steps / dt, "steps": steps}


VARIANTS = {
    "T{T}-Transformer variant": {"sequence_model": "transformer", "memory_mode": "window"},
    "T{T}-Graph-MambaNav": {"sequence_model": "mamba", "memory_mode": "window"},
    "T{T}-Graph-MambaNav (stream memory)": {"sequence_model": "mamba", "memory_mode": "stream"},
}


def complexity_table(rows: list[dict], device: str) -> str:
    lines = [f"Device: {device}. One policy step, batch 1, full memory; perception excluded.", "",
             "| Method | Params (M) | GFLOPs / step | Peak memory (MB) | steps/s |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['method']} | {r['params'] / 1e6:.2f} | {r['flops'] / 1e9:.3f} | "
                     f"{r['peak_bytes'] / 2**20:.1f} | {r['steps_per_s']:.1f} |")
    lines += ["", f"Memory: {rows[0]['memory_method']}." if rows else ""]
    return "\n".join(lines).rstrip() + "\n"


def complexity(
    config: str = "configs/ai2thor.yaml",
    memory_length: int = 35,
    device: Optional[str] = None,
    steps: int = 30,
    warmup: int = 5,
    out: Optional[str] = None,
    stream: bool = True,
) -> list[dict]:
    """Print (and write) paper Table I for the Mamba model and the Transformer variant at the same T.

    Args:
        config: a LightningCLI YAML (model.config) or a YAML of ModelConfig fields; its sizes are used.
        memory_length: T for both variants (paper: 35).
        device: 'cpu', 'cuda', 'cuda:1', ...; default: cuda when available, else cpu.
        steps: timed steps per variant.
        warmup: untimed steps first.
        out: folder for complexity.md / .csv / .json (None: print only).
        stream: also measure the Mamba model with stream memory (O(1) per step, beyond the paper).
    """
    from gmn.eval.run_results import to_csv
    from gmn.models.info import load_model_config

    if steps < 1 or warmup < 0:
        raise SystemExit(f"gmn complexity: steps must be >= 1 and warmup >= 0, got steps={steps}, warmup={warmup}")
    try:
        base = load_model_config(config)
    except ValueError as e:
        raise SystemExit(f"gmn complexity: {e}") from None
    dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit(f"gmn complexity: device={device!r} but CUDA is not available")
    rows = []
    for name, switches in VARIANTS.items():
        if switches["memory_mode"] == "stream" and not stream:
            continue
        cfg = replace(base, memory_length=memory_length, **switches)
        r = measure_variant(cfg, dev, steps=steps, warmup=warmup)
        rows.append({"method": name.format(T=memory_length), **r})
    text = complexity_table(rows, device_name(dev))
    print(text)
    if out:
        from gmn.io import atomic_write_text

        atomic_write_text(Path(out) / "complexity.md", "### Table I — computational complexity\n\n" + text)
        fieldnames = ["method", "sequence_model", "memory_mode", "T", "num_nodes", "params", "flops", "peak_bytes",
                      "steps_per_s", "steps", "memory_method"]
        atomic_write_text(Path(out) / "complexity.csv", to_csv(rows, fieldnames))
        atomic_write_text(Path(out) / "complexity.json",
                          json.dumps({"device": device_name(dev), "config": config, "rows": rows}, indent=2))
    return rows
