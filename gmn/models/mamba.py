"""Pure-PyTorch selective state-space block (Mamba), a drop-in for ``mamba_ssm``'s ``Mamba``.

Parameter names, shapes and initialisation follow ``mamba_ssm.modules.mamba_simple.Mamba``
(``in_proj, conv1d, x_proj, dt_proj, A_log, D, out_proj``), so state dicts interchange with
mamba-ssm (a test checks the outputs against its ``selective_scan_ref`` when it is installed).
Unlike mamba-ssm:

- ``forward`` runs on any device. When traced for export and for short sequences (the node
  scan, L = N = 22, and the window rescan, L = T) it uses ``linear_scan``, the same recurrence with
  its per-token terms formed for the whole sequence at once (a few ops per token instead of
  ~14 — this is what shrinks the exported ONNX step); otherwise the sequential reference scan
  (``selective_scan_ref`` semantics, also available as ``scan_ref``). When mamba-ssm is installed and the input lives on CUDA its
  fused selective-scan kernel is used instead (optional extra ``mamba``, never required).
- ``step`` is *pure*: it returns new state tensors instead of ``copy_``-ing into a cache, so it
  traces and exports to ONNX.
- ``scan(x, state, valid)`` continues from a given ``(conv_state, ssm_state)`` and returns the final
  state, so a sequence can be split anywhere between ``scan`` and ``step`` calls.
- ``scan(..., keep=)`` (B, L) resets the carried state before token t where keep = 0 (conv inputs
  and SSM state alike), so one scan replays a rollout whose episodes end mid-sequence — exactly
  the loop of ``state × keep_t`` then ``step``.
- On CPU, outside tracing, the recurrence and the elementwise work around it (conv + SiLU;
  softplus(Δ), D skip and SiLU(z) gate) run in ``gmn.models.selective_scan``'s fused C passes,
  forward and backward, much faster than the eager ops (docs/training.md, *Throughput*), when
  they could be built.
- ``valid`` (B, L) marks real tokens; a token with ``valid = 0`` is zeroed at the input and its
  step size Δ is set to 0, so the SSM state passes it unchanged (exp(0·A) = 1, Δ·B·u = 0) and its
  output is 0. Leading invalid tokens (unfilled FIFO slots) are therefore exactly equivalent to the
  sequence starting at the first valid token.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from gmn.models import selective_scan as fused_scan

try:  # optional fused kernel (pip install gmn[mamba]); it needs CUDA.
    from mamba_ssm.ops.selective_scan_interface import selective_scan_fn as _fused_selective_scan
except Exception:  # ImportError, or a broken CUDA build: fall back to the reference scan
    _fused_selective_scan = None


FAST_SCAN_MAX_ELEMENTS = 1 << 20
"""Largest (B, L, d_inner, d_state) the traced graph forms with ``linear_scan`` (4 MB per float32
tensor). The node scan at batch 1 (0.18 M elements) stays on it; the window rescan at paper size
(B·N = 22 tracks, T = 35: 6.3 M) takes the reference loop, whose per-token (22, 16, 512) terms stay in
cache where the fast path's whole-window 25 MB decay and drive tensors are split, multiplied and
concatenated through memory: the exported window step 89.7 → 71.3 ms on one thread, logits equal
to 3e-8 (docs/export.md, *The traced Mamba block*)."""


def softplus(x: Tensor) -> Tensor:
    """``F.softplus`` (β = 1). While tracing (the ONNX export) it is written as
    ReLU(x) + log(1 + exp(-|x|)), the same function to float rounding (|difference| < 1e-7):
    onnxruntime's ``Softplus`` kernel is scalar, these five ops are vectorised (timings:
    docs/export.md, *The traced Mamba block*)."""
    if torch.jit.is_tracing():
        return F.relu(x) + torch.log(1.0 + torch.exp(-x.abs()))
    return F.softplus(x)


def linear_scan(decay: Tensor, drive: Tensor, h0: Optional[Tensor] = None) -> Tensor:
    """All states of h_t = decay_t · h_{t-1} + drive_t, h_{-1} = h0 (zero if None).

    decay, drive (B, L, *S); h0 (B, *S). Returns h (B, L, *S).

    The same recurrence, in the same float operations, as the reference loop (so h is
    bit-identical), but the per-token work is only the multiply-add: decay and drive come in
    precomputed for all L, the sequence is split once along L keeping a length-1 dim, and the
    states are concatenated once — no per-token index/unsqueeze/exp/einsum. *Why not a parallel
    (log-depth) scan*: at L = 22 its O(L log L) element work made the exported block slower in
    onnxruntime on one core than this O(L) loop (docs/export.md, *The traced Mamba block*); on a
    CPU what costs is element work and op count, not depth.
    """
    hs = []
    h = None if h0 is None else h0.unsqueeze(1)  # (B, 1, D, S)
    for decay_t, drive_t in zip(decay.split(1, dim=1), drive.split(1, dim=1)):  # (B, 1, D, S) each
        h = drive_t if h is None else decay_t * h + drive_t
        hs.append(h)
    return torch.cat(hs, dim=1)


class MambaState(NamedTuple):
    """Recurrent state of one Mamba block for a batch of sequences.

    *Layout*: d_inner last — the transpose of mamba_ssm's inference cache ((B, d_inner, d_conv),
    (B, d_inner, d_state)). Every per-token broadcast and slice then runs along contiguous rows of
    d_inner; onnxruntime is slow at broadcasts over a short (d_state = 16) innermost dim and
    slices the innermost dim as a strided copy (docs/export.md, *The traced Mamba block*)."""

    conv: Tensor  # (B, d_conv - 1, d_inner): the last d_conv - 1 conv inputs, oldest first
    ssm: Tensor  # (B, d_state, d_inner)


class Mamba(nn.Module):
    """Selective SSM block (Gu & Dao 2023), mamba_ssm's ``Mamba`` parameterisation."""

    def __init__(
        self,
        d_model: int,
        d_state: int = 16,
        d_conv: int = 4,
        expand: int = 2,
        dt_rank: int | str = "auto",
        dt_min: float = 0.001,
        dt_max: float = 0.1,
        dt_init: str = "random",
        dt_scale: float = 1.0,
        dt_init_floor: float = 1e-4,
        conv_bias: bool = True,
        bias: bool = False,
        use_fast_path: bool = True,
    ) -> None:
        super().__init__()
        if d_conv < 2:
            raise ValueError(f"Mamba d_conv={d_conv}: expected an integer >= 2")
        self.d_model = d_model
        self.d_state = d_state
        self.d_conv = d_conv
        self.expand = expand
        self.d_inner = int(expand * d_model)
        self.dt_rank = math.ceil(d_model / 16) if dt_rank == "auto" else int(dt_rank)
        self.use_fast_path = use_fast_path

        self.in_proj = nn.Linear(d_model, self.d_inner * 2, bias=bias)
        # Depthwise causal conv; padding d_conv - 1 as in mamba_ssm (we apply the padding ourselves
        # from the carried conv state, so the module attribute only keeps the checkpoint layout).
        self.conv1d = nn.Conv1d(
            self.d_inner, self.d_inner, kernel_size=d_conv, groups=self.d_inner, padding=d_conv - 1, bias=conv_bias
        )
        self.act = nn.SiLU()
        self.x_proj = nn.Linear(self.d_inner, self.dt_rank + 2 * d_state, bias=False)
        self.dt_proj = nn.Linear(self.dt_rank, self.d_inner, bias=True)

        # dt_proj weight: keep the variance of dt at init independent of dt_rank.
        dt_init_std = self.dt_rank**-0.5 * dt_scale
        if dt_init == "constant":
            nn.init.constant_(self.dt_proj.weight, dt_init_std)
        elif dt_init == "random":
            nn.init.uniform_(self.dt_proj.weight, -dt_init_std, dt_init_std)
        else:
            raise ValueError(f"Mamba dt_init={dt_init!r}: expected 'random' or 'constant'")
        # dt bias: softplus(bias) is log-uniform in [dt_min, dt_max], so each channel starts with
        # its own time scale; the bias is the inverse softplus of that dt.
        dt = torch.exp(torch.rand(self.d_inner) * (math.log(dt_max) - math.log(dt_min)) + math.log(dt_min))
        dt = dt.clamp(min=dt_init_floor)
        inv_dt = dt + torch.log(-torch.expm1(-dt))
        with torch.no_grad():
            self.dt_proj.bias.copy_(inv_dt)
        self.dt_proj.bias._no_reinit = True  # tell model-wide init loops not to zero this bias

        # S4D-real initialisation: A = -(1..d_state) per channel, stored as log for positivity.
        A = torch.arange(1, d_state + 1, dtype=torch.float32).repeat(self.d_inner, 1)  # (d_inner, d_state)
        self.A_log = nn.Parameter(torch.log(A))
        self.A_log._no_weight_decay = True
        self.D = nn.Parameter(torch.ones(self.d_inner))  # skip connection
        self.D._no_weight_decay = True
        self.out_proj = nn.Linear(self.d_inner, d_model, bias=bias)

    # -- state ---------------------------------------------------------------------------------
    def init_state(self, batch_size: int, device=None, dtype=torch.float32) -> MambaState:
        """Zero state: equivalent to the zero padding of a sequence start."""
        return MambaState(
            torch.zeros(batch_size, self.d_conv - 1, self.d_inner, device=device, dtype=dtype),
            torch.zeros(batch_size, self.d_state, self.d_inner, device=device, dtype=dtype),
        )

    # -- sequence --------------------------------------------------------------------------------
    def forward(self, x: Tensor, valid: Optional[Tensor] = None) -> Tensor:
        """x (B, L, d_model) -> y (B, L, d_model), from a zero state."""
        return self.scan(x, None, valid)[0]

    def scan(
        self, x: Tensor, state: Optional[MambaState] = None, valid: Optional[Tensor] = None, *,
        keep: Optional[Tensor] = None, method: str = "auto",
    ) -> tuple[Tensor, MambaState]:
        """Scan x (B, L, d_model) from ``state`` (zero if None); returns (y (B, L, d_model), final state).

        ``valid`` (B, L) float/bool: tokens with 0 are skipped (see module docstring).
        ``keep`` (B, L) float/bool: 0 resets the carried state (conv and SSM) before token t.
        ``method``: ``"sequential"`` (the PyTorch reference loop), ``"fast"`` (``linear_scan``),
        ``"fused"`` (``selective_scan``, CPU float32, the other ops in PyTorch) or ``"auto"``: on CPU
        outside tracing, when the kernels are available, the fused passes (``_scan_fused``); while tracing (the ONNX export) fast when (B, L, d_inner,
        d_state) has at most ``FAST_SCAN_MAX_ELEMENTS`` elements; the reference loop otherwise.
        *Why linear_scan only for the traced graph*: its gain is in onnxruntime's per-op cost; in
        PyTorch eager the reference loop is no slower (docs/training.md, *Throughput*).
        """
        if method not in ("auto", "fast", "sequential", "fused"):
            raise ValueError(f"Mamba.scan method={method!r}: expected 'auto', 'fast', 'sequential' or 'fused'")
        if method == "fused" and not fused_scan.available():
            raise ValueError("Mamba.scan method='fused': the fused CPU kernels are not available "
                             "(no C compiler, or GMN_FUSED_SCAN=0); use 'auto' or 'sequential'")
        batch, length, _ = x.shape
        fresh = state is None  # the fused kernel has no initial-state input
        if valid is not None:
            valid = valid.to(x.dtype)
            x = x * valid.unsqueeze(-1)
        if method == "auto" and self._fused_cpu_ok(x):  # eager CPU: the fused passes (inference or training)
            return self._scan_fused(x, state, valid, keep)
        u, z = self.in_proj(x).chunk(2, dim=-1)  # (B, L, d_inner) each
        # Causal depthwise conv over [carried inputs, new inputs]; with a zero state this equals
        # mamba_ssm's conv1d(padding=d_conv-1)[..., :L].
        if fresh:  # zero padding (a Pad op in the export, not zeros built from traced shapes)
            u_pad = F.pad(u, (0, 0, self.d_conv - 1, 0))  # (B, L + d_conv - 1, d_inner)
        else:
            u_pad = torch.cat([state.conv, u], dim=1)
        if keep is None:
            new_conv = u_pad[:, -(self.d_conv - 1):]  # (B, d_conv - 1, d_inner)
            u = self.act(self._causal_conv(u_pad))  # (B, L, d_inner)
        else:
            keep = keep.to(x.dtype)
            u, new_conv = self._causal_conv_reset(u_pad, keep)
            u = self.act(u)

        dt, B, C = torch.split(self.x_proj(u), [self.dt_rank, self.d_state, self.d_state], dim=-1)
        dt = softplus(dt @ self.dt_proj.weight.t() + self.dt_proj.bias)  # (B, L, d_inner)
        if valid is not None:
            dt = dt * valid.unsqueeze(-1)  # Δ = 0: state passes the token unchanged
        A = -torch.exp(self.A_log.float())  # (d_inner, d_state)

        if fresh and keep is None and method == "auto" and self._fused_ok(x):
            y, last = _fused_selective_scan(
                u.transpose(1, 2).contiguous(), dt.transpose(1, 2).contiguous(), A, B.transpose(1, 2).contiguous(),
                C.transpose(1, 2).contiguous(), self.D.float(), z=z.transpose(1, 2).contiguous(), delta_bias=None,
                delta_softplus=False, return_last_state=True,
            )  # y (B, d_inner, L), last (B, d_inner, d_state)
            return self.out_proj(y.transpose(1, 2)), MambaState(new_conv, last.transpose(1, 2))

        # h_t = exp(Δ_t A) h_{t-1} + Δ_t B_t u_t ; y_t = C_t h_t, with h (d_state, d_inner).
        dtu = dt * u  # (B, L, d_inner)
        At = A.t()  # (d_state, d_inner)
        if method == "auto":
            small = batch * length * self.d_inner * self.d_state <= FAST_SCAN_MAX_ELEMENTS
            method = ("fused" if self._fused_cpu_ok(x) else
                      "fast" if small and torch.jit.is_tracing() else "sequential")
        if method == "fused":
            y, h = fused_scan.selective_scan(u, dt, At, B, C, None if fresh else state.ssm, keep)
        elif method == "fast":
            decay = torch.exp(dt.unsqueeze(2) * At)  # (B, L, d_state, d_inner)
            if keep is not None:
                decay = decay * keep.view(batch, length, 1, 1)  # the reset zeroes the carried state
            drive = dtu.unsqueeze(2) * B.unsqueeze(-1)  # (B, L, d_state, d_inner)
            hs = linear_scan(decay, drive, None if fresh else state.ssm)  # (B, L, d_state, d_inner)
            y = (C.unsqueeze(2) @ hs).squeeze(2)  # Σ_n C_n h_n: (B, L, d_inner)
            h = hs[:, -1]  # (B, d_state, d_inner)
        else:
            # Reference scan (selective_scan_ref). The (B, d_state, d_inner) terms are formed per
            # step, not for all L at once: they reach hundreds of MB at B·N = 352 tracks, T = 35.
            h = u.new_zeros(batch, self.d_state, self.d_inner) if fresh else state.ssm
            ys = []
            for t in range(length):
                if keep is not None:
                    h = h * keep[:, t].view(batch, 1, 1)
                h = torch.exp(dt[:, t].unsqueeze(1) * At) * h + dtu[:, t].unsqueeze(1) * B[:, t].unsqueeze(-1)
                ys.append(torch.einsum("bnd,bn->bd", h, C[:, t]))
            y = torch.stack(ys, dim=1)  # (B, L, d_inner)
        y = (y + u * self.D) * self.act(z)
        return self.out_proj(y), MambaState(new_conv, h)

    def _causal_conv(self, u_pad: Tensor) -> Tensor:
        """Depthwise conv of u_pad (B, L + d_conv - 1, d_inner) -> (B, L, d_inner), no activation.

        The sum of d_conv shifted slices times per-channel weights (``F.conv1d``'s products).
        *Why not F.conv1d*: onnxruntime's depthwise ``Conv`` needs two layout transposes around it
        and costs more than these slices (docs/export.md, *The traced Mamba block*), and in eager
        PyTorch its backward took 22 ms against 11–14 ms for the slices at the training update's
        node scan (256 × 22 tokens, d_inner 128; docs/training.md, *Throughput*)."""
        w = self.conv1d.weight[:, 0, :]  # (d_inner, d_conv)
        last = self.d_conv - 1  # slice ends relative to the end: constants in the graph
        out = u_pad[:, 0:-last] * w[:, 0]
        for k in range(1, self.d_conv):
            out = out + u_pad[:, k:(k - last) or None] * w[:, k]
        return out if self.conv1d.bias is None else out + self.conv1d.bias

    def _causal_conv_reset(self, u_pad: Tensor, keep: Tensor) -> tuple[Tensor, Tensor]:
        """``_causal_conv`` where keep (B, L) = 0 drops every input before token t from its window
        (an episode start), and the conv state after the last token. An input k tokens back
        survives while keep_{t-k+1} … keep_t are all 1. Returns (B, L, d_inner), (B, d_conv - 1, d_inner)."""
        length, k_size = keep.shape[1], self.d_conv
        w = self.conv1d.weight[:, 0, :]  # (d_inner, d_conv)
        keep_pad = F.pad(keep, (k_size - 1, 0), value=1.0)  # (B, L + d_conv - 1); the carried inputs see keep_0..
        alive = [None]  # alive[k] (B, L, 1): does the input k tokens back belong to token t's episode?
        for k in range(1, k_size):
            step = keep_pad[:, k_size - k:k_size - k + length].unsqueeze(-1)
            alive.append(step if alive[-1] is None else alive[-1] * step)
        out = u_pad[:, k_size - 1:] * w[:, k_size - 1]
        for j in range(k_size - 1):  # window slot j holds the input d_conv - 1 - j tokens back
            out = out + u_pad[:, j:j + length] * w[:, j] * alive[k_size - 1 - j]
        if self.conv1d.bias is not None:
            out = out + self.conv1d.bias
        return out, self._conv_tail(u_pad[:, -(k_size - 1):], keep)

    def _conv_tail(self, last: Tensor, keep: Tensor) -> Tensor:
        """The conv state after a scan with resets: last (B, d_conv - 1, d_inner) = the last d_conv - 1
        conv inputs ([carried, new] inputs' tail, oldest first), keep (B, L). An input survives while
        no reset came after it: slot j (d_conv - 1 - j tokens before the end) × keep of the last
        d_conv - 2 - j tokens. Returns (B, d_conv - 1, d_inner)."""
        k_size = self.d_conv
        keep_pad = F.pad(keep, (k_size - 1, 0), value=1.0)[:, -(k_size - 2):] if k_size > 2 else None  # (B, d_conv - 2)
        tail = []
        for j in range(k_size - 1):
            later = k_size - 2 - j  # tokens after slot j
            alive = None if later == 0 else keep_pad[:, keep_pad.shape[1] - later:].prod(1).view(-1, 1, 1)
            tail.append(last[:, j:j + 1] if alive is None else last[:, j:j + 1] * alive)
        return torch.cat(tail, dim=1)

    def _fused_inference_ok(self, x: Tensor) -> bool:
        """The fused inference path: eager CPU float32 with nothing to differentiate."""
        return self._fused_cpu_ok(x) and not (torch.is_grad_enabled() and (
            x.requires_grad or any(p.requires_grad for p in self.parameters())))

    def _scan_fused(self, x: Tensor, state: Optional[MambaState], valid: Optional[Tensor],
                    keep: Optional[Tensor]) -> tuple[Tensor, MambaState]:
        """``scan`` on the CPU with the fused C passes around the three projections: conv + SiLU, then
        softplus(Δ) + the recurrence + D skip + SiLU(z) gate — the ~15 elementwise ops of the PyTorch
        path over (B, L, d_inner) tensors in two (docs/training.md, *Throughput*). Inference (nothing
        to differentiate, no resets) runs the forward-only kernels (``selective_scan.conv_silu``,
        ``mamba_inner``); training and the replay's resets their versions with a backward
        (``conv_silu_train``, ``mamba_inner_train``). The same function to float rounding as the
        PyTorch path (tested, values and gradients)."""
        xz = self.in_proj(x)  # (B, L, 2·d_inner): u | z
        k, d, length = self.d_conv, self.d_inner, x.shape[1]
        u_in, z = xz.chunk(2, dim=-1)  # strided views the passes read in place (their backward: one cat)
        prev = None if state is None else state.conv
        wT = self.conv1d.weight[:, 0, :].t()  # (d_conv, d_inner)
        train = keep is not None or not self._fused_inference_ok(x)
        if train:
            u = fused_scan.conv_silu_train(u_in, prev, keep, wT, self.conv1d.bias)  # (B, L, d_inner)
        else:
            u = fused_scan.conv_silu(xz, d, prev, wT, self.conv1d.bias)
        if length >= k - 1:
            last = u_in[:, length - (k - 1):]  # the last d_conv - 1 conv inputs
        else:
            head = u_in.new_zeros(u_in.shape[0], k - 1, d) if prev is None else prev
            last = torch.cat([head, u_in], dim=1)[:, -(k - 1):]
        new_conv = last if keep is None else self._conv_tail(last, keep.to(x.dtype))
        dt, B, C = torch.split(self.x_proj(u), [self.dt_rank, self.d_state, self.d_state], dim=-1)
        dtr = dt @ self.dt_proj.weight.t()  # Δ before its bias and softplus: (B, L, d_inner)
        At = -torch.exp(self.A_log.float()).t()  # (d_state, d_inner)
        h0 = None if state is None else state.ssm
        if train:
            y, h = fused_scan.mamba_inner_train(u, dtr, self.dt_proj.bias, valid, At, B, C, self.D, z, h0, keep)
        else:
            y, h = fused_scan.mamba_inner(u, dtr, self.dt_proj.bias, valid, At, B, C, self.D, xz, h0)
        return self.out_proj(y), MambaState(new_conv.contiguous(), h)

    def _fused_cpu_ok(self, x: Tensor) -> bool:
        return (x.device.type == "cpu" and x.dtype == torch.float32 and not torch.jit.is_tracing()
                and not torch.compiler.is_compiling() and fused_scan.available())

    def scan_ref(
        self, x: Tensor, state: Optional[MambaState] = None, valid: Optional[Tensor] = None
    ) -> tuple[Tensor, MambaState]:
        """``scan`` with the sequential reference loop, whatever the sizes and autograd mode."""
        return self.scan(x, state, valid, method="sequential")

    def _fused_ok(self, x: Tensor) -> bool:
        # The fused kernel is a speed path only: never while tracing/exporting, never on CPU.
        return (
            self.use_fast_path and _fused_selective_scan is not None and x.is_cuda
            and not torch.jit.is_tracing() and not torch.compiler.is_compiling()
        )

    # -- one token -------------------------------------------------------------------------------
    def step(self, x: Tensor, state: MambaState) -> tuple[Tensor, MambaState]:
        """One token x (*, d_model) -> (y (*, d_model), new state). Pure: no in-place writes.

        Any leading dims (*) — a batch (B,) or B × N object tracks — with the state's conv
        (*, d_conv - 1, d_inner) and ssm (*, d_state, d_inner); no reshapes, so the exported graph
        carries no shape arithmetic."""
        if self._fused_inference_ok(x):  # eager inference: the scan's two fused passes over one token
            lead = x.shape[:-1]
            y, st = self._scan_fused(x.reshape(-1, 1, self.d_model), MambaState(
                state.conv.reshape(-1, *state.conv.shape[-2:]), state.ssm.reshape(-1, *state.ssm.shape[-2:])), None, None)
            return y.view(*lead, self.d_model), MambaState(st.conv.view(state.conv.shape), st.ssm.view(state.ssm.shape))
        u, z = self.in_proj(x).chunk(2, dim=-1)  # (*, d_inner) each
        window = torch.cat([state.conv, u.unsqueeze(-2)], dim=-2)  # (*, d_conv, d_inner)
        u = (window * self.conv1d.weight[:, 0, :].t()).sum(-2)  # (*, d_inner)
        if self.conv1d.bias is not None:
            u = u + self.conv1d.bias
        u = self.act(u)
        dt, B, C = torch.split(self.x_proj(u), [self.dt_rank, self.d_state, self.d_state], dim=-1)
        dt = softplus(dt @ self.dt_proj.weight.t() + self.dt_proj.bias)  # (*, d_inner)
        At = -torch.exp(self.A_log.float()).t()  # (d_state, d_inner)
        if self._fused_cpu_ok(x):  # eager rollouts: one fused pass over h instead of ~6 ops
            lead, s, d = u.shape[:-1], self.d_state, self.d_inner
            y, h = fused_scan.selective_scan(u.reshape(-1, 1, d), dt.reshape(-1, 1, d), At, B.reshape(-1, 1, s),
                                             C.reshape(-1, 1, s), state.ssm.reshape(-1, s, d))
            y, h = y.view(*lead, d), h.view(*lead, s, d)
        else:
            h = torch.exp(dt.unsqueeze(-2) * At) * state.ssm + (dt * u).unsqueeze(-2) * B.unsqueeze(-1)  # (*, d_state, d_inner)
            y = (C.unsqueeze(-2) @ h).squeeze(-2)  # Σ_n C_n h_n: (*, d_inner)
        y = (y + u * self.D) * self.act(z)
        return self.out_proj(y), MambaState(window[..., 1:, :], h)
