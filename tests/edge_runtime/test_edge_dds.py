"""The dds adapter: ROS 2 topics over plain DDS, with real DDS traffic on loopback.

conftest.py pins every DDS participant to 127.0.0.1 and a domain id of its own before cyclonedds is
imported; subprocesses inherit that environment. Traffic is bounded: the image publisher sends at
most MAX_FRAMES frames at 20 Hz, and every wait has a deadline."""

from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="the dds extra is not installed (pip install './edge_runtime[dds]')")

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402

from gmn_edge import dds, topics  # noqa: E402
from gmn_edge.actuators import open_sink  # noqa: E402
from gmn_edge.faults import EXIT_CAMERA, CameraFault  # noqa: E402
from gmn_edge.sink import command  # noqa: E402

MAX_FRAMES = 300  # 15 s at 20 Hz: the most any test publishes
DOMAIN = int(os.environ["ROS_DOMAIN_ID"])
ZERO = (0.0, 0.0)


def test_the_tests_are_pinned_to_loopback():
    assert 'NetworkInterface address="127.0.0.1"' in os.environ["CYCLONEDDS_URI"] and DOMAIN != 0


# -- the contract with ROS 2, without traffic ------------------------------------------------------
def test_topic_table_and_ros2_names():
    assert topics.output_topics(None) == {"action": "/gmn/action", "cmd_vel": "/gmn/cmd_vel",
                                          "camera_pitch": "/gmn/camera_pitch"}
    assert topics.output_topics("robot1/")["cmd_vel"] == topics.output_topics("/robot1")["cmd_vel"] == "/robot1/cmd_vel"
    assert topics.dds_topic_name("/gmn/cmd_vel") == "rt/gmn/cmd_vel"
    assert topics.dds_topic_name(topics.image_topic(None)) == "rt/camera/image_raw"
    names = {c.__name__: c.__idl_typename__ for c in (dds.String_, dds.Float64_, dds.Vector3_, dds.Twist_, dds.Time_,
                                                       dds.Header_, dds.Image_)}
    assert names == {"String_": "std_msgs::msg::dds_::String_", "Float64_": "std_msgs::msg::dds_::Float64_",
                     "Vector3_": "geometry_msgs::msg::dds_::Vector3_", "Twist_": "geometry_msgs::msg::dds_::Twist_",
                     "Time_": "builtin_interfaces::msg::dds_::Time_", "Header_": "std_msgs::msg::dds_::Header_",
                     "Image_": "sensor_msgs::msg::dds_::Image_"}


def test_wire_layout_is_ros2_cdr():
    """CDR carries no field names: the bytes are the contract. Expected layouts are written by hand
    from the .msg definitions (Twist = Vector3 linear, angular; Vector3 = float64 x, y, z; Image =
    Header(Time(int32 sec, uint32 nanosec), string frame_id), uint32 height, width, string encoding,
    uint8 is_bigendian, uint32 step, uint8[] data), little-endian XCDR1 after the 4-byte header."""
    twist = dds.Twist_(dds.Vector3_(0.25, 0.0, 0.0), dds.Vector3_(0.0, 0.0, -0.785)).serialize()
    assert twist == b"\x00\x01\x00\x00" + struct.pack("<6d", 0.25, 0, 0, 0, 0, -0.785)
    img = dds.Image_(dds.Header_(dds.Time_(7, 9), "cam"), 1, 2, "rgb8", 0, 6, bytes(range(6))).serialize()
    expected = (struct.pack("<iiI", 7, 9, 4) + b"cam\x00" + struct.pack("<IIi", 1, 2, 5) + b"rgb8\x00"
                + b"\x00" + b"\x00\x00" + struct.pack("<II", 6, 6) + bytes(range(6)))  # octet, pad to 4, step
    assert img == b"\x00\x01\x00\x00" + expected
    assert dds.Float64_(30.0).serialize() == b"\x00\x01\x00\x00" + struct.pack("<d", 30.0)
    assert dds.String_("{}").serialize() == b"\x00\x01\x00\x00" + struct.pack("<I", 3) + b"{}\x00"
    # the image octets travel as one bytes object (the fast path holds on this binding version)
    assert dds.IMAGE_DATA_AS_BYTES and dds.Image_.deserialize(img).data == bytes(range(6))


def test_qos_is_ros2_default_out_and_best_effort_in():
    out, image = dds.output_qos(), dds.image_qos()
    assert Policy.Reliability.Reliable(max_blocking_time=100_000_000) in out
    assert Policy.History.KeepLast(10) in out and Policy.Durability.Volatile in out
    assert Policy.Reliability.BestEffort in image and Policy.History.KeepLast(1) in image


