"""``gmn export``: checkpoint → ONNX policy step + perception models + sidecar, verified (docs/export.md).

Exporter choice (*decision*): the TorchScript exporter (``dynamo=False``). The step is a fixed
graph (no data-dependent control flow), the exporter writes one self-contained file (the dynamo
exporter writes ``.onnx.data`` unless ``external_data=False``), maps ``nn.LSTM`` with explicit
(h, c) to the ONNX LSTM op, and exports in seconds. Every model has a dynamic batch dim ``B``;
that it really is dynamic is checked by running onnxruntime at batch 1 and 2.

``quantize`` (opt-in) stores weights as int8 with onnxruntime's ``quantize_dynamic`` (per-channel
int8 weights, activations quantized at run time; the ops are in every onnxruntime CPU build):
``"lstm"`` turns the ONNX ``LSTM`` into ``DynamicQuantizeLSTM`` — its float32 weights are the
largest read of a memory-bound step, 4× smaller as int8 (docs/export.md) — and ``"all"`` also
every ``MatMul`` / ``Gemm``. Not exact: the export then checks the int8 model
against the float32 PyTorch policy with ``QUANTIZED_ATOL`` / ``QUANTIZED_RTOL`` and requires
``QUANTIZED_MIN_ACTION_AGREEMENT`` of the greedy actions to agree. Weights are 7-bit by default
(``int8_reduce_range``): exact integer products on x86 CPUs without VNNI too.

``quantize_detector="int8"`` (opt-in) runs the same ``quantize_dynamic`` on detector.onnx, for its
``MatMul`` / ``Gemm`` (the transformer and the heads); the ResNet-50 convolutions stay float32:
onnxruntime's dynamic ``ConvInteger`` was measured 4× *slower* than the float ``Conv`` (docs/export.md).
``"int8_static"`` makes those convolutions static int8 first (calibrated, as ``quantize_resnet`` below).
Its check is detection agreement with the float32 PyTorch detector (``DETECTOR_INT8_MIN_*``).

``quantize_resnet="int8"`` (opt-in) turns resnet18.onnx into a *static* int8 model (``quantize_static``,
QDQ, calibrated on camera frames: ``gmn.export.calibration``) — its convolutions then run as onnxruntime's
u8s8 integer kernels, which the dynamic form cannot give; the benchmark's ROI head stays float32. Its
check is feature cosine with the float32 PyTorch model on held-out frames (``RESNET_INT8_MIN_COSINE``).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
import warnings
from pathlib import Path
from typing import Literal, NamedTuple, Optional

import torch
from torch import nn

from gmn.export.sidecar import BATCH, FORMAT, SIDECAR_NAME, SIDECAR_SCHEMA_VERSION, model_entry, onnx_io, publish, write_sidecar
from gmn.observation import ACTIONS, DETR_FEATURES, DONE, OBS_KEYS, ROI_FEATURES, backbone_seed, observation_spec
from gmn.io import DISK_FULL_ERRNOS, os_error_in_chain
from gmn_edge.sidecar import feature_mismatch
from gmn.models.state import PolicyState, state_spec

POLICY_FILE = "policy.onnx"
RESNET_FILE = "resnet18.onnx"
DETECTOR_FILE = "detector.onnx"
OPSET = 17
QUANTIZE = {"lstm": ["LSTM"], "all": ["LSTM", "MatMul", "Gemm"]}
"""What ``quantize`` accepts and the ONNX ops it turns int8: ``"lstm"`` — the LSTM only
(DynamicQuantizeLSTM); ``"all"`` — also every matrix product of the encoder and heads
(DynamicQuantizeMatMul / MatMulInteger: activations quantized per tensor at run time)."""
OBSERVATION_SOURCES = {"resnet": "resnet:feature_map", "det_features": "detector:det_features",
                       "det_boxes": "detector:det_boxes", "det_scores": "detector:det_scores",
                       "target": "runtime: vocabulary index of --target"}
"""Where the robot gets each observation input: ``<perception model>:<its output>``, or the runtime."""
QUANTIZE_DETECTOR = {"int8": ["MatMul", "Gemm"], "int8_static": ["Conv", "MatMul", "Gemm"]}
"""What ``quantize_detector`` accepts and the ONNX ops of detector.onnx it turns int8: ``"int8"`` — the
matrix products, dynamic; ``"int8_static"`` — also the backbone's convolutions, static (calibrated, QDQ)."""
DETECTOR_INT8_MIN_AGREEMENT, DETECTOR_INT8_MIN_COSINE = 0.9, 0.9
"""An int8 detector must agree with the float32 PyTorch detector on at least this fraction of the
(image, category) detected / not-detected decisions, with mean feature cosine at least this (over
categories both detect), on the verification images."""
QUANTIZE_RESNET = ("int8",)
"""What ``quantize_resnet`` accepts: ``"int8"`` — static (calibrated) QDQ int8 of the ResNet-18 trunk."""
CALIBRATION_FRAMES = 32
"""Frames that calibrate a static int8 model (ResNet-18, detector); as many again, held out, verify it."""
RESNET_INT8_MIN_COSINE = 0.95
"""An int8 ResNet-18 must keep the mean cosine of its feature map (and of the ROI model's det_features)
to the float32 PyTorch model's at least this on the held-out frames (measured: docs/export.md)."""
QUANTIZED_ATOL, QUANTIZED_RTOL = 1e-2, 0.15
"""Tolerance of an int8 export against the float32 PyTorch policy: |Δ| ≤ atol + rtol · max |PyTorch|,
per step, for logits and values; a broken graph is far outside it (measured: see docs/export.md)."""
QUANTIZED_MIN_ACTION_AGREEMENT = 0.9
"""An int8 export must also take PyTorch's greedy action on at least this fraction of the
verification steps (a 7-bit ``--quantize all`` of the trained quickstart model: 116 / 120)."""


