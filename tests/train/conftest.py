"""A tiny generated benchmark shared by the training tests (one small kitchen, ~200 states)."""

from __future__ import annotations

from pathlib import Path

import pytest

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory) -> Path:
    from gmn.envs.synth.generate import synth

    root = tmp_path_factory.mktemp("tiny_bench")
    synth(out=str(root), scenes_per_type=1, seed=0, room_types=["kitchen"], room_size=(2.5, 3.0), images=False,
          progress=False)
    return root
