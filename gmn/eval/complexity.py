"""``gmn complexity``: paper Table I — params, GFLOPs per step, peak memory and steps/s.

The Mamba model and the Transformer variant (Transformer layers in place of MambaNode and
MambaTime) are built from the same config at the same T and measured on the current device, which
the table names. What is measured, per variant, for one policy ``step`` at batch 1 (or
``batch_size``: a training batch of envs) in the steady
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
import statistics
import time
import weakref
from dataclasses import replace
from pathlib import Path
from typing import Optional

import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_leaves

from gmn import mkl_dispatch, native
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
    cpu = native.cpuinfo_value("model name") or platform.processor() or platform.machine()
    # the CPU's float32 products depend on MKL's code path (gmn.mkl_dispatch; docs/training.md)
    return f"CPU {cpu}, {torch.get_num_threads()} threads; MKL dispatch {mkl_dispatch.status()}"


class _Variant:
    """One configured policy in the steady state, stepped at ``batch_size`` (``measure_variants``)."""

    def __init__(self, config: ModelConfig, device: torch.device, batch_size: int = 1):
        from gmn.models.build import build_policy
        from gmn.models.info import count_parameters, steady_state, step_flops

        self.config, self.device = config, device
        policy = build_policy(config).eval()
        self.params = count_parameters(policy)["trainable"]
        self.flops = step_flops(policy)  # on CPU: FLOPs do not depend on the device
        self.policy = policy.to(device)
        obs, state = steady_state(policy, batch_size)
        self.obs = {k: v.to(device) for k, v in obs.items()}
        self.state = type(state)(*[t.to(device) for t in state])
        self.action = torch.zeros(batch_size, dtype=torch.long, device=device)

    def run(self, n: int) -> None:
        s = self.state
        for _ in range(n):
            _, _, s = self.policy.step(self.obs, s)
            s = s.with_action(self.action)
        self.state = s

    def timed(self, n: int) -> float:
        """Seconds for n steps."""
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
        t0 = time.perf_counter()
        self.run(n)
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
        return time.perf_counter() - t0

    def peak_memory(self) -> tuple[int, str]:
        """Peak bytes over two steps (the second frees the first's outputs, as in an episode)."""
        if self.device.type == "cuda":
            torch.cuda.reset_peak_memory_stats(self.device)
            self.run(2)
            return torch.cuda.max_memory_allocated(self.device), "torch.cuda.max_memory_allocated"
        static = _tensors(list(self.policy.parameters()) + list(self.policy.buffers())) + _tensors(self.obs)
        tracker = LiveTensorBytes(static + _tensors(self.state))
        with tracker:
            self.run(2)
        return (_nbytes(static) + _nbytes(_tensors(self.state)) + tracker.peak,
                "weights + inputs + state + peak live activations (dispatch-mode tracking)")


def measure_variants(configs: list[ModelConfig], device: torch.device, steps: int = 30, warmup: int = 5,
                     rounds: int = 5, batch_size: int = 1) -> list[dict]:
    """Params, FLOPs per step, peak memory (bytes) and steps/s of each configured policy, stepped at
    ``batch_size`` (steps/s counts env steps: batch_size per policy step; FLOPs are per batch-1 step).

    The variants take ``rounds`` rounds of ``steps`` timed steps in turn (after ``warmup`` untimed
    steps each), so a change of load hits them alike; steps/s is the median round's, with the
    slowest and fastest rounds beside it. *Why*: timed one after another, the variants of one
    table differed by ±20 % between runs on a shared 2-core host (docs/evaluation.md, *Complexity*)."""
    variants = [_Variant(c, device, batch_size) for c in configs]
    with torch.no_grad():
        for v in variants:
            v.run(warmup)
        times: list[list[float]] = [[] for _ in variants]
        for _ in range(rounds):
            for v, ts in zip(variants, times):
                ts.append(v.timed(steps))
        rows = []
        for v, ts in zip(variants, times):
            peak, method = v.peak_memory()
            rate = sorted(batch_size * steps / t for t in ts)
            c = v.config
            rows.append({"sequence_model": c.sequence_model, "memory_mode": c.memory_mode, "T": c.memory_length,
                         "num_nodes": v.policy.num_nodes, "params": v.params, "flops": v.flops,
                         "peak_bytes": int(peak), "memory_method": method, "steps_per_s": statistics.median(rate),
                         "steps_per_s_min": rate[0], "steps_per_s_max": rate[-1], "steps": steps, "rounds": rounds,
                         "batch_size": batch_size})
    return rows


VARIANTS = {
    "T{T}-Transformer variant": {"sequence_model": "transformer", "memory_mode": "window"},
    "T{T}-Graph-MambaNav": {"sequence_model": "mamba", "memory_mode": "window"},
    "T{T}-Graph-MambaNav (stream memory)": {"sequence_model": "mamba", "memory_mode": "stream"},
}


def complexity_table(rows: list[dict], device: str) -> str:
    rounds = rows[0].get("rounds", 1) if rows else 1
    timing = (f"steps/s: median of {rounds} interleaved rounds [slowest–fastest]" if rounds > 1 else "steps/s: one round")
    batch = rows[0].get("batch_size", 1) if rows else 1
    per = "batch 1" if batch == 1 else f"batch {batch} (steps/s counts env steps; GFLOPs per batch-1 step)"
    lines = [f"Device: {device}. One policy step, {per}, full memory; perception excluded; {timing}.", "",
             "| Method | Params (M) | GFLOPs / step | Peak memory (MB) | steps/s |", "|---|---|---|---|---|"]
    for r in rows:
        spread = f" [{r['steps_per_s_min']:.1f}–{r['steps_per_s_max']:.1f}]" if r.get("rounds", 1) > 1 else ""
        lines.append(f"| {r['method']} | {r['params'] / 1e6:.2f} | {r['flops'] / 1e9:.3f} | "
                     f"{r['peak_bytes'] / 2**20:.1f} | {r['steps_per_s']:.1f}{spread} |")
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
    rounds: int = 5,
    batch_size: int = 1,
) -> list[dict]:
    """Print (and write) paper Table I for the Mamba model and the Transformer variant at the same T.

    Args:
        config: a LightningCLI YAML (model.config) or a YAML of ModelConfig fields; its sizes are used.
        memory_length: T for both variants (paper: 35).
        device: 'cpu', 'cuda', 'cuda:1', ...; default: cuda when available, else cpu.
        steps: timed steps per variant and round.
        warmup: untimed steps first.
        rounds: timing rounds, the variants in turn; steps/s is the median round's (1: one round).
        batch_size: envs stepped at once (paper Table I: 1; a training batch, e.g. 12, for the rollout rate).
        out: folder for complexity.md / .csv / .json (None: print only).
        stream: also measure the Mamba model with stream memory (O(1) per step, beyond the paper).
    """
    from gmn.eval.run_results import to_csv
    from gmn.models.info import load_model_config

    if steps < 1 or warmup < 0 or rounds < 1 or batch_size < 1:
        raise SystemExit(f"gmn complexity: steps, rounds and batch_size must be >= 1 and warmup >= 0, got "
                         f"steps={steps}, warmup={warmup}, rounds={rounds}, batch_size={batch_size}")
    try:
        base = load_model_config(config)
    except ValueError as e:
        raise SystemExit(f"gmn complexity: {e}") from None
    dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit(f"gmn complexity: device={device!r} but CUDA is not available")
    chosen = [(name, sw) for name, sw in VARIANTS.items() if stream or sw["memory_mode"] != "stream"]
    measured = measure_variants([replace(base, memory_length=memory_length, **sw) for _, sw in chosen], dev,
                                steps=steps, warmup=warmup, rounds=rounds, batch_size=batch_size)
    rows = [{"method": name.format(T=memory_length), **r} for (name, _), r in zip(chosen, measured)]
    text = complexity_table(rows, device_name(dev))
    print(text)
    if out:
        from gmn.io import atomic_write_text

        atomic_write_text(Path(out) / "complexity.md", "### Table I — computational complexity\n\n" + text)
        fieldnames = ["method", "sequence_model", "memory_mode", "T", "num_nodes", "params", "flops", "peak_bytes",
                      "steps_per_s", "steps_per_s_min", "steps_per_s_max", "steps", "rounds", "batch_size", "memory_method"]
        atomic_write_text(Path(out) / "complexity.csv", to_csv(rows, fieldnames))
        atomic_write_text(Path(out) / "complexity.json",
                          json.dumps({"device": device_name(dev), "config": config, "rows": rows}, indent=2))
    return rows