class PolicyStepGraph(nn.Module):
    """``policy.step`` with flat inputs/outputs: (obs..., state_in...) → (logits, value, state_out...).

    The target-aware node order is computed inside ``step`` from the ``target`` input, so it is part
    of the graph. ``prev_action`` is an input only: its next value is the chosen action's one-hot,
    written by the runtime (docs/DESIGN.md)."""

    def __init__(self, policy: nn.Module, state_names: list[str]) -> None:
        super().__init__()
        self.policy = policy
        self.state_names = state_names
        self.out_names = [n for n in state_names if n != "prev_action"]

    def forward(self, *inputs):
        obs = dict(zip(OBS_KEYS, inputs[: len(OBS_KEYS)]))
        tensors = dict(zip(self.state_names, inputs[len(OBS_KEYS):]))
        state = PolicyState.from_dict(tensors, self.policy.config, self.policy.num_nodes)
        logits, value, new = self.policy.step(obs, state)
        new = new.to_dict()
        return (logits, value, *(new[n] for n in self.out_names))


def _pin_output_shapes(path: str, module: nn.Module, args: tuple) -> None:
    """Write the concrete output shapes (batch dim ``B``) into the graph.

    The TorchScript exporter leaves dims it cannot infer through gathers as anonymous symbols
    (e.g. DETR's (B, N, ?) features); the sidecar and the runtime's mismatch check want every
    dim but the batch fixed."""
    import onnx

    with torch.no_grad():
        outs = module(*args)
    outs = outs if isinstance(outs, tuple) else (outs,)
    model = onnx.load(path)
    for value, ref in zip(model.graph.output, outs):
        dims = value.type.tensor_type.shape.dim
        del dims[:]
        for i, size in enumerate(ref.shape):
            d = dims.add()
            if i == 0:
                d.dim_param = BATCH
            else:
                d.dim_value = int(size)
    onnx.save(model, path)


