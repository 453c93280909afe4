"""Object vocabularies as data: configuration, never hard-coded (AI2-THOR has 22 categories,
RoboTHOR 12, a robot its own).

A vocabulary is a JSON file with ``name``, ``categories`` (the node order of the object graph and
the 1-based label order of the offline detection files) and ``room_types`` (which categories can
occur, and be sampled as targets, in each room type).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

VOCABULARY_DIR = Path(__file__).parent / "vocabularies"

# AI2-THOR scene numbering: FloorPlan{offset + k}, k = 1..30 (docs/task.md, *Splits*).
ROOM_TYPE_OFFSETS = {"kitchen": 0, "living_room": 200, "bedroom": 300, "bathroom": 400}


@dataclass(frozen=True)
class Vocabulary:
    name: str
    categories: tuple[str, ...]
    room_types: dict[str, tuple[str, ...]]

    def __len__(self) -> int:
        return len(self.categories)

    def index(self, category: str) -> int:
        """0-based node index of ``category``; ValueError naming the vocabulary if unknown."""
        try:
            return self.categories.index(category)
        except ValueError:
            raise ValueError(
                f"category {category!r} is not in vocabulary {self.name!r} "
                f"(expected one of {list(self.categories)})"
            ) from None

    @classmethod
    def from_dict(cls, d: dict, source: str = "<dict>") -> "Vocabulary":
        for key in ("name", "categories", "room_types"):
            if key not in d:
                raise ValueError(f"vocabulary {source}: missing key {key!r}")
        cats = tuple(d["categories"])
        if len(set(cats)) != len(cats):
            raise ValueError(f"vocabulary {source}: duplicate categories")
        rooms = {}
        for room, members in d["room_types"].items():
            unknown = sorted(set(members) - set(cats))
            if unknown:
                raise ValueError(f"vocabulary {source}: room type {room!r} lists unknown categories {unknown}")
            rooms[room] = tuple(members)
        return cls(name=d["name"], categories=cats, room_types=rooms)


@lru_cache(maxsize=None)
def load_vocabulary(name_or_path: str) -> Vocabulary:
    """Load a shipped vocabulary by name (``ai2thor``, ``robothor``) or any JSON file by path."""
    path = Path(name_or_path)
    if not path.suffix:
        path = VOCABULARY_DIR / f"{name_or_path}.json"
    if not path.is_file():
        shipped = sorted(p.stem for p in VOCABULARY_DIR.glob("*.json"))
        raise ValueError(f"vocabulary {name_or_path!r} not found (shipped: {shipped}, or give a path to a JSON file)")
    return Vocabulary.from_dict(json.loads(path.read_text()), source=str(path))
