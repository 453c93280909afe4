"""``EvalConfig``: validation during training and ``gmn test`` (LightningCLI ``model.evaluation.*``)."""

from __future__ import annotations

import math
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
    sample_done_offset: float = 0.0
    """Added to the policy's Done logit when ``gmn test`` samples its actions (the sampled "ours" row;
    greedy rows, the baselines, training and in-training validation are unchanged): a stop calibration
    chosen on val scenes. A sampled policy draws Done with some probability at every step where the
    target is seen, so over the several steps of an approach it often stops early; a negative offset
    lowers that probability (docs/evaluation.md, *Calibrating the stop*)."""
    sample_temperature: float = 1.0
    """When ``gmn test`` samples its actions, they are drawn from softmax(logits / temperature) (after
    ``sample_done_offset``); 1 is the policy's own distribution, towards 0 it approaches greedy. Like
    the offset it touches only the sampled "ours" row, chosen on val scenes (docs/evaluation.md,
    *Sampling temperature*)."""
    num_envs: int = 8
    """Env copies stepped together during evaluation."""
    episode_seed: int = 0
    """Seed of the fixed evaluation episode lists."""
    split: str = "test"
    """Split ``gmn test`` plays: ``test`` (the final number; ``test_results.*``) or ``val`` (choosing a
    checkpoint or a recipe without touching the test scenes; ``val_results.*``, which ``gmn report``
    never reads)."""

    def __post_init__(self) -> None:
        if not (isinstance(self.sample_done_offset, (int, float)) and not isinstance(self.sample_done_offset, bool)
                and math.isfinite(self.sample_done_offset)):
            raise ValueError(f"evaluation.sample_done_offset={self.sample_done_offset!r}: expected a finite number "
                             "(0: none; negative: Done less often)")
        t = self.sample_temperature
        if not (isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t) and t > 0):
            raise ValueError(f"evaluation.sample_temperature={t!r}: expected a finite number > 0 "
                             "(1: the policy's own distribution; smaller: closer to greedy)")
        if self.split not in ("test", "val"):
            raise ValueError(f"evaluation.split={self.split!r}: expected 'test' or 'val'")
