"""Dense masked GINE message passing (Hu et al. 2020), the local branch of the spatial layer.

    x_i' = MLP((1 + ε) x_i + Σ_{j ≠ i, m_i = m_j = 1} ReLU(x_j + W e_ij))

over the complete graph of observed objects (paper Alg. 1: E = {(i, j) | m_i = m_j = 1, i ≠ j}).
N is a small fixed vocabulary size, so the dense (B, N, N, d) form is cheap, needs no edge lists
and exports to ONNX as plain ops. It equals ``torch_geometric.nn.GINEConv(mlp, edge_dim=...)`` on
the same weights (tests/models/test_gine.py); parameter names follow GINEConv (``nn``, ``lin``,
``eps``) so its weights load into either.

Unobserved nodes (m_i = 0) send and receive no messages; their output is ``MLP((1 + ε) x_i)``,
exactly what GINEConv gives an isolated node. They still carry their text embedding and target
flag, which the global scan and the temporal memory use.

Two forms of the same sum: the dense (B, N, N, d) one is traced (ONNX export); eager runs sum
over the observed pairs only (``observed_pairs_aggregate``), equal to float rounding (tested).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

SPARSE_MAX_FRACTION = 4
"""Eager runs sum over the observed pairs while they are at most 1/4 of all (B, N, N) pairs; above
that the dense form is faster (at B = 256, N = 22: 3 vs 51 ms forward + backward at 10 % of the
nodes observed, 124 vs 37–54 ms with all observed; docs/training.md, *Throughput*)."""


class DenseGINE(nn.Module):
    """GINE over a dense adjacency given by a node mask."""

    def __init__(self, d_model: int, edge_dim: int, train_eps: bool = False, eps: float = 0.0) -> None:
        super().__init__()
        # Graph-Mamba's local model: Linear -> ReLU -> Linear.
        self.nn = nn.Sequential(nn.Linear(d_model, d_model), nn.ReLU(), nn.Linear(d_model, d_model))
        self.lin = nn.Linear(edge_dim, d_model)  # W: edge feature -> node width
        if train_eps:
            self.eps = nn.Parameter(torch.tensor([eps]))
        else:
            self.register_buffer("eps", torch.tensor([eps]))

    def forward(self, x: Tensor, edge_attr: Tensor, mask: Tensor) -> Tensor:
        """x (B, N, d); edge_attr (N, N, edge_dim) or (B, N, N, edge_dim), [i, j] = e_ij for the
        message j -> i; mask (B, N) float, 1 = observed. Returns (B, N, d)."""
        n = x.shape[1]
        e = self.lin(edge_attr)  # (B?, N, N, d)
        not_self = 1.0 - torch.eye(n, dtype=x.dtype, device=x.device)
        adj = mask.unsqueeze(2) * mask.unsqueeze(1) * not_self  # (B, N_i, N_j)
        pairs = None
        if not (torch.jit.is_tracing() or torch.compiler.is_compiling()):
            pairs = adj.nonzero(as_tuple=True)
            if pairs[0].numel() * SPARSE_MAX_FRACTION > adj.numel():
                pairs = None  # most pairs observed: the dense product is faster
        if pairs is None:
            # Σ_j adj_ij msg_ij as a batched (1, N) @ (N, d) product: the same sum, and onnxruntime
            # runs it as one MatMul instead of a broadcast Mul + ReduceSum over (B, N, N, d).
            msg = F.relu(x.unsqueeze(1) + e)  # (B, N_i, N_j, d): message from j to i
            agg = (adj.unsqueeze(-2) @ msg).squeeze(-2)  # (B, N, d)
        else:
            agg = observed_pairs_aggregate(x, e, adj, pairs)
        return self.nn((1.0 + self.eps) * x + agg)


def observed_pairs_aggregate(x: Tensor, e: Tensor, adj: Tensor,
                             pairs: tuple[Tensor, Tensor, Tensor] | None = None) -> Tensor:
    """Σ_j adj_ij ReLU(x_j + e_ij) over the nonzero pairs of adj only: x (B, N, d), e (N, N, d) or
    (B, N, N, d), adj (B, N, N) -> (B, N, d). The dense form's sum, for eager runs: a frame shows
    2 of the 22 objects on average (6 of the 462 ordered pairs), so the training update would
    otherwise spend the (B, N, N, d) message tensor on zeros (docs/training.md, *Throughput*).
    Value-dependent shapes, so never traced: the export keeps the dense form. ``pairs``:
    ``adj.nonzero(as_tuple=True)`` if the caller has it."""
    b, n, d = x.shape
    bi, ii, jj = adj.nonzero(as_tuple=True) if pairs is None else pairs  # (P,) each
    # index_select, not advanced indexing: its backward (index_add) sums repeated rows in a fixed
    # order, where x[bi, jj]'s (index_put with accumulate) varied run to run on 2 threads.
    flat_e = e.reshape(-1, d)  # (N·N, d) or (B·N·N, d)
    e_idx = ii * n + jj if e.dim() == 3 else (bi * n + ii) * n + jj
    e_ij = flat_e.index_select(0, e_idx)  # (P, d)
    x_j = x.reshape(b * n, d).index_select(0, bi * n + jj)  # (P, d)
    msg = F.relu(x_j + e_ij) * adj[bi, ii, jj].unsqueeze(-1)  # (P, d): message from j to i
    return x.new_zeros(b * n, d).index_add(0, bi * n + ii, msg).view(b, n, d)