def _onnx_export(module: nn.Module, args: tuple, path: Path, input_names: list[str], output_names: list[str],
                 dynamic: dict[str, dict[int, str]]) -> None:
    """Export to ``path`` atomically (tmp file in the same folder, then os.replace)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation and tracer warnings
            torch.onnx.export(module, args, tmp, dynamo=False, opset_version=OPSET, input_names=input_names,
                              output_names=output_names, dynamic_axes=dynamic, do_constant_folding=True)
        _pin_output_shapes(tmp, module, args)
        publish(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def export_policy(policy: nn.Module, out_dir: Path) -> tuple[Path, list[dict], list[dict]]:
    """Write ``policy.onnx``; returns (path, sidecar state entries, sidecar observation inputs)."""
    from gmn.export.verify import synthetic_observations

    spec = state_spec(policy.config, 1, policy.num_nodes)
    names = [s.name for s in spec]
    graph = PolicyStepGraph(policy, names).eval()
    obs = synthetic_observations(policy.num_nodes, 1, 1)[0]
    args = tuple(torch.from_numpy(obs[k]) for k in OBS_KEYS) + tuple(torch.zeros(s.shape) for s in spec)
    input_names = list(OBS_KEYS) + [f"state_in.{n}" for n in names]
    output_names = ["logits", "value"] + [f"state_out.{n}" for n in graph.out_names]
    dynamic = {n: {0: BATCH} for n in input_names + output_names}
    path = out_dir / POLICY_FILE
    _onnx_export(graph, args, path, input_names, output_names, dynamic)
    entries = [{"name": s.name, "input": f"state_in.{s.name}",
                "output": None if s.name == "prev_action" else f"state_out.{s.name}",
                "shape": [BATCH, *s.shape[1:]], "dtype": "float32", "initial": float(s.initial),
                "update": "one_hot_action" if s.name == "prev_action" else "output"} for s in spec]
    kept = {io["name"] for io in onnx_io(path)[0]}  # the exporter drops inputs the graph never reads
    observation = [{"name": k, "shape": [BATCH, *shape], "dtype": dtype.name, "source": OBSERVATION_SOURCES[k]}
                   for k, (shape, dtype) in observation_spec(policy.num_nodes).items() if k in kept]
    return path, entries, observation


def _quantize_dynamic(path: Path, ops: list[str], reduce_range: bool) -> None:
    """Rewrite ``path`` with int8 weights (per output channel) for the ONNX ``ops``, atomically.
    ``reduce_range``: 7-bit weights, so x86 CPUs without VNNI (whose u8s8 ``VPMADDUBSW`` sums pairs
    into a saturating int16) stay exact in their integer products (docs/export.md, "int8 on x86")."""
    from onnxruntime.quantization import QuantType, quantize_dynamic

    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.int8.", suffix=".tmp")
    os.close(fd)
    try:
        quantize_dynamic(str(path), tmp, op_types_to_quantize=ops, weight_type=QuantType.QInt8, per_channel=True,
                         reduce_range=reduce_range)
        publish(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _weights_record(reduce_range: bool) -> str:
    return "int8, per output channel" + (", 7-bit range (reduce_range)" if reduce_range else ", full 8-bit range")


def quantize_policy(path: Path, quantize: str, reduce_range: bool = True) -> dict:
    """Rewrite ``path`` (policy.onnx) with int8 weights for the ops ``QUANTIZE[quantize]``,
    atomically; returns the sidecar record. (``export`` checks ``quantize`` before any work.)"""
    _quantize_dynamic(path, QUANTIZE[quantize], reduce_range)
    return {"mode": quantize, "tool": "onnxruntime.quantization.quantize_dynamic", "ops": QUANTIZE[quantize],
            "weights": _weights_record(reduce_range), "reduce_range": bool(reduce_range),
            "activations": "uint8, dynamic (per step)"}


def quantize_detector_model(path: Path, quantize_detector: str, reduce_range: bool = True,
                            frames: Optional[list[dict]] = None, source: str = "") -> dict:
    """Rewrite ``path`` (detector.onnx) with int8 weights for the ops ``QUANTIZE_DETECTOR[quantize_detector]``,
    atomically; returns the sidecar record. ``int8_static`` first makes the convolutions static int8
    (calibrated on ``frames``, as ``quantize_resnet_model``), then the matrix products dynamic int8."""
    ops = QUANTIZE_DETECTOR[quantize_detector]
    if quantize_detector == "int8_static":
        if not frames:
            raise ValueError("quantize_detector='int8_static' needs calibration frames")
        dynamic = QUANTIZE_DETECTOR["int8"]  # the matrix products, as in 'int8'
        _quantize_static(path, frames, reduce_range, op_types=[op for op in ops if op not in dynamic])
        _quantize_dynamic(path, dynamic, reduce_range)
        return {"mode": quantize_detector, "tool": "onnxruntime.quantization.quantize_static (Conv, QDQ) + "
                "quantize_dynamic (MatMul, Gemm)", "ops": list(ops), "weights": _weights_record(reduce_range),
                "reduce_range": bool(reduce_range),
                "activations": "uint8: static (min-max calibrated) at the convolutions, dynamic at the matrix products",
                "calibration": {"frames": len(frames), "source": source}}
    _quantize_dynamic(path, ops, reduce_range)
    return {"mode": quantize_detector, "tool": "onnxruntime.quantization.quantize_dynamic", "ops": list(ops),
            "weights": _weights_record(reduce_range), "reduce_range": bool(reduce_range), "activations": "uint8, dynamic (per call)",
            "kept_float32": "Conv (the backbone): onnxruntime's dynamic ConvInteger is slower than its float Conv"}


def export_resnet(out_dir: Path, weights: Optional[str], seed: int, roi_nodes: Optional[int] = None) -> tuple[Path, nn.Module]:
    """resnet18.onnx: image → feature_map; with ``roi_nodes`` N (a policy trained on the built-in
    benchmark) also det_boxes (B, N, 4), det_scores (B, N) → det_features (B, N, 256), the benchmark's
    ROI features of the detector's boxes."""
    from gmn.export.perception import RESNET_INPUT, ResNetFeatures, ResNetRoiFeatures

    path = out_dir / RESNET_FILE
    image = torch.zeros(1, *RESNET_INPUT, 3, dtype=torch.uint8)
    if roi_nodes is None:
        model = ResNetFeatures(weights, seed)
        _onnx_export(model, (image,), path, ["image"], ["feature_map"], {"image": {0: BATCH}, "feature_map": {0: BATCH}})
        return path, model
    if weights is not None:
        raise ValueError(f"resnet_weights={weights!r}: the policy was trained on the built-in benchmark's ROI features, "
                         "which only its own backbone reproduces (resnet_seed); leave resnet_weights unset")
    model = ResNetRoiFeatures(seed)
    args = (image, torch.zeros(1, roi_nodes, 4), torch.zeros(1, roi_nodes))
    inputs, outputs = ["image", "det_boxes", "det_scores"], ["feature_map", "det_features"]
    _onnx_export(model, args, path, inputs, outputs, {n: {0: BATCH} for n in inputs + outputs})
    return path, model


def export_detector(out_dir: Path, detector: str, categories, label_map: str, size: tuple[int, int],
                    score_threshold: float) -> tuple[Path, nn.Module, dict]:
    from gmn.export.perception import DetrPerNode, build_label_map, load_detr

    detr = load_detr(detector)
    mapping = build_label_map(detr.config.id2label, categories, label_map)
    model = DetrPerNode(detr, categories, mapping, score_threshold).eval()
    path = out_dir / DETECTOR_FILE
    outputs = ["det_features", "det_boxes", "det_scores"]
    _onnx_export(model, (torch.zeros(1, *size, 3, dtype=torch.uint8),), path, ["image"], outputs,
                 {n: {0: BATCH} for n in ["image", *outputs]})
    names = {c: detr.config.id2label.get(i, detr.config.id2label.get(str(i), str(i))) for c, i in mapping.items()}
    return path, model, {"mode": label_map, "category_to_class": mapping, "category_to_class_name": names}


def _image_preprocessing(size: tuple[int, int]) -> dict:
    """What the robot feeds an image model: uint8 RGB NHWC at ``size``; normalisation is in the graph."""
    from gmn.export.perception import IMAGENET_MEAN, IMAGENET_STD

    return {"input": "image", "layout": "NHWC", "dtype": "uint8", "color": "RGB", "size": list(size),
            "resize": "area", "normalisation": "inside the graph: (x - 255 mean) / (255 std)",
            "mean": list(IMAGENET_MEAN), "std": list(IMAGENET_STD)}


