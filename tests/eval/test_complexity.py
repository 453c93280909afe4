"""Table I measurement: live-tensor peak tracking, and the table for both variants on a tiny config."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
import torch

from gmn.eval.complexity import LiveTensorBytes, complexity
from gmn.models.build import build_policy
from gmn.models.info import count_parameters, load_model_config

DEBUG = str(Path(__file__).resolve().parents[2] / "configs" / "debug.yaml")


def test_live_tensor_bytes_counts_peak_and_releases():
    w = torch.ones(100)
    with LiveTensorBytes(static=[w]) as tr:
        a = w * 2  # 400 bytes
        b = a.view(10, 10)  # a view: same storage, not counted twice
        c = torch.zeros(1000)  # 4000 bytes
        assert tr.current == 4400
        del a, b, c
        assert tr.current == 0
        w.add_(1)  # in place on a static tensor: nothing new
    assert tr.peak == 4400 and tr.current == 0


def test_complexity_table_for_both_variants(tmp_path):
    rows = complexity(config=DEBUG, memory_length=6, steps=2, warmup=1, rounds=3, out=str(tmp_path), device="cpu")
    assert [r["sequence_model"] for r in rows] == ["transformer", "mamba", "mamba"]
    assert [r["memory_mode"] for r in rows] == ["window", "window", "stream"]
    base = load_model_config(DEBUG)
    for r in rows:
        cfg = replace(base, memory_length=6, sequence_model=r["sequence_model"], memory_mode=r["memory_mode"])
        params = count_parameters(build_policy(cfg))["trainable"]
        assert r["params"] == params and r["T"] == 6
        assert r["flops"] > 0 and r["steps_per_s"] > 0
        assert r["peak_bytes"] > 4 * params  # at least the fp32 weights
        assert r["rounds"] == 3 and r["steps_per_s_min"] <= r["steps_per_s"] <= r["steps_per_s_max"]
    md = (tmp_path / "complexity.md").read_text()
    assert "T6-Transformer variant" in md and "T6-Graph-MambaNav" in md and "Device: CPU" in md
    assert "MKL dispatch " in md  # Table I on a CPU names the code path its products ran on
    assert "median of 3 interleaved rounds" in md
    assert (tmp_path / "complexity.csv").read_text().count("\n") == 4


def test_complexity_bad_input_is_a_message(tmp_path):
    with pytest.raises(SystemExit, match="no such file"):
        complexity(config=str(tmp_path / "missing.yaml"))
    with pytest.raises(SystemExit, match="steps"):
        complexity(config=DEBUG, steps=0)
    with pytest.raises(SystemExit, match="rounds"):
        complexity(config=DEBUG, rounds=0)
    with pytest.raises(SystemExit, match="batch_size"):
        complexity(config=DEBUG, batch_size=0)


def test_complexity_at_a_training_batch_counts_env_steps(tmp_path):
    rows = complexity(config=DEBUG, memory_length=6, steps=2, warmup=1, rounds=1, batch_size=3, device="cpu",
                      stream=False, out=str(tmp_path))
    assert [r["batch_size"] for r in rows] == [3, 3] and all(r["steps_per_s"] > 0 for r in rows)
    assert "batch 3 (steps/s counts env steps" in (tmp_path / "complexity.md").read_text()
