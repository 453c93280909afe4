"""What the control loop sends and the interface every action sink implements.

A command (see ``command``) is ``{"step", "action", "action_index", "primitive", "velocity",
"time"}``; a stop is ``{"step", "action": "Stop", "primitive": {"type": "stop"}, "velocity": 0s,
"reason", "time"}``. Every sink has ``send(cmd)``, ``stop(reason, step)`` and ``close()``;
``stop`` is best effort and never raises (it is what runs while handling another fault); it
returns, and ``stop_sent`` keeps, whether the stop went out.

The sinks: ``gmn_edge.actuators`` (stdout, UDP, and ``open_sink``), ``gmn_edge.ros2``,
``gmn_edge.dds``; all of them import this module, none imports another sink's.
"""

from __future__ import annotations

import sys
import time
from typing import Optional


STOP_VELOCITY = {"linear_x": 0.0, "angular_z": 0.0, "duration_s": 0.0}


def command(step: int, action: str, action_index: int, primitive: dict, velocity: dict) -> dict:
    return {"step": step, "action": action, "action_index": action_index, "primitive": primitive,
            "velocity": velocity, "time": time.time()}


def stop_command(reason: str, step: Optional[int] = None) -> dict:
    return {"step": step, "action": "Stop", "action_index": None, "primitive": {"type": "stop"},
            "velocity": dict(STOP_VELOCITY), "reason": reason, "time": time.time()}


class Sink:
    """Base of the sinks: ``stop`` built on ``send``, swallowing errors; ``stop_sent`` says whether
    the last stop went out (None: none tried yet), so nobody claims a stop that was not sent."""

    stop_sent: Optional[bool] = None

    def send(self, cmd: dict) -> None:
        raise NotImplementedError

    def stop(self, reason: str, step: Optional[int] = None) -> bool:
        try:
            self.send(stop_command(reason, step))
            self.stop_sent = True
        except Exception as e:  # noqa: BLE001 - a stop must never raise while another fault is handled
            print(f"gmn-edge: could not send stop ({reason}): {e}", file=sys.stderr, flush=True)
            self.stop_sent = False
        return self.stop_sent

    def close(self) -> None:
        pass
