"""Fixed evaluation episodes: 250 per room type, the same list for every run and method (docs/task.md).

``gmn data episodes --data_dir DIR --split test`` samples, per room type of the split, episodes
(scene, target, start state, shortest path L) and writes them as JSON; ``ObjectNavEnv(episodes=...)``
or ``env.reset(options={"episode": ep})`` plays them. The same seed gives the same file, byte for byte.
``candidate_targets`` / ``candidate_starts`` are the protocol's sampling rules, which the env's
random episodes (``ObjectNavEnv.reset``) follow too.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from gmn.data.vocabulary import load_vocabulary
from gmn.envs.offline import OfflineScene, shared_scene
from gmn.data.scenes import SPLITS, list_scenes
from gmn.io import atomic_write_text

EPISODES_FORMAT = "gmn-episodes"
EPISODES_VERSION = 1


def candidate_targets(scene: OfflineScene) -> tuple[str, ...]:
    """Targets the protocol may sample in ``scene``: categories of its room type (all of the
    vocabulary when the room type is unknown) that are present and visible from some start."""
    targets = scene.valid_targets()
    allowed = scene.vocabulary.room_types.get(scene.room_type) if scene.room_type else None
    return tuple(t for t in targets if allowed is None or t in allowed)


def candidate_starts(scene: OfflineScene, target: str, max_distance: int | None = None) -> np.ndarray:
    """Start state indices for ``target``: horizon 0, target reachable but not already visible.

    With ``max_distance`` (the curriculum), only starts at most that many actions from a state
    where the target is visible (L <= max_distance + 1 nodes); when none is that close, the
    nearest starts are returned instead.
    """
    starts = scene.start_states
    d = scene.distances(target)[starts]
    # L = d + 1 >= 2: an episode that starts on top of its target teaches nothing and its SPL is trivial.
    ok = d >= 1
    if max_distance is not None and np.any(ok):
        near = ok & (d <= max_distance)
        ok = near if np.any(near) else ok & (d == d[ok].min())
    return starts[ok]


def sample_episodes(
    data_dir: str, split: str = "test", episodes_per_room_type: int = 250, seed: int = 0, vocabulary: str = "ai2thor"
) -> list[dict]:
    """The episode list :func:`make_episodes` writes, without writing it.

    Per room type, scenes are visited round-robin (so every scene gets its share, as in the
    field's lists); in each, a target is drawn uniformly among the room type's present, visible
    categories and a start uniformly among horizon-0 states from which it is reachable and not
    yet visible.
    """
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    if episodes_per_room_type < 1:
        raise ValueError(f"episodes_per_room_type must be >= 1, got {episodes_per_room_type!r}")
    vocab = load_vocabulary(vocabulary)
    by_room: dict[str, list[OfflineScene]] = defaultdict(list)
    for name in list_scenes(data_dir, split):
        scene = shared_scene(Path(data_dir) / name, vocab)  # the envs that play them reuse the parse
        if candidate_targets(scene):
            by_room[scene.room_type or "unknown"].append(scene)
    if not by_room:
        raise ValueError(f"no scene of split {split!r} under {data_dir!r} has a reachable target")
    rng = np.random.default_rng(seed)
    episodes = []
    for room in sorted(by_room):
        scenes = sorted(by_room[room], key=lambda s: s.name)
        for k in range(episodes_per_room_type):
            scene = scenes[k % len(scenes)]
            targets = candidate_targets(scene)
            target = targets[int(rng.integers(len(targets)))]
            starts = candidate_starts(scene, target)
            start = scene.states[int(starts[int(rng.integers(starts.size))])]
            episodes.append({
                "id": f"{split}/{room}/{k:04d}",
                "scene": scene.name,
                "room_type": room,
                "target": target,
                "start": start,
                "shortest_path_length": scene.shortest_path_length(start, target),
            })
        for scene in scenes:
            scene.close()
    return episodes


def make_episodes(
    data_dir: str,
    split: str = "test",
    episodes_per_room_type: int = 250,
    seed: int = 0,
    out: str | None = None,
    vocabulary: str = "ai2thor",
) -> str:
    """Sample fixed evaluation episodes of a split and write them as JSON.

    Args:
        data_dir: offline data root.
        split: train, val or test.
        episodes_per_room_type: episodes per room type (paper: 250).
        seed: sampling seed; the same seed gives the same file.
        out: output path; default ``<data_dir>/episodes_<split>.json``.
        vocabulary: vocabulary name or JSON path.

    Returns:
        The path written.
    """
    episodes = sample_episodes(data_dir, split, episodes_per_room_type, seed, vocabulary)
    path = Path(out) if out is not None else Path(data_dir) / f"episodes_{split}.json"
    doc = {
        "format": EPISODES_FORMAT,
        "version": EPISODES_VERSION,
        "split": split,
        "seed": seed,
        "vocabulary": load_vocabulary(vocabulary).name,
        "episodes_per_room_type": episodes_per_room_type,
        "episodes": episodes,
    }
    atomic_write_text(path, json.dumps(doc, indent=1) + "\n")
    print(f"wrote {len(episodes)} episodes ({split}, seed {seed}) to {path}")
    return str(path)


def load_episodes(path: str) -> list[dict]:
    """Read an episode file of :func:`make_episodes` (or a bare JSON list of episode dicts)."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError:
        raise ValueError(f"episode file {path!r} does not exist (write one with `gmn data episodes`)") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"episode file {path!r}: not valid JSON ({e})") from None
    if isinstance(doc, dict):
        if doc.get("format") != EPISODES_FORMAT or "episodes" not in doc:
            raise ValueError(f"episode file {path!r}: expected {{'format': {EPISODES_FORMAT!r}, 'episodes': [...]}}")
        if doc.get("version") != EPISODES_VERSION:
            raise ValueError(f"episode file {path!r}: version {doc.get('version')!r}, this gmn reads {EPISODES_VERSION}")
        doc = doc["episodes"]
    if not isinstance(doc, list):
        raise ValueError(f"episode file {path!r}: expected a list of episodes")
    for i, ep in enumerate(doc):
        if not isinstance(ep, dict) or any(k not in ep for k in ("scene", "target", "start")):
            raise ValueError(f"episode file {path!r}: episode {i} needs keys scene, target, start, got {ep!r}")
    return doc
