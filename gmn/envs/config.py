"""``EnvConfig`` (LightningCLI ``model.env.*``) and the gmn/ObjectNav-v0 keyword arguments built from it.

``eval_env_kwargs`` is the one place the evaluation environment is described: validation, ``gmn
test``, ``gmn trajectories`` and ``gmn edge-sim`` all make their env from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Optional


@dataclass
class EnvConfig:
    """The ObjectNav environments (gmn/ObjectNav-v0) used for training, validation and test."""

    data_dir: str = "data/quickstart"
    """Root of the offline scenes (built-in benchmark or AI2-THOR offline data)."""
    room_types: Optional[list[str]] = None
    """Restrict to these room types (None: all in the data)."""
    synth_scenes_per_type: Optional[int] = None
    """If data_dir has no scenes, generate the built-in benchmark there with this many scenes per
    room type (`gmn data synth`) before training; None: a missing data_dir is an error."""
    synth_seed: int = 0
    """Seed of that generation."""
    synth_room_size: Optional[tuple[float, float]] = None
    """(min, max) room side in metres for generated scenes; None: the generator's per-type default."""
    synth_images: bool = True
    """Also write images.hdf5 (needed for first-person trajectory frames, not for training)."""
    max_steps: int = 30
    """Training step limit (field default 30)."""
    eval_max_steps: Optional[int] = None
    """Evaluation step limit; None: the protocol's 100 (200 in living rooms)."""
    obs_source: Literal["memory", "hdf5"] = "memory"
    """'memory': each scene's observations are read once into a per-process table (an array lookup
    per step; ``GMN_OBS_CACHE_MB`` bounds it, default 4096); 'hdf5': one HDF5 read per step (big scenes)."""
    expert_labels: Literal["shortest", "approach"] = "shortest"
    """Imitation labels (``info["expert_mask"]``, read by ``imitation_target: optimal_set``):
    'shortest': every action that starts a shortest path, Done at the first state where the target
    is visible; 'approach': at such a state MoveAhead too, while it keeps the target visible — the
    policy may walk on until Done is unambiguous (docs/training.md)."""
    vectorization: Literal["sync", "async"] = "sync"
    """'sync': envs in this process (cheap offline data); 'async': one worker process per env."""
    shaping_coef: float = 0.0
    """L-sTDE shaping reward: + coef × decrease of the shortest-path distance (0: off, paper recipe)."""
    collision_penalty: float = 0.0
    """Training reward − penalty for a move that changes nothing (a MoveAhead into a wall); 0: off
    (paper recipe). Evaluation always uses the protocol's rewards."""
    curriculum_start: Optional[int] = None
    """Warm-up curriculum (VTNet): start states at most this many steps from a target; None: off."""
    curriculum_growth_steps: int = 20_000
    """Raise the curriculum cap by one every this many env steps."""
    curriculum_max: Optional[int] = None
    """Cap after which the curriculum is switched off (starts anywhere); None: never capped."""

    def __post_init__(self) -> None:
        if self.max_steps < 1:
            raise ValueError(f"env.max_steps={self.max_steps!r}: expected an integer >= 1")
        if self.obs_source not in ("memory", "hdf5"):
            raise ValueError(f"env.obs_source={self.obs_source!r}: expected 'memory' or 'hdf5'")
        if self.expert_labels not in ("shortest", "approach"):
            raise ValueError(f"env.expert_labels={self.expert_labels!r}: expected 'shortest' or 'approach'")
        if self.vectorization not in ("sync", "async"):
            raise ValueError(f"env.vectorization={self.vectorization!r}: expected 'sync' or 'async'")
        if not (isinstance(self.collision_penalty, (int, float)) and self.collision_penalty >= 0):
            raise ValueError(f"env.collision_penalty={self.collision_penalty!r}: expected a number >= 0")
        if self.curriculum_start is not None and self.curriculum_start < 1:
            raise ValueError(f"env.curriculum_start={self.curriculum_start!r}: expected None or an integer >= 1")


def _scene_kwargs(env: EnvConfig, split: str, vocabulary: str) -> dict[str, Any]:
    kw: dict[str, Any] = {"data_dir": env.data_dir, "split": split, "vocabulary": vocabulary,
                          "obs_source": env.obs_source}
    if env.room_types is not None:
        kw["room_types"] = list(env.room_types)
    return kw


def eval_env_kwargs(env: EnvConfig, split: str, vocabulary: str) -> dict[str, Any]:
    """gmn/ObjectNav-v0 keyword arguments for evaluating on ``split``: the protocol's step limit
    (100, 200 in living rooms) unless ``env.eval_max_steps``; no shaping, no curriculum."""
    kw = _scene_kwargs(env, split, vocabulary)
    if env.eval_max_steps is not None:
        kw["max_steps"] = env.eval_max_steps
    return kw


def train_env_kwargs(env: EnvConfig, vocabulary: str, split: str = "train") -> dict[str, Any]:
    """gmn/ObjectNav-v0 keyword arguments of the training envs: training step limit, expert labels, shaping,
    collision penalty."""
    kw = _scene_kwargs(env, split, vocabulary)
    kw.update(max_steps=env.max_steps, expert_labels=env.expert_labels, shaping_coef=env.shaping_coef,
              collision_penalty=env.collision_penalty)
    return kw
