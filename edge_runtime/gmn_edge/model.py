"""Load an exported model folder (``gmn export`` output) and run it with onnxruntime only.

``EdgeModel(model_dir)`` reads ``gmn_model.json`` (sidecar schema 2 or 1, written by
``export/sidecar.py``; the shared constants are in ``gmn_edge.sidecar``), checks every file against it — present, SHA-256 equal, no unlisted
external data, and each ONNX session's input/output names, dtypes and shapes equal to the
sidecar's — and refuses a mismatch with ``ModelMismatch`` naming what differs. Then:

- ``EdgeModel.policy``: ``PolicyRunner`` — the step with the recurrent state as a dict of numpy
  arrays (the observation inputs it feeds, initial values, update rules and the prev_action
  one-hot all from the sidecar);
- ``EdgeModel.perceive(rgb)``: ResNet-18 + detector → the policy's observation arrays, after
  ``check_frame`` (grayscale, tiny or far-off aspect-ratio frames are a CameraFault).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from gmn_edge.faults import CameraFault, ModelMismatch
from gmn_edge.sidecar import (READABLE_SCHEMAS, SIDECAR_NAME, feature_mismatch, observation_inputs, sampling_settings,
                              sha256_file)

PERCEPTION_KEYS = ("resnet", "det_features", "det_boxes", "det_scores")
"""The observation arrays ``perceive`` computes from a frame (the loop adds ``target``)."""
FED_KEYS = (*PERCEPTION_KEYS, "target")
"""Every observation input this runtime can feed; a sidecar asking for another is refused."""
_ORT_DTYPES = {"tensor(float)": "float32", "tensor(int64)": "int64", "tensor(uint8)": "uint8"}
MIN_SIDE_FRACTION = 0.25
"""A frame's shorter side must be at least this fraction of a model input's (a 1x1 frame carries nothing)."""
MAX_ASPECT_CHANGE = 2.0
"""Refuse a frame whose aspect ratio differs from a model input's by more than this factor (7x3000)."""
WARN_ASPECT_CHANGE = 1.1
"""Warn (once) when resizing changes the aspect ratio by more than this factor (4:3 to a square input)."""


def int8_saturates_here(cpuinfo: str | Path = "/proc/cpuinfo") -> bool:
    """True on an x86 CPU without VNNI (``avx512_vnni`` / ``avx_vnni``): there onnxruntime's u8s8
    int8 products use ``VPMADDUBSW``, whose int16 pair sums saturate unless the weights are 7-bit
    (``gmn export --int8_reduce_range true``, the default). False elsewhere or when unknown."""
    import platform

    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    try:
        flags = next(l for l in Path(cpuinfo).read_text().splitlines() if l.startswith("flags")).split()
    except (OSError, StopIteration):
        return False
    return not ({"avx512_vnni", "avx_vnni"} & set(flags))


def read_sidecar(model_dir: str | Path) -> dict:
    """The sidecar of ``model_dir``; ModelMismatch if it is missing or of another schema."""
    path = Path(model_dir) / SIDECAR_NAME
    if not path.is_file():
        raise ModelMismatch(f"{model_dir}: no {SIDECAR_NAME}; expected a folder written by `gmn export`")
    try:
        sidecar = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ModelMismatch(f"{path}: not valid JSON ({e})") from None
    version = sidecar.get("schema_version") if isinstance(sidecar, dict) else None
    if version not in READABLE_SCHEMAS:
        raise ModelMismatch(f"{path}: schema_version={version!r}; this gmn-edge reads schemas "
                            f"{', '.join(map(str, READABLE_SCHEMAS))} (re-export the checkpoint with a matching `gmn export`)")
    for key in ("models", "observation", "state", "vocabulary", "actions", "done_action", "preprocessing"):
        if key not in sidecar:
            raise ModelMismatch(f"{path}: missing key {key!r}")
    if "policy" not in sidecar["models"]:
        raise ModelMismatch(f"{path}: models has no 'policy' entry")
    return sidecar


