"""Top-down map of a scene from the offline format alone (docs/data_format.md).

Reads ``grid.json`` (reachable points) and, when present, ``metadata.json`` (objects; the built-in
generator also writes room bounds and furniture footprints) — so it works on real AI2-THOR
offline data too, which has objects but not our furniture. Objects missing from metadata are
recovered from the ids in ``visible_object_map_1.5.json`` ("Type|x|y|z").

Colours: reachable floor light grey, furniture brown, other objects grey dots, target instances
red, related categories green with opacity by prior weight, the agent path blue with a green start
and a red-ringed end marker (the end arrow shows the final heading).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import cv2
import numpy as np

GRID = 0.25
PX_PER_M = 96
MARGIN = 0.6  # metres around the content


def _objects(scene: Path) -> list[dict]:
    meta_path = scene / "metadata.json"
    objs: list[dict] = []
    if meta_path.is_file():
        meta = json.loads(meta_path.read_text())
        objs = meta.get("objects", []) if isinstance(meta, dict) else meta
    if not objs:
        vis_path = scene / "visible_object_map_1.5.json"
        if vis_path.is_file():
            for oid in json.loads(vis_path.read_text()):
                t, x, y, z = oid.split("|")[:4]
                objs.append({"objectId": oid, "objectType": t, "position": {"x": float(x), "y": float(y), "z": float(z)}})
    return objs


def draw_topdown(scene_dir: str, target: str | None = None, related: dict[str, float] | None = None,
                 path: list[str] | None = None, out_png: str | None = None) -> np.ndarray:
    """Draw the map; returns (H, W, 3) uint8 RGB and writes it to ``out_png`` if given.

    Args:
        scene_dir: a scene folder of the offline format.
        target: a category (all its instances red) or one objectId.
        related: category -> prior weight in [0, 1] (drawn green, stronger = more opaque).
        path: state keys ``"x|z|rotation|horizon"`` of the agent's trajectory.
    """
    scene = Path(scene_dir)
    grid_path = scene / "grid.json"
    if not grid_path.is_file():
        raise ValueError(f"scene_dir must be an offline scene folder with grid.json, got {scene_dir!r}")
    pts = np.array([[p["x"], p["z"]] for p in json.loads(grid_path.read_text())], dtype=np.float64).reshape(-1, 2)
    meta = json.loads((scene / "metadata.json").read_text()) if (scene / "metadata.json").is_file() else {}
    meta = meta if isinstance(meta, dict) else {}
    objs = _objects(scene)
    xs = list(pts[:, 0]) + [o["position"]["x"] for o in objs]
    zs = list(pts[:, 1]) + [o["position"]["z"] for o in objs]
    room = (meta.get("room") or {}).get("bounds")
    if room:
        xs += [room[0], room[2]]
        zs += [room[1], room[3]]
    if not xs:
        raise ValueError(f"{scene_dir}: nothing to draw (empty grid.json and no objects)")
    x0, x1 = min(xs) - MARGIN, max(xs) + MARGIN
    z0, z1 = min(zs) - MARGIN, max(zs) + MARGIN
    w, h = int(math.ceil((x1 - x0) * PX_PER_M)), int(math.ceil((z1 - z0) * PX_PER_M))

    def px(x: float, z: float) -> tuple[int, int]:  # +z is up on the map, +x right
        return int(round((x - x0) * PX_PER_M)), int(round((z1 - z) * PX_PER_M))

    img = np.full((h, w, 3), 255, dtype=np.uint8)
    if room:
        cv2.rectangle(img, px(room[0], room[3]), px(room[2], room[1]), (235, 232, 225), -1)
        cv2.rectangle(img, px(room[0], room[3]), px(room[2], room[1]), (60, 60, 60), 3)
        notch = meta["room"].get("notch")
        if notch:
            cv2.rectangle(img, px(notch[0], notch[3]), px(notch[2], notch[1]), (120, 120, 120), -1)
    half = GRID / 2 * 0.9
    for x, z in pts:
        cv2.rectangle(img, px(x - half, z + half), px(x + half, z - half), (205, 205, 205), -1)
    for f in meta.get("furniture", []):
        fx0, fz0, fx1, fz1 = f["footprint"]
        cv2.rectangle(img, px(fx0, fz1), px(fx1, fz0), (176, 140, 100), -1)
        cv2.rectangle(img, px(fx0, fz1), px(fx1, fz0), (110, 80, 50), 1)
        cv2.putText(img, f["type"], (px(fx0, fz1)[0] + 2, px(fx0, fz1)[1] + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (70, 50, 30), 1, cv2.LINE_AA)
    for o in objs:  # floor-standing objects (Fridge, Chair, ...) block cells: show their footprint
        if o.get("blocks_movement") and "bbox_size" in o:
            c, b = o["position"], o["bbox_size"]
            a, z = px(c["x"] - b["x"] / 2, c["z"] + b["z"] / 2), px(c["x"] + b["x"] / 2, c["z"] - b["z"] / 2)
            cv2.rectangle(img, a, z, (170, 170, 180), -1)
    related = related or {}
    for o in objs:
        c = px(o["position"]["x"], o["position"]["z"])
        is_target = target is not None and (o["objectType"] == target or o.get("objectId") == target)
        if is_target:
            cv2.circle(img, c, 9, (220, 30, 30), -1)
            cv2.circle(img, c, 9, (90, 0, 0), 2)
        elif o["objectType"] in related:
            a = float(np.clip(related[o["objectType"]], 0.0, 1.0))
            col = tuple(int(round(255 * (1 - a) + v * a)) for v in (30, 170, 60))
            cv2.circle(img, c, 7, col, -1)
            cv2.circle(img, c, 7, (20, 100, 40), 1)
        else:
            cv2.circle(img, c, 4, (110, 110, 110), -1)
        if is_target or o["objectType"] in related:
            cv2.putText(img, o["objectType"], (c[0] + 9, c[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (30, 30, 30), 1, cv2.LINE_AA)
    if path:
        xy = []
        for key in path:
            parts = key.split("|")
            if len(parts) != 4:
                raise ValueError(f"path: state keys must look like 'x|z|rotation|horizon', got {key!r}")
            xy.append((float(parts[0]), float(parts[1]), int(float(parts[2]))))
        poly = np.array([px(x, z) for x, z, _ in xy], dtype=np.int32)
        cv2.polylines(img, [poly], False, (40, 90, 220), 3, cv2.LINE_AA)
        cv2.circle(img, tuple(int(v) for v in poly[0]), 8, (40, 180, 60), -1)
        ex, ez, er = xy[-1]
        end = tuple(int(v) for v in poly[-1])
        tip = px(ex + 0.3 * math.sin(math.radians(er)), ez + 0.3 * math.cos(math.radians(er)))
        cv2.arrowedLine(img, end, tip, (40, 90, 220), 2, cv2.LINE_AA, tipLength=0.35)
        cv2.circle(img, end, 8, (220, 30, 30), 2)
    if out_png:
        tmp = f"{out_png}.tmp.png"
        os.makedirs(os.path.dirname(os.path.abspath(out_png)), exist_ok=True)
        cv2.imwrite(tmp, cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        os.replace(tmp, out_png)
    return img
