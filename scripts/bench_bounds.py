"""What this CPU can do at best: the throughput and latency targets against the work they need.

    python scripts/bench_bounds.py [--data_dir data/quickstart] [--threads 1 2] [--reps 20]

Three measurements, then one table:

1. **The machine's matrix-product rate**: the best of ``--reps`` float32 products in torch
   (oneDNN / MKL) and in onnxruntime (MLAS, one ``MatMul`` node), per thread count, on a
   square 1024³ product (near the CPU's peak) and on the shape that dominates the paper model's
   window step (770 tokens × 256 → 1024: 22 tracks × T 35 through Mamba's in-projection).
   Plus the memory bandwidth (the best copy of a 256 MB tensor, read + write counted).
2. **The work per step** of each model, counted with ``FlopCounterMode`` (matrix products and
   convolutions, 2 FLOPs per multiply-add, as ``gmn model-info``): one ``policy.step`` at batch 1
   with a full memory (Table I's setting), its weight bytes, and for training one real rollout
   (``RolloutCollector`` on ``--data_dir``) plus the update's forward and backward
   (``forward_sequence`` + ``loss.backward()``, twice for the quickstart's DAgger step with one replay)
   — the FLOPs of one training env step.
3. **The bound**: work ÷ the best rate measured in 1 — what an implementation that ran every matrix
   product at that rate and everything else (the scan's recurrence, elementwise work, Python) for
   free would reach. A target beyond its bound cannot be met on this machine by any implementation
   of the same computation; a target within it says how much room the implementation has.

Timings are best-of (an upper bound on the rate), and the load average is printed: on a loaded
host the rates, and so the bounds, come out lower.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import gmn  # noqa: F401  first, before torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)
import torch
import yaml
from torch.utils.flop_counter import FlopCounterMode

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gmn.models.build import build_policy  # noqa: E402
from gmn.models.config import ModelConfig  # noqa: E402
from gmn.models.info import steady_state, step_flops  # noqa: E402
from gmn.rl import update as upd  # noqa: E402
from gmn.rl.config import AlgoConfig  # noqa: E402
from gmn.rl.rollout import RolloutCollector  # noqa: E402
from gmn.rl.vec_env import make_vector_env  # noqa: E402

WINDOW_SHAPE = "window in-proj 770×256→1024"
SHAPES = {"square 1024³": (1024, 1024, 1024), WINDOW_SHAPE: (770, 256, 1024)}


def best_seconds(fn, reps: int) -> float:
    """The fastest of ``reps`` calls of ``fn`` after two warm-up calls."""
    fn(), fn()
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def torch_gflops(shape: tuple[int, int, int], threads: int, reps: int) -> float:
    m, k, n = shape
    torch.set_num_threads(threads)
    a, b = torch.randn(m, k), torch.randn(k, n)
    out = torch.empty(m, n)
    return 2 * m * k * n / best_seconds(lambda: torch.mm(a, b, out=out), reps) / 1e9


def ort_gflops(shape: tuple[int, int, int], threads: int, reps: int, int8: bool = False) -> float:
    """One ``MatMul`` node in onnxruntime (the edge runtime's engine), weights as an initializer;
    ``int8``: that model through ``quantize_dynamic`` with 7-bit weights, as ``gmn export --quantize``."""
    import numpy as np
    import onnx
    import onnxruntime as ort
    from onnx import TensorProto, helper, numpy_helper

    m, k, n = shape
    rng = np.random.default_rng(0)
    w = numpy_helper.from_array(rng.standard_normal((k, n)).astype(np.float32), "w")
    graph = helper.make_graph([helper.make_node("MatMul", ["x", "w"], ["y"])], "mm",
                              [helper.make_tensor_value_info("x", TensorProto.FLOAT, [m, k])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [m, n])], [w])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "mm.onnx")
        onnx.save(model, path)
        if int8:
            import logging

            from onnxruntime.quantization import QuantType, quantize_dynamic

            root, level = logging.getLogger(), logging.getLogger().level
            root.setLevel(logging.ERROR)  # its "run pre-processing first" hint, once per call
            try:
                quantize_dynamic(path, path + ".int8", weight_type=QuantType.QInt8, reduce_range=True)
            finally:
                root.setLevel(level)  # the caller's logging (a test session's) as it was
            path += ".int8"
        so = ort.SessionOptions()
        so.intra_op_num_threads, so.inter_op_num_threads = threads, 1
        sess = ort.InferenceSession(path, so, providers=["CPUExecutionProvider"])
    x = rng.standard_normal((m, k)).astype(np.float32)
    return 2 * m * k * n / best_seconds(lambda: sess.run(None, {"x": x}), reps) / 1e9


def bandwidth_gbs(threads: int, reps: int, mb: int = 256) -> float:
    torch.set_num_threads(threads)
    src = torch.ones(mb * 2 ** 20 // 4)
    dst = torch.empty_like(src)
    return 2 * src.numel() * 4 / best_seconds(lambda: dst.copy_(src), max(3, reps // 4)) / 1e9


def count(fn) -> int:
    counter = FlopCounterMode(display=False)
    with counter:
        fn()
    return int(counter.get_total_flops())


def step_work(config: ModelConfig, threads: list[int], reps: int) -> tuple[int, int, dict[int, float]]:
    """(FLOPs, weight bytes, {threads: best seconds}) of one steady-state eager step at batch 1."""
    policy = build_policy(config).eval()
    flops = step_flops(policy)  # gmn model-info's count
    obs, state = steady_state(policy, 1)
    with torch.no_grad():
        seconds = {}
        for t in threads:
            torch.set_num_threads(t)
            seconds[t] = best_seconds(lambda: policy.step(obs, state), reps)
    return flops, sum(p.numel() * p.element_size() for p in policy.parameters()), seconds


def train_work(config: ModelConfig, data_dir: str, num_envs: int, steps: int, updates: int,
               backward: bool = True) -> float:
    """FLOPs per env step of one training step: the rollout plus ``updates`` forward + backward passes
    (``backward=False``: forward passes only)."""
    torch.manual_seed(0)
    policy = build_policy(config)
    envs = make_vector_env({"data_dir": data_dir, "split": "train", "max_steps": 30}, num_envs, seed=0)
    try:
        collector = RolloutCollector(envs, policy, steps, "cpu", seed=0)
        collector.collect(expert_mix=0.5)  # the first rollout fills the envs' scene caches
        holder = {}

        def rollout():
            holder["st"] = collector.collect(expert_mix=0.5)

        rollout_flops = count(rollout)
        st, _, _, _ = holder["st"]
        algo = AlgoConfig(algorithm="dagger", imitation_coef=1.0, imitation_target="optimal_set")
        ret = torch.zeros(st.actions.shape)

        def update():
            loss = upd.dagger_step(policy, st, ret, algo)[0].loss
            if backward:
                loss.backward()

        update_flops = count(update)
    finally:
        envs.close()
    return (rollout_flops + updates * update_flops) / (num_envs * steps)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data_dir", default="data/quickstart", help="scenes for the training rollouts")
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--reps", type=int, default=20)
    args = p.parse_args()
    load = os.getloadavg()

    print("## 1. The machine (best of the repetitions)\n")
    print("| what | " + " | ".join(f"{t} thread{'s' * (t > 1)}" for t in args.threads) + " |")
    print("|---|" + "---|" * len(args.threads))
    rates = {}
    for name, shape in SHAPES.items():
        for engine, fn in (("torch", torch_gflops), ("onnxruntime", ort_gflops),
                           ("onnxruntime int8", lambda *a: ort_gflops(*a, int8=True))):
            vals = [fn(shape, t, args.reps) for t in args.threads]
            rates[(engine, name)] = dict(zip(args.threads, vals))
            unit = "GOP/s" if "int8" in engine else "GFLOP/s"
            print(f"| {engine} matmul, {name} ({unit}) | " + " | ".join(f"{v:.1f}" for v in vals) + " |")
    bw = {t: bandwidth_gbs(t, args.reps) for t in args.threads}
    print("| memory bandwidth, 256 MB copy (GB/s) | " + " | ".join(f"{bw[t]:.1f}" for t in args.threads) + " |")
    torch.set_num_threads(max(args.threads))

    float_rates = [r for (engine, _), r in rates.items() if "int8" not in engine]
    peak = {t: max(r[t] for r in float_rates) for t in args.threads}  # the best float rate of any engine and shape
    int8_peak = max(r[min(args.threads)] for (engine, _), r in rates.items() if "int8" in engine)
    t1, tmax = min(args.threads), max(args.threads)

    print("\n## 2. The work per step (FlopCounterMode: matrix products and convolutions)\n")
    paper = {name: ModelConfig(sequence_model=seq, memory_mode=mode) for name, seq, mode in
             (("window", "mamba", "window"), ("stream", "mamba", "stream"), ("transformer", "transformer", "window"))}
    step = {name: step_work(cfg, args.threads, args.reps) for name, cfg in paper.items()}
    torch.set_num_threads(max(args.threads))
    qs = yaml.safe_load(open(ROOT / "configs" / "quickstart.yaml"))["model"]
    qa = qs["algo"]
    train = {
        "quickstart DAgger": train_work(ModelConfig(**qs["config"]), args.data_dir, qa["num_envs"], qa["rollout_steps"],
                                        1 + qa.get("dagger_replay", 0)),
        "paper window": train_work(paper["window"], args.data_dir, 4, 8, 1),
        "paper stream": train_work(paper["stream"], args.data_dir, 4, 8, 1),
        "paper transformer": train_work(paper["transformer"], args.data_dir, 4, 8, 1),
    }
    ths = " / ".join(str(t) for t in args.threads)
    print(f"| model | GFLOP per eager step, batch 1 | weights (MB) | eager step, best (ms; {ths} threads) "
          f"| counted GFLOP/s achieved | GFLOP per training env step |")
    print("|---|---|---|---|---|---|")
    for name in paper:
        flops, size, sec = step[name]
        print(f"| paper {name} (T 35) | {flops / 1e9:.3f} | {size / 1e6:.1f} | "
              + " / ".join(f"{sec[t] * 1e3:.1f}" for t in args.threads) + " | "
              + " / ".join(f"{flops / sec[t] / 1e9:.0f}" for t in args.threads)
              + f" | {train['paper ' + name] / 1e9:.3f} |")
    print(f"| quickstart (DAgger step, {qa.get('dagger_replay', 0)} replay) | – | – | – | – | {train['quickstart DAgger'] / 1e9:.4f} |")

    print(f"\n## 3. Targets against their bounds (work ÷ the best matmul rate above: {t1} thread "
          f"{peak[t1]:.0f}, {tmax} threads {peak[tmax]:.0f} GFLOP/s)\n")
    print("| target | bound on this machine | the target needs (share of the bound) |")
    print("|---|---|---|")

    def row(target: str, bound: float, unit: str, goal: float, higher_is_better: bool) -> None:
        share = goal / bound if higher_is_better else bound / goal  # > 100 %: beyond the bound
        verdict = f"{share:.0%}" + (" — **beyond the bound**" if share > 1 else "")
        print(f"| {target} | {bound:.1f} {unit} | {verdict} |")

    ratio = step["transformer"][0] / step["window"][0]
    need = {t: step["window"][0] / (step["transformer"][2][t] / 2) / 1e9 for t in args.threads}
    print(f"| window step ≥ 2× the Transformer's (eager, batch 1) | {ratio:.2f}× at equal efficiency per counted FLOP; "
          f"2× needs the window step at " + " / ".join(f"{need[t]:.0f}" for t in args.threads)
          + f" GFLOP/s ({ths} threads), its recurrence uncounted | {2 / ratio:.0%} of the Transformer's efficiency per FLOP"
          + (" — **beyond equal efficiency**" if ratio < 2 else "") + " |")
    row("ONNX window step ≤ 10 ms, 1 thread", step["window"][0] / (rates[("onnxruntime", WINDOW_SHAPE)][t1] * 1e9) * 1e3,
        "ms (its FLOPs at onnxruntime's rate on the window's own shape)", 10, False)
    stream_flop_ms = step["stream"][0] / (peak[t1] * 1e9) * 1e3
    stream_mem_ms = step["stream"][1] / (bw[t1] * 1e9) * 1e3  # every weight read once per step (cold cache)
    row("ONNX stream step ≤ 3 ms float32, 1 thread", max(stream_flop_ms, stream_mem_ms),
        f"ms (FLOPs {stream_flop_ms:.1f} ms; reading the weights once {stream_mem_ms:.1f} ms)", 3, False)
    int8_flop_ms = step["stream"][0] / (int8_peak * 1e9) * 1e3
    row("ONNX stream step ≤ 2 ms int8, 1 thread", max(int8_flop_ms, stream_mem_ms / 4),
        f"ms (every product at the int8 rate {int8_flop_ms:.1f} ms; weights ¼ of the bytes {stream_mem_ms / 4:.1f} ms)", 2, False)
    for name, goal in (("quickstart DAgger", 1500), ("paper stream", 100), ("paper window", 20)):
        row(f"training, {name} ≥ {goal} env steps/s, {tmax} threads", peak[tmax] * 1e9 / train[name],
            "env steps/s", goal, True)
    w, t = train["paper window"], train["paper transformer"]
    print(f"| training, paper window ≥ 2× the Transformer's | {t / w:.2f}× (the FLOP ratio) | "
          f"{2 / (t / w):.0%} of the Transformer's efficiency per FLOP" + (" — **beyond equal efficiency**" if t / w < 2 else "") + " |")
    print(f"\ntorch {torch.__version__}; load average {load[0]:.2f} / {load[1]:.2f} before, "
          f"{os.getloadavg()[0]:.2f} after; data {args.data_dir}; MKL dispatch {gmn.mkl_dispatch.status()}")


if __name__ == "__main__":
    main()
