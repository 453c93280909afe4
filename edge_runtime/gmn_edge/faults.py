"""Faults of the control loop and the process exit code each one maps to (docs/edge_runtime.md).

Every fault makes the loop send a stop to the actuator first; then ``gmn-edge`` prints the
message on stderr and exits with the code below, so a supervisor (systemd, a ROS launch file)
can tell a camera fault from a model fault without parsing text.
"""

from __future__ import annotations

EXIT_DONE = 0  # the policy called Done: episode over, robot stopped
EXIT_STEP_LIMIT = 1  # max steps reached without Done; robot stopped
EXIT_REFUSED = 2  # refused at start: bad arguments, model/sidecar mismatch, unknown target
EXIT_CAMERA = 3  # the camera stopped delivering frames (timeout, read failure, end of file)
EXIT_MODEL = 4  # a model raised or produced non-finite outputs
EXIT_OVERRUN = 5  # a step (perception + policy) overran its time budget
EXIT_ACTUATOR = 6  # the actuator could not be reached
EXIT_HANG = 7  # the hard watchdog fired: the loop made no progress (killed from its thread)
EXIT_INTERNAL = 8  # an unexpected error inside the runtime (a bug): stop sent, traceback on stderr
# A signal (SIGTERM from systemd / docker / ROS launch, SIGINT, SIGHUP): stop sent, exit 128 + signal number.


class EdgeFault(RuntimeError):
    """A fault that stops the robot; ``exit_code`` is the process exit status."""

    exit_code = EXIT_MODEL
    kind = "fault"


class CameraFault(EdgeFault):
    exit_code = EXIT_CAMERA
    kind = "camera"


class ModelFault(EdgeFault):
    exit_code = EXIT_MODEL
    kind = "model"


class StepOverrun(EdgeFault):
    exit_code = EXIT_OVERRUN
    kind = "overrun"


class ActuatorFault(EdgeFault):
    exit_code = EXIT_ACTUATOR
    kind = "actuator"


class Terminated(BaseException):
    """A termination signal, raised in the main thread by ``gmn-edge run``'s handler so the loop's
    stop-on-every-exit path runs; a BaseException like KeyboardInterrupt (no ``except Exception``
    swallows it)."""

    def __init__(self, signum: int) -> None:
        import signal

        self.signum = int(signum)
        self.exit_code = 128 + self.signum
        super().__init__(f"signal {signal.Signals(self.signum).name}")


class ModelMismatch(ValueError):
    """The model folder is not what its sidecar says (refused at start, exit code 2)."""

    exit_code = EXIT_REFUSED
