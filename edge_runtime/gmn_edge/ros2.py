"""Optional ROS 2 adapter (imported only for ``--actuator ros2`` / ``--camera ros2``; needs
``rclpy``, ``std_msgs``, ``geometry_msgs``, ``sensor_msgs`` from a ROS 2 installation).

Topics (namespace ``/gmn`` by default, ``--actuator ros2:/my_ns`` to change it):

==========================  =========================  ==============================================
topic                       type                       content
==========================  =========================  ==============================================
``<ns>/action``             std_msgs/String            the command JSON (as the stdout sink prints)
``<ns>/cmd_vel``            geometry_msgs/Twist        the velocity form; published once per command,
                                                       a zero Twist after ``duration_s`` and on stop
``<ns>/camera_pitch``       std_msgs/Float64           camera pitch in degrees (+ = down) after LookUp/Down
``/camera/image_raw``       sensor_msgs/Image          image in (``--camera ros2[:topic]``), rgb8/bgr8
==========================  =========================  ==============================================

The base driver is expected either to execute ``<ns>/action`` primitives (0.25 m, 45°, 30°) or to
follow ``<ns>/cmd_vel``; remap ``<ns>/cmd_vel`` to ``/cmd_vel`` in the launch file for the latter.
Not exercised by the test suite (no ROS 2 here); its logic is the same command dicts as the
other sinks.
"""

from __future__ import annotations

import json
import threading
import time
from typing import Optional

import numpy as np

from gmn_edge.actuators import Sink
from gmn_edge.faults import ActuatorFault, CameraFault


def _node(name: str):
    try:
        import rclpy
    except ImportError:
        raise ValueError("the ros2 adapter needs rclpy: source a ROS 2 installation (e.g. /opt/ros/humble/setup.bash)") from None
    if not rclpy.ok():
        rclpy.init()
    return rclpy.create_node(name)


class Ros2Sink(Sink):
    def __init__(self, namespace: Optional[str] = None) -> None:
        from geometry_msgs.msg import Twist
        from std_msgs.msg import Float64, String

        ns = (namespace or "/gmn").rstrip("/")
        self._Twist, self._Float64, self._String = Twist, Float64, String
        self.node = _node("gmn_edge_actuator")
        self.action_pub = self.node.create_publisher(String, f"{ns}/action", 10)
        self.twist_pub = self.node.create_publisher(Twist, f"{ns}/cmd_vel", 10)
        self.pitch_pub = self.node.create_publisher(Float64, f"{ns}/camera_pitch", 10)

    def _twist(self, linear_x: float, angular_z: float):
        t = self._Twist()
        t.linear.x, t.angular.z = float(linear_x), float(angular_z)
        return t

    def send(self, cmd: dict) -> None:
        try:
            msg = self._String()
            msg.data = json.dumps(cmd)
            self.action_pub.publish(msg)
            v = cmd["velocity"]
            self.twist_pub.publish(self._twist(v["linear_x"], v["angular_z"]))
            if v["duration_s"] > 0:
                time.sleep(v["duration_s"])  # constant twist for the primitive's duration, then zero
                self.twist_pub.publish(self._twist(0.0, 0.0))
            if cmd["primitive"].get("type") == "pitch":
                p = self._Float64()
                p.data = float(cmd["primitive"]["camera_pitch_deg"])
                self.pitch_pub.publish(p)
        except Exception as e:  # noqa: BLE001
            raise ActuatorFault(f"ros2: {e}") from None

    def close(self) -> None:
        self.node.destroy_node()


class Ros2Camera:
    """``--camera ros2[:topic]``: the newest sensor_msgs/Image, same interface as FrameSource (live)."""

    live = True

    def __init__(self, topic: Optional[str] = None) -> None:
        from sensor_msgs.msg import Image

        self.spec = topic or "/camera/image_raw"
        self.node = _node("gmn_edge_camera")
        self._latest = None
        self._cond = threading.Condition()
        self.frames_delivered = 0
        self.node.create_subscription(Image, self.spec, self._on_image, 1)
        self._spin = threading.Thread(target=self._spin_forever, daemon=True)

    def _spin_forever(self) -> None:
        import rclpy

        rclpy.spin(self.node)

    def _on_image(self, msg) -> None:
        img = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.width, -1)[..., :3]
        if msg.encoding.lower().startswith("bgr"):
            img = img[..., ::-1]
        with self._cond:
            self._latest = (time.monotonic(), np.ascontiguousarray(img))
            self._cond.notify_all()

    def open(self) -> "Ros2Camera":
        self._spin.start()
        return self

    def read(self, timeout: float, newer_than: Optional[float] = None) -> np.ndarray:
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._latest is None or (newer_than is not None and self._latest[0] <= newer_than):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise CameraFault(f"ros2 {self.spec}: no image for {timeout:.1f} s after {self.frames_delivered} frames")
                self._cond.wait(left)
            self.frames_delivered += 1
            return self._latest[1]

    def close(self) -> None:
        self.node.destroy_node()
