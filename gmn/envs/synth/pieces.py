"""The pieces a synthetic room is furnished with, as geometry: furniture (with the surfaces objects
are put on) and vocabulary objects (``PlacedObject``), each kind drawn by one shape function.

Where the pieces go is ``layout.py``'s business; this module only says what a piece of a kind
looks like, standing at a given place and facing a given way. Colours are drawn from ``rng``, in
a fixed order per kind, so a scene's seed fixes its look.

Units are metres; the world frame is AI2-THOR's (see ``geometry.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from gmn.envs.synth.geometry import Part, box, cylinder

Rect = tuple[float, float, float, float]  # (xmin, zmin, xmax, zmax)


def footprint(cx: float, cz: float, w: float, d: float, yaw: float) -> Rect:
    """Axis-aligned footprint of a w (across) x d (deep) piece facing ``yaw`` (a multiple of 90)."""
    ex, ez = (w, d) if round(yaw) % 180 == 0 else (d, w)
    return (cx - ex / 2, cz - ez / 2, cx + ex / 2, cz + ez / 2)


def local_point(cx, cy, cz, yaw, across, up, deep):
    """World point at (across, up, deep) in a piece's frame centred at (cx, cy, cz) facing yaw."""
    t = math.radians(yaw)
    return (cx + across * math.cos(t) + deep * math.sin(t), cy + up, cz - across * math.sin(t) + deep * math.cos(t))


def pick(rng: np.random.Generator, seq):
    """One element of ``seq``, uniformly."""
    return seq[int(rng.integers(len(seq)))]


@dataclass
class Surface:
    """A horizontal support where objects can be placed: ``zone`` names its function."""

    zone: str
    rect: Rect
    height: float
    yaw: float  # the direction objects on it face (front of the furniture)
    used: list[Rect] = field(default_factory=list)


@dataclass
class Furniture:
    type: str
    center: tuple[float, float]  # (x, z)
    size: tuple[float, float, float]  # (across, height, deep)
    yaw: float
    parts: list[Part]
    surfaces: list[Surface]

    @property
    def footprint(self) -> Rect:
        return footprint(self.center[0], self.center[1], self.size[0], self.size[2], self.yaw)


@dataclass
class PlacedObject:
    """One instance of a vocabulary category placed in a synthetic room; ``position`` is the
    centre of its bounding box."""

    object_type: str
    position: tuple[float, float, float]
    size: tuple[float, float, float]  # world axis-aligned bounding-box extent
    parts: list[Part]
    zone: str
    blocks: bool = False  # stands on the floor and blocks movement (Fridge, Chair, ...)

    @property
    def object_id(self) -> str:
        """AI2-THOR-style id, e.g. ``"Bowl|+01.25|+00.90|-00.50"``."""
        return "|".join([self.object_type] + [f"{v:+06.2f}" for v in self.position])

    @property
    def footprint(self) -> Rect:
        x, _, z = self.position
        return (x - self.size[0] / 2, z - self.size[2] / 2, x + self.size[0] / 2, z + self.size[2] / 2)

    def bbox_min_max(self) -> tuple[np.ndarray, np.ndarray]:
        c, h = np.asarray(self.position), np.asarray(self.size) / 2
        return c - h, c + h


@dataclass(frozen=True)
class Frame:
    """Where a piece stands: base centre (x, y, z), facing ``yaw``, nominal size w (across),
    h (up), d (deep). ``at`` maps a point of the piece's own frame to the world."""

    x: float
    y: float
    z: float
    yaw: float
    w: float
    h: float
    d: float

    @property
    def base(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.z)

    def at(self, across: float, up: float, deep: float) -> tuple[float, float, float]:
        return local_point(self.x, self.y, self.z, self.yaw, across, up, deep)


# ----------------------------------------------------------------------------------- palettes
WOOD = [(0.55, 0.38, 0.22), (0.42, 0.28, 0.16), (0.68, 0.52, 0.34), (0.35, 0.24, 0.16)]
FABRIC = [(0.35, 0.42, 0.55), (0.55, 0.35, 0.30), (0.40, 0.50, 0.38), (0.55, 0.52, 0.48)]
WHITE, BLACK, STEEL, DARK = (0.93, 0.93, 0.92), (0.08, 0.08, 0.09), (0.70, 0.72, 0.75), (0.22, 0.22, 0.24)


def _shade(color, factor):
    return tuple(c * factor for c in color)


