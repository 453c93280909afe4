"""Fused CPU selective scan: the Mamba recurrence as one C loop per sequence, forward and backward.

    h_t = keep_t · exp(Δ_t A) ⊙ h_{t-1} + (Δ_t u_t) ⊗ B_t          h (d_state, d_inner)
    y_t = Σ_n C_t[n] h_t[n]                                          y (d_inner,)

``keep`` (B, L) multiplies the carried state before step t (0 = an episode starts at t, the
rollout replay's reset); without it every keep is 1. The D skip and the z gate stay in PyTorch.

*Why*: in eager PyTorch every token of the scan is ~6 ops over a (B, d_state, d_inner) tensor, and
their autograd graph is as many again — ~70 % of a quickstart training step (docs/training.md).
Here a token is one pass over h in registers/L1, and the backward recomputes the forward states of
one sequence at a time (a few hundred KB) instead of storing them.

The C source below is compiled on first use with the system C compiler into
``$GMN_KERNEL_CACHE`` (default ``~/.cache/gmn/kernels``; no torch headers, < 1 s) and called via
ctypes, which releases the GIL, so the batch is split across ``torch.get_num_threads()`` Python
threads. Without a compiler, or with ``GMN_FUSED_SCAN=0``, ``available()`` is False and
``Mamba`` keeps its PyTorch reference loop (the test oracle either way). No ``-ffast-math``: it
would switch the whole process to flush-to-zero; ``exp`` is a vectorisable polynomial instead
(relative error < 2e-7 on the range the scan sees, Δ·A ≤ 0), and ``-fno-trapping-math`` lets the
compiler turn its clamp into a select, without which nothing vectorises.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import subprocess
import tempfile
import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Optional

import torch
from torch import Tensor

_SOURCE = r"""
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* exp(x) for x <= 0 (Cody-Waite reduction + degree-6 polynomial); branch- and call-free, so the
   loops below vectorise. */
static inline float exp_neg(float x) {
    x = x < -87.0f ? -87.0f : x;
    const float big = 12582912.0f; /* 1.5 * 2^23: adding it rounds to the nearest integer */
    float n = (x * 1.44269504088896341f + big) - big;
    float r = x - n * 0.693145751953125f - n * 1.428606765330187045e-06f;
    float p = 1.0f / 720.0f;
    p = p * r + 1.0f / 120.0f;
    p = p * r + 1.0f / 24.0f;
    p = p * r + 1.0f / 6.0f;
    p = p * r + 0.5f;
    p = p * r + 1.0f;
    p = p * r + 1.0f;
    union { int32_t i; float f; } s;
    s.i = ((int32_t)n + 127) << 23; /* 2^n */
    return p * s.f;
}

/* One token of one sequence: h = k * exp(dt A) * h_prev + dt u B (h may alias h_prev), y = sum_n C[n] h[n]. */
static inline void advance(int64_t S, int64_t D, float k, const float *ut, const float *dtt, const float *At,
                           const float *Bt, const float *Ct, const float *hp, float *h, float *yt) {
    memset(yt, 0, sizeof(float) * D);
    for (int64_t n = 0; n < S; ++n) {
        const float bn = Bt[n], cn = Ct[n];
        const float *hpn = hp + n * D, *an = At + n * D;
        float *hn = h + n * D;
        #pragma omp simd
        for (int64_t d = 0; d < D; ++d) {
            float v = k * exp_neg(dtt[d] * an[d]) * hpn[d] + dtt[d] * ut[d] * bn;
            hn[d] = v;
            yt[d] += cn * v;
        }
    }
}

/* Forward of sequences [b0, b1). u, dt (B, L, D); Bm, Cm (B, L, S); At (S, D); h0 (B, S, D) or NULL;
   keep (B, L) or NULL. Writes y (B, L, D) and hT (B, S, D). */
void gmn_scan_fwd(int64_t b0, int64_t b1, int64_t L, int64_t S, int64_t D,
                  const float *u, const float *dt, const float *At, const float *Bm, const float *Cm,
                  const float *h0, const float *keep, float *y, float *hT) {
    float *h = (float *)malloc(sizeof(float) * S * D);
    for (int64_t b = b0; b < b1; ++b) {
        if (h0) memcpy(h, h0 + b * S * D, sizeof(float) * S * D);
        else memset(h, 0, sizeof(float) * S * D);
        for (int64_t t = 0; t < L; ++t) {
            const int64_t bt = b * L + t;
            advance(S, D, keep ? keep[bt] : 1.0f, u + bt * D, dt + bt * D, At, Bm + bt * S, Cm + bt * S, h, h, y + bt * D);
        }
        memcpy(hT + b * S * D, h, sizeof(float) * S * D);
    }
    free(h);
}

/* Backward of sequences [b0, b1): recomputes the states of one sequence, then runs the recurrence
   in reverse. dy (B, L, D); dhT (B, S, D) or NULL. Writes du, ddt (B, L, D), dB, dC (B, L, S),
   dh0 (B, S, D) (if not NULL) and adds into dAt (S, D) (one buffer per caller thread). */
