"""Fixed evaluation episodes: seeded determinism, validity, and playing them in the env."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest

import gmn  # noqa: F401
from gmn.cli import main as gmn_main
from gmn.envs.episodes import load_episodes, make_episodes
from gmn.envs.offline import OfflineScene


def test_seeded_file_is_identical(thor_root, tmp_path):
    a = make_episodes(str(thor_root), split="train", episodes_per_room_type=12, seed=3, out=str(tmp_path / "a.json"))
    b = make_episodes(str(thor_root), split="train", episodes_per_room_type=12, seed=3, out=str(tmp_path / "b.json"))
    c = make_episodes(str(thor_root), split="train", episodes_per_room_type=12, seed=4, out=str(tmp_path / "c.json"))
    assert open(a).read() == open(b).read()
    assert open(a).read() != open(c).read()


def test_episodes_are_valid(thor_root, tmp_path):
    path = make_episodes(str(thor_root), split="train", episodes_per_room_type=10, seed=0, out=str(tmp_path / "e.json"))
    eps = load_episodes(path)
    assert len(eps) == 20  # kitchen + living room
    assert [e["room_type"] for e in eps].count("living_room") == 10
    assert len({e["id"] for e in eps}) == 20
    for e in eps:
        scene = OfflineScene(thor_root / e["scene"])
        assert e["start"].endswith("|0")
        assert e["shortest_path_length"] == scene.shortest_path_length(e["start"], e["target"]) >= 2
        assert e["target"] in scene.vocabulary.room_types[e["room_type"]]


def test_env_plays_the_list(thor_root, tmp_path):
    path = make_episodes(str(thor_root), split="test", episodes_per_room_type=3, seed=0, out=str(tmp_path / "t.json"))
    eps = load_episodes(path)
    env = gym.make("gmn/ObjectNav-v0", data_dir=str(thor_root), split="test", episodes=path, disable_env_checker=True)
    for e in eps:
        _, info = env.reset()
        assert (info["episode_id"], info["state"], info["target_name"]) == (e["id"], e["start"], e["target"])
        assert info["shortest_path_length"] == e["shortest_path_length"]


def test_default_path_and_cli(thor_root, tmp_path, capsys):
    root = tmp_path / "root"
    root.symlink_to(thor_root, target_is_directory=True)
    gmn_main(["data", "episodes", "--data_dir", str(root), "--split", "val", "--episodes_per_room_type", "2"])
    eps = load_episodes(str(root / "episodes_val.json"))
    assert len(eps) == 2 and all(e["scene"] == "FloorPlan21" for e in eps)
    (root / "episodes_val.json").unlink()


def test_bad_files(tmp_path, thor_root):
    with pytest.raises(ValueError, match="does not exist"):
        load_episodes(str(tmp_path / "none.json"))
    (tmp_path / "x.json").write_text(json.dumps({"format": "gmn-episodes", "version": 1, "episodes": [{"scene": "a"}]}))
    with pytest.raises(ValueError, match="episode 0"):
        load_episodes(str(tmp_path / "x.json"))
    with pytest.raises(ValueError, match="episodes_per_room_type"):
        make_episodes(str(thor_root), episodes_per_room_type=0)
