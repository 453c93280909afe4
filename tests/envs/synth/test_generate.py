"""The generator writes docs/data_format.md's format exactly, reproducibly, resumably (one tiny scene)."""

from __future__ import annotations

import hashlib
import json
import math

import h5py
import numpy as np
import pytest
from networkx.readwrite import json_graph

from gmn.data.vocabulary import load_vocabulary
from gmn.envs.synth.generate import make_splits, synth
from gmn.envs.synth.grid import parse_state_key

ROOM = (2.0, 2.0)  # the smallest bathroom: ~350 states, ~20 s on 2 shared cores
FILES = {"grid.json", "graph.json", "visible_object_map_1.5.json", "resnet18_featuremap.hdf5",
         "detr_features_22cls.hdf5", "images.hdf5", "metadata.json"}


def _gen(out):
    return synth(str(out), scenes_per_type=1, seed=3, room_types=["bathroom"], room_size=ROOM, progress=False)


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth_gen")
    stats = _gen(out)
    assert [s["scene"] for s in stats] == ["FloorPlan401"]
    return out


def _hashes(scene_dir):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(scene_dir.iterdir())}


def test_file_set_and_splits(root):
    scene = root / "FloorPlan401"
    assert {p.name for p in scene.iterdir()} == FILES
    assert json.loads((root / "splits.json").read_text()) == {"train": ["FloorPlan401"], "val": ["FloorPlan401"],
                                                               "test": ["FloorPlan401"]}
    meta = json.loads((scene / "metadata.json").read_text())
    assert meta["scene"] == "FloorPlan401" and meta["room_type"] == "bathroom"
    assert meta["resnet_weights"] in ("imagenet", "random-seed-0")
    bathroom = set(load_vocabulary("ai2thor").room_types["bathroom"])
    assert {o["objectType"] for o in meta["objects"]} <= bathroom and "Sink" in {o["objectType"] for o in meta["objects"]}


def test_graph_grid_and_keys(root):
    scene = root / "FloorPlan401"
    graph = json_graph.node_link_graph(json.loads((scene / "graph.json").read_text()), edges="links")
    grid = json.loads((scene / "graph.json").read_text())
    assert "links" in grid and grid["directed"] is True
    points = {(p["x"], p["z"]) for p in json.loads((scene / "grid.json").read_text())}
    assert all(p["y"] == 0.9 for p in json.loads((scene / "grid.json").read_text()))
    assert graph.number_of_nodes() == len(points) * 16
    for node in graph.nodes:
        x, z, r, h = parse_state_key(node)
        assert node == f"{x:0.2f}|{z:0.2f}|{r:d}|{h:d}" and (x, z) in points and r % 45 == 0 and h in (0, 30)
    for a, b, data in graph.edges(data=True):
        (xa, za, ra, ha), (xb, zb, rb, hb) = parse_state_key(a), parse_state_key(b)
        act = data["action"]
        if act == "MoveAhead":
            dx, dz = round(math.sin(math.radians(ra))), round(math.cos(math.radians(ra)))
            assert (round(xb - xa, 2), round(zb - za, 2)) == (0.25 * dx, 0.25 * dz) and (ra, ha) == (rb, hb)
        elif act == "LookUp":
            assert (ha, hb) == (30, 0)
        elif act == "LookDown":
            assert (ha, hb) == (0, 30)
        else:
            assert act in ("RotateLeft", "RotateRight") and (rb - ra) % 360 == (315 if act == "RotateLeft" else 45)