def test_image_decoding_takes_rgb8_and_bgr8_and_refuses_the_rest():
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    assert np.array_equal(topics.image_to_rgb("rgb8", 2, 3, 9, rgb.tobytes(), "t"), rgb)
    assert np.array_equal(topics.image_to_rgb("bgr8", 2, 3, 9, rgb[..., ::-1].tobytes(), "t"), rgb)
    padded = np.zeros((2, 12), np.uint8)
    padded[:, :9] = rgb.reshape(2, 9)
    assert np.array_equal(topics.image_to_rgb("rgb8", 2, 3, 12, padded.tobytes(), "t"), rgb)  # row padding
    for enc in ("mono8", "rgba8", "16UC1", "yuv422", "bayer_rggb8"):
        with pytest.raises(CameraFault, match=f"encoding '{enc}' is not supported; publish rgb8 or bgr8"):
            topics.image_to_rgb(enc, 2, 3, 9, rgb.tobytes(), "t")
    with pytest.raises(CameraFault, match="malformed"):
        topics.image_to_rgb("rgb8", 2, 3, 9, rgb.tobytes()[:-1], "t")


# -- real DDS traffic ------------------------------------------------------------------------------
class Robot:
    """What a ROS 2 robot would run: reliable readers on ``<ns>/action``, ``cmd_vel``, ``camera_pitch``,
    on a participant of its own."""

    def __init__(self, namespace="/gmn"):
        self.dp = DomainParticipant(DOMAIN)
        qos = Qos(Policy.Reliability.Reliable(max_blocking_time=100_000_000), Policy.History.KeepAll)
        self.readers = {name: DataReader(self.dp, Topic(self.dp, topics.dds_topic_name(t), dds.MESSAGE_TYPES[name]), qos=qos)
                        for name, t in topics.output_topics(namespace).items()}
        self.got = {name: [] for name in self.readers}

    def poll(self):
        for name, reader in self.readers.items():
            for s in reader.take(N=64):
                if not isinstance(s, dds.MESSAGE_TYPES[name]):  # the writer went away (InvalidSample)
                    continue
                self.got[name].append(json.loads(s.data) if name == "action" else
                                      (s.linear.x, s.angular.z) if name == "cmd_vel" else s.data)
        return self.got

    def wait_for(self, predicate, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate(self.poll()):
                return True
            time.sleep(0.02)
        return predicate(self.poll())


class Camera:
    """A ROS 2 camera driver: sensor_msgs/Image (bgr8, 120x160) at 20 Hz, reliable like ``ros2 topic pub``,
    at most MAX_FRAMES frames; ``encoding`` can be switched while it runs."""

    def __init__(self, encoding="bgr8"):
        self.dp = DomainParticipant(DOMAIN)
        self.writer = DataWriter(self.dp, Topic(self.dp, "rt/camera/image_raw", dds.Image_),
                                 qos=Qos(Policy.Reliability.Reliable(max_blocking_time=100_000_000), Policy.History.KeepLast(1)))
        self.encoding, self.sent = encoding, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        rng = np.random.default_rng(0)
        while self.sent < MAX_FRAMES and not self._stop.wait(0.05):
            h, w = 120, 160
            encoding = self.encoding
            channels = 1 if encoding == "mono8" else 3
            data = rng.integers(0, 256, (h, w, channels), dtype=np.uint8).tobytes()
            now = time.time()
            self.writer.write(dds.Image_(dds.Header_(dds.Time_(int(now), int(now % 1 * 1e9)), "camera"), h, w,
                                         encoding, 0, w * channels, data))
            self.sent += 1

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=2.0)


