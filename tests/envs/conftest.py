"""Fixtures of the env tests: tiny scenes in the offline format (``tiny_scene.py``, docs/data_format.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tiny_scene import KITCHEN_VISIBILITY, LIVING_VISIBILITY, write_scene, write_split_root


@pytest.fixture(scope="session")
def thor_root(tmp_path_factory) -> Path:
    """An AI2-THOR-style root (no splits.json): FloorPlan1 train, 21 val, 22 test, 201 living room train."""
    root = tmp_path_factory.mktemp("thor_offline")
    write_scene(root, "FloorPlan1", KITCHEN_VISIBILITY, seed=1, images=True)
    write_scene(root, "FloorPlan21", KITCHEN_VISIBILITY, seed=21)
    write_scene(root, "FloorPlan22", KITCHEN_VISIBILITY, seed=22)
    write_scene(root, "FloorPlan201", LIVING_VISIBILITY, seed=201)
    return root


@pytest.fixture(scope="session")
def synth_root(tmp_path_factory) -> Path:
    """A generator-style root with splits.json and room types in metadata.json."""
    return write_split_root(tmp_path_factory.mktemp("synth"))


@pytest.fixture
def scene_copy(tmp_path):
    """Factory: a fresh writable kitchen scene to corrupt in a test."""

    def make(name: str = "FloorPlan1") -> Path:
        return write_scene(tmp_path, name, KITCHEN_VISIBILITY, seed=3)

    return make
