"""Target-aware spatial Graph-Mamba (paper §IV-A, Alg. 1 lines 1-14).

    x0    = W_node · concat(E, F_t, B_t, s_t, 1_{i*})                       (N, d)
    e_ij  = φ_edge(A[i, j])                                                  edge features
    per layer ℓ (GPS layer of Graph-Mamba, LayerNorm instead of BatchNorm — RL runs at batch 1):
      x_loc = LN(x + GINE(x, E, e))                   local branch (LS)
      x_glo = LN(x + MambaNode(x[ρ])[ρ⁻¹])            global branch (GS)
      h     = x_loc + x_glo
      x     = LN(h + FFN(h)),  FFN d → 2d → d

With LS or GS switched off its term is dropped from h (both off: h = x).

Edge prior variants (``edge_prior``, paper Table IV group II): the affinity used by φ_edge is
a learnable parameter initialised from the LLM prior (``llm_learnable``), the fixed LLM prior
(``llm_fixed``), or a symmetric U[0,1] matrix with unit diagonal drawn from seed 0, learnable
(``random_learnable``) or fixed (``random_fixed``). A learnable affinity is parametrised as
(P + Pᵀ)/2 so it stays symmetric under any update.

*Decision*: the global-scan order always uses the (possibly noise-corrupted) prior the model was
built with, kept as a fixed buffer — the paper's group II changes only the LS edges ("w/ F-R LS
edges"), and an order that drifts as edges learn would silently change the scan.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from gmn.models.config import ModelConfig
from gmn.models.gine import DenseGINE
from gmn.models.ordering import degree_rank, permute_nodes, random_rank, rank_to_order, target_rank
from gmn.models.sequence import make_sequence_model
from gmn.observation import BOX_DIM, DET_FEATURE_DIM

EDGE_DIM = 64
"""Width of the edge embedding φ_edge(A[i, j]) (paper silent; decision: 64, the paper's 'object
feature dimension')."""

RANDOM_SEED = 0
"""Seed of the random edge prior and of the eval-time random node order."""

NODE_OBS_DIM = DET_FEATURE_DIM + BOX_DIM + 1 + 1
"""What a node observes per step: F (256), B (4), s (1) and the target flag (1) = 262 columns."""


def random_affinity(n: int, seed: int = RANDOM_SEED) -> Tensor:
    """Symmetric U[0,1] (N, N) matrix with unit diagonal, reproducible from ``seed``."""
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(n, n, generator=g)
    a = torch.triu(u, diagonal=1)
    return a + a.t() + torch.eye(n)


class SpatialLayer(nn.Module):
    """One GPS-style local + global layer."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        d = config.d_model
        self.local = DenseGINE(d, EDGE_DIM) if config.local_scan else None
        self.norm_local = nn.LayerNorm(d) if config.local_scan else None
        self.node_mixer = (
            make_sequence_model(config.sequence_model, d, causal=False, heads=config.attention_heads,
                                d_state=config.d_state, d_conv=config.d_conv, expand=config.expand)
            if config.global_scan else None
        )
        self.norm_global = nn.LayerNorm(d) if config.global_scan else None
        self.ffn = nn.Sequential(nn.Linear(d, 2 * d), nn.ReLU(), nn.Linear(2 * d, d))
        self.norm_ffn = nn.LayerNorm(d)

    def forward(self, x: Tensor, edge_attr: Tensor, mask: Tensor, order: Tensor, rank: Tensor) -> Tensor:
        """x (B, N, d); edge_attr (N, N, EDGE_DIM); mask (B, N); order ρ and rank ρ⁻¹ (B, N)."""
        h = x
        if self.local is not None or self.node_mixer is not None:
            h = 0
            if self.local is not None:
                h = h + self.norm_local(x + self.local(x, edge_attr, mask))
            if self.node_mixer is not None:
                glo = permute_nodes(self.node_mixer(permute_nodes(x, order)), rank)  # MambaNode(x[ρ])[ρ⁻¹]
                h = h + self.norm_global(x + glo)
        return self.norm_ffn(h + self.ffn(h))


class SpatialGraph(nn.Module):
    """Node projection, edge features, node order and the L_s spatial layers: obs -> X_t (B, N, d)."""

    def __init__(self, config: ModelConfig, embed_dim: int, prior: Tensor) -> None:
        super().__init__()
        n = prior.shape[0]
        self.config = config
        # concat(E (k), F (256), B (4), s (1), target flag (1))
        self.node_proj = nn.Linear(embed_dim + NODE_OBS_DIM, config.d_model)  # W_node
        self.register_buffer("order_prior", prior.clone())
        init = prior.clone() if config.edge_prior.startswith("llm") else random_affinity(n)
        if config.edge_prior.endswith("learnable"):
            self.edge_affinity_raw = nn.Parameter(init)  # P; A = (P + Pᵀ)/2
        else:
            self.register_buffer("edge_affinity_raw", init)
        self.edge_mlp = nn.Sequential(nn.Linear(1, EDGE_DIM), nn.ReLU(), nn.Linear(EDGE_DIM, EDGE_DIM))  # φ_edge
        g = torch.Generator().manual_seed(RANDOM_SEED)
        self.register_buffer("random_order_keys", torch.rand(n, generator=g))  # eval-time RO permutation
        self.layers = nn.ModuleList(SpatialLayer(config) for _ in range(config.spatial_layers))

    def edge_affinity(self) -> Tensor:
        """The affinity φ_edge reads, (N, N) symmetric."""
        p = self.edge_affinity_raw
        return 0.5 * (p + p.t())

    def node_rank(self, target: Tensor, mask: Tensor) -> Tensor:
        """ρ⁻¹ (B, N) of the configured node order."""
        c = self.config
        if c.ordering == "target":
            return target_rank(self.order_prior, target, c.top_k)
        if c.ordering == "degree":
            return degree_rank(self.order_prior, target, mask)
        return random_rank(target.shape[0], self.order_prior.shape[0], self.training, self.random_order_keys)

    def forward(self, text: Tensor, features: Tensor, boxes: Tensor, scores: Tensor, target: Tensor) -> Tensor:
        """text (N, k); features (B, N, 256); boxes (B, N, 4); scores (B, N); target (B,) -> X_t (B, N, d)."""
        n = features.shape[1]
        mask = (features.abs().sum(-1) > 0).to(features.dtype)  # m_i = ||F_t[i]||_1 > 0, (B, N)
        is_target = (torch.arange(n, device=target.device).unsqueeze(0) == target.unsqueeze(1)).to(features.dtype)
        # W_node · concat(E, F, B, s, 1) split by columns: the E part is the same every step (a
        # constant of the exported graph), so only the NODE_OBS_DIM observed columns are multiplied per step.
        k = text.shape[-1]
        w = self.node_proj.weight  # (d, k + NODE_OBS_DIM)
        z = torch.cat([features, boxes, scores.unsqueeze(-1), is_target.unsqueeze(-1)], dim=-1)  # (B, N, NODE_OBS_DIM)
        x = F.linear(z, w[:, k:], self.node_proj.bias) + F.linear(text, w[:, :k])  # (B, N, d)
        edge_attr = self.edge_mlp(self.edge_affinity().unsqueeze(-1))  # (N, N, EDGE_DIM)
        rank = self.node_rank(target, mask)  # ρ⁻¹, (B, N)
        order = rank_to_order(rank)  # ρ
        for layer in self.layers:
            x = layer(x, edge_attr, mask, order, rank)
        return x
