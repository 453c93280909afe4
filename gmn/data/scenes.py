"""Scene names, room types and train/val/test splits of an offline data root (docs/task.md, *Splits*).

Two kinds of roots are supported by the same rules:

* our generated benchmark (``gmn data synth``) writes ``<root>/splits.json`` =
  ``{"train": [...], "val": [...], "test": [...]}``; that file is the truth when present;
* the real AI2-THOR offline data (``AI2Thor_offline_data_2.0.2``) has no split file, so the field's
  rule by FloorPlan number applies: ``FloorPlan{offset + k}`` with k 1–20 train, odd 21–29 val,
  even 22–30 test, and the offset (0 / 200 / 300 / 400) giving the room type
  (``gmn.data.vocabulary.ROOM_TYPE_OFFSETS``).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from gmn.data.vocabulary import ROOM_TYPE_OFFSETS

SPLITS = ("train", "val", "test")
SPLITS_FILE = "splits.json"
# A folder is a scene when it has the state graph; every other file of docs/data_format.md is checked on open.
SCENE_MARKER = "graph.json"

# "FloorPlan12", "FloorPlan212_physics" (SAVN's naming) -> 12, 212.
_FLOORPLAN = re.compile(r"^FloorPlan(\d+)(?:_physics)?$")


def floorplan_number(name: str) -> int | None:
    """The N of an AI2-THOR scene name ``FloorPlanN`` (optionally ``_physics``), else None."""
    m = _FLOORPLAN.match(name)
    return int(m.group(1)) if m else None


def floorplan_room_type(name: str) -> str | None:
    """Room type from the FloorPlan number (1–30 kitchen, 201–230 living room, ...), else None."""
    n = floorplan_number(name)
    if n is None:
        return None
    for room, offset in ROOM_TYPE_OFFSETS.items():
        if 1 <= n - offset <= 30:
            return room
    return None


def floorplan_split(name: str) -> str | None:
    """The field's split of an AI2-THOR scene name, or None when it is not a numbered FloorPlan."""
    n = floorplan_number(name)
    if n is None or floorplan_room_type(name) is None:
        return None
    k = n % 100
    if k <= 20:
        return "train"
    return "val" if k % 2 == 1 else "test"


def room_type_from_name(name: str) -> str | None:
    """Room type of a scene name: the FloorPlan rule first, then a room-type word in the name
    (``living_room_003`` -> ``living_room``). None when neither applies."""
    room = floorplan_room_type(name)
    if room is not None:
        return room
    lowered = name.lower()
    # Longest first so "living_room" wins over any shorter name it might contain.
    for room in sorted(ROOM_TYPE_OFFSETS, key=len, reverse=True):
        if room in lowered or room.replace("_", "") in lowered:
            return room
    return None


def read_splits(data_dir: str | Path) -> dict[str, list[str]] | None:
    """``<data_dir>/splits.json`` validated, or None when the root has none (real AI2-THOR data)."""
    path = Path(data_dir) / SPLITS_FILE
    if not path.is_file():
        return None
    try:
        splits = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(splits, dict) or any(not isinstance(splits.get(s, []), list) for s in SPLITS):
        raise ValueError(f"{path}: expected {{'train': [...], 'val': [...], 'test': [...]}} of scene names")
    return {s: [str(x) for x in splits.get(s, [])] for s in SPLITS}


def list_scenes(data_dir: str | Path, split: str) -> list[str]:
    """Scene folder names of ``split`` under ``data_dir``, sorted.

    With a ``splits.json`` the listed scenes are returned (each must exist); without one, every
    sub-folder holding a ``graph.json`` whose FloorPlan number falls in ``split`` by the field's rule.
    """
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    root = Path(data_dir)
    if not root.is_dir():
        raise ValueError(f"data_dir {str(root)!r} is not a directory "
                         "(expected an offline data root, docs/data_format.md)")
    splits = read_splits(root)
    if splits is not None:
        names = sorted(splits[split])
        missing = [n for n in names if not (root / n / SCENE_MARKER).is_file()]
        if missing:
            raise ValueError(f"{root / SPLITS_FILE}: split {split!r} lists scenes without {SCENE_MARKER}: {missing[:5]}")
        return names
    names = sorted(p.name for p in root.iterdir() if (p / SCENE_MARKER).is_file() and floorplan_split(p.name) == split)
    return sorted(names, key=lambda n: (floorplan_number(n) or 0, n))