def make_session(path: str | Path, threads: int = 1, spinning: bool = False):
    """A CPU onnxruntime session on ``threads`` intra-op threads (the exporter's verification uses it too).

    ``spinning=False`` (the default) turns off onnxruntime's busy-waiting between calls: a robot step
    runs the detector, ResNet and policy sessions one after another, and each session's spinning
    threads took the cores from the next (docs/edge_runtime.md, *Latency*: the DETR loop 226–234 →
    158–175 ms). Spinning only matters with ``threads`` > 1.
    """
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = int(threads)  # onnxruntime ignores OMP_NUM_THREADS
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.add_session_config_entry("session.intra_op.allow_spinning", "1" if spinning else "0")
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def _check_io(name: str, kind: str, declared: list[dict], actual) -> None:
    got = {a.name: a for a in actual}
    want = {d["name"]: d for d in declared}
    if set(got) != set(want):
        raise ModelMismatch(f"{name}: ONNX {kind}s {sorted(got)} differ from the sidecar's {sorted(want)} "
                            f"(missing {sorted(set(want) - set(got))}, unexpected {sorted(set(got) - set(want))})")
    for n, d in want.items():
        a = got[n]
        dtype = _ORT_DTYPES.get(a.type, a.type)
        if dtype != d["dtype"]:
            raise ModelMismatch(f"{name}: {kind} {n!r} has dtype {dtype} in the ONNX file, {d['dtype']} in the sidecar")
        shape = [s if isinstance(s, int) else (s or "?") for s in a.shape]
        if shape != list(d["shape"]):
            raise ModelMismatch(f"{name}: {kind} {n!r} has shape {shape} in the ONNX file, {d['shape']} in the sidecar")


def load_checked_session(model_dir: Path, name: str, entry: dict, threads: int, check_digest: bool = True,
                         spinning: bool = False):
    """An onnxruntime session for one sidecar model entry, after checking the file against it."""
    path = model_dir / entry["file"]
    if not path.is_file():
        raise ModelMismatch(f"{name}: {path} is missing (the sidecar lists it)")
    for extra in entry.get("external_data", []):
        if not (model_dir / extra).is_file():
            raise ModelMismatch(f"{name}: external data file {model_dir / extra} is missing")
    if check_digest and sha256_file(path) != entry["sha256"]:
        raise ModelMismatch(f"{name}: {path} is not the file the sidecar was written for (SHA-256 differs); "
                            "re-run `gmn export` or copy the whole folder again")
    try:
        session = make_session(path, threads, spinning)
    except Exception as e:  # a corrupt file: onnxruntime's own error is the useful part
        raise ModelMismatch(f"{name}: onnxruntime cannot load {path}: {e}") from None
    _check_io(name, "input", entry["inputs"], session.get_inputs())
    _check_io(name, "output", entry["outputs"], session.get_outputs())
    return session


class PolicyRunner:
    """The exported policy step over a numpy state dict (keys: sidecar state names)."""

    def __init__(self, session, sidecar: dict) -> None:
        self.session = session
        self.state_entries = sidecar["state"]
        self.num_actions = len(sidecar["actions"])
        self.output_names = [o.name for o in session.get_outputs()]
        inputs = {i["name"]: i for i in sidecar["models"]["policy"]["inputs"]}
        # What to feed is what the sidecar lists (the no-graph baseline lists only resnet).
        observation = observation_inputs(sidecar)
        self.obs_keys = [o["name"] for o in observation]
        self.obs_shapes = {o["name"]: list(o["shape"]) for o in observation}  # each [B, ...]
        unknown = [k for k in self.obs_keys if k not in FED_KEYS]
        if unknown:
            raise ModelMismatch(f"policy: observation inputs {unknown} are not ones this gmn-edge feeds {list(FED_KEYS)}")
        missing = [k for k in self.obs_keys if k not in inputs]
        if missing:
            raise ModelMismatch(f"policy: observation inputs {missing} missing from the ONNX graph")
        for o in observation:
            io = inputs[o["name"]]
            if list(io["shape"]) != list(o["shape"]) or io["dtype"] != o["dtype"]:
                raise ModelMismatch(f"policy: observation input {o['name']!r} is {o['dtype']} {o['shape']} in the sidecar's "
                                    f"observation list, {io['dtype']} {io['shape']} in the graph")
        for s in self.state_entries:
            if s["input"] not in inputs or list(inputs[s["input"]]["shape"]) != list(s["shape"]):
                raise ModelMismatch(f"policy: state {s['name']!r} ({s['input']}, {s['shape']}) does not match the graph")
            if s["update"] == "output" and s["output"] not in self.output_names:
                raise ModelMismatch(f"policy: state {s['name']!r} output {s['output']!r} is not produced by the graph")
        unfed = sorted(set(inputs) - set(self.obs_keys) - {s["input"] for s in self.state_entries})
        if unfed:
            raise ModelMismatch(f"policy: graph inputs {unfed} are neither observation inputs nor state in the sidecar")
        self.num_nodes = (int(self.obs_shapes["det_features"][1]) if "det_features" in self.obs_shapes
                          else len(sidecar["vocabulary"]["categories"]))
        if self.num_nodes != len(sidecar["vocabulary"]["categories"]):
            raise ModelMismatch(f"policy: the graph has {self.num_nodes} object nodes, the sidecar's vocabulary "
                                f"{len(sidecar['vocabulary']['categories'])} categories")

    def initial_state(self, batch: int = 1) -> dict[str, np.ndarray]:
        return {s["name"]: np.full([batch, *s["shape"][1:]], s["initial"], np.float32) for s in self.state_entries}

    def step(self, obs: dict[str, np.ndarray], state: dict[str, np.ndarray]):
        """obs: (B, ...) arrays; returns logits (B, A), value (B,), next state (prev_action unchanged)."""
        feed = {k: obs[k] for k in self.obs_keys} | {s["input"]: state[s["name"]] for s in self.state_entries}
        out = dict(zip(self.output_names, self.session.run(None, feed)))
        new = {s["name"]: (out[s["output"]] if s["update"] == "output" else state[s["name"]]) for s in self.state_entries}
        return out["logits"], out["value"], new

    def with_action(self, state: dict[str, np.ndarray], action: np.ndarray) -> dict[str, np.ndarray]:
        """Write the chosen action (B,) int into every ``one_hot_action`` state."""
        one_hot = np.eye(self.num_actions, dtype=np.float32)[np.asarray(action, np.int64)]  # (B, A)
        return {s["name"]: (one_hot if s["update"] == "one_hot_action" else state[s["name"]]) for s in self.state_entries}


