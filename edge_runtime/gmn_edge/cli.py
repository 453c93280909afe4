"""``gmn-edge``: run an exported Graph-MambaNav policy on a robot (numpy + onnxruntime + OpenCV).

::

    gmn-edge run  --model DIR --camera SRC --actuator SINK --target NAME [options]
    gmn-edge info --model DIR          # check the folder against its sidecar, print a summary

Exit codes: 0 Done, 1 step limit, 2 refused at start, 3 camera, 4 model, 5 step overrun,
6 actuator, 7 watchdog, 8 internal error, 128 + N signal N (SIGTERM, SIGINT, SIGHUP), each after
sending Stop (docs/edge_runtime.md).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import traceback
from contextlib import contextmanager
from typing import Optional

import numpy as np

from gmn_edge.faults import (EXIT_DONE, EXIT_INTERNAL, EXIT_REFUSED, EXIT_STEP_LIMIT, EdgeFault, ModelMismatch,
                             Terminated)


def _err(msg: str) -> None:
    print(f"gmn-edge: {msg}", file=sys.stderr, flush=True)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gmn-edge", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="drive a robot from a camera")
    run.add_argument("--model", required=True, help="folder written by `gmn export`")
    run.add_argument("--camera", required=True, help="camera index (0), video file, image folder, ros2[:topic] or dds[:topic]")
    run.add_argument("--actuator", default="stdout", help="stdout | udp://HOST:PORT | ros2[:namespace] | dds[:namespace]")
    run.add_argument("--target", required=True, help="target category, a name of the model's vocabulary")
    run.add_argument("--max-steps", type=int, default=200, help="episode step limit (default 200)")
    run.add_argument("--step-budget-ms", type=float, default=1000.0, help="perception + policy budget per step")
    run.add_argument("--frame-timeout-s", type=float, default=2.0, help="longest wait for a camera frame")
    run.add_argument("--watchdog-s", type=float, default=None,
                     help="hard watchdog: no progress for this long -> stop + exit 7 (default: budget + frame timeout + 5 s)")
    run.add_argument("--threads", type=int, default=1, help="onnxruntime intra-op threads per model")
    run.add_argument("--spin", action="store_true",
                     help="let onnxruntime's threads busy-wait between calls (off by default: with --threads > 1 "
                          "the spinning threads of one model slow the next one of the step)")
    run.add_argument("--motion", default=None, help="JSON file overriding the motion primitives (see docs)")
    run.add_argument("--no-detector", action="store_true", help="allow a model folder without detector.onnx")
    run.add_argument("--quiet", action="store_true", help="no per-step log on stderr")
    run.add_argument("--sample", action="store_true",
                     help="draw each action from softmax(logits) instead of argmax (how the field evaluates A3C agents)")
    run.add_argument("--seed", type=int, default=None, help="seed of --sample (default: fresh entropy)")
    run.add_argument("--sample-done-offset", type=float, default=None,
                     help="with --sample: add this to the Done logit before each draw (negative: Done less often; "
                          "the stop calibration gmn test's evaluation.sample_done_offset applies; it trades SPL for SR; "
                          "default: the model folder's sampling.done_offset, else 0)")
    run.add_argument("--sample-temperature", type=float, default=None,
                     help="with --sample: draw from softmax(logits / T) (1: the policy's own distribution; towards 0: "
                          "greedy; gmn test's evaluation.sample_temperature; default: the model folder's "
                          "sampling.temperature — what the checkpoint's config tests with, 0.4 for the quickstart's — else 1)")
    info = sub.add_parser("info", help="check a model folder and print its sidecar summary")
    info.add_argument("--model", required=True)
    return p


def cmd_info(args) -> int:
    from gmn_edge.model import EdgeModel

    model = EdgeModel(args.model, perception=True, require_detector=False)
    sc = model.sidecar
    summary = {"model_dir": str(model.model_dir), "schema_version": sc["schema_version"],
               "vocabulary": sc["vocabulary"]["name"], "categories": len(model.categories),
               "memory_mode": sc["model_config"].get("memory_mode"),
               "quantization": sc["models"]["policy"].get("quantization"),
               "files": {k: {"file": v["file"], "MB": round(v["bytes"] / 1e6, 2)} for k, v in sc["models"].items()},
               "state": {s["name"]: s["shape"] for s in sc["state"]},
               "sampling": dict(zip(("temperature", "done_offset"), model.sampling)),
               "verification": sc.get("verification", {})}
    print(json.dumps(summary, indent=2))
    return 0


@contextmanager
def _signals_raise_terminated():
    """SIGTERM (systemd, docker, ROS launch), SIGINT and SIGHUP raise ``Terminated`` in the main
    thread, so every way out runs the loop's stop path. A second signal while stopping is ignored:
    the stop must go out."""
    fired: list[int] = []

    def handler(signum, frame):
        if fired:
            return
        fired.append(signum)
        raise Terminated(signum)

    previous = {}
    for name in ("SIGTERM", "SIGINT", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is None:
            continue
        try:
            previous[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread (embedded use): the caller handles its signals
            pass
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def cmd_run(args) -> int:
    from gmn_edge.actuators import open_sink
    from gmn_edge.camera import open_camera
    from gmn_edge.loop import CameraSource, LoopConfig, Watchdog, run_episode, stop_report
    from gmn_edge.model import EdgeModel
    from gmn_edge.motion import MotionConfig, MotionState
    from gmn_edge.sidecar import check_sampling

    sink = frames = watchdog = None
    with _signals_raise_terminated():
        try:
            # Everything that can be wrong with the set-up is checked before the robot is sent anything.
            try:
                if args.max_steps < 1 or args.step_budget_ms <= 0 or args.frame_timeout_s <= 0 or args.threads < 1:
                    raise ValueError("--max-steps, --threads must be >= 1 and --step-budget-ms, --frame-timeout-s > 0")
                if args.sample_done_offset and not args.sample:
                    raise ValueError(f"--sample-done-offset {args.sample_done_offset} needs --sample (greedy actions ignore it)")
                check_sampling(args.sample_temperature, args.sample_done_offset,
                               ("--sample-temperature", "--sample-done-offset"))
                if args.sample_temperature not in (None, 1.0) and not args.sample:
                    raise ValueError(f"--sample-temperature {args.sample_temperature} needs --sample "
                                     "(greedy actions ignore it)")
                motion = MotionState(MotionConfig.from_file(args.motion))
                model = EdgeModel(args.model, threads=args.threads, require_detector=not args.no_detector, log=_err,
                                  spinning=args.spin)
                target = model.target_index(args.target)
                frames = open_camera(args.camera)
                sink = open_sink(args.actuator)
            except (ModelMismatch, ValueError) as e:
                _err(f"refused to start: {e}")
                return EXIT_REFUSED
            config = LoopConfig(max_steps=args.max_steps, step_budget_s=args.step_budget_ms / 1e3,
                                frame_timeout_s=args.frame_timeout_s)
            hard = args.watchdog_s if args.watchdog_s is not None else config.step_budget_s + config.frame_timeout_s + 5.0
            hard += motion.config.settle_s
            watchdog = Watchdog(hard, sink).start()
            _err(f"model {args.model} ({model.sidecar['model_config'].get('memory_mode')}), target {args.target} "
                 f"(index {target}), camera {args.camera}, actuator {args.actuator}")
            temperature, done_offset = model.sampling  # the model folder's, unless the flags say otherwise
            temperature = temperature if args.sample_temperature is None else args.sample_temperature
            done_offset = done_offset if args.sample_done_offset is None else args.sample_done_offset
            if args.sample:
                folder = [k for k, v in (("temperature", args.sample_temperature), ("Done offset", args.sample_done_offset))
                          if v is None]
                _err(f"sampled actions: softmax((logits + {done_offset:g} on Done) / {temperature:g})"
                     + (" (the model folder's)" if len(folder) == 2 else f" ({folder[0]} from the model folder)" if folder else ""))
            try:
                frames.open()
                result = run_episode(model.policy, CameraSource(frames, model), sink, target, model.actions,
                                     model.done_action, motion, config, watchdog=watchdog,
                                     log=None if args.quiet else _err,
                                     rng=np.random.default_rng(args.seed) if args.sample else None,
                                     done_offset=done_offset, temperature=temperature)
            except EdgeFault as fault:
                _err(f"{fault.kind} fault: {fault}; {stop_report(getattr(fault, 'stop_sent', None))}, "
                     f"exiting ({fault.exit_code})")
                return fault.exit_code
            except KeyboardInterrupt as e:  # raised by something other than our SIGINT handler
                _err(f"interrupted; {stop_report(getattr(e, 'stop_sent', None))}, exiting (130)")
                return 130
            except Exception as e:  # noqa: BLE001 - a bug: the loop has sent the stop; say so and exit
                traceback.print_exc()
                _err(f"internal error {type(e).__name__}: {e}; {stop_report(getattr(e, 'stop_sent', None))}, "
                     f"exiting ({EXIT_INTERNAL})")
                return EXIT_INTERNAL
            mean_ms = 1e3 * sum(result.compute_s) / max(1, len(result.compute_s))
            stopped = stop_report(getattr(sink, "stop_sent", True))
            if result.outcome == "done":
                _err(f"Done after {result.steps} steps (mean perception + policy {mean_ms:.1f} ms); {stopped}")
                return EXIT_DONE
            _err(f"step limit {config.max_steps} reached without Done (mean {mean_ms:.1f} ms); {stopped}")
            return EXIT_STEP_LIMIT
        except Terminated as t:
            sent = getattr(t, "stop_sent", None)
            if sent is None and sink is not None:  # the signal came outside the episode loop
                sent = sink.stop(f"interrupted: Terminated: {t}")
            _err(f"{t}: {stop_report(sent) if sink is not None else 'nothing had been sent'}, exiting ({t.exit_code})")
            return t.exit_code
        finally:
            for part in (watchdog, frames, sink):
                if part is not None:
                    try:
                        part.close()
                    except Exception:  # noqa: BLE001 - closing must not mask how the run ended
                        pass


def main(argv: Optional[list[str]] = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "info":
        try:
            return cmd_info(args)
        except ModelMismatch as e:
            _err(f"refused: {e}")
            return EXIT_REFUSED
    return cmd_run(args)


if __name__ == "__main__":
    sys.exit(main())