# ----------------------------------------------------------------------------------- furniture
def _top_surface(zone, cx, cz, w, d, yaw, h, inset=0.05) -> Surface:
    x0, z0, x1, z1 = footprint(cx, cz, max(w - 2 * inset, 0.05), max(d - 2 * inset, 0.05), yaw)
    return Surface(zone, (x0, z0, x1, z1), h, yaw)


# A furniture shape: (kind, frame, wood, fabric, rng) -> (parts, surfaces).
FurnitureShape = Callable[[str, Frame, tuple, tuple, np.random.Generator], tuple[list[Part], list[Surface]]]


def _counter(kind, f: Frame, wood, fabric, rng):
    """A kitchen counter or bathroom vanity: cabinet, top, door panels; its top is a surface."""
    P, w, d, yaw = f.at, f.w, f.d, f.yaw
    h = 0.9 if kind == "counter" else 0.85
    top = (0.80, 0.78, 0.74) if kind == "counter" else WHITE
    parts = [box(P(0, (h - 0.04) / 2, 0), (w, h - 0.04, d), wood, yaw),
             box(P(0, h - 0.02, 0.01), (w + 0.02, 0.04, d + 0.02), top, yaw)]
    # Cabinet doors: thin darker panels on the front make the counter read as a kitchen unit.
    ndoor = max(1, int(w / 0.5))
    for i in range(ndoor):
        a = -w / 2 + (i + 0.5) * w / ndoor
        parts.append(box(P(a, 0.45 * h, d / 2 + 0.005), (w / ndoor - 0.06, 0.7 * h, 0.01), _shade(wood, 0.8), yaw))
    return parts, [_top_surface(kind, f.x, f.z, w, d, yaw, h)]


def _stove(kind, f: Frame, wood, fabric, rng):
    P, w, d, yaw = f.at, f.w, f.d, f.yaw
    h = 0.9
    parts = [box(P(0, (h - 0.04) / 2, 0), (w, h - 0.04, d), (0.85, 0.85, 0.86), yaw),
             box(P(0, h - 0.02, 0), (w, 0.04, d), DARK, yaw),
             box(P(0, 0.42, d / 2 + 0.005), (w - 0.1, 0.4, 0.01), BLACK, yaw)]  # oven door
    return parts, [_top_surface("stove", f.x, f.z, w, d, yaw, h)]


def _table(kind, f: Frame, wood, fabric, rng):
    """Tables and desks on four legs; nightstands and side tables as a closed box."""
    P, w, d, yaw = f.at, f.w, f.d, f.yaw
    h = {"table": 0.75, "desk": 0.75, "coffee_table": 0.42, "side_table": 0.55, "nightstand": 0.55}[kind]
    parts = [box(P(0, h - 0.025, 0), (w, 0.05, d), wood, yaw)]
    if kind in ("nightstand", "side_table"):
        parts.append(box(P(0, (h - 0.05) / 2, 0), (w - 0.04, h - 0.05, d - 0.04), _shade(wood, 0.85), yaw))
    else:
        for sa in (-1, 1):
            for sd in (-1, 1):
                parts.append(box(P(sa * (w / 2 - 0.05), (h - 0.05) / 2, sd * (d / 2 - 0.05)),
                                 (0.05, h - 0.05, 0.05), _shade(wood, 0.8), yaw))
    return parts, [_top_surface(kind, f.x, f.z, w, d, yaw, h)]


def _cabinet(kind, f: Frame, wood, fabric, rng):
    """A TV stand or dresser: a box with two front panels."""
    P, w, d, yaw = f.at, f.w, f.d, f.yaw
    h = 0.5 if kind == "tv_stand" else 0.8
    parts = [box(P(0, h / 2, 0), (w, h, d), wood, yaw)]
    for i in range(2):
        a = -w / 4 + i * w / 2
        parts.append(box(P(a, h / 2, d / 2 + 0.005), (w / 2 - 0.06, h - 0.1, 0.01), _shade(wood, 0.75), yaw))
    return parts, [_top_surface(kind, f.x, f.z, w, d, yaw, h)]


def _shelf(kind, f: Frame, wood, fabric, rng):
    """A bookshelf: back panel, two sides, four boards; the lower three are surfaces."""
    P, w, d, yaw = f.at, f.w, f.d, f.yaw
    h = 1.5
    parts = [box(P(0, h / 2, -d / 2 + 0.01), (w, h, 0.02), _shade(wood, 0.8), yaw),
             box(P(-w / 2 + 0.015, h / 2, 0), (0.03, h, d), wood, yaw),
             box(P(w / 2 - 0.015, h / 2, 0), (0.03, h, d), wood, yaw)]
    surfaces = []
    for y in (0.02, 0.5, 1.0, 1.48):
        parts.append(box(P(0, y, 0), (w - 0.06, 0.03, d - 0.02), wood, yaw))
        if y < 1.4:
            surfaces.append(_top_surface("shelf", f.x, f.z, w - 0.06, d, yaw, y + 0.015, inset=0.03))
    return parts, surfaces


