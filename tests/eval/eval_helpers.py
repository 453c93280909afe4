"""Helpers of the evaluation tests (uniquely named: several test folders have a conftest.py)."""

from __future__ import annotations

from pathlib import Path

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def tiny_module(data_dir: Path, run_dir: Path, *extra: str):
    """A NavigationModule from configs/debug.yaml (untrained: a real, tiny policy) on ``data_dir``."""
    from gmn.train.cli import lightning_main

    args = ["--config", str(CONFIGS / "debug.yaml"), "--model.env.data_dir", str(data_dir),
            "--trainer.default_root_dir", str(run_dir), "--trainer.enable_progress_bar", "false",
            "--trainer.logger", "false", "--model.evaluation.test_episodes_per_room_type", "4", *extra]
    return lightning_main(["test", *args], run=False).model
