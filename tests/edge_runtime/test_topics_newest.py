"""The newest-image mailbox both camera adapters (rclpy and plain DDS) read through."""

import threading
import time

import pytest

from gmn_edge.faults import CameraFault
from gmn_edge.topics import NewestImage


def test_take_times_out_naming_the_source():
    box = NewestImage("dds /camera/image_raw")
    with pytest.raises(CameraFault, match=r"dds /camera/image_raw: no image for 0.1 s after 3 frames"):
        box.take(0.1, None, 3)


def test_take_returns_the_newest_and_waits_for_a_newer_one():
    box = NewestImage("ros2 /cam")
    box.put("a")
    box.put("b")
    assert box.take(0.1, None, 0) == "b"
    seen = time.monotonic()
    with pytest.raises(CameraFault, match="no image"):
        box.take(0.05, seen, 1)  # nothing newer than `seen` yet
    threading.Timer(0.05, box.put, args=("c",)).start()
    assert box.take(2.0, seen, 1) == "c"


def test_a_failed_subscriber_is_a_camera_fault_at_once():
    box = NewestImage("dds /cam")
    threading.Timer(0.05, box.fail, args=("dds /cam: RuntimeError: gone",)).start()
    t0 = time.monotonic()
    with pytest.raises(CameraFault, match=r"dds /cam: RuntimeError: gone after 7 frames"):
        box.take(5.0, None, 7)
    assert time.monotonic() - t0 < 2.0