def _gmn_edge(model_dir, tmp_path, *extra, motion=None):
    m = tmp_path / "motion.json"
    m.write_text(json.dumps(motion or {"linear_speed_mps": 2.5, "angular_speed_dps": 450.0}))  # 0.1 s primitives
    return subprocess.Popen([sys.executable, "-m", "gmn_edge", "run", "--model", str(model_dir), "--camera", "dds",
                             "--actuator", "dds", "--target", "Fridge", "--step-budget-ms", "60000", "--quiet",
                             "--motion", str(m), *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _expected_twists_and_pitches(actions):
    """Every moving command: its twist, then zero; a stop: one zero; a pitch command: its pitch."""
    twists = []
    for cmd in actions:
        v = cmd["velocity"]
        twists.append((v["linear_x"], v["angular_z"]))
        if v["duration_s"] > 0:
            twists.append(ZERO)
    return twists, [c["primitive"]["camera_pitch_deg"] for c in actions if c["primitive"]["type"] == "pitch"]


def _published_in_full(got):
    return bool(got["action"]) and (got["cmd_vel"], got["camera_pitch"]) == _expected_twists_and_pitches(got["action"])


def _assert_twists_follow_the_commands(got):
    twists, pitches = _expected_twists_and_pitches(got["action"])
    assert got["cmd_vel"] == twists and got["cmd_vel"][-1] == ZERO
    assert got["camera_pitch"] == pitches


def test_the_sink_publishes_commands_twists_and_stop(capsys):
    robot = Robot("/robot1")
    sink = open_sink("dds:robot1")
    try:
        assert robot.wait_for(lambda g: all(r.get_matched_publications() for r in robot.readers.values()), 5.0)
        t0 = time.monotonic()
        sink.send(command(0, "MoveAhead", 0, {"type": "move", "distance_m": 0.25},
                          {"linear_x": 0.25, "angular_z": 0.0, "duration_s": 0.2}))
        assert time.monotonic() - t0 >= 0.2  # the twist is held for duration_s before the zero
        sink.send(command(1, "LookDown", 4, {"type": "pitch", "angle_deg": 30.0, "camera_pitch_deg": 30.0},
                          {"linear_x": 0.0, "angular_z": 0.0, "duration_s": 0.0}))
        assert sink.stop("test", 2) is True
        assert robot.wait_for(lambda g: len(g["action"]) == 3, 5.0)
        qos = sink._writers["cmd_vel"].get_qos()  # what the writer really got
        assert Policy.Reliability.Reliable(max_blocking_time=100_000_000) in qos and Policy.History.KeepLast(10) in qos
    finally:
        sink.close()
    got = robot.got
    assert [c["action"] for c in got["action"]] == ["MoveAhead", "LookDown", "Stop"]
    assert got["cmd_vel"] == [(0.25, 0.0), ZERO, ZERO, ZERO] and got["camera_pitch"] == [30.0]
    _assert_twists_follow_the_commands(got)
    assert "not acknowledged" not in capsys.readouterr().err


def test_gmn_edge_run_drives_a_ros2_robot_over_dds(model_dir, tmp_path):
    robot = Robot()
    with Camera("bgr8") as cam:
        proc = _gmn_edge(model_dir, tmp_path, "--max-steps", "3")
        try:
            out, err = proc.communicate(timeout=60)
        finally:
            proc.kill()
        robot.wait_for(lambda g: g["action"] and g["action"][-1]["action"] == "Stop", 2.0)
    got = robot.got
    assert proc.returncode in (0, 1), err  # Done or the 3-step limit, not a fault
    assert out == ""  # the commands went to DDS, not stdout
    moves = [c for c in got["action"] if c["action"] != "Stop"]
    assert 1 <= len(moves) <= 3 and [c["step"] for c in moves] == list(range(len(moves)))
    assert got["action"][-1]["action"] == "Stop" and got["action"][-1]["reason"] in ("done", "step_limit")
    _assert_twists_follow_the_commands(got)
    assert "robot stopped" in err and 0 < cam.sent <= MAX_FRAMES


def test_sigterm_stops_the_robot_over_dds(model_dir, tmp_path):
    robot = Robot()
    with Camera("bgr8"):
        proc = _gmn_edge(model_dir, tmp_path, "--max-steps", "50",
                         motion={"linear_speed_mps": 2.5, "angular_speed_dps": 450.0, "settle_s": 3.0})
        try:
            assert robot.wait_for(lambda g: g["action"], 60.0), proc.stderr.read() if proc.poll() is not None else ""
            first = robot.got["action"][0]
            assert first["action"] != "Done" and first["step"] == 0
            assert robot.wait_for(_published_in_full, 10.0)  # the whole first command is out: now in the settle wait
            proc.send_signal(signal.SIGTERM)
            out, err = proc.communicate(timeout=30)
        finally:
            proc.kill()
        robot.wait_for(lambda g: g["action"][-1]["action"] == "Stop", 2.0)
    got = robot.got
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert [c["action"] for c in got["action"]] == [first["action"], "Stop"]  # nothing moved after the signal
    assert "SIGTERM" in got["action"][-1]["reason"] and "robot stopped" in err
    _assert_twists_follow_the_commands(got)


def test_a_camera_fault_stops_the_robot_over_dds(model_dir, tmp_path):
    """The camera switches to mono8 after the first command: refused by name, stop, exit 3."""
    robot = Robot()
    with Camera("bgr8") as cam:
        proc = _gmn_edge(model_dir, tmp_path, "--max-steps", "50")
        try:
            assert robot.wait_for(lambda g: g["action"], 60.0)
            cam.encoding = "mono8"
            out, err = proc.communicate(timeout=30)
        finally:
            proc.kill()
        robot.wait_for(lambda g: g["action"][-1]["action"] == "Stop", 2.0)
    got = robot.got
    assert proc.returncode == EXIT_CAMERA, err
    assert got["action"][-1]["action"] == "Stop" and got["action"][-1]["reason"].startswith("camera:")
    assert "'mono8' is not supported" in got["action"][-1]["reason"] and "robot stopped" in err
    assert all(c["action"] not in ("Done", "Stop") for c in got["action"][:-1])
    _assert_twists_follow_the_commands(got)


def test_no_image_is_a_camera_fault(model_dir, tmp_path):
    robot = Robot()
    proc = _gmn_edge(model_dir, tmp_path, "--frame-timeout-s", "0.5")  # nobody publishes
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    robot.wait_for(lambda g: g["action"], 2.0)
    assert proc.returncode == EXIT_CAMERA, err
    assert "no image for 0.5 s after 0 frames" in err and "robot stopped" in err
    assert [c["action"] for c in robot.got["action"]] == ["Stop"] and robot.got["cmd_vel"] == [ZERO]
