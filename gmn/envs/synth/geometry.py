"""Convex primitives of the synthetic scenes: boxes and (truncated) vertical cylinders.

Every visible thing in a scene (walls, floor tiles, furniture, objects) is a list of convex
:class:`Part` s; a part is a list of planar convex polygons with an outward normal each and one
RGB colour. The renderer (``render.py``) rasterises the polygons; occlusion is exact because it
z-buffers per pixel, so parts may touch or interpenetrate freely.

World frame (AI2-THOR's): x right, y up, z forward; yaw 0 faces +z, yaw 90 faces +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class Part:
    """One convex piece: ``faces`` are (k, 3) float arrays of polygon vertices (world metres)."""

    faces: list[np.ndarray]
    color: tuple[float, float, float]  # RGB in [0, 1]
    facing: tuple[float, float, float] | None = None  # normal of a one-face part (floor, ceiling)

    def normals(self) -> np.ndarray:
        """(F, 3) outward unit normals (outward = away from the part's centroid; parts are convex).
        A one-face part has no inside, so its normal is given as ``facing``."""
        if self.facing is not None:
            return np.tile(np.asarray(self.facing, dtype=np.float64), (len(self.faces), 1))
        centroid = np.concatenate(self.faces).mean(axis=0)
        out = []
        for f in self.faces:
            n = np.cross(f[1] - f[0], f[2] - f[0])
            n = n / (np.linalg.norm(n) + 1e-12)
            if np.dot(n, f.mean(axis=0) - centroid) < 0:
                n = -n
            out.append(n)
        return np.stack(out)


def yaw_axes(yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """(forward, right) unit vectors in the xz-plane for a yaw in degrees (0 -> +z, 90 -> +x)."""
    t = math.radians(yaw)
    fwd = np.array([math.sin(t), 0.0, math.cos(t)])
    right = np.array([math.cos(t), 0.0, -math.sin(t)])
    return fwd, right


def box(center, size, color, yaw: float = 0.0) -> Part:
    """A box with centre ``(x, y, z)`` and ``size = (width, height, depth)``; width runs along the
    yaw's right vector and depth along its forward vector, so a piece with ``yaw`` faces that way."""
    c = np.asarray(center, dtype=np.float64)
    w, h, d = (s / 2 for s in size)
    fwd, right = yaw_axes(yaw)
    up = np.array([0.0, 1.0, 0.0])
    corners = {}
    for i in (-1, 1):
        for j in (-1, 1):
            for k in (-1, 1):
                corners[i, j, k] = c + i * w * right + j * h * up + k * d * fwd
    quads = [
        [(-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)],  # front (+fwd)
        [(1, -1, -1), (-1, -1, -1), (-1, 1, -1), (1, 1, -1)],  # back
        [(1, -1, 1), (1, -1, -1), (1, 1, -1), (1, 1, 1)],  # right
        [(-1, -1, -1), (-1, -1, 1), (-1, 1, 1), (-1, 1, -1)],  # left
        [(-1, 1, 1), (1, 1, 1), (1, 1, -1), (-1, 1, -1)],  # top
        [(-1, -1, -1), (1, -1, -1), (1, -1, 1), (-1, -1, 1)],  # bottom
    ]
    return Part([np.stack([corners[q] for q in quad]) for quad in quads], tuple(color))


def cylinder(base, radius: float, height: float, color, top_radius: float | None = None,
             segments: int = 10) -> Part:
    """A vertical (truncated-cone) cylinder standing on ``base = (x, y, z)``; ``top_radius`` makes
    bowls (wider top) or lamp shades. ``segments`` sides: 10 reads as round at 300 px and keeps
    the polygon count (and the render time) low."""
    bx, by, bz = base
    r0, r1 = radius, radius if top_radius is None else top_radius
    ang = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.sin(ang), np.zeros_like(ang), np.cos(ang)], axis=1)
    bottom = ring * r0 + [bx, by, bz]
    top = ring * r1 + [bx, by + height, bz]
    faces = [np.stack([bottom[i], bottom[(i + 1) % segments], top[(i + 1) % segments], top[i]])
             for i in range(segments)]
    faces += [top.copy(), bottom[::-1].copy()]
    return Part(faces, tuple(color))


def floor_tiles(x0: float, z0: float, x1: float, z1: float, tile: float, colors) -> list[Part]:
    """Checkered floor quads at y = 0 (the grout lines come from the renderer's face edges)."""
    parts = []
    xs = np.arange(x0, x1 - 1e-9, tile)
    zs = np.arange(z0, z1 - 1e-9, tile)
    for i, x in enumerate(xs):
        for j, z in enumerate(zs):
            xa, za = min(x + tile, x1), min(z + tile, z1)
            quad = np.array([[x, 0, z], [xa, 0, z], [xa, 0, za], [x, 0, za]], dtype=np.float64)
            parts.append(Part([quad], tuple(colors[(i + j) % len(colors)]), facing=(0.0, 1.0, 0.0)))
    return parts
