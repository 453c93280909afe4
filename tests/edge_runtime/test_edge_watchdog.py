"""Safety: every fault sends a stop first, says what happened, exits non-zero, never hangs."""

from __future__ import annotations

import io
import json
import threading
import time

import numpy as np
import pytest

from gmn_edge.actuators import StdoutSink
from gmn_edge.camera import FrameSource
from gmn_edge.cli import main
from gmn_edge.faults import EXIT_CAMERA, CameraFault, ModelFault, StepOverrun
from gmn_edge.loop import LoopConfig, Watchdog, run_episode
from gmn_edge.motion import MotionConfig, MotionState

ACTIONS = ["MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown", "Done"]


class RecordingSink:
    def __init__(self):
        self.sent = []

    def send(self, cmd):
        self.sent.append(cmd)

    def stop(self, reason, step=None):
        self.sent.append({"action": "Stop", "reason": reason})
        return True


class ScriptedPolicy:
    """Chooses the scripted actions in order (a stand-in to test the loop's logic alone)."""

    def __init__(self, script):
        self.script = list(script)
        self.t = 0

    def initial_state(self, batch=1):
        return {}

    def step(self, obs, state):
        logits = np.full((1, 6), -5.0, np.float32)
        logits[0, self.script[min(self.t, len(self.script) - 1)]] = 5.0
        self.t += 1
        return logits, np.zeros(1, np.float32), state

    def with_action(self, state, action):
        return state


class ListSource:
    def __init__(self, n, perceive_error_at=None):
        self.n, self.i, self.err = n, 0, perceive_error_at

    def read(self, timeout, newer_than=None):
        if self.i >= self.n:
            raise CameraFault("fake camera: no frame")
        self.i += 1
        return self.i

    def perceive(self, frame):
        if self.err is not None and frame == self.err:
            raise RuntimeError("onnxruntime exploded")
        return {}


def episode(policy, source, sink, **cfg):
    return run_episode(policy, source, sink, 0, ACTIONS, 5, MotionState(MotionConfig()), LoopConfig(**cfg))


def test_camera_dies_mid_run_sends_stop_and_exits_nonzero(model_dir, short_video, capsys):
    code = main(["run", "--model", str(model_dir), "--camera", str(short_video), "--actuator", "stdout",
                 "--target", "Fridge", "--max-steps", "50", "--quiet"])
    captured = capsys.readouterr()
    lines = [json.loads(line) for line in captured.out.splitlines()]
    assert code == EXIT_CAMERA
    assert lines[-1]["action"] == "Stop" and lines[-1]["reason"].startswith("camera:")
    assert "stopped delivering frames" in captured.err and "robot stopped" in captured.err
    moves = [m for m in lines if m["action"] != "Stop"]
    if not any(m["action"] == "Done" for m in moves):  # a Done would have ended the episode earlier
        assert len(moves) == 4  # one command per delivered frame, then the fault


def test_hanging_camera_times_out_and_the_loop_stops(monkeypatch, frames_dir):
    def frames(self):  # two frames, then a driver call that never returns
        yield np.zeros((8, 8, 3), np.uint8)
        yield np.zeros((8, 8, 3), np.uint8)
        threading.Event().wait()

    monkeypatch.setattr(FrameSource, "_frames", frames)
    source = FrameSource(str(frames_dir)).open()

    class Cam:
        read = source.read

        def perceive(self, frame):
            return {}

    sink = RecordingSink()
    t0 = time.monotonic()
    with pytest.raises(CameraFault, match="no frame for 0.3 s after 2 frames"):
        episode(ScriptedPolicy([0]), Cam(), sink, frame_timeout_s=0.3, max_steps=10)
    assert time.monotonic() - t0 < 5.0
    assert [c["action"] for c in sink.sent] == ["MoveAhead", "MoveAhead", "Stop"]
    source.close()


def test_model_failure_sends_stop():
    sink = RecordingSink()
    with pytest.raises(ModelFault, match="onnxruntime exploded"):
        episode(ScriptedPolicy([1]), ListSource(10, perceive_error_at=3), sink)
    assert [c["action"] for c in sink.sent] == ["RotateLeft", "RotateLeft", "Stop"]
    assert sink.sent[-1]["reason"].startswith("model:")


