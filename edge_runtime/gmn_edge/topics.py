"""The ROS 2 interface of ``gmn-edge``, written once: topic names, message types, QoS, what each
command publishes, and how a ``sensor_msgs/Image`` becomes a frame. Both adapters read it — the
rclpy one (``gmn_edge.ros2``, on a machine with ROS 2) and the plain-DDS one (``gmn_edge.dds``,
``pip install 'gmn-edge[dds]'``) — so they cannot drift apart. numpy only: no ROS, no DDS here.

==========================  =========================  ==============================================
topic                       type                       content
==========================  =========================  ==============================================
``<ns>/action``             std_msgs/msg/String        the command JSON (as the stdout sink prints)
``<ns>/cmd_vel``            geometry_msgs/msg/Twist    the velocity form; published once per command,
                                                       a zero Twist after ``duration_s`` and on stop
``<ns>/camera_pitch``       std_msgs/msg/Float64       camera pitch in degrees (+ = down) after LookUp/Down
``/camera/image_raw``       sensor_msgs/msg/Image      image in (``--camera ros2|dds[:topic]``), rgb8/bgr8
==========================  =========================  ==============================================

QoS: the outputs use ROS 2's default profile (reliable, volatile, keep last 10), what
``ros2 topic echo`` and a base driver's subscription ask for. The image input is **best effort**,
keep last 1: a best-effort reader matches both reliable publishers and the best-effort
("sensor data") publishers most camera drivers use — a reliable reader would not match the latter —
and the loop only ever wants the newest frame.
"""

from __future__ import annotations

import json
import threading
import time
from typing import Callable, Optional

import numpy as np

from gmn_edge.faults import CameraFault

DEFAULT_NAMESPACE = "/gmn"
DEFAULT_IMAGE_TOPIC = "/camera/image_raw"

# output name -> ROS 2 message type (package/msg/Name)
OUTPUTS = {"action": "std_msgs/msg/String", "cmd_vel": "geometry_msgs/msg/Twist",
           "camera_pitch": "std_msgs/msg/Float64"}
IMAGE_TYPE = "sensor_msgs/msg/Image"

OUTPUT_DEPTH = 10  # ROS 2 default QoS (rmw_qos_profile_default): reliable, volatile, keep last 10
IMAGE_DEPTH = 1  # best effort, newest frame only (see the module docstring)
IMAGE_ENCODINGS = ("rgb8", "bgr8")


def output_topics(namespace: Optional[str] = None) -> dict[str, str]:
    """``{"action": "/gmn/action", ...}``: absolute ROS 2 topic names under ``namespace``
    (``/gmn`` by default; ``my_ns`` and ``/my_ns/`` both mean ``/my_ns``)."""
    ns = "/" + (namespace if namespace is not None else DEFAULT_NAMESPACE).strip("/")
    return {name: f"{ns.rstrip('/')}/{name}" for name in OUTPUTS}


def image_topic(topic: Optional[str] = None) -> str:
    return "/" + (topic or DEFAULT_IMAGE_TOPIC).strip("/")


def dds_topic_name(ros_topic: str) -> str:
    """ROS 2's name mangling: the ROS topic ``/gmn/cmd_vel`` is the DDS topic ``rt/gmn/cmd_vel``."""
    return "rt/" + ros_topic.strip("/")


def dds_type_name(ros_type: str) -> str:
    """ROS 2's DDS type name: ``geometry_msgs/msg/Twist`` -> ``geometry_msgs::msg::dds_::Twist_``."""
    package, kind, name = ros_type.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def publish_command(cmd: dict, publish: Callable[[str, object], None], sleep: Callable[[float], None] = time.sleep) -> None:
    """What one command puts on the topics, in order, through ``publish(output, value)``:
    ``action`` ← the JSON string; ``cmd_vel`` ← ``(linear_x, angular_z)``, held for ``duration_s``
    then ``(0, 0)``; ``camera_pitch`` ← degrees, after a pitch primitive. A stop has zero velocity
    and duration, so it publishes the Stop JSON and one zero Twist."""
    publish("action", json.dumps(cmd))
    v = cmd["velocity"]
    publish("cmd_vel", (float(v["linear_x"]), float(v["angular_z"])))
    if v["duration_s"] > 0:
        sleep(v["duration_s"])  # constant twist for the primitive's duration, then zero
        publish("cmd_vel", (0.0, 0.0))
    if cmd["primitive"].get("type") == "pitch":
        publish("camera_pitch", float(cmd["primitive"]["camera_pitch_deg"]))


def image_to_rgb(encoding: str, height: int, width: int, step: int, data, source: str) -> np.ndarray:
    """A ``sensor_msgs/Image`` as a uint8 (H, W, 3) RGB frame. Only rgb8 and bgr8 are taken: the
    features were learnt from 8-bit colour, and guessing other layouts (mono8, 16UC1, yuv422,
    bayer_*) would feed the policy wrong pictures — they are camera faults, naming the encoding.
    Rows may be padded (``step`` ≥ 3 · width)."""
    if encoding not in IMAGE_ENCODINGS:
        raise CameraFault(f"{source}: sensor_msgs/Image encoding {encoding!r} is not supported; "
                          f"publish {' or '.join(IMAGE_ENCODINGS)} (e.g. through image_proc / a cv_bridge conversion)")
    buf = np.frombuffer(data, np.uint8)
    if height < 1 or width < 1 or step < 3 * width or buf.size < step * height:
        raise CameraFault(f"{source}: malformed {encoding} image: {height}x{width}, step {step}, {buf.size} bytes")
    img = buf[:step * height].reshape(height, step)[:, :3 * width].reshape(height, width, 3)
    if encoding == "bgr8":
        img = img[..., ::-1]
    return np.ascontiguousarray(img)


class NewestImage:
    """The newest image message with its arrival time, handed from a subscriber thread to ``read``.

    Both camera adapters keep exactly this: ``put`` from the middleware's thread, ``fail`` when that
    thread dies, ``take`` waits for a message newer than ``newer_than`` (monotonic seconds)."""

    def __init__(self, source: str) -> None:
        self.source = source  # "ros2 /camera/image_raw": the prefix of every fault message
        self._latest: Optional[tuple[float, object]] = None
        self._error: Optional[str] = None
        self._cond = threading.Condition()

    def put(self, msg) -> None:
        with self._cond:
            self._latest = (time.monotonic(), msg)
            self._cond.notify_all()

    def fail(self, error: str) -> None:
        with self._cond:
            self._error = error
            self._cond.notify_all()

    def take(self, timeout: float, newer_than: Optional[float], delivered: int):
        """The newest message; CameraFault after ``timeout`` s without one, or once ``fail`` was called."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._latest is None or (newer_than is not None and self._latest[0] <= newer_than):
                if self._error is not None:
                    raise CameraFault(f"{self._error} after {delivered} frames")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise CameraFault(f"{self.source}: no image for {timeout:.1f} s after {delivered} frames")
                self._cond.wait(left)
            return self._latest[1]
