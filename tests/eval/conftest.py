"""Tiny generated data (with images, for first-person frames) and two real evaluated runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@pytest.fixture(scope="session")
def eval_data(tmp_path_factory) -> Path:
    from gmn.envs.synth.generate import synth

    root = tmp_path_factory.mktemp("eval_bench")
    synth(out=str(root), scenes_per_type=1, seed=0, room_types=["kitchen"], room_size=(2.5, 3.0), images=True,
          progress=False)
    return root


def tiny_module(data_dir: Path, run_dir: Path, *extra: str):
    """A NavigationModule from configs/debug.yaml (untrained: a real, tiny policy) on ``data_dir``."""
    from gmn.train.cli import lightning_main

    args = ["--config", str(CONFIGS / "debug.yaml"), "--model.env.data_dir", str(data_dir),
            "--trainer.default_root_dir", str(run_dir), "--trainer.enable_progress_bar", "false",
            "--trainer.logger", "false", "--model.evaluation.test_episodes_per_room_type", "4", *extra]
    return lightning_main(["test", *args], run=False).model


@pytest.fixture(scope="session")
def two_runs(eval_data, tmp_path_factory) -> dict[str, Path]:
    """{"full": run_dir, "ls_gs": run_dir}: each evaluated by gmn.eval.evaluate.run_test (test_results.json)."""
    from gmn.eval.evaluate import run_test

    root = tmp_path_factory.mktemp("eval_runs")
    runs = {}
    for name, extra in (("full", ()), ("ls_gs", ("--model.config.temporal_scan", "false"))):
        run_dir = root / name
        module = tiny_module(eval_data, run_dir, *extra)
        run_test(module, run_dir=run_dir, checkpoint=None)
        assert json.loads((run_dir / "test_results.json").read_text())["episodes"] > 0
        runs[name] = run_dir
    return runs
