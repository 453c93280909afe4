"""DETR-R50 detector: latency and detection agreement by input size and float32 / int8, and the robot
loop rate of the fastest close configuration, printed as Markdown tables (docs/export.md,
*Detector size and int8*).

    nice -n 10 .venv/bin/python scripts/bench_detector.py                # ~4 min on 2 cores
    nice -n 10 .venv/bin/python scripts/bench_detector.py --sizes 480 320 --frames 16

The detector is DETR-ResNet-50's architecture with random weights (``bench_latency.save_detr_r50``,
no download), exported as ``gmn export`` does (``export_detector``; int8 = ``--quantize_detector int8``,
``quantize_dynamic`` of its MatMul/Gemm; int8_static = ``--quantize_detector int8_static``, also its
convolutions static int8, calibrated on rendered benchmark frames). Latency: onnxruntime through ``gmn_edge.model.make_session``
at 1 and 2 intra-op threads, the median over ``--rounds`` rounds of per-round medians of
``--repeats`` calls on one frame.

Agreement is against the float32 export at 480² (the default), on ``--frames`` frames rendered by
the built-in benchmark (one 2 × 2 m kitchen, ``gmn.envs.synth.generate.synth``), each resized to the
detector's size as ``gmn-edge`` does (OpenCV INTER_AREA): the fraction of (frame, category)
detected / not-detected decisions that agree, the mean box IoU and feature cosine of the categories
both detect, the max |score difference|. **With random weights this measures the export's numeric
drift (int8 rounding, a different input size), not detection accuracy on real objects**: a trained
DETR's scores are peaked where these are not, so its decisions flip less under the same drift, but
small objects do get lost at a smaller size — measure a trained detector on real frames before a robot
relies on it. (Measured: the random DETR-R50's 100 decoder queries give near-identical outputs, all
picking one class, so it detects no vocabulary category and the decision agreement is vacuous; the
script says so when it happens. The latency figures do not depend on the weights.)

"robot loop" is ``gmn_edge.model.EdgeModel.perceive`` (ResNet-18 224² + detector) +
``PolicyRunner.step`` (paper-size ``stream`` policy, float32: ~6 ms of the loop) on a 300×300
frame, for the float32 480² baseline (with onnxruntime's threads spinning between calls — its
default, what gmn-edge did before — and not, ``gmn_edge.model.make_session``'s default), the fastest
configuration whose decisions agree on at least ``--min-agreement``, and the reference size with
everything int8 (``--quantize_detector int8_static --quantize_resnet int8 --quantize all``); rounds
interleaved within a configuration.
The machine's load average is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from bench_latency import save_checkpoint, save_detr_r50, timed, timed_interleaved  # noqa: E402


def render_frames(work: Path, count: int) -> np.ndarray:
    """``count`` benchmark frames (count, 300, 300, 3) uint8, evenly spaced over one kitchen's states."""
    import h5py

    from gmn.envs.synth.generate import synth

    synth(str(work / "synth"), scenes_per_type=1, room_types=["kitchen"], room_size=(2.0, 2.0), images=True,
          progress=False)
    (path,) = sorted((work / "synth").glob("*/images.hdf5"))
    with h5py.File(path) as f:
        keys = sorted(f)
        pick = [keys[i] for i in np.linspace(0, len(keys) - 1, count).round().astype(int)]
        return np.stack([f[k][()] for k in pick])


