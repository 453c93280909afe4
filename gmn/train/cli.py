"""LightningCLI for `gmn fit | validate | test --config configs/<x>.yaml`.

What it adds to Lightning's CLI (docs/training.md, *Checkpoints and resume*):

- every run writes atomic checkpoints (``AtomicCheckpointIO``) and a periodic, unmonitored
  ``last.ckpt`` (``LatestCheckpoint``), added at trainer construction so the saved ``config.yaml``
  stays replayable (``gmn fit --config <run>/config.yaml``);
- ``--ckpt_path`` refuses an architecture flag that differs from the checkpoint's, and ``fit``
  continues in the checkpoint's run folder and logs (same CSV version, same W&B run id);
- ``model.algo.ema_decay > 0`` adds ``AveragedWeights`` (Lightning's ``EMAWeightAveraging``) to a fit (before ``last.ckpt``'s
  writer, so a resume continues the same average); a resume without it of a run that had it is refused;
- ``gmn test`` refuses to report an untrained policy unless ``--allow_untrained true``;
- a YAML syntax error names the file; field docstrings appear in ``--help``.
"""

from __future__ import annotations

import json
import sys
import warnings
from dataclasses import asdict
from pathlib import Path
from typing import Any

from lightning.pytorch.cli import LightningCLI

from gmn.train.checkpoint_io import AtomicCheckpointIO
from gmn.train.module import NavigationModule

TRAINER_DEFAULTS = {
    "max_epochs": -1,  # one endless epoch; training stops on model.algo.total_env_steps
    "num_sanity_val_steps": 0,  # a validation pass plays whole episodes: not a cheap sanity check
    "log_every_n_steps": 1,
    "accelerator": "auto",
    "devices": 1,
}


def check_config_files(args: list[str]) -> None:
    """ValueError naming the file, line and column of a YAML syntax error in any ``--config``."""
    import yaml

    paths = [b for a, b in zip(args, args[1:]) if a == "--config"]
    paths += [a.split("=", 1)[1] for a in args if a.startswith("--config=")]
    for p in paths:
        path = Path(p)
        if not path.is_file():
            continue  # jsonargparse's own message names a missing file
        try:
            yaml.safe_load(path.read_text())
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
            problem = getattr(e, "problem", None) or str(e)
            raise ValueError(f"config {p}: YAML syntax error{where}: {problem}") from None


def _plain(x: Any) -> Any:
    return json.loads(json.dumps(x, default=lambda o: list(o) if isinstance(o, (tuple, set)) else str(o)))


