"""``gmn model-info``: parameters and FLOPs per step of a configured policy (paper Table I).

FLOPs are counted with ``torch.utils.flop_counter.FlopCounterMode`` over one ``step`` at batch 1
with a *full* memory (all T slots valid, random contents, random scan states), i.e. the steady
state of an episode. Like every FlopCounterMode figure they count matrix products and convolutions
(``mm, addmm, bmm, convolution``, 2 FLOPs per multiply-add) and not elementwise work such as the
selective scan's exp/multiply recurrences or normalisation; perception (ResNet-18, DETR) is not
part of the policy and is not included.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import torch
from torch.utils.flop_counter import FlopCounterMode

from gmn.models.config import ModelConfig


def load_model_config(path: str | Path) -> ModelConfig:
    """ModelConfig from a LightningCLI YAML (``model.config``) or a plain YAML of ModelConfig fields."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"config {str(path)!r}: no such file (expected a LightningCLI YAML with model.config, "
                         "or a YAML of ModelConfig fields)")
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"config {str(path)!r}: expected a YAML mapping, got {type(data).__name__}")
    if "model" in data:
        model = data["model"] or {}
        data = model.get("config", model.get("init_args", {}).get("config", {})) or {}
    return ModelConfig.from_dict(data)


def steady_state(policy, batch_size: int = 1, seed: int = 0):
    """(obs, state) of a full-memory step: every slot filled, random memory and scan states."""
    g = torch.Generator().manual_seed(seed)
    n = policy.num_nodes
    obs = {
        "resnet": torch.rand(batch_size, 512, 7, 7, generator=g),
        "det_features": torch.randn(batch_size, n, 256, generator=g),
        "det_boxes": torch.rand(batch_size, n, 4, generator=g),
        "det_scores": torch.rand(batch_size, n, generator=g),
        "target": torch.randint(0, n, (batch_size,), generator=g),
    }
    s = policy.initial_state(batch_size)
    s = s._replace(
        memory=torch.randn(s.memory.shape, generator=g), memory_valid=torch.ones_like(s.memory_valid),
        scan_conv=torch.randn(s.scan_conv.shape, generator=g), scan_ssm=0.1 * torch.randn(s.scan_ssm.shape, generator=g),
        lstm_h=torch.randn(s.lstm_h.shape, generator=g), lstm_c=torch.randn(s.lstm_c.shape, generator=g),
    ).with_action(torch.zeros(batch_size, dtype=torch.long))
    return obs, s


def count_parameters(policy) -> dict[str, int]:
    """Trainable and frozen (requires_grad=False) parameters, and buffer elements (E, fixed priors)."""
    trainable = sum(p.numel() for p in policy.parameters() if p.requires_grad)
    frozen = sum(p.numel() for p in policy.parameters() if not p.requires_grad)
    buffers = sum(b.numel() for b in policy.buffers())
    return {"trainable": trainable, "frozen": frozen, "buffers": buffers}


def step_flops(policy, batch_size: int = 1) -> int:
    """FLOPs of one steady-state ``step`` (see the module docstring for what is counted)."""
    obs, state = steady_state(policy, batch_size)
    counter = FlopCounterMode(display=False)
    with torch.no_grad(), counter:
        policy.step(obs, state)
    return int(counter.get_total_flops())


def measure(config: ModelConfig) -> dict:
    """{'trainable', 'frozen', 'buffers', 'flops', 'num_nodes'} of the policy built from ``config``."""
    from gmn.models.build import build_policy

    policy = build_policy(config).eval()
    return {**count_parameters(policy), "flops": step_flops(policy), "num_nodes": policy.num_nodes}


def model_info(
    config: str = "configs/ai2thor.yaml",
    memory_length: Optional[int] = None,
    sequence_model: Optional[str] = None,
    memory_mode: Optional[str] = None,
) -> None:
    """Print parameters and FLOPs per step of the policy a config describes.

    Args:
        config: a LightningCLI YAML (model config at ``model.config``) or a YAML of ModelConfig fields.
        memory_length: override T.
        sequence_model: override 'mamba' / 'transformer'.
        memory_mode: override 'window' / 'write_back' / 'stream'.
    """
    cfg = load_model_config(config).to_dict()
    for key, value in (("memory_length", memory_length), ("sequence_model", sequence_model), ("memory_mode", memory_mode)):
        if value is not None:
            cfg[key] = value
    model_config = ModelConfig.from_dict(cfg)
    m = measure(model_config)
    rows = [
        ("config", str(config)),
        ("vocabulary / N", f"{model_config.vocabulary} / {m['num_nodes']}"),
        ("sequence model", model_config.sequence_model),
        ("memory", f"{model_config.memory_mode}, T={model_config.memory_length}"),
        ("params trainable", f"{m['trainable']:,} ({m['trainable'] / 1e6:.2f} M)"),
        ("params frozen", f"{m['frozen']:,}"),
        ("buffers (E, fixed priors)", f"{m['buffers']:,}"),
        ("FLOPs / step (batch 1, full memory)", f"{m['flops']:,} ({m['flops'] / 1e9:.3f} G)"),
    ]
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"{key:<{width}}  {value}")
    print("(FLOPs: matmuls and convolutions only, FlopCounterMode; perception models excluded)")