def run_frames(session, frames: np.ndarray, size: int) -> tuple:
    """The detector's (det_features, det_boxes, det_scores) over all frames, resized as gmn-edge does."""
    import cv2

    outs = [session.run(None, {"image": cv2.resize(f, (size, size), interpolation=cv2.INTER_AREA)[None]})
            for f in frames]
    return tuple(np.concatenate([o[i] for o in outs]) for i in range(3))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", nargs="+", type=int, default=[480, 384, 320], help="square detector sides; the first is the reference")
    p.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    p.add_argument("--frames", type=int, default=24, help="rendered benchmark frames for the agreement")
    p.add_argument("--repeats", type=int, default=3, help="timed calls per round")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--min-agreement", type=float, default=0.95, help="decision agreement the robot-loop configuration needs")
    p.add_argument("--loop-threads", type=int, default=2)
    p.add_argument("--keep", default=None, help="work in this folder (and keep it) instead of a temp dir")
    args = p.parse_args()

    from gmn.data.vocabulary import load_vocabulary
    from gmn.export.onnx_export import calibration_frames, export, export_detector, quantize_detector_model
    from gmn.export.verify import detection_agreement
    from gmn.models.config import ModelConfig
    from gmn_edge.model import EdgeModel, make_session

    load_before = os.getloadavg()
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="gmn_bench_det_"))
    work.mkdir(parents=True, exist_ok=True)
    detr_dir = work / "detr_r50"
    if not (detr_dir / "config.json").exists():
        save_detr_r50(detr_dir)
    frames = render_frames(work, args.frames)
    categories = load_vocabulary("ai2thor").categories

    variants = {}  # (size, kind) -> detector.onnx
    for size in args.sizes:
        for kind in ("float32", "int8", "int8_static"):
            d = work / f"det_{size}_{kind}"
            d.mkdir(exist_ok=True)
            path, _, _ = export_detector(d, str(detr_dir), categories, "coco", (size, size), 0.3)
            if kind == "int8":
                quantize_detector_model(path, "int8")
            elif kind == "int8_static":  # calibrated as gmn export does: rendered benchmark frames
                calibration, _, source = calibration_frames(None, (size, size), None, "ai2thor")
                quantize_detector_model(path, "int8_static", frames=calibration, source=source)
            variants[size, kind] = path

    ref_key = (args.sizes[0], "float32")
    outputs = {k: run_frames(make_session(v, 2), frames, k[0]) for k, v in variants.items()}
    agreement = {k: detection_agreement(outputs[ref_key], o) for k, o in outputs.items()}
    latency = {}
    for threads in args.threads:
        for k, v in variants.items():
            s = make_session(v, threads)
            image = np.zeros((1, k[0], k[0], 3), np.uint8)
            latency[k, threads] = timed(lambda: s.run(None, {"image": image}), 1, args.repeats, args.rounds)

    # The robot loop: the reference, the fastest configuration that keeps the decisions close, and
    # everything int8 at the reference size (static int8 detector, int8 ResNet-18 and policy).
    t = args.loop_threads if args.loop_threads in args.threads else args.threads[-1]
    close = [k for k in variants if agreement[k]["decisions_agree"] >= args.min_agreement]
    fastest = min(close, key=lambda k: latency[k, t][0])
    ckpt = work / "stream.ckpt"
    save_checkpoint(ckpt, ModelConfig(memory_mode="stream"))
    frame = frames[len(frames) // 2]
    configs = {(*ref_key, "float32"): {}, (*fastest, "float32"): {},
               (ref_key[0], "int8_static", "int8"): {"quantize_resnet": "int8", "quantize": "all"}}
    loop = {}
    for (size, kind, rest), extra in configs.items():
        out = work / f"export_{size}_{kind}_{rest}"
        export(str(ckpt), str(out), detector=str(detr_dir), detector_size=(size, size), verify=False,
               quantize_detector=None if kind == "float32" else kind, **extra)
        steps = {}
        for spinning in ((True, False) if (size, kind) == ref_key else (False,)):
            edge = EdgeModel(out, threads=t, spinning=spinning)  # before (onnxruntime's default) and gmn-edge's
            state = edge.policy.initial_state(1)
            target = np.array([edge.target_index("Fridge")])

            def robot_step(edge=edge, state=state, target=target):
                o = edge.perceive(frame)
                o["target"] = target
                edge.policy.step(o, state)

            steps[spinning] = robot_step
        for spinning, ms in timed_interleaved(steps, 1, args.repeats, args.rounds).items():
            loop[size, kind, rest, spinning] = ms
    load_after = os.getloadavg()

    fmt = lambda x: "–" if x is None else f"{x:.3f}"  # noqa: E731
    print(f"\n# {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, onnxruntime "
          f"{__import__('onnxruntime').__version__}; load average (1/5/15 min) before "
          f"{'/'.join(f'{x:.1f}' for x in load_before)}, after {'/'.join(f'{x:.1f}' for x in load_after)}")
    print(f"# DETR-R50 architecture, RANDOM weights: agreement = numeric drift of the export vs float32 "
          f"{ref_key[0]}² on {len(frames)} rendered benchmark frames, not detection accuracy on real objects")
    print(f"# latency: median over {args.rounds} rounds of per-round medians ({args.repeats} calls); [min–max of round medians]\n")
    cols = " | ".join(f"{th} thread{'s' * (th > 1)} (ms)" for th in args.threads)
    print(f"| detector | {cols} | decisions agree | box IoU | feature cosine | max \\|Δ score\\| | detected (of {len(frames) * len(categories)}) |")
    print("|---|" + "---|" * len(args.threads) + "---|---|---|---|---|")
    for k in variants:
        a = agreement[k]
        cells = " | ".join(f"{latency[k, th][0]:.0f} [{latency[k, th][1]:.0f}–{latency[k, th][2]:.0f}]" for th in args.threads)
        print(f"| {k[0]}² {k[1]} | {cells} | {a['decisions_agree']:.3f} | {fmt(a['mean_box_iou'])} | "
              f"{fmt(a['mean_feature_cosine'])} | {a['max_abs_score_diff']:.3f} | {int((outputs[k][2] > 0).sum())} |")
    if not (outputs[ref_key][2] > 0).any():
        print(f"\n# The reference detects nothing (no category reaches the 0.3 threshold on any frame): the decision "
              "agreement above is vacuous. A random DETR's 100 decoder queries give near-identical outputs, so all "
              "pick one class; only a trained checkpoint shows what int8 / a smaller size does to detections.")
    print(f"\n| robot loop ({t} threads; perceive + policy step, paper-size stream) | onnxruntime threads | ms | Hz |"
          "\n|---|---|---|---|")
    for (size, kind, rest, spinning), ms in loop.items():
        spin = "spinning (before)" if spinning else "no spinning (gmn-edge default)"
        parts = "ResNet-18 and policy float32" if rest == "float32" else "`--quantize_resnet int8`, `--quantize all`"
        print(f"| DETR-R50 {size}² {kind}, {parts} | {spin} | {ms[0]:.0f} [{ms[1]:.0f}–{ms[2]:.0f}] | "
              f"{1e3 / ms[0]:.1f} |")


if __name__ == "__main__":
    main()
