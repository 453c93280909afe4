"""The quick data check `gmn fit` runs once per scene before training, so a missing HDF5
entry is named up front instead of mid-rollout, when an episode first reaches that state."""

from __future__ import annotations

from pathlib import Path

from gmn.envs.offline import OfflineScene
from gmn.data.scenes import list_scenes


def check_scenes(data_dir: str | Path, splits: tuple[str, ...] = ("train", "val"), vocabulary: str = "ai2thor",
                 room_types: list[str] | None = None) -> int:
    """``OfflineScene.validate(quick=True)`` on every scene of ``splits`` (of ``room_types``): every
    state of graph.json has an entry in each feature file. Raises SceneFormatError naming the scene,
    the file and missing states; returns the number of scenes checked."""
    root = Path(data_dir)
    names = sorted({n for split in splits for n in list_scenes(root, split)})
    checked = 0
    for name in names:
        scene = OfflineScene(root / name, vocabulary)
        if room_types is not None and scene.room_type not in room_types:
            continue
        scene.validate(quick=True)
        checked += 1
    return checked
