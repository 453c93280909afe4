"""Calibration frames for the static int8 perception models (``gmn export --quantize_resnet int8``,
``--quantize_detector int8_static``; docs/export.md).

Static quantization fixes every activation's int8 range from frames run through the float model,
so the frames must look like the robot's. Two sources, each a list of the model's inputs:

- ``benchmark_frames``: frames rendered by the built-in benchmark's renderer (one scene per room
  type, seeded, states evenly spaced), resized to 224² the way ``gmn-edge`` resizes a camera frame
  (``cv2.INTER_AREA``), with the benchmark detector's best box per category (``best_per_category``,
  as the env reduces the data's detections) — the robot's inputs for a
  policy trained on the benchmark;
- ``image_folder_frames``: the robot's own images (``*.png`` / ``*.jpg`` in a folder), for a policy
  trained on real or AI2-THOR images; without boxes (no category detected).

Frames of the ROI model (a benchmark-trained policy) carry ``det_boxes`` / ``det_scores`` too:
its ROI head stays float32, but calibration runs the whole graph.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
ROOM_SIZE = (2.5, 4.0)
"""Room side range of the calibration scenes (m): inside the benchmark's default range."""


def _resize(rgb: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """uint8 RGB (H, W, 3) → (1, h, w, 3), as ``gmn-edge`` prepares a camera frame."""
    import cv2

    if rgb.shape[:2] != tuple(size):
        rgb = cv2.resize(rgb, (size[1], size[0]), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(rgb)[None]


def _no_boxes(num_nodes: int) -> dict[str, np.ndarray]:
    return {"det_boxes": np.zeros((1, num_nodes, 4), np.float32), "det_scores": np.zeros((1, num_nodes), np.float32)}


def benchmark_frames(count: int, size: tuple[int, int], num_nodes: Optional[int] = None,
                     vocabulary: str = "ai2thor", seed: int = 0) -> list[dict[str, np.ndarray]]:
    """``count`` rendered benchmark frames, spread over one scene of each room type; with ``num_nodes``
    also the detector's best box and score per category (the vocabulary's order), as the robot feeds
    the ROI model."""
    import zlib

    from gmn.data.vocabulary import load_vocabulary
    from gmn.envs.offline import BOX_COLUMNS, DETECTION_COLUMNS, LABEL_COLUMN, SCORE_COLUMN, best_per_category
    from gmn.envs.synth.detector import detect
    from gmn.envs.synth.generate import build_scene, scene_seed
    from gmn.envs.synth.grid import parse_state_key, state_graph
    from gmn.envs.synth.render import Renderer

    if count < 1:
        raise ValueError(f"calibration frames: count={count}, expected >= 1")
    vocab = load_vocabulary(vocabulary)
    types = list(vocab.room_types)
    per_type = [count // len(types) + (i < count % len(types)) for i in range(len(types))]
    frames = []
    for i, (room_type, n) in enumerate(zip(types, per_type)):
        if n == 0:
            continue
        name = f"Calibration{i}"
        scene, cells = build_scene(name, room_type, scene_seed(seed, name), vocab.room_types[room_type], ROOM_SIZE)
        keys = sorted(state_graph(cells).nodes)
        renderer = Renderer(scene.render_parts(), len(scene.objects))
        for key in (keys[j] for j in np.linspace(0, len(keys) - 1, n).round().astype(int)):
            fr = renderer.render(*parse_state_key(key))
            item = {"image": _resize(fr.rgb, size)}
            if num_nodes is not None:  # the detector's rows, reduced per category as the env gives them to the policy
                dets = detect(fr, np.random.default_rng([seed, zlib.crc32(key.encode())]))
                rows = np.zeros((len(dets), DETECTION_COLUMNS), np.float32)
                for r, d in enumerate(dets):
                    rows[r, SCORE_COLUMN] = d.score
                    rows[r, LABEL_COLUMN] = vocab.index(scene.objects[d.object_index].object_type) + 1  # 1-based
                    rows[r, BOX_COLUMNS] = d.box
                _, boxes, scores = best_per_category(rows, num_nodes)
                item.update(det_boxes=boxes[None], det_scores=scores[None])
            frames.append(item)
    return frames


def image_folder_frames(folder: str, count: int, size: tuple[int, int],
                        num_nodes: Optional[int] = None) -> list[dict[str, np.ndarray]]:
    """Up to ``count`` images of ``folder`` (sorted by name, evenly spaced), RGB, resized to ``size``."""
    import cv2

    root = Path(folder)
    if not root.is_dir():
        raise ValueError(f"calibration_images={folder!r}: not a folder (expected a folder of .png / .jpg camera frames)")
    files = sorted(p for p in root.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise ValueError(f"calibration_images={folder!r}: no .png / .jpg images in it")
    pick = [files[j] for j in sorted(set(np.linspace(0, len(files) - 1, min(count, len(files))).round().astype(int)))]
    frames = []
    for path in pick:
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"calibration_images: {path} is not a readable image")
        item = {"image": _resize(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), size)}
        if num_nodes is not None:
            item.update(_no_boxes(num_nodes))
        frames.append(item)
    return frames