class GmnCLI(LightningCLI):
    """LightningCLI with gmn's trainer defaults (YAML keys mirror NavigationModule's signature)."""

    def parse_arguments(self, parser, args) -> None:
        self._raw_args = list(args) if isinstance(args, (list, tuple)) else list(sys.argv[1:])
        super().parse_arguments(parser, args)

    def _prepare_subcommand_parser(self, klass: type, subcommand: str, **kwargs: Any):
        parser = super()._prepare_subcommand_parser(klass, subcommand, **kwargs)
        if subcommand == "test":
            parser.add_argument("--allow_untrained", type=bool, default=False,
                                help="Test the model as initialised when no --ckpt_path is given (an untrained "
                                     "policy's SR, for debugging); otherwise gmn test refuses to run without one.")
        return parser

    # ---- --ckpt_path -----------------------------------------------------------------------
    def _parse_ckpt_path(self) -> None:
        sub = self.config.get("subcommand")
        ckpt_path = self.config[sub].get("ckpt_path") if sub else None
        self._resume = None
        if ckpt_path:
            if not Path(ckpt_path).is_file():
                raise ValueError(f"--ckpt_path {ckpt_path}: no such file")
            import torch

            ckpt = torch.load(ckpt_path, map_location="cpu", weights_only=False, mmap=True)  # read once for both checks
            self._check_architecture(sub, ckpt_path, ckpt)
            if sub == "fit":
                from gmn.train.checkpoints import read_run_info

                self._check_averaging(ckpt_path, ckpt)
                self._resume = read_run_info(ckpt_path)
        super()._parse_ckpt_path()  # the architecture (model.config) then comes from the checkpoint

    def _check_averaging(self, ckpt_path: str, ckpt: dict) -> None:
        """Refuse to resume a run trained with averaged weights without them: its ``state_dict`` is the
        average θ̄ and the live θ is ``current_model_state``, which only ``AveragedWeights`` restores, so
        Lightning alone would go on training from θ̄ (docs/training.md, *Averaged weights*)."""
        if self.config["fit"]["model"]["algo"]["ema_decay"] == 0 and "current_model_state" in ckpt:
            raise ValueError(
                f"--ckpt_path {ckpt_path}: this run was trained with averaged weights (algo.ema_decay > 0; its "
                "state_dict is the average, its live weights are current_model_state), but model.algo.ema_decay "
                "is 0 here, so the resume would train on from the average. Resume with the run's "
                "--model.algo.ema_decay (its config.yaml has it), or start a new run from the averaged weights "
                f"with --model.algo.init_weights {ckpt_path} and no --ckpt_path.")

    def _check_architecture(self, sub: str, ckpt_path: str, ckpt: dict) -> None:
        """Refuse a ``model.config`` field set (in a YAML or on the command line) to a value other
        than the checkpoint's: LightningCLI would silently replace it with the checkpoint's."""
        from gmn.models.config import ModelConfig

        hp = ckpt.get("hyper_parameters") or {}
        saved = hp.get("config")
        if not isinstance(saved, dict):
            return
        given = self.config[sub]["model"]["config"]
        given = _plain(given.as_dict() if hasattr(given, "as_dict") else dict(given))
        default, saved = _plain(asdict(ModelConfig())), _plain(saved)
        flags = [a.split("=", 1)[0] for a in self._raw_args]
        for field, value in saved.items():
            if field not in given or given[field] == value:
                continue
            if given[field] != default.get(field) or f"--model.config.{field}" in flags:
                raise ValueError(
                    f"model.config.{field}={given[field]!r} differs from the checkpoint's {value!r} ({ckpt_path}): "
                    f"the architecture of a checkpoint cannot change. Drop the setting to {sub} with the "
                    "checkpoint's architecture, or start a new run without --ckpt_path.")

    def before_test(self) -> None:
        cfg = self.config["test"]
        if not cfg.get("ckpt_path") and not cfg.get("allow_untrained"):
            raise ValueError("gmn test: no --ckpt_path given: the model would be tested as initialised (untrained). "
                             "Pass --ckpt_path <run>/checkpoints/<best or last>.ckpt, or --allow_untrained true "
                             "to measure the untrained policy on purpose.")

    # ---- the trainer -----------------------------------------------------------------------
    def _instantiate_trainer(self, config: dict[str, Any], callbacks: list) -> Any:
        from lightning.pytorch.callbacks import ProgressBar, WeightAveraging
        from lightning.pytorch.plugins.io import CheckpointIO

        from gmn.train.callbacks import AveragedWeights
        from gmn.train.checkpoints import LatestCheckpoint
        from gmn.train.progress import GmnProgressBar

        # Added here, not in TRAINER_DEFAULTS: instances there make the saved config.yaml unreplayable.
        plugins = config.get("plugins")
        plugins = [] if plugins is None else list(plugins) if isinstance(plugins, (list, tuple)) else [plugins]
        if not any(isinstance(p, CheckpointIO) for p in plugins):
            plugins.append(AtomicCheckpointIO())
        config["plugins"] = plugins
        given = config.get("callbacks") or []
        given = list(given) if isinstance(given, (list, tuple)) else [given]
        every = [*given, *callbacks]
        decay = self.model.algo.ema_decay
        if decay > 0 and self.subcommand in (None, "fit") and not any(isinstance(c, WeightAveraging) for c in every):
            # Before LatestCheckpoint: a batch's average is updated before that batch's last.ckpt is written,
            # so a resume continues the same average (a test or validate run reads the average from the file).
            callbacks = [*callbacks, AveragedWeights(decay=decay)]
        if not any(isinstance(c, LatestCheckpoint) for c in every):
            callbacks = [*callbacks, LatestCheckpoint()]
        if config.get("enable_progress_bar") is not False and not any(isinstance(c, ProgressBar) for c in every):
            callbacks = [*callbacks, GmnProgressBar()]
        config["callbacks"] = given
        if self._resume is not None:
            config["logger"] = self._resumed_loggers(config.get("logger"))
        return super()._instantiate_trainer(config, callbacks)

    def _resumed_loggers(self, loggers: Any) -> Any:
        """The checkpoint's run folder and logs, continued: a CSVLogger / TensorBoardLogger of the same
        save_dir and name gets the checkpoint's version (CSV rows after the checkpoint are dropped), a
        WandbLogger the checkpoint's run id with ``resume="allow"``."""
        from lightning.pytorch.loggers import CSVLogger, Logger

        from gmn.train.loggers import ResumedCSVLogger, logger_kind

        run, meta = self._resume
        if not isinstance(loggers, (list, tuple, Logger)):
            return loggers  # True / False / None: Lightning's default
        single = isinstance(loggers, Logger)
        loggers = [loggers] if single else list(loggers)
        saved = list(run.get("loggers") or [])
        out = []
        for lg in loggers:
            match = next((s for s in saved if logger_kind(s["class"]) == logger_kind(type(lg).__name__)
                          and s.get("name") == lg.name), None)
            if match is None:
                out.append(lg)
                continue
            saved.remove(match)
            kind = type(lg).__name__
            if isinstance(lg, CSVLogger):
                lg = ResumedCSVLogger.like(lg, match["version"], resume_env_steps=meta.get("env_steps"))
            elif kind == "TensorBoardLogger":
                lg._version = match["version"]
            elif kind == "WandbLogger":
                lg._wandb_init.update(id=match["id"], resume="allow")
                lg._id = match["id"]
            out.append(lg)
        if self._resume and run.get("log_dir"):
            print(f"gmn fit: resuming at env step {meta.get('env_steps')} in {run['log_dir']}", file=sys.stderr)
        return out[0] if single else out


