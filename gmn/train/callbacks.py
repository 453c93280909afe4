"""Lightning callbacks that keep infrastructure out of the algorithm loop."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import lightning as L
import torch
from lightning.pytorch.callbacks import EMAWeightAveraging


def parameter_digest(module: torch.nn.Module) -> str:
    """SHA-256 over all parameters in name order: equal digests <=> bit-identical weights."""
    h = hashlib.sha256()
    for name, p in sorted(module.named_parameters()):
        h.update(name.encode())
        h.update(p.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


class ParameterDigest(L.Callback):
    """Write each rank's parameter digest at the end of fit to ``<out_dir>/rank<r>.json``.

    A cheap check that data-parallel ranks stayed in sync (they must hold identical weights).
    """

    def __init__(self, out_dir: str) -> None:
        self.out_dir = Path(out_dir)

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        info = {"rank": trainer.global_rank, "world_size": trainer.world_size, "digest": parameter_digest(pl_module),
                "env_steps": getattr(pl_module, "env_steps", None), "updates": getattr(pl_module, "updates", None)}
        (self.out_dir / f"rank{trainer.global_rank}.json").write_text(json.dumps(info))


class LearningCurve(L.Callback):
    """``<run_dir>/learning_curve.png``: train SR and val SR vs environment steps, beside the val SR
    of the random and rule agents (``gmn.eval.baselines``) on the same val episodes.

    The baselines are played once at fit start on the episode list validation uses and cached in
    ``<run_dir>/val_baselines.json`` and in this callback's checkpoint state, so a resume does not
    play them again. The curve itself (one train point per update: the module's ``train/SR`` over
    the last 200 episodes; one val point per validation) is also kept in the checkpoint state, so a
    resumed run — whose logger may write to a new folder — draws the whole curve. The PNG is
    rewritten (atomically) at every validation end and at fit end, and logged to W&B as an image
    when a ``WandbLogger`` is active. Rank 0 only.
    """

    FILE = "learning_curve.png"
    BASELINES_FILE = "val_baselines.json"
    BASELINES = ("random", "rule")

    def __init__(self) -> None:
        self.train: list[tuple[float, float]] = []  # (env_steps, train SR %)
        self.val: list[tuple[float, float]] = []  # (env_steps, val SR %)
        self.baselines: dict | None = None  # {"episodes": key, "random": {SR, SPL, n}, "rule": {...}}
        self._run_dir: Path | None = None

    def state_dict(self) -> dict:
        return {"train": [list(p) for p in self.train], "val": [list(p) for p in self.val], "baselines": self.baselines}

    def load_state_dict(self, state_dict: dict) -> None:
        self.train = [tuple(p) for p in state_dict.get("train", [])]
        self.val = [tuple(p) for p in state_dict.get("val", [])]
        self.baselines = state_dict.get("baselines")

    def run_dir(self, trainer: L.Trainer) -> Path:
        # trainer.log_dir is a collective under DDP (a broadcast from rank 0): resolved once, in
        # on_fit_start, which every rank runs; the rank-0-only hooks then use the cached folder.
        if self._run_dir is None:
            self._run_dir = Path(trainer.log_dir or trainer.default_root_dir)
        return self._run_dir

    # ---- the baselines on the val episodes ----------------------------------------------------
    @staticmethod
    def _val_settings(pl_module) -> dict:
        # The arguments NavigationModule.validation_step passes to evaluate_split: the same episodes.
        ev = pl_module.eval_cfg
        return {"env_kwargs": pl_module.env_kwargs("val", False), "data_dir": pl_module.env_cfg.data_dir,
                "split": "val", "episodes_per_room_type": max(1, ev.val_episodes), "total_episodes": ev.val_episodes,
                "seed": ev.episode_seed, "vocabulary": pl_module.config.vocabulary}

    def _ensure_baselines(self, trainer: L.Trainer, pl_module) -> None:
        from gmn.io import atomic_write_text

        settings = self._val_settings(pl_module)
        key = json.loads(json.dumps(settings, default=str))
        path = self.run_dir(trainer) / self.BASELINES_FILE
        if (self.baselines or {}).get("episodes") != key and path.is_file():
            try:
                self.baselines = json.loads(path.read_text())
            except json.JSONDecodeError:
                self.baselines = None
        if (self.baselines or {}).get("episodes") != key:
            from gmn.eval.baselines import BASELINES
            from gmn.eval.evaluate import evaluate_split

            self.baselines = {"episodes": key}
            for name in self.BASELINES:
                res = evaluate_split(BASELINES[name](), greedy=False, num_envs=pl_module.eval_cfg.num_envs,
                                     device="cpu", **settings)
                overall = res["overall"]["ALL"]
                self.baselines[name] = {"SR": overall["SR"], "SPL": overall["SPL"], "n": overall["n"]}
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(path, json.dumps(self.baselines, indent=2))

    # ---- hooks --------------------------------------------------------------------------------
    def on_fit_start(self, trainer: L.Trainer, pl_module) -> None:
        self._run_dir = None
        self.run_dir(trainer)  # on every rank (see run_dir)
        if trainer.is_global_zero:
            self._ensure_baselines(trainer, pl_module)

    def on_train_batch_end(self, trainer: L.Trainer, pl_module, outputs, batch, batch_idx: int) -> None:
        sr = trainer.callback_metrics.get("train/SR")
        steps = float(getattr(pl_module, "env_steps", trainer.global_step))
        if trainer.is_global_zero and sr is not None and (not self.train or self.train[-1][0] != steps):
            self.train.append((steps, float(sr)))

    def on_validation_end(self, trainer: L.Trainer, pl_module) -> None:
        sr = trainer.callback_metrics.get("val/SR")
        if trainer.state.fn != "fit" or trainer.sanity_checking or not trainer.is_global_zero or sr is None:
            return  # `gmn validate` alone draws no learning curve
        steps = float(getattr(pl_module, "env_steps", trainer.global_step))
        self.val = [p for p in self.val if p[0] != steps] + [(steps, float(sr))]
        self.draw(trainer)

    def on_fit_end(self, trainer: L.Trainer, pl_module) -> None:
        if trainer.is_global_zero:
            self.draw(trainer)

    def draw(self, trainer: L.Trainer) -> Path:
        """Rewrite the PNG; log it to W&B when a WandbLogger is active."""
        from gmn.eval.figures import plot_run_learning_curve

        lines = {name: self.baselines[name]["SR"] for name in self.BASELINES
                 if self.baselines and (self.baselines.get(name) or {}).get("SR") is not None}
        run_dir = self.run_dir(trainer)
        path = plot_run_learning_curve(self.train, self.val, lines, run_dir / self.FILE,
                                       title=f"Learning curve — {run_dir.parent.name}/{run_dir.name}")
        for logger in trainer.loggers:
            if type(logger).__name__ == "WandbLogger":
                import wandb

                steps = self.val[-1][0] if self.val else (self.train[-1][0] if self.train else 0.0)
                logger.experiment.log({"train/learning_curve": wandb.Image(str(path)), "env_steps": steps})
        return path


class AveragedWeights(EMAWeightAveraging):
    """Lightning's ``EMAWeightAveraging`` (``algo.ema_decay``), with the average copied into the model
    at the end of fit rather than the end of training: ``LatestCheckpoint`` writes ``last.ckpt`` in
    ``on_train_end``, and that file must keep the live weights (``current_model_state``) beside the
    average, so a resume with a larger budget continues the weights that were training."""

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        pass

    def on_fit_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if self._average_model is not None:
            self._copy_average_to_current(pl_module)
