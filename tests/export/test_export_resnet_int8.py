"""``gmn export --quantize_resnet int8``: a static int8 resnet18.onnx calibrated on rendered benchmark
frames or a folder of camera frames, its sidecar record and feature cosines, the runtime runs it,
the ROI head stays float32, bad values are refused and a failed check leaves the old export."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import gmn.export.onnx_export as onnx_export
from gmn.export.calibration import benchmark_frames, image_folder_frames
from gmn.export.onnx_export import export
from gmn.export.verify import ParityError

ROI = {"det_features": "roi-resnet18", "resnet": "random-seed-0", "roi_seed": 0}


@pytest.fixture(scope="module")
def few_frames():
    """Calibrate on 4 frames and verify on 4 (the default is 32 + 32): the tests check the mechanism."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(onnx_export, "CALIBRATION_FRAMES", 4)
        yield


def _roi_checkpoint(src, path):
    ck = torch.load(src, weights_only=False)
    ck["gmn"]["feature_source"] = ROI
    torch.save(ck, path)
    return str(path)


@pytest.fixture(scope="module")
def int8_exports(tmp_path_factory, checkpoints, few_frames):
    root = tmp_path_factory.mktemp("resnet_int8")
    plain = export(str(checkpoints["stream"]), str(root / "plain"), quantize_resnet="int8")
    roi_ckpt = _roi_checkpoint(checkpoints["stream"], root / "roi.ckpt")
    roi = export(roi_ckpt, str(root / "roi"), quantize_resnet="int8")
    return {"plain": (root / "plain", plain), "roi": (root / "roi", roi, roi_ckpt)}


def test_sidecar_records_the_static_quantization_and_its_cosines(int8_exports):
    import onnx

    out, sidecar = int8_exports["plain"]
    q = sidecar["models"]["resnet"]["quantization"]
    assert q["mode"] == "int8" and q["tool"] == "onnxruntime.quantization.quantize_static" and q["format"] == "QDQ"
    assert q["reduce_range"] is True and q["calibration"] == {"frames": 4, "source": "rendered benchmark frames"}
    assert q["kept_float32"] is None  # no ROI head in a DETR-feature export
    assert sidecar["models"]["policy"]["quantization"] is None  # the policy stays float32
    ops = {n.op_type for n in onnx.load(str(out / "resnet18.onnx")).graph.node}
    assert {"QuantizeLinear", "DequantizeLinear", "Conv"} <= ops
    v = sidecar["verification"]["resnet"]
    assert v["frames"] == 4 and v["batch_sizes"] == [1, 2]
    assert v["feature_map_mean_cosine"] >= v["min_cosine"] == onnx_export.RESNET_INT8_MIN_COSINE
    assert 0 < v["feature_map_rel_error"] < 0.3


def test_roi_head_stays_float32_and_its_features_are_checked(int8_exports):
    import onnx

    out, sidecar, _ = int8_exports["roi"]
    assert sidecar["models"]["resnet"]["quantization"]["kept_float32"].startswith("the ROI head")
    graph = onnx.load(str(out / "resnet18.onnx")).graph
    producer = {o: n for n in graph.node for o in n.output}
    roi_aligns = [n for n in graph.node if n.op_type == "RoiAlign"]
    assert roi_aligns
    for n in roi_aligns:  # its boxes input is never a quantized tensor
        assert producer.get(n.input[1]) is None or producer[n.input[1]].op_type != "DequantizeLinear"
    v = sidecar["verification"]["resnet"]
    assert v["det_features_detected"] > 0 and v["det_features_mean_cosine"] >= 0.95


def test_runtime_runs_the_int8_resnet(int8_exports):
    from gmn_edge.model import EdgeModel

    out, _, _ = int8_exports["roi"]
    model = EdgeModel(out, require_detector=False)
    frame = np.random.default_rng(0).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    obs = model.perceive(frame)
    assert obs["resnet"].shape == (1, 512, 7, 7) and np.all(np.isfinite(obs["resnet"]))


def test_benchmark_frames_carry_the_detectors_boxes_per_category():
    frames = benchmark_frames(4, (224, 224), num_nodes=22)
    assert len(frames) == 4 and all(f["image"].shape == (1, 224, 224, 3) and f["image"].dtype == np.uint8 for f in frames)
    assert sum(int((f["det_scores"] > 0).sum()) for f in frames) > 0
    detected = np.concatenate([f["det_boxes"][f["det_scores"] > 0] for f in frames])
    assert np.all(detected[:, 2:] > detected[:, :2]) and np.all((detected >= -0.1) & (detected <= 1.1))
    again = benchmark_frames(4, (224, 224), num_nodes=22)  # seeded: the same frames
    assert all(np.array_equal(a["image"], b["image"]) for a, b in zip(frames, again))


def test_calibration_from_a_folder_of_camera_frames(tmp_path, checkpoints, few_frames):
    import cv2

    cam = tmp_path / "cam"
    cam.mkdir()
    rng = np.random.default_rng(1)
    for i in range(3):
        img = cv2.GaussianBlur(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8), (9, 9), 3)
        cv2.imwrite(str(cam / f"frame_{i:03d}.png"), img)
    (cam / "notes.txt").write_text("not an image")
    frames = image_folder_frames(str(cam), 8, (224, 224))
    assert len(frames) == 3 and frames[0]["image"].shape == (1, 224, 224, 3)
    sidecar = export(str(checkpoints["stream"]), str(tmp_path / "out"), quantize_resnet="int8",
                     calibration_images=str(cam))
    assert sidecar["models"]["resnet"]["quantization"]["calibration"] == {"frames": 2, "source": str(cam)}


@pytest.mark.parametrize("kwargs, message", [
    ({"quantize_resnet": "int4"}, "quantize_resnet='int4': expected None or one of \\['int8'\\]"),
    ({"quantize_resnet": "int8", "resnet": False}, "needs the ResNet-18 export"),
    ({"calibration_images": "/tmp"}, "only used with quantize_resnet='int8'"),
    ({"quantize_resnet": "int8", "calibration_images": "/nonexistent/frames"}, "not a folder"),
])
def test_bad_arguments_are_value_errors_before_any_work(tmp_path, checkpoints, kwargs, message):
    with pytest.raises(ValueError, match=message):
        export(str(checkpoints["stream"]), str(tmp_path / "x"), **kwargs)
    assert not (tmp_path / "x").exists()


def test_a_folder_without_images_is_refused_and_writes_nothing(tmp_path, checkpoints):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no .png / .jpg images"):
        export(str(checkpoints["stream"]), str(tmp_path / "x"), quantize_resnet="int8",
               calibration_images=str(tmp_path / "empty"))
    assert not (tmp_path / "x").exists()


def test_a_failed_int8_check_leaves_the_previous_export(tmp_path, checkpoints, few_frames, monkeypatch):
    out = tmp_path / "out"
    export(str(checkpoints["stream"]), str(out), resnet=False)
    before = json.loads((out / "gmn_model.json").read_text())
    monkeypatch.setattr(onnx_export, "RESNET_INT8_MIN_COSINE", 1.01)  # no int8 model reaches it
    with pytest.raises(ParityError, match="int8 ResNet-18 vs float32 PyTorch"):
        export(str(checkpoints["stream"]), str(out), quantize_resnet="int8")
    assert json.loads((out / "gmn_model.json").read_text()) == before
    assert not (out / "resnet18.onnx").exists()