class EdgeModel:
    """An exported model folder, checked and loaded.

    Args:
        model_dir: the ``gmn export --out`` folder.
        threads: onnxruntime intra-op threads per session.
        spinning: let onnxruntime's threads busy-wait between calls (off: the sessions of a step
            run one after another and spinning ones slow the next; see ``make_session``).
        perception: also load resnet / detector (False for sim-in-the-loop, which feeds features).
        require_detector: refuse a folder without detector.onnx (False: zero detections).
    """

    def __init__(self, model_dir: str | Path, threads: int = 1, perception: bool = True,
                 require_detector: bool = True, check_digest: bool = True,
                 log: Optional[Callable[[str], None]] = None, spinning: bool = False) -> None:
        self.model_dir = Path(model_dir)
        self.log = log if log is not None else (lambda msg: print(f"gmn-edge: {msg}", file=sys.stderr, flush=True))
        self._warned_aspect = False
        self.sidecar = read_sidecar(self.model_dir)
        sc = self.sidecar
        self.categories = list(sc["vocabulary"]["categories"])
        self.actions = list(sc["actions"])
        self.done_action = int(sc["done_action"])
        try:  # (temperature, Done offset) of a sampled robot unless its flags say otherwise
            self.sampling = sampling_settings(sc)
        except ValueError as e:
            raise ModelMismatch(f"{self.model_dir / SIDECAR_NAME}: {e}") from None
        models = sc["models"]
        self.policy = PolicyRunner(load_checked_session(self.model_dir, "policy", models["policy"], threads, check_digest,
                                                         spinning), sc)
        self.resnet = self.detector = None
        self._check_features(sc.get("features"))
        self._check_int8(models)
        # A policy trained on the built-in benchmark: resnet18.onnx also turns the detector's boxes into
        # the benchmark's ROI features (docs/export.md, "Feature source").
        self.roi = "det_boxes" in [i["name"] for i in models.get("resnet", {}).get("inputs", [])]
        if perception:
            if "resnet" not in models:
                raise ModelMismatch(f"{self.model_dir}: no resnet model in the sidecar; export with resnet=True")
            self.resnet = load_checked_session(self.model_dir, "resnet", models["resnet"], threads, check_digest, spinning)
            if "detector" in models:
                self.detector = load_checked_session(self.model_dir, "detector", models["detector"], threads, check_digest,
                                                     spinning)
                det_n = models["detector"]["outputs"][0]["shape"][1]
                if det_n != self.policy.num_nodes:
                    raise ModelMismatch(f"detector: {det_n} categories, the policy {self.policy.num_nodes}")
            elif require_detector:
                raise ModelMismatch(f"{self.model_dir}: no detector.onnx (export with --detector PATH); "
                                    "pass --no-detector to run with no detections (the graph then sees nothing)")

    def _check_features(self, features: Optional[dict]) -> None:
        """ModelMismatch when the exported perception does not produce the features the policy was
        trained on (sidecar ``features``), unless the export recorded an explicit override."""
        if not features or features.get("trained") is None:
            self.log("warning: the sidecar does not say which features the policy was trained on "
                     "(an older export or checkpoint): the perception cannot be checked against it")
            return
        trained, exported = features["trained"], features.get("exported") or {}
        differ = feature_mismatch(trained, exported)
        if differ and not features.get("override"):
            raise ModelMismatch(f"{self.model_dir}: the policy was trained on features {trained}, the exported "
                                f"perception produces {exported} (different: {differ}); re-export with the "
                                "training data's backbone, or export with --allow_feature_mismatch true")
        if differ:
            self.log(f"warning: perception features {exported} differ from the policy's training features "
                     f"{trained} ({differ}); the export allowed it (features.override), expect worse behaviour")

    def _check_int8(self, models: dict) -> None:
        """Warn for each model quantized with full 8-bit weights on a CPU where they saturate."""
        full = [n for n, e in models.items() if e.get("quantization") and not e["quantization"].get("reduce_range")]
        if full and int8_saturates_here():
            self.log(f"warning: {', '.join(full)} quantized with full 8-bit weights, and this x86 CPU has no VNNI: "
                     "its int8 products saturate, so actions may differ from the float32 policy; re-export "
                     "with --int8_reduce_range true")

    def check_frame(self, rgb) -> None:
        """CameraFault unless ``rgb`` is a uint8 (H, W, 3) frame the perception models can take: not
        grayscale (the features were learnt from colour), no side under ``MIN_SIDE_FRACTION`` of a
        model input's (``preprocessing.<model>.size``), aspect ratio within ``MAX_ASPECT_CHANGE`` of
        the input's. Within those bounds the frame is resized (``INTER_AREA``), with one warning when
        that changes its aspect ratio by more than ``WARN_ASPECT_CHANGE``."""
        shape = getattr(rgb, "shape", None)
        if not isinstance(rgb, np.ndarray):
            raise CameraFault(f"camera frame: expected a uint8 (H, W, 3) RGB array, got {type(rgb).__name__}")
        if rgb.ndim == 2 or (rgb.ndim == 3 and rgb.shape[2] == 1):
            raise CameraFault(f"camera frame {shape}: grayscale, but the model was trained on colour images "
                              "(uint8 (H, W, 3) RGB); set the camera to a colour format")
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise CameraFault(f"camera frame {shape}: expected uint8 (H, W, 3) RGB")
        if rgb.dtype != np.uint8:
            raise CameraFault(f"camera frame {shape} {rgb.dtype}: expected uint8 (8-bit) RGB")
        h, w = rgb.shape[:2]
        for key, p in self.sidecar["preprocessing"].items():
            if (key == "detector" and self.detector is None) or (key == "resnet" and self.resnet is None):
                continue
            mh, mw = (int(v) for v in p["size"])
            where = f"the {key} input {mh}x{mw} (sidecar preprocessing.{key}.size)"
            if min(h, w) < MIN_SIDE_FRACTION * min(mh, mw):
                raise CameraFault(f"camera frame {h}x{w}: too small for {where}; a side of at least "
                                  f"{int(np.ceil(MIN_SIDE_FRACTION * min(mh, mw)))} px is needed")
            change = (w / h) / (mw / mh)
            if not 1 / MAX_ASPECT_CHANGE <= change <= MAX_ASPECT_CHANGE:
                raise CameraFault(f"camera frame {h}x{w}: aspect ratio {w / h:.3g} is too far from {where} "
                                  f"({mw / mh:.3g}; at most x{MAX_ASPECT_CHANGE:g} either way): crop the frames")
            if not self._warned_aspect and not 1 / WARN_ASPECT_CHANGE <= change <= WARN_ASPECT_CHANGE:
                self._warned_aspect = True
                self.log(f"warning: camera frames {h}x{w} are resized to {where}, which changes their "
                         f"aspect ratio by x{max(change, 1 / change):.2f}")

    def target_index(self, name: str) -> int:
        if name not in self.categories:
            raise ModelMismatch(f"target {name!r} is not in the model's vocabulary {self.categories}")
        return self.categories.index(name)

    def perceive(self, rgb: np.ndarray) -> dict[str, np.ndarray]:
        """One RGB uint8 (H, W, 3) frame → observation arrays with a batch dim of 1 (no target)."""
        import cv2

        pre = self.sidecar["preprocessing"]
        self.check_frame(rgb)

        def resized(key: str) -> np.ndarray:
            h, w = pre[key]["size"]
            img = rgb if rgb.shape[:2] == (h, w) else cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
            return np.ascontiguousarray(img)[None]  # (1, h, w, 3)

        obs = {}
        if self.detector is not None:
            f, b, s = self.detector.run(None, {"image": resized("detector")})
            obs.update(det_features=f, det_boxes=b, det_scores=s)
        else:  # no detections: zeros of the shapes the policy reads (the graph's "not detected")
            obs.update({k: np.zeros([1, *shape[1:]], np.float32) for k, shape in self.policy.obs_shapes.items()
                        if k in PERCEPTION_KEYS and k != "resnet"})
        if self.roi:  # the detector's boxes, the benchmark's ROI features (replacing the detector's own)
            obs["resnet"], obs["det_features"] = self.resnet.run(
                None, {"image": resized("resnet"), "det_boxes": obs["det_boxes"], "det_scores": obs["det_scores"]})
        else:
            obs["resnet"] = self.resnet.run(None, {"image": resized("resnet")})[0]  # (1, 512, 7, 7)
        return obs
