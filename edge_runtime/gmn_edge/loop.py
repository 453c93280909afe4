"""The control loop: frame → perception → policy step → action → actuator, with a watchdog.

One episode (``run_episode``)::

    state ← initial (sidecar)
    for t < max_steps:
        frame  ← source.read(frame_timeout, newer_than=end of the last motion)  # CameraFault
        obs    ← source.perceive(frame); obs.target ← target index               # ModelFault
        logits, value, state ← policy.step(obs, state)                           # ModelFault
        perception + policy time > step_budget                                   → StepOverrun
        a ← argmax logits (greedy) or a ~ softmax(logits) (``rng`` given); state.prev_action ← one_hot(a)
        sink.send(command(a))                                                    # ActuatorFault
        a = Done → sink.stop("done"); return "done"
    sink.stop("step_limit"); return "step_limit"

On any fault — and on any other way out: a signal (``Terminated``), KeyboardInterrupt, a bug —
the sink gets a stop *before* the exception propagates (``exception.stop_sent`` says whether it
went out); ``gmn-edge`` then prints what happened and exits with its code. A fault inside a
call that never returns (a driver stuck in C code) is covered by ``Watchdog``: a thread that,
when the loop stops kicking it, sends the stop itself and kills the process (exit 7) — the loop
can be slow, but it cannot hang the robot.

The same function drives the robot (``gmn-edge run``) and the simulator (``gmn edge-sim``): a
source is anything with ``read(timeout, newer_than)`` and ``perceive(frame)``, a sink anything with
``send`` / ``stop``.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from gmn_edge.faults import EXIT_HANG, EdgeFault, ModelFault, StepOverrun
from gmn_edge.motion import MotionState
from gmn_edge.sink import command


@dataclass
class LoopConfig:
    max_steps: int = 200
    """Episode step limit (the benchmark's evaluation limit is 100, 200 in living rooms)."""
    step_budget_s: float = 1.0
    """Perception + policy time allowed per step; more is a fault (StepOverrun)."""
    frame_timeout_s: float = 2.0
    """Longest wait for a camera frame; longer is a fault (CameraFault)."""


@dataclass
class EpisodeResult:
    outcome: str  # "done" | "step_limit"
    steps: int
    actions: list[int] = field(default_factory=list)
    compute_s: list[float] = field(default_factory=list)  # perception + policy per step
    logits: list[np.ndarray] = field(default_factory=list)


class CameraSource:
    """A frame source (camera / video / folder / ROS) + the model's perception."""

    def __init__(self, frames, model) -> None:
        self.frames, self.model = frames, model

    def read(self, timeout: float, newer_than: Optional[float] = None):
        return self.frames.read(timeout, newer_than)

    def perceive(self, frame) -> dict[str, np.ndarray]:
        return self.model.perceive(frame)


class Watchdog:
    """Kills the process (after sending a stop) when ``kick`` is not called for ``timeout_s``.

    ``on_fire`` replaces the kill in tests; by default ``os._exit(7)``, because a thread stuck in
    native code cannot be interrupted any other way."""

    def __init__(self, timeout_s: float, sink, on_fire: Optional[Callable[[str], None]] = None) -> None:
        self.timeout_s = float(timeout_s)
        self.sink = sink
        self.on_fire = on_fire
        self._last = time.monotonic()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="gmn-edge-watchdog", daemon=True)
        self.fired = False

    def start(self) -> "Watchdog":
        self._last = time.monotonic()
        self._thread.start()
        return self

    def kick(self) -> None:
        self._last = time.monotonic()

    def close(self) -> None:
        self._done.set()
        self._thread.join(timeout=1.0)

    def _watch(self) -> None:
        while not self._done.wait(min(0.05, self.timeout_s / 4)):
            if time.monotonic() - self._last > self.timeout_s:
                self.fired = True
                reason = f"watchdog: the control loop made no progress for {self.timeout_s:.1f} s"
                sent = self.sink.stop(reason)
                print(f"gmn-edge: {reason}; {stop_report(sent)}, exiting ({EXIT_HANG})", file=sys.stderr, flush=True)
                if self.on_fire is not None:
                    self.on_fire(reason)
                    return
                os._exit(EXIT_HANG)


def stop_report(sent: Optional[bool]) -> str:
    """What to say about the stop: only claim one that was sent."""
    if sent:
        return "robot stopped"
    if sent is None:
        return "no command had been sent"
    return "THE STOP COULD NOT BE SENT: the robot may still be executing its last command"


