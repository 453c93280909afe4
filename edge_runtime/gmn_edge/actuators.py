"""Action sinks: where the commands of the control loop go.

``--actuator`` values:

- ``stdout``: one JSON object per line on stdout (the runtime's own messages go to stderr);
- ``udp://HOST:PORT``: one JSON object per datagram (UTF-8), e.g. to a robot's motor bridge;
- ``ros2``: the optional ROS 2 adapter (``gmn_edge.ros2``, needs ``rclpy`` from a ROS 2 install;
  imported only when asked for).

A command (see ``command``) is ``{"step", "action", "action_index", "primitive", "velocity",
"time"}``; a stop is ``{"step", "action": "Stop", "primitive": {"type": "stop"}, "velocity": 0s,
"reason", "time"}``. Every sink has ``send(cmd)``, ``stop(reason, step)`` and ``close()``;
``stop`` is best effort and never raises (it is what runs while handling another fault).
"""

from __future__ import annotations

import json
import socket
import sys
import time
from typing import Optional, TextIO
from urllib.parse import urlparse

from gmn_edge.faults import ActuatorFault

STOP_VELOCITY = {"linear_x": 0.0, "angular_z": 0.0, "duration_s": 0.0}


def command(step: int, action: str, action_index: int, primitive: dict, velocity: dict) -> dict:
    return {"step": step, "action": action, "action_index": action_index, "primitive": primitive,
            "velocity": velocity, "time": time.time()}


def stop_command(reason: str, step: Optional[int] = None) -> dict:
    return {"step": step, "action": "Stop", "action_index": None, "primitive": {"type": "stop"},
            "velocity": dict(STOP_VELOCITY), "reason": reason, "time": time.time()}


class Sink:
    """Base of the sinks: ``stop`` built on ``send``, swallowing errors."""

    def send(self, cmd: dict) -> None:
        raise NotImplementedError

    def stop(self, reason: str, step: Optional[int] = None) -> bool:
        try:
            self.send(stop_command(reason, step))
            return True
        except Exception as e:  # noqa: BLE001 - a stop must never raise while another fault is handled
            print(f"gmn-edge: could not send stop ({reason}): {e}", file=sys.stderr, flush=True)
            return False

    def close(self) -> None:
        pass


class StdoutSink(Sink):
    def __init__(self, stream: Optional[TextIO] = None) -> None:
        self.stream = stream or sys.stdout

    def send(self, cmd: dict) -> None:
        try:
            self.stream.write(json.dumps(cmd) + "\n")
            self.stream.flush()
        except (OSError, ValueError) as e:
            raise ActuatorFault(f"stdout: {e}") from None


class UdpSink(Sink):
    def __init__(self, host: str, port: int) -> None:
        self.address = (host, int(port))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(1.0)  # sendto on UDP does not block long, but never forever

    def send(self, cmd: dict) -> None:
        try:
            self.sock.sendto(json.dumps(cmd).encode("utf-8"), self.address)
        except OSError as e:
            raise ActuatorFault(f"udp://{self.address[0]}:{self.address[1]}: {e}") from None

    def close(self) -> None:
        self.sock.close()


def open_sink(spec: str) -> Sink:
    """``stdout`` | ``udp://host:port`` | ``ros2`` → a sink; ValueError on anything else."""
    if spec == "stdout":
        return StdoutSink()
    if spec.startswith("udp://"):
        url = urlparse(spec)
        if not url.hostname or url.port is None:
            raise ValueError(f"--actuator {spec!r}: expected udp://HOST:PORT")
        return UdpSink(url.hostname, url.port)
    if spec == "ros2" or spec.startswith("ros2:"):
        from gmn_edge.ros2 import Ros2Sink  # optional: imports rclpy

        return Ros2Sink(spec.partition(":")[2] or None)
    raise ValueError(f"--actuator {spec!r}: expected 'stdout', 'udp://HOST:PORT' or 'ros2'")
