"""scripts/bench_env_batch.py: every column is measured and the training-step rates follow from them."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("bench_env_batch", ROOT / "scripts" / "bench_env_batch.py")
batch = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(batch)


def test_the_training_step_rates_combine_the_measured_rollout_and_update(tiny_bench, tiny_config):
    r = batch.bench(tiny_config, str(tiny_bench), 2, iters=1)
    assert r["E"] == 2
    assert all(r[k] > 0 for k in ("env_ms", "step_ms", "rollout_sps", "update_ms", "update_sps", "one", "two"))
    n = 2 * batch.STEPS
    rollout_s, update_s = n / r["rollout_sps"], r["update_ms"] / 1e3
    assert r["update_sps"] == pytest.approx(n / update_s)
    assert r["one"] == pytest.approx(n / (rollout_s + update_s))
    assert r["two"] == pytest.approx(n / (rollout_s + 2 * update_s)) and r["two"] < r["one"]


def test_a_non_positive_env_count_is_refused(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["bench_env_batch.py", "--num_envs", "16", "0"])
    with pytest.raises(SystemExit):
        batch.main()
    assert "--num_envs [16, 0]: expected positive env counts" in capsys.readouterr().err