def export(ckpt: str, out: str, detector: Optional[str] = None, label_map: str = "coco",
           detector_size: tuple[int, int] = (480, 480), score_threshold: float = 0.3, resnet: bool = True,
           resnet_weights: Optional[str] = None, resnet_seed: Optional[int] = None, verify: bool = True,
           verify_steps: Optional[int] = None, quantize: Optional[Literal["lstm", "all"]] = None,
           allow_feature_mismatch: bool = False, quantize_detector: Optional[Literal["int8", "int8_static"]] = None,
           int8_reduce_range: bool = True, quantize_resnet: Optional[Literal["int8"]] = None,
           calibration_images: Optional[str] = None) -> dict:
    """Export a checkpoint for the edge runtime and verify it against PyTorch.

    Args:
        ckpt: a gmn Lightning checkpoint (its ``gmn`` section holds the model config).
        out: output folder: new, empty or a previous export, which is replaced as a whole only once
            the new one is written and verified (a failed export leaves it untouched); gets
            policy.onnx, resnet18.onnx, detector.onnx, gmn_model.json.
        detector: local folder of a transformers ``DetrForObjectDetection`` (``save_pretrained``);
            None: no detector.onnx (the runtime then needs ``--no-detector``).
        label_map: detector classes → vocabulary: 'coco', 'identity' or a JSON {category: class}.
        detector_size: (H, W) the detector's input image is resized to (fixed in the graph).
        score_threshold: a category counts as detected at or above this confidence.
        resnet: also export ResNet-18 (image → 512×7×7).
        resnet_weights: torchvision resnet18 state dict; None: the benchmark's backbone
            (ImageNet from the local torch hub cache, else seeded random — the tag is recorded).
        resnet_seed: seed of that random backbone and of the ROI projection; None: the training
            data's (the checkpoint's ``feature_source``), else 0.
        verify: run the onnxruntime-vs-PyTorch checks (policy always at batch 1 and 2).
        verify_steps: steps per verification episode (default memory_length + 8).
        quantize: None (float32, exact), 'lstm' (int8 LSTM weights) or 'all' (int8 LSTM and matrix
            products); checked against float32 within ``QUANTIZED_ATOL`` + ``QUANTIZED_RTOL`` and
            ``QUANTIZED_MIN_ACTION_AGREEMENT`` of the greedy actions.
        allow_feature_mismatch: export even when the perception would not produce the features the
            policy was trained on (checkpoint ``feature_source``); recorded in the sidecar
            (``features.override``), which ``gmn-edge`` otherwise refuses (docs/export.md, "Feature source").
        quantize_detector: None (float32 detector.onnx), 'int8' (int8 weights of its matrix products,
            dynamic; the backbone convolutions stay float32) or 'int8_static' (also the convolutions, static,
            calibrated on ``calibration_images``); checked by detection agreement with the float32 PyTorch
            detector (``DETECTOR_INT8_MIN_AGREEMENT`` / ``_COSINE``), recorded in the sidecar.
        quantize_resnet: None (float32 resnet18.onnx) or 'int8' (static QDQ int8 of the ResNet-18 trunk,
            calibrated on ``calibration_images``; the ROI head stays float32); checked by feature cosine with
            the float32 PyTorch model on held-out frames (``RESNET_INT8_MIN_COSINE``), recorded in the sidecar.
        calibration_images: with ``quantize_resnet`` / ``quantize_detector='int8_static'``: a folder of the
            robot's camera frames (.png / .jpg);
            None: frames rendered by the built-in benchmark (right for a benchmark-trained policy).
        int8_reduce_range: with ``quantize`` / ``quantize_detector`` / ``quantize_resnet``: 7-bit int8 weights (onnxruntime's
            ``reduce_range``), accurate on every CPU; False: the full 8-bit range, for robots whose CPU has
            VNNI (or is ARM) — on x86 without VNNI its int8 products saturate and ``gmn-edge`` warns.
    Returns:
        the sidecar dict (also written to ``<out>/gmn_model.json``).
    """
    _check_arguments(ckpt, quantize)
    if quantize_detector is not None and quantize_detector not in QUANTIZE_DETECTOR:
        raise ValueError(f"quantize_detector={quantize_detector!r}: expected None or one of {list(QUANTIZE_DETECTOR)}")
    if quantize_detector is not None and detector is None:
        raise ValueError(f"quantize_detector={quantize_detector!r} needs a detector (--detector PATH)")
    if quantize_resnet is not None and quantize_resnet not in QUANTIZE_RESNET:
        raise ValueError(f"quantize_resnet={quantize_resnet!r}: expected None or one of {list(QUANTIZE_RESNET)}")
    if quantize_resnet is not None and not resnet:
        raise ValueError(f"quantize_resnet={quantize_resnet!r} needs the ResNet-18 export (resnet true)")
    if calibration_images is not None and quantize_resnet is None and quantize_detector != "int8_static":
        raise ValueError(f"calibration_images={calibration_images!r} is only used with quantize_resnet='int8' or "
                         "quantize_detector='int8_static'")
    if calibration_images is not None and not Path(calibration_images).is_dir():
        raise ValueError(f"calibration_images={calibration_images!r}: not a folder (expected a folder of .png / .jpg "
                         "camera frames)")
    final_dir = Path(os.path.realpath(out))  # a symlinked folder: its target is replaced
    check_out_folder(final_dir)
    final_dir.parent.mkdir(parents=True, exist_ok=True)
    # Everything is built and verified in a temporary sibling folder and swapped in only when whole:
    # a failed export (bad checkpoint, parity, a crash) leaves the previous export as it was.
    out_dir = _staging_folder(final_dir)
    try:
        sidecar = _export_into(ckpt, out_dir, detector, label_map, detector_size, score_threshold, resnet,
                               resnet_weights, resnet_seed, verify, verify_steps, quantize, allow_feature_mismatch,
                               quantize_detector, int8_reduce_range, quantize_resnet, calibration_images)
        swap_into_place(out_dir, final_dir)
    except Exception as e:
        full = out_of_space(e, out_dir, final_dir)
        if full is None:
            raise
        raise full from e
    finally:
        shutil.rmtree(out_dir, ignore_errors=True)
    sizes = ", ".join(f"{e['file']} {e['bytes'] / 1e6:.1f} MB" for e in sidecar["models"].values())
    print(f"gmn export: wrote {final_dir} ({sizes})")
    return sidecar


