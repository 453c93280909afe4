"""Tiny checkpoints and a tiny random DETR for the export / edge-runtime / edge-sim tests.

Imported by tests/export/conftest.py and tests/edge_runtime/conftest.py (which puts this folder
on sys.path); unique basename because pytest runs in prepend import mode.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import torch

from gmn.models.build import build_policy
from gmn.models.config import ModelConfig


def tiny_config(mode: str = "stream", **kw) -> ModelConfig:
    """The ai2thor vocabulary (N = 22) with small widths, so export + parity take a few seconds."""
    base = dict(d_model=32, lstm_hidden=64, memory_length=4, spatial_layers=1, temporal_layers=1,
                memory_mode=mode, d_state=4, visual_channels=16, fusion_channels=8)
    base.update(kw)
    return ModelConfig(**base)


# What the tiny checkpoints say they were trained on: DETR features and the seed-0 random backbone,
# so exports with a DETR detector (or none) and the default ResNet match it.
DETR_SEED0 = {"det_features": "detr-decoder", "resnet": "random-seed-0", "roi_seed": None}


def save_checkpoint(path: Path, config: ModelConfig, seed: int = 0, done_bias: float = 0.0,
                    feature_source: dict | None = DETR_SEED0) -> Path:
    """A checkpoint in the Lightning module's format (policy.<k> keys, gmn section).

    ``done_bias`` is added to the Done logit (negative: episodes run longer in sim tests)."""
    torch.manual_seed(seed)
    policy = build_policy(config)
    with torch.no_grad():  # non-trivial LSTM / head weights so actions vary between steps
        for p in policy.parameters():
            p.add_(torch.randn_like(p) * 0.05)
        policy.actor.weight.mul_(30.0)  # spread the logits: greedy actions then change with the input
        policy.actor.bias[config.num_actions - 1] += done_bias
    ckpt = {"state_dict": {f"policy.{k}": v for k, v in policy.state_dict().items()},
            "gmn": {"schema_version": 1, "model_config": asdict(config), "env_steps": 0,
                    "feature_source": feature_source}}
    torch.save(ckpt, path)
    return path


def save_tiny_detr(path: Path, id2label: dict[int, str], seed: int = 0) -> Path:
    """A randomly initialised DETR (tiny ResNet backbone, 1+1 layers, d_model 256, 10 queries),
    saved with save_pretrained: no timm, no pretrained download."""
    from transformers import DetrConfig, DetrForObjectDetection, ResNetConfig

    torch.manual_seed(seed)
    backbone = ResNetConfig(embedding_size=8, hidden_sizes=[8, 16, 16, 32], depths=[1, 1, 1, 1], layer_type="basic",
                            out_features=["stage4"])
    config = DetrConfig(backbone_config=backbone, d_model=256, encoder_layers=1, decoder_layers=1,
                        encoder_ffn_dim=32, decoder_ffn_dim=32, encoder_attention_heads=2, decoder_attention_heads=2,
                        num_queries=10, num_labels=len(id2label), id2label=id2label,
                        label2id={v: k for k, v in id2label.items()})
    model = DetrForObjectDetection(config).eval()
    with torch.no_grad():  # confident classes, so some categories pass the score threshold
        model.class_labels_classifier.weight.mul_(40.0)
    model.save_pretrained(str(path))
    return path
