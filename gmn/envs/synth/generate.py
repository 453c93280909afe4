"""``gmn data synth``: write procedural scenes in the offline format (docs/data_format.md, docs/benchmark.md).

Per scene ``<out>/FloorPlanN/``: grid.json, graph.json, visible_object_map_1.5.json,
resnet18_featuremap.hdf5, detr_features_{N}cls.hdf5, images.hdf5 (optional) and metadata.json,
which is written LAST: a folder with metadata.json is finished and skipped on the next run
(resume); anything else is regenerated. Scenes are built in ``<out>/.FloorPlanN.tmp`` and renamed
into place, so a crash never leaves a half scene under its real name.

Generation writes only into an empty (or new) folder or one it made itself: the marker file
``.gmn-synth.json`` is written there first. Anything else — in particular the real AI2-THOR
offline data, whose scene folders need not have a metadata.json — is refused, naming the folder
and what was found (``claim_output_folder``). Folders made before the marker existed (only
splits.json, episode lists and scenes whose metadata.json says ``gmn-synth``) are adopted.

Reproducible: each scene's seed is derived from ``(seed, scene name)`` only, so a scene does not
depend on which others are generated; HDF5 datasets are written in a fixed order without
timestamps (``track_times=False``) and the JSON has no times, so the same seed on the same machine
gives the same bytes.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import time
import zlib
from contextlib import contextmanager, nullcontext
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import h5py
import numpy as np
import torch
from networkx.readwrite import json_graph
from tqdm import tqdm

from gmn.data.vocabulary import ROOM_TYPE_OFFSETS, load_vocabulary
from gmn.io import atomic_write_text
from gmn.observation import ROI_FEATURES, feature_source
from gmn.envs.synth.detector import VISIBILITY_DISTANCE, detect, visible_objects
from gmn.envs.synth.features import Perception, check_runtime, resolve_precision, resolve_runtime
from gmn.envs.synth.grid import ROTATIONS, parse_state_key, reachable_points, state_graph
from gmn.envs.synth.layout import GRID, WALL_HEIGHT, Scene, make_scene, replace_object
from gmn.envs.synth.render import CAMERA_HEIGHT, FOV_DEG, IMAGE_SIZE, Renderer

AGENT_Y = 0.9  # grid.json "y": AI2-THOR's agent-position height convention (the floor is y = 0)
DET_COLUMNS = 264
MIN_REACHABLE = 12


def _generator_version() -> str:
    try:
        return f"gmn-synth {version('gmn')}"
    except PackageNotFoundError:
        return "gmn-synth unknown"


def scene_seed(seed: int, name: str) -> int:
    """Per-scene seed from (global seed, scene name): independent of the other scenes."""
    return int(np.random.SeedSequence([seed, zlib.crc32(name.encode())]).generate_state(1)[0])


def make_splits(scenes_per_type: int) -> dict[str, list[int]]:
    """Scene numbers k (1-based, before the room-type offset) per split.

    K = 30 gives the field's split (docs/task.md): train 1-20, val odd 21-29, test even 22-30. Below it:
    the first round(2K/3) scenes train (at most K-2), the rest alternate val, test, val, ...
    (so K >= 3 has >= 1 scene in each split). K = 2: train [1], val = test = [2]; K = 1: the one
    scene is in all three splits (a smoke-test setting, not a benchmark).
    """
    k = scenes_per_type
    if k < 1:
        raise ValueError(f"scenes_per_type must be >= 1, got {k}")
    if k == 1:
        return {"train": [1], "val": [1], "test": [1]}
    if k == 2:
        return {"train": [1], "val": [2], "test": [2]}
    n_train = min(k - 2, max(1, round(2 * k / 3)))
    rest = list(range(n_train + 1, k + 1))
    return {"train": list(range(1, n_train + 1)), "val": rest[0::2], "test": rest[1::2]}


MARKER = ".gmn-synth.json"
LOCK = ".gmn-synth.lock"  # held while a process generates into the folder
"""Written into ``out`` before anything else: this folder is the generator's to write into."""