def test_step_overrun_sends_stop_instead_of_the_action():
    sink = RecordingSink()
    with pytest.raises(StepOverrun, match="budget"):
        episode(ScriptedPolicy([0]), ListSource(10), sink, step_budget_s=1e-9)
    assert [c["action"] for c in sink.sent] == ["Stop"]


def test_done_ends_the_episode_and_stops_the_robot():
    sink = RecordingSink()
    result = episode(ScriptedPolicy([0, 4, 5, 0]), ListSource(10), sink)
    assert result.outcome == "done" and result.actions == [0, 4, 5]
    assert [c["action"] for c in sink.sent] == ["MoveAhead", "LookDown", "Done", "Stop"]
    assert sink.sent[-1]["reason"] == "done" and sink.sent[2]["primitive"] == {"type": "stop"}


def test_step_limit_stops_the_robot():
    sink = RecordingSink()
    result = episode(ScriptedPolicy([2]), ListSource(10), sink, max_steps=3)
    assert result.outcome == "step_limit" and sink.sent[-1] == {"action": "Stop", "reason": "step_limit"}


def test_hard_watchdog_sends_stop_when_the_loop_stalls():
    sink = RecordingSink()
    fired = threading.Event()
    dog = Watchdog(0.2, sink, on_fire=lambda reason: fired.set()).start()
    assert fired.wait(3.0)
    dog.close()
    assert sink.sent[-1]["action"] == "Stop" and "no progress" in sink.sent[-1]["reason"]


def test_motion_primitives_and_pitch_clamp():
    m = MotionState(MotionConfig())
    assert m.primitive("MoveAhead")[0] == {"type": "move", "distance_m": 0.25}
    assert m.primitive("RotateLeft")[0] == {"type": "rotate", "angle_deg": 45.0}
    assert m.primitive("RotateRight")[1]["angular_z"] < 0
    assert m.primitive("LookUp")[0]["angle_deg"] == 0.0  # already level: no-op, as in the benchmark
    assert m.primitive("LookDown")[0] == {"type": "pitch", "angle_deg": 30.0, "camera_pitch_deg": 30.0}
    assert m.primitive("LookDown")[0]["angle_deg"] == 0.0  # lowest pitch reached


def test_stdout_sink_writes_json_lines():
    buf = io.StringIO()
    sink = StdoutSink(buf)
    sink.send({"action": "MoveAhead"})
    assert sink.stop("test") is True
    assert [json.loads(x)["action"] for x in buf.getvalue().splitlines()] == ["MoveAhead", "Stop"]


def test_live_camera_returns_a_frame_taken_after_the_motion(monkeypatch, frames_dir):
    def frames(self):  # a 100 Hz camera whose pixel value counts frames
        for i in range(1000):
            if self._stop.is_set():
                return
            time.sleep(0.01)
            yield np.full((4, 4, 3), i % 256, np.uint8)

    monkeypatch.setattr(FrameSource, "_frames", frames)
    source = FrameSource(str(frames_dir))
    source.live = True  # behave like a camera index: keep only the newest frame
    source.open()
    try:
        first = int(source.read(1.0)[0, 0, 0])
        time.sleep(0.05)  # the robot moves; the camera keeps capturing
        later = int(source.read(1.0, newer_than=time.monotonic())[0, 0, 0])
        assert later > first + 3  # stale frames from before the motion were skipped
    finally:
        source.close()


def test_actuator_failure_is_a_fault_and_the_stop_is_still_attempted(capsys):
    class Closed(io.StringIO):
        def write(self, s):
            raise OSError("broken pipe")

    from gmn_edge.faults import ActuatorFault

    sink = StdoutSink(Closed())
    with pytest.raises(ActuatorFault, match="broken pipe"):
        episode(ScriptedPolicy([0]), ListSource(10), sink)
    assert "could not send stop" in capsys.readouterr().err  # said so, did not raise or hang


class FixedLogitsPolicy:
    """Always the same logits (to test action sampling)."""

    def __init__(self, logits):
        self.logits = np.asarray(logits, np.float32)[None]

    def initial_state(self, batch=1):
        return {}

    def step(self, obs, state):
        return self.logits, np.zeros(1, np.float32), state

    def with_action(self, state, action):
        return state


