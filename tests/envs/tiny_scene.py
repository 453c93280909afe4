"""A tiny hand-built scene in the offline format (docs/data_format.md), written independently of the reader.

Layout (x right, z up; cells 0.25 m; ``#`` a wall, ``I`` an isolated cell no move reaches)::

    z=0.75   .  .  .     I      Fridge ahead of (0.50, 0.75) facing +z
    z=0.50   .  #  .
    z=0.25   .  .  .
    z=0.00   .  .  .            Sinks behind the bottom row (facing -z)
           x=0 .25 .50  1.00

States: every cell × 8 rotations × horizons {0, 30}. Edges are written here by plain geometry
(the reader must recover them); visibility is chosen by hand.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import networkx as nx
import numpy as np
from networkx.readwrite import json_graph

CELLS = [(x, z) for z in (0.0, 0.25, 0.5, 0.75) for x in (0.0, 0.25, 0.5) if (x, z) != (0.25, 0.5)] + [(1.0, 0.75)]
WALL = (0.25, 0.5)
ISOLATED = (1.0, 0.75)
ROTATIONS = tuple(range(0, 360, 45))
HORIZONS = (0, 30)
# heading -> (dx, dz) for MoveAhead, AI2-THOR convention (0 faces +z, 90 faces +x).
AHEAD = {0: (0, 1), 45: (1, 1), 90: (1, 0), 135: (1, -1), 180: (0, -1), 225: (-1, -1), 270: (-1, 0), 315: (-1, 1)}

KITCHEN_VISIBILITY = {
    "Fridge|0.50|0.90|1.00": ["0.50|0.75|0|0", "0.50|0.75|0|30", "0.25|0.75|45|0"],
    "Sink|0.00|0.90|-0.25": ["0.00|0.00|180|30"],
    "Sink|0.50|0.90|-0.25": ["0.50|0.00|180|0", "0.50|0.00|225|0"],
    "Microwave|0.50|1.50|1.00": [],  # present, never visible -> not a valid target
    "Mug|0.25|0.90|0.00": ["0.25|0.00|0|30"],  # not in the vocabulary
}
LIVING_VISIBILITY = {
    "Television|0.00|1.00|1.00": ["0.00|0.75|0|0", "0.00|0.75|315|0"],
    "Laptop|0.50|0.50|-0.25": ["0.50|0.00|180|30"],
    "Fridge|0.50|0.90|1.00": ["0.50|0.75|0|0"],  # not a living-room target
}


def key(x: float, z: float, rotation: int, horizon: int) -> str:
    return f"{x:0.2f}|{z:0.2f}|{rotation:d}|{horizon:d}"


def all_states() -> list[str]:
    return [key(x, z, r, h) for (x, z) in CELLS for r in ROTATIONS for h in HORIZONS]


def build_graph() -> nx.DiGraph:
    g = nx.DiGraph()
    cells = set(CELLS)
    for x, z in CELLS:
        for r in ROTATIONS:
            for h in HORIZONS:
                s = key(x, z, r, h)
                g.add_node(s)
                g.add_edge(s, key(x, z, (r + 45) % 360, h))
                g.add_edge(s, key(x, z, (r - 45) % 360, h))
                if h == 0:
                    g.add_edge(s, key(x, z, r, 30))
                else:
                    g.add_edge(s, key(x, z, r, 0))
                dx, dz = AHEAD[r]
                nxt = (x + 0.25 * dx, z + 0.25 * dz)
                if nxt in cells and nxt != ISOLATED and (x, z) != ISOLATED:
                    g.add_edge(s, key(*nxt, r, h))
    return g


def detection_rows(rng: np.random.Generator, num_categories: int) -> np.ndarray:
    k = int(rng.integers(0, 4))
    rows = np.zeros((k + 1, 264), np.float32)  # the extra row is label-0 padding
    rows[:k, :256] = rng.standard_normal((k, 256))
    rows[:k, 256] = rng.uniform(0.05, 1.0, k)
    rows[:k, 257] = rng.integers(1, num_categories + 1, k)
    xy = rng.uniform(0, 150, (k, 2))
    rows[:k, 260:262] = xy
    rows[:k, 262:264] = xy + rng.uniform(1, 150, (k, 2))  # pixels of a 300×300 frame
    return rows


# A state with hand-made detections: two Fridges (best score 0.9) and one Sink, boxes in pixels.
HAND_STATE = "0.00|0.00|0|0"


def hand_rows() -> np.ndarray:
    rows = np.zeros((3, 264), np.float32)
    rows[0, :256], rows[0, 256], rows[0, 257], rows[0, 260:264] = 1.0, 0.4, 9, (0, 0, 30, 30)  # Fridge
    rows[1, :256], rows[1, 256], rows[1, 257], rows[1, 260:264] = 2.0, 0.9, 9, (30, 60, 150, 300)  # Fridge
    rows[2, :256], rows[2, 256], rows[2, 257], rows[2, 260:264] = 3.0, 0.7, 19, (0, 150, 300, 300)  # Sink
    return rows


def write_scene(
    root: Path, name: str, visibility: dict, seed: int = 0, num_categories: int = 22,
    metadata: dict | None = None, images: bool = False,
) -> Path:
    d = Path(root) / name
    d.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    (d / "grid.json").write_text(json.dumps([{"x": x, "y": 0.9, "z": z} for x, z in CELLS]))
    (d / "graph.json").write_text(json.dumps(json_graph.node_link_data(build_graph(), edges="links")))
    (d / "visible_object_map_1.5.json").write_text(json.dumps(visibility))
    meta = {"objects": [{"objectId": o, "objectType": o.split("|")[0]} for o in visibility]}
    meta.update(metadata or {})
    (d / "metadata.json").write_text(json.dumps(meta))
    with h5py.File(d / "resnet18_featuremap.hdf5", "w") as f:
        for s in all_states():
            f.create_dataset(s, data=rng.random((1, 512, 7, 7), dtype=np.float32))
    with h5py.File(d / f"detr_features_{num_categories}cls.hdf5", "w") as f:
        for s in all_states():
            f.create_dataset(s, data=hand_rows() if s == HAND_STATE else detection_rows(rng, num_categories))
    if images:
        with h5py.File(d / "images.hdf5", "w") as f:
            for s in all_states():
                f.create_dataset(s, data=rng.integers(0, 255, (8, 8, 3), dtype=np.uint8))
    return d


def write_split_root(root: Path) -> Path:
    """A generator-style root: a kitchen and a living room with room types in metadata.json and a
    splits.json (train: scene_a; test: scene_a, scene_b)."""
    write_scene(root, "scene_a", KITCHEN_VISIBILITY, seed=5, metadata={"room_type": "kitchen"})
    write_scene(root, "scene_b", LIVING_VISIBILITY, seed=6, metadata={"room_type": "living_room"})
    (root / "splits.json").write_text(json.dumps({"train": ["scene_a"], "val": [], "test": ["scene_a", "scene_b"]}))
    return root
