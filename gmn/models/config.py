"""Model configuration: every switch of the paper's tables (I, IV, V) is a field here.

The dataclass *is* the schema: LightningCLI exposes it as ``--model.config.*`` and YAML files in
``configs/`` mirror it key for key. Checkpoints store it so a model rebuilds from the checkpoint
alone.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Literal, Optional

MemoryMode = Literal["window", "write_back", "stream"]
EdgePrior = Literal["llm_learnable", "llm_fixed", "random_learnable", "random_fixed"]
Ordering = Literal["target", "random", "degree"]
SequenceModel = Literal["mamba", "transformer"]
TemporalOrder = Literal["chronological", "reversed"]


@dataclass
class ModelConfig:
    """Graph-MambaNav encoder and LSTM actor-critic."""

    vocabulary: str = "ai2thor"
    """Object vocabulary (shipped name or JSON path); fixes N, the number of graph nodes."""
    text_embeddings: str = "minilm"
    """Category text embeddings E: a shipped table name or a GloVe-format text file path."""
    prior: str = "llm"
    """Affinity prior A: 'llm', 'cooccurrence' (shipped), or a path to an .npy/.json N×N matrix."""
    prior_noise: float = 0.0
    """Fraction of symmetric off-diagonal prior entries replaced by U[0,1] (paper Table V)."""
    prior_noise_seed: int = 0
    """Seed of the prior corruption."""

    d_model: int = 256
    """Node embedding width d (paper: 256)."""
    graph: bool = True
    """False: the no-graph baseline (V + previous action only, paper Table IV row 1)."""
    local_scan: bool = True
    """LS: GINE message passing over observed objects."""
    global_scan: bool = True
    """GS: MambaNode over target-ordered nodes."""
    temporal_scan: bool = True
    """TS: MambaTime over per-object tracks. Off: attention reads the FIFO of spatial embeddings."""
    spatial_layers: int = 2
    """L_s (paper silent; decision: 2)."""
    temporal_layers: int = 2
    """L_t (paper silent; decision: 2)."""
    edge_prior: EdgePrior = "llm_learnable"
    """Edge prior variant (paper Table IV group II): init from LLM or random, learnable or fixed."""
    ordering: Ordering = "target"
    """Node order of the global scan: target-aware (paper), random (RO), degree (Graph-Mamba)."""
    top_k: Optional[int] = None
    """Order only the k most target-relevant nodes (+ target); the rest keep index order. None: all."""
    sequence_model: SequenceModel = "mamba"
    """'transformer' replaces MambaNode and MambaTime by Transformer layers (paper Table I)."""
    memory_length: int = 35
    """T, the FIFO length of the temporal memory (paper: 35)."""
    memory_mode: MemoryMode = "window"
    """What the FIFO stores: raw X_t and rescan ('window'), scanned M ('write_back', Alg. 1
    literally), or carried per-track scan states, O(1) per step ('stream')."""
    temporal_order: TemporalOrder = "chronological"
    """Track scan direction: past→current (paper) or current→past (C-P, Table IV row 9)."""
    attention_heads: int = 4
    """Heads of the target-conditioned cross-attention (paper silent; decision: 4)."""
    d_state: int = 16
    """Mamba SSM state size."""
    d_conv: int = 4
    """Mamba causal conv width."""
    expand: int = 2
    """Mamba inner expansion."""
    visual_channels: int = 64
    """V is reduced 512→this by a 1×1 conv."""
    action_embedding: int = 10
    """Previous-action embedding width, tiled 7×7."""
    fusion_channels: int = 64
    """Channels after the final 1×1 conv; the LSTM input is this × 49."""
    lstm_hidden: int = 512
    """LSTM hidden size."""
    lstm_layers: int = 2
    """LSTM layers."""
    num_actions: int = 6
    """MoveAhead, RotateLeft, RotateRight, LookUp, LookDown, Done."""
    view_change: bool = False
    """Not in the paper: feed the previous action's embedding one more input, how much the view
    changed since the previous step (0 = the same frame, e.g. a MoveAhead into a wall), from the
    ResNet map and the previous step's (state ``prev_view``). Without it a greedy policy that walks
    into an obstacle sees the same input every step and repeats MoveAhead until the step limit
    (docs/training.md, *The greedy collapse*)."""
    distance_head: bool = False
    """Not in the paper: a linear head on the LSTM output that predicts how many steps the target
    is away (training only, weighted by ``algo.distance_coef``; ``step`` and the export never use
    it). *Why*: the policy's premature Dones come where the target is seen but still far, which
    the box alone does not tell (docs/training.md, *A wider model and an auxiliary distance head*)."""

    def __post_init__(self) -> None:
        def need(cond: bool, name: str, expected: str) -> None:
            if not cond:
                raise ValueError(f"model config {name}={getattr(self, name)!r}: expected {expected}")

        need(self.memory_mode in ("window", "write_back", "stream"), "memory_mode", "'window', 'write_back' or 'stream'")
        need(self.edge_prior in ("llm_learnable", "llm_fixed", "random_learnable", "random_fixed"), "edge_prior",
             "'llm_learnable', 'llm_fixed', 'random_learnable' or 'random_fixed'")
        need(self.ordering in ("target", "random", "degree"), "ordering", "'target', 'random' or 'degree'")
        need(self.sequence_model in ("mamba", "transformer"), "sequence_model", "'mamba' or 'transformer'")
        need(self.temporal_order in ("chronological", "reversed"), "temporal_order", "'chronological' or 'reversed'")
        need(self.memory_length >= 1, "memory_length", "an integer >= 1")
        need(self.d_model >= 1, "d_model", "an integer >= 1")
        need(self.spatial_layers >= 1, "spatial_layers", "an integer >= 1")
        need(self.temporal_layers >= 1, "temporal_layers", "an integer >= 1")
        need(self.top_k is None or self.top_k >= 1, "top_k", "None or an integer >= 1")
        need(0.0 <= self.prior_noise <= 1.0, "prior_noise", "a fraction in [0, 1]")
        need(self.d_model % self.attention_heads == 0, "attention_heads", f"a divisor of d_model={self.d_model}")
        need(not (self.memory_mode == "stream" and self.sequence_model == "transformer"), "memory_mode",
             "'window' or 'write_back' with sequence_model='transformer' (stream carries Mamba scan states)")
        need(not (self.memory_mode == "stream" and self.temporal_order == "reversed"), "memory_mode",
             "'window' or 'write_back' with temporal_order='reversed' (a stream scans past -> current only)")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "ModelConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"model config: unknown keys {unknown} (known: {sorted(known)})")
        return cls(**d)
