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


class ModelMismatch(ValueError):
    """The model folder is not what its sidecar says (refused at start, exit code 2)."""

    exit_code = EXIT_REFUSED
