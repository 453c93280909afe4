"""Tiny generated data (with images, for first-person frames) and two real evaluated runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from eval_helpers import tiny_module



@pytest.fixture(scope="session")
def eval_data(tiny_bench) -> Path:
    """The shared tiny generated kitchen with images (tests/conftest.py)."""
    return tiny_bench


@pytest.fixture(scope="session")
def two_runs(eval_data, tmp_path_factory) -> dict[str, Path]:
    """{"full": run_dir, "ls_gs": run_dir}: each evaluated by gmn.eval.evaluate.run_test (test_results.json)."""
    from gmn.eval.evaluate import run_test

    root = tmp_path_factory.mktemp("eval_runs")
    runs = {}
    for name, extra in (("full", ()), ("ls_gs", ("--model.config.temporal_scan", "false"))):
        run_dir = root / name
        module = tiny_module(eval_data, run_dir, *extra)
        run_test(module.policy, module.env_cfg, module.eval_cfg, run_dir=run_dir, checkpoint=None)
        assert json.loads((run_dir / "test_results.json").read_text())["episodes"] > 0
        runs[name] = run_dir
    return runs
