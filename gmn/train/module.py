"""The LightningModule: policy + optimiser + the RL loop, one rollout and update per training step.

Lightning owns devices, DDP, checkpointing, logging and the progress bar; this module owns the
algorithm. The data loader only ticks: each item is one "rollout then update". Rollouts run in this
process (envs in worker processes when ``env.vectorization='async'``), never in DataLoader workers,
which would run the environment once per worker.
"""

from __future__ import annotations

import random
import time
from collections import deque
from dataclasses import asdict
from pathlib import Path
from typing import Any, Iterator

import lightning as L
import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, IterableDataset

from gmn.models.build import build_policy
from gmn.models.checkpoint import CHECKPOINT_SCHEMA_VERSION, load_policy_from_checkpoint
from gmn.envs.config import EnvConfig, eval_env_kwargs, train_env_kwargs
from gmn.eval.config import EvalConfig
from gmn.models.config import ModelConfig
from gmn.rl import update as upd
from gmn.rl.config import AlgoConfig
from gmn.rl.rollout import RolloutCollector
from gmn.rl.vec_env import make_vector_env

_UNSET = object()  # "no curriculum cap sent to the envs yet" (None is a real cap: start anywhere)


class _Ticks(IterableDataset):
    """An endless stream of update indices; training stops on ``algo.total_env_steps``
    (``Trainer(max_epochs=-1)``: the single epoch never ends by itself)."""

    def __iter__(self) -> Iterator[int]:
        i = 0
        while True:
            yield i
            i += 1


