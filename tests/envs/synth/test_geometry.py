"""Renderer visibility (distance, occlusion) and the state graph's blocked moves, on hand-built scenes."""

from __future__ import annotations

import numpy as np

from gmn.envs.synth.detector import detect, visible_objects
from gmn.envs.synth.geometry import box
from gmn.envs.synth.grid import reachable_points, state_graph, state_key
from gmn.envs.synth.layout import Scene, _structure
from gmn.envs.synth.pieces import build_furniture, build_object
from gmn.envs.synth.render import Renderer

BOUNDS = (-2.0, -2.0, 2.0, 2.0)


def _scene(objects, furniture=(), extra_structure=()):
    rng = np.random.default_rng(0)
    return Scene("t", "kitchen", 0, BOUNDS, None, _structure(BOUNDS, None, "kitchen", rng) + list(extra_structure),
                 list(furniture), list(objects))


def _visible(scene, x, z, rot, hor=30):
    return visible_objects(Renderer(scene.render_parts(), len(scene.objects)).render(x, z, rot, hor))


def test_object_beyond_1p5m_is_not_visible_but_detected():
    rng = np.random.default_rng(0)
    pot = build_object("Pot", 0.0, 0.0, 1.0, 0.0, rng, "floor")
    scene = _scene([pot])
    # Camera at 1.5 m height looking down 30 deg, facing +z: pot on the floor ahead.
    assert _visible(scene, 0.0, 0.5, 0) == [0]  # ~0.6 m horizontally: visible
    frame = Renderer(scene.render_parts(), 1).render(0.0, -1.5, 0, 0)  # 2.5 m away
    assert visible_objects(frame) == []
    assert [d.object_index for d in detect(frame, np.random.default_rng(1), min_score=0.0)] == [0]
    assert _visible(scene, 0.0, 0.5, 180) == []  # behind the camera: not in view


def test_occluded_object_is_not_visible():
    rng = np.random.default_rng(0)
    kettle = build_object("Kettle", 0.0, 0.0, 1.0, 0.0, rng, "floor")
    screen = box((0.0, 0.75, 0.6), (1.0, 1.5, 0.05), (0.5, 0.5, 0.5))  # a wall panel in between
    assert _visible(_scene([kettle]), 0.0, 0.25, 0) == [0]
    assert _visible(_scene([kettle], extra_structure=[screen]), 0.0, 0.25, 0) == []
    # Hidden behind a piece of furniture (the back panel of a bookshelf) too.
    shelf = build_furniture("shelf", 0.0, 0.6, 1.0, 0.35, 0.0, rng)
    assert _visible(_scene([kettle], furniture=[shelf]), 0.0, 0.25, 0) == []


def test_move_ahead_into_furniture_or_wall_is_not_an_edge():
    rng = np.random.default_rng(0)
    table = build_furniture("table", 0.0, 0.0, 1.0, 1.0, 0.0, rng)  # footprint [-0.5, 0.5]^2
    scene = _scene([], furniture=[table])
    cells = reachable_points(scene)
    pts = {(i * 0.25, j * 0.25) for i, j in cells}
    assert (0.0, 0.0) not in pts and (0.0, -0.75) in pts and (0.0, 0.75) in pts
    assert max(x for x, _ in pts) == 1.75  # 0.2 m agent radius inside the 2.0 wall
    g = state_graph(cells)
    moves = {(a, b) for a, b, d in g.edges(data=True) if d["action"] == "MoveAhead"}
    assert not any(a == state_key(0.0, -0.75, 0, 0) for a, _ in moves)  # facing the table
    assert not any(a == state_key(1.75, 0.0, 90, 0) for a, _ in moves)  # facing the wall
    assert (state_key(0.0, -0.75, 180, 0), state_key(0.0, -1.0, 180, 0)) in moves
    assert (state_key(-1.0, -1.0, 45, 0), state_key(-0.75, -0.75, 45, 0)) in moves  # diagonal step
    for a, b in moves:
        assert b in g and a.split("|")[2:] == b.split("|")[2:]
    # Looking: LookUp only from 30, LookDown only from 0.
    looks = {(a, d["action"]) for a, b, d in g.edges(data=True) if d["action"] in ("LookUp", "LookDown")}
    assert all(a.endswith("|30") == (act == "LookUp") for a, act in looks)


def test_objects_render_with_their_colours():
    rng = np.random.default_rng(0)
    scene = _scene([build_object("Fridge", 0.0, 0.0, 1.4, 180.0, rng, "floor")])
    frame = Renderer(scene.render_parts(), 1).render(0.0, -0.5, 0, 0)
    assert frame.rgb.shape == (300, 300, 3) and frame.rgb.dtype == np.uint8
    fridge = frame.object_id == 1
    assert fridge.sum() > 5000 and frame.rgb[fridge].mean() > frame.rgb[~fridge].mean() - 60
