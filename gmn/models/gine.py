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
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn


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
        msg = F.relu(x.unsqueeze(1) + e)  # (B, N_i, N_j, d): message from j to i
        not_self = 1.0 - torch.eye(n, dtype=x.dtype, device=x.device)
        adj = mask.unsqueeze(2) * mask.unsqueeze(1) * not_self  # (B, N_i, N_j)
        # Σ_j adj_ij msg_ij as a batched (1, N) @ (N, d) product: the same sum, and onnxruntime
        # runs it as one MatMul instead of a broadcast Mul + ReduceSum over (B, N, N, d).
        agg = (adj.unsqueeze(-2) @ msg).squeeze(-2)  # (B, N, d)
        return self.nn((1.0 + self.eps) * x + agg)