def _sofa(kind, f: Frame, wood, fabric, rng):
    P, w, d, yaw = f.at, f.w, f.d, f.yaw
    parts = [box(P(0, 0.2, 0), (w, 0.4, d), fabric, yaw),
             box(P(0, 0.45, 0.05), (w - 0.3, 0.1, d - 0.2), tuple(min(1, c * 1.15) for c in fabric), yaw),
             box(P(0, 0.6, -d / 2 + 0.1), (w, 0.6, 0.2), fabric, yaw),
             box(P(-w / 2 + 0.075, 0.55, 0.0), (0.15, 0.3, d), fabric, yaw),
             box(P(w / 2 - 0.075, 0.55, 0.0), (0.15, 0.3, d), fabric, yaw)]
    seat = local_point(f.x, 0, f.z, yaw, 0, 0, 0.08)[::2]
    return parts, [_top_surface("sofa", *seat, w - 0.35, d - 0.3, yaw, 0.5)]


def _bed(kind, f: Frame, wood, fabric, rng):
    P, w, d, yaw = f.at, f.w, f.d, f.yaw
    blanket = pick(rng, FABRIC)
    parts = [box(P(0, 0.15, 0), (w, 0.3, d), wood, yaw),
             box(P(0, 0.4, 0), (w - 0.06, 0.2, d - 0.06), WHITE, yaw),
             box(P(0, 0.52, 0.2), (w - 0.02, 0.05, d - 0.5), blanket, yaw),
             box(P(0, 0.55, -d / 2 + 0.04), (w, 1.1, 0.08), wood, yaw)]  # headboard at the wall
    for sa in (-1, 1):
        parts.append(box(P(sa * w / 4, 0.56, -d / 2 + 0.28), (w / 2 - 0.12, 0.12, 0.3), (0.95, 0.95, 0.97), yaw))
    mattress = local_point(f.x, 0, f.z, yaw, 0, 0, 0.2)[::2]
    return parts, [_top_surface("bed", *mattress, w - 0.2, d - 0.7, yaw, 0.545)]


def _toilet(kind, f: Frame, wood, fabric, rng):
    P, d, yaw = f.at, f.d, f.yaw
    return [cylinder(P(0, 0, 0.05), 0.16, 0.4, WHITE, top_radius=0.19),
            box(P(0, 0.6, -d / 2 + 0.1), (0.42, 0.4, 0.18), WHITE, yaw),
            box(P(0, 0.41, 0.06), (0.38, 0.03, 0.42), (0.85, 0.85, 0.86), yaw)], []


def _bathtub(kind, f: Frame, wood, fabric, rng):
    P, w, d, yaw = f.at, f.w, f.d, f.yaw
    h = 0.55
    return [box(P(0, h / 2, 0), (w, h, d), WHITE, yaw),
            box(P(0, h + 0.001, 0), (w - 0.16, 0.002, d - 0.16), (0.62, 0.72, 0.80), yaw)], []


FURNITURE_SHAPES: dict[str, FurnitureShape] = {
    "counter": _counter, "vanity": _counter, "stove": _stove,
    "table": _table, "desk": _table, "coffee_table": _table, "side_table": _table, "nightstand": _table,
    "tv_stand": _cabinet, "dresser": _cabinet, "shelf": _shelf, "sofa": _sofa, "bed": _bed,
    "toilet": _toilet, "bathtub": _bathtub,
}


def build_furniture(kind: str, cx: float, cz: float, w: float, d: float, yaw: float,
                    rng: np.random.Generator) -> Furniture:
    """Parts and surfaces of one piece of (non-vocabulary) furniture."""
    wood, fabric = pick(rng, WOOD), pick(rng, FABRIC)
    if kind not in FURNITURE_SHAPES:
        raise ValueError(f"unknown furniture kind {kind!r}")
    parts, surfaces = FURNITURE_SHAPES[kind](kind, Frame(cx, 0.0, cz, yaw, w, 0.0, d), wood, fabric, rng)
    return Furniture(kind, (cx, cz), (w, parts_height(parts), d), yaw, parts, surfaces)


