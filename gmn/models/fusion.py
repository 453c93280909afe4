"""Target-conditioned spatial-temporal fusion (paper §IV-C).

    q = W_text · e_{i*}                                       (B, d)
    H_i = MHA(q, M[:, i], M[:, i])  for every object i        (B, N, d), unfilled slots masked
    G = MLP(H): d → 128 → 49, reshaped                         (B, N, 7, 7)
    V' = ReLU(Conv1×1(V)): 512 → 64                            (B, 64, 7, 7)
    a = Linear(6, 10)(prev_action one-hot), tiled 7×7          (B, 10, 7, 7)
    z = ReLU(Conv1×1(concat(V', G, a)))  → 64×7×7 → flatten    (B, 3136)

The attention is written out (q/k/v Linear + softmax) so masking is explicit and ONNX export is
plain ops. *Decisions*: the target query passes W_text and then the usual query projection of
multi-head attention; the final 1×1 conv is followed by a ReLU (the field's SAVN/HOZ code base).
Without the graph (baseline, Table IV row 1) G is absent and the conv reads 64 + 10 channels.
"""

from __future__ import annotations

from typing import Optional

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from gmn.models.config import ModelConfig
from gmn.models.sequence import masked_softmax
from gmn.observation import RESNET_CELLS, RESNET_SHAPE