def _generated_by_us(entry: Path) -> bool:
    """An entry the generator writes (for folders made before the marker existed)."""
    name = entry.name
    if entry.is_file():
        # (the marker's and splits.json's temp files of atomic_write_text too: a second process can list
        # the folder while the first is writing its marker, the moment before os.replace)
        temp = name.endswith(".tmp") and (name.startswith(f".{MARKER}.") or name.startswith(".splits.json."))
        return temp or name in ("splits.json", LOCK) or (name.startswith("episodes_") and name.endswith(".json"))
    if name.startswith(".FloorPlan") and name.endswith(".tmp"):
        return True
    meta = entry / "metadata.json"
    if not (name.startswith("FloorPlan") and meta.is_file()):
        return False
    try:
        return str(json.loads(meta.read_text()).get("generator", "")).startswith("gmn-synth")
    except (ValueError, OSError, AttributeError):
        return False


def claim_output_folder(root: Path) -> None:
    """Make ``root`` the generator's (write ``MARKER``) if it is new, empty or already ours; ValueError
    naming the folder and its contents otherwise (generation replaces unfinished scene folders)."""
    if root.exists() and not root.is_dir():
        raise ValueError(f"out={str(root)!r} exists and is not a folder")
    if (root / MARKER).is_file():
        return
    entries = sorted(root.iterdir()) if root.is_dir() else []
    foreign = [p for p in entries if not _generated_by_us(p)]
    if foreign:
        shown = ", ".join(p.name + ("/" if p.is_dir() else "") for p in foreign[:6])
        more = f" and {len(foreign) - 6} more" if len(foreign) > 6 else ""
        raise ValueError(
            f"refusing to generate the built-in benchmark into {str(root.resolve())!r}: the folder is not empty and "
            f"was not made by `gmn data synth` (no {MARKER}); it holds {shown}{more}. Generation only writes into "
            "an empty folder or one it made itself. If this is real data (e.g. the AI2-THOR offline scenes), "
            "add its splits.json or unset env.synth_scenes_per_type; otherwise choose another folder.")
    root.mkdir(parents=True, exist_ok=True)
    _write_json(root / MARKER, {"generator": _generator_version(),
                                "note": "made by gmn data synth; the generator may write into this folder"})


