"""``gmn export --quantize_detector int8``: int8 detector.onnx, its sidecar record and agreement
figures, the runtime runs it, bad values are refused."""

from __future__ import annotations

import numpy as np
import pytest


from gmn.export.onnx_export import QUANTIZE_DETECTOR, export
from gmn.export.verify import detection_agreement


@pytest.fixture(scope="module")
def int8_export(tmp_path_factory, checkpoints, tiny_detr):
    out = tmp_path_factory.mktemp("det_int8")
    sidecar = export(str(checkpoints["stream"]), str(out), detector=str(tiny_detr), detector_size=(64, 64),
                     quantize_detector="int8")
    return out, sidecar


def test_sidecar_records_quantization_and_agreement(int8_export):
    import onnx

    out, sidecar = int8_export
    entry = sidecar["models"]["detector"]
    assert entry["quantization"]["mode"] == "int8" and entry["quantization"]["ops"] == QUANTIZE_DETECTOR["int8"]
    assert entry["quantization"]["reduce_range"] is True  # 7-bit weights, the default
    assert sidecar["models"]["policy"]["quantization"] is None  # the policy stays float32
    ops = {n.op_type for n in onnx.load(str(out / "detector.onnx")).graph.node}
    assert "DynamicQuantizeLinear" in ops or "DynamicQuantizeMatMul" in ops  # int8 matrix products in the graph
    assert "Conv" in ops and "ConvInteger" not in ops  # the backbone stays float32
    v = sidecar["verification"]["detector"]
    assert v["images"] == 12 and v["decisions"] == 12 * 22
    assert v["decisions_agree"] >= v["min_agreement"] == 0.9
    assert v["detected_both"] > 0 and v["mean_feature_cosine"] >= 0.9 and v["mean_box_iou"] > 0.5
    assert 0 <= v["max_abs_score_diff"] < 0.5


def test_float32_detector_is_unchanged_by_default(tmp_path, checkpoints, tiny_detr):
    sidecar = export(str(checkpoints["stream"]), str(tmp_path), detector=str(tiny_detr), detector_size=(64, 64))
    assert sidecar["models"]["detector"]["quantization"] is None
    assert sidecar["verification"]["detector"]["max_rel_diff"] <= 1e-3  # the exact check, as before


def test_runtime_loads_and_runs_the_int8_detector(int8_export):
    from gmn_edge.model import EdgeModel

    out, _ = int8_export
    model = EdgeModel(out)
    frame = np.random.default_rng(0).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    obs = model.perceive(frame)
    assert obs["det_features"].shape == (1, 22, 256) and obs["det_scores"].shape == (1, 22)
    obs["target"] = np.array([model.target_index("Fridge")])
    logits, value, _ = model.policy.step(obs, model.policy.initial_state(1))
    assert np.all(np.isfinite(logits)) and logits.shape == (1, 6)


@pytest.mark.parametrize("value", ["int4", "fp16", "INT8"])
def test_unknown_quantize_detector_is_a_value_error(tmp_path, checkpoints, tiny_detr, value):
    with pytest.raises(ValueError, match=f"quantize_detector='{value}': expected None or one of \\['int8', 'int8_static'\\]"):
        export(str(checkpoints["stream"]), str(tmp_path / "x"), detector=str(tiny_detr), quantize_detector=value)
    assert not (tmp_path / "x").exists()


def test_quantize_detector_without_detector_is_a_value_error(tmp_path, checkpoints):
    with pytest.raises(ValueError, match="needs a detector"):
        export(str(checkpoints["stream"]), str(tmp_path / "x"), resnet=False, quantize_detector="int8")


def test_static_int8_detector_quantizes_the_convolutions_and_checks_held_out_frames(tmp_path, checkpoints, tiny_detr,
                                                                                   monkeypatch):
    import onnx

    import gmn.export.onnx_export as onnx_export

    monkeypatch.setattr(onnx_export, "CALIBRATION_FRAMES", 4)  # 4 calibrate, 4 verify (default 32 + 32)
    sidecar = export(str(checkpoints["stream"]), str(tmp_path / "out"), detector=str(tiny_detr),
                     detector_size=(64, 64), resnet=False, quantize_detector="int8_static")
    q = sidecar["models"]["detector"]["quantization"]
    assert q["mode"] == "int8_static" and q["ops"] == QUANTIZE_DETECTOR["int8_static"]
    assert q["calibration"] == {"frames": 4, "source": "rendered benchmark frames"} and q["reduce_range"] is True
    graph = onnx.load(str(tmp_path / "out" / "detector.onnx")).graph
    ops = {n.op_type for n in graph.node}
    assert {"QuantizeLinear", "DequantizeLinear"} <= ops  # static int8 convolutions (QDQ)
    assert "DynamicQuantizeLinear" in ops or "DynamicQuantizeMatMul" in ops  # and dynamic int8 matrix products
    producer = {o: n.op_type for n in graph.node for o in n.output}
    assert any(n.op_type == "Conv" and producer.get(n.input[0]) == "DequantizeLinear" for n in graph.node)
    v = sidecar["verification"]["detector"]
    assert v["image_source"] == "held-out calibration frames" and v["images"] == 8 and v["batch_sizes"] == [1, 2]
    assert v["decisions_agree"] >= 0.9


def test_detection_agreement_figures():
    f = np.ones((1, 3, 256), np.float32)
    b = np.tile(np.array([0.0, 0.0, 0.5, 0.5], np.float32), (1, 3, 1))
    s = np.array([[0.9, 0.0, 0.5]], np.float32)
    g_b = b.copy()
    g_b[0, 0] = [0.0, 0.0, 0.5, 0.25]  # half the box: IoU 0.5
    g_s = np.array([[0.8, 0.4, 0.5]], np.float32)  # category 1 now detected: one decision of three differs
    g_f = f.copy()
    g_f[0, 2] *= -1  # opposite feature: cosine 1 for category 0, -1 for category 2
    a = detection_agreement((f, b, s), (g_f, g_b, g_s))
    assert a["decisions_agree"] == pytest.approx(2 / 3) and a["detected_both"] == 2
    assert a["mean_box_iou"] == pytest.approx(0.75) and a["mean_feature_cosine"] == pytest.approx(0.0)
    assert a["max_abs_score_diff"] == pytest.approx(0.4)
