"""What a gmn checkpoint holds for the model, and the policy rebuilt from it alone.

The trainer writes ``checkpoint["gmn"]`` (``schema_version``, ``model_config`` and its run state)
beside Lightning's ``state_dict`` (the policy's tensors under ``policy.``); export, evaluation and
a fine-tune read it back here, without Lightning: the checkpoint describes itself.
"""

from __future__ import annotations

import os

import torch

from gmn.models.build import build_policy
from gmn.models.config import ModelConfig

CHECKPOINT_SCHEMA_VERSION = 1
POLICY_PREFIX = "policy."  # the LightningModule's attribute name: its keys in checkpoint["state_dict"]


def load_policy_from_checkpoint(path: str | os.PathLike, map_location: str = "cpu"):
    """Rebuild the policy from a checkpoint alone (config inside); returns (policy, gmn metadata)."""
    ckpt = torch.load(path, map_location=map_location, weights_only=False)
    meta = ckpt.get("gmn")
    if meta is None:
        raise ValueError(f"{path}: not a gmn checkpoint (no 'gmn' section)")
    config = ModelConfig.from_dict(meta["model_config"])
    policy = build_policy(config)
    state = {k[len(POLICY_PREFIX):]: v for k, v in ckpt["state_dict"].items() if k.startswith(POLICY_PREFIX)}
    policy.load_state_dict(state)
    policy.eval()
    return policy, meta
