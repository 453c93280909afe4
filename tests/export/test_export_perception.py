"""Perception ONNX: ResNet-18 (image → 512×7×7) and DETR per-category detections via a label map;
sidecar round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from gmn.export.onnx_export import export
from gmn.export.perception import DetrPerNode, build_label_map, load_detr
from gmn.export.sidecar import read_sidecar


@pytest.fixture(scope="module")
def exported(tmp_path_factory, checkpoints, tiny_detr):
    out = tmp_path_factory.mktemp("full")
    sidecar = export(str(checkpoints["stream"]), str(out), detector=str(tiny_detr), detector_size=(64, 64))
    return out, sidecar


def test_sidecar_round_trip(exported):
    out, sidecar = exported
    from gmn_edge.model import EdgeModel, read_sidecar as edge_read

    assert read_sidecar(out) == json.loads(json.dumps(sidecar)) == edge_read(out)
    assert sorted(p.name for p in out.iterdir()) == ["detector.onnx", "gmn_model.json", "policy.onnx", "resnet18.onnx"]
    for entry in sidecar["models"].values():
        assert entry["external_data"] == [] and (out / entry["file"]).stat().st_size == entry["bytes"]
    assert sidecar["vocabulary"]["categories"][8] == "Fridge" and sidecar["actions"][sidecar["done_action"]] == "Done"
    assert set(sidecar["verification"]) == {"policy", "resnet", "detector"}
    model = EdgeModel(out)  # the runtime's checks accept what the exporter wrote
    assert model.policy.num_nodes == 22


def test_resnet_onnx_shape_and_normalisation_inside(exported):
    import onnxruntime as ort

    out, sidecar = exported
    session = ort.InferenceSession(str(out / "resnet18.onnx"), providers=["CPUExecutionProvider"])
    image = np.random.default_rng(0).integers(0, 256, (2, 224, 224, 3), dtype=np.uint8)
    (fmap,) = session.run(None, {"image": image})
    assert fmap.shape == (2, 512, 7, 7) and fmap.dtype == np.float32
    from gmn.envs.synth.features import Perception

    with torch.no_grad():
        ref, _ = Perception(seed=0)(torch.from_numpy(image))  # the benchmark's own backbone (same weights)
    np.testing.assert_allclose(fmap, ref.numpy(), atol=2e-3 * float(np.abs(ref.numpy()).max()))
    assert sidecar["preprocessing"]["resnet"]["size"] == [224, 224]


def test_detector_highest_confidence_instance_per_category(exported, tiny_detr):
    import onnxruntime as ort

    out, sidecar = exported
    mapping = sidecar["models"]["detector"]["label_map"]["category_to_class"]
    assert mapping == {"Fridge": 0, "Sink": 1, "Television": 2}  # 'person' maps to no category
    session = ort.InferenceSession(str(out / "detector.onnx"), providers=["CPUExecutionProvider"])
    detr = load_detr(str(tiny_detr))
    categories = sidecar["vocabulary"]["categories"]
    rng = np.random.default_rng(3)
    detected = 0
    for _ in range(4):
        image = rng.integers(0, 256, (1, 64, 64, 3), dtype=np.uint8)
        feats, boxes, scores = session.run(None, {"image": image})
        assert feats.shape == (1, 22, 256) and boxes.shape == (1, 22, 4) and scores.shape == (1, 22)
        # Reference in plain numpy from DETR's raw outputs.
        x = (torch.from_numpy(image).permute(0, 3, 1, 2).float() - torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1) * 255) \
            / (torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1) * 255)
        with torch.no_grad():
            o = detr(pixel_values=x)
        p = torch.softmax(o.logits, -1)[0, :, :-1].numpy()  # (Q, C)
        q_score, q_cls = p.max(-1), p.argmax(-1)
        for n, c in enumerate(categories):
            cand = np.flatnonzero(q_cls == mapping[c]) if c in mapping else np.array([], int)
            if cand.size == 0 or q_score[cand].max() < 0.3:
                assert scores[0, n] == 0 and not feats[0, n].any() and not boxes[0, n].any()
                continue
            detected += 1
            best = cand[np.argmax(q_score[cand])]
            assert scores[0, n] == pytest.approx(q_score[best], abs=1e-4)
            np.testing.assert_allclose(feats[0, n], o.last_hidden_state[0, best].numpy(), atol=1e-4)
            cx, cy, w, h = o.pred_boxes[0, best].numpy()
            np.testing.assert_allclose(boxes[0, n], np.clip([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], 0, 1), atol=1e-4)
    assert detected > 0  # the test exercised the selection, not only the all-zero path


def test_label_maps():
    id2label = {0: "refrigerator", 1: "cell phone", 2: "dog"}
    cats = ["Fridge", "CellPhone", "Pan"]
    assert build_label_map(id2label, cats, "coco") == {"Fridge": 0, "CellPhone": 1}
    assert build_label_map(id2label, cats, "identity") == {"Fridge": 0, "CellPhone": 1, "Pan": 2}
    with pytest.raises(ValueError, match="identity"):
        build_label_map(id2label, cats + ["Pot"], "identity")
    with pytest.raises(ValueError, match="label_map"):
        build_label_map(id2label, cats, "nonsense")


def test_detector_threshold_and_width_checks(tiny_detr):
    detr = load_detr(str(tiny_detr))
    with pytest.raises(ValueError, match="score_threshold"):
        DetrPerNode(detr, ["Fridge"], {"Fridge": 0}, score_threshold=0.0)
    with pytest.raises(ValueError, match="detector="):
        load_detr("/nonexistent/detr")