LOW_DISK_BYTES = 256 * 1024 ** 2
"""Below this much free space (or twice the export's largest file) a failed export is reported as a full disk."""


def out_of_space(error: BaseException, staging: Path, final_dir: Path) -> Optional[OSError]:
    """An ENOSPC OSError naming the disk when ``error`` ended an export for want of space, else None.

    A full disk rarely surfaces as such: onnxruntime's quantizers leave a truncated model, which onnx
    then fails to parse (``DecodeError``). So besides an ENOSPC / EDQUOT anywhere in the exception chain,
    any failure with less than ``LOW_DISK_BYTES`` or twice the largest file written so far left free
    on the staging folder's file system counts (int8 quantization keeps ~3 copies of a model at once)."""
    import errno

    from gmn.export.verify import ParityError

    e = os_error_in_chain(error, DISK_FULL_ERRNOS)
    try:
        free = shutil.disk_usage(staging).free
        largest = max((p.stat().st_size for p in staging.rglob("*") if p.is_file()), default=0)
    except OSError:
        return None
    deliberate = isinstance(error, (ValueError, ParityError))  # our own checks keep their messages
    if e is None and (deliberate or free >= max(LOW_DISK_BYTES, 2 * largest)):
        return None
    return OSError(errno.ENOSPC, f"gmn export ran out of disk space: {free / 1e6:.0f} MB free on the file system of "
                                 f"{final_dir.parent} (the export's largest file so far: {largest / 1e6:.0f} MB; int8 "
                                 f"quantization needs about three times a model's size). Free space and rerun; "
                                 f"{final_dir} is as it was before. ({type(error).__name__}: {error})")


def _check_arguments(ckpt: str, quantize: Optional[str]) -> None:
    """ValueError for a missing checkpoint or an unknown quantize mode, before any work."""
    if not Path(ckpt).is_file():
        raise ValueError(f"ckpt={ckpt!r}: no such file")
    if quantize is not None and quantize not in QUANTIZE:
        raise ValueError(f"quantize={quantize!r}: expected None or one of {list(QUANTIZE)}")


def _staging_folder(final_dir: Path) -> Path:
    """A new temporary sibling of ``final_dir``, with the permissions of a normal folder."""
    out_dir = Path(tempfile.mkdtemp(dir=final_dir.parent, prefix=f".{final_dir.name}.export-"))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(out_dir, 0o777 & ~umask)  # mkdtemp makes it 0700; the folder is copied to a robot and shared
    return out_dir


EXPORT_FILES = (POLICY_FILE, RESNET_FILE, DETECTOR_FILE, SIDECAR_NAME)


def check_out_folder(out_dir: Path) -> None:
    """``--out`` must be new, empty or a previous export (it is replaced as a whole): ValueError otherwise."""
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"out={str(out_dir)!r} exists and is not a folder")
    if not out_dir.is_dir() or (out_dir / SIDECAR_NAME).is_file():
        return
    foreign = sorted(p.name for p in out_dir.iterdir() if p.name not in EXPORT_FILES and not p.name.startswith("."))
    if foreign:
        raise ValueError(f"out={str(out_dir)!r} is neither empty nor a `gmn export` folder (no {SIDECAR_NAME}; it "
                         f"holds {foreign[:6]}): the export replaces its folder as a whole, choose a new or empty one")


