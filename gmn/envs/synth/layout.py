"""Procedural room layouts: walls, furniture per room type, vocabulary objects by functional zone.
What each piece looks like is ``pieces.py``; this module decides where the pieces go.

Co-occurrence of categories is never read from the affinity prior: it *emerges* from these rules
(a Pot sits on a StoveBurner, the RemoteControl lies near the sofa that faces the Television, the
AlarmClock stands on a nightstand beside the bed ...), with randomness in room size and shape,
which wall each piece stands against, where along it, which surface an object lands on, and
whether an optional object is present at all.

Units are metres; the world frame is AI2-THOR's (see ``geometry.py``). The room occupies
``[x0, x1] x [z0, z1]``, optionally with a rectangular corner cut out (an L-shaped room).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gmn.envs.synth.geometry import Part, box, floor_tiles
from gmn.envs.synth.pieces import (OBJECT_SIZE, Furniture, PlacedObject, Rect, Surface, build_furniture, build_object,
                                   footprint, local_point, pick)

GRID = 0.25
WALL_HEIGHT = 2.6
WALL_THICKNESS = 0.1
AGENT_RADIUS = 0.2  # AI2-THOR's agent capsule radius: a grid point is free if this disk is
DEFAULT_ROOM_SIZE = {  # (min, max) side in metres per room type
    "kitchen": (3.5, 5.0),
    "living_room": (4.0, 5.5),
    "bedroom": (3.5, 5.0),
    "bathroom": (2.5, 3.5),
}


def _overlap(a: Rect, b: Rect, margin: float = 0.0) -> bool:
    return a[0] < b[2] + margin and b[0] < a[2] + margin and a[1] < b[3] + margin and b[1] < a[3] + margin


@dataclass
class Scene:
    name: str
    room_type: str
    seed: int
    bounds: Rect
    notch: Rect | None
    structure: list[Part]  # floor, ceiling, walls
    furniture: list[Furniture]
    objects: list[PlacedObject]

    def obstacles(self) -> list[Rect]:
        rects = [f.footprint for f in self.furniture] + [o.footprint for o in self.objects if o.blocks]
        return rects + ([self.notch] if self.notch else [])

    def render_parts(self) -> list[tuple[Part, int]]:
        """(part, object index or -1) for the renderer."""
        parts = [(p, -1) for p in self.structure]
        parts += [(p, -1) for f in self.furniture for p in f.parts]
        parts += [(p, k) for k, o in enumerate(self.objects) for p in o.parts]
        return parts

    def inside(self, x: float, z: float, margin: float = 0.0) -> bool:
        x0, z0, x1, z1 = self.bounds
        return x0 + margin <= x <= x1 - margin and z0 + margin <= z <= z1 - margin


# ----------------------------------------------------------------------------------- palettes
WALLS = {"kitchen": (0.90, 0.86, 0.74), "living_room": (0.82, 0.80, 0.86),
         "bedroom": (0.78, 0.84, 0.80), "bathroom": (0.78, 0.86, 0.90)}
FLOORS = {"kitchen": [(0.80, 0.80, 0.78), (0.62, 0.62, 0.60)],
          "living_room": [(0.60, 0.44, 0.30), (0.56, 0.40, 0.27)],
          "bedroom": [(0.66, 0.52, 0.38), (0.62, 0.48, 0.35)],
          "bathroom": [(0.92, 0.92, 0.94), (0.55, 0.62, 0.70)]}


# ----------------------------------------------------------------------------------- rules
# Functional zones per room type: (category, [zones in order of preference], (min, max) count,
# probability the category is present). "burner" = on a free StoveBurner, "floor:<anchor>" =
# on the floor beside that furniture, "wall" = on a wall at switch height, "table_side" = a chair
# pulled up to a table or desk.
OBJECT_RULES: dict[str, list[tuple[str, list[str], tuple[int, int], float]]] = {
    "kitchen": [
        ("Sink", ["counter"], (1, 1), 1.0), ("Fridge", ["wall_piece"], (1, 1), 1.0),
        ("StoveBurner", ["stove"], (4, 4), 1.0), ("Pot", ["burner", "counter"], (1, 1), 0.85),
        ("Pan", ["burner", "counter"], (1, 1), 0.8), ("Kettle", ["burner", "counter"], (1, 1), 0.7),
        ("Microwave", ["counter"], (1, 1), 0.85), ("CoffeeMachine", ["counter"], (1, 1), 0.8),
        ("Toaster", ["counter"], (1, 1), 0.75), ("Bowl", ["table", "counter"], (1, 2), 0.9),
        ("Plate", ["table", "counter"], (1, 2), 0.9), ("Chair", ["table_side"], (1, 3), 0.9),
        ("GarbageCan", ["floor:counter", "floor:any"], (1, 1), 0.9), ("LightSwitch", ["wall"], (1, 1), 1.0),
    ],
    "living_room": [
        ("Television", ["tv_stand"], (1, 1), 1.0), ("RemoteControl", ["coffee_table", "sofa", "tv_stand"], (1, 2), 0.9),
        ("Book", ["coffee_table", "shelf", "side_table"], (1, 3), 0.9), ("Laptop", ["coffee_table", "desk"], (1, 1), 0.6),
        ("CellPhone", ["sofa", "coffee_table"], (1, 1), 0.6), ("DeskLamp", ["side_table", "desk"], (1, 1), 0.75),
        ("FloorLamp", ["floor:sofa", "floor:any"], (1, 1), 0.8), ("Bowl", ["coffee_table"], (1, 1), 0.4),
        ("Plate", ["coffee_table"], (1, 1), 0.3), ("Chair", ["facing_tv", "table_side"], (1, 1), 0.6),
        ("GarbageCan", ["floor:any"], (1, 1), 0.6), ("LightSwitch", ["wall"], (1, 1), 1.0),
    ],
    "bedroom": [
        ("AlarmClock", ["nightstand"], (1, 1), 0.9), ("DeskLamp", ["nightstand", "desk"], (1, 2), 0.9),
        ("CellPhone", ["nightstand", "bed"], (1, 1), 0.6), ("Book", ["nightstand", "desk", "shelf", "bed"], (1, 2), 0.8),
        ("Laptop", ["desk", "bed"], (1, 1), 0.8), ("Chair", ["table_side"], (1, 1), 0.9),
        ("Television", ["dresser"], (1, 1), 0.5), ("RemoteControl", ["bed", "dresser", "nightstand"], (1, 1), 0.7),
        ("Bowl", ["desk", "dresser"], (1, 1), 0.2), ("FloorLamp", ["floor:any"], (1, 1), 0.5),
        ("GarbageCan", ["floor:desk", "floor:any"], (1, 1), 0.7), ("LightSwitch", ["wall"], (1, 1), 1.0),
    ],
    "bathroom": [
        ("Sink", ["vanity"], (1, 1), 1.0), ("CellPhone", ["vanity"], (1, 1), 0.5),
        ("GarbageCan", ["floor:toilet", "floor:vanity", "floor:any"], (1, 1), 0.9), ("LightSwitch", ["wall"], (1, 1), 1.0),
    ],
}

# Furniture per room type: (kind, (across range), (deep range), placement, probability).
# "wall" pieces stand with their back to a wall; "center" pieces stand free in the room.
FURNITURE_RULES: dict[str, list[tuple[str, tuple[float, float], tuple[float, float], str, float]]] = {
    "kitchen": [("counter", (1.4, 2.4), (0.6, 0.6), "wall", 1.0), ("stove", (0.6, 0.76), (0.6, 0.6), "beside:counter", 1.0),
                ("counter", (0.8, 1.4), (0.6, 0.6), "wall", 0.5), ("table", (0.8, 1.2), (0.7, 0.9), "center", 0.85)],
    "living_room": [("sofa", (1.6, 2.1), (0.85, 0.9), "wall", 1.0), ("tv_stand", (1.2, 1.6), (0.42, 0.48), "facing:sofa", 1.0),
                    ("coffee_table", (0.8, 1.1), (0.5, 0.6), "between", 0.9), ("side_table", (0.45, 0.5), (0.45, 0.5), "beside:sofa", 0.8),
                    ("shelf", (0.7, 0.9), (0.32, 0.36), "wall", 0.6), ("desk", (0.9, 1.2), (0.55, 0.6), "wall", 0.3)],
    "bedroom": [("bed", (1.4, 1.6), (2.0, 2.0), "wall", 1.0), ("nightstand", (0.42, 0.5), (0.38, 0.42), "beside:bed", 1.0),
                ("nightstand", (0.42, 0.5), (0.38, 0.42), "beside:bed", 0.6), ("desk", (0.9, 1.2), (0.55, 0.6), "wall", 0.8),
                ("dresser", (0.9, 1.2), (0.45, 0.5), "facing:bed", 0.7), ("shelf", (0.7, 0.9), (0.32, 0.36), "wall", 0.4)],
    "bathroom": [("vanity", (0.8, 1.2), (0.5, 0.55), "wall", 1.0), ("toilet", (0.45, 0.45), (0.7, 0.7), "wall", 1.0),
                 ("bathtub", (1.5, 1.7), (0.72, 0.76), "wall", 0.6)],
}

SIDES = {"south": 0.0, "west": 90.0, "north": 180.0, "east": 270.0}  # side -> inward yaw


class _Layout:
    """Mutable placement state while one scene is built."""

    def __init__(self, rng, bounds: Rect, notch: Rect | None):
        self.rng, self.bounds, self.notch = rng, bounds, notch
        self.occupied: list[Rect] = [notch] if notch else []
        self.furniture: list[Furniture] = []
        self.objects: list[PlacedObject] = []
        self.burners: list[tuple[float, float, float, bool]] = []  # (x, y, z, taken)

    def free(self, rect: Rect, margin: float) -> bool:
        x0, z0, x1, z1 = self.bounds
        if rect[0] < x0 - 1e-6 or rect[1] < z0 - 1e-6 or rect[2] > x1 + 1e-6 or rect[3] > z1 + 1e-6:
            return False
        return not any(_overlap(rect, o, margin) for o in self.occupied)

    def wall_pose(self, side: str, w: float, d: float, t: float) -> tuple[float, float, float]:
        x0, z0, x1, z1 = self.bounds
        yaw = SIDES[side]
        if side == "south":
            return t, z0 + d / 2, yaw
        if side == "north":
            return t, z1 - d / 2, yaw
        if side == "west":
            return x0 + d / 2, t, yaw
        return x1 - d / 2, t, yaw

    def wall_range(self, side: str, w: float) -> tuple[float, float]:
        x0, z0, x1, z1 = self.bounds
        lo, hi = (x0, x1) if side in ("south", "north") else (z0, z1)
        return lo + w / 2, hi - w / 2

    def try_wall(self, w: float, d: float, sides=None, tries: int = 40, margin: float = 0.02):
        sides = list(sides or SIDES)
        for _ in range(tries):
            side = pick(self.rng, sides)
            lo, hi = self.wall_range(side, w)
            if hi < lo:
                continue
            t = round(float(self.rng.uniform(lo, hi)), 2)
            cx, cz, yaw = self.wall_pose(side, w, d, t)
            if self.free(footprint(cx, cz, w, d, yaw), margin):
                return cx, cz, yaw, side
        return None

    def add_furniture(self, f: Furniture) -> Furniture:
        self.furniture.append(f)
        self.occupied.append(f.footprint)
        return f


def _side_of(f: Furniture) -> str:
    return {v: k for k, v in SIDES.items()}[f.yaw]


def _opposite(side: str) -> str:
    return {"south": "north", "north": "south", "west": "east", "east": "west"}[side]


def _place_furniture(L: _Layout, room_type: str) -> None:
    rng = L.rng
    for kind, wr, dr, how, prob in FURNITURE_RULES[room_type]:
        if rng.random() > prob:
            continue
        w = round(float(rng.uniform(*wr)), 2)
        d = round(float(rng.uniform(*dr)), 2)
        pose = None
        anchors = [f for f in L.furniture if how.partition(":")[2] == f.type]
        if how == "wall":
            p = L.try_wall(w, d)
            pose = p[:3] if p else None
        elif how.startswith("beside:") and anchors:
            a = anchors[0]
            side = _side_of(a)
            # Slide along the anchor's wall to just past either end (stove beside the counter run,
            # nightstands flanking the bed, the side table at the sofa's arm).
            fwd_t = a.center[0] if side in ("south", "north") else a.center[1]
            for sign in rng.permutation([-1, 1]):
                t = fwd_t + sign * (a.size[0] / 2 + w / 2 + 0.02)
                cx, cz, yaw = L.wall_pose(side, w, d, t)
                if L.free(footprint(cx, cz, w, d, yaw), 0.0):
                    pose = (cx, cz, yaw)
                    break
            if pose is None and kind == "stove":
                p = L.try_wall(w, d)
                pose = p[:3] if p else None
        elif how.startswith("facing:") and anchors:
            a = anchors[0]
            side = _opposite(_side_of(a))
            t0 = a.center[0] if side in ("south", "north") else a.center[1]
            for dt in (0.0, 0.25, -0.25, 0.5, -0.5, 0.75, -0.75):
                cx, cz, yaw = L.wall_pose(side, w, d, t0 + dt)
                if L.free(footprint(cx, cz, w, d, yaw), 0.02):
                    pose = (cx, cz, yaw)
                    break
        elif how == "between":
            sofa = [f for f in L.furniture if f.type == "sofa"]
            if sofa:
                s = sofa[0]
                gap = float(rng.uniform(0.45, 0.6))
                cx, _, cz = local_point(s.center[0], 0, s.center[1], s.yaw, 0, 0, s.size[2] / 2 + gap + d / 2)
                if L.free(footprint(cx, cz, w, d, s.yaw), 0.0):
                    pose = (cx, cz, s.yaw)
        elif how == "center":
            x0, z0, x1, z1 = L.bounds
            for _ in range(40):
                yaw = pick(rng, [0.0, 90.0])
                cx = round(float(rng.uniform(x0 + 0.9, x1 - 0.9)), 2)
                cz = round(float(rng.uniform(z0 + 0.9, z1 - 0.9)), 2)
                # Free-standing pieces keep an aisle (0.55 m) so chairs fit and the agent can pass.
                if L.free(footprint(cx, cz, w, d, yaw), 0.55):
                    pose = (cx, cz, yaw)
                    break
        if pose is not None:
            L.add_furniture(build_furniture(kind, pose[0], pose[1], w, d, pose[2], rng))


def _place_on_surface(L: _Layout, kind: str, surfaces: list[Surface], zone: str) -> PlacedObject | None:
    rng = L.rng
    w, _, d = OBJECT_SIZE[kind]
    for _ in range(30):
        s = pick(rng, surfaces)
        # Half extents in x and z of the object turned to face the surface's front.
        hx, hz = ((w, d) if round(s.yaw) % 180 == 0 else (d, w))
        hx, hz = hx / 2 + 0.01, hz / 2 + 0.01
        x0, z0, x1, z1 = s.rect
        if x1 - x0 < 2 * hx or z1 - z0 < 2 * hz:
            continue
        x = round(float(rng.uniform(x0 + hx, x1 - hx)), 3)
        z = round(float(rng.uniform(z0 + hz, z1 - hz)), 3)
        r = (x - hx, z - hz, x + hx, z + hz)
        if any(_overlap(r, u, 0.02) for u in s.used):
            continue
        # Objects face the front of their furniture (boxes stay axis-aligned: footprints are exact).
        obj = build_object(kind, x, s.height, z, s.yaw, rng, zone)
        s.used.append(r)
        return obj
    return None


def _place_object(L: _Layout, kind: str, zones: list[str]) -> PlacedObject | None:
    rng = L.rng
    for zone in zones:
        if zone == "burner":
            free = [i for i, b in enumerate(L.burners) if not b[3]]
            if free:
                i = pick(rng, free)
                x, y, z, _ = L.burners[i]
                L.burners[i] = (x, y, z, True)
                return build_object(kind, x, y + 0.015, z, 0.0, rng, "burner")
        elif zone == "stove":
            return None  # burners are made with the stove
        elif zone == "wall_piece":
            w, _, d = OBJECT_SIZE[kind]
            p = L.try_wall(w, d)
            if p:
                cx, cz, yaw, _ = p
                o = build_object(kind, cx, 0.0, cz, yaw, rng, "floor")
                L.occupied.append(o.footprint)
                return o
        elif zone == "wall":
            o = _place_on_wall(L, kind)
            if o:
                return o
        elif zone.startswith("floor:"):
            o = _place_on_floor(L, kind, zone.partition(":")[2])
            if o:
                return o
        elif zone in ("table_side", "facing_tv"):
            o = _place_chair(L, kind, zone)
            if o:
                return o
        else:
            surfaces = [s for f in L.furniture for s in f.surfaces if s.zone == zone]
            # The sink goes into the first (main) counter run, away from the stove.
            if surfaces:
                o = _place_on_surface(L, kind, surfaces, zone)
                if o:
                    return o
    return None


def _place_on_wall(L: _Layout, kind: str) -> PlacedObject | None:
    rng = L.rng
    w, h, d = OBJECT_SIZE[kind]
    for _ in range(40):
        side = pick(rng, list(SIDES))
        lo, hi = L.wall_range(side, 0.4)
        t = round(float(rng.uniform(lo, hi)), 2)
        cx, cz, yaw = L.wall_pose(side, w, d, t)
        strip = footprint(cx, cz, 0.3, 0.6, yaw)
        # Not behind tall furniture, not on the notch's far side.
        tall = [f.footprint for f in L.furniture if f.size[1] > 1.0] + [o.footprint for o in L.objects if o.size[1] > 1.0]
        if L.notch and _overlap(strip, L.notch):
            continue
        if any(_overlap(strip, r) for r in tall):
            continue
        return build_object(kind, cx, 1.25, cz, yaw, rng, "wall")
    return None


def _place_on_floor(L: _Layout, kind: str, anchor: str) -> PlacedObject | None:
    rng = L.rng
    w, _, d = OBJECT_SIZE[kind]
    cands = [f for f in L.furniture if f.type == anchor] if anchor != "any" else []
    for _ in range(40):
        if cands:
            a = pick(rng, cands)
            side = _side_of(a) if a.yaw in SIDES.values() else None
            if side is None:
                break
            fwd_t = a.center[0] if side in ("south", "north") else a.center[1]
            sign = pick(rng, [-1, 1])
            t = fwd_t + sign * (a.size[0] / 2 + w / 2 + float(rng.uniform(0.03, 0.15)))
            cx, cz, _ = L.wall_pose(side, w, d, t)
        else:
            x0, z0, x1, z1 = L.bounds
            corner = int(rng.integers(4))
            cx = x0 + w / 2 + 0.05 if corner % 2 == 0 else x1 - w / 2 - 0.05
            cz = z0 + d / 2 + 0.05 if corner < 2 else z1 - d / 2 - 0.05
            cx += float(rng.uniform(0, 0.6)) * (1 if corner % 2 == 0 else -1)
        r = (cx - w / 2, cz - d / 2, cx + w / 2, cz + d / 2)
        if L.free(r, 0.02):
            o = build_object(kind, round(cx, 2), 0.0, round(cz, 2), 0.0, rng, f"floor:{anchor}")
            L.occupied.append(o.footprint)
            return o
    return None


def _place_chair(L: _Layout, kind: str, zone: str) -> PlacedObject | None:
    rng = L.rng
    w, _, d = OBJECT_SIZE[kind]
    if zone == "table_side":
        tables = [f for f in L.furniture if f.type in ("table", "desk")]
        for _ in range(20):
            if not tables:
                return None
            t = pick(rng, tables)
            # A chair faces the table from one of its sides (a desk only from its front).
            yaws = [t.yaw] if t.type == "desk" else [0.0, 90.0, 180.0, 270.0]
            yaw = pick(rng, yaws)
            back = (yaw + 180) % 360
            fx, fz = t.footprint[0], t.footprint[1]
            ex, ez = t.footprint[2] - fx, t.footprint[3] - fz
            reach = (ez if round(yaw) % 180 == 0 else ex) / 2 + d / 2 - 0.12
            cx, _, cz = local_point(t.center[0], 0, t.center[1], back, float(rng.uniform(-0.1, 0.1)), 0, reach)
            r = footprint(cx, cz, w, d, yaw)
            if L.free(r, 0.0) or _only_overlaps(L, r, t.footprint):
                o = build_object(kind, round(cx, 2), 0.0, round(cz, 2), yaw, rng, f"{t.type}_side")
                L.occupied.append(o.footprint)
                return o
    else:  # an armchair facing the television
        tvs = [f for f in L.furniture if f.type == "tv_stand"]
        if not tvs:
            return None
        tv = tvs[0]
        for _ in range(20):
            dist = float(rng.uniform(1.6, 2.4))
            cx, _, cz = local_point(tv.center[0], 0, tv.center[1], tv.yaw, float(rng.uniform(-1.2, 1.2)), 0, dist)
            yaw = (tv.yaw + 180) % 360
            r = footprint(cx, cz, w, d, yaw)
            if L.free(r, 0.3):
                o = build_object(kind, round(cx, 2), 0.0, round(cz, 2), yaw, rng, "facing_tv")
                L.occupied.append(o.footprint)
                return o
    return None


def _only_overlaps(L: _Layout, r: Rect, allowed: Rect) -> bool:
    """A chair tucked partly under its table overlaps only that table."""
    x0, z0, x1, z1 = L.bounds
    if r[0] < x0 or r[1] < z0 or r[2] > x1 or r[3] > z1:
        return False
    return all(o == allowed or not _overlap(r, o) for o in L.occupied)


def _structure(bounds: Rect, notch: Rect | None, room_type: str, rng) -> list[Part]:
    x0, z0, x1, z1 = bounds
    wall_c = tuple(np.clip(np.asarray(WALLS[room_type]) + rng.uniform(-0.04, 0.04, 3), 0, 1))
    t, h = WALL_THICKNESS, WALL_HEIGHT
    parts = floor_tiles(x0, z0, x1, z1, 0.5 if room_type in ("kitchen", "bathroom") else 0.25,
                        FLOORS[room_type])
    ceiling = np.array([[x0, h, z0], [x0, h, z1], [x1, h, z1], [x1, h, z0]], dtype=np.float64)
    parts.append(Part([ceiling], (0.95, 0.95, 0.95), facing=(0.0, -1.0, 0.0)))
    cx, cz, wx, wz = (x0 + x1) / 2, (z0 + z1) / 2, x1 - x0, z1 - z0
    parts += [box((cx, h / 2, z0 - t / 2), (wx + 2 * t, h, t), wall_c),
              box((cx, h / 2, z1 + t / 2), (wx + 2 * t, h, t), wall_c),
              box((x0 - t / 2, h / 2, cz), (t, h, wz), wall_c),
              box((x1 + t / 2, h / 2, cz), (t, h, wz), wall_c)]
    # Skirting boards: a darker strip at the wall foot separates walls from floor.
    skirt = tuple(c * 0.7 for c in wall_c)
    parts += [box((cx, 0.04, z0 + 0.005), (wx, 0.08, 0.01), skirt), box((cx, 0.04, z1 - 0.005), (wx, 0.08, 0.01), skirt),
              box((x0 + 0.005, 0.04, cz), (0.01, 0.08, wz), skirt), box((x1 - 0.005, 0.04, cz), (0.01, 0.08, wz), skirt)]
    if notch:
        nx0, nz0, nx1, nz1 = notch
        parts.append(box(((nx0 + nx1) / 2, h / 2, (nz0 + nz1) / 2), (nx1 - nx0, h, nz1 - nz0), wall_c))
    return parts


def make_scene(name: str, room_type: str, seed: int, categories: tuple[str, ...],
               room_size: tuple[float, float] | None = None) -> Scene:
    """Build one scene's geometry: room, furniture by room type, objects by functional zone.

    Only categories in ``categories`` (the vocabulary's list for this room type) are placed.
    """
    if room_type not in FURNITURE_RULES:
        raise ValueError(f"room_type must be one of {sorted(FURNITURE_RULES)}, got {room_type!r}")
    lo, hi = room_size or DEFAULT_ROOM_SIZE[room_type]
    if not (1.5 <= lo <= hi):
        raise ValueError(f"room_size must be (min, max) with 1.5 <= min <= max metres, got {room_size}")
    rng = np.random.default_rng(seed)
    snap = lambda v: round(v / GRID) * GRID  # noqa: E731
    wx = snap(float(rng.uniform(lo, hi)))
    wz = snap(float(rng.uniform(lo, hi)))
    # Room corner on the 0.25 m grid, around the origin (AI2-THOR scenes have negative coordinates).
    x0 = snap(-wx / 2 + float(rng.uniform(-1, 1)))
    z0 = snap(-wz / 2 + float(rng.uniform(-1, 1)))
    bounds = (x0, z0, x0 + wx, z0 + wz)
    notch = None
    if min(wx, wz) >= 4.0 and rng.random() < 0.35:  # L-shaped room: cut one corner out
        nw, nd = snap(float(rng.uniform(1.0, wx / 2.5))), snap(float(rng.uniform(1.0, wz / 2.5)))
        cx, cz = int(rng.integers(2)), int(rng.integers(2))
        nx0 = bounds[0] if cx == 0 else bounds[2] - nw
        nz0 = bounds[1] if cz == 0 else bounds[3] - nd
        notch = (nx0, nz0, nx0 + nw, nz0 + nd)
    L = _Layout(rng, bounds, notch)
    _place_furniture(L, room_type)
    for f in L.furniture:
        if f.type == "stove":  # four burners in a 2x2 pattern on the stove top
            for a in (-0.14, 0.14):
                for dd in (-0.13, 0.13):
                    x, y, z = local_point(f.center[0], 0.9, f.center[1], f.yaw, a * f.size[0] / 0.6, 0, dd)
                    L.burners.append((round(x, 3), y, round(z, 3), False))
    allowed = set(categories)
    for kind, zones, (nmin, nmax), prob in OBJECT_RULES[room_type]:
        if kind not in allowed or rng.random() > prob:
            continue
        if kind == "StoveBurner":
            for i, (x, y, z, _) in enumerate(L.burners):
                L.objects.append(build_object("StoveBurner", x, y, z, 0.0, rng, "stove"))
            continue
        for _ in range(int(rng.integers(nmin, nmax + 1))):
            o = _place_object(L, kind, zones)
            if o is not None:
                L.objects.append(o)
    return Scene(name, room_type, seed, bounds, notch, _structure(bounds, notch, room_type, rng),
                 L.furniture, L.objects)


def replace_object(scene: Scene, k: int, rng: np.random.Generator) -> bool:
    """Move object ``k`` to another slot of its zone (used when it is visible from nowhere).

    Only objects on surfaces and walls move (moving floor objects would change the grid); returns
    whether it moved.
    """
    o = scene.objects[k]
    if o.blocks or o.object_type == "StoveBurner":
        return False
    L = _Layout(rng, scene.bounds, scene.notch)
    L.furniture = scene.furniture
    L.objects = [x for i, x in enumerate(scene.objects) if i != k]
    L.occupied = [r for r in scene.obstacles()]
    for kind, zones, _, _ in OBJECT_RULES[scene.room_type]:
        if kind == o.object_type:
            zones = ["wall"] if o.zone == "wall" else [z for z in zones if z not in ("burner",)]
            new = _place_object(L, kind, zones)
            if new is not None:
                scene.objects[k] = new
                return True
    return False