def parts_height(parts: list[Part]) -> float:
    return float(max(np.concatenate(p.faces)[:, 1].max() for p in parts))


# ----------------------------------------------------------------------------------- objects
# Nominal (across, height, deep) of each category; the footprint for placement is the square of
# the larger horizontal side (so any yaw fits).
OBJECT_SIZE = {
    "AlarmClock": (0.14, 0.1, 0.08), "Book": (0.17, 0.04, 0.24), "Bowl": (0.18, 0.08, 0.18),
    "CellPhone": (0.08, 0.015, 0.15), "Chair": (0.45, 0.95, 0.45), "CoffeeMachine": (0.25, 0.38, 0.3),
    "DeskLamp": (0.22, 0.45, 0.22), "FloorLamp": (0.4, 1.6, 0.4), "Fridge": (0.72, 1.8, 0.7),
    "GarbageCan": (0.32, 0.45, 0.32), "Kettle": (0.2, 0.25, 0.2), "Laptop": (0.34, 0.24, 0.24),
    "LightSwitch": (0.08, 0.12, 0.02), "Microwave": (0.5, 0.3, 0.36), "Pan": (0.26, 0.06, 0.26),
    "Plate": (0.24, 0.02, 0.24), "Pot": (0.26, 0.18, 0.26), "RemoteControl": (0.05, 0.025, 0.18),
    "Sink": (0.5, 0.1, 0.38), "StoveBurner": (0.2, 0.02, 0.2), "Television": (1.0, 0.62, 0.08),
    "Toaster": (0.28, 0.2, 0.18),
}
BLOCKING = frozenset({"Chair", "FloorLamp", "Fridge", "GarbageCan"})
"""Categories that stand on the floor and block the agent's movement."""

# An object shape: (frame, rng) -> parts.
ObjectShape = Callable[[Frame, np.random.Generator], list[Part]]


def _alarm_clock(f: Frame, rng):
    P, w, h, d, yaw = f.at, f.w, f.h, f.d, f.yaw
    return [box(P(0, h / 2, 0), (w, h, d), pick(rng, [(0.8, 0.15, 0.12), (0.15, 0.3, 0.7), WHITE]), yaw),
            box(P(0, h / 2, d / 2 + 0.003), (w * 0.7, h * 0.6, 0.006), (0.1, 0.9, 0.3), yaw)]


def _book(f: Frame, rng):
    P, w, h, d, yaw = f.at, f.w, f.h, f.d, f.yaw
    cover = pick(rng, [(0.7, 0.1, 0.1), (0.1, 0.25, 0.6), (0.1, 0.5, 0.2), (0.85, 0.6, 0.1)])
    return [box(P(0, h / 2, 0), (w, h, d), cover, yaw),
            box(P(0.004, h / 2, 0), (w - 0.004, h - 0.012, d - 0.01), (0.95, 0.93, 0.85), yaw)]


def _bowl(f: Frame, rng):
    return [cylinder(f.base, 0.05, f.h, pick(rng, [(0.25, 0.45, 0.8), (0.9, 0.9, 0.85), (0.8, 0.35, 0.2)]),
                     top_radius=f.w / 2)]


def _cell_phone(f: Frame, rng):
    P, w, h, d, yaw = f.at, f.w, f.h, f.d, f.yaw
    return [box(P(0, h / 2, 0), (w, h, d), BLACK, yaw), box(P(0, h + 0.001, 0), (w - 0.01, 0.002, d - 0.02), (0.2, 0.35, 0.7), yaw)]


def _chair(f: Frame, rng):
    P, w, d, yaw = f.at, f.w, f.d, f.yaw
    wood = pick(rng, WOOD)
    parts = [box(P(0, 0.45, 0), (w - 0.03, 0.05, d - 0.03), wood, yaw),
             box(P(0, 0.72, -d / 2 + 0.04), (w - 0.03, 0.5, 0.05), wood, yaw)]
    for sa in (-1, 1):
        for sd in (-1, 1):
            parts.append(box(P(sa * (w / 2 - 0.05), 0.21, sd * (d / 2 - 0.05)), (0.04, 0.42, 0.04), _shade(wood, 0.8), yaw))
    return parts


