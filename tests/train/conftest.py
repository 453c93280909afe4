"""Fixtures of the training tests."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def tiny_data(tiny_bench) -> Path:
    """The shared tiny generated kitchen (tests/conftest.py)."""
    return tiny_bench
