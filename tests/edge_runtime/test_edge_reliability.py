"""The robot gets its Stop on every way out, and is never told it stopped when it did not:
signals, a bug, a closed sink, bad frames, an unresolvable UDP host, the folder camera's end."""

from __future__ import annotations

import io
import json
import signal
import socket
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest

from gmn_edge import actuators
from gmn_edge.actuators import StdoutSink, open_sink
from gmn_edge.camera import FrameSource
from gmn_edge.cli import main
from gmn_edge.faults import EXIT_ACTUATOR, EXIT_CAMERA, EXIT_INTERNAL, EXIT_REFUSED, CameraFault
from gmn_edge.model import EdgeModel


def _run_args(model_dir, camera, *extra):
    return ["run", "--model", str(model_dir), "--camera", str(camera), "--actuator", "stdout", "--target", "Fridge",
            "--max-steps", "50", "--step-budget-ms", "60000", "--quiet", *extra]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP], ids=lambda s: s.name)
def test_a_signal_sends_stop_then_exits_128_plus_signal(model_dir, frames_dir, tmp_path, sig):
    motion = tmp_path / "motion.json"
    motion.write_text(json.dumps({"settle_s": 3.0}))  # the loop sits in its settle wait after a command
    proc = subprocess.Popen([sys.executable, "-m", "gmn_edge", *_run_args(model_dir, frames_dir, "--motion", str(motion))],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = json.loads(proc.stdout.readline())
        assert first["action"] != "Done" and first["step"] == 0
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    lines = [json.loads(x) for x in out.splitlines()]
    assert proc.returncode == 128 + sig, err
    assert lines and lines[-1]["action"] == "Stop" and sig.name in lines[-1]["reason"]
    assert all(x["action"] == "Stop" for x in lines)  # nothing moved after the signal
    assert f"signal {sig.name}" in err and "robot stopped" in err


def test_a_bug_in_the_loop_sends_stop_and_exits_internal_error(model_dir, frames_dir, monkeypatch, capsys):
    from gmn_edge.motion import MotionState

    calls = []

    def broken(self, name):
        calls.append(name)
        raise KeyError("a bug")

    monkeypatch.setattr(MotionState, "primitive", broken)
    code = main(_run_args(model_dir, frames_dir))
    cap = capsys.readouterr()
    lines = [json.loads(x) for x in cap.out.splitlines()]
    assert code == EXIT_INTERNAL and calls
    assert lines[-1]["action"] == "Stop" and "KeyError" in lines[-1]["reason"]
    assert "internal error KeyError" in cap.err and "robot stopped" in cap.err


def test_a_closed_sink_is_never_reported_as_a_stopped_robot(model_dir, frames_dir, monkeypatch, capsys):
    class Closed(io.StringIO):
        def write(self, s):
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(actuators, "open_sink", lambda spec: StdoutSink(Closed()))
    code = main(_run_args(model_dir, frames_dir))
    err = capsys.readouterr().err
    assert code == EXIT_ACTUATOR
    assert "could not send stop" in err and "THE STOP COULD NOT BE SENT" in err
    assert "robot stopped" not in err


def test_an_unresolvable_udp_host_is_refused_at_start(model_dir, frames_dir, capsys):
    with pytest.raises(ValueError, match="cannot resolve host 'no-such-robot.invalid'"):
        open_sink("udp://no-such-robot.invalid:9000")
    code = main([*_run_args(model_dir, frames_dir)[:5], "--actuator", "udp://no-such-robot.invalid:9000",
                 "--target", "Fridge"])
    cap = capsys.readouterr()
    assert code == EXIT_REFUSED and cap.out == ""
    assert "refused to start" in cap.err and "no-such-robot.invalid" in cap.err and "stopped" not in cap.err


def test_the_udp_sink_is_probed_with_a_stop_at_start():
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    receiver.settimeout(5.0)
    try:
        sink = open_sink(f"udp://localhost:{receiver.getsockname()[1]}")
        first = json.loads(receiver.recv(65536))
        sink.close()
    finally:
        receiver.close()
    assert first["action"] == "Stop" and first["reason"] == "start"


def test_frames_the_model_cannot_take_are_refused(model_dir):
    logged = []
    model = EdgeModel(model_dir, log=logged.append)
    bad = [("too small", (7, 3000, 3)), ("too small", (1, 1, 3)), ("aspect ratio", (100, 3000, 3)),
           ("aspect ratio", (600, 200, 3)), ("grayscale", (120, 160)), ("grayscale", (120, 160, 1))]
    for what, shape in bad:
        frame = np.zeros(shape, np.uint8)
        with pytest.raises(CameraFault, match=what):
            model.perceive(frame)
    with pytest.raises(CameraFault, match="8-bit"):
        model.perceive(np.zeros((120, 160, 3), np.uint16))
    assert not logged
    for _ in range(2):  # 4:3 into a square input: resized, with one warning
        obs = model.perceive(np.zeros((480, 640, 3), np.uint8))
    assert obs["resnet"].shape == (1, 512, 7, 7)
    assert len(logged) == 1 and "aspect ratio" in logged[0]


def test_a_grayscale_camera_stops_the_robot_with_a_camera_fault(model_dir, tmp_path, capsys):
    rng = np.random.default_rng(0)
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"{i}.png"), rng.integers(0, 256, (120, 160), dtype=np.uint8))  # 1 channel
    code = main(_run_args(model_dir, tmp_path))
    cap = capsys.readouterr()
    lines = [json.loads(x) for x in cap.out.splitlines()]
    assert code == EXIT_CAMERA
    assert [x["action"] for x in lines] == ["Stop"] and "grayscale" in lines[0]["reason"]


def test_the_folder_camera_reports_its_end_even_when_the_reader_is_slow(frames_dir):
    source = FrameSource(str(frames_dir)).open()  # 6 frames, a queue of 4
    try:
        for _ in range(2):
            source.read(5.0)
        time.sleep(1.5)  # the producer has put its last frame and waits to put the end marker
        for _ in range(4):
            source.read(5.0)
        with pytest.raises(CameraFault, match="end of stream"):
            source.read(0.5)
    finally:
        source.close()


def test_a_done_offset_without_sampling_is_refused_at_start(model_dir, frames_dir, capsys):
    code = main([*_run_args(model_dir, frames_dir), "--sample-done-offset", "-2"])
    cap = capsys.readouterr()
    assert code == EXIT_REFUSED and cap.out == ""
    assert "refused to start" in cap.err and "--sample-done-offset -2.0 needs --sample" in cap.err


@pytest.mark.parametrize("extra, says", [(["--sample-temperature", "0.4"], "--sample-temperature 0.4 needs --sample"),
                                         (["--sample", "--sample-temperature", "0"], "expected a finite number > 0")])
def test_a_temperature_that_would_not_apply_is_refused_at_start(model_dir, frames_dir, capsys, extra, says):
    code = main([*_run_args(model_dir, frames_dir), *extra])
    cap = capsys.readouterr()
    assert code == EXIT_REFUSED and cap.out == ""
    assert "refused to start" in cap.err and says in cap.err
