"""What the static int8 ResNet-18 (``gmn export --quantize_resnet int8``) costs in features and buys in
time, on the built-in benchmark (docs/export.md, *int8 ResNet-18*).

    nice -n 10 .venv/bin/python scripts/bench_resnet_int8.py --ckpt CKPT --data_dir data/quickstart \\
        --room_size 2.0 3.0 --out /tmp/r8

1. Exports the checkpoint twice (float32 and ``--quantize_resnet int8``; a benchmark-trained policy:
   resnet18.onnx is the ROI model).
2. Re-renders every state of the ``--split`` scenes of ``--data_dir`` (the generator is deterministic;
   each scene is checked against its metadata), resizes each frame as ``gmn-edge`` does, runs both
   resnet18.onnx files on it with the data's own detector boxes, and writes two copies of the data
   (``<out>/data_float32``, ``<out>/data_int8``) whose features are the exported perception's: the
   other scenes and files are symlinks. Prints the feature cosines over all those states.
3. Times both resnet18.onnx files and the robot's whole step (``EdgeModel.perceive`` + the policy step)
   at 1 and 2 threads, rounds interleaved, with the load average.

Then ``gmn test ... --model.env.data_dir <out>/data_int8`` (and ``data_float32``) gives the policy's SR
when its features come from the int8 (or float32) robot perception; the commands are printed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from bench_latency import timed_interleaved  # noqa: E402


def render_scene(scene_dir: Path, room_size, vocab):
    """The scene of ``scene_dir`` rebuilt from its metadata seed: (renderer, state keys); checks objects."""
    from gmn.envs.synth.generate import build_scene
    from gmn.envs.synth.grid import state_graph
    from gmn.envs.synth.render import Renderer

    meta = json.loads((scene_dir / "metadata.json").read_text())
    scene, cells = build_scene(meta["scene"], meta["room_type"], meta["seed"], vocab.room_types[meta["room_type"]],
                               tuple(room_size))
    ids = [o.object_id for o in scene.objects]
    if ids != [o["objectId"] for o in meta["objects"]] or len(state_graph(cells)) != meta["num_states"]:
        raise SystemExit(f"{scene_dir}: the rebuilt scene differs from its metadata (wrong --room_size?)")
    return Renderer(scene.render_parts(), len(scene.objects)), sorted(state_graph(cells).nodes)


def write_copy(data_dir: Path, out: Path, scenes: list[str]) -> None:
    """``out``: symlinks to every entry of ``data_dir`` but the ``scenes`` folders, which get symlinked files."""
    out.mkdir(parents=True, exist_ok=True)
    for entry in data_dir.iterdir():
        if entry.name.startswith(".") or (out / entry.name).exists():
            continue
        if entry.name in scenes:
            (out / entry.name).mkdir()
            for f in entry.iterdir():
                if not f.name.endswith(".hdf5"):
                    (out / entry.name / f.name).symlink_to(f.resolve())
        else:
            (out / entry.name).symlink_to(entry.resolve())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ckpt", required=True)
    p.add_argument("--data_dir", default="data/quickstart")
    p.add_argument("--room_size", nargs=2, type=float, default=[2.0, 3.0], help="the room_size the data was generated with")
    p.add_argument("--split", default="test")
    p.add_argument("--out", required=True)
    p.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--repeats", type=int, default=10)
    args = p.parse_args()

    import cv2
    import h5py

    from gmn.data.vocabulary import load_vocabulary
    from gmn.envs.offline import BOX_COLUMNS
    from gmn.envs.synth.grid import parse_state_key
    from gmn.export.onnx_export import export
    from gmn.export.verify import row_cosine
    from gmn.observation import DET_FEATURE_DIM
    from gmn_edge.model import EdgeModel, make_session

    out, data_dir = Path(args.out), Path(args.data_dir)
    exports = {}
    for name, kw in {"float32": {}, "int8": {"quantize_resnet": "int8"}}.items():
        exports[name] = out / f"export_{name}"
        if not (exports[name] / "gmn_model.json").exists():
            export(args.ckpt, str(exports[name]), **kw)
    sidecar = json.loads((exports["int8"] / "gmn_model.json").read_text())
    vocab = load_vocabulary(sidecar["vocabulary"]["name"])
    n = sidecar["models"]["resnet"]["inputs"][1]["shape"][1]  # det_boxes (B, N, 4): N categories
    sessions = {k: make_session(d / "resnet18.onnx") for k, d in exports.items()}
    scenes = json.loads((data_dir / "splits.json").read_text())[args.split]
    copies = {k: out / f"data_{k}" for k in exports}
    for copy in copies.values():
        write_copy(data_dir, copy, scenes)
    cos_map, cos_det, timing_rgb = [], [], None
    for name in scenes:
        renderer, keys = render_scene(data_dir / name, args.room_size, vocab)
        det_file = next((data_dir / name).glob("detr_features_*cls.hdf5")).name
        outs = {k: {"resnet": {}, "det": {}} for k in exports}
        with h5py.File(data_dir / name / det_file) as df:
            for key in keys:
                rgb = renderer.render(*parse_state_key(key)).rgb
                image = cv2.resize(rgb, (224, 224), interpolation=cv2.INTER_AREA)[None]
                if timing_rgb is None:
                    timing_rgb = rgb  # a benchmark frame (300×300) for the timings below
                rows = np.asarray(df[key][()])  # (R, 264): roi features, score, label, ..., box
                feats = {}
                for k, s in sessions.items():
                    new_rows, fmap = rows.copy(), None
                    for start in range(0, max(len(rows), 1), n):
                        chunk = rows[start:start + n]
                        boxes = np.zeros((1, n, 4), np.float32)
                        scores = np.zeros((1, n), np.float32)
                        boxes[0, :len(chunk)], scores[0, :len(chunk)] = chunk[:, BOX_COLUMNS], 1.0
                        fmap, det = s.run(None, {"image": image, "det_boxes": boxes, "det_scores": scores})
                        new_rows[start:start + len(chunk), :DET_FEATURE_DIM] = det[0, :len(chunk)]
                    outs[k]["resnet"][key], outs[k]["det"][key] = fmap, new_rows
                    feats[k] = (fmap.ravel(), new_rows[:, :DET_FEATURE_DIM])
                cos_map.append(float(row_cosine(feats["float32"][0], feats["int8"][0])))
                cos_det.extend(row_cosine(feats["float32"][1], feats["int8"][1]))
        for k, copy in copies.items():
            with h5py.File(copy / name / "resnet18_featuremap.hdf5", "w") as f:
                for key, v in outs[k]["resnet"].items():
                    f.create_dataset(key, data=v, track_times=False)
            with h5py.File(copy / name / det_file, "w") as f:
                for key, v in outs[k]["det"].items():
                    f.create_dataset(key, data=v, track_times=False)
        print(f"{name}: {len(keys)} states re-rendered and perceived", flush=True)
    print(f"\nfeature cosine int8 vs float32 export over {len(cos_map)} states: feature map mean "
          f"{np.mean(cos_map):.4f} (min {np.min(cos_map):.4f}); det_features of {len(cos_det)} detections mean "
          f"{np.mean(cos_det):.4f} (min {np.min(cos_det):.4f})")

    load_before = os.getloadavg()
    rows = []
    frame = timing_rgb
    image = cv2.resize(frame, (224, 224), interpolation=cv2.INTER_AREA)[None]
    for threads in args.threads:
        fns, loops = {}, {}
        for k, d in exports.items():
            edge = EdgeModel(d, threads=threads, require_detector=False)
            feed = {"image": image, "det_boxes": np.zeros((1, n, 4), np.float32), "det_scores": np.zeros((1, n), np.float32)}
            fns[f"resnet18.onnx {k}"] = (lambda e=edge, f=feed: e.resnet.run(None, f))
            state = edge.policy.initial_state(1)

            def loop(e=edge, st=state):
                o = e.perceive(frame)
                o["target"] = np.array([0])
                e.policy.step(o, st)
            loops[f"perception + policy, ResNet {k}"] = loop
        for label, ms in {**timed_interleaved(fns, 3, args.repeats, args.rounds),
                          **timed_interleaved(loops, 2, args.repeats, args.rounds)}.items():
            rows.append((label, threads, *ms))
    load_after = os.getloadavg()
    print(f"\n# {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; load average before "
          f"{'/'.join(f'{x:.1f}' for x in load_before)}, after {'/'.join(f'{x:.1f}' for x in load_after)}")
    print(f"# median over {args.rounds} rounds of per-round medians ({args.repeats} calls each); [min–max]\n")
    print("| what | " + " | ".join(f"{t} thread{'s' * (t > 1)} (ms)" for t in args.threads) + " |")
    print("|---|" + "---|" * len(args.threads))
    for label in dict.fromkeys(r[0] for r in rows):
        cells = [next(f"{r[2]:.1f} [{r[3]:.1f}–{r[4]:.1f}]" for r in rows if r[0] == label and r[1] == t) for t in args.threads]
        print(f"| {label} | " + " | ".join(cells) + " |")
    print("\nSR with the exported perception's features:")
    for k, copy in copies.items():
        print(f"  gmn test --config <the run's config> --ckpt_path {args.ckpt} --model.env.data_dir {copy}")


if __name__ == "__main__":
    main()