void gmn_scan_bwd(int64_t b0, int64_t b1, int64_t L, int64_t S, int64_t D,
                  const float *u, const float *dt, const float *At, const float *Bm, const float *Cm,
                  const float *h0, const float *keep, const float *dy, const float *dhT,
                  float *du, float *ddt, float *dAt, float *dB, float *dC, float *dh0) {
    float *hs = (float *)malloc(sizeof(float) * (L + 1) * S * D); /* hs[0] = h0, hs[t+1] = h_t */
    float *dh = (float *)malloc(sizeof(float) * S * D);
    float *y_unused = (float *)malloc(sizeof(float) * D);
    for (int64_t b = b0; b < b1; ++b) {
        if (h0) memcpy(hs, h0 + b * S * D, sizeof(float) * S * D);
        else memset(hs, 0, sizeof(float) * S * D);
        for (int64_t t = 0; t < L; ++t) {
            const int64_t bt = b * L + t;
            advance(S, D, keep ? keep[bt] : 1.0f, u + bt * D, dt + bt * D, At, Bm + bt * S, Cm + bt * S,
                    hs + t * S * D, hs + (t + 1) * S * D, y_unused);
        }
        if (dhT) memcpy(dh, dhT + b * S * D, sizeof(float) * S * D);
        else memset(dh, 0, sizeof(float) * S * D);
        for (int64_t t = L - 1; t >= 0; --t) {
            const int64_t bt = b * L + t;
            const float *ut = u + bt * D, *dtt = dt + bt * D, *dyt = dy + bt * D;
            const float k = keep ? keep[bt] : 1.0f;
            float *dut = du + bt * D, *ddtt = ddt + bt * D;
            memset(dut, 0, sizeof(float) * D);
            memset(ddtt, 0, sizeof(float) * D);
            for (int64_t n = 0; n < S; ++n) {
                const float bn = Bm[bt * S + n], cn = Cm[bt * S + n];
                const float *hp = hs + (t * S + n) * D, *hn = hs + ((t + 1) * S + n) * D, *an = At + n * D;
                float *dhn = dh + n * D, *dan = dAt + n * D;
                float sc = 0.0f, sb = 0.0f;
                #pragma omp simd reduction(+:sc, sb)
                for (int64_t d = 0; d < D; ++d) {
                    const float g = dhn[d] + dyt[d] * cn;       /* dL/dh_t */
                    const float a = k * exp_neg(dtt[d] * an[d]); /* dh_t/dh_{t-1} */
                    const float ga = g * a * hp[d];              /* through exp(Δ A) */
                    sc += dyt[d] * hn[d];
                    sb += g * dtt[d] * ut[d];
                    dut[d] += g * dtt[d] * bn;
                    ddtt[d] += g * ut[d] * bn + ga * an[d];
                    dan[d] += ga * dtt[d];
                    dhn[d] = g * a;
                }
                dC[bt * S + n] = sc;
                dB[bt * S + n] = sb;
            }
        }
        if (dh0) memcpy(dh0 + b * S * D, dh, sizeof(float) * S * D);
    }
    free(y_unused);
    free(dh);
    free(hs);
}
"""

# -fno-trapping-math: without it gcc keeps exp_neg's clamp as a branch and no loop vectorises (gcc 12,
# -fopt-info-vec: "control flow in loop"); with it the forward is bit-identical and 6.5x faster
# (docs/training.md, *Throughput*). It changes no rounding or denormal mode, unlike -ffast-math.
_FLAGS = ["-O3", "-march=native", "-mprefer-vector-width=512", "-fopenmp-simd", "-fno-math-errno",
          "-fno-trapping-math", "-shared", "-fPIC"]
_lib: Optional[ctypes.CDLL] = None
_lib_error: Optional[str] = None
_lock = threading.Lock()
_pool: Optional[ThreadPoolExecutor] = None


def _cache_dir() -> Path:
    return Path(os.environ.get("GMN_KERNEL_CACHE", Path.home() / ".cache" / "gmn" / "kernels"))


def _build() -> ctypes.CDLL:
    """Compile (once per source, flags and CPU) and load the shared library."""
    cpu = platform.processor() or platform.machine()
    try:
        cpu += next(l for l in Path("/proc/cpuinfo").read_text().splitlines() if l.startswith("flags"))
    except (OSError, StopIteration):
        pass
    key = hashlib.sha256("\n".join([_SOURCE, " ".join(_FLAGS), cpu]).encode()).hexdigest()[:16]
    path = _cache_dir() / f"gmn_scan_{key}.so"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        compiler = os.environ.get("CC", "cc")
        with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
            src, out = Path(tmp) / "scan.c", Path(tmp) / "scan.so"
            src.write_text(_SOURCE)
            subprocess.run([compiler, *_FLAGS, str(src), "-o", str(out)], check=True, capture_output=True, text=True)
            os.replace(out, path)  # atomic: concurrent builders each rename a complete file
    lib = ctypes.CDLL(str(path))
    i64, ptr = ctypes.c_int64, ctypes.c_void_p
    lib.gmn_scan_fwd.argtypes = [i64] * 5 + [ptr] * 9
    lib.gmn_scan_bwd.argtypes = [i64] * 5 + [ptr] * 15
    lib.gmn_scan_fwd.restype = lib.gmn_scan_bwd.restype = None
    return lib


def available() -> bool:
    """True when the fused kernel is built and enabled (``GMN_FUSED_SCAN`` is not ``0``)."""
    global _lib, _lib_error
    if os.environ.get("GMN_FUSED_SCAN", "1") == "0":
        return False
    if _lib is None and _lib_error is None:
        with _lock:
            if _lib is None and _lib_error is None:
                try:
                    _lib = _build()
                except (OSError, subprocess.CalledProcessError) as e:
                    detail = getattr(e, "stderr", "") or str(e)
                    _lib_error = detail
                    warnings.warn(f"gmn: the fused CPU selective scan could not be built ({detail.strip()[:200]}); "
                                  "Mamba uses its PyTorch loop (slower, same results)", RuntimeWarning, stacklevel=2)
    return _lib is not None


def _ptr(t: Optional[Tensor]):
    return None if t is None else t.data_ptr()


def _run(fn, batch: int, args_of) -> None:
    """Call ``fn(b0, b1, ...)`` over [0, batch) split across torch's thread count."""
    global _pool
    n = max(1, min(torch.get_num_threads(), batch))
    if n == 1:
        fn(0, batch, *args_of(0))
        return
    if _pool is None or _pool._max_workers < n - 1:
        _pool = ThreadPoolExecutor(max_workers=n - 1, thread_name_prefix="gmn-scan")
    bounds = [batch * i // n for i in range(n + 1)]
    # The calling thread takes the first part itself: one thread hand-off fewer per call.
    futures = [_pool.submit(fn, bounds[i], bounds[i + 1], *args_of(i)) for i in range(1, n)]
    fn(bounds[0], bounds[1], *args_of(0))
    for f in futures:
        f.result()


class _SelectiveScan(torch.autograd.Function):
    @staticmethod
    def forward(ctx, u, dt, At, Bm, Cm, h0, keep):
        batch, length, d = u.shape
        s = At.shape[0]
        y = u.new_empty(batch, length, d)
        hT = u.new_empty(batch, s, d)
        args = (length, s, d, _ptr(u), _ptr(dt), _ptr(At), _ptr(Bm), _ptr(Cm), _ptr(h0), _ptr(keep), _ptr(y), _ptr(hT))
        _run(_lib.gmn_scan_fwd, batch, lambda i: args)
        ctx.save_for_backward(u, dt, At, Bm, Cm, h0, keep)
        return y, hT

    @staticmethod
    def backward(ctx, dy, dhT):
        u, dt, At, Bm, Cm, h0, keep = ctx.saved_tensors
        batch, length, d = u.shape
        s = At.shape[0]
        dy = torch.zeros_like(u) if dy is None else dy.contiguous()
        dhT = None if dhT is None else dhT.contiguous()
        du, ddt = torch.empty_like(u), torch.empty_like(dt)
        dB, dC = torch.empty_like(Bm), torch.empty_like(Cm)
        dh0 = torch.empty_like(h0) if h0 is not None else None
        n = max(1, min(torch.get_num_threads(), batch))
        dA = At.new_zeros(n, s, d)  # one accumulator per thread, summed below
        args = (length, s, d, _ptr(u), _ptr(dt), _ptr(At), _ptr(Bm), _ptr(Cm), _ptr(h0), _ptr(keep), _ptr(dy),
                _ptr(dhT), _ptr(du), _ptr(ddt))
        _run(_lib.gmn_scan_bwd, batch, lambda i: (*args, dA[i].data_ptr(), _ptr(dB), _ptr(dC), _ptr(dh0)))
        return du, ddt, dA.sum(0), dB, dC, dh0, None


def selective_scan(u: Tensor, dt: Tensor, At: Tensor, Bm: Tensor, Cm: Tensor, h0: Optional[Tensor] = None,
                   keep: Optional[Tensor] = None) -> tuple[Tensor, Tensor]:
    """u, dt (B, L, d_inner); At (d_state, d_inner) = Aᵀ (negative); Bm, Cm (B, L, d_state);
    h0 (B, d_state, d_inner) or None (zero); keep (B, L) or None. Returns y (B, L, d_inner) = Σ_n C h
    (no D skip, no gate) and the final state (B, d_state, d_inner). float32 CPU tensors; differentiable
    in u, dt, At, Bm, Cm, h0. Call only when ``available()``."""
    f32 = torch.float32
    tensors = [u, dt, At, Bm, Cm] + [x for x in (h0, keep) if x is not None]
    if any(x.dtype != f32 or x.device.type != "cpu" for x in tensors):
        raise ValueError("selective_scan: expected float32 CPU tensors")
    c = [x.contiguous() for x in (u, dt, At, Bm, Cm)]
    h0 = None if h0 is None else h0.contiguous()
    keep = None if keep is None else keep.detach().contiguous()
    return _SelectiveScan.apply(*c, h0, keep)
