"""OfflineScene: reading docs/data_format.md's format, transitions, shortest paths, clear errors."""

from __future__ import annotations

import json
import pickle

import h5py
import numpy as np
import pytest

from tiny_scene import CELLS, HAND_STATE, ISOLATED, KITCHEN_VISIBILITY, all_states, key
from gmn.envs.offline import (
    OfflineScene,
    SceneFormatError,
    best_per_category,
    format_state_key,
    parse_state_key,
    shared_scene,
)
from gmn.data.scenes import floorplan_room_type, floorplan_split, list_scenes
from gmn.observation import ACTIONS


@pytest.fixture(scope="module")
def scene(thor_root):
    return OfflineScene(thor_root / "FloorPlan1", "ai2thor")


def test_state_keys_round_trip():
    assert parse_state_key("-1.50|1.00|180|30") == (-1.5, 1.0, 180, 30)
    assert format_state_key(-1.5, 1.0, 180, 30) == "-1.50|1.00|180|30"
    assert format_state_key(-0.0001, 0.25, 360, 0) == "0.00|0.25|0|0"
    for bad in ("1.0|2.0|90", "a|b|0|0", "1.0|2.0|90.5|0", None):
        with pytest.raises(ValueError, match="state key"):
            parse_state_key(bad)


def test_reader_round_trip(scene, thor_root):
    assert set(scene.states) == set(all_states())
    assert scene.room_type == "kitchen"
    assert scene.categories_present() == ("Fridge", "Microwave", "Sink")  # vocabulary order; Mug is not in it
    assert scene.valid_targets() == ("Fridge", "Sink")  # Microwave is never visible
    with h5py.File(thor_root / "FloorPlan1" / "resnet18_featuremap.hdf5", "r") as f:
        ref = f[HAND_STATE][()]
    v = scene.resnet(HAND_STATE)
    assert v.shape == (512, 7, 7) and v.dtype == np.float32
    np.testing.assert_array_equal(v, ref[0])
    assert scene.visible_objects("0.50|0.75|0|30") == ("Fridge|0.50|0.90|1.00",)
    assert scene.is_visible("0.50|0.00|225|0", "Sink") and not scene.is_visible("0.50|0.00|90|0", "Sink")
    assert scene.image(HAND_STATE).shape == (8, 8, 3)


def test_detections_best_instance_per_category(scene):
    feats, boxes, scores = scene.detections(HAND_STATE)
    assert feats.shape == (22, 256) and boxes.shape == (22, 4) and scores.shape == (22,)
    fridge, sink = 8, 18
    assert scores[fridge] == pytest.approx(0.9) and np.all(feats[fridge] == 2.0)  # the 0.9 instance, not 0.4
    np.testing.assert_allclose(boxes[fridge], np.array([30, 60, 150, 300]) / 300, rtol=1e-6)  # pixels -> [0, 1]
    assert scores[sink] == pytest.approx(0.7)
    others = np.setdiff1d(np.arange(22), [fridge, sink])
    assert not feats[others].any() and not boxes[others].any() and not scores[others].any()
    for s in all_states()[:20]:  # random rows stay in range
        _, b, sc = scene.detections(s)
        assert b.min() >= 0 and b.max() <= 1 and sc.min() >= 0 and sc.max() <= 1


def test_best_per_category_normalised_boxes_and_padding():
    rows = np.zeros((2, 264), np.float32)
    rows[0, 256], rows[0, 257], rows[0, 260:264] = 0.5, 3, (0.1, 0.2, 0.3, 0.4)
    f, b, s = best_per_category(rows, 4)
    np.testing.assert_allclose(b[2], (0.1, 0.2, 0.3, 0.4))
    assert s.tolist() == [0, 0, 0.5, 0]
    with pytest.raises(ValueError, match="label"):
        rows[1, 257] = 5
        best_per_category(rows, 4)
    with pytest.raises(ValueError, match="264"):
        best_per_category(np.zeros((2, 260), np.float32), 4)


def test_failed_actions_leave_state(scene):
    assert scene.transition("0.00|0.00|0|0", "LookUp") == "0.00|0.00|0|0"  # LookUp at horizon 0
    assert scene.transition("0.00|0.00|0|30", "LookDown") == "0.00|0.00|0|30"  # LookDown at 30
    assert scene.transition("0.25|0.25|0|0", "MoveAhead") == "0.25|0.25|0|0"  # into the wall at (0.25, 0.50)
    assert scene.transition("0.00|0.00|180|0", "MoveAhead") == "0.00|0.00|180|0"  # off the grid
    assert scene.transition("0.00|0.00|0|0", "Done") == "0.00|0.00|0|0"