def _coffee_machine(f: Frame, rng):
    P, w, h, d, yaw = f.at, f.w, f.h, f.d, f.yaw
    return [box(P(0, 0.02, 0), (w, 0.04, d), BLACK, yaw), box(P(0, h / 2, -d / 4), (w, h, d / 2), BLACK, yaw),
            box(P(0, h - 0.04, d / 4), (w, 0.08, d / 2), DARK, yaw), cylinder(P(0, 0.04, d / 4), 0.045, 0.1, STEEL)]


def _desk_lamp(f: Frame, rng):
    x, y, z = f.base
    return [cylinder((x, y, z), 0.08, 0.03, DARK), cylinder((x, y + 0.03, z), 0.012, 0.28, STEEL, segments=6),
            cylinder((x, y + 0.28, z), 0.11, 0.16, (0.95, 0.88, 0.6), top_radius=0.06)]


def _floor_lamp(f: Frame, rng):
    x, y, z = f.base
    return [cylinder((x, y, z), 0.16, 0.04, DARK), cylinder((x, y + 0.04, z), 0.02, 1.3, STEEL, segments=6),
            cylinder((x, y + 1.3, z), 0.2, 0.3, (0.96, 0.9, 0.7), top_radius=0.13)]


def _fridge(f: Frame, rng):
    P, w, h, d, yaw = f.at, f.w, f.h, f.d, f.yaw
    return [box(P(0, h / 2, 0), (w, h, d), (0.86, 0.87, 0.89), yaw),
            box(P(0, 1.25, d / 2 + 0.004), (w - 0.04, 0.01, 0.008), DARK, yaw),  # door gap
            box(P(w / 2 - 0.08, 1.5, d / 2 + 0.03), (0.03, 0.35, 0.04), DARK, yaw),
            box(P(w / 2 - 0.08, 0.85, d / 2 + 0.03), (0.03, 0.35, 0.04), DARK, yaw)]


def _garbage_can(f: Frame, rng):
    x, y, z = f.base
    w, h = f.w, f.h
    return [cylinder((x, y, z), 0.14, h, pick(rng, [(0.2, 0.45, 0.25), (0.45, 0.45, 0.48), (0.15, 0.3, 0.6)]), top_radius=w / 2),
            cylinder((x, y + h, z), w / 2 + 0.01, 0.02, BLACK)]


def _kettle(f: Frame, rng):
    P, yaw = f.at, f.yaw
    return [cylinder(f.base, 0.09, 0.2, pick(rng, [(0.75, 0.12, 0.1), STEEL, (0.95, 0.95, 0.95)]), top_radius=0.06),
            box(P(0, 0.2, -0.07), (0.03, 0.08, 0.08), BLACK, yaw), box(P(0, 0.1, 0.1), (0.03, 0.03, 0.08), BLACK, yaw)]


def _laptop(f: Frame, rng):
    P, w, d, yaw = f.at, f.w, f.d, f.yaw
    return [box(P(0, 0.01, 0), (w, 0.02, d), (0.75, 0.76, 0.78), yaw),
            box(P(0, 0.13, -d / 2 + 0.01), (w, 0.22, 0.015), (0.75, 0.76, 0.78), yaw),
            box(P(0, 0.135, -d / 2 + 0.019), (w - 0.03, 0.19, 0.002), (0.15, 0.25, 0.45), yaw)]


def _light_switch(f: Frame, rng):
    P, w, h, d, yaw = f.at, f.w, f.h, f.d, f.yaw
    return [box(P(0, 0, 0), (w, h, d), WHITE, yaw), box(P(0, 0, d / 2 + 0.003), (0.025, 0.045, 0.006), (0.7, 0.7, 0.68), yaw)]


def _microwave(f: Frame, rng):
    P, w, h, d, yaw = f.at, f.w, f.h, f.d, f.yaw
    return [box(P(0, h / 2, 0), (w, h, d), pick(rng, [WHITE, (0.2, 0.2, 0.2), STEEL]), yaw),
            box(P(-0.06, h / 2, d / 2 + 0.004), (w * 0.6, h * 0.7, 0.008), BLACK, yaw),
            box(P(w / 2 - 0.07, h / 2, d / 2 + 0.004), (0.08, h * 0.7, 0.008), DARK, yaw)]


def _pan(f: Frame, rng):
    return [cylinder(f.base, 0.12, 0.05, BLACK, top_radius=0.13),
            box(f.at(0, 0.04, 0.22), (0.03, 0.02, 0.2), DARK, f.yaw)]


def _plate(f: Frame, rng):
    return [cylinder(f.base, 0.09, f.h, pick(rng, [WHITE, (0.9, 0.85, 0.7)]), top_radius=f.w / 2, segments=12)]


