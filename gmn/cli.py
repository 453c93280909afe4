"""The `gmn` console script.

``fit | validate | test`` are LightningCLI subcommands (YAML configs, ``--config``); every other
subcommand is a plain typed function whose signature is its schema (jsonargparse), litgpt-style.
Modules are imported only when their subcommand runs, so ``gmn --help`` is fast.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import sys

LIGHTNING_SUBCOMMANDS = ("fit", "validate", "test")

# subcommand -> "module:function" (plain functions) ; nested groups are dicts.
SUBCOMMANDS: dict[str, object] = {
    "quickstart": "gmn.quickstart:quickstart",
    "model-info": "gmn.models.info:model_info",
    "data": {"synth": "gmn.envs.synth.generate:synth", "episodes": "gmn.envs.episodes:make_episodes"},
    "export": "gmn.export.onnx_export:export",
    "edge-sim": "gmn.edge_sim:edge_sim",
    "report": "gmn.eval.report:report",
    "study": "gmn.study:study",
    "trajectories": "gmn.eval.trajectory:trajectories",
    "complexity": "gmn.eval.complexity:complexity",
}


def _resolve(target: str):
    module, _, fn = target.partition(":")
    return getattr(importlib.import_module(module), fn)


def _usage() -> str:
    lines = ["usage: gmn <command> [args]", "", "commands:"]
    for name in LIGHTNING_SUBCOMMANDS:
        lines.append(f"  {name:<12} LightningCLI {name} (gmn {name} --help)")
    for name, target in SUBCOMMANDS.items():
        if isinstance(target, dict):
            for sub in target:
                lines.append(f"  {name} {sub}")
        else:
            lines.append(f"  {name}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return
    cmd, rest = argv[0], argv[1:]
    if cmd in LIGHTNING_SUBCOMMANDS:
        from gmn.train.cli import lightning_main

        lightning_main([cmd, *rest])
        return
    if cmd not in SUBCOMMANDS:
        raise SystemExit(f"gmn: unknown command {cmd!r}\n\n{_usage()}")
    target = SUBCOMMANDS[cmd]
    if cmd == "quickstart":  # jsonargparse drops a function parameter named ``config``: parse it here
        import argparse

        from gmn.quickstart import quickstart

        ap = argparse.ArgumentParser(prog="gmn quickstart", description=(quickstart.__doc__ or "").split("\n")[0])
        ap.add_argument("--config", default="configs/quickstart.yaml", help="the LightningCLI YAML to run")
        ap.add_argument("--finetune", default=None,
                        help="a second YAML trained from the first run's best checkpoint (algo.init_weights), then "
                             "tested; default: configs/quickstart_finetune.yaml with the default --config, else none; "
                             "'none' skips it")
        a = ap.parse_args(rest)
        finetune = a.finetune
        if finetune is None and a.config == "configs/quickstart.yaml":
            finetune = "configs/quickstart_finetune.yaml"  # the shipped quickstart: DAgger, then PPO (README)
        quickstart(a.config, None if finetune in (None, "none") else finetune)
        return
    if isinstance(target, dict):
        if not rest or rest[0] not in target:
            raise SystemExit(f"gmn {cmd}: expected one of {sorted(target)}")
        target, rest = target[rest[0]], rest[1:]
    from jsonargparse import auto_cli

    fn = _resolve(target)
    args = [_underscore_flag(a) for a in rest]
    kwargs = {}
    if "config" in inspect.signature(fn).parameters:
        default = inspect.signature(fn).parameters["config"].default
        fn, args = _bind_config(fn, args)
        kwargs["config_help"] = f"the YAML config this command reads (default: {default})"
    auto_cli(fn, args=args, as_positional=False, **kwargs)


def _bind_config(fn, args: list[str]):
    """jsonargparse treats ``--config`` as its own config-file option and drops a function parameter
    named ``config`` (the function then silently ran with its default). Take ``--config X`` out of
    the arguments here and bind it; jsonargparse sees the function without that parameter."""
    value, rest, i = inspect.signature(fn).parameters["config"].default, [], 0
    while i < len(args):
        a = args[i]
        if a == "--config" and i + 1 < len(args):
            value, i = args[i + 1], i + 2
            continue
        if a.startswith("--config="):
            value = a.partition("=")[2]
        else:
            rest.append(a)
        i += 1

    @functools.wraps(fn)
    def bound(**kwargs):
        return fn(config=value, **kwargs)

    sig = inspect.signature(fn)
    bound.__signature__ = sig.replace(parameters=[p for n, p in sig.parameters.items() if n != "config"])
    bound.__annotations__ = {k: v for k, v in getattr(fn, "__annotations__", {}).items() if k != "config"}
    del bound.__wrapped__  # jsonargparse must read the signature above, not fn's
    return bound, rest


def _underscore_flag(arg: str) -> str:
    """Accept ``--data-dir`` as well as ``--data_dir`` (the functions' parameters use underscores)."""
    if not arg.startswith("--") or arg == "--":
        return arg
    key, eq, value = arg[2:].partition("=")
    return "--" + key.replace("-", "_") + eq + value


if __name__ == "__main__":
    main()