def sample_action(logits: np.ndarray, rng: np.random.Generator, done_action: Optional[int] = None,
                  done_offset: float = 0.0, temperature: float = 1.0) -> int:
    """An index drawn from softmax(logits (A,) / temperature), computed in float64; ``done_offset`` is
    added to the logit of ``done_action`` first (the stop calibration of ``gmn test``'s
    ``sample_done_offset``; the temperature is its ``sample_temperature``)."""
    z = np.asarray(logits, np.float64)
    if done_offset:
        z = z.copy()  # the caller's logits stay as the policy gave them
        z[done_action] += done_offset
    if temperature != 1.0:
        z = z / temperature  # a new array: the caller's logits stay as they were
    p = np.exp(z - z.max())
    return int(rng.choice(len(p), p=p / p.sum()))


def run_episode(policy, source, sink, target_index: int, actions: list[str], done_action: int,
                motion: MotionState, config: LoopConfig, watchdog: Optional[Watchdog] = None,
                log: Optional[Callable[[str], None]] = None, keep_logits: bool = False,
                rng: Optional[np.random.Generator] = None, done_offset: float = 0.0,
                temperature: float = 1.0) -> EpisodeResult:
    """Run one episode; returns how it ended. Sends a stop on every exit path.

    Actions are greedy (argmax) unless ``rng`` is given: then each is drawn from softmax(logits),
    the way the field evaluates its A3C agents (``gmn test`` with ``greedy: false``) — a policy
    trained briefly can be stuck when greedy (always turning) yet navigate when sampled.
    ``done_offset`` is added to the Done logit before each sampled choice (``--sample-done-offset``), which
    then draws from softmax(logits / ``temperature``) (``--sample-temperature``)."""
    state = policy.initial_state(1)
    target = np.array([target_index], np.int64)  # (1,)
    result = EpisodeResult(outcome="step_limit", steps=0)
    moved_at: Optional[float] = None
    kick = watchdog.kick if watchdog is not None else (lambda: None)
    t = 0
    try:
        for t in range(config.max_steps):
            kick()
            frame = source.read(config.frame_timeout_s, newer_than=moved_at)
            kick()
            t0 = time.perf_counter()
            try:
                obs = source.perceive(frame)
                obs["target"] = target
                logits, value, state = policy.step(obs, state)
            except EdgeFault:
                raise
            except Exception as e:  # noqa: BLE001 - any model error is a model fault
                raise ModelFault(f"step {t}: the model failed: {type(e).__name__}: {e}") from e
            compute = time.perf_counter() - t0
            if not np.all(np.isfinite(logits)):
                raise ModelFault(f"step {t}: the policy produced non-finite logits {logits.tolist()}")
            if compute > config.step_budget_s:
                raise StepOverrun(f"step {t}: perception + policy took {compute * 1e3:.1f} ms, over the "
                                  f"{config.step_budget_s * 1e3:.0f} ms budget")
            a = int(np.argmax(logits[0])) if rng is None else sample_action(logits[0], rng, done_action, done_offset,
                                                                                     temperature)
            state = policy.with_action(state, np.array([a]))
            name = actions[a]
            primitive, velocity = motion.primitive(name)
            result.actions.append(a)
            result.compute_s.append(compute)
            if keep_logits:
                result.logits.append(logits[0].copy())
            result.steps = t + 1
            if log is not None:
                log(f"step {t:4d} {name:<12} {compute * 1e3:7.1f} ms  p={float(np.exp(logits[0][a] - np.logaddexp.reduce(logits[0]))):.2f}")
            kick()
            sink.send(command(t, name, a, primitive, velocity))
            if a == done_action:
                result.outcome = "done"
                sink.stop("done", t)
                return result
            if motion.config.settle_s > 0:
                time.sleep(motion.config.settle_s)
            moved_at = time.monotonic()
        sink.stop("step_limit", t)
        return result
    except EdgeFault as fault:
        fault.stop_sent = sink.stop(f"{fault.kind}: {fault}", t)
        raise
    except BaseException as e:  # a signal (Terminated), KeyboardInterrupt, bugs: the robot still gets its stop
        detail = f": {e}" if str(e) else ""
        try:
            e.stop_sent = sink.stop(f"interrupted: {type(e).__name__}{detail}", t)
        except AttributeError:  # an exception type that takes no attributes
            pass
        raise