def _pot(f: Frame, rng):
    P, yaw = f.at, f.yaw
    x, y, z = f.base
    return [cylinder((x, y, z), 0.12, 0.16, STEEL),
            box(P(-0.15, 0.13, 0), (0.06, 0.02, 0.03), BLACK, yaw), box(P(0.15, 0.13, 0), (0.06, 0.02, 0.03), BLACK, yaw),
            cylinder((x, y + 0.16, z), 0.125, 0.02, DARK)]


def _remote_control(f: Frame, rng):
    P, w, h, d, yaw = f.at, f.w, f.h, f.d, f.yaw
    return [box(P(0, h / 2, 0), (w, h, d), BLACK, yaw), box(P(0, h + 0.001, d / 3), (0.02, 0.002, 0.02), (0.8, 0.1, 0.1), yaw)]


def _sink(f: Frame, rng):
    P, w, d, yaw = f.at, f.w, f.d, f.yaw
    return [box(P(0, 0.01, 0), (w, 0.02, d), (0.78, 0.8, 0.82), yaw),
            box(P(0, 0.021, 0), (w - 0.08, 0.002, d - 0.08), (0.38, 0.4, 0.43), yaw),
            cylinder(P(0, 0.02, -d / 2 + 0.03), 0.02, 0.25, STEEL, segments=6),
            box(P(0, 0.26, -d / 2 + 0.09), (0.03, 0.03, 0.14), STEEL, yaw)]


def _stove_burner(f: Frame, rng):
    x, y, z = f.base
    return [cylinder((x, y, z), 0.1, 0.015, BLACK, segments=12), cylinder((x, y + 0.015, z), 0.05, 0.004, (0.55, 0.1, 0.08), segments=8)]


def _television(f: Frame, rng):
    P, w, h, yaw = f.at, f.w, f.h, f.yaw
    return [box(P(0, 0.03, 0), (0.3, 0.02, 0.2), DARK, yaw), box(P(0, 0.08, 0), (0.06, 0.1, 0.04), DARK, yaw),
            box(P(0, 0.13 + (h - 0.13) / 2, 0), (w, h - 0.13, 0.05), BLACK, yaw),
            box(P(0, 0.13 + (h - 0.13) / 2, 0.026), (w - 0.04, h - 0.17, 0.002), (0.1, 0.16, 0.24), yaw)]


def _toaster(f: Frame, rng):
    P, w, h, d, yaw = f.at, f.w, f.h, f.d, f.yaw
    return [box(P(0, h / 2, 0), (w, h, d), pick(rng, [STEEL, (0.8, 0.2, 0.15), WHITE]), yaw),
            box(P(-0.05, h + 0.001, 0), (0.03, 0.002, d - 0.05), BLACK, yaw),
            box(P(0.05, h + 0.001, 0), (0.03, 0.002, d - 0.05), BLACK, yaw)]


OBJECT_SHAPES: dict[str, ObjectShape] = {
    "AlarmClock": _alarm_clock, "Book": _book, "Bowl": _bowl, "CellPhone": _cell_phone, "Chair": _chair,
    "CoffeeMachine": _coffee_machine, "DeskLamp": _desk_lamp, "FloorLamp": _floor_lamp, "Fridge": _fridge,
    "GarbageCan": _garbage_can, "Kettle": _kettle, "Laptop": _laptop, "LightSwitch": _light_switch,
    "Microwave": _microwave, "Pan": _pan, "Plate": _plate, "Pot": _pot, "RemoteControl": _remote_control,
    "Sink": _sink, "StoveBurner": _stove_burner, "Television": _television, "Toaster": _toaster,
}


def build_object(kind: str, x: float, y: float, z: float, yaw: float, rng: np.random.Generator,
                 zone: str) -> PlacedObject:
    """Parts of one vocabulary object standing on (x, y, z) and facing ``yaw``."""
    if kind not in OBJECT_SHAPES:
        raise ValueError(f"no shape for category {kind!r}")
    w, h, d = OBJECT_SIZE[kind]
    parts = OBJECT_SHAPES[kind](Frame(x, y, z, yaw, w, h, d), rng)
    pts = np.concatenate([np.concatenate(p.faces) for p in parts])
    lo, hi = pts.min(0), pts.max(0)
    center = tuple(float(v) for v in np.round((lo + hi) / 2, 4))
    size = tuple(float(v) for v in np.round(hi - lo, 4))
    return PlacedObject(kind, center, size, parts, zone, kind in BLOCKING)
