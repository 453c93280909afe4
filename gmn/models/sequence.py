"""The Mamba / Transformer switch of paper Table I, and the masked attention both share.

``sequence_model='transformer'`` replaces every MambaNode and MambaTime block by one Transformer
encoder layer (``TransformerLayer``): unmasked self-attention over the nodes of a graph,
causal self-attention over the time steps of an object track. Sizing (*decision*, the paper
gives none): post-norm layer exactly like ``nn.TransformerEncoderLayer(d, heads, 4*d, dropout=0,
activation='relu', batch_first=True)`` — the vanilla 4× feed-forward — with the cross-attention's
head count. We write the attention out (q/k/v Linear + softmax) so ONNX export stays plain ops and
masking is explicit; a test checks it against ``nn.TransformerEncoderLayer`` on the same weights.

Both kinds expose ``forward(x (B, L, d), valid (B, L) | None) -> (B, L, d)``.
"""

from __future__ import annotations

from typing import Optional

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from gmn.models.mamba import Mamba


def masked_softmax(scores: Tensor, mask: Tensor) -> Tensor:
    """Softmax over the last dim restricted to ``mask`` (bool, broadcastable to scores).

    Masked entries get exactly 0. A row with no allowed entry returns all zeros instead of NaN
    (-inf everywhere would give 0/0): the fill value is finite, so that row's softmax is uniform,
    and multiplying by the mask zeroes it. With at least one allowed entry the fill underflows to 0
    and the multiply is a no-op.
    """
    fill = torch.finfo(scores.dtype).min
    return torch.softmax(scores.masked_fill(~mask, fill), dim=-1) * mask.to(scores.dtype)


class SelfAttention(nn.Module):
    """Multi-head self-attention with an explicit key mask and optional causal mask."""

    def __init__(self, d_model: int, heads: int, causal: bool) -> None:
        super().__init__()
        if d_model % heads:
            raise ValueError(f"SelfAttention heads={heads}: expected a divisor of d_model={d_model}")
        self.heads = heads
        self.causal = causal
        self.q_proj = nn.Linear(d_model, d_model)
        self.k_proj = nn.Linear(d_model, d_model)
        self.v_proj = nn.Linear(d_model, d_model)
        self.out_proj = nn.Linear(d_model, d_model)

    def forward(self, x: Tensor, valid: Optional[Tensor] = None) -> Tensor:
        b, length, d = x.shape
        dh = d // self.heads
        q = self.q_proj(x).view(b, length, self.heads, dh).transpose(1, 2)  # (B, h, L, dh)
        k = self.k_proj(x).view(b, length, self.heads, dh).transpose(1, 2)
        v = self.v_proj(x).view(b, length, self.heads, dh).transpose(1, 2)
        scores = q @ k.transpose(-1, -2) / dh**0.5  # (B, h, L, L)
        mask = torch.ones(length, length, dtype=torch.bool, device=x.device)
        if self.causal:
            mask = torch.tril(mask)
        mask = mask.expand(b, 1, length, length)
        if valid is not None:
            mask = mask & (valid > 0)[:, None, None, :]  # unfilled slots are never keys
        out = masked_softmax(scores, mask) @ v  # (B, h, L, dh)
        return self.out_proj(out.transpose(1, 2).reshape(b, length, d))


class TransformerLayer(nn.Module):
    """Post-norm Transformer encoder layer (= nn.TransformerEncoderLayer, dropout 0, ReLU)."""

    def __init__(self, d_model: int, heads: int, causal: bool, ff_mult: int = 4) -> None:
        super().__init__()
        self.self_attn = SelfAttention(d_model, heads, causal)
        self.linear1 = nn.Linear(d_model, ff_mult * d_model)
        self.linear2 = nn.Linear(ff_mult * d_model, d_model)
        self.norm1 = nn.LayerNorm(d_model)
        self.norm2 = nn.LayerNorm(d_model)

    def forward(self, x: Tensor, valid: Optional[Tensor] = None) -> Tensor:
        x = self.norm1(x + self.self_attn(x, valid))
        x = self.norm2(x + self.linear2(F.relu(self.linear1(x))))
        if valid is not None:
            x = x * valid.to(x.dtype).unsqueeze(-1)  # keep unfilled slots at zero, like Mamba
        return x


def make_sequence_model(kind: str, d_model: int, *, causal: bool, heads: int, d_state: int, d_conv: int,
                        expand: int) -> nn.Module:
    """MambaNode / MambaTime block, or its Transformer replacement (paper Table I)."""
    if kind == "mamba":
        return Mamba(d_model, d_state=d_state, d_conv=d_conv, expand=expand)
    if kind == "transformer":
        return TransformerLayer(d_model, heads, causal=causal)
    raise ValueError(f"sequence_model={kind!r}: expected 'mamba' or 'transformer'")