def test_features_detections_images(root):
    scene = root / "FloorPlan401"
    graph = json.loads((scene / "graph.json").read_text())
    nodes = [n["id"] for n in graph["nodes"]]
    n_cls = len(load_vocabulary("ai2thor"))
    with h5py.File(scene / "resnet18_featuremap.hdf5") as f:
        assert set(f.keys()) == set(nodes)
        v = f[nodes[0]][:]
        assert v.shape == (1, 512, 7, 7) and v.dtype == np.float32 and np.isfinite(v).all()
    total = 0
    with h5py.File(scene / "detr_features_22cls.hdf5") as f:
        assert set(f.keys()) == set(nodes)
        for k in nodes:
            d = f[k][:]
            assert d.dtype == np.float32 and d.ndim == 2 and d.shape[1] == 264
            total += len(d)
            if len(d):
                assert np.all((d[:, 257] >= 1) & (d[:, 257] <= n_cls) & (d[:, 257] == np.round(d[:, 257])))
                assert np.all((d[:, 260:] >= 0) & (d[:, 260:] <= 1))
                assert np.all(d[:, 262] > d[:, 260]) and np.all(d[:, 263] > d[:, 261])
                assert np.all((d[:, 256] > 0) & (d[:, 256] < 1))
                assert np.all(d[:, 258:260] == 0) and np.all(np.abs(d[:, :256]).sum(1) > 0)
    assert total > 0
    with h5py.File(scene / "images.hdf5") as f:
        img = f[nodes[0]][:]
        assert img.shape == (300, 300, 3) and img.dtype == np.uint8 and img.std() > 5


def test_visible_objects_are_near_and_every_object_findable(root):
    scene = root / "FloorPlan401"
    meta = json.loads((scene / "metadata.json").read_text())
    vis = json.loads((scene / "visible_object_map_1.5.json").read_text())
    assert set(vis) == {o["objectId"] for o in meta["objects"]}
    for o in meta["objects"]:
        assert vis[o["objectId"]], f"{o['objectId']} visible from no state"
        lo = np.array([o["position"][a] - o["bbox_size"][a] / 2 for a in "xyz"])
        hi = np.array([o["position"][a] + o["bbox_size"][a] / 2 for a in "xyz"])
        for key in vis[o["objectId"]]:
            x, z, _, _ = parse_state_key(key)
            eye = np.array([x, 1.5, z])
            nearest = np.clip(eye, lo, hi)
            assert np.linalg.norm(eye - nearest) <= 1.5 + 1e-3


def test_same_seed_same_bytes_resume_and_regenerate_unfinished(root, tmp_path):
    # A crash before metadata.json was written leaves an unfinished folder and a stale tmp dir in a
    # folder the generator had claimed (its marker is written before the first scene).
    from gmn.envs.synth.generate import MARKER

    (tmp_path / MARKER).write_text("{}")
    half = tmp_path / "FloorPlan401"
    half.mkdir()
    (half / "graph.json").write_text("{broken")
    (tmp_path / ".FloorPlan401.tmp").mkdir()
    assert [s["scene"] for s in _gen(tmp_path)] == ["FloorPlan401"]
    assert not (tmp_path / ".FloorPlan401.tmp").exists()
    assert _hashes(half) == _hashes(root / "FloorPlan401")  # same seed -> same bytes
    before = (root / "FloorPlan401" / "metadata.json").stat().st_mtime_ns
    assert _gen(root) == []  # finished scene skipped
    assert (root / "FloorPlan401" / "metadata.json").stat().st_mtime_ns == before


@pytest.mark.parametrize("k", range(1, 31))
def test_splits(k):
    s = make_splits(k)
    if k == 30:
        assert s == {"train": list(range(1, 21)), "val": [21, 23, 25, 27, 29], "test": [22, 24, 26, 28, 30]}
    if k >= 3:
        assert all(s[n] for n in s) and sorted(s["train"] + s["val"] + s["test"]) == list(range(1, k + 1))
    else:
        assert set(s["train"] + s["val"] + s["test"]) == set(range(1, k + 1))


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="room_types"):
        synth(str(tmp_path), room_types=["garage"], progress=False)
    with pytest.raises(ValueError, match="scenes_per_type"):
        synth(str(tmp_path), scenes_per_type=0, progress=False)


