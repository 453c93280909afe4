"""Fixtures shared by every test folder."""

from __future__ import annotations

from pathlib import Path

import pytest

import gmn  # noqa: F401  before any test imports torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)


@pytest.fixture
def tiny_config():
    """A fresh ModelConfig of a tiny stream-mode model (d = 16, one layer each): fast to build,
    step, train and export, with every piece of the paper's architecture present."""
    from gmn.models.config import ModelConfig

    return ModelConfig(d_model=16, spatial_layers=1, temporal_layers=1, memory_length=4, memory_mode="stream",
                       attention_heads=2, d_state=4, expand=1, visual_channels=8, action_embedding=4,
                       fusion_channels=4, lstm_hidden=32, lstm_layers=1)


@pytest.fixture(scope="session")
def tiny_bench(tmp_path_factory) -> Path:
    """One small generated kitchen (~200 states, with images) from the built-in benchmark, made
    once per test session and shared by the training, evaluation and trajectory tests."""
    from gmn.envs.synth.generate import synth

    root = tmp_path_factory.mktemp("tiny_bench")
    synth(out=str(root), scenes_per_type=1, seed=0, room_types=["kitchen"], room_size=(2.5, 3.0), images=True,
          progress=False)
    return root
