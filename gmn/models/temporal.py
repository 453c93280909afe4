"""Object-track temporal scan over a FIFO memory (paper §IV-B, Alg. 1 lines 15-20).

The memory M (B, N, T, d) holds the last T spatial embeddings in chronological order (oldest
slot 0, newest slot T-1), stored track-major: M[:, i] is object i's track, the sequence its scan and
the target attention read, with no transpose; ``valid`` (B, T) marks filled slots. Each step pushes X_t at the end
(``PushBack``), so at an episode start the unfilled slots are the *leading* ones. Per object i the
track M[:, i] is one sequence; ``MambaTime`` scans every track causally (B·N sequences).

Temporal layer (*decision*, paper: ``U ← MambaTime_ℓ(U)``): the mamba_ssm ``Block`` pre-norm
residual ``U ← U + MambaTime_ℓ(LN(U))``, and a final LayerNorm after the L_t layers so that
``write_back`` (which rescans its own outputs every step) stays bounded. Unfilled slots are zero
and skipped by the scan (``Mamba`` ``valid``): a window with k filled slots gives exactly the
scan of those k steps from a fresh state — so ``window`` and ``stream`` agree for the first T
steps of an episode (tested).

Modes (``memory_mode``), with A(·) the tensor the target-conditioned attention reads:

- ``window``:     M ← push(M, X_t);           A = Scan(M)   (O(T) per step, M stays raw)
- ``write_back``: M ← Scan(push(M, X_t));     A = M         (Alg. 1 read literally)
- ``stream``:     y_t, S ← ScanStep(X_t, S);  M ← push(M, y_t);  A = M   (O(1) scan per step;
  S = per-track conv/SSM states of every layer, carried in ``PolicyState``; unbounded horizon)
- ``temporal_scan=False`` (TS off): M ← push(M, X_t); A = M — attention over the raw FIFO.

``temporal_order='reversed'`` (C-P, Table IV row 9) flips each track before the scan and back
after, so the scan runs current → past (window / write_back only: a stream has no future to
start from — rejected by ``ModelConfig``).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from gmn.models.config import ModelConfig
from gmn.models.mamba import MambaState
from gmn.models.sequence import make_sequence_model


def push(memory: Tensor, valid: Tensor, x: Tensor) -> tuple[Tensor, Tensor]:
    """FIFO push: drop slot 0, append x (B, N, d) as slot T-1. memory (B, N, T, d), valid (B, T)."""
    memory = torch.cat([memory[:, :, 1:], x.unsqueeze(2)], dim=2)
    valid = torch.cat([valid[:, 1:], torch.ones_like(valid[:, :1])], dim=1)
    return memory, valid


def _stack_layers(states: list[Tensor]) -> Tensor:
    """Per-layer states (B, ...) → (B, layers, ...); one layer is a view, not the copy ``stack`` makes."""
    return states[0].unsqueeze(1) if len(states) == 1 else torch.stack(states, 1)


def fifo_windows(keep: Tensor, valid0: Tensor, memory_length: int) -> Tensor:
    """Which slots of a rollout's track sequence every step's FIFO memory holds, as a mask.

    The sequence is [memory0's T slots, then the value pushed at each of the L steps] (S = T + L
    slots); keep (L, B) = 0 resets the memory before step t's push; valid0 (B, T) = memory0's
    filled slots. Returns (L, B, S) bool: step t's memory after its push is slots t+1 … t+T of the
    sequence (``push``'s order, oldest first), of which those pushed at or after the last reset
    ≤ t — and memory0's slots only while no reset came and where valid0 is 1 — are filled. So
    ``forward_sequence`` reads every step's memory as a window of one tensor instead of stacking
    L copies of it (docs/training.md, *Throughput*)."""
    length, batch = keep.shape
    slots = memory_length + length
    t = torch.arange(length, device=keep.device).view(length, 1, 1)
    s = torch.arange(slots, device=keep.device).view(1, 1, slots)
    steps = torch.arange(length, device=keep.device).view(length, 1).expand(length, batch)
    last_reset = torch.where(keep == 0, steps, torch.full_like(steps, -slots)).cummax(0).values  # (L, B)
    held = (s >= t + 1) & (s <= t + memory_length) & (s >= memory_length + last_reset.unsqueeze(-1))
    filled = torch.cat([valid0 > 0, torch.ones(batch, length, dtype=torch.bool, device=keep.device)], 1)  # (B, S)
    return held & filled.unsqueeze(0)


class TemporalScan(nn.Module):
    """FIFO memory + L_t MambaTime (or causal Transformer) layers over object tracks."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        d = config.d_model
        self.mixers = nn.ModuleList()
        self.norms = nn.ModuleList()
        self.norm_out = None
        if config.temporal_scan:
            for _ in range(config.temporal_layers):
                self.mixers.append(make_sequence_model(
                    config.sequence_model, d, causal=True, heads=config.attention_heads,
                    d_state=config.d_state, d_conv=config.d_conv, expand=config.expand))
                self.norms.append(nn.LayerNorm(d))
            self.norm_out = nn.LayerNorm(d)

    def scan(self, memory: Tensor, valid: Tensor) -> Tensor:
        """Scan every track of memory (B, N, T, d) with valid (B, T); returns (B, N, T, d)."""
        b, n, t, d = memory.shape
        u = memory.reshape(b * n, t, d)  # U = Permute(M): the B·N tracks, (B·N, T, d)
        v = valid.unsqueeze(1).expand(b, n, t).reshape(b * n, t)  # (B·N, T)
        if self.config.temporal_order == "reversed":
            u, v = u.flip(1), v.flip(1)
        vf = v.unsqueeze(-1)
        for norm, mixer in zip(self.norms, self.mixers):
            u = u + mixer(norm(u) * vf, v)
        u = self.norm_out(u) * vf  # unfilled slots stay exactly zero
        if self.config.temporal_order == "reversed":
            u = u.flip(1)
        return u.reshape(b, n, t, d)  # Permute⁻¹: (B, N, T, d)

    def scan_step(self, x: Tensor, conv: Tensor, ssm: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """One stream step. x (B, N, d); conv (B, L_t, N, d_conv-1, d_inner); ssm (B, L_t, N, d_state, d_inner).

        ``Mamba.step`` takes the (B, N) track dims as they are (no reshape to B·N rows)."""
        u = x
        new_conv, new_ssm = [], []
        for layer, (norm, mixer) in enumerate(zip(self.norms, self.mixers)):
            y, state = mixer.step(norm(u), MambaState(conv[:, layer], ssm[:, layer]))
            u = u + y
            new_conv.append(state.conv)
            new_ssm.append(state.ssm)
        return self.norm_out(u), _stack_layers(new_conv), _stack_layers(new_ssm)

    def scan_stream(self, x: Tensor, keep: Tensor, conv: Tensor, ssm: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """``scan_step`` over a whole rollout at once: x (L, B, N, d) = X_t of every step, keep (L, B)
        (0 = the state resets before step t); conv, ssm the stream states before step 0 (shapes of
        ``scan_step``). Returns (y (L, B, N, d), conv, ssm after the last step).

        Each layer is causal per track, so layer ℓ's outputs for all L steps are one ``Mamba.scan``
        of layer ℓ-1's (B·N tracks of length L, resets as ``keep``), not L single steps."""
        length, b, n, d = x.shape
        u = x.permute(1, 2, 0, 3).reshape(b * n, length, d)  # the B·N tracks, (B·N, L, d)
        keep_tracks = keep.t().unsqueeze(1).expand(b, n, length).reshape(b * n, length)  # (B·N, L)
        new_conv, new_ssm = [], []
        for layer, (norm, mixer) in enumerate(zip(self.norms, self.mixers)):
            state = MambaState(conv[:, layer].reshape(b * n, *conv.shape[3:]), ssm[:, layer].reshape(b * n, *ssm.shape[3:]))
            y, state = mixer.scan(norm(u), state, keep=keep_tracks)
            u = u + y
            new_conv.append(state.conv.view(b, n, *conv.shape[3:]))
            new_ssm.append(state.ssm.view(b, n, *ssm.shape[3:]))
        y = self.norm_out(u).view(b, n, length, d).permute(2, 0, 1, 3)  # (L, B, N, d)
        return y, _stack_layers(new_conv), _stack_layers(new_ssm)

    def forward(self, x: Tensor, memory: Tensor, valid: Tensor, conv: Tensor, ssm: Tensor):
        """x (B, N, d) = X_t. Returns (attended (B, N, T, d), memory, valid, conv, ssm) — the new state."""
        mode = self.config.memory_mode
        if not self.config.temporal_scan:
            memory, valid = push(memory, valid, x)
            return memory, memory, valid, conv, ssm
        if mode == "stream":
            y, conv, ssm = self.scan_step(x, conv, ssm)
            memory, valid = push(memory, valid, y)
            return memory, memory, valid, conv, ssm
        memory, valid = push(memory, valid, x)
        scanned = self.scan(memory, valid)
        if mode == "write_back":
            memory = scanned
        return scanned, memory, valid, conv, ssm
