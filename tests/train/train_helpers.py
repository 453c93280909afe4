"""Helpers of the training tests (a uniquely named module: several test folders have a conftest.py)."""

from __future__ import annotations

from pathlib import Path

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def debug_args(data_dir: Path, run_dir: Path, *extra: str) -> list[str]:
    """`gmn fit` arguments for configs/debug.yaml pointed at the tiny data and a temp run dir."""
    return ["--config", str(CONFIGS / "debug.yaml"), "--model.env.data_dir", str(data_dir),
            "--trainer.default_root_dir", str(run_dir), "--trainer.enable_progress_bar", "false",
            "--trainer.logger", "false", *extra]
