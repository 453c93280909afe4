"""Reader of one offline scene in the field's format (docs/data_format.md, ``AI2Thor_offline_data_2.0.2``).

One reader serves both the real AI2-THOR offline data and the scenes ``gmn data synth`` writes::

    <root>/<scene>/grid.json                      reachable {x, y, z} points
                  /graph.json                     networkx node-link DiGraph of state keys
                  /visible_object_map_1.5.json    objectId -> state keys where it is visible
                  /resnet18_featuremap.hdf5       state key -> (1, 512, 7, 7) float32
                  /detr_features_{N}cls.hdf5      state key -> (k, 264) float32 detection rows
                  /images.hdf5                    state key -> (H, W, 3) uint8   (optional)
                  /metadata.json                  object list, room type          (optional)

A state key is ``"{x:0.2f}|{z:0.2f}|{rotation:d}|{horizon:d}"``.

Transitions follow the field's offline controller (SAVN ``OfflineControllerWithSmallRotation``):
the next state of an action is computed geometrically (MoveAhead 0.25 m along the heading,
rotations ±45°, looks ±30° within the horizons {0, 30}) and the action succeeds only when the
graph has that edge; a failed action leaves the state as is. The reader is lazy: JSON is parsed
on first use, HDF5 files are opened on first read and never pickled, so an ``OfflineScene`` can be
sent to ``AsyncVectorEnv`` workers and reopens its files in each process.
"""

from __future__ import annotations

import json
import math
import os
from collections import OrderedDict, deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gmn.data.vocabulary import Vocabulary, load_vocabulary
from gmn.data.scenes import floorplan_room_type, room_type_from_name
from gmn.observation import (ACTIONS, DET_FEATURE_DIM, DETR_FEATURES, RESNET_SHAPE, ROI_FEATURES, backbone_seed,
                             feature_source)

GRID_FILE = "grid.json"
GRAPH_FILE = "graph.json"
VISIBILITY_FILE = "visible_object_map_1.5.json"
RESNET_FILE = "resnet18_featuremap.hdf5"
IMAGES_FILE = "images.hdf5"
METADATA_FILE = "metadata.json"

DETECTION_COLUMNS = 264  # [:256] feature, [256] score, [257] 1-based label, [260:264] bbox
SCORE_COLUMN, LABEL_COLUMN, BOX_COLUMNS = 256, 257, slice(260, 264)  # of a detection row

# The navigation actions (Done is index 5 and never moves the agent).
MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT, LOOK_UP, LOOK_DOWN = range(5)
NUM_MOVES = 5
DATASET_CACHE_SIZE = 256  # open HDF5 datasets kept per file (~5 MB)


def detection_file(num_categories: int) -> str:
    """``detr_features_22cls.hdf5`` for the 22-category AI2-THOR vocabulary."""
    return f"detr_features_{num_categories}cls.hdf5"


class SceneFormatError(ValueError):
    """A scene folder does not follow docs/data_format.md; the message names the scene and the file."""

    def __init__(self, scene: str, file: str, message: str):
        self.scene, self.file = scene, file
        super().__init__(f"scene {scene!r}, {file}: {message}")


# ----------------------------------------------------------------------------------------------
# state keys


def _check_finite(x: np.ndarray, scene: str, file: str, state: str) -> None:
    """SceneFormatError naming the scene, file and state when ``x`` holds NaN or inf (they would
    otherwise surface much later, e.g. as a crash inside ``torch.multinomial``)."""
    if not np.isfinite(x).all():
        bad = np.argwhere(~np.isfinite(x))
        raise SceneFormatError(scene, file, f"state {state!r}: {len(bad)} non-finite values (NaN or inf), "
                               f"first at index {tuple(int(i) for i in bad[0])}")


def parse_state_key(key: str) -> tuple[float, float, int, int]:
    """``"-1.50|1.00|180|30"`` -> ``(-1.5, 1.0, 180, 30)``; ValueError on anything else."""
    parts = key.split("|") if isinstance(key, str) else []
    if len(parts) != 4:
        raise ValueError(f"state key {key!r}: expected 'x|z|rotation|horizon', e.g. '-1.50|1.00|180|30'")
    try:
        x, z = float(parts[0]), float(parts[1])
        rotation, horizon = int(parts[2]), int(parts[3])
    except ValueError:
        raise ValueError(f"state key {key!r}: expected floats x, z and integers rotation, horizon") from None
    if not (math.isfinite(x) and math.isfinite(z)):
        raise ValueError(f"state key {key!r}: x and z must be finite")
    return x, z, rotation, horizon