def test_transitions_follow_heading(scene):
    assert scene.transition("0.00|0.00|0|0", "MoveAhead") == "0.00|0.25|0|0"  # 0 faces +z
    assert scene.transition("0.00|0.00|90|0", "MoveAhead") == "0.25|0.00|90|0"  # 90 faces +x
    assert scene.transition("0.00|0.00|45|30", "MoveAhead") == "0.25|0.25|45|30"  # diagonal: both
    assert scene.transition("0.00|0.00|0|0", "RotateRight") == "0.00|0.00|45|0"
    assert scene.transition("0.00|0.00|0|0", "RotateLeft") == "0.00|0.00|315|0"
    assert scene.transition("0.00|0.00|0|0", "LookDown") == "0.00|0.00|0|30"
    assert set(scene.neighbours("0.00|0.00|0|0")) == {"MoveAhead", "RotateLeft", "RotateRight", "LookDown"}


def _brute_force_length(scene: OfflineScene, start: str, category: str, max_depth: int = 14) -> int | None:
    """Iterative deepening over action sequences with env transitions: independent of the BFS."""

    def dfs(state: str, depth: int) -> bool:
        if scene.is_visible(state, category):
            return True
        if depth == 0:
            return False
        return any(dfs(scene.transition(state, a), depth - 1) for a in ACTIONS[:5] if scene.transition(state, a) != state)

    for depth in range(max_depth + 1):
        if dfs(start, depth):
            return depth + 1  # nodes = actions + 1
    return None


def test_shortest_path_matches_brute_force(scene):
    rng = np.random.default_rng(0)
    starts = [all_states()[i] for i in rng.choice(len(all_states()), 10, replace=False)]
    starts += ["0.50|0.75|0|0", "0.00|0.00|0|0", key(*ISOLATED, 0, 0)]
    for s in starts:
        for cat in ("Fridge", "Sink"):
            expected = _brute_force_length(scene, s, cat, max_depth=8)
            got = scene.shortest_path_length(s, cat)
            if expected is None:  # not found within depth 8: BFS must agree it is farther or unreachable
                assert got is None or got > 9, (s, cat, got)
            else:
                assert got == expected, (s, cat, got, expected)
    assert scene.shortest_path_length("0.50|0.75|0|0", "Fridge") == 1  # visible: Done at once, L = 1 node
    assert scene.shortest_path_length("0.50|0.50|0|0", "Fridge") == 2
    assert scene.shortest_path_length(key(*ISOLATED, 0, 0), "Fridge") is None
    assert scene.shortest_path_length("0.00|0.00|0|0", "Microwave") is None


def test_pickle_drops_handles(scene):
    scene.resnet(HAND_STATE)  # opens the file
    clone = pickle.loads(pickle.dumps(scene))
    assert clone._h5 == {}
    np.testing.assert_array_equal(clone.resnet(HAND_STATE), scene.resnet(HAND_STATE))


def test_missing_file_is_named(scene_copy):
    d = scene_copy()
    (d / "resnet18_featuremap.hdf5").unlink()
    with pytest.raises(SceneFormatError, match=r"FloorPlan1.*resnet18_featuremap\.hdf5.*missing"):
        OfflineScene(d)
    with pytest.raises(ValueError, match="does not exist"):
        OfflineScene(d.parent / "nowhere")


def test_malformed_state_key_is_named(scene_copy):
    d = scene_copy()
    g = json.loads((d / "graph.json").read_text())
    g["nodes"][3]["id"] = "0.00|0.00|north|0"
    (d / "graph.json").write_text(json.dumps(g))
    with pytest.raises(SceneFormatError, match=r"graph\.json.*malformed"):
        OfflineScene(d).states
    d = scene_copy("FloorPlan2")
    (d / "visible_object_map_1.5.json").write_text(json.dumps({"Fridge|1|1|1": ["1.0|2.0"]}))
    with pytest.raises(SceneFormatError, match=r"visible_object_map_1\.5\.json"):
        OfflineScene(d).states


def test_wrong_feature_shape_and_bad_label_are_named(scene_copy):
    d = scene_copy()
    with h5py.File(d / "resnet18_featuremap.hdf5", "a") as f:
        del f[HAND_STATE]
        f.create_dataset(HAND_STATE, data=np.zeros((1, 256, 7, 7), np.float32))
    with h5py.File(d / "detr_features_22cls.hdf5", "a") as f:
        rows = f[HAND_STATE][()]
        rows[0, 257] = 23  # vocabulary has 22 categories
        del f[HAND_STATE]
        f.create_dataset(HAND_STATE, data=rows)
    s = OfflineScene(d)
    with pytest.raises(SceneFormatError, match=r"FloorPlan1.*resnet18_featuremap\.hdf5.*\(1, 512, 7, 7\)"):
        s.resnet(HAND_STATE)
    with pytest.raises(SceneFormatError, match=r"detr_features_22cls\.hdf5.*label"):
        s.detections(HAND_STATE)
    with pytest.raises(SceneFormatError, match="no entry for state"):
        s.resnet("9.00|9.00|0|0")
    with pytest.raises(SceneFormatError):
        s.validate()