def _exchange(a: Path, b: Path) -> bool:
    """Swap two folders in one atomic step (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    import ctypes
    import ctypes.util
    import sys

    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    return renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0


def swap_into_place(new_dir: Path, out_dir: Path) -> None:
    """Put the finished export ``new_dir`` at ``out_dir``. Files of a previous export folder that the
    export does not write (notes, edge-sim results) are carried over; the previous model files are not."""
    if not out_dir.exists():
        os.rename(new_dir, out_dir)
        return
    for p in out_dir.iterdir():
        if p.name not in EXPORT_FILES and not p.name.startswith(".") and not (new_dir / p.name).exists():
            (shutil.copytree if p.is_dir() else shutil.copy2)(p, new_dir / p.name)
    if _exchange(new_dir, out_dir):
        return  # new_dir now holds the previous export; the caller removes it
    old = Path(tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.previous-"))
    os.rmdir(old)
    os.rename(out_dir, old)  # not atomic as a pair: between the two renames there is no out_dir
    os.rename(new_dir, out_dir)
    shutil.rmtree(old, ignore_errors=True)


def _export_into(ckpt: str, out_dir: Path, detector, label_map, detector_size, score_threshold, resnet, resnet_weights,
                 resnet_seed, verify, verify_steps, quantize, allow_feature_mismatch,
                 quantize_detector, int8_reduce_range, quantize_resnet, calibration_images) -> dict:
    """Write and verify every model of the export into ``out_dir``, then its sidecar."""
    from gmn.data.vocabulary import load_vocabulary

    policy, meta = _load_finite_policy(ckpt)
    vocab = load_vocabulary(policy.config.vocabulary)
    trained = meta.get("feature_source")
    roi = trained is not None and trained["det_features"] == ROI_FEATURES and resnet
    seed = _resnet_seed(resnet_seed, trained)
    t0 = time.perf_counter()
    written: dict[str, _Written] = {}
    written["policy"], state_entries, observation = _export_policy_step(policy, out_dir, quantize, verify, verify_steps,
                                                                        int8_reduce_range)
    if resnet:
        written["resnet"] = _export_resnet_step(out_dir, resnet_weights, seed, verify,
                                                policy.num_nodes if roi else None, quantize_resnet,
                                                calibration_images, int8_reduce_range, policy.config.vocabulary)
    if detector is not None:
        written["detector"] = _export_detector_step(out_dir, detector, vocab.categories, label_map, detector_size,
                                                    score_threshold, verify, quantize_detector, int8_reduce_range,
                                                    calibration_images, policy.config.vocabulary)
    features = _check_feature_source(ckpt, trained, written, roi, seed, allow_feature_mismatch)
    if roi:  # the benchmark's ROI features come out of resnet18.onnx, from the detector's boxes
        observation = [dict(o, source="resnet:det_features") if o["name"] == "det_features" else o for o in observation]
    models = {name: w.entry for name, w in written.items()}
    _check_single_files(models)
    sidecar = _sidecar(policy, meta, ckpt, vocab, models, observation, state_entries,
                       preprocessing={n: w.preprocessing for n, w in written.items() if w.preprocessing is not None},
                       verification={n: w.verification for n, w in written.items() if w.verification is not None},
                       export_seconds=round(time.perf_counter() - t0, 2))
    sidecar["features"] = features
    write_sidecar(out_dir, sidecar)
    return sidecar


def _resnet_seed(resnet_seed: Optional[int], trained: Optional[dict]) -> int:
    """The backbone/ROI seed: given, else the training data's, else 0."""
    if resnet_seed is not None:
        return int(resnet_seed)
    if trained is None:
        return 0
    if trained.get("roi_seed") is not None:
        return int(trained["roi_seed"])
    return backbone_seed(str(trained.get("resnet", "")))


def _check_feature_source(ckpt: str, trained: Optional[dict], written: dict, roi: bool, seed: int,
                          allow: bool) -> dict:
    """The sidecar's ``features``: what the policy was trained on, what the exported perception
    produces, and whether a difference was allowed. ValueError on a difference unless ``allow``."""
    exported = {"det_features": None, "resnet": None, "roi_seed": None}  # None: not produced by this export
    if "resnet" in written:
        exported["resnet"] = written["resnet"].entry["weights"]
    if roi:
        exported["det_features"], exported["roi_seed"] = ROI_FEATURES, seed
    elif "detector" in written:
        exported["det_features"] = DETR_FEATURES
    if trained is None:
        warnings.warn(f"ckpt={ckpt!r} records no feature_source (trained before gmn recorded it): the export "
                      "cannot check that its perception produces the features the policy was trained on")
        return {"trained": None, "exported": exported, "override": False}
    differ = feature_mismatch(trained, exported)
    if differ and not allow:
        raise ValueError(
            f"ckpt={ckpt!r}: the policy was trained on features {trained}, but this export's perception would "
            f"produce {exported} (different: {differ}); a policy only works on its own feature space. Export the "
            "training data's backbone (resnet_seed / ImageNet weights in the torch hub cache), or pass "
            "allow_feature_mismatch=True (--allow_feature_mismatch true) to export anyway, recorded in the sidecar")
    if differ:
        warnings.warn(f"exporting with features {exported} for a policy trained on {trained} (allowed)")
    return {"trained": trained, "exported": exported, "override": bool(differ)}


def _load_finite_policy(ckpt: str):
    """(policy, checkpoint metadata); ValueError naming the tensors if any weight is NaN or inf."""
    from gmn.models.checkpoint import load_policy_from_checkpoint

    policy, meta = load_policy_from_checkpoint(ckpt)
    bad = [n for n, p in policy.named_parameters() if not torch.isfinite(p).all()]
    if bad:
        raise ValueError(f"ckpt={ckpt!r}: {len(bad)} parameter tensors hold NaN or inf ({', '.join(bad[:4])}"
                         f"{' ...' if len(bad) > 4 else ''}): the run diverged; export an earlier checkpoint")
    return policy, meta


class _Written(NamedTuple):
    """One exported model: its sidecar entry, its image preprocessing and its parity figures (None:
    not an image model / not verified)."""

    entry: dict
    preprocessing: Optional[dict]
    verification: Optional[dict]


