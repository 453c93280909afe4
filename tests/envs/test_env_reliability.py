"""Bad scene data is named before it can do harm: NaN or inf in the
features names the scene, the state and the file; a missing HDF5 entry stops `gmn fit` before training."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from gmn.envs.check import check_scenes
from gmn.envs.offline import RESNET_FILE, OfflineScene, SceneFormatError, detection_file
from tiny_scene import write_split_root

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _poke(path: Path, state: str, value: float) -> None:
    with h5py.File(path, "r+") as f:
        data = f[state][()]
        data.reshape(-1)[3] = value
        del f[state]
        f.create_dataset(state, data=data)


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_non_finite_features_name_the_scene_state_and_file(scene_copy, value):
    d = scene_copy()
    scene = OfflineScene(d)
    state = scene.states[5]
    _poke(d / RESNET_FILE, state, value)
    with pytest.raises(SceneFormatError, match=rf"scene 'FloorPlan1', {RESNET_FILE}: state '{state}': 1 non-finite"):
        OfflineScene(d).resnet(state)
    with pytest.raises(SceneFormatError, match=rf"state '{state}'"):
        OfflineScene(d).preload()  # what the env does on first use
    with pytest.raises(SceneFormatError, match=rf"state '{state}'"):
        OfflineScene(d).validate()


def test_non_finite_detections_are_named_too(scene_copy):
    d = scene_copy()
    scene = OfflineScene(d)
    det = detection_file(len(scene.vocabulary))
    with h5py.File(d / det, "r") as f:
        state = next(s for s in scene.states if f[s].shape[0] > 1)
    _poke(d / det, state, np.nan)
    with pytest.raises(SceneFormatError, match=rf"{det}: state '{state}'"):
        OfflineScene(d).detections(state)


def test_quick_validate_finds_a_missing_entry_without_reading_the_data(scene_copy):
    d = scene_copy()
    scene = OfflineScene(d)
    scene.validate(quick=True)  # a whole scene passes
    state = scene.states[7]
    with h5py.File(d / RESNET_FILE, "r+") as f:
        del f[state]
    with pytest.raises(SceneFormatError, match=rf"{RESNET_FILE}: no entry for 1 of the {scene.num_states} states.*{state}"):
        OfflineScene(d).validate(quick=True)


def test_gmn_fit_checks_every_scene_before_training(tmp_path):
    from gmn.train.cli import lightning_main

    root = write_split_root(tmp_path / "data")
    assert check_scenes(root, ("train", "test")) == 2
    scene = OfflineScene(root / "scene_a")
    state = scene.states[-1]
    with h5py.File(root / "scene_a" / RESNET_FILE, "r+") as f:
        del f[state]
    run = tmp_path / "run"
    with pytest.raises(SceneFormatError, match=rf"scene 'scene_a', {RESNET_FILE}: no entry for 1 .*{state}"):
        lightning_main(["fit", "--config", str(CONFIGS / "debug.yaml"), "--model.env.data_dir", str(root),
                        "--trainer.default_root_dir", str(run), "--trainer.logger", "false",
                        "--trainer.enable_progress_bar", "false"])
    assert not (run / "checkpoints").exists()  # refused before any training