def test_resnet_runtime_is_recorded_and_both_runtimes_give_the_same_features(root):
    """The trunk runs in onnxruntime for fp32 on the CPU (faster there) and in torch otherwise; the
    features agree with torch's to float tolerance, so either generates the same benchmark."""
    import torch

    from gmn.envs.synth.features import Perception, resolve_precision, resolve_runtime

    scene = root / "FloorPlan401"
    meta = json.loads((scene / "metadata.json").read_text())
    cpu = torch.device("cpu")
    assert meta["resnet_runtime"] == resolve_runtime("auto", cpu, resolve_precision("auto", cpu))
    with h5py.File(scene / "images.hdf5") as f:
        keys = sorted(f.keys())[:4]
        images = torch.from_numpy(np.stack([f[k][:] for k in keys]))  # (4, 300, 300, 3)
    with torch.inference_mode():
        ref, ref4 = Perception(seed=0)(images)
        ort5, ort4 = Perception(seed=0).use_onnxruntime(1)(images)
    for got, want in ((ort5, ref), (ort4, ref4)):
        assert got.shape == want.shape and float((got - want).abs().max() / want.abs().max()) < 1e-4
    if meta["resnet_precision"] == "fp32":  # the stored maps are the fp32 features of these frames
        with h5py.File(scene / "resnet18_featuremap.hdf5") as f:
            stored = torch.from_numpy(np.concatenate([f[k][:] for k in keys]))
        assert float((stored - ref).abs().max() / ref.abs().max()) < 1e-4


def test_bad_runtime(tmp_path):
    import torch

    from gmn.envs.synth.features import resolve_runtime

    with pytest.raises(ValueError, match="runtime must be"):
        synth(str(tmp_path), runtime="tensorrt", progress=False)
    with pytest.raises(ValueError, match="fp32 on the CPU only"):
        resolve_runtime("onnxruntime", torch.device("cpu"), torch.bfloat16)
    assert resolve_runtime("auto", torch.device("cpu"), torch.bfloat16) == "torch"
    assert resolve_runtime("auto", torch.device("cpu"), None) == "onnxruntime"


def test_workers_write_the_bytes_one_process_writes(root, tmp_path):
    """Scenes generated side by side in spawned workers are the bytes each gets alone at the same
    ResNet thread count (the fixture's run), and come back in scene order."""
    import torch

    from gmn.envs.synth.generate import resolve_workers

    threads = torch.get_num_threads()
    _, per_worker = resolve_workers(None, torch.device("cpu"), threads)  # what the fixture ran at
    stats = synth(str(tmp_path), scenes_per_type=2, seed=3, room_types=["bathroom"], room_size=ROOM, progress=False,
                  workers=max(2, threads // per_worker))
    assert [s["scene"] for s in stats] == ["FloorPlan401", "FloorPlan402"]
    assert _hashes(tmp_path / "FloorPlan401") == _hashes(root / "FloorPlan401")
    assert (tmp_path / "FloorPlan402" / "metadata.json").is_file() and (tmp_path / "splits.json").is_file()
    torch.set_num_threads(per_worker)  # the in-process path at the same thread count writes the same bytes
    try:
        alone = tmp_path / "alone"
        assert [s["scene"] for s in synth(str(alone), scenes_per_type=1, seed=3, room_types=["bathroom"],
                                          room_size=ROOM, progress=False, workers=1)] == ["FloorPlan401"]
    finally:
        torch.set_num_threads(threads)
    assert _hashes(alone / "FloorPlan401") == _hashes(root / "FloorPlan401")


def test_resolve_workers_and_bad_workers(tmp_path):
    import torch

    from gmn.envs.synth.generate import MAX_AUTO_WORKERS, resolve_workers

    cpu, cuda = torch.device("cpu"), torch.device("cuda")
    assert resolve_workers(None, cpu, 2) == (2, 1)  # the 2-core default: two 1-thread workers
    assert resolve_workers(None, cpu, 1) == (1, 1)
    assert resolve_workers(None, cpu, 32) == (MAX_AUTO_WORKERS, 32 // MAX_AUTO_WORKERS)
    assert resolve_workers(None, cuda, 8) == (1, 8)  # one process feeds the GPU
    assert resolve_workers(3, cpu, 2) == (3, 1)
    for bad in (0, -1, True, 1.5, "2"):
        with pytest.raises(ValueError, match="workers must be"):
            synth(str(tmp_path), workers=bad, progress=False)
    assert not any(tmp_path.iterdir())  # refused before anything was written
