"""Per-step latency of the exported policy and of perception + policy: onnxruntime vs PyTorch eager,
1 and 2 threads, printed as a Markdown table (docs/edge_runtime.md, *Latency*).

    nice -n 10 .venv/bin/python scripts/bench_latency.py                  # paper size, stream + window
    nice -n 10 .venv/bin/python scripts/bench_latency.py --modes stream --no-detector --rounds 5

Models are built at the paper's size (``ModelConfig()`` defaults: d = 256, T = 35, LSTM 512,
L_s = L_t = 2, the 22-category ai2thor vocabulary) with random weights, exported by
``gmn.export.onnx_export.export`` to a temporary folder, and timed at the steady state (full memory,
``gmn.models.info.steady_state``). Perception is ResNet-18 at 224² plus a randomly initialised
DETR-ResNet-50 (6 + 6 layers, 100 queries, 91 COCO classes — the architecture of facebook/detr-
resnet-50, no download) at ``--detector-size``. "perception + policy" is the runtime's own path,
``gmn_edge.model.EdgeModel.perceive`` + ``PolicyRunner.step``, on a 300×300 frame, each variant in a
fresh process that loads only its own export (as on a robot; the rounds alternate the variants),
beside the same with onnxruntime's threads spinning between calls (what gmn-edge did before). "--quantize"
rows time the same checkpoint exported with ``gmn export --quantize lstm`` / ``all`` (int8 weights);
``--int8-resnet`` adds the robot step with ``--quantize_resnet int8`` (static int8 ResNet-18) and ``--quantize all``.

Timing: ``--rounds`` rounds of ``--repeats`` calls after a warm-up; each round's median, then the
median over rounds (the spread over rounds is printed too). The policy-step variants (PyTorch, the
float32 and int8 exports) take their rounds in turn, so load changes hit them alike. onnxruntime threads are set by
``SessionOptions.intra_op_num_threads`` (it ignores OMP_NUM_THREADS), torch's by
``torch.set_num_threads``. The machine's load average is printed before and after: the numbers
are only as good as the machine was quiet.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import gmn  # noqa: F401  first, before torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def timed(fn, warmup: int, repeats: int, rounds: int) -> tuple[float, float, float]:
    """(median over rounds of the per-round median, min, max) in milliseconds."""
    return timed_interleaved({0: fn}, warmup, repeats, rounds)[0]


def timed_interleaved(fns: dict, warmup: int, repeats: int, rounds: int) -> dict:
    """``timed`` for several functions with their rounds interleaved (round r of every function,
    then round r + 1, ...), so a change of machine load hits them alike. Within a round one function
    runs ``repeats`` times in a row (its weights as warm in cache as on a robot running one model).
    Returns {key: (median, min, max)} in milliseconds."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    medians = {k: [] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                fn()
                times.append(time.perf_counter() - t0)
            medians[k].append(1e3 * statistics.median(times))
    return {k: (statistics.median(m), min(m), max(m)) for k, m in medians.items()}


def robot_step_ms(model_dir: Path, threads: int, spinning: bool, warmup: int, repeats: int) -> float:
    """Median ms of ``gmn-edge``'s step (``EdgeModel.perceive`` on a 300×300 frame + the policy step) in a
    fresh Python process that loads only ``model_dir``."""
    cmd = [sys.executable, __file__, "--robot-step", str(model_dir), str(threads), str(int(spinning)), str(warmup),
           str(repeats)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"robot step probe failed: {' '.join(cmd)}\n{done.stderr[-2000:]}")
    return float(done.stdout.split()[-1])


def _robot_step_probe(model_dir: str, threads: str, spinning: str, warmup: str, repeats: str) -> None:
    from gmn_edge.model import EdgeModel

    edge = EdgeModel(model_dir, threads=int(threads), require_detector=(Path(model_dir) / "detector.onnx").exists(),
                     spinning=bool(int(spinning)))
    frame = np.random.default_rng(0).integers(0, 256, (300, 300, 3), dtype=np.uint8)
    state = edge.policy.initial_state(1)

    def step():
        o = edge.perceive(frame)
        o["target"] = np.array([0])
        edge.policy.step(o, state)
    print(timed(step, int(warmup), int(repeats), 1)[0])


def save_checkpoint(path: Path, config) -> None:
    from gmn.models.build import build_policy

    torch.manual_seed(0)
    policy = build_policy(config)
    torch.save({"state_dict": {f"policy.{k}": v for k, v in policy.state_dict().items()},
                "gmn": {"schema_version": 1, "model_config": asdict(config)}}, path)