def format_state_key(x: float, z: float, rotation: int, horizon: int) -> str:
    """The inverse of :func:`parse_state_key`, in the field's exact format."""
    # +0.0 turns -0.0 into 0.0: "-0.00" would be a different key than the one the data uses.
    return f"{round(x, 2) + 0.0:0.2f}|{round(z, 2) + 0.0:0.2f}|{int(round(rotation)) % 360:d}|{int(round(horizon)):d}"


def _cell(x: float, z: float, rotation: int, horizon: int) -> tuple[int, int, int, int]:
    # Integer centimetres: exact lookups, free of the float formatting of the keys.
    return round(x * 100), round(z * 100), rotation % 360, horizon


def move_ahead_delta(rotation: int, grid_cm: int = 25) -> tuple[int, int]:
    """(dx, dz) in cm of MoveAhead at ``rotation`` (AI2-THOR heading: 0 faces +z, 90 faces +x;
    a diagonal heading changes both coordinates by one grid step, as the offline data does)."""
    rad = math.radians(rotation)
    s, c = round(math.sin(rad), 6), round(math.cos(rad), 6)
    return int(np.sign(s)) * grid_cm, int(np.sign(c)) * grid_cm


# ----------------------------------------------------------------------------------------------
# detections


def best_per_category(
    rows: np.ndarray, num_categories: int, image_size: float = 300.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Detection rows (k, 264) -> the highest-confidence instance of each category.

    Returns ``features (N, 256)``, ``boxes (N, 4)`` (x1, y1, x2, y2 in [0, 1]) and ``scores (N,)``,
    all float32 and zero for categories without a detection. Rows with label 0 are padding.
    Boxes given in pixels (any coordinate > 1.5) are divided by ``image_size`` — the field's
    DETR files store pixels of the 300×300 frame, our generator stores normalised boxes.
    Raises ValueError on a wrong shape or a label outside 0..N.
    """
    n = num_categories
    rows = np.asarray(rows)
    if rows.ndim != 2 or rows.shape[1] != DETECTION_COLUMNS:
        raise ValueError(f"detections: expected shape (k, {DETECTION_COLUMNS}), got {rows.shape}")
    features = np.zeros((n, DET_FEATURE_DIM), np.float32)  # (N, 256)
    boxes = np.zeros((n, 4), np.float32)  # (N, 4)
    scores = np.zeros((n,), np.float32)  # (N,)
    if rows.shape[0] == 0:
        return features, boxes, scores
    labels = rows[:, LABEL_COLUMN]
    lo, hi = float(labels.min()), float(labels.max())
    if not (0.0 <= lo and hi <= n) or not np.array_equal(labels, np.floor(labels)):
        bad = labels[(labels != np.floor(labels)) | (labels < 0) | (labels > n) | ~np.isfinite(labels)]
        raise ValueError(f"detections: label column [257] must hold integers 1..{n} (0 = padding), got {sorted(set(bad.tolist()))[:5]}")
    # One pass in Python: k is small (<= ~100), and this beats numpy's per-call overhead here.
    # A strictly higher score replaces the kept row, so ties keep the first row (deterministic).
    best_row: dict[int, int] = {}
    score_list = rows[:, SCORE_COLUMN].tolist()
    for r, lab in enumerate(labels.astype(np.int64).tolist()):
        if lab > 0 and (lab not in best_row or score_list[r] > score_list[best_row[lab]]):
            best_row[lab] = r
    if not best_row:
        return features, boxes, scores
    cat = np.fromiter(best_row.keys(), np.int64, len(best_row)) - 1
    best = np.fromiter(best_row.values(), np.int64, len(best_row))
    features[cat] = rows[best, :DET_FEATURE_DIM]
    box = rows[best, BOX_COLUMNS].astype(np.float32)
    if box.size and float(np.abs(box).max()) > 1.5:
        box = box / float(image_size)
    boxes[cat] = np.clip(box, 0.0, 1.0)
    scores[cat] = np.clip(rows[best, SCORE_COLUMN], 0.0, 1.0)
    return features, boxes, scores


# ----------------------------------------------------------------------------------------------
# in-memory observations


@dataclass(frozen=True)
class ObservationTable:
    """All states' observations of one scene, in graph order (read-only arrays)."""

    resnet: np.ndarray  # (S, 512, 7, 7) float32
    features: np.ndarray  # (S, N, 256) float32
    boxes: np.ndarray  # (S, N, 4) float32
    scores: np.ndarray  # (S, N) float32

    @property
    def nbytes(self) -> int:
        return self.resnet.nbytes + self.features.nbytes + self.boxes.nbytes + self.scores.nbytes


class _LRUTables:
    """Process-wide LRU of ObservationTables under a byte budget (the most recent one always stays)."""

    def __init__(self) -> None:
        self._tables: OrderedDict[tuple, ObservationTable] = OrderedDict()

    @staticmethod
    def budget() -> int:
        raw = os.environ.get("GMN_OBS_CACHE_MB", "4096")
        try:
            mb = float(raw)
        except ValueError:
            raise ValueError(f"GMN_OBS_CACHE_MB={raw!r}: expected a number of megabytes") from None
        return int(mb * 2**20)

    def get(self, key: tuple) -> ObservationTable | None:
        t = self._tables.get(key)
        if t is not None:
            self._tables.move_to_end(key)
        return t

    def put(self, key: tuple, table: ObservationTable) -> None:
        self._tables[key] = table
        self._tables.move_to_end(key)
        limit = self.budget()
        while len(self._tables) > 1 and sum(t.nbytes for t in self._tables.values()) > limit:
            self._tables.popitem(last=False)

    def clear(self) -> None:
        self._tables.clear()


_OBS_CACHE = _LRUTables()


# ----------------------------------------------------------------------------------------------
# the scene


@dataclass(frozen=True)
class SceneObject:
    """One object instance of a scene: AI2-THOR id ``Type|x|y|z``, its type and position."""

    id: str
    type: str
    position: tuple[float, float, float] | None


def _object_from_id(object_id: str) -> SceneObject:
    parts = object_id.split("|")
    position = None
    if len(parts) >= 4:
        try:
            position = (float(parts[1]), float(parts[2]), float(parts[3]))
        except ValueError:
            position = None
    return SceneObject(id=object_id, type=parts[0], position=position)


class OfflineScene:
    """One scene folder of the offline format, read lazily.

    Args:
        scene_dir: the folder ``<root>/<scene>``.
        vocabulary: a :class:`Vocabulary` or the name/path of one (``"ai2thor"``).
        grid_size: MoveAhead step in metres (0.25 in the field's data).
        rotate_step: degrees per RotateLeft/Right (45 in the field's data).
        horizons: the camera horizons an agent can take; LookUp/LookDown fail outside them.
        image_size: frame side in pixels, to normalise detection boxes stored in pixels.
    """

    def __init__(
        self,
        scene_dir: str | os.PathLike,
        vocabulary: Vocabulary | str = "ai2thor",
        grid_size: float = 0.25,
        rotate_step: int = 45,
        horizons: tuple[int, ...] = (0, 30),
        image_size: float = 300.0,
    ):
        self.path = Path(scene_dir)
        self.name = self.path.name
        self.vocabulary = load_vocabulary(vocabulary) if isinstance(vocabulary, str) else vocabulary
        self.grid_cm = int(round(grid_size * 100))
        self.rotate_step = int(rotate_step)
        self.horizons = tuple(sorted(int(h) for h in horizons))
        self.image_size = float(image_size)
        if not self.path.is_dir():
            raise SceneFormatError(self.name, str(self.path), "scene folder does not exist")
        for file in (GRAPH_FILE, VISIBILITY_FILE, RESNET_FILE, self.detection_file):
            if not (self.path / file).is_file():
                raise SceneFormatError(self.name, file,
                                       f"missing (expected {self.path / file}, docs/data_format.md)")
        self._loaded = False
        self._h5: dict[str, object] = {}
        self._datasets: dict[str, dict[str, object]] = {}
        self._h5_pid: int | None = None
        self._holders = 0  # envs of this process that keep the files open (``acquire`` / ``release``)
        self._distances: dict[str, np.ndarray] = {}
        self._optimal: dict[str, np.ndarray] = {}
        self._approach: dict[str, np.ndarray] = {}
        self._metadata: dict | list | None = None
        # The process-wide observation cache's key, resolved once (Path.resolve per step cost ~20 % of env.step).
        self._table_key = (str(self.path.resolve()), self.vocabulary.name, len(self.vocabulary), self.image_size)
        self._valid_targets: tuple[str, ...] | None = None

    def __repr__(self) -> str:
        return f"OfflineScene({str(self.path)!r}, vocabulary={self.vocabulary.name!r})"

    @property
    def detection_file(self) -> str:
        return detection_file(len(self.vocabulary))

    # -- pickling: HDF5 handles never travel; they reopen lazily in the new process -------------

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_h5"], state["_datasets"], state["_h5_pid"] = {}, {}, None
        state["_holders"] = 0  # the envs of another process hold their own
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)

    def close(self) -> None:
        """Close the HDF5 files (they reopen on the next read)."""
        if self._h5_pid == os.getpid():
            for f in self._h5.values():
                try:
                    f.close()
                except Exception:  # pragma: no cover - closing a dead handle
                    pass
        self._h5, self._datasets, self._h5_pid = {}, {}, None

    def acquire(self) -> None:
        """An env keeps this scene's files open (it is among its recently used scenes)."""
        self._holders += 1

    def release(self, held: bool = True) -> None:
        """An env no longer needs the files open (``held=False``: it never held them, e.g. at its
        close); they close when no env of this process holds them — envs share a scene through
        ``shared_scene``, so one env's eviction must not close the files another is reading."""
        if held:
            self._holders = max(0, self._holders - 1)
        if self._holders == 0:
            self.close()

    def __del__(self):  # pragma: no cover - interpreter shutdown order is arbitrary
        try:
            self.close()
        except Exception:
            pass

    def _file(self, file: str):
        # A handle opened before a fork must not be used in the child (HDF5 is not fork-safe):
        # forget handles that belong to another process and open fresh ones here.
        if self._h5_pid != os.getpid():
            self._h5, self._datasets, self._h5_pid = {}, {}, os.getpid()
        f = self._h5.get(file)
        if f is None:
            import h5py

            path = self.path / file
            if not path.is_file():
                raise SceneFormatError(self.name, file, f"missing (expected {path})")
            try:
                f = h5py.File(path, "r")
            except OSError as e:
                raise SceneFormatError(self.name, file, f"cannot be opened as HDF5 ({e})") from None
            self._h5[file] = f
        return f

    def _read(self, file: str, state: str) -> np.ndarray:
        f = self._file(file)  # also drops handles (and their datasets) of another process
        # Recently used Dataset objects are kept: h5py's name lookup costs several times the read
        # itself. Bounded, because each open dataset holds ~20 KB of HDF5 metadata.
        cache = self._datasets.setdefault(file, OrderedDict())
        ds = cache.get(state)
        if ds is None:
            try:
                ds = cache[state] = f[state]
            except KeyError:
                raise SceneFormatError(self.name, file, f"no entry for state {state!r}") from None
            if len(cache) > DATASET_CACHE_SIZE:
                cache.popitem(last=False)
        else:
            cache.move_to_end(state)
        return ds[()]

    # -- graph and visibility (parsed once, on first use) ---------------------------------------

    def _json(self, file: str):
        path = self.path / file
        try:
            return json.loads(path.read_text())
        except FileNotFoundError:
            raise SceneFormatError(self.name, file, f"missing (expected {path})") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise SceneFormatError(self.name, file, f"not valid JSON ({e})") from None

    def _load(self) -> None:
        """Parse the graph and the visibility map once: state keys, the next-state table, the
        states where each object is visible (and its inverse), the start states."""
        if self._loaded:
            return
        keys, index, cells, edges = self._read_graph()
        visible_states = self._read_visibility(cells)
        self._keys = tuple(keys)
        self._index = index
        self._cells = cells
        self._table = self._next_state_table(keys, cells, edges)
        self._visible_states = visible_states
        self._objects = tuple(_object_from_id(o) for o in sorted(visible_states))
        # Per state, the ids visible there (inverse of the map), for visible_objects().
        at: list[list[str]] = [[] for _ in range(len(keys))]
        for object_id, idx in visible_states.items():
            for i in idx.tolist():
                at[i].append(object_id)
        self._visible_at = tuple(tuple(sorted(a)) for a in at)
        starts = np.asarray([i for i, c in enumerate(cells) if c[3] == 0], dtype=np.int64)
        starts.setflags(write=False)
        self._start_states = starts
        self._loaded = True

    def _read_graph(self) -> tuple[list[str], dict[str, int], dict[tuple[int, int, int, int], int], set[tuple[int, int]]]:
        """graph.json as (state keys in graph order, key -> index, grid cell -> index, directed
        edges as index pairs); SceneFormatError on a malformed node, a duplicate or a dangling link."""
        graph = self._json(GRAPH_FILE)
        if not isinstance(graph, dict) or "nodes" not in graph:
            raise SceneFormatError(self.name, GRAPH_FILE, "expected networkx node-link JSON with 'nodes' and 'links'")
        # networkx >= 3.4 may write "edges" instead of the classic "links".
        links = graph.get("links", graph.get("edges"))
        if links is None:
            raise SceneFormatError(self.name, GRAPH_FILE, "expected node-link JSON with a 'links' list")
        keys: list[str] = []
        cells: dict[tuple[int, int, int, int], int] = {}
        for node in graph["nodes"]:
            key = node.get("id") if isinstance(node, dict) else None
            try:
                cell = _cell(*parse_state_key(key))
            except ValueError as e:
                raise SceneFormatError(self.name, GRAPH_FILE, f"malformed node: {e}") from None
            if cell in cells:
                raise SceneFormatError(self.name, GRAPH_FILE, f"duplicate state {key!r}")
            cells[cell] = len(keys)
            keys.append(key)
        index = {k: i for i, k in enumerate(keys)}
        edges: set[tuple[int, int]] = set()
        directed = bool(graph.get("directed", True))
        for link in links:
            try:
                u, v = index[link["source"]], index[link["target"]]
            except (KeyError, TypeError):
                raise SceneFormatError(self.name, GRAPH_FILE, f"link {link!r} does not join two listed nodes") from None
            edges.add((u, v))
            if not directed:  # the field loads graphs with .to_directed()
                edges.add((v, u))
        return keys, index, cells, edges

    def _next_state_table(self, keys: list[str], cells: dict, edges: set[tuple[int, int]]) -> np.ndarray:
        """(S, 5) int32: the state each move leads to; a failed action maps a state to itself."""
        num = len(keys)
        table = np.tile(np.arange(num, dtype=np.int32)[:, None], (1, NUM_MOVES))
        for i, key in enumerate(keys):
            x, z, rot, hor = _cell(*parse_state_key(key))
            dx, dz = move_ahead_delta(rot, self.grid_cm)
            candidates = {
                MOVE_AHEAD: (x + dx, z + dz, rot, hor),
                ROTATE_LEFT: (x, z, (rot - self.rotate_step) % 360, hor),
                ROTATE_RIGHT: (x, z, (rot + self.rotate_step) % 360, hor),
                LOOK_UP: (x, z, rot, hor - 30),
                LOOK_DOWN: (x, z, rot, hor + 30),
            }
            for action, cell in candidates.items():
                if action in (LOOK_UP, LOOK_DOWN) and cell[3] not in self.horizons:
                    continue  # LookUp at 0 / LookDown at 30 fail (docs/task.md, *Actions and states*)
                j = cells.get(cell)
                if j is not None and (i, j) in edges:
                    table[i, action] = j
        return table

    def _read_visibility(self, cells: dict) -> dict[str, np.ndarray]:
        """visible_object_map_1.5.json as objectId -> sorted unique state indices (int64)."""
        visible = self._json(VISIBILITY_FILE)
        if not isinstance(visible, dict):
            raise SceneFormatError(self.name, VISIBILITY_FILE, "expected a JSON object objectId -> [state keys]")
        visible_states: dict[str, np.ndarray] = {}
        for object_id, states in visible.items():
            if not isinstance(states, list):
                raise SceneFormatError(self.name, VISIBILITY_FILE, f"{object_id!r}: expected a list of state keys")
            idx = []
            for key in states:
                try:
                    cell = _cell(*parse_state_key(key))
                except ValueError as e:
                    raise SceneFormatError(self.name, VISIBILITY_FILE, f"{object_id!r}: {e}") from None
                # States outside the graph (e.g. horizons the agent cannot take) are not reachable.
                if cell in cells:
                    idx.append(cells[cell])
            visible_states[object_id] = np.unique(np.asarray(idx, dtype=np.int64))
        return visible_states

    # -- public API ------------------------------------------------------------------------------

    @property
    def states(self) -> tuple[str, ...]:
        """All state keys of the graph, in graph order."""
        self._load()
        return self._keys

    @property
    def num_states(self) -> int:
        return len(self.states)

    def state_index(self, state: str) -> int:
        """Index of a state key (tolerant of float formatting, e.g. ``-0.00`` vs ``0.00``)."""
        self._load()
        i = self._index.get(state)
        if i is None:
            try:
                i = self._cells.get(_cell(*parse_state_key(state)))
            except ValueError as e:
                raise ValueError(f"scene {self.name!r}: {e}") from None
            if i is None:
                raise ValueError(f"scene {self.name!r}: state {state!r} is not in {GRAPH_FILE}")
        return i

    @property
    def transition_table(self) -> np.ndarray:
        """``(S, 5)`` int32: next state index per (state, navigation action); self on failure."""
        self._load()
        return self._table

    def transition(self, state: str, action: int | str) -> str:
        """The state after ``action`` (index into ``ACTIONS`` or its name); the same state when it
        fails (wall, edge missing from the graph, LookUp at 0, LookDown at 30) or for Done."""
        a = ACTIONS.index(action) if isinstance(action, str) else int(action)
        if not 0 <= a < len(ACTIONS):
            raise ValueError(f"action must be 0..{len(ACTIONS) - 1} or one of {ACTIONS}, got {action!r}")
        i = self.state_index(state)
        return self._keys[i] if a >= NUM_MOVES else self._keys[int(self._table[i, a])]

    def neighbours(self, state: str) -> dict[str, str]:
        """Action name -> next state, for the navigation actions that succeed from ``state``."""
        i = self.state_index(state)
        return {ACTIONS[a]: self._keys[int(j)] for a, j in enumerate(self._table[i]) if j != i}

    @property
    def start_states(self) -> np.ndarray:
        """Indices of states with horizon 0 (the field's start states)."""
        self._load()
        return self._start_states

    @property
    def objects(self) -> tuple[SceneObject, ...]:
        """Object instances of the scene (ids of the visibility map; ``Type|x|y|z``)."""
        self._load()
        return self._objects

    def categories_present(self) -> tuple[str, ...]:
        """Vocabulary categories with at least one instance in the scene, in vocabulary order."""
        types = {o.type for o in self.objects}
        return tuple(c for c in self.vocabulary.categories if c in types)

    def visible_objects(self, state: str) -> tuple[str, ...]:
        """Object ids visible (in view, within 1.5 m) at ``state``."""
        return self._visible_at[self.state_index(state)]

    def visible_categories(self, state: str) -> frozenset[str]:
        return frozenset(o.split("|")[0] for o in self.visible_objects(state))

    def goal_states(self, category: str) -> np.ndarray:
        """Indices of states where any instance of ``category`` is visible (sorted)."""
        self.vocabulary.index(category)
        self._load()
        parts = [idx for oid, idx in self._visible_states.items() if oid.split("|")[0] == category]
        return np.unique(np.concatenate(parts)) if parts else np.zeros((0,), np.int64)

    def is_visible(self, state: str, category: str) -> bool:
        """Success test (docs/task.md, *Success*): an instance of ``category`` is visible at ``state``."""
        return category in self.visible_categories(state)

    def distances(self, category: str) -> np.ndarray:
        """``(S,)`` int32: fewest actions from each state to a state where ``category`` is visible;
        -1 where none is reachable. One multi-source BFS over the reversed transitions, cached."""
        d = self._distances.get(category)
        if d is not None:
            return d
        goals = self.goal_states(category)
        table = self._table
        num = len(self._keys)
        # Reverse adjacency as CSR: predecessors of j are src[ptr[j]:ptr[j+1]].
        src = np.repeat(np.arange(num, dtype=np.int64), NUM_MOVES)
        dst = table.reshape(-1).astype(np.int64)
        moving = src != dst
        src, dst = src[moving], dst[moving]
        order = np.argsort(dst, kind="stable")
        src, dst = src[order], dst[order]
        ptr = np.searchsorted(dst, np.arange(num + 1))
        d = np.full(num, -1, dtype=np.int32)
        d[goals] = 0
        queue = deque(goals.tolist())
        src_list, ptr_list = src.tolist(), ptr.tolist()
        while queue:
            j = queue.popleft()
            nd = d[j] + 1
            for p in range(ptr_list[j], ptr_list[j + 1]):
                i = src_list[p]
                if d[i] < 0:
                    d[i] = nd
                    queue.append(i)
        d.setflags(write=False)
        self._distances[category] = d
        return d

    def expert_actions(self, category: str) -> np.ndarray:
        """``(S,)`` int64: the shortest-path expert's action per state for ``category``.

        Done where the target is visible; elsewhere the navigation action whose next state is
        nearest the target (ties go to the lowest action index, so MoveAhead first); Done where
        the target cannot be reached. Labels for imitation (DAgger) and the oracle agent; cached.
        """
        mask = self.optimal_actions(category)  # (S,) bit masks, never 0
        act = np.log2(mask & -mask).astype(np.int64)  # index of the lowest set bit
        act.setflags(write=False)
        return act

    def optimal_actions(self, category: str) -> np.ndarray:
        """``(S,)`` int64 bit masks: bit a is set where action a starts a shortest path to
        ``category`` (Done: the target is visible, or unreachable). ``expert_actions`` is the
        lowest set bit; several bits are set where e.g. both turns are optimal. Cached."""
        cached = self._optimal.get(category)
        if cached is not None:
            return cached
        d = self.distances(category).astype(np.int64)  # (S,)
        nxt = d[self.transition_table]  # (S, 5)
        best = (nxt == (d - 1)[:, None]) & (d > 0)[:, None]  # (S, 5) moves one action closer
        mask = (best.astype(np.int64) << np.arange(NUM_MOVES)).sum(1)
        mask = np.where(d > 0, mask, 1 << (len(ACTIONS) - 1))  # Done at goals and where unreachable
        mask.setflags(write=False)
        self._optimal[category] = mask
        return mask

    def approach_actions(self, category: str) -> np.ndarray:
        """``optimal_actions`` plus, at goal states, MoveAhead where it moves to another goal state:
        the target stays visible and the agent gets closer, so Done may wait until the view leaves
        no doubt (ending where MoveAhead is blocked or would lose the target). Imitation labels
        (``expert_labels: approach``); the expert and the oracle still stop at the first goal. Cached."""
        cached = self._approach.get(category)
        if cached is not None:
            return cached
        d = self.distances(category)
        ahead = self.transition_table[:, MOVE_AHEAD]
        more = (d == 0) & (ahead != np.arange(len(d))) & (d[ahead] == 0)
        strict = self.optimal_actions(category)
        mask = np.where(more, strict | (1 << MOVE_AHEAD), strict)
        mask.setflags(write=False)
        self._approach[category] = mask
        return mask

    def shortest_path_length(self, state: str, category: str) -> int | None:
        """L (docs/task.md): nodes on the shortest path from ``state`` to a state where ``category`` is
        visible (actions + 1, so an optimal episode ending with Done has SPL 1); None if unreachable."""
        d = int(self.distances(category)[self.state_index(state)])
        return None if d < 0 else d + 1

    def valid_targets(self) -> tuple[str, ...]:
        """Categories present in the scene that can be reached from some horizon-0 start state."""
        if self._valid_targets is None:
            starts = self.start_states
            self._valid_targets = tuple(c for c in self.categories_present() if np.any(self.distances(c)[starts] >= 0))
        return self._valid_targets

    def resnet(self, state: str) -> np.ndarray:
        """ResNet-18 feature map V, (512, 7, 7) float32."""
        x = np.asarray(self._read(RESNET_FILE, state))
        if x.shape not in ((1, *RESNET_SHAPE), RESNET_SHAPE):
            raise SceneFormatError(self.name, RESNET_FILE, f"state {state!r}: expected shape (1, 512, 7, 7), got {x.shape}")
        x = x.reshape(RESNET_SHAPE).astype(np.float32, copy=False)
        _check_finite(x, self.name, RESNET_FILE, state)
        return x

    def detections(self, state: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Best instance per category: features (N, 256), boxes (N, 4) in [0, 1], scores (N,)."""
        rows = np.asarray(self._read(self.detection_file, state), dtype=np.float32)
        if rows.ndim == 1 and rows.size == 0:
            rows = rows.reshape(0, DETECTION_COLUMNS)
        _check_finite(rows, self.name, self.detection_file, state)
        try:
            return best_per_category(rows, len(self.vocabulary), self.image_size)
        except ValueError as e:
            raise SceneFormatError(self.name, self.detection_file, f"state {state!r}: {e}") from None

    def observation_at(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(resnet (512, 7, 7), features (N, 256), boxes (N, 4), scores (N,)) of state ``index``,
        read-only views of the scene's in-memory table (``preload``): one HDF5 read per state per
        process instead of one per step."""
        t = self.preload()
        return t.resnet[index], t.features[index], t.boxes[index], t.scores[index]

    def preload(self) -> "ObservationTable":
        """Every state's observation in memory, shared by all envs of this process (LRU cache,
        ``GMN_OBS_CACHE_MB``, default 4096 MB; a scene of the quickstart is ~60 MB)."""
        key = self._table_key
        table = _OBS_CACHE.get(key)
        if table is None:
            num = self.num_states
            resnet = np.empty((num, *RESNET_SHAPE), np.float32)
            n = len(self.vocabulary)
            feats = np.empty((num, n, DET_FEATURE_DIM), np.float32)
            boxes = np.empty((num, n, 4), np.float32)
            scores = np.empty((num, n), np.float32)
            for i, state in enumerate(self.states):
                resnet[i] = self.resnet(state)
                feats[i], boxes[i], scores[i] = self.detections(state)
            for a in (resnet, feats, boxes, scores):
                a.setflags(write=False)
            table = ObservationTable(resnet, feats, boxes, scores)
            _OBS_CACHE.put(key, table)
            self.close()  # everything is in memory now
        return table

    @property
    def has_images(self) -> bool:
        return (self.path / IMAGES_FILE).is_file()

    def image(self, state: str) -> np.ndarray:
        """RGB frame (H, W, 3) uint8 from ``images.hdf5`` (optional file)."""
        x = np.asarray(self._read(IMAGES_FILE, state))
        if x.ndim != 3 or x.shape[2] != 3:
            raise SceneFormatError(self.name, IMAGES_FILE, f"state {state!r}: expected (H, W, 3), got {x.shape}")
        return x.astype(np.uint8, copy=False)

    @property
    def metadata(self) -> dict:
        """``metadata.json`` as a dict (``{}`` when absent; a bare object list becomes ``{"objects": [...]}``)."""
        if self._metadata is None:
            if not (self.path / METADATA_FILE).is_file():
                self._metadata = {}
            else:
                m = self._json(METADATA_FILE)
                self._metadata = {"objects": m} if isinstance(m, list) else m if isinstance(m, dict) else {}
        return self._metadata

    @property
    def feature_source(self) -> dict:
        """Where this scene's features come from (``gmn.observation.feature_source``): metadata.json's
        ``feature_source``; for older built-in-benchmark scenes (``generator`` gmn-synth) ROI features
        of the backbone their ``resnet_weights`` names; else the field's data: DETR decoder features
        and ImageNet ResNet-18 maps (docs/data_format.md, "Feature source")."""
        meta = self.metadata
        src = meta.get("feature_source")
        if isinstance(src, dict):
            try:
                return feature_source(src["det_features"], src["resnet"], src.get("roi_seed"))
            except (KeyError, ValueError) as e:
                raise SceneFormatError(self.name, METADATA_FILE, f"feature_source: {e}") from None
        if str(meta.get("generator", "")).startswith("gmn-synth"):
            tag = str(meta.get("resnet_weights", "random-seed-0"))
            return feature_source(ROI_FEATURES, tag, backbone_seed(tag))
        return feature_source(DETR_FEATURES, "imagenet")

    @property
    def room_type(self) -> str | None:
        """From the FloorPlan number for AI2-THOR names, else ``metadata.json`` ``room_type``, else
        a room-type word in the scene name; None when unknown."""
        room = floorplan_room_type(self.name)
        if room is None:
            meta = self.metadata
            room = meta.get("room_type") or meta.get("roomType") or room_type_from_name(self.name)
        return room

    def validate(self, quick: bool = False) -> None:
        """Check every state of every file: shapes and finite values (slow on big scenes; the env
        checks each state as it loads it). ``quick``: only that every state of graph.json has an
        entry in each feature file (HDF5 keys, no data read; what `gmn fit` runs per scene first)."""
        if quick:
            states = set(self.states)
            for file in (RESNET_FILE, self.detection_file):
                missing = states - set(self._file(file).keys())
                if missing:
                    raise SceneFormatError(self.name, file, f"no entry for {len(missing)} of the {len(states)} states "
                                           f"of {GRAPH_FILE}, e.g. {sorted(missing)[:3]}")
            self.close()
        else:
            for state in self.states:
                self.resnet(state)
                self.detections(state)
        if (self.path / GRID_FILE).is_file():
            grid = self._json(GRID_FILE)
            if not isinstance(grid, list) or any(not isinstance(p, dict) or not {"x", "z"} <= set(p) for p in grid):
                raise SceneFormatError(self.name, GRID_FILE, "expected a list of {x, y, z} points")


_SHARED: dict[tuple, OfflineScene] = {}


def shared_scene(scene_dir: str | os.PathLike, vocabulary: Vocabulary) -> OfflineScene:
    """The process-wide :class:`OfflineScene` of ``scene_dir``: every env of a process (16 in a
    training vector env, 8 per evaluation) parses a scene's graph and runs each target's BFS once,
    not once per env, and repeated validations reuse them. Keyed by the resolved folder, the
    vocabulary and graph.json's size and mtime, so a regenerated scene is read afresh."""
    path = Path(scene_dir)
    try:
        st = (path / GRAPH_FILE).stat()
        stamp = (st.st_size, st.st_mtime_ns)
    except OSError:
        stamp = None  # OfflineScene names what is missing
    key = (str(path.resolve()), vocabulary.name, len(vocabulary), stamp)
    scene = _SHARED.get(key)
    if scene is None:
        scene = OfflineScene(path, vocabulary)
        _SHARED[key] = scene
    return scene
