"""``EvalConfig``: validation during training and ``gmn test`` (LightningCLI ``model.evaluation.*``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class EvalConfig:
    """Validation during training and `gmn test`."""

    val_episodes: int = 40
    """Episodes per validation pass (fixed list, val split)."""
    test_episodes_per_room_type: int = 250
    """Test episodes per room type (paper: 250)."""
    runs: int = 3
    """Repeated test runs -> mean ± std (paper: 3)."""
    greedy: bool = False
    """Greedy (argmax) actions; False samples from the policy as the field's evaluation code does."""
    val_greedy: bool = False
    """Validation also plays its episodes with greedy (argmax) actions and logs ``val/SR_greedy`` and
    ``val/SR_mean`` (the mean of the two SRs), so a checkpoint can be chosen for both ways of acting
    (``ModelCheckpoint(monitor="val/SR_mean")``; docs/training.md, *Choosing the checkpoint*)."""
    num_envs: int = 8
    """Env copies stepped together during evaluation."""
    episode_seed: int = 0
    """Seed of the fixed evaluation episode lists."""
    split: str = "test"
    """Split ``gmn test`` plays: ``test`` (the final number; ``test_results.*``) or ``val`` (choosing a
    checkpoint or a recipe without touching the test scenes; ``val_results.*``, which ``gmn report``
    never reads)."""

    def __post_init__(self) -> None:
        if self.split not in ("test", "val"):
            raise ValueError(f"evaluation.split={self.split!r}: expected 'test' or 'val'")
