"""LightningCLI for `gmn fit | validate | test --config configs/<x>.yaml`."""

from __future__ import annotations

from lightning.pytorch.cli import LightningCLI

from gmn.train.checkpoint_io import AtomicCheckpointIO
from gmn.train.module import NavigationModule

TRAINER_DEFAULTS = {
    "max_epochs": -1,  # one endless epoch; training stops on model.algo.total_env_steps
    "num_sanity_val_steps": 0,  # a validation pass plays whole episodes: not a cheap sanity check
    "log_every_n_steps": 1,
    "accelerator": "auto",
    "devices": 1,
    "plugins": [AtomicCheckpointIO()],
}


class GmnCLI(LightningCLI):
    """LightningCLI with gmn's trainer defaults (YAML keys mirror NavigationModule's signature)."""


def lightning_main(args: list[str] | None = None, run: bool = True) -> GmnCLI:
    """``args`` as on the command line (``["fit", "--config", ...]``). With ``run=False`` the
    subcommand is dropped and the CLI only parses and instantiates (model, trainer), as tests and
    ``gmn quickstart`` use it."""
    if not run and args and args[0] in ("fit", "validate", "test", "predict"):
        args = args[1:]
    return GmnCLI(
        NavigationModule,
        seed_everything_default=0,
        trainer_defaults=TRAINER_DEFAULTS,
        save_config_kwargs={"overwrite": True},
        args=args,
        run=run,
    )
