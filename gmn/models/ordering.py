"""Node orders for the global scan (paper §IV-A, Alg. 1 lines 7-10) and their inverses.

Every order is computed as a *rank* by pairwise comparison (O(N²), N ≈ 22) instead of
``torch.argsort``: ties are broken by node index deterministically (ONNX TopK does not promise a
stable sort), there are no Python branches on values, and the rank *is* ρ⁻¹ directly:

    rank[b, i] = position of node i in the scan  (= ρ⁻¹)      ρ[b, rank[b, i]] = i

Orders (``ModelConfig.ordering`` / ``top_k``):

- ``target`` (paper): h_i = A[i, i*], h_{i*} = +inf, ascending — the least target-relevant node is
  scanned first and the target last, so it aggregates the most causal context.
- ``top_k``: only the target and its k most relevant nodes are ordered (ascending h, target last)
  and placed at the end; all other nodes keep their index order and come before them.
- ``random`` (RO, Table IV row 8): a fresh uniformly random permutation of *all* nodes (the target
  included) per row and per call in training; in eval a fixed permutation drawn once from seed 0
  (a buffer), so evaluation is reproducible and the exported graph has no random op.
- ``degree`` (Graph-Mamba's heuristic): the edge set is the complete graph over observed nodes, so
  plain degree only separates observed from unobserved; we use the weighted degree
  Σ_{j≠i} m_i m_j A[i, j] in the observed graph, ascending, target last. Unlike Graph-Mamba we add
  no training noise (the order stays a deterministic function of the observation).
"""

from __future__ import annotations

from typing import Optional

import torch
from torch import Tensor


def stable_rank(key: Tensor, group: Optional[Tensor] = None) -> Tensor:
    """rank (B, N) int64 of each node when sorting ascending by (group, key, index).

    key (B, N) float (+inf allowed); group (B, N) optional, sorted first.
    """
    n = key.shape[-1]
    idx = torch.arange(n, device=key.device)
    kj, ki = key.unsqueeze(1), key.unsqueeze(2)  # (B, 1, N) j, (B, N, 1) i
    before = (kj < ki) | ((kj == ki) & (idx.view(1, 1, n) < idx.view(1, n, 1)))  # (B, N_i, N_j): j before i
    if group is not None:
        gj, gi = group.unsqueeze(1), group.unsqueeze(2)
        before = (gj < gi) | ((gj == gi) & before)
    return before.sum(-1)


def rank_to_order(rank: Tensor) -> Tensor:
    """ρ (B, N) from rank (B, N): ρ[b, r] = the node with rank r (one-hot contraction, exportable)."""
    n = rank.shape[-1]
    idx = torch.arange(n, device=rank.device)
    hits = rank.unsqueeze(1) == idx.view(1, n, 1)  # (B, R, N): node i has rank r
    return (hits.long() * idx.view(1, 1, n)).sum(-1)


def target_keys(affinity: Tensor, target: Tensor) -> Tensor:
    """h (B, N): h_i = A[i, i*], h_{i*} = +inf."""
    h = affinity.index_select(1, target).t()  # (B, N): column i* of A
    is_target = torch.arange(affinity.shape[0], device=target.device).unsqueeze(0) == target.unsqueeze(1)
    return h.masked_fill(is_target, float("inf"))


def target_rank(affinity: Tensor, target: Tensor, top_k: Optional[int] = None) -> Tensor:
    """ρ⁻¹ of the target-aware order, optionally restricted to the top-k most relevant nodes."""
    h = target_keys(affinity.detach(), target)
    n = h.shape[-1]
    if top_k is None or top_k >= n - 1:
        return stable_rank(h)
    desc = stable_rank(-h)  # 0 = target, 1..k = the k most relevant nodes
    top = desc <= top_k  # (B, N) bool
    idx = torch.arange(n, device=h.device, dtype=h.dtype).expand_as(h)
    # Non-top nodes: group 0, ordered by index. Top nodes: group 1, ordered by ascending h.
    return stable_rank(torch.where(top, h, idx), group=top.long())


def degree_rank(affinity: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """ρ⁻¹ of the weighted-degree order in the observed graph, target last."""
    a = affinity.detach()
    n = a.shape[0]
    not_self = 1.0 - torch.eye(n, dtype=a.dtype, device=a.device)
    adj = mask.unsqueeze(2) * mask.unsqueeze(1) * not_self  # (B, N, N)
    degree = (adj * a).sum(-1)  # (B, N)
    is_target = torch.arange(n, device=target.device).unsqueeze(0) == target.unsqueeze(1)
    return stable_rank(degree.masked_fill(is_target, float("inf")))


def random_rank(batch: int, n: int, training: bool, fixed_keys: Tensor) -> Tensor:
    """ρ⁻¹ of a uniformly random order: fresh per call in training, ``fixed_keys`` (N,) in eval."""
    if training:
        keys = torch.rand(batch, n, device=fixed_keys.device)
    else:
        keys = fixed_keys.unsqueeze(0).expand(batch, n)
    return stable_rank(keys)


def permute_nodes(x: Tensor, order: Tensor) -> Tensor:
    """x (B, N, d) gathered by order (B, N): out[b, r] = x[b, order[b, r]].

    Apply with ρ to sort and with ρ⁻¹ (the rank) to restore: x[ρ][ρ⁻¹] = x.
    """
    return torch.gather(x, 1, order.unsqueeze(-1).expand(-1, -1, x.shape[-1]))
