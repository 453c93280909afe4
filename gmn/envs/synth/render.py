"""Egocentric renderer: a per-pixel z-buffer rasteriser of convex polygons (numpy + OpenCV).

Camera (docs/benchmark.md, *Conventions and decisions*): pinhole, 300x300, 90° field of view
(square, so horizontal = vertical, as AI2-THOR's), at 1.5 m above the floor, yaw = the state's rotation
(0 faces +z, 90 faces +x), pitched down by the state's horizon (0 or 30 degrees).

Why this design: each polygon is clipped to the near plane, filled with ``cv2.fillConvexPoly``
(C speed, sub-pixel vertices) inside its bounding box, and z-tested per pixel against an
inverse-depth buffer. Inverse depth is affine in screen coordinates for a planar polygon, so a
polygon's depth over its mask is one fused numpy expression — exact occlusion without a GPU or an
OpenGL context (frame times: docs/benchmark.md). The same pass fills a face-index buffer,
from which the object-instance buffer (visibility, detector boxes) and the colour image come.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from gmn.envs.synth.geometry import Part

IMAGE_SIZE = 300
FOV_DEG = 90.0
CAMERA_HEIGHT = 1.5
NEAR = 0.05
LIGHT = np.array([0.35, 1.0, 0.25]) / np.linalg.norm([0.35, 1.0, 0.25])
BACKGROUND = np.array([0.0, 0.0, 0.0])
_SHIFT = 4  # cv2 sub-pixel bits: vertices at 1/16 px


@dataclass
class Frame:
    """One rendered view. ``object_id`` is 0 for non-objects, k for the scene's object k-1."""

    rgb: np.ndarray  # (H, W, 3) uint8
    object_id: np.ndarray  # (H, W) int32
    distance: np.ndarray  # (H, W) float32, metres from the camera centre along the pixel ray
    unoccluded_area: np.ndarray  # (num_objects + 1,) int64, pixels each object would cover alone