def test_sampled_actions_follow_the_softmax_and_repeat_with_the_seed():
    from gmn_edge.loop import sample_action

    logits = [2.0, 1.0, 1.0, 0.0, 0.0, -30.0]  # Done practically never: the episode runs to its limit
    p = np.exp(logits) / np.exp(logits).sum()
    counts = np.bincount([sample_action(np.array(logits), np.random.default_rng([7, i])) for i in range(4000)], minlength=6)
    assert np.abs(counts / 4000 - p).max() < 0.03 and counts[5] == 0

    runs = [episode(FixedLogitsPolicy(logits), ListSource(60), RecordingSink(), max_steps=50).actions]
    runs += [run_episode(FixedLogitsPolicy(logits), ListSource(60), RecordingSink(), 0, ACTIONS, 5,
                         MotionState(MotionConfig()), LoopConfig(max_steps=50), rng=np.random.default_rng(s)).actions
             for s in (3, 3, 4)]
    greedy, a, b, c = runs
    assert greedy == [0] * 50  # no rng: argmax
    assert a == b and a != c and len(set(a)) > 2  # seeded, reproducible, really sampled


def test_the_sampled_done_offset_moves_only_the_done_logit():
    from gmn_edge.loop import sample_action

    logits = np.array([1.0, 0.5, 0.0, 0.0, 0.0, 1.5])
    kept = logits.copy()
    shifted = logits.copy()
    shifted[5] -= 2.0
    p = np.exp(shifted) / np.exp(shifted).sum()
    counts = np.bincount([sample_action(logits, np.random.default_rng([7, i]), 5, -2.0) for i in range(4000)], minlength=6)
    assert np.abs(counts / 4000 - p).max() < 0.03  # softmax of the shifted logits, Done 0.44 -> 0.10
    assert np.array_equal(logits, kept)  # the caller's logits are not changed
    plain = [sample_action(logits, np.random.default_rng(i)) for i in range(50)]
    assert plain == [sample_action(logits, np.random.default_rng(i), 5, 0.0) for i in range(50)]  # 0: the same draws
    # In the loop: a large offset keeps a Done-heavy policy from stopping; greedy ignores it.
    heavy = [0.0, 0.0, 0.0, 0.0, 0.0, 3.0]
    loop = lambda **kw: run_episode(FixedLogitsPolicy(heavy), ListSource(60), RecordingSink(), 0, ACTIONS, 5,  # noqa: E731
                                    MotionState(MotionConfig()), LoopConfig(max_steps=40), **kw)
    assert loop(rng=np.random.default_rng(1)).outcome == "done"
    never = loop(rng=np.random.default_rng(1), done_offset=-50.0)
    assert never.outcome == "step_limit" and 5 not in never.actions
    assert loop(done_offset=-50.0).actions == [5]  # no rng: argmax, the offset is not applied


def test_the_sampling_temperature_scales_every_logit():
    from gmn_edge.loop import sample_action

    logits = np.array([1.0, 0.5, 0.0, 0.0, 0.0, 1.5])
    kept = logits.copy()
    p = np.exp(logits / 0.4) / np.exp(logits / 0.4).sum()
    counts = np.bincount([sample_action(logits, np.random.default_rng([3, i]), 5, temperature=0.4) for i in range(4000)],
                         minlength=6)
    assert np.abs(counts / 4000 - p).max() < 0.03  # softmax(z / 0.4): Done 0.44 -> 0.74
    assert np.array_equal(logits, kept)  # the caller's logits are not changed
    plain = [sample_action(logits, np.random.default_rng(i)) for i in range(50)]
    assert plain == [sample_action(logits, np.random.default_rng(i), 5, 0.0, 1.0) for i in range(50)]  # 1: the same draws
    # In the loop: a temperature near 0 draws the argmax every step; without rng it is not applied.
    policy = lambda: FixedLogitsPolicy([0.2, 0.1, 0.0, 0.0, 0.0, 0.15])  # noqa: E731 - MoveAhead leads by a little
    loop = lambda p, **kw: run_episode(p, ListSource(60), RecordingSink(), 0, ACTIONS, 5,  # noqa: E731
                                       MotionState(MotionConfig()), LoopConfig(max_steps=30), **kw)
    cold = loop(policy(), rng=np.random.default_rng(1), temperature=1e-6)
    assert cold.actions == [0] * 30 and cold.outcome == "step_limit"
    warm = loop(policy(), rng=np.random.default_rng(1))
    assert len(set(warm.actions)) > 1 and warm.actions != cold.actions  # at 1 it really samples
    assert loop(policy(), temperature=1e-6).actions == [0] * 30  # no rng: argmax
