"""Lightning callbacks that keep infrastructure out of the algorithm loop."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import lightning as L
import torch


def parameter_digest(module: torch.nn.Module) -> str:
    """SHA-256 over all parameters in name order: equal digests <=> bit-identical weights."""
    h = hashlib.sha256()
    for name, p in sorted(module.named_parameters()):
        h.update(name.encode())
        h.update(p.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


class ParameterDigest(L.Callback):
    """Write each rank's parameter digest at the end of fit to ``<out_dir>/rank<r>.json``.

    A cheap check that data-parallel ranks stayed in sync (they must hold identical weights).
    """

    def __init__(self, out_dir: str) -> None:
        self.out_dir = Path(out_dir)

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        info = {"rank": trainer.global_rank, "world_size": trainer.world_size, "digest": parameter_digest(pl_module),
                "env_steps": getattr(pl_module, "env_steps", None), "updates": getattr(pl_module, "updates", None)}
        (self.out_dir / f"rank{trainer.global_rank}.json").write_text(json.dumps(info))