def test_not_json_is_named(scene_copy):
    d = scene_copy()
    (d / "graph.json").write_text("{not json")
    with pytest.raises(SceneFormatError, match=r"graph\.json.*not valid JSON"):
        OfflineScene(d).states


def test_split_rule_and_room_types(thor_root, synth_root):
    assert [floorplan_split(f"FloorPlan{n}") for n in (1, 20, 21, 22, 29, 30)] == ["train", "train", "val", "test", "val", "test"]
    assert floorplan_split("FloorPlan221") == "val" and floorplan_split("FloorPlan430_physics") == "test"
    assert [floorplan_room_type(f"FloorPlan{n}") for n in (5, 205, 305, 405, 105)] == ["kitchen", "living_room", "bedroom", "bathroom", None]
    assert list_scenes(thor_root, "train") == ["FloorPlan1", "FloorPlan201"]
    assert list_scenes(thor_root, "val") == ["FloorPlan21"] and list_scenes(thor_root, "test") == ["FloorPlan22"]
    assert list_scenes(synth_root, "test") == ["scene_a", "scene_b"]
    assert OfflineScene(synth_root / "scene_b").room_type == "living_room"
    with pytest.raises(ValueError, match="split"):
        list_scenes(thor_root, "training")


def test_grid_cells_all_states_present(scene):
    cells = {(round(parse_state_key(s)[0], 2), round(parse_state_key(s)[1], 2)) for s in scene.states}
    assert cells == set(CELLS)
    assert len(scene.start_states) == len(CELLS) * 8
    assert set(KITCHEN_VISIBILITY) == {o.id for o in scene.objects}


def test_undirected_graph_and_edges_key(scene_copy):
    """Real offline data may hold an undirected node-link graph (the field calls .to_directed())
    and newer networkx writes "edges" instead of "links": both read the same transitions."""
    d = scene_copy()
    ref = OfflineScene(d).transition_table.copy()
    g = json.loads((d / "graph.json").read_text())
    g["directed"] = False
    g["edges"] = g.pop("links")
    (d / "graph.json").write_text(json.dumps(g))
    np.testing.assert_array_equal(OfflineScene(d).transition_table, ref)


def _child_read(scene, state, queue):
    queue.put((scene._h5_pid is None or scene._h5_pid != __import__("os").getpid(), float(scene.resnet(state).sum())))


def test_handles_opened_before_fork_are_not_reused(scene):
    import multiprocessing as mp

    expected = float(scene.resnet(HAND_STATE).sum())  # the parent opens the file
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    p = ctx.Process(target=_child_read, args=(scene, HAND_STATE, queue))
    p.start()
    stale, total = queue.get(timeout=30)
    p.join(timeout=30)
    assert stale and total == pytest.approx(expected)
    assert scene._h5_pid == __import__("os").getpid()  # the parent's handle is untouched


def test_shared_scene_is_one_parse_per_process_and_notices_a_rewrite(scene_copy):
    from gmn.data.vocabulary import load_vocabulary

    vocab = load_vocabulary("ai2thor")
    path = scene_copy()
    a, b = shared_scene(path, vocab), shared_scene(path / ".." / path.name, vocab)
    assert a is b  # the same folder, however spelt: one object, parsed once
    d = a.distances("Fridge")
    assert shared_scene(path, vocab).distances("Fridge") is d  # the BFS is shared too
    graph = path / "graph.json"
    graph.write_text(graph.read_text() + " ")  # a regenerated scene: size and mtime change
    c = shared_scene(path, vocab)
    assert c is not a and np.array_equal(c.distances("Fridge"), d)


def test_shared_scene_files_close_when_no_env_holds_them(scene_copy):
    from gmn.data.vocabulary import load_vocabulary

    scene = shared_scene(scene_copy(), load_vocabulary("ai2thor"))
    state = scene.states[0]
    scene.acquire()
    scene.acquire()  # two envs of this process have it among their open scenes
    scene.resnet(state)
    scene.release()  # one evicts it: the other is still reading
    assert scene._h5
    scene.release(held=False)  # an env that never held it closes: nothing changes
    assert scene._h5
    scene.release()
    assert not scene._h5  # the last holder let go: files closed (they reopen on the next read)
    assert scene.resnet(state).shape == (512, 7, 7)
