"""Visibility (docs/task.md, *Success*: in view, not occluded, within 1.5 m) and the simulated object detector.

Both read the renderer's object-instance buffer, so occlusion is exact: an object hidden behind a
wall or a piece of furniture owns no pixels. ``visible_objects`` counts only pixels whose ray
distance is within ``max_distance`` (the analogue of AI2-THOR's visibility points), so an object
whose nearest surface is farther than 1.5 m is never visible.

The detector reports every object with enough pixels at any distance (DETR in the field's data
detects beyond 1.5 m too). Boxes are the pixel extent of the visible part, jittered slightly;
scores grow with the visible fraction (visible pixels / pixels the object would cover unoccluded)
and the apparent size, with seeded noise; low-score detections are dropped (misses).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gmn.envs.synth.render import Frame

VISIBILITY_DISTANCE = 1.5
MIN_VISIBLE_PIXELS = 10  # of 300 x 300: a CellPhone at 1.5 m covers ~40
MIN_DETECTION_PIXELS = 16
MIN_SCORE = 0.3


@dataclass
class Detection:
    object_index: int  # index into scene.objects
    score: float
    box: np.ndarray  # (4,) float32 (x1, y1, x2, y2) normalised to [0, 1]
    box_pixels: np.ndarray  # (4,) float32 in image pixels, for ROI pooling


def visible_objects(frame: Frame, max_distance: float = VISIBILITY_DISTANCE,
                    min_pixels: int = MIN_VISIBLE_PIXELS) -> list[int]:
    """Indices of the objects visible in ``frame`` (sorted)."""
    ids = frame.object_id[frame.distance <= max_distance]
    counts = np.bincount(ids.ravel(), minlength=len(frame.unoccluded_area))
    return [int(k) - 1 for k in np.flatnonzero(counts >= min_pixels) if k > 0]


def detect(frame: Frame, rng: np.random.Generator, min_pixels: int = MIN_DETECTION_PIXELS,
           min_score: float = MIN_SCORE) -> list[Detection]:
    """Detections in ``frame``, in object order; ``rng`` is seeded per state for reproducibility."""
    h, w = frame.object_id.shape
    counts = np.bincount(frame.object_id.ravel(), minlength=len(frame.unoccluded_area))
    out = []
    for k in np.flatnonzero(counts >= min_pixels):
        if k == 0:
            continue
        rows, cols = np.nonzero(frame.object_id == k)
        visible = float(counts[k])
        frac = min(1.0, visible / max(float(frame.unoccluded_area[k]), 1.0))
        size = 1.0 - np.exp(-visible / 150.0)
        score = float(np.clip(0.25 + 0.45 * frac + 0.3 * size + rng.normal(0.0, 0.05), 0.01, 0.99))
        box = np.array([cols.min(), rows.min(), cols.max() + 1, rows.max() + 1], dtype=np.float64)
        bw, bh = box[2] - box[0], box[3] - box[1]
        box += rng.normal(0.0, 0.02, 4) * [bw, bh, bw, bh]  # a detector's box is not pixel-exact
        box = np.clip(box, 0, [w, h, w, h])
        if box[2] - box[0] < 1 or box[3] - box[1] < 1 or score < min_score:
            continue
        out.append(Detection(int(k) - 1, score, (box / [w, h, w, h]).astype(np.float32), box.astype(np.float32)))
    return out