class NavigationModule(L.LightningModule):
    def __init__(
        self,
        config: ModelConfig = ModelConfig(),
        algo: AlgoConfig = AlgoConfig(),
        env: EnvConfig = EnvConfig(),
        evaluation: EvalConfig = EvalConfig(),
    ) -> None:
        super().__init__()
        if algo.distance_coef > 0 and not config.distance_head:
            raise ValueError(f"algo.distance_coef={algo.distance_coef!r} needs the head it trains: set "
                             "model.config.distance_head: true (or algo.distance_coef: 0)")
        self.config, self.algo, self.env_cfg, self.eval_cfg = config, algo, env, evaluation
        # Only the architecture goes into Lightning's hparams: LightningCLI re-applies checkpoint hparams
        # over the command line on `--ckpt_path`, and a resumed run must keep its model but may change
        # its budget or data. The full resolved config is in the run's config.yaml, W&B and checkpoint["gmn"].
        self.save_hyperparameters({"config": asdict(config)})
        self.automatic_optimization = False
        self.policy = build_policy(config)
        self.env_steps = 0
        self.updates = 0
        self.collector: RolloutCollector | None = None
        self.feature_source: dict | None = None  # of the training data, set in setup("fit")
        self.recent: deque[dict] = deque(maxlen=200)
        self._replay: deque = deque(maxlen=algo.dagger_buffer)  # dagger: past (rollout, returns)
        self._t_last = None
        self._applied_cap: object = _UNSET

    # ---- helpers -------------------------------------------------------------------------
    def env_kwargs(self, split: str, training: bool) -> dict[str, Any]:
        if training:
            return train_env_kwargs(self.env_cfg, self.config.vocabulary, split)
        return eval_env_kwargs(self.env_cfg, split, self.config.vocabulary)

    def curriculum_cap(self) -> int | None:
        c = self.env_cfg
        if c.curriculum_start is None:
            return None
        cap = c.curriculum_start + self.env_steps // max(1, c.curriculum_growth_steps)
        if c.curriculum_max is not None and cap > c.curriculum_max:
            return None
        return int(cap)

    @property
    def world_size(self) -> int:
        return self.trainer.world_size if self._trainer is not None else 1

    # ---- Lightning hooks -----------------------------------------------------------------
    def configure_optimizers(self):
        # Fused Adam (one kernel over all tensors; CPU and CUDA) equals the per-tensor loop to float
        # rounding and is 3x faster at the paper's size on CPU (docs/training.md, *Throughput*).
        params = list(self.policy.parameters())
        fused = all(p.device.type in ("cpu", "cuda") for p in params)
        return torch.optim.Adam(params, lr=self.algo.lr, fused=fused)

    def configure_callbacks(self):
        # Every training run draws <run_dir>/learning_curve.png (train/val SR beside the baselines).
        from gmn.train.callbacks import LearningCurve

        return [LearningCurve()]

    def train_dataloader(self) -> DataLoader:
        return DataLoader(_Ticks(), batch_size=None, num_workers=0)

    def prepare_data(self) -> None:
        # Lightning calls this on one process per node, before setup: the place to generate data.
        c = self.env_cfg
        if c.synth_scenes_per_type is not None and not (Path(c.data_dir) / "splits.json").exists():
            import sys

            from gmn.envs.synth.generate import synth

            # Said out loud: a misspelt data_dir must not silently start a fresh benchmark.
            print(f"gmn: env.data_dir={c.data_dir!r} has no splits.json: generating the built-in benchmark in "
                  f"{Path(c.data_dir).resolve()} ({c.synth_scenes_per_type} scenes per room type, seed "
                  f"{c.synth_seed}; refused unless that folder is empty or was made by `gmn data synth`)",
                  file=sys.stderr, flush=True)
            synth(out=c.data_dir, scenes_per_type=c.synth_scenes_per_type, seed=c.synth_seed,
                  room_types=c.room_types, vocabulary=self.config.vocabulary, room_size=c.synth_room_size,
                  images=c.synth_images)

    def setup(self, stage: str) -> None:
        if not Path(self.env_cfg.data_dir).is_dir():
            raise ValueError(f"env.data_dir={self.env_cfg.data_dir!r} does not exist: generate it with "
                             f"`gmn data synth --out {self.env_cfg.data_dir}`, set env.synth_scenes_per_type, "
                             "or point it at the offline data")
        if stage == "fit":  # a missing HDF5 entry is named now, not when a rollout first reaches that state
            from gmn.envs.check import check_scenes, data_feature_source

            check_scenes(self.env_cfg.data_dir, ("train", "val"), self.config.vocabulary, self.env_cfg.room_types)
            # What the features are, so `gmn export` can rebuild the same perception (docs/export.md).
            self.feature_source = data_feature_source(self.env_cfg.data_dir, ("train", "val"), self.config.vocabulary,
                                                      self.env_cfg.room_types)

    def on_fit_start(self) -> None:
        if self.algo.init_weights and self.env_steps == 0:  # a fresh fine-tune, not a resume
            self._load_init_weights(self.algo.init_weights)
        seed = self.algo.seed + 1000 * self.global_rank
        envs = make_vector_env(self.env_kwargs("train", True), self.algo.num_envs, seed, self.env_cfg.vectorization)
        self.collector = RolloutCollector(envs, self.policy, self.algo.rollout_steps, self.device, seed)
        self._applied_cap = _UNSET  # fresh envs: the cap must be sent again
        self._apply_curriculum()
        self._t_last = time.perf_counter()
        logger = self.logger
        if logger is not None and type(logger).__name__ == "WandbLogger":
            # W&B would plot against optimiser steps: plot everything against environment steps instead.
            logger.experiment.define_metric("env_steps")
            logger.experiment.define_metric("*", step_metric="env_steps")
            logger.experiment.config.update({"algo": asdict(self.algo), "env": asdict(self.env_cfg),
                                             "evaluation": asdict(self.eval_cfg)}, allow_val_change=True)

    def _load_init_weights(self, path: str) -> None:
        if not Path(path).is_file():
            raise ValueError(f"algo.init_weights={path!r}: no such checkpoint file")
        source, meta = load_policy_from_checkpoint(path)
        theirs = ModelConfig.from_dict(meta["model_config"])
        diff = [f"{k}={getattr(self.config, k)!r} (checkpoint: {getattr(theirs, k)!r})"
                for k in asdict(self.config) if getattr(self.config, k) != getattr(theirs, k)]
        if diff:
            raise ValueError(f"algo.init_weights={path!r}: the model config differs from the checkpoint's: "
                             + ", ".join(diff[:6]))
        with torch.no_grad():
            self.policy.load_state_dict(source.state_dict())

    def on_fit_end(self) -> None:
        if self.collector is not None:
            self.collector.envs.close()
            self.collector = None

    def _apply_curriculum(self) -> None:
        # Only when the cap changes: with async envs every set_attr is a round trip to each worker.
        if self.collector is None or self.env_cfg.curriculum_start is None:
            return
        cap = self.curriculum_cap()
        if cap != self._applied_cap:
            self.collector.envs.set_attr("start_max_distance", cap)
            self._applied_cap = cap

    def on_train_batch_start(self, batch: Any, batch_idx: int) -> int | None:
        if self.env_steps >= self.algo.total_env_steps:
            self.trainer.should_stop = True
            return -1  # skip this tick; should_stop then ends fit
        return None

    def training_step(self, batch: Any, batch_idx: int) -> None:
        opt = self.optimizers()
        self.policy.eval()  # no dropout anywhere, but keep rollout and replay in one mode
        for group in opt.param_groups:  # algo.lr_schedule, from the env-step counter
            group["lr"] = self.algo.lr_at(self.env_steps)
        beta = self.algo.expert_mix(self.env_steps)
        storage, next_value, next_done, episodes = self.collector.collect(expert_mix=beta)
        adv, ret = upd.advantages(storage, next_value, next_done, self.algo)
        steps = storage.num_steps * storage.num_envs * self.world_size
        self.env_steps += steps
        self.updates += 1

        if self.algo.algorithm == "dagger":
            terms, agreement = upd.dagger_step(self.policy, storage, ret, self.algo)
            grad_norm = self._optimise(opt, terms.loss)
            if self.algo.dagger_replay > 0:
                # DAgger aggregates: past rollouts (with their returns) get further gradient steps.
                self._replay.append((storage.snapshot(), ret.clone()))
                gen = torch.Generator().manual_seed(self.algo.seed + self.updates)
                for _ in range(self.algo.dagger_replay):
                    old, old_ret = self._replay[int(torch.randint(len(self._replay), (1,), generator=gen))]
                    replay_terms, _ = upd.dagger_step(self.policy, old, old_ret, self.algo)
                    self._optimise(opt, replay_terms.loss)
            self.log("train/expert_mix", beta, on_step=True)
            self.log("train/expert_agreement", agreement, on_step=True)
        elif self.algo.algorithm == "a2c":
            terms, replay_err = upd.a2c_step(self.policy, storage, adv, ret, self.algo)
            grad_norm = self._optimise(opt, terms.loss)
            self.log("train/replay_logp_error", replay_err, on_step=True)
        else:
            gen = torch.Generator().manual_seed(self.algo.seed + self.updates)
            for mb in upd.ppo_minibatches(storage, adv, ret, self.algo, gen):
                terms = upd.ppo_step(self.policy, mb, self.algo)
                grad_norm = self._optimise(opt, terms.loss)
            self.log("train/approx_kl", terms.approx_kl, on_step=True)
            self.log("train/clip_fraction", terms.clip_fraction, on_step=True)

        self.recent.extend(episodes)
        self._apply_curriculum()
        now = time.perf_counter()
        sps = steps / max(now - self._t_last, 1e-9)
        self._t_last = now
        log = {"env_steps": float(self.env_steps), "train/loss": terms.loss.detach(), "train/policy_loss": terms.policy.detach(),
               "train/value_loss": terms.value.detach(), "train/entropy": terms.entropy.detach(),
               "train/grad_norm": grad_norm, "train/reward": storage.rewards.sum(0).mean()}
        if terms.distance is not None:
            log["train/distance_loss"] = terms.distance
        self.log_dict(log, on_step=True)
        self.log("sps", sps, on_step=True, prog_bar=True)
        self.log("steps", float(self.env_steps), on_step=True, prog_bar=True)
        if self.recent:
            sr = 100.0 * float(np.mean([bool(e.get("success", False)) for e in self.recent]))
            self.log("train/SR", sr, on_step=True, prog_bar=True)
            self.log("train/episode_length", float(np.mean([e.get("path_length", 0) for e in self.recent])), on_step=True)
        if self.env_cfg.curriculum_start is not None:
            cap = self.curriculum_cap()
            self.log("train/curriculum_cap", float(cap if cap is not None else -1), on_step=True)
        if self.env_steps >= self.algo.total_env_steps:
            # Stop on the env-step budget, not an epoch count: a resumed run with a larger budget
            # simply goes on (the data stream is endless, epochs carry no meaning here).
            self.trainer.should_stop = True

    def _optimise(self, opt, loss: torch.Tensor) -> torch.Tensor:
        opt.zero_grad(set_to_none=True)
        self.manual_backward(loss)
        self._all_reduce_gradients()
        grad_norm = torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.algo.max_grad_norm)
        opt.step()
        return grad_norm

    def _all_reduce_gradients(self) -> None:
        """Average gradients over ranks explicitly.

        The policy is called directly (``self.policy.forward_sequence``), not through the DDP
        wrapper's forward, so DDP's own reducer never arms; averaging here is the one sync and the
        DDP test checks that parameters stay identical across ranks.
        """
        if self.world_size <= 1 or not (dist.is_available() and dist.is_initialized()):
            return
        grads = [p.grad for p in self.policy.parameters() if p.grad is not None]
        if not grads:
            return
        flat = torch.cat([g.reshape(-1) for g in grads])
        dist.all_reduce(flat)
        flat /= self.world_size
        offset = 0
        for g in grads:
            g.copy_(flat[offset:offset + g.numel()].view_as(g))
            offset += g.numel()

    # ---- validation / test ------------------------------------------------------------------
    def val_dataloader(self) -> DataLoader:
        return DataLoader([0], batch_size=None)

    def validation_step(self, batch: Any, batch_idx: int) -> None:
        from gmn.eval.evaluate import evaluate_split

        def play(greedy: bool) -> dict:
            res = evaluate_split(self.policy, self.env_kwargs("val", False), self.env_cfg.data_dir, "val",
                                 episodes_per_room_type=max(1, self.eval_cfg.val_episodes), greedy=greedy,
                                 num_envs=self.eval_cfg.num_envs, seed=self.eval_cfg.episode_seed, device=self.device,
                                 total_episodes=self.eval_cfg.val_episodes, vocabulary=self.config.vocabulary)
            return res["overall"]["ALL"]

        overall = play(self.eval_cfg.greedy)
        sr = float(overall["SR"] or 0.0)
        self.log("val/SR", sr, prog_bar=True, sync_dist=True, batch_size=1)
        self.log("val/SPL", float(overall["SPL"] or 0.0), sync_dist=True, batch_size=1)
        if self.eval_cfg.val_greedy and not self.eval_cfg.greedy:
            sr_greedy = float(play(True)["SR"] or 0.0)
            self.log("val/SR_greedy", sr_greedy, sync_dist=True, batch_size=1)
            self.log("val/SR_mean", (sr + sr_greedy) / 2, sync_dist=True, batch_size=1)
        self.log("env_steps", float(self.env_steps), batch_size=1)

    def test_dataloader(self) -> DataLoader:
        return DataLoader([0], batch_size=None)

    def test_step(self, batch: Any, batch_idx: int) -> None:
        from gmn.eval.evaluate import run_test

        ckpt = getattr(self.trainer, "ckpt_path", None)
        run_dir = Path(self.trainer.log_dir or self.trainer.default_root_dir)
        results = run_test(self.policy, self.env_cfg, self.eval_cfg, run_dir, checkpoint=str(ckpt) if ckpt else None,
                           device=self.device, logger=self.logger)
        ours = results["ours"]["overall"]["ALL"]
        self.log("test/SR", float(ours["SR"]["mean"] or 0.0), batch_size=1)
        self.log("test/SPL", float(ours["SPL"]["mean"] or 0.0), batch_size=1)

    # ---- checkpoints ---------------------------------------------------------------------
    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint["gmn"] = {
            "schema_version": CHECKPOINT_SCHEMA_VERSION,
            "model_config": asdict(self.config),
            "algo": asdict(self.algo), "env": asdict(self.env_cfg), "evaluation": asdict(self.eval_cfg),
            "env_steps": self.env_steps, "updates": self.updates,
            "feature_source": self.feature_source,  # None: not known (not fitted here)
            # Only tensors and plain Python types, so Lightning's weights_only loading accepts the file.
            "rng": {"torch": torch.get_rng_state(), "numpy": _numpy_rng_to_plain(np.random.get_state()),
                    "python": random.getstate(),
                    "collector": self.collector.generator.get_state() if self.collector else None},
        }

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        meta = checkpoint.get("gmn")
        if meta is None:
            raise ValueError("checkpoint has no 'gmn' section: not a gmn checkpoint")
        if meta.get("schema_version") != CHECKPOINT_SCHEMA_VERSION:
            raise ValueError(f"checkpoint schema_version={meta.get('schema_version')!r}: this gmn reads {CHECKPOINT_SCHEMA_VERSION}")
        self.env_steps, self.updates = int(meta["env_steps"]), int(meta["updates"])
        if self.feature_source is None:  # setup("fit") reads the data itself; a test or validate run does not
            self.feature_source = meta.get("feature_source")
        rng = meta["rng"]
        torch.set_rng_state(rng["torch"])
        np.random.set_state(_numpy_rng_from_plain(rng["numpy"]))
        random.setstate(rng["python"])
        self._pending_collector_rng = rng.get("collector")

    def on_train_start(self) -> None:
        state = getattr(self, "_pending_collector_rng", None)
        if state is not None and self.collector is not None:
            self.collector.generator.set_state(state)
        self._apply_curriculum()


def _numpy_rng_to_plain(state: tuple) -> dict:
    name, keys, pos, has_gauss, cached = state
    return {"name": name, "keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
            "has_gauss": int(has_gauss), "cached": float(cached)}


def _numpy_rng_from_plain(d: dict) -> tuple:
    return (d["name"], d["keys"].numpy().astype(np.uint32), d["pos"], d["has_gauss"], d["cached"])
