"""Action sinks: where the commands of the control loop go.

``--actuator`` values:

- ``stdout``: one JSON object per line on stdout (the runtime's own messages go to stderr);
- ``udp://HOST:PORT``: one JSON object per datagram (UTF-8), e.g. to a robot's motor bridge;
- ``ros2[:namespace]``: the optional ROS 2 adapter (``gmn_edge.ros2``, needs ``rclpy`` from a ROS 2
  install; imported only when asked for);
- ``dds[:namespace]``: the same ROS 2 topics over plain DDS (``gmn_edge.dds``, the ``dds`` extra:
  ``cyclonedds`` from PyPI, no ROS 2 install; imported only when asked for).

Every sink is a ``gmn_edge.sink.Sink`` (the commands it receives and ``send`` / ``stop`` /
``close`` are defined there); ``open_sink`` picks one from the ``--actuator`` value.
"""

from __future__ import annotations

import json
import socket
import sys
from typing import Optional, TextIO
from urllib.parse import urlparse

from gmn_edge.faults import ActuatorFault
from gmn_edge.sink import Sink, stop_command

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
    """One JSON command per datagram. The host is resolved once, at start (a name that does not
    resolve is refused before anything runs), and the socket is connected, so an unroutable address
    fails at start and a receiver that answers with ICMP "port unreachable" fails the next send."""

    def __init__(self, host: str, port: int) -> None:
        self.url = f"udp://{host}:{port}"
        try:
            family, kind, proto, _, address = socket.getaddrinfo(host, int(port), type=socket.SOCK_DGRAM)[0]
        except (socket.gaierror, UnicodeError, OverflowError) as e:
            raise ValueError(f"--actuator {self.url}: cannot resolve host {host!r} ({e})") from None
        self.address = address
        self.sock = socket.socket(family, kind, proto)
        self.sock.settimeout(1.0)  # send on UDP does not block long, but never forever
        try:
            self.sock.connect(address)  # no packet; fails now if there is no route to the host
        except OSError as e:
            self.sock.close()
            raise ValueError(f"--actuator {self.url} ({address[0]}): cannot reach it ({e})") from None

    def send(self, cmd: dict) -> None:
        try:
            self.sock.send(json.dumps(cmd).encode("utf-8"))
        except OSError as e:
            raise ActuatorFault(f"{self.url}: {e}") from None

    def probe(self) -> None:
        """Send a stop (reason ``start``) before the run: the robot holds still, and a sink that cannot
        send is refused at start (ValueError) instead of failing on the first action."""
        try:
            self.send(stop_command("start"))
        except ActuatorFault as e:
            self.sock.close()
            raise ValueError(f"--actuator {self.url}: the start-up stop could not be sent ({e})") from None

    def close(self) -> None:
        self.sock.close()


def open_sink(spec: str) -> Sink:
    """``stdout`` | ``udp://host:port`` | ``ros2[:ns]`` | ``dds[:ns]`` → a sink; ValueError on anything else."""
    if spec == "stdout":
        return StdoutSink()
    if spec.startswith("udp://"):
        url = urlparse(spec)
        try:
            port = url.port
        except ValueError:
            port = None
        if not url.hostname or port is None:
            raise ValueError(f"--actuator {spec!r}: expected udp://HOST:PORT")
        sink = UdpSink(url.hostname, port)
        sink.probe()
        return sink
    if spec == "ros2" or spec.startswith("ros2:"):
        from gmn_edge.ros2 import Ros2Sink  # optional: imports rclpy

        return Ros2Sink(spec.partition(":")[2] or None)
    if spec == "dds" or spec.startswith("dds:"):
        try:
            from gmn_edge.dds import DdsSink  # optional: imports cyclonedds
        except ImportError as e:
            raise ValueError(f"--actuator {spec}: {e}") from None
        return DdsSink(spec.partition(":")[2] or None)
    raise ValueError(f"--actuator {spec!r}: expected 'stdout', 'udp://HOST:PORT', 'ros2[:namespace]' or 'dds[:namespace]'")
