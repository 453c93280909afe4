"""Optional ROS 2 adapter over rclpy (imported only for ``--actuator ros2`` / ``--camera ros2``;
needs ``rclpy``, ``std_msgs``, ``geometry_msgs``, ``sensor_msgs`` from a ROS 2 installation).

Topics, types, QoS and what a command publishes: ``gmn_edge.topics`` (shared with the plain-DDS
adapter ``gmn_edge.dds``, which needs no ROS 2 installation). The namespace is ``/gmn`` by default,
``--actuator ros2:/my_ns`` to change it.

The base driver is expected either to execute ``<ns>/action`` primitives (0.25 m, 45°, 30°) or to
follow ``<ns>/cmd_vel``; remap ``<ns>/cmd_vel`` to ``/cmd_vel`` in the launch file for the latter.
Not exercised by the test suite (no rclpy here); the DDS adapter's tests run the same topic table
and ``publish_command`` over real DDS traffic.
"""

from __future__ import annotations

import threading
from typing import Optional

from gmn_edge import topics
from gmn_edge.faults import ActuatorFault
from gmn_edge.sink import Sink


def _node(name: str):
    try:
        import rclpy
    except ImportError:
        raise ValueError("the ros2 adapter needs rclpy: source a ROS 2 installation (e.g. /opt/ros/humble/setup.bash), "
                         "or use the dds adapter (pip install 'gmn-edge[dds]')") from None
    if not rclpy.ok():
        rclpy.init()
    return rclpy.create_node(name)


class Ros2Sink(Sink):
    def __init__(self, namespace: Optional[str] = None) -> None:
        from geometry_msgs.msg import Twist
        from std_msgs.msg import Float64, String

        self._Twist = Twist
        self.node = _node("gmn_edge_actuator")
        msg_types = {"action": String, "cmd_vel": Twist, "camera_pitch": Float64}
        self.topics = topics.output_topics(namespace)
        self._pubs = {name: (msg_types[name], self.node.create_publisher(msg_types[name], topic, topics.OUTPUT_DEPTH))
                      for name, topic in self.topics.items()}

    def _publish(self, name: str, value) -> None:
        msg_type, pub = self._pubs[name]
        msg = msg_type()
        if name == "cmd_vel":
            msg.linear.x, msg.angular.z = value
        else:
            msg.data = value
        pub.publish(msg)

    def send(self, cmd: dict) -> None:
        try:
            topics.publish_command(cmd, self._publish)
        except Exception as e:  # noqa: BLE001
            raise ActuatorFault(f"ros2: {e}") from None

    def close(self) -> None:
        self.node.destroy_node()


class Ros2Camera:
    """``--camera ros2[:topic]``: the newest sensor_msgs/Image, same interface as FrameSource (live)."""

    live = True

    def __init__(self, topic: Optional[str] = None) -> None:
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Image

        self.spec = topics.image_topic(topic)
        self.node = _node("gmn_edge_camera")
        self._newest = topics.NewestImage(f"ros2 {self.spec}")
        self.frames_delivered = 0
        qos = QoSProfile(depth=topics.IMAGE_DEPTH, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(Image, self.spec, self._on_image, qos)
        self._spin = threading.Thread(target=self._spin_forever, daemon=True)

    def _spin_forever(self) -> None:
        import rclpy

        rclpy.spin(self.node)

    def _on_image(self, msg) -> None:
        self._newest.put(msg)

    def open(self) -> "Ros2Camera":
        self._spin.start()
        return self

    def read(self, timeout: float, newer_than: Optional[float] = None):
        msg = self._newest.take(timeout, newer_than, self.frames_delivered)
        frame = topics.image_to_rgb(msg.encoding, msg.height, msg.width, msg.step, msg.data, f"ros2 {self.spec}")
        self.frames_delivered += 1
        return frame

    def close(self) -> None:
        self.node.destroy_node()