def _export_policy_step(policy: nn.Module, out_dir: Path, quantize: Optional[str], verify: bool,
                        verify_steps: Optional[int], reduce_range: bool) -> tuple[_Written, list[dict], list[dict]]:
    """policy.onnx (int8 if ``quantize``), verified if ``verify``; also returns the sidecar's state
    entries and observation inputs."""
    path, state_entries, observation = export_policy(policy, out_dir)
    quantization = quantize_policy(path, quantize, reduce_range) if quantize is not None else None
    entry = model_entry(path, quantization=quantization)
    v = None
    if verify:
        from gmn.export.verify import verify_policy

        v = verify_policy(policy, str(path), state_entries, steps=verify_steps,
                          atol=QUANTIZED_ATOL if quantize else 1e-4, rtol=QUANTIZED_RTOL if quantize else 0.0,
                          exact_actions=quantize is None,
                          min_action_agreement=QUANTIZED_MIN_ACTION_AGREEMENT if quantize else 0.0)
        print(f"gmn export: policy {f'(int8 {quantize}) ' if quantize else ''}parity OK at batch {v['batch_sizes']} over "
              f"{v['steps']} steps with resets (max |logit diff| {v['max_abs_logit_diff']:.2e}, greedy actions "
              f"agree {v['actions_agree']}/{v['actions_total']})")
    return _Written(entry, None, v), state_entries, observation


def _roi_head_nodes(model) -> list[str]:
    """Names of the nodes downstream of ``det_boxes`` / ``det_scores`` or of a ``RoiAlign``: the
    benchmark's ROI head, which stays float32 in an int8 ResNet (cheap, and its inputs are the
    detector's boxes, not image statistics)."""
    tainted = {"det_boxes", "det_scores"}
    names = []
    for node in model.graph.node:  # ONNX nodes are in topological order
        if node.op_type == "RoiAlign" or tainted & set(node.input):
            tainted.update(node.output)
            names.append(node.name)
    return names


def _quantize_static(path: Path, frames: list[dict], reduce_range: bool, op_types: Optional[list[str]] = None) -> list[str]:
    """Rewrite ``path`` as a static int8 model, atomically: onnxruntime's ``quantize_static`` in QDQ
    format, calibrated (min-max) on ``frames`` (the model's inputs), uint8 activations and int8
    per-channel weights — onnxruntime's fast u8s8 kernels on x86 (signed activations were no faster than
    float32 here: docs/export.md, "int8 ResNet-18"); ``op_types``: only these ops (None: all it can).
    The ROI head, if any, stays float32. Returns the names of the nodes kept float32 that way."""
    import onnx
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    class Frames(CalibrationDataReader):
        def __init__(self) -> None:
            self.items = iter(frames)

        def get_next(self):
            return next(self.items, None)

    work = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.int8."))
    try:
        pre, out = work / "pre.onnx", work / "int8.onnx"
        # ONNX shape inference + graph folding, as onnxruntime advises (its symbolic pass fails on RoiAlign)
        quant_pre_process(str(path), str(pre), skip_symbolic_shape=True)
        excluded = _roi_head_nodes(onnx.load(str(pre)))
        quantize_static(str(pre), str(out), Frames(), quant_format=QuantFormat.QDQ, per_channel=True,
                        reduce_range=reduce_range, activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                        nodes_to_exclude=excluded, op_types_to_quantize=op_types)
        publish(str(out), path)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return excluded


def quantize_resnet_model(path: Path, frames: list[dict], reduce_range: bool = True, source: str = "") -> dict:
    """Rewrite ``path`` (resnet18.onnx) as a static int8 model (``_quantize_static``), atomically;
    returns the sidecar record."""
    excluded = _quantize_static(path, frames, reduce_range)
    return {"mode": "int8", "tool": "onnxruntime.quantization.quantize_static", "format": "QDQ",
            "weights": _weights_record(reduce_range), "reduce_range": bool(reduce_range),
            "activations": "uint8, static (min-max calibrated)", "calibration": {"frames": len(frames), "source": source},
            "kept_float32": "the ROI head (RoiAlign and its projection)" if excluded else None}


def calibration_frames(calibration_images: Optional[str], size: tuple[int, int], num_nodes: Optional[int],
                       vocabulary: str) -> tuple[list[dict], list[dict], str]:
    """(calibration frames, held-out frames, source) for a static int8 model: ``CALIBRATION_FRAMES``
    of each, from ``calibration_images`` or rendered by the benchmark (``gmn.export.calibration``)."""
    from gmn.export.calibration import benchmark_frames, image_folder_frames

    count = 2 * CALIBRATION_FRAMES  # every other frame calibrates, the rest verify
    if calibration_images is not None:
        frames, source = image_folder_frames(calibration_images, count, size, num_nodes), str(calibration_images)
    else:
        frames, source = benchmark_frames(count, size, num_nodes, vocabulary), "rendered benchmark frames"
    calibration, held_out = (frames[::2], frames[1::2]) if len(frames) > 1 else (frames, frames)
    return calibration, held_out, source


