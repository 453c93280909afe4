"""Fixtures of the export tests: tiny checkpoints per memory mode and a tiny random DETR."""

from __future__ import annotations

import pytest

from gmn_export_helpers import save_checkpoint, save_tiny_detr, tiny_config

# A COCO-style label set: three classes that map to ai2thor categories, one that does not.
COCO_LIKE = {0: "refrigerator", 1: "sink", 2: "tv", 3: "person"}


@pytest.fixture(scope="session")
def checkpoints(tmp_path_factory):
    """memory_mode (and ``stream_view_change``: the stream with the view-change input) -> tiny checkpoint path."""
    root = tmp_path_factory.mktemp("ckpt")
    ckpts = {m: save_checkpoint(root / f"{m}.ckpt", tiny_config(m), seed=1) for m in ("window", "write_back", "stream")}
    ckpts["stream_view_change"] = save_checkpoint(root / "stream_view_change.ckpt",
                                                  tiny_config("stream", view_change=True), seed=2)
    return ckpts


@pytest.fixture(scope="session")
def tiny_detr(tmp_path_factory):
    return save_tiny_detr(tmp_path_factory.mktemp("detr") / "detr", COCO_LIKE)
