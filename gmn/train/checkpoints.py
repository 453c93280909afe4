"""``last.ckpt`` that really is the latest training state, and what a resume needs to find its run.

Lightning's ``ModelCheckpoint(monitor=..., save_last=True)`` writes ``last.ckpt`` only when it
saves a new best, so after a kill (or even a clean finish) ``last.ckpt`` can be far behind.
``LatestCheckpoint`` writes it every ``every_n_updates`` updates and when fit ends, unmonitored.
``gmn fit`` adds one unless the config already has it (``gmn.train.cli``).

Every checkpoint also gets ``checkpoint["gmn_run"]``: the run folder and each logger's name and
version (the W&B run id), so ``gmn fit --ckpt_path`` continues in the same folder and logs.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Optional

import lightning as L
from lightning.pytorch.callbacks import ModelCheckpoint

from gmn.train.checkpoint_io import stale_temp_files
from gmn.train.loggers import logger_kind

LAST_NAME = ModelCheckpoint.CHECKPOINT_NAME_LAST  # "last"


def checkpoint_dir(trainer: L.Trainer) -> Path:
    """Where the run's checkpoints go: the ModelCheckpoint's folder if there is one, else the
    folder Lightning's ModelCheckpoint would pick (``<save_dir>/<name>/<version>/checkpoints``, or
    ``<default_root_dir>/checkpoints`` without a logger)."""
    mc = trainer.checkpoint_callback
    if isinstance(mc, ModelCheckpoint) and mc.dirpath is not None:
        return Path(mc.dirpath)
    if trainer.loggers:
        logger = trainer.loggers[0]
        save_dir = logger.save_dir if logger.save_dir is not None else trainer.default_root_dir
        version = logger.version if isinstance(logger.version, str) else f"version_{logger.version}"
        return Path(save_dir) / str(logger.name) / version / "checkpoints"
    return Path(trainer.default_root_dir) / "checkpoints"


def run_info(trainer: L.Trainer) -> dict[str, Any]:
    """What a resume needs to continue this run's folder and logs."""
    loggers = []
    for lg in trainer.loggers:
        entry = {"class": logger_kind(type(lg).__name__), "name": lg.name, "version": lg.version}
        if type(lg).__name__ == "WandbLogger":
            entry["id"] = lg.version  # the W&B run id
        loggers.append(entry)
    return {"log_dir": trainer.log_dir, "checkpoint_dir": str(checkpoint_dir(trainer)), "loggers": loggers}


class LatestCheckpoint(L.Callback):
    """Write ``<checkpoint dir>/last.ckpt`` every ``every_n_updates`` training updates and at the end of fit.

    Unmonitored: it is the state to resume, export or extend from. A kill loses at most
    ``every_n_updates`` updates (× num_envs × rollout_steps env steps); the write is atomic
    (``AtomicCheckpointIO``), so a kill while writing leaves the previous ``last.ckpt``.
    """

    def __init__(self, every_n_updates: int = 10, dirpath: Optional[str] = None) -> None:
        """
        Args:
            every_n_updates: updates (one rollout + one optimisation each) between two writes.
            dirpath: folder of last.ckpt; None: the run's checkpoint folder (beside the best checkpoints).
        """
        if every_n_updates < 1:
            raise ValueError(f"LatestCheckpoint every_n_updates={every_n_updates!r}: expected an integer >= 1")
        self.every_n_updates = int(every_n_updates)
        self.dirpath = dirpath
        self._saved_at: Optional[int] = None  # the update count of the last write

    @property
    def state_key(self) -> str:
        return "LatestCheckpoint"

    def _path(self, trainer: L.Trainer) -> Path:
        return Path(self.dirpath) if self.dirpath is not None else checkpoint_dir(trainer)

    def on_fit_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.is_global_zero:  # what a kill -9 in the middle of a write left behind
            for p in stale_temp_files(self._path(trainer)):
                p.unlink(missing_ok=True)
        self._saved_at = int(getattr(pl_module, "updates", 0))  # a resumed run's checkpoint is already on disk

    def save(self, trainer: L.Trainer, pl_module: L.LightningModule) -> Path:
        path = self._path(trainer) / f"{LAST_NAME}{ModelCheckpoint.FILE_EXTENSION}"
        trainer.save_checkpoint(str(path), weights_only=False)  # every rank calls it; rank 0 writes, through the CheckpointIO
        self._saved_at = int(getattr(pl_module, "updates", 0))
        mc = trainer.checkpoint_callback
        if isinstance(mc, ModelCheckpoint):
            mc.last_model_path = str(path)  # trainer.checkpoint_callback.last_model_path = the latest state
        return path

    def on_train_batch_end(self, trainer: L.Trainer, pl_module: L.LightningModule, outputs, batch, batch_idx: int) -> None:
        updates = int(getattr(pl_module, "updates", 0))
        if self._saved_at is None or updates - self._saved_at >= self.every_n_updates:
            self.save(trainer, pl_module)

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if int(getattr(pl_module, "updates", 0)) != self._saved_at:
            self.save(trainer, pl_module)

    def on_save_checkpoint(self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: dict) -> None:
        checkpoint["gmn_run"] = run_info(trainer)


def read_run_info(ckpt_path: str | os.PathLike) -> tuple[dict, dict]:
    """(``gmn_run``, ``gmn``) sections of a checkpoint (empty dicts when absent)."""
    import torch

    ckpt = torch.load(ckpt_path, map_location="cpu", weights_only=False, mmap=True)
    return ckpt.get("gmn_run") or {}, ckpt.get("gmn") or {}
