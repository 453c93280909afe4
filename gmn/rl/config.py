"""``AlgoConfig``: the RL algorithm's settings (LightningCLI ``model.algo.*``), beside the algorithm."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Optional


@dataclass
class AlgoConfig:
    """The RL algorithm. Defaults are the paper's A3C recipe (docs/task.md), run synchronously (A2C)."""

    algorithm: Literal["a2c", "ppo", "dagger"] = "a2c"
    """'a2c' (paper recipe, one update per rollout), 'ppo' (clipped, epochs, minibatches by env) or
    'dagger' (imitation of the shortest-path expert on the states the mixed policy visits)."""
    num_envs: int = 8
    """Environments per rank, stepped together; the policy is batched over them."""
    rollout_steps: int = 50
    """Steps per environment per rollout (BPTT length)."""
    total_env_steps: int = 1_000_000
    """Stop training after this many environment steps (summed over envs and ranks)."""
    lr: float = 1e-4
    """Adam learning rate."""
    lr_schedule: Literal["constant", "linear"] = "constant"
    """'linear': the learning rate falls linearly from ``lr`` to 0 at ``total_env_steps`` (a
    function of the env-step counter, so a resumed run continues the same schedule)."""
    gamma: float = 0.99
    """Discount."""
    gae_lambda: float = 1.0
    """GAE λ (1.0: the A3C n-step return)."""
    entropy_coef: float = 0.01
    """Entropy bonus coefficient."""
    value_coef: float = 0.5
    """Value loss coefficient."""
    max_grad_norm: float = 100.0
    """Gradient-norm clip."""
    ppo_epochs: int = 4
    """PPO: epochs over each rollout."""
    ppo_minibatches: int = 2
    """PPO: minibatches per epoch, drawn by environment so sequences stay whole."""
    ppo_clip: float = 0.2
    """PPO: ratio clip."""
    imitation_coef: float = 0.0
    """Weight of the expert-action cross-entropy: dagger's loss (use 1.0); with a2c/ppo an
    auxiliary loss (0: off, the paper recipe)."""
    imitation_target: Literal["action", "optimal_set"] = "action"
    """What the cross-entropy imitates: the expert's one action ('action', ties broken by action
    index) or the set of all actions on a shortest path ('optimal_set': −log Σ_optimal π)."""
    false_done_coef: float = 0.0
    """dagger: weight of −log(1 − π(Done)) on states where Done is wrong (a premature Done fails
    the episode, a late one costs a step); 0: off. ``policy_loss`` includes it."""
    distance_coef: float = 0.0
    """Weight of an auxiliary loss: the squared error of ``model.config.distance_head``'s
    prediction of the steps left to the target (the offline graph's shortest-path distance from
    each visited state, capped at ``distance_cap`` and divided by it). Any algorithm; needs the
    head. 0: off (docs/training.md, *A wider model and an auxiliary distance head*)."""
    distance_cap: int = 10
    """Distances beyond this many steps count as this many (the target is far: how far matters less)."""
    expert_mix_start: float = 1.0
    """dagger: β at the start, the probability that an env takes the expert's action at a step."""
    expert_mix_end: float = 0.0
    """dagger: β after ``expert_mix_steps`` env steps (linear decay in between)."""
    expert_mix_steps: int = 30_000
    """dagger: env steps over which β decays from ``expert_mix_start`` to ``expert_mix_end``."""
    dagger_replay: int = 0
    """dagger: extra gradient steps per rollout, each on a past rollout drawn from the last
    ``dagger_buffer`` (DAgger trains on the aggregate of the data so far; 0: fresh rollout only)."""
    dagger_buffer: int = 16
    """dagger: rollouts kept for replay."""
    ema_decay: float = 0.0
    """An exponential moving average of the weights, updated after each rollout's update:
    θ̄ ← ema_decay · θ̄ + (1 − ema_decay) · θ (Lightning's ``EMAWeightAveraging``). Validation, every
    checkpoint's ``state_dict`` (so ``gmn test``, ``gmn export``, ``algo.init_weights``) and the
    model after fit use θ̄; the rollouts keep acting with θ, which a checkpoint keeps for a resume.
    0: off (docs/training.md, *Averaged weights*)."""
    seed: int = 0
    """Base seed; rank r uses seed + 1000·r for its environments and sampling."""
    init_weights: Optional[str] = None
    """Start from the policy weights of this gmn checkpoint (a fine-tune, e.g. PPO from a DAgger
    policy): a new run with its own optimiser, step count and algorithm; the model config must equal
    the checkpoint's. Ignored when resuming (``--ckpt_path``), which restores everything."""

    def lr_at(self, env_steps: int) -> float:
        """The learning rate at ``env_steps``."""
        if self.lr_schedule == "linear":
            return self.lr * max(0.0, 1.0 - env_steps / self.total_env_steps)
        return self.lr

    def expert_mix(self, env_steps: int) -> float:
        """β at ``env_steps`` (0 unless algorithm is 'dagger')."""
        if self.algorithm != "dagger":
            return 0.0
        frac = min(1.0, env_steps / max(1, self.expert_mix_steps))
        return self.expert_mix_start + frac * (self.expert_mix_end - self.expert_mix_start)

    def __post_init__(self) -> None:
        if self.algorithm not in ("a2c", "ppo", "dagger"):
            raise ValueError(f"algo.algorithm={self.algorithm!r}: expected 'a2c', 'ppo' or 'dagger'")
        if self.algorithm == "dagger" and not self.imitation_coef > 0:
            raise ValueError(f"algo.imitation_coef={self.imitation_coef!r}: expected > 0 with algorithm 'dagger'")
        for name in ("expert_mix_start", "expert_mix_end"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"algo.{name}={getattr(self, name)!r}: expected a probability in [0, 1]")
        if self.lr_schedule not in ("constant", "linear"):
            raise ValueError(f"algo.lr_schedule={self.lr_schedule!r}: expected 'constant' or 'linear'")
        if self.imitation_target not in ("action", "optimal_set"):
            raise ValueError(f"algo.imitation_target={self.imitation_target!r}: expected 'action' or 'optimal_set'")
        if self.false_done_coef < 0:
            raise ValueError(f"algo.false_done_coef={self.false_done_coef!r}: expected >= 0")
        if self.distance_coef < 0:
            raise ValueError(f"algo.distance_coef={self.distance_coef!r}: expected >= 0")
        if self.distance_cap < 1:
            raise ValueError(f"algo.distance_cap={self.distance_cap!r}: expected an integer >= 1")
        if self.imitation_coef < 0:
            raise ValueError(f"algo.imitation_coef={self.imitation_coef!r}: expected >= 0")
        if self.dagger_replay < 0:
            raise ValueError(f"algo.dagger_replay={self.dagger_replay!r}: expected an integer >= 0")
        for name in ("num_envs", "rollout_steps", "total_env_steps", "ppo_epochs", "ppo_minibatches", "dagger_buffer"):
            if getattr(self, name) < 1:
                raise ValueError(f"algo.{name}={getattr(self, name)!r}: expected an integer >= 1")
        if self.algorithm == "ppo" and self.num_envs % self.ppo_minibatches:
            raise ValueError(f"algo.ppo_minibatches={self.ppo_minibatches}: expected a divisor of num_envs={self.num_envs}")
        if not 0.0 <= self.ema_decay < 1.0:
            raise ValueError(f"algo.ema_decay={self.ema_decay!r}: expected a decay in [0, 1) (0: no averaging)")
        if not 0 < self.lr:
            raise ValueError(f"algo.lr={self.lr!r}: expected a positive learning rate")
