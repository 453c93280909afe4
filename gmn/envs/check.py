"""The quick data check `gmn fit` runs once per scene before training, so a missing HDF5
entry is named up front instead of mid-rollout, when an episode first reaches that state; and the
one feature source of the training data, which the checkpoint records."""

from __future__ import annotations

import json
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


def data_feature_source(data_dir: str | Path, splits: tuple[str, ...] = ("train", "val"), vocabulary: str = "ai2thor",
                        room_types: list[str] | None = None) -> dict:
    """The one ``feature_source`` of every scene of ``splits`` (``OfflineScene.feature_source``),
    recorded in checkpoints so an export can rebuild the same perception. ValueError when scenes disagree."""
    root = Path(data_dir)
    sources: dict[str, list[str]] = {}
    for name in sorted({n for split in splits for n in list_scenes(root, split)}):
        scene = OfflineScene(root / name, vocabulary)
        if room_types is not None and scene.room_type not in room_types:
            continue
        sources.setdefault(json.dumps(scene.feature_source, sort_keys=True), []).append(name)
    if not sources:
        raise ValueError(f"env.data_dir={str(data_dir)!r}: no scene in splits {list(splits)}")
    if len(sources) > 1:
        detail = "; ".join(f"{src} in {names[:3]}{' ...' if len(names) > 3 else ''}" for src, names in sources.items())
        raise ValueError(f"env.data_dir={str(data_dir)!r}: scenes with different feature sources ({detail}); "
                         "a policy can only learn one feature space: train on scenes of one perception")
    return json.loads(next(iter(sources)))
