"""Fixtures of the edge-runtime tests: a tiny exported model folder (stream, with ResNet-18 and a
tiny random DETR), an image folder and a short video, a tiny scene root for sim-in-the-loop."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

# DDS (the dds adapter's tests) discovers peers by multicast on the default interface: pin
# every participant of this process and of its subprocesses (they inherit the environment) to
# loopback, before anything can import cyclonedds, and keep off domain 0 (a ROS 2 machine's default).
DDS_LOOPBACK_CONFIG = ('<CycloneDDS><Domain><General><Interfaces><NetworkInterface address="127.0.0.1"/>'
                       '</Interfaces></General></Domain></CycloneDDS>')
assert "cyclonedds" not in sys.modules, "cyclonedds was imported before the loopback pin"
os.environ["CYCLONEDDS_URI"] = DDS_LOOPBACK_CONFIG
os.environ["ROS_DOMAIN_ID"] = str(100 + os.getpid() % 100)  # parallel test runs rarely share a domain

TESTS = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(TESTS / "export"))  # gmn_export_helpers
sys.path.insert(0, str(TESTS / "envs"))  # tiny_scene (the env tests' hand-built scene writer)

from gmn_export_helpers import save_checkpoint, save_tiny_detr, tiny_config  # noqa: E402


@pytest.fixture(scope="session")
def edge_checkpoints(tmp_path_factory):
    root = tmp_path_factory.mktemp("edge_ckpt")
    return {m: save_checkpoint(root / f"{m}.ckpt", tiny_config(m), seed=0, done_bias=-4.0) for m in ("window", "stream")}


@pytest.fixture(scope="session")
def model_dir(tmp_path_factory, edge_checkpoints) -> Path:
    """A complete export: policy (stream) + resnet18 + detector (64x64 input)."""
    from gmn.export.onnx_export import export

    detr = save_tiny_detr(tmp_path_factory.mktemp("edge_detr") / "detr", {0: "refrigerator", 1: "sink", 2: "tv"})
    out = tmp_path_factory.mktemp("edge_model")
    export(str(edge_checkpoints["stream"]), str(out), detector=str(detr), detector_size=(64, 64))
    return out


@pytest.fixture(scope="session")
def policy_dirs(tmp_path_factory, edge_checkpoints) -> dict[str, Path]:
    """Policy-only exports (no perception) per memory mode, for sim-in-the-loop. Unverified at
    export (saves ~20 s): the sim test compares against PyTorch itself."""
    from gmn.export.onnx_export import export

    out = {}
    for mode, ckpt in edge_checkpoints.items():
        out[mode] = tmp_path_factory.mktemp(f"edge_policy_{mode}")
        export(str(ckpt), str(out[mode]), resnet=False, verify=False)
    return out


@pytest.fixture(scope="session")
def frames_dir(tmp_path_factory) -> Path:
    import cv2

    d = tmp_path_factory.mktemp("frames")
    rng = np.random.default_rng(0)
    for i in range(6):
        cv2.imwrite(str(d / f"{i:03d}.png"), rng.integers(0, 256, (120, 160, 3), dtype=np.uint8))
    return d


@pytest.fixture(scope="session")
def short_video(tmp_path_factory) -> Path:
    """A 4-frame MJPG video: the camera that dies mid-run."""
    import cv2

    path = tmp_path_factory.mktemp("video") / "four_frames.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (160, 120))
    rng = np.random.default_rng(1)
    for _ in range(4):
        writer.write(rng.integers(0, 256, (120, 160, 3), dtype=np.uint8))
    writer.release()
    return path


@pytest.fixture(scope="session")
def scene_root(tmp_path_factory) -> Path:
    from tiny_scene import write_split_root

    return write_split_root(tmp_path_factory.mktemp("edge_scenes"))
