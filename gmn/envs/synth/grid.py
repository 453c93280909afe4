"""Reachable grid and the state graph of a scene (docs/task.md, *Actions and states*; docs/data_format.md).

A grid point (multiples of 0.25 m) is reachable when the agent's disk (radius 0.2 m, AI2-THOR's
capsule) lies inside the room and touches no obstacle footprint; only the largest 4-connected
component is kept, so every state can reach every other one.

States are ``(x, z, rotation, horizon)`` with rotations 0..315 step 45 and horizons {0, 30}.
Edges are successful one-action transitions:
- RotateLeft / RotateRight: rotation -/+ 45 (mod 360);
- LookDown: horizon 0 -> 30, LookUp: 30 -> 0 (LookUp at 0 and LookDown at 30 fail: no edge);
- MoveAhead: one grid step along the heading (a diagonal heading changes x and z by 0.25 each),
  only when the target point is reachable; a diagonal move also needs both orthogonally adjacent
  points reachable (*decision*: no squeezing between two obstacles' corners).
"""

from __future__ import annotations

import math

import networkx as nx

from gmn.envs.synth.layout import AGENT_RADIUS, GRID, Scene

ROTATIONS = tuple(range(0, 360, 45))
HORIZONS = (0, 30)
# rotation -> (dx, dz) grid steps of MoveAhead (rotation 0 faces +z, 90 faces +x).
STEP = {r: (round(math.sin(math.radians(r))), round(math.cos(math.radians(r)))) for r in ROTATIONS}


def state_key(x: float, z: float, rotation: int, horizon: int) -> str:
    """The offline format's state key, e.g. ``"-1.50|1.00|180|30"``."""
    return f"{x:0.2f}|{z:0.2f}|{rotation:d}|{horizon:d}"


def parse_state_key(key: str) -> tuple[float, float, int, int]:
    try:
        x, z, r, h = key.split("|")
        return float(x), float(z), int(r), int(h)
    except ValueError:
        raise ValueError(f"state key must look like 'x|z|rotation|horizon' (e.g. '-1.50|1.00|180|30'), got {key!r}") from None


def _disk_hits_rect(x: float, z: float, r: float, rect) -> bool:
    dx = max(rect[0] - x, 0.0, x - rect[2])
    dz = max(rect[1] - z, 0.0, z - rect[3])
    return dx * dx + dz * dz < r * r


def reachable_points(scene: Scene, radius: float = AGENT_RADIUS) -> list[tuple[int, int]]:
    """Reachable grid cells as integer indices ``(i, j)`` with ``x = i * 0.25``, ``z = j * 0.25``,
    sorted; the largest 4-connected component only."""
    x0, z0, x1, z1 = scene.bounds
    obstacles = scene.obstacles()
    free = set()
    for i in range(math.ceil((x0 + radius) / GRID - 1e-9), math.floor((x1 - radius) / GRID + 1e-9) + 1):
        for j in range(math.ceil((z0 + radius) / GRID - 1e-9), math.floor((z1 - radius) / GRID + 1e-9) + 1):
            x, z = i * GRID, j * GRID
            if not any(_disk_hits_rect(x, z, radius, o) for o in obstacles):
                free.add((i, j))
    best: set = set()
    seen: set = set()
    for cell in sorted(free):
        if cell in seen:
            continue
        comp, stack = set(), [cell]
        while stack:
            c = stack.pop()
            if c in comp:
                continue
            comp.add(c)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                n = (c[0] + di, c[1] + dj)
                if n in free and n not in comp:
                    stack.append(n)
        seen |= comp
        if len(comp) > len(best):
            best = comp
    return sorted(best)


def state_graph(cells: list[tuple[int, int]]) -> nx.DiGraph:
    """The DiGraph of all states over ``cells``; edge attribute ``action``. Nodes and edges are
    added in a fixed order so the node-link JSON is byte-identical for the same scene."""
    cellset = set(cells)
    g = nx.DiGraph()
    for i, j in cells:
        for r in ROTATIONS:
            for h in HORIZONS:
                g.add_node(state_key(i * GRID, j * GRID, r, h))
    for i, j in cells:
        for r in ROTATIONS:
            di, dj = STEP[r]
            target = (i + di, j + dj)
            move_ok = target in cellset and (di == 0 or dj == 0 or ((i + di, j) in cellset and (i, j + dj) in cellset))
            for h in HORIZONS:
                src = state_key(i * GRID, j * GRID, r, h)
                if move_ok:
                    g.add_edge(src, state_key(target[0] * GRID, target[1] * GRID, r, h), action="MoveAhead")
                g.add_edge(src, state_key(i * GRID, j * GRID, (r - 45) % 360, h), action="RotateLeft")
                g.add_edge(src, state_key(i * GRID, j * GRID, (r + 45) % 360, h), action="RotateRight")
                if h == 30:
                    g.add_edge(src, state_key(i * GRID, j * GRID, r, 0), action="LookUp")
                else:
                    g.add_edge(src, state_key(i * GRID, j * GRID, r, 30), action="LookDown")
    return g