class TargetAttention(nn.Module):
    """Multi-head cross-attention of one query per row over each object's track."""

    def __init__(self, d_model: int, embed_dim: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.text_proj = nn.Linear(embed_dim, d_model)  # W_text
        self.q_proj = nn.Linear(d_model, d_model)
        self.k_proj = nn.Linear(d_model, d_model)
        self.v_proj = nn.Linear(d_model, d_model)
        self.out_proj = nn.Linear(d_model, d_model)

    def forward(self, target_text: Tensor, memory: Tensor, valid: Tensor) -> Tensor:
        """target_text (B, k) = e_{i*}; memory (B, N, T, d) track-major; valid (B, T) -> H (B, N, d).

        Computed without projecting the memory (*why*: the keys/values of all T·N slots would
        cost 2·T·N·d² multiply-adds every step, the bulk of the attention). With one query per
        row the projections move to the query side exactly:
            q_h · (W_k,h m + b_k,h)   = (W_k,hᵀ q_h) · m + q_h · b_k,h
            Σ_t w_t (W_v,h m_t + b_v,h) = W_v,h (Σ_t w_t m_t) + b_v,h Σ_t w_t
        (W_k,h: the head's dh rows of k_proj.weight), so the memory is only read by two
        (T·N·d·h) products. Parameters and results are those of the usual q/k/v attention
        (``reference_forward``; tested).
        """
        b, n, t, d = memory.shape
        h, dh = self.heads, d // self.heads
        q_k, q_b = self._query_side(target_text, b, d)  # (B, h, d), (B, h)
        tracks = memory  # (B, N, T, d)
        scores = (tracks @ q_k.transpose(1, 2).unsqueeze(1)).transpose(2, 3)  # (B, N, h, T)
        scores = (scores + q_b.view(b, 1, h, 1)) / dh**0.5
        weights = masked_softmax(scores, (valid > 0).view(b, 1, 1, t))  # (B, N, h, T)
        pooled = weights @ tracks  # Σ_t w_t m_t: (B, N, h, d)
        w_v = self.v_proj.weight.view(h, dh, d).transpose(1, 2)  # (h, d, dh)
        out = pooled.permute(2, 0, 1, 3).reshape(h, b * n, d) @ w_v  # (h, B·N, dh)
        out = out.view(h, b, n, dh).permute(1, 2, 0, 3)  # (B, N, h, dh)
        out = out + weights.sum(-1, keepdim=True) * self.v_proj.bias.view(h, dh)  # + b_v,h Σ_t w_t
        return self.out_proj(out.reshape(b, n, d))

    def _query_side(self, target_text: Tensor, rows, d) -> tuple[Tensor, Tensor]:
        """target_text (R, k) -> (W_k,hᵀ q_h (R, h, d), q_h · b_k,h (R, h)) for R = ``rows`` query rows.

        ``rows`` and ``d`` come from the caller's input shapes: while tracing they stay traced
        values, so the weight reshapes below are not folded into constant 3-D MatMul weights,
        which ``gmn export --quantize all`` would turn into int8 MatMuls that onnxruntime refuses."""
        h, dh = self.heads, d // self.heads
        # Per-head products as (h, rows, ·) @ (h, ·, ·) batches: a matmul that broadcasts the
        # weights over (B, N) would materialise one weight copy per row in PyTorch.
        q = self.q_proj(self.text_proj(target_text)).view(rows, h, dh)  # (R, h, dh)
        w_k = self.k_proj.weight.view(h, dh, d)  # (h, dh, d)
        q_k = (q.transpose(0, 1) @ w_k).transpose(0, 1)  # W_k,hᵀ q_h: (R, h, d)
        q_b = (q * self.k_proj.bias.view(h, dh)).sum(-1)  # q_h · b_k,h: (R, h)
        return q_k, q_b

    def forward_windows(self, target_text: Tensor, seq: Tensor, slot_valid: Tensor,
                        chunk: Optional[int] = None) -> Tensor:
        """``forward`` for every step of a rollout whose memories are windows of one sequence.

        target_text (L·B, k), step-major (row t·B + b); seq (B, N, T + L, d): each track's slots,
        oldest first; slot_valid (L, B, T + L) bool: the slots step t's memory holds and has filled
        (``gmn.models.temporal.fifo_windows``). Returns H (L·B, N, d), what ``forward`` gives on the
        stacked memories, to float rounding (tested). *Why*: the stacked (L·B, N, T, d) memories
        are L copies of the same slots, and their per-(row, track) products are thousands of tiny
        matmuls; here each env's scores are one (N·S, d) @ (d, L·h) product and each track's pooling
        one (L·h, S) @ (S, d) (docs/training.md, *Throughput*). Every step scores all S slots, so
        rollouts longer than ``chunk`` steps (default max(T, 16)) go in chunks of that many, each
        reading its own T + chunk slots: the work stays within twice the stacked form's."""
        b, n, slots, d = seq.shape
        length = slot_valid.shape[0]
        memory_length = slots - length
        chunk = max(memory_length, 16) if chunk is None else chunk
        if length > chunk:
            parts = []
            for c0 in range(0, length, chunk):
                c1 = min(length, c0 + chunk)
                parts.append(self.forward_windows(target_text[c0 * b:c1 * b], seq[:, :, c0:c1 + memory_length],
                                                  slot_valid[c0:c1, :, c0:c1 + memory_length], chunk))
            return torch.cat(parts, 0)
        h, dh = self.heads, d // self.heads
        q_k, q_b = self._query_side(target_text, length * b, d)  # (L·B, h, d), (L·B, h)
        q_k = q_k.view(length, b, h, d).permute(1, 3, 0, 2).reshape(b, d, length * h)  # (B, d, L·h)
        scores = (seq.reshape(b, n * slots, d) @ q_k).view(b, n, slots, length, h).permute(0, 1, 3, 4, 2)  # (B, N, L, h, S)
        scores = (scores + q_b.view(length, b, h).permute(1, 0, 2).reshape(b, 1, length, h, 1)) / dh**0.5
        weights = masked_softmax(scores, slot_valid.permute(1, 0, 2).reshape(b, 1, length, 1, slots))  # (B, N, L, h, S)
        pooled = weights.reshape(b, n, length * h, slots) @ seq  # Σ_s w_s m_s: (B, N, L·h, d)
        w_v = self.v_proj.weight.view(h, dh, d).transpose(1, 2)  # (h, d, dh)
        out = pooled.view(b, n, length, h, d).permute(3, 2, 0, 1, 4).reshape(h, length * b * n, d) @ w_v  # (h, L·B·N, dh)
        out = out.view(h, length * b, n, dh).permute(1, 2, 0, 3)  # (L·B, N, h, dh)
        w_sum = weights.sum(-1).permute(2, 0, 1, 3).reshape(length * b, n, h, 1)  # Σ_s w_s
        out = out + w_sum * self.v_proj.bias.view(h, dh)  # + b_v,h Σ_s w_s
        return self.out_proj(out.reshape(length * b, n, d))

    def reference_forward(self, target_text: Tensor, memory: Tensor, valid: Tensor) -> Tensor:
        """``forward`` written the usual way (project every memory slot to keys/values); for tests."""
        b, n, t, d = memory.shape
        h, dh = self.heads, d // self.heads
        q = self.q_proj(self.text_proj(target_text)).view(b, 1, h, 1, dh)  # (B, 1, h, 1, dh)
        tracks = memory  # (B, N, T, d)
        k = self.k_proj(tracks).view(b, n, t, h, dh).transpose(2, 3)  # (B, N, h, T, dh)
        v = self.v_proj(tracks).view(b, n, t, h, dh).transpose(2, 3)
        scores = (q * k).sum(-1) / dh**0.5  # (B, N, h, T)
        weights = masked_softmax(scores, (valid > 0).view(b, 1, 1, t))
        out = (weights.unsqueeze(-1) * v).sum(3)  # (B, N, h, dh)
        return self.out_proj(out.reshape(b, n, d))


class Fusion(nn.Module):
    """H, V and the previous action -> the LSTM input z (B, fusion_channels · 49)."""

    def __init__(self, config: ModelConfig, num_nodes: int) -> None:
        super().__init__()
        self.graph = config.graph
        self.visual = nn.Conv2d(RESNET_SHAPE[0], config.visual_channels, kernel_size=1)
        self.action = nn.Linear(config.num_actions + int(config.view_change), config.action_embedding)
        in_channels = config.visual_channels + config.action_embedding
        if config.graph:
            self.node_map = nn.Sequential(nn.Linear(config.d_model, 128), nn.ReLU(), nn.Linear(128, RESNET_CELLS))  # H -> G
            in_channels += num_nodes
        self.pointwise = nn.Conv2d(in_channels, config.fusion_channels, kernel_size=1)

    def forward(self, resnet: Tensor, prev_action: Tensor, attended: Optional[Tensor]) -> Tensor:
        """resnet (B, 512, 7, 7); prev_action (B, A) one-hot, with ``view_change`` (B, A + 1): the
        view change appended; attended H (B, N, d) or None."""
        b = resnet.shape[0]
        parts = [F.relu(self.visual(resnet))]  # (B, 64, 7, 7)
        if self.graph:
            parts.append(self.node_map(attended).view(b, -1, *RESNET_SHAPE[1:]))  # G: (B, N, 7, 7)
        a = self.action(prev_action)  # (B, 10)
        parts.append(a.view(b, -1, 1, 1).expand(-1, -1, *RESNET_SHAPE[1:]))  # tiled (B, 10, 7, 7)
        z = F.relu(self.pointwise(torch.cat(parts, dim=1)))  # (B, 64, 7, 7)
        return z.flatten(1)  # (B, 3136)
