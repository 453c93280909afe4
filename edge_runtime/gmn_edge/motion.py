"""Discrete actions → motion primitives (the task's: 0.25 m forward, 45° turns, 30° pitch).

The defaults are the benchmark's; a robot owner overrides them with ``--motion motion.json``
(any subset of the fields below). Each command carries both forms of the same motion:

- ``primitive``: what to do — ``move`` (distance_m), ``rotate`` (angle_deg, + = left /
  counter-clockwise, ROS's yaw convention), ``pitch`` (angle_deg, + = look down, and the camera
  pitch to reach, clamped to [pitch_min_deg, pitch_max_deg]), ``stop``;
- ``velocity``: the same as a constant twist for ``duration_s`` (linear_x m/s, angular_z rad/s),
  for bases that only take velocities.

As in the benchmark, LookUp at the highest pitch and LookDown at the lowest do nothing (a
``pitch`` of 0°), and Done is a ``stop``.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Optional


@dataclass
class MotionConfig:
    forward_m: float = 0.25
    """MoveAhead distance (grid step)."""
    turn_deg: float = 45.0
    """RotateLeft / RotateRight angle."""
    pitch_deg: float = 30.0
    """LookUp / LookDown camera pitch step."""
    pitch_min_deg: float = 0.0
    """Highest camera pitch (0 = level); LookUp stops here."""
    pitch_max_deg: float = 30.0
    """Lowest camera pitch (+ = down); LookDown stops here."""
    linear_speed_mps: float = 0.25
    """Speed of the velocity form of MoveAhead."""
    angular_speed_dps: float = 45.0
    """Turn rate of the velocity form of the rotations."""
    settle_s: float = 0.0
    """Wait after each command before the next frame is taken (lets the robot finish moving)."""

    @classmethod
    def from_file(cls, path: Optional[str]) -> "MotionConfig":
        if path is None:
            return cls()
        p = Path(path)
        if not p.is_file():
            raise ValueError(f"--motion {path}: no such file")
        data = json.loads(p.read_text())
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"--motion {path}: unknown keys {unknown} (known: {sorted(known)})")
        config = cls(**data)
        if config.forward_m <= 0 or config.turn_deg <= 0 or config.pitch_deg <= 0:
            raise ValueError(f"--motion {path}: forward_m, turn_deg and pitch_deg must be > 0")
        if config.linear_speed_mps <= 0 or config.angular_speed_dps <= 0:
            raise ValueError(f"--motion {path}: speeds must be > 0")
        return config

    def to_dict(self) -> dict:
        return asdict(self)


class MotionState:
    """Turns action names into commands, tracking the camera pitch across steps."""

    def __init__(self, config: MotionConfig) -> None:
        self.config = config
        self.pitch = config.pitch_min_deg

    def primitive(self, action: str) -> tuple[dict, dict]:
        """(primitive, velocity) of ``action``."""
        c = self.config
        still = {"linear_x": 0.0, "angular_z": 0.0, "duration_s": 0.0}
        if action == "MoveAhead":
            return ({"type": "move", "distance_m": c.forward_m},
                    {"linear_x": c.linear_speed_mps, "angular_z": 0.0, "duration_s": c.forward_m / c.linear_speed_mps})
        if action in ("RotateLeft", "RotateRight"):
            sign = 1.0 if action == "RotateLeft" else -1.0
            return ({"type": "rotate", "angle_deg": sign * c.turn_deg},
                    {"linear_x": 0.0, "angular_z": sign * math.radians(c.angular_speed_dps),
                     "duration_s": c.turn_deg / c.angular_speed_dps})
        if action in ("LookUp", "LookDown"):
            step = c.pitch_deg if action == "LookDown" else -c.pitch_deg
            target = min(c.pitch_max_deg, max(c.pitch_min_deg, self.pitch + step))
            delta, self.pitch = target - self.pitch, target
            return {"type": "pitch", "angle_deg": delta, "camera_pitch_deg": target}, still
        if action in ("Done", "Stop"):
            return {"type": "stop"}, still
        raise ValueError(f"action {action!r}: expected one of MoveAhead, RotateLeft, RotateRight, LookUp, LookDown, Done")