class Renderer:
    """Renders a fixed set of parts from any camera pose.

    ``parts`` is a list of ``(Part, object_index)`` with ``object_index`` = -1 for structure and
    furniture and ``k >= 0`` for the k-th vocabulary object (its pixels get id ``k + 1``).
    """

    def __init__(self, parts: list[tuple[Part, int]], num_objects: int, size: int = IMAGE_SIZE,
                 fov_deg: float = FOV_DEG, camera_height: float = CAMERA_HEIGHT):
        if size < 8:
            raise ValueError(f"size must be >= 8 pixels, got {size}")
        self.size, self.camera_height, self.num_objects = size, camera_height, num_objects
        self.focal = (size / 2) / math.tan(math.radians(fov_deg) / 2)
        faces, normals, colors, entity = [], [], [], []
        for part, obj in parts:
            n = part.normals()
            for face, normal in zip(part.faces, n):
                faces.append(face)
                normals.append(normal)
                # Flat Lambert shading plus ambient; faces of different orientation differ in tone.
                shade = 0.62 + 0.38 * max(0.0, float(normal @ LIGHT))
                colors.append(np.clip(np.asarray(part.color) * shade, 0, 1))
                entity.append(obj + 1)
        kmax = max(len(f) for f in faces)
        # (F, K, 3), short polygons padded by repeating their last vertex (keeps min/max exact).
        self.verts = np.stack([np.concatenate([f, np.repeat(f[-1:], kmax - len(f), 0)]) for f in faces])
        self.nverts = np.array([len(f) for f in faces])
        self.normals = np.stack(normals)  # (F, 3)
        self.colors = np.concatenate([np.stack(colors), BACKGROUND[None]])  # (F + 1, 3), last = none
        self.entity = np.concatenate([np.array(entity, dtype=np.int32), [0]])  # (F + 1,)
        centers = (np.arange(size) + 0.5 - size / 2) / self.focal
        self.du = centers  # (W,) x/z of pixel-centre rays
        self.dv = -centers  # (H,) y/z (image rows go down)
        self.ray_norm = np.sqrt(self.du[None, :] ** 2 + self.dv[:, None] ** 2 + 1.0)  # (H, W)

    def camera_axes(self, rotation: float, horizon: float) -> np.ndarray:
        """(3, 3) rows right, up, forward of a camera at yaw ``rotation``, pitched down ``horizon``."""
        t, p = math.radians(rotation), math.radians(horizon)
        fwd = [math.sin(t) * math.cos(p), -math.sin(p), math.cos(t) * math.cos(p)]
        right = [math.cos(t), 0.0, -math.sin(t)]
        up = [math.sin(t) * math.sin(p), math.cos(p), math.cos(t) * math.sin(p)]
        return np.array([right, up, fwd])

    def render(self, x: float, z: float, rotation: float, horizon: float) -> Frame:
        s = self.size
        axes = self.camera_axes(rotation, horizon)
        eye = np.array([x, self.camera_height, z])
        vc = (self.verts - eye) @ axes.T  # (F, K, 3) camera coords: x right, y up, z forward
        nc = self.normals @ axes.T  # (F, 3)
        plane = np.einsum("fd,fd->f", nc, vc[:, 0])  # n . v0; < 0 when the face looks at the camera
        zmax = vc[..., 2].max(1)
        x_, y_, z_ = vc[..., 0], vc[..., 1], vc[..., 2]
        keep = (plane < -1e-9) & (zmax > NEAR)
        # Frustum culling for a 90° square view: all vertices beyond one side plane -> invisible.
        keep &= ~((x_ > z_).all(1) | (-x_ > z_).all(1) | (y_ > z_).all(1) | (-y_ > z_).all(1))
        inv_z = np.zeros((s, s), dtype=np.float64)
        face_buf = np.full((s, s), len(self.nverts), dtype=np.int32)  # index F = background
        area = np.zeros(self.num_objects + 1, dtype=np.int64)
        for f in np.flatnonzero(keep):
            poly = vc[f, : self.nverts[f]]
            if poly[:, 2].min() < NEAR:
                poly = _clip_near(poly)
                if len(poly) < 3:
                    continue
            u = s / 2 + self.focal * poly[:, 0] / poly[:, 2]
            v = s / 2 - self.focal * poly[:, 1] / poly[:, 2]
            x0, x1 = max(int(math.floor(u.min())), 0), min(int(math.ceil(u.max())), s)
            y0, y1 = max(int(math.floor(v.min())), 0), min(int(math.ceil(v.max())), s)
            if x1 <= x0 or y1 <= y0:
                continue
            mask = np.zeros((y1 - y0, x1 - x0), dtype=np.uint8)
            # Pixel (i, j) is filled when its centre (i + 0.5, j + 0.5) is inside the polygon.
            pts = np.round((np.stack([u - x0, v - y0], 1) - 0.5) * (1 << _SHIFT)).astype(np.int32)
            cv2.fillConvexPoly(mask, pts, 1, lineType=cv2.LINE_8, shift=_SHIFT)
            m = mask.view(bool)
            n = nc[f]
            depth = (n[0] * self.du[None, x0:x1] + n[1] * self.dv[y0:y1, None] + n[2]) / plane[f]
            # Mask pixels just outside a nearly edge-on polygon see its plane at a grazing angle,
            # where the plane depth explodes: clamp to the polygon's own depth range.
            np.clip(depth, 1.0 / poly[:, 2].max(), 1.0 / poly[:, 2].min(), out=depth)
            zone = inv_z[y0:y1, x0:x1]
            win = m & (depth > zone)
            zone[win] = depth[win]
            face_buf[y0:y1, x0:x1][win] = f
            ent = self.entity[f]
            if ent:
                area[ent] += int(m.sum())
        with np.errstate(divide="ignore"):
            distance = np.where(inv_z > 0, self.ray_norm / np.maximum(inv_z, 1e-12), np.inf)
        rgb = self.colors[face_buf]  # (H, W, 3)
        # Face edges darkened: outlines and floor grout make shapes and depth readable.
        edge = np.zeros((s, s), dtype=bool)
        edge[:, 1:] |= face_buf[:, 1:] != face_buf[:, :-1]
        edge[1:, :] |= face_buf[1:, :] != face_buf[:-1, :]
        fog = 1.0 / (1.0 + 0.05 * np.minimum(distance, 8.0))  # gentle depth cue
        rgb = rgb * (fog * np.where(edge, 0.7, 1.0))[..., None]
        return Frame(
            rgb=np.clip(rgb * 255 + 0.5, 0, 255).astype(np.uint8),
            object_id=self.entity[face_buf],
            distance=distance.astype(np.float32),
            unoccluded_area=area,
        )


def _clip_near(poly: np.ndarray) -> np.ndarray:
    """Sutherland–Hodgman clip of a convex polygon (k, 3) against the plane z = NEAR."""
    out = []
    k = len(poly)
    for i in range(k):
        a, b = poly[i], poly[(i + 1) % k]
        ina, inb = a[2] >= NEAR, b[2] >= NEAR
        if ina:
            out.append(a)
        if ina != inb:
            t = (NEAR - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out)
