"""Perception matches training: a policy trained on the built-in benchmark is exported with the
benchmark's own detection features (ROI features of its ResNet-18), and a mismatch is refused at
export and at `gmn-edge` start unless explicitly allowed (docs/export.md, "Feature source")."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest
import torch

from gmn.envs.offline import OfflineScene
from gmn.envs.synth.generate import synth
from gmn.export.onnx_export import export
from gmn_edge.model import EdgeModel, ModelMismatch, make_session

ROI = {"det_features": "roi-resnet18", "resnet": "random-seed-0", "roi_seed": 0}


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """One tiny benchmark scene with images, features in fp32 (the export's arithmetic)."""
    out = tmp_path_factory.mktemp("fs_data")
    synth(str(out), scenes_per_type=1, seed=3, room_types=["bathroom"], room_size=(2.0, 2.0), precision="fp32",
          progress=False)
    return OfflineScene(out / "FloorPlan401")


def _with_source(src_ckpt, path, source):
    ck = torch.load(src_ckpt, weights_only=False)
    ck["gmn"]["feature_source"] = source
    torch.save(ck, path)
    return str(path)


@pytest.fixture(scope="module")
def roi_export(tmp_path_factory, checkpoints):
    root = tmp_path_factory.mktemp("fs_export")
    ckpt = _with_source(checkpoints["stream"], root / "roi.ckpt", ROI)
    return ckpt, root / "out", export(ckpt, str(root / "out"), verify=True)


def test_generated_data_and_its_scene_record_the_feature_source(scene):
    meta = json.loads((scene.path / "metadata.json").read_text())
    assert meta["feature_source"] == ROI == scene.feature_source


def test_benchmark_frame_through_the_exported_perception_gives_the_generators_features(scene, roi_export):
    _, out, sidecar = roi_export
    assert sidecar["features"] == {"trained": ROI, "exported": ROI, "override": False}
    session = make_session(out / "resnet18.onnx")
    import torch.nn.functional as F

    checked = 0
    with h5py.File(scene.path / "images.hdf5") as f:
        for state in scene.states:
            feats, boxes, scores = scene.detections(state)  # what the generator wrote: (N, 256), (N, 4), (N,)
            if (scores > 0).sum() < 2:
                continue
            frame = torch.from_numpy(np.asarray(f[state]))[None]  # (1, 300, 300, 3)
            # The 224² input the generator's ResNet saw (its resize, rounded to the uint8 the robot sends).
            x = F.interpolate(frame.permute(0, 3, 1, 2).float(), size=(224, 224), mode="bilinear",
                              align_corners=False, antialias=True)
            image = x.round().clamp(0, 255).to(torch.uint8).permute(0, 2, 3, 1).contiguous().numpy()
            fmap, got = session.run(None, {"image": image, "det_boxes": boxes[None], "det_scores": scores[None]})
            scale = float(np.abs(feats).max())
            detected = scores > 0
            # uint8 rounding of the resized frame is the only difference: within 2 % of the feature scale
            assert np.abs(got[0][detected] - feats[detected]).max() < 0.02 * scale
            assert np.all(got[0][~detected] == 0)
            np.testing.assert_allclose(fmap[0], scene.resnet(state), atol=0.02 * float(np.abs(fmap).max()))
            checked += 1
            if checked == 4:
                break
    assert checked == 4


def test_another_backbone_seed_gives_other_features(scene, tmp_path, checkpoints):
    """The check above can fail: seed 1's ROI head is far from the data's features."""
    from gmn.export.perception import ResNetRoiFeatures

    state = next(s for s in scene.states if (scene.detections(s)[2] > 0).sum() >= 2)
    feats, boxes, scores = scene.detections(state)
    with h5py.File(scene.path / "images.hdf5") as f:
        frame = torch.from_numpy(np.asarray(f[state]))[None].permute(0, 3, 1, 2).float()
    image = torch.nn.functional.interpolate(frame, size=(224, 224), mode="bilinear", antialias=True)
    image = image.round().clamp(0, 255).to(torch.uint8).permute(0, 2, 3, 1).contiguous()
    with torch.no_grad():
        _, other = ResNetRoiFeatures(seed=1)(image, torch.from_numpy(boxes)[None], torch.from_numpy(scores)[None])
    detected = scores > 0
    assert np.abs(other[0].numpy()[detected] - feats[detected]).max() > 0.2 * float(np.abs(feats).max())


def test_mismatch_refused_at_export_then_allowed_and_recorded(tmp_path, checkpoints):
    ckpt = _with_source(checkpoints["stream"], tmp_path / "seed3.ckpt",
                        {"det_features": "roi-resnet18", "resnet": "random-seed-3", "roi_seed": 3})
    with pytest.raises(ValueError, match=r"trained on features .*random-seed-3.*\(different: \['resnet', 'roi_seed'\]"):
        export(ckpt, str(tmp_path / "refused"), resnet_seed=0, verify=False)
    assert not (tmp_path / "refused").exists()  # nothing half-written
    with pytest.warns(UserWarning, match="allowed"):
        sidecar = export(ckpt, str(tmp_path / "allowed"), resnet_seed=0, verify=False, allow_feature_mismatch=True)
    assert sidecar["features"]["override"] is True
    logs = []
    EdgeModel(tmp_path / "allowed", require_detector=False, log=logs.append)  # starts, and says so
    assert any("differ from the policy's training features" in m for m in logs)


def test_gmn_edge_refuses_a_mismatch_without_override(roi_export, tmp_path):
    _, out, _ = roi_export
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    sidecar = json.loads((bad / "gmn_model.json").read_text())
    sidecar["features"]["trained"] = dict(ROI, resnet="imagenet")
    (bad / "gmn_model.json").write_text(json.dumps(sidecar))
    with pytest.raises(ModelMismatch, match=r"trained on features .*imagenet.*\(different: \['resnet'\]"):
        EdgeModel(bad, require_detector=False)


def test_detr_trained_policy_exports_detr_features(tmp_path, checkpoints, tiny_detr):
    ckpt = _with_source(checkpoints["stream"], tmp_path / "detr.ckpt",
                        {"det_features": "detr-decoder", "resnet": "random-seed-0", "roi_seed": None})
    sidecar = export(ckpt, str(tmp_path / "out"), detector=str(tiny_detr), detector_size=(64, 64), verify=False)
    assert sidecar["features"]["exported"] == {"det_features": "detr-decoder", "resnet": "random-seed-0", "roi_seed": None}
    assert [i["name"] for i in sidecar["models"]["resnet"]["inputs"]] == ["image"]
    assert not EdgeModel(tmp_path / "out").roi