def lightning_main(args: list[str] | None = None, run: bool = True) -> GmnCLI:
    """``args`` as on the command line (``["fit", "--config", ...]``). With ``run=False`` the
    subcommand is dropped and the CLI only parses and instantiates (model, trainer), as tests use it."""
    from jsonargparse import set_parsing_settings

    if not run and args and args[0] in ("fit", "validate", "test", "predict"):
        args = args[1:]
    check_config_files(list(args if args is not None else sys.argv[1:]))
    set_parsing_settings(docstring_parse_attribute_docstrings=True)  # field docstrings in --help
    with warnings.catch_warnings():
        # gmn passes its own argv as ``args`` on purpose (the `gmn` script dispatches subcommands).
        warnings.filterwarnings("ignore", message="LightningCLI's args parameter")
        # `gmn test / validate --ckpt_path` of an averaged-weights run play its state_dict, the average, as they
        # should; the callback Lightning asks for only matters to a fit, which adds it (_instantiate_trainer).
        warnings.filterwarnings("ignore", message=r"Be aware that when using `ckpt_path`, callbacks used to create "
                                r"the checkpoint need to be provided during `Trainer` instantiation\. Please add the "
                                r"following callbacks: \['AveragedWeights'\]\.?$")
        return GmnCLI(
            NavigationModule,
            seed_everything_default=0,
            trainer_defaults=TRAINER_DEFAULTS,
            save_config_kwargs={"overwrite": True},
            args=args,
            run=run,
        )