@contextmanager
def generation_lock(root: Path):
    """Hold ``root``'s generation lock: a second process generating into the same folder (two runs
    of a study starting on a fresh machine) waits here instead of writing the same scene files."""
    with open(root / LOCK, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _write_json(path: Path, obj) -> None:
    atomic_write_text(path, json.dumps(obj))  # a temp name of its own per call: two first uses may both write the marker


def _check_visible(scene: Scene, cells: list[tuple[int, int]]) -> list[int]:
    """Objects not visible from any of a few candidate states facing them (cheap pre-check: the
    nearest reachable points within 1.5 m, the rotation closest to the bearing, both horizons)."""
    renderer = Renderer(scene.render_parts(), len(scene.objects))
    pts = np.array(cells, dtype=np.float64) * GRID  # (P, 2)
    failed = []
    for k, o in enumerate(scene.objects):
        ox, _, oz = o.position
        d = np.hypot(pts[:, 0] - ox, pts[:, 1] - oz)
        ok = False
        for p in np.argsort(d, kind="stable")[:8]:
            if d[p] > VISIBILITY_DISTANCE + max(o.size) / 2:
                break
            x, z = pts[p]
            bearing = np.degrees(np.arctan2(ox - x, oz - z)) % 360
            rot = int(round(bearing / 45.0)) % 8 * 45
            for h in (0, 30):
                if k in visible_objects(renderer.render(x, z, rot, h)):
                    ok = True
                    break
            if ok:
                break
        if not ok:
            failed.append(k)
    return failed


def build_scene(name: str, room_type: str, seed: int, categories, room_size=None) -> tuple[Scene, list]:
    """Layout + reachable grid, with every object visible from at least one reachable state."""
    for attempt in range(20):
        scene = make_scene(name, room_type, seed + attempt, categories, room_size)
        cells = reachable_points(scene)
        if len(cells) >= MIN_REACHABLE:
            break
    else:
        raise RuntimeError(f"{name}: no layout with >= {MIN_REACHABLE} reachable points in 20 attempts (room_size={room_size})")
    rng = np.random.default_rng([seed, 1])
    for _ in range(6):
        failed = _check_visible(scene, cells)
        if not failed:
            break
        moved = [k for k in failed if replace_object(scene, k, rng)]
        if not moved:
            break
    # What still cannot be seen (e.g. a floor object boxed in) is removed: a target must be findable.
    for k in sorted(_check_visible(scene, cells), reverse=True):
        scene.objects.pop(k)
    return scene, cells


def write_scene(root: Path, name: str, room_type: str, seed: int, vocab, perception: Perception,
                device: torch.device, autocast_dtype, images: bool = True, room_size=None,
                batch_size: int = 32, progress: bool = True) -> dict:
    """Generate one scene into ``root/name``; returns timing and size figures."""
    t0 = time.perf_counter()
    final = root / name
    tmp = root / f".{name}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    scene, cells = build_scene(name, room_type, seed, vocab.room_types[room_type], room_size)
    graph = state_graph(cells)
    keys = list(graph.nodes)
    renderer = Renderer(scene.render_parts(), len(scene.objects))
    labels = np.array([vocab.index(o.object_type) + 1 for o in scene.objects], dtype=np.float32)  # 1-based
    visible: dict[int, list[str]] = {k: [] for k in range(len(scene.objects))}
    n_det = 0
    t_render = t_net = 0.0
    files = {"resnet": h5py.File(tmp / "resnet18_featuremap.hdf5", "w"),
             "det": h5py.File(tmp / f"detr_features_{len(vocab)}cls.hdf5", "w")}
    if images:
        files["img"] = h5py.File(tmp / "images.hdf5", "w")
    try:
        bar = tqdm(total=len(keys), desc=name, unit="state", leave=False, disable=not progress)
        for start in range(0, len(keys), batch_size):
            chunk = keys[start : start + batch_size]
            ta = time.perf_counter()
            frames, dets = [], []
            for key in chunk:
                x, z, rot, hor = parse_state_key(key)
                fr = renderer.render(x, z, rot, hor)
                frames.append(fr.rgb)
                for k in visible_objects(fr):
                    visible[k].append(key)
                # Detection noise seeded per state: independent of batching and state order.
                dets.append(detect(fr, np.random.default_rng([seed, zlib.crc32(key.encode())])))
            tb = time.perf_counter()
            batch = torch.from_numpy(np.stack(frames)).to(device)  # (B, 300, 300, 3) uint8
            rois = torch.tensor([[b, *d.box_pixels] for b, ds in enumerate(dets) for d in ds],
                                dtype=torch.float32).reshape(-1, 5).to(device)
            with torch.inference_mode(), torch.autocast(device.type, dtype=autocast_dtype or torch.float32,
                                                        enabled=autocast_dtype is not None):
                c5, c4 = perception(batch)
            with torch.inference_mode():  # ROI-Align in fp32: its bf16 CPU kernel is far slower (docs/benchmark.md)
                roi = perception.roi_features(c5.float(), c4.float(), rois, IMAGE_SIZE)
            c5, roi = c5.float().cpu().numpy(), roi.cpu().numpy()
            t_render += tb - ta
            t_net += time.perf_counter() - tb
            r = 0
            for b, key in enumerate(chunk):
                files["resnet"].create_dataset(key, data=c5[b : b + 1], track_times=False)  # (1, 512, 7, 7)
                rows = np.zeros((len(dets[b]), DET_COLUMNS), dtype=np.float32)
                for i, d in enumerate(dets[b]):
                    rows[i, :256] = roi[r]
                    rows[i, 256] = d.score
                    rows[i, 257] = labels[d.object_index]
                    rows[i, 260:264] = d.box
                    r += 1
                files["det"].create_dataset(key, data=rows, track_times=False)
                n_det += len(rows)
                if images:
                    files["img"].create_dataset(key, data=frames[b], track_times=False, compression="gzip",
                                                compression_opts=4, chunks=frames[b].shape)
            bar.update(len(chunk))
        bar.close()
    finally:
        for f in files.values():
            f.close()
    missing = [scene.objects[k].object_id for k, v in visible.items() if not v]
    if missing:  # the pre-check renders a subset of these very states, so this cannot happen
        raise RuntimeError(f"{name}: objects visible from no state: {missing}")
    _write_json(tmp / "grid.json", [{"x": i * GRID, "y": AGENT_Y, "z": j * GRID} for i, j in cells])
    _write_json(tmp / "graph.json", json_graph.node_link_data(graph, edges="links"))
    _write_json(tmp / f"visible_object_map_{VISIBILITY_DISTANCE}.json",
                {scene.objects[k].object_id: v for k, v in visible.items()})
    meta = {
        "scene": name, "room_type": room_type, "seed": seed, "generator": _generator_version(),
        "vocabulary": vocab.name, "resnet_weights": perception.weights_tag,
        "resnet_precision": "bf16" if autocast_dtype == torch.bfloat16 else "fp32", "resnet_runtime": perception.runtime,
        "feature_source": feature_source(ROI_FEATURES, perception.weights_tag, perception.seed),
        "camera": {"height": CAMERA_HEIGHT, "fov": FOV_DEG, "image_size": IMAGE_SIZE, "rotations": list(ROTATIONS),
                   "horizons": [0, 30], "grid_size": GRID, "visibility_distance": VISIBILITY_DISTANCE},
        "room": {"bounds": list(scene.bounds), "notch": list(scene.notch) if scene.notch else None,
                 "wall_height": WALL_HEIGHT},
        "objects": [{"objectId": o.object_id, "objectType": o.object_type,
                     "position": dict(zip("xyz", o.position)), "bbox_size": dict(zip("xyz", o.size)),
                     "zone": o.zone, "blocks_movement": o.blocks} for o in scene.objects],
        "furniture": [{"type": f.type, "center": {"x": f.center[0], "z": f.center[1]},
                       "size": dict(zip(("across", "height", "deep"), f.size)), "yaw": f.yaw,
                       "footprint": list(f.footprint)} for f in scene.furniture],
        "num_reachable": len(cells), "num_states": len(keys),
    }
    _write_json(tmp / "metadata.json", meta)  # the finished-marker, written last
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    return {"scene": name, "states": len(keys), "reachable": len(cells), "objects": len(scene.objects),
            "detections": n_det, "seconds": time.perf_counter() - t0, "render_s": t_render, "net_s": t_net}


def synth(out: str = "data/synth", scenes_per_type: int = 2, seed: int = 0, room_types: list[str] | None = None,
          vocabulary: str = "ai2thor", images: bool = True, room_size: tuple[float, float] | None = None,
          batch_size: int = 32, precision: str = "auto", device: str = "auto", backbone_seed: int = 0,
          progress: bool = True, runtime: str = "auto", workers: int | None = None) -> list[dict]:
    """Generate the built-in procedural benchmark in the offline scene format.

    Args:
        out: root folder; scenes go to ``<out>/FloorPlanN/``, the split to ``<out>/splits.json``.
        scenes_per_type: K scenes per room type (30 = the AI2-THOR benchmark's size).
        seed: global seed; scene seeds are derived from (seed, scene name).
        room_types: subset of kitchen, living_room, bedroom, bathroom (default: all in the vocabulary).
        vocabulary: vocabulary name or JSON path; labels index its categories (1-based).
        images: also write images.hdf5 (300x300 RGB per state, gzip).
        room_size: (min, max) room side in metres for every room type (default: per type, 2.5-5.5 m).
        batch_size: frames per ResNet batch.
        precision: ResNet arithmetic: auto (bf16 where native), fp32 or bf16.
        device: torch device for the ResNet (auto: cuda if available).
        backbone_seed: seed of the random ResNet init when no ImageNet weights are cached.
        progress: show progress bars.
        runtime: what runs the ResNet trunk: auto (onnxruntime for fp32 on the CPU, else torch),
            torch or onnxruntime; the ROI features stay in torch. Recorded as ``resnet_runtime``.
        workers: scenes generated side by side, each process with ``threads // workers`` ResNet
            threads (``threads`` = torch's thread count). Default: one per thread on the CPU (at most
            8), one on CUDA. Rendering is single-threaded, so on the CPU two 1-thread workers keep
            both cores busy where one 2-thread process leaves one idle while it renders
            (docs/benchmark.md, *Workers*). The thread count per worker does not depend on how many
            scenes are left, so a resumed run writes the same bytes as an uninterrupted one.
    Returns:
        one dict of figures per scene generated now (skipped scenes are not listed).
    """
    vocab = load_vocabulary(vocabulary)
    types = list(room_types) if room_types else [t for t in ROOM_TYPE_OFFSETS if t in vocab.room_types]
    for t in types:
        if t not in ROOM_TYPE_OFFSETS or t not in vocab.room_types:
            raise ValueError(f"room_types: {t!r} is not one of {[r for r in ROOM_TYPE_OFFSETS if r in vocab.room_types]}")
    if room_size is not None:
        room_size = (float(room_size[0]), float(room_size[1]))
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    check_runtime(runtime)  # before any work: bad input leaves the folder untouched
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be an integer >= 1 (or None for one per CPU thread), got {workers!r}")
    splits = make_splits(scenes_per_type)
    root = Path(out)
    claim_output_folder(root)
    with generation_lock(root):
        stats = _generate(root, types, scenes_per_type, seed, vocab, images, room_size, batch_size, precision,
                          device, backbone_seed, progress, runtime, workers)
        # Written last: a reader that finds splits.json finds every scene it lists finished.
        _write_json(root / "splits.json", {s: [f"FloorPlan{ROOM_TYPE_OFFSETS[t] + k}" for t in types for k in ks]
                                           for s, ks in splits.items()})
    return stats


MAX_AUTO_WORKERS = 8


def resolve_workers(workers: int | None, device: torch.device, threads: int) -> tuple[int, int]:
    """-> (worker processes, ResNet threads per worker) for ``threads`` CPU threads."""
    if workers is None:
        workers = 1 if device.type == "cuda" else max(1, min(threads, MAX_AUTO_WORKERS))
    return workers, max(1, threads // workers)


def _make_perception(backbone_seed: int, dev: torch.device, precision: str, runtime: str, threads: int):
    """The ResNet perception of one generating process -> (perception, autocast dtype)."""
    perception = Perception(backbone_seed).to(dev).eval()
    autocast_dtype = resolve_precision(precision, dev)
    if autocast_dtype is not None and dev.type == "cpu":
        perception = perception.to(memory_format=torch.channels_last)
    if resolve_runtime(runtime, dev, autocast_dtype) == "onnxruntime":
        perception.use_onnxruntime(threads)
    return perception, autocast_dtype


_WORKER: dict = {}  # a worker process's perception, built once by _worker_init


def _worker_init(backbone_seed: int, device: str, precision: str, runtime: str, threads: int) -> None:
    torch.set_num_threads(threads)
    dev = torch.device(device)
    _WORKER["dev"] = dev
    _WORKER["perception"], _WORKER["autocast_dtype"] = _make_perception(backbone_seed, dev, precision, runtime, threads)


def _worker_scene(args: tuple) -> dict:
    root, name, t, seed, vocab, images, room_size, batch_size = args
    return write_scene(root, name, t, seed, vocab, _WORKER["perception"], _WORKER["dev"], _WORKER["autocast_dtype"],
                       images=images, room_size=room_size, batch_size=batch_size, progress=False)


def _generate(root: Path, types: list[str], scenes_per_type: int, seed: int, vocab, images: bool,
              room_size: tuple[float, float] | None, batch_size: int, precision: str, device: str,
              backbone_seed: int, progress: bool, runtime: str, workers: int | None) -> list[dict]:
    """Write every scene of ``types`` × ``scenes_per_type`` not yet finished (under the lock)."""
    todo = [(f"FloorPlan{ROOM_TYPE_OFFSETS[t] + k}", t) for t in types for k in range(1, scenes_per_type + 1)]
    todo = [(n, t) for n, t in todo if not (root / n / "metadata.json").is_file()]
    if not todo:
        return []
    dev = torch.device(("cuda" if torch.cuda.is_available() else "cpu") if device == "auto" else device)
    n_workers, threads = resolve_workers(workers, dev, torch.get_num_threads())
    jobs = [(root, name, t, scene_seed(seed, name), vocab, images, room_size, batch_size) for name, t in todo]
    if n_workers == 1:  # in this process, with per-scene progress bars
        perception, autocast_dtype = _make_perception(backbone_seed, dev, precision, runtime, threads)
        pool = nullcontext()
        scenes = (write_scene(*job[:5], perception, dev, autocast_dtype, images=images, room_size=room_size,
                              batch_size=batch_size, progress=progress) for job in jobs)
    else:  # spawned, not forked: a fork would inherit torch's and onnxruntime's thread pools half-made
        import multiprocessing

        pool = multiprocessing.get_context("spawn").Pool(min(n_workers, len(jobs)), initializer=_worker_init,
                                                         initargs=(backbone_seed, str(dev), precision, runtime, threads))
        scenes = pool.imap_unordered(_worker_scene, jobs)
    stats = []
    with pool:
        for s in tqdm(scenes, total=len(jobs), desc="scenes", unit="scene", disable=not progress):
            stats.append(s)
            if progress:
                tqdm.write(f"{s['scene']}: {s['states']} states, {s['objects']} objects, {s['seconds']:.1f} s "
                           f"(render {s['render_s']:.1f} s, resnet {s['net_s']:.1f} s)")
    order = {name: i for i, (name, _) in enumerate(todo)}
    return sorted(stats, key=lambda s: order[s["scene"]])  # workers finish out of order
