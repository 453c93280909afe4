"""Where a scene's features come from (docs/data_format.md, "Feature source"): read from
metadata.json, derived for older benchmark scenes, and one source per training data root."""

from __future__ import annotations

import json

import pytest

from gmn.envs.check import data_feature_source
from gmn.envs.offline import OfflineScene, SceneFormatError

from tiny_scene import KITCHEN_VISIBILITY, LIVING_VISIBILITY, write_scene

ROI0 = {"det_features": "roi-resnet18", "resnet": "random-seed-0", "roi_seed": 0}


def test_recorded_derived_and_default(tmp_path):
    a = write_scene(tmp_path, "a", KITCHEN_VISIBILITY, metadata={"feature_source": ROI0})
    b = write_scene(tmp_path, "b", KITCHEN_VISIBILITY, metadata={"generator": "gmn-synth 0.1.0",
                                                                 "resnet_weights": "random-seed-4"})
    c = write_scene(tmp_path, "c", KITCHEN_VISIBILITY)  # the field's data: no such fields
    assert OfflineScene(a).feature_source == ROI0
    assert OfflineScene(b).feature_source == {"det_features": "roi-resnet18", "resnet": "random-seed-4", "roi_seed": 4}
    assert OfflineScene(c).feature_source == {"det_features": "detr-decoder", "resnet": "imagenet", "roi_seed": None}


def test_malformed_source_names_the_scene_and_file(tmp_path):
    d = write_scene(tmp_path, "bad", KITCHEN_VISIBILITY, metadata={"feature_source": {"det_features": "clip"}})
    with pytest.raises(SceneFormatError, match=r"bad.*metadata.json.*feature_source"):
        OfflineScene(d).feature_source


def test_one_source_per_data_root(tmp_path):
    write_scene(tmp_path, "scene_a", KITCHEN_VISIBILITY, metadata={"room_type": "kitchen", "feature_source": ROI0})
    write_scene(tmp_path, "scene_b", LIVING_VISIBILITY, metadata={"room_type": "living_room"})
    (tmp_path / "splits.json").write_text(json.dumps({"train": ["scene_a"], "val": ["scene_b"], "test": []}))
    assert data_feature_source(tmp_path, ("train",)) == ROI0
    with pytest.raises(ValueError, match=r"different feature sources .*scene_a.*scene_b|different feature sources .*scene_b.*scene_a"):
        data_feature_source(tmp_path, ("train", "val"))