def _export_resnet_step(out_dir: Path, resnet_weights: Optional[str], resnet_seed: int, verify: bool,
                        roi_nodes: Optional[int] = None, quantize_resnet: Optional[str] = None,
                        calibration_images: Optional[str] = None, reduce_range: bool = True,
                        vocabulary: str = "ai2thor") -> _Written:
    """resnet18.onnx (with the benchmark's ROI features when ``roi_nodes``; static int8 if
    ``quantize_resnet``), verified if ``verify``: float32 to 1e-3 of the output scale, int8 by feature
    cosine on frames held out from its calibration."""
    from gmn.export.perception import RESNET_INPUT

    path, module = export_resnet(out_dir, resnet_weights, resnet_seed, roi_nodes)
    quantization, held_out = None, None
    if quantize_resnet is not None:
        calibration, held_out, source = calibration_frames(calibration_images, RESNET_INPUT, roi_nodes, vocabulary)
        quantization = quantize_resnet_model(path, calibration, reduce_range, source)
    entry = model_entry(path, weights=module.weights_tag, quantization=quantization)
    v = None
    if verify and quantization is not None:
        from gmn.export.verify import verify_resnet_int8

        v = verify_resnet_int8(module, str(path), held_out, min_cosine=RESNET_INT8_MIN_COSINE)
        det = (f", det_features {v['det_features_mean_cosine']:.4f} over {v['det_features_detected']} detections"
               if v.get("det_features_mean_cosine") is not None else "")
        print(f"gmn export: resnet18 (int8) vs float32 PyTorch on {v['frames']} held-out frames: feature-map cosine "
              f"mean {v['feature_map_mean_cosine']:.4f} (min {v['feature_map_min_cosine']:.4f}){det}")
    elif verify:
        from gmn.export.verify import verify_image_model, verify_roi_model

        v = (verify_image_model(module, str(path), RESNET_INPUT) if roi_nodes is None
             else verify_roi_model(module, str(path), RESNET_INPUT, roi_nodes))
    return _Written(entry, _image_preprocessing(RESNET_INPUT), v)


def _export_detector_step(out_dir: Path, detector: str, categories, label_map: str, detector_size,
                          score_threshold: float, verify: bool, quantize_detector: Optional[str],
                          reduce_range: bool, calibration_images: Optional[str] = None,
                          vocabulary: str = "ai2thor") -> _Written:
    """detector.onnx (its entry records the resolved label map; int8 if ``quantize_detector``),
    verified if ``verify``: float32 to 1e-3 of the output scale, int8 by detection agreement (on
    random images; ``int8_static`` on frames held out from its calibration)."""
    size = (int(detector_size[0]), int(detector_size[1]))
    path, module, mapping = export_detector(out_dir, detector, categories, label_map, size, score_threshold)
    quantization, held_out = None, None
    if quantize_detector == "int8_static":
        calibration, held_out, source = calibration_frames(calibration_images, size, None, vocabulary)
        quantization = quantize_detector_model(path, quantize_detector, reduce_range, calibration, source)
    elif quantize_detector is not None:
        quantization = quantize_detector_model(path, quantize_detector, reduce_range)
    entry = model_entry(path, source=str(detector), label_map=mapping, score_threshold=score_threshold,
                        quantization=quantization)
    v = None
    if verify and quantize_detector is None:
        from gmn.export.verify import verify_image_model

        v = verify_image_model(module, str(path), size)
    elif verify:
        from gmn.export.verify import verify_detector_agreement

        v = verify_detector_agreement(module, str(path), size, min_agreement=DETECTOR_INT8_MIN_AGREEMENT,
                                      min_cosine=DETECTOR_INT8_MIN_COSINE,
                                      images=None if held_out is None else [f["image"] for f in held_out])
        print(f"gmn export: detector ({quantize_detector}) agrees with float32 PyTorch on "
              f"{v['decisions_agree']:.1%} of detected/not-detected decisions over {v['images']} images (box IoU "
              f"{v['mean_box_iou']}, feature cosine {v['mean_feature_cosine']}, max |score diff| "
              f"{v['max_abs_score_diff']:.2e})")
    return _Written(entry, _image_preprocessing(size), v)


def _check_single_files(models: dict) -> None:
    """RuntimeError unless every model keeps its weights inside its own file (the robot copies the listed files)."""
    for name, entry in models.items():
        if entry["external_data"]:
            raise RuntimeError(f"{name}: {entry['file']} keeps weights in {entry['external_data']}: expected a single file")


def _sidecar(policy: nn.Module, meta: dict, ckpt: str, vocab, models: dict, observation: list[dict],
             state_entries: list[dict], preprocessing: dict, verification: dict, export_seconds: float) -> dict:
    """The sidecar dict (layout: ``export/sidecar.py``)."""
    evaluation = meta.get("evaluation") or {}
    return {
        "schema_version": SIDECAR_SCHEMA_VERSION,
        "format": FORMAT,
        "models": models,
        "observation": observation,
        "state": state_entries,
        "vocabulary": {"name": vocab.name, "categories": list(vocab.categories),
                       "room_types": {k: list(v) for k, v in vocab.room_types.items()}},
        "actions": list(ACTIONS),
        "done_action": DONE,
        "preprocessing": preprocessing,
        "model_config": policy.config.to_dict(),
        "checkpoint": {"path": str(ckpt), "schema_version": meta.get("schema_version"),
                       "env_steps": meta.get("env_steps")},
        # what the checkpoint's `gmn test` samples with: a sampled robot uses it unless told otherwise
        "sampling": {"temperature": float(evaluation.get("sample_temperature", 1.0)),
                     "done_offset": float(evaluation.get("sample_done_offset", 0.0))},
        "verification": verification,
        "export_seconds": export_seconds,
    }