def save_detr_r50(path: Path) -> None:
    """DETR-ResNet-50's architecture (transformers' own ResNet backbone), random weights."""
    from transformers import DetrConfig, DetrForObjectDetection, ResNetConfig

    from gmn.export.perception import COCO_NAMES

    torch.manual_seed(0)
    names = sorted(set(COCO_NAMES.values()))
    id2label = {i: (names[i] if i < len(names) else f"class_{i}") for i in range(91)}
    backbone = ResNetConfig(layer_type="bottleneck", depths=[3, 4, 6, 3], hidden_sizes=[256, 512, 1024, 2048],
                            out_features=["stage4"])
    config = DetrConfig(backbone_config=backbone, num_labels=91, id2label=id2label,
                        label2id={v: k for k, v in id2label.items()})
    DetrForObjectDetection(config).eval().save_pretrained(str(path))


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--robot-step":  # the per-process probe of robot_step_ms
        return _robot_step_probe(*sys.argv[2:7])
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--modes", nargs="+", default=["stream", "window"], choices=["stream", "window", "write_back"])
    p.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    p.add_argument("--repeats", type=int, default=30, help="timed policy calls per round")
    p.add_argument("--perception-repeats", type=int, default=5, help="timed perception calls per round")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--warmup", type=int, default=5)
    p.add_argument("--detector-size", type=int, default=480, help="square DETR input side")
    p.add_argument("--no-detector", action="store_true", help="ResNet-18 only as perception")
    p.add_argument("--no-torch-perception", action="store_true", help="skip PyTorch eager perception rows")
    p.add_argument("--int8", nargs="*", default=["lstm", "all"], choices=["lstm", "all"],
                   help="also time these `gmn export --quantize` variants of the policy (none: --int8 with no value)")
    p.add_argument("--int8-resnet", action="store_true",
                   help="also time perception + policy with `gmn export --quantize_resnet int8` (+ --quantize all)")
    p.add_argument("--keep", default=None, help="export into this folder (and keep it) instead of a temp dir")
    p.add_argument("--json", default=None, help="also write the rows as JSON here")
    args = p.parse_args()

    from gmn.export.onnx_export import export
    from gmn.export.perception import DetrPerNode, ResNetFeatures, build_label_map, load_detr
    from gmn.models.config import ModelConfig
    from gmn.models.info import steady_state
    from gmn.models.checkpoint import load_policy_from_checkpoint
    from gmn_edge.model import EdgeModel

    load_before = os.getloadavg()
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="gmn_bench_"))
    work.mkdir(parents=True, exist_ok=True)
    detr_dir = None
    if not args.no_detector:
        detr_dir = work / "detr_r50"
        if not (detr_dir / "config.json").exists():
            save_detr_r50(detr_dir)
    rows, sizes = [], {}
    frame = np.random.default_rng(0).integers(0, 256, (300, 300, 3), dtype=np.uint8)
    for i, mode in enumerate(args.modes):
        ckpt = work / f"{mode}.ckpt"
        save_checkpoint(ckpt, ModelConfig(memory_mode=mode))
        out = work / mode
        with_perception = i == 0
        export(str(ckpt), str(out), detector=str(detr_dir) if (detr_dir and with_perception) else None,
               detector_size=(args.detector_size, args.detector_size), resnet=with_perception, verify=False)
        for f in sorted(out.glob("*.onnx")):
            sizes[f"{mode}/{f.name}"] = f.stat().st_size
        resnet8 = None
        if with_perception and args.int8_resnet:  # static int8 ResNet-18, and the policy int8 too if asked
            resnet8 = work / f"{mode}_int8_resnet"
            export(str(ckpt), str(resnet8), resnet=True, verify=False, quantize_resnet="int8",
                   quantize="all" if "all" in args.int8 else None, detector=str(detr_dir) if detr_dir else None,
                   detector_size=(args.detector_size, args.detector_size))
            sizes[f"{mode}_int8_resnet/resnet18.onnx"] = (resnet8 / "resnet18.onnx").stat().st_size
        int8_dirs = {}
        for q in args.int8:
            int8_dirs[q] = work / f"{mode}_int8_{q}"
            export(str(ckpt), str(int8_dirs[q]), resnet=False, verify=False, quantize=q)
            sizes[f"{mode}_int8_{q}/policy.onnx"] = (int8_dirs[q] / "policy.onnx").stat().st_size
        policy, _ = load_policy_from_checkpoint(ckpt)
        obs, state = steady_state(policy, 1)
        np_obs = {k: v.numpy() for k, v in obs.items()}
        for threads in args.threads:
            torch.set_num_threads(threads)
            np_state = {name: t.numpy() for name, t in state.to_dict().items()}

            def eager():
                with torch.no_grad():
                    policy.step(obs, state)

            def onnx_step(model_dir):
                runner = EdgeModel(model_dir, threads=threads, perception=False).policy
                return lambda: runner.step(np_obs, np_state)

            fns = {"PyTorch eager": eager, "onnxruntime": onnx_step(out)}
            fns.update({f"onnxruntime, --quantize {q}": onnx_step(q_dir) for q, q_dir in int8_dirs.items()})
            for backend, ms in timed_interleaved(fns, args.warmup, args.repeats, args.rounds).items():
                rows.append(("policy step", mode, backend, threads, *ms))
            if with_perception:
                edge = EdgeModel(out, threads=threads, require_detector=detr_dir is not None)
                pr = args.perception_repeats
                image = np.ascontiguousarray(frame[:224, :224])[None]
                resnets = {"onnxruntime": lambda: edge.resnet.run(None, {"image": image})}
                if resnet8 is not None:
                    edge8 = EdgeModel(resnet8, threads=threads, require_detector=False)
                    resnets["onnxruntime, --quantize_resnet int8"] = lambda: edge8.resnet.run(None, {"image": image})
                for backend, ms in timed_interleaved(resnets, 2, pr, args.rounds).items():
                    rows.append(("ResNet-18 224²", "-", backend, threads, *ms))
                if edge.detector is not None:
                    dimg = np.zeros((1, args.detector_size, args.detector_size, 3), np.uint8)
                    ms = timed(lambda: edge.detector.run(None, {"image": dimg}), 1, pr, args.rounds)
                    rows.append((f"DETR-R50 {args.detector_size}²", "-", "onnxruntime", threads, *ms))

                # The robot's whole step, each variant in a fresh process that holds only its own export
                # (as a robot does: in one process, three exports' weights evict each other from cache).
                # gmn-edge's sessions do not spin between calls; before, they did (onnxruntime's default).
                loops = {"onnxruntime (gmn-edge)": (out, False), "onnxruntime, spinning threads (before)": (out, True)}
                if resnet8 is not None:
                    q = " + --quantize all policy" if "all" in args.int8 else ""
                    loops[f"onnxruntime (gmn-edge), --quantize_resnet int8{q}"] = (resnet8, False)
                loop_ms = {k: [] for k in loops}
                for _ in range(args.rounds):
                    for k, (d, spin) in loops.items():
                        loop_ms[k].append(robot_step_ms(d, threads, spin, args.warmup, max(pr, 20)))
                for backend, m in loop_ms.items():
                    rows.append(("perception + policy", mode, backend, threads,
                                 statistics.median(m), min(m), max(m)))
                if not args.no_torch_perception:
                    resnet = ResNetFeatures()
                    with torch.no_grad():
                        t_img = torch.from_numpy(image)
                        ms = timed(lambda: resnet(t_img), 2, pr, args.rounds)
                    rows.append(("ResNet-18 224²", "-", "PyTorch eager", threads, *ms))
                    if detr_dir is not None:
                        sc = edge.sidecar
                        detr = load_detr(str(detr_dir))
                        det = DetrPerNode(detr, sc["vocabulary"]["categories"],
                                          build_label_map(detr.config.id2label, sc["vocabulary"]["categories"], "coco"))
                        t_d = torch.zeros(1, args.detector_size, args.detector_size, 3, dtype=torch.uint8)
                        with torch.no_grad():
                            ms = timed(lambda: det(t_d), 1, pr, args.rounds)
                        rows.append((f"DETR-R50 {args.detector_size}²", "-", "PyTorch eager", threads, *ms))
    load_after = os.getloadavg()

    print(f"\n# {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, torch {torch.__version__}, "
          f"onnxruntime {__import__('onnxruntime').__version__}; load average (1/5/15 min) before "
          f"{'/'.join(f'{x:.1f}' for x in load_before)}, after {'/'.join(f'{x:.1f}' for x in load_after)}; "
          f"MKL dispatch (PyTorch rows) {gmn.mkl_dispatch.status()}")
    print(f"# median over {args.rounds} rounds of per-round medians ({args.repeats} policy / "
          f"{args.perception_repeats} perception calls per round); [min–max of round medians]\n")
    threads = sorted(set(args.threads))
    print("| component | memory | backend | " + " | ".join(f"{t} thread{'s' * (t > 1)} (ms)" for t in threads) + " |")
    print("|---|---|---|" + "---|" * len(threads))
    keys = []
    for r in rows:
        if r[:3] not in keys:
            keys.append(r[:3])
    for k in keys:
        cells = []
        for t in threads:
            m = [r for r in rows if r[:3] == k and r[3] == t]
            cells.append(f"{m[0][4]:.2f} [{m[0][5]:.2f}–{m[0][6]:.2f}]" if m else "–")
        print(f"| {k[0]} | {k[1]} | {k[2]} | " + " | ".join(cells) + " |")
    print("\n| file | MB |\n|---|---|")
    for name, b in sizes.items():
        print(f"| {name} | {b / 1e6:.1f} |")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "sizes": sizes, "load_before": load_before,
                                               "load_after": load_after}, indent=2))


if __name__ == "__main__":
    main()
