"""Fused CPU selective scan: the Mamba recurrence as one C loop per sequence, forward and backward.

    h_t = keep_t · exp(Δ_t A) ⊙ h_{t-1} + (Δ_t u_t) ⊗ B_t          h (d_state, d_inner)
    y_t = Σ_n C_t[n] h_t[n]                                          y (d_inner,)

``keep`` (B, L) multiplies the carried state before step t (0 = an episode starts at t, the
rollout replay's reset); without it every keep is 1. Two more passes take in the rest of Mamba's
elementwise work: ``conv_silu`` (depthwise causal conv + SiLU) and ``mamba_inner`` (softplus(Δ) +
the recurrence + D skip + SiLU(z) gate) — forward-only for inference (``Mamba.scan`` /
``Mamba.step`` under ``torch.no_grad()``), and as ``conv_silu_train`` / ``mamba_inner_train`` with
their own backward and the replay's resets for the training update (``Mamba._scan_fused``;
docs/training.md, *Throughput*).

*Why*: in eager PyTorch every token of the scan is ~6 ops over a (B, d_state, d_inner) tensor, and
their autograd graph is as many again — ~70 % of a quickstart training step (docs/training.md).
Here a token is one pass over h in registers/L1, and the backward recomputes the forward states and
decays of one sequence at a time (a few hundred KB) instead of storing them; keeping the decays
of the recompute saves the backward a second ``exp`` per element (bitwise the same gradients).

The C source below is compiled on first use with the system C compiler into
``$GMN_KERNEL_CACHE`` (default ``~/.cache/gmn/kernels``; no torch headers, < 1 s) and called via
ctypes, which releases the GIL; the batch is split across ``torch.get_num_threads()`` threads of
torch's own OpenMP team when torch runs on libgomp (``_build``), else of a Python thread pool. Without a compiler, or with ``GMN_FUSED_SCAN=0``, ``available()`` is False and
``Mamba`` keeps its PyTorch reference loop (the test oracle either way). No ``-ffast-math``: it
would switch the whole process to flush-to-zero; ``exp`` is a vectorisable polynomial instead
(relative error < 2e-7 on the range the scan sees, Δ·A ≤ 0), and ``-fno-trapping-math`` lets the
compiler turn its clamp into a select, without which nothing vectorises.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Optional

import torch
from torch import Tensor

from gmn import native

_SOURCE = r"""
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>

/* exp(x) for x <= 88 (Cody-Waite reduction + degree-6 polynomial), clamped at -87; branch- and
   call-free, so the loops below vectorise. The scan calls it with x <= 0. */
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

/* exp(x) for any float x: exp_neg's reduction and polynomial hold for x > 0 too; clamped at 88
   (exp(88) is finite). */
static inline float exp_any(float x) {
    return exp_neg(x > 88.0f ? 88.0f : x);
}

/* log(1 + e) for 0 <= e <= 1: 2 atanh(s), s = e / (2 + e) <= 1/3 (no rounding of 1 + e), the
   series to s^13 (truncation < 1e-8). */
static inline float log1p_unit(float e) {
    const float s = e / (2.0f + e), s2 = s * s;
    float p = 2.0f / 13.0f;
    p = p * s2 + 2.0f / 11.0f;
    p = p * s2 + 2.0f / 9.0f;
    p = p * s2 + 2.0f / 7.0f;
    p = p * s2 + 2.0f / 5.0f;
    p = p * s2 + 2.0f / 3.0f;
    p = p * s2 + 2.0f;
    return s * p;
}

/* h = sequence b's initial state: h0[b], or zeros when h0 is NULL. */
static inline void load_state(float *h, const float *h0, int64_t b, int64_t S, int64_t D) {
    if (h0) memcpy(h, h0 + b * S * D, sizeof(float) * S * D);
    else memset(h, 0, sizeof(float) * S * D);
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
        load_state(h, h0, b, S, D);
        for (int64_t t = 0; t < L; ++t) {
            const int64_t bt = b * L + t;
            advance(S, D, keep ? keep[bt] : 1.0f, u + bt * D, dt + bt * D, At, Bm + bt * S, Cm + bt * S, h, h, y + bt * D);
        }
        memcpy(hT + b * S * D, h, sizeof(float) * S * D);
    }
    free(h);
}

/* Index of the last reset at or before token t of a sequence (keep_t = 0: the inputs before t are
   dropped), or -(K + 1) when none came yet: conv input j (j < 0: the carried ones) reaches token t
   iff j >= that index. */
static inline int64_t last_reset(const float *keep_b, int64_t t, int64_t r) {
    return (keep_b && keep_b[t] == 0.0f) ? t : r;
}

/* Conv input j of token t of sequence b (j < 0: the carried inputs prev, or zeros if NULL) if it
   reaches the token (j >= r, the last reset: last_reset), else NULL. x rows have stride ldx. */
static inline const float *conv_input(int64_t b, int64_t j, int64_t r, int64_t L, int64_t D, int64_t K,
                                      const float *x, int64_t ldx, const float *prev) {
    if (j < r) return NULL;
    if (j >= 0) return x + (b * L + j) * ldx;
    return prev ? prev + (b * (K - 1) + (K - 1) + j) * D : NULL;
}

/* The conv's sum for token t of sequence b into o (D): sum_k wT[k] x_{t-K+1+k} over the inputs that
   reach it, in Mamba._causal_conv's order (no bias). */
static inline void conv_token(int64_t b, int64_t t, int64_t r, int64_t L, int64_t D, int64_t K, const float *x,
                              int64_t ldx, const float *prev, const float *wT, float *o) {
    memset(o, 0, sizeof(float) * D);
    for (int64_t k = 0; k < K; ++k) {
        const float *src = conv_input(b, t - (K - 1) + k, r, L, D, K, x, ldx, prev);
        if (!src) continue;
        const float *wk = wT + k * D;
        #pragma omp simd
        for (int64_t d = 0; d < D; ++d) o[d] += src[d] * wk[d];
    }
}

/* Depthwise causal conv + SiLU of sequences [b0, b1). x (B, L, ldx): the conv inputs are its first
   D channels; prev (B, K-1, D) the K-1 inputs before token 0, oldest first, or NULL (zeros: a
   sequence start); keep (B, L) or NULL (0 drops every input before token t from its window: an
   episode start); wT (K, D); bias (D) or NULL. Writes out (B, L, D) =
   SiLU(sum_k wT[k] x_{t-K+1+k} + bias), the products summed in Mamba._causal_conv's order. */
void gmn_conv_silu_fwd(int64_t b0, int64_t b1, int64_t L, int64_t D, int64_t K, const float *x, int64_t ldx,
                       const float *prev, const float *keep, const float *wT, const float *bias, float *out) {
    for (int64_t b = b0; b < b1; ++b) {
        int64_t r = -(K + 1);
        for (int64_t t = 0; t < L; ++t) {
            r = last_reset(keep ? keep + b * L : NULL, t, r);
            float *o = out + (b * L + t) * D;
            conv_token(b, t, r, L, D, K, x, ldx, prev, wT, o);
            if (bias) {
                #pragma omp simd
                for (int64_t d = 0; d < D; ++d) o[d] += bias[d];
            }
            #pragma omp simd
            for (int64_t d = 0; d < D; ++d) o[d] = o[d] / (1.0f + exp_any(-o[d]));
        }
    }
}

/* Backward of gmn_conv_silu_fwd for sequences [b0, b1) (arguments as there; the pre-activation is
   recomputed). dout (B, L, D). Writes dx (B, L, D) (the conv inputs' gradient) and dprev (B, K-1, D)
   (if not NULL); adds into acc = [dwT (K, D), dbias (D)] (one buffer per caller thread). */
void gmn_conv_silu_bwd(int64_t b0, int64_t b1, int64_t L, int64_t D, int64_t K, const float *x, int64_t ldx,
                       const float *prev, const float *keep, const float *wT, const float *bias,
                       const float *dout, float *dx, float *dprev, float *acc) {
    float *c = (float *)malloc(sizeof(float) * D);
    float *dwT = acc, *dbias = acc + K * D;
    for (int64_t b = b0; b < b1; ++b) {
        memset(dx + b * L * D, 0, sizeof(float) * L * D);
        if (dprev) memset(dprev + b * (K - 1) * D, 0, sizeof(float) * (K - 1) * D);
        int64_t r = -(K + 1);
        for (int64_t t = 0; t < L; ++t) {
            r = last_reset(keep ? keep + b * L : NULL, t, r);
            conv_token(b, t, r, L, D, K, x, ldx, prev, wT, c);
            const float *go = dout + (b * L + t) * D;
            #pragma omp simd
            for (int64_t d = 0; d < D; ++d) {
                const float a = bias ? c[d] + bias[d] : c[d];
                const float sg = 1.0f / (1.0f + exp_any(-a));
                c[d] = go[d] * sg * (1.0f + a * (1.0f - sg)); /* dL/d(pre-activation) */
                dbias[d] += c[d];
            }
            for (int64_t k = 0; k < K; ++k) {
                const int64_t j = t - (K - 1) + k;
                const float *src = conv_input(b, j, r, L, D, K, x, ldx, prev);
                if (!src) continue;
                /* the input's gradient row: dx for the new inputs, dprev (if wanted) for the carried */
                float *dsrc = j >= 0 ? dx + (b * L + j) * D : dprev ? dprev + (b * (K - 1) + (K - 1) + j) * D : NULL;
                const float *wk = wT + k * D;
                float *dwk = dwT + k * D;
                #pragma omp simd
                for (int64_t d = 0; d < D; ++d) dwk[d] += c[d] * src[d];
                if (dsrc) {
                    #pragma omp simd
                    for (int64_t d = 0; d < D; ++d) dsrc[d] += c[d] * wk[d];
                }
            }
        }
    }
    free(c);
}

/* Δ of one token: softplus(dtr + dtb) * v (torch's threshold 20) into dt (D). */
static inline void softplus_dt(int64_t D, const float *rt, const float *dtb, float v, float *dt) {
    #pragma omp simd
    for (int64_t d = 0; d < D; ++d) {
        const float a = rt[d] + dtb[d];
        const float m = a > 0.0f ? a : 0.0f;
        const float sp = a > 20.0f ? a : m + log1p_unit(exp_neg(-fabsf(a)));
        dt[d] = sp * v;
    }
}

/* Mamba's inner forward of sequences [b0, b1): per token, dt = softplus(dtr + dtb) * valid, the
   recurrence as gmn_scan_fwd (keep (B, L) or NULL resets the state before token t), then
   y = (sum_n C h + Dsk u) * SiLU(z). u, dtr (B, L, D); dtb, Dsk (D); valid (B, L) or NULL;
   z (B, L, ldz) (its first D channels); h0 (B, S, D) or NULL. Writes y (B, L, D), hT (B, S, D) and,
   if not NULL, ys (B, L, D) = sum_n C h (the gate's input, kept for the backward). */
void gmn_inner_fwd(int64_t b0, int64_t b1, int64_t L, int64_t S, int64_t D,
                   const float *u, const float *dtr, const float *dtb, const float *valid, const float *At,
                   const float *Bm, const float *Cm, const float *Dsk, const float *z, int64_t ldz,
                   const float *h0, const float *keep, float *y, float *hT, float *ys_out) {
    float *h = (float *)malloc(sizeof(float) * S * D);
    float *dt = (float *)malloc(sizeof(float) * D);
    float *ysb = (float *)malloc(sizeof(float) * D);
    for (int64_t b = b0; b < b1; ++b) {
        load_state(h, h0, b, S, D);
        for (int64_t t = 0; t < L; ++t) {
            const int64_t bt = b * L + t;
            const float *ut = u + bt * D, *zt = z + bt * ldz;
            float *ys = ys_out ? ys_out + bt * D : ysb;
            softplus_dt(D, dtr + bt * D, dtb, valid ? valid[bt] : 1.0f, dt);
            advance(S, D, keep ? keep[bt] : 1.0f, ut, dt, At, Bm + bt * S, Cm + bt * S, h, h, ys);
            float *yo = y + bt * D;
            #pragma omp simd
            for (int64_t d = 0; d < D; ++d) yo[d] = (ys[d] + ut[d] * Dsk[d]) * (zt[d] / (1.0f + exp_any(-zt[d])));
        }
        memcpy(hT + b * S * D, h, sizeof(float) * S * D);
    }
    free(ysb);
    free(dt);
    free(h);
}

/* The states of one sequence for the backward (its own rows: u_b, dt_b (L, D), B_b (L, S), h0_b (S, D)
   or NULL, keep_b (L) or NULL): hs[0] = h0 (or zeros), hs[t+1] = h_t, and the decay of each step
   as[t] = keep_t * exp(dt_t A) (the same products as `advance`, without y). */
static void recompute(int64_t L, int64_t S, int64_t D, const float *u_b, const float *dt_b, const float *At,
                      const float *B_b, const float *h0_b, const float *keep_b, float *hs, float *as) {
    if (h0_b) memcpy(hs, h0_b, sizeof(float) * S * D);
    else memset(hs, 0, sizeof(float) * S * D);
    for (int64_t t = 0; t < L; ++t) {
        const float k = keep_b ? keep_b[t] : 1.0f;
        const float *ut = u_b + t * D, *dtt = dt_b + t * D, *Bt = B_b + t * S;
        for (int64_t n = 0; n < S; ++n) {
            const float bn = Bt[n];
            const float *hpn = hs + (t * S + n) * D, *an = At + n * D;
            float *hn = hs + ((t + 1) * S + n) * D, *a = as + (t * S + n) * D;
            #pragma omp simd
            for (int64_t d = 0; d < D; ++d) {
                const float ad = k * exp_neg(dtt[d] * an[d]);
                a[d] = ad;
                hn[d] = ad * hpn[d] + dtt[d] * ut[d] * bn;
            }
        }
    }
}

/* One token of the reverse recurrence: g = dh + dy C_n is dL/dh_t; adds dL/du and dL/ddt of the
   token into dut, ddtt and dL/dA into dAt, writes dB, dC of the token, and leaves dL/dh_{t-1} in dh. */
static inline void retreat(int64_t S, int64_t D, const float *ut, const float *dtt, const float *At,
                           const float *Bt, const float *Ct, const float *hp, const float *hn, const float *at,
                           const float *dyt, float *dh, float *dut, float *ddtt, float *dAt, float *dBt, float *dCt) {
    for (int64_t n = 0; n < S; ++n) {
        const float bn = Bt[n], cn = Ct[n];
        const float *hpn = hp + n * D, *hnn = hn + n * D, *an = At + n * D, *atn = at + n * D;
        float *dhn = dh + n * D, *dan = dAt + n * D;
        float sc = 0.0f, sb = 0.0f;
        #pragma omp simd reduction(+:sc, sb)
        for (int64_t d = 0; d < D; ++d) {
            const float g = dhn[d] + dyt[d] * cn;       /* dL/dh_t */
            const float a = atn[d];                      /* dh_t/dh_{t-1} */
            const float ga = g * a * hpn[d];             /* through exp(Δ A) */
            sc += dyt[d] * hnn[d];
            sb += g * dtt[d] * ut[d];
            dut[d] += g * dtt[d] * bn;
            ddtt[d] += g * ut[d] * bn + ga * an[d];
            dan[d] += ga * dtt[d];
            dhn[d] = g * a;
        }
        dCt[n] = sc;
        dBt[n] = sb;
    }
}

/* Backward of sequences [b0, b1): recomputes the states and decays of one sequence, then runs the
   recurrence in reverse. dy (B, L, D); dhT (B, S, D) or NULL. Writes du, ddt (B, L, D), dB, dC (B, L, S),
   dh0 (B, S, D) (if not NULL) and adds into dAt (S, D) (one buffer per caller thread). */
void gmn_scan_bwd(int64_t b0, int64_t b1, int64_t L, int64_t S, int64_t D,
                  const float *u, const float *dt, const float *At, const float *Bm, const float *Cm,
                  const float *h0, const float *keep, const float *dy, const float *dhT,
                  float *du, float *ddt, float *dAt, float *dB, float *dC, float *dh0) {
    float *hs = (float *)malloc(sizeof(float) * (L + 1) * S * D);
    float *as = (float *)malloc(sizeof(float) * L * S * D);
    float *dh = (float *)malloc(sizeof(float) * S * D);
    for (int64_t b = b0; b < b1; ++b) {
        recompute(L, S, D, u + b * L * D, dt + b * L * D, At, Bm + b * L * S, h0 ? h0 + b * S * D : NULL,
                  keep ? keep + b * L : NULL, hs, as);
        if (dhT) memcpy(dh, dhT + b * S * D, sizeof(float) * S * D);
        else memset(dh, 0, sizeof(float) * S * D);
        for (int64_t t = L - 1; t >= 0; --t) {
            const int64_t bt = b * L + t;
            memset(du + bt * D, 0, sizeof(float) * D);
            memset(ddt + bt * D, 0, sizeof(float) * D);
            retreat(S, D, u + bt * D, dt + bt * D, At, Bm + bt * S, Cm + bt * S, hs + t * S * D,
                    hs + (t + 1) * S * D, as + t * S * D, dy + bt * D, dh, du + bt * D, ddt + bt * D, dAt,
                    dB + bt * S, dC + bt * S);
        }
        if (dh0) memcpy(dh0 + b * S * D, dh, sizeof(float) * S * D);
    }
    free(dh);
    free(as);
    free(hs);
}

/* Backward of gmn_inner_fwd for sequences [b0, b1) (arguments as there; ys its saved gate input).
   dy (B, L, D) = dL/dy; dhT (B, S, D) or NULL. Recomputes one sequence's Δ, states and decays, then
   per token in reverse: the gate's gradients, the recurrence's (as gmn_scan_bwd) and softplus'.
   Writes du, ddtr, dz (B, L, D), dB, dC (B, L, S), dh0 (B, S, D) (if not NULL) and adds into
   acc = [dAt (S, D), dDsk (D), ddtb (D)] (one buffer per caller thread). */
void gmn_inner_bwd(int64_t b0, int64_t b1, int64_t L, int64_t S, int64_t D,
                   const float *u, const float *dtr, const float *dtb, const float *valid, const float *At,
                   const float *Bm, const float *Cm, const float *Dsk, const float *z, int64_t ldz,
                   const float *h0, const float *keep, const float *ys, const float *dy, const float *dhT,
                   float *du, float *ddtr, float *dz, float *dB, float *dC, float *dh0, float *acc) {
    float *hs = (float *)malloc(sizeof(float) * (L + 1) * S * D);
    float *as = (float *)malloc(sizeof(float) * L * S * D);
    float *dts = (float *)malloc(sizeof(float) * L * D);
    float *dh = (float *)malloc(sizeof(float) * S * D);
    float *g = (float *)malloc(sizeof(float) * D);
    float *ddt = (float *)malloc(sizeof(float) * D);
    float *dAt = acc, *dDsk = acc + S * D, *ddtb = acc + S * D + D;
    for (int64_t b = b0; b < b1; ++b) {
        for (int64_t t = 0; t < L; ++t)
            softplus_dt(D, dtr + (b * L + t) * D, dtb, valid ? valid[b * L + t] : 1.0f, dts + t * D);
        recompute(L, S, D, u + b * L * D, dts, At, Bm + b * L * S, h0 ? h0 + b * S * D : NULL,
                  keep ? keep + b * L : NULL, hs, as);
        if (dhT) memcpy(dh, dhT + b * S * D, sizeof(float) * S * D);
        else memset(dh, 0, sizeof(float) * S * D);
        for (int64_t t = L - 1; t >= 0; --t) {
            const int64_t bt = b * L + t;
            const float *ut = u + bt * D, *zt = z + bt * ldz, *yst = ys + bt * D, *dyt = dy + bt * D;
            float *dut = du + bt * D, *dzt = dz + bt * D;
            #pragma omp simd
            for (int64_t d = 0; d < D; ++d) {  /* y = (ys + Dsk u) SiLU(z) */
                const float sz = 1.0f / (1.0f + exp_any(-zt[d]));
                g[d] = dyt[d] * zt[d] * sz;  /* dL/dys */
                dzt[d] = dyt[d] * (yst[d] + ut[d] * Dsk[d]) * sz * (1.0f + zt[d] * (1.0f - sz));
                dDsk[d] += g[d] * ut[d];
                dut[d] = g[d] * Dsk[d];
                ddt[d] = 0.0f;
            }
            retreat(S, D, ut, dts + t * D, At, Bm + bt * S, Cm + bt * S, hs + t * S * D, hs + (t + 1) * S * D,
                    as + t * S * D, g, dh, dut, ddt, dAt, dB + bt * S, dC + bt * S);
            const float v = valid ? valid[bt] : 1.0f;
            const float *rt = dtr + bt * D;
            float *dr = ddtr + bt * D;
            #pragma omp simd
            for (int64_t d = 0; d < D; ++d) {  /* dt = softplus(a) v: d softplus / da = sigmoid(a), 1 above 20 */
                const float a = rt[d] + dtb[d];
                const float sg = a > 20.0f ? 1.0f : 1.0f / (1.0f + exp_any(-a));
                dr[d] = ddt[d] * v * sg;
                ddtb[d] += dr[d];
            }
        }
        if (dh0) memcpy(dh0 + b * S * D, dh, sizeof(float) * S * D);
    }
    free(ddt);
    free(g);
    free(dh);
    free(dts);
    free(as);
    free(hs);
}

#ifdef _OPENMP
#include <omp.h>
/* The same kernels over [0, B) on the caller's OpenMP team of nt threads (torch's own libgomp: see
   the Python side), sequences split as the Python thread path splits them: thread i of n takes
   [B i / n, B (i + 1) / n), so results are bitwise those of that path. */
#define GMN_TEAM(nt, B, call) \
    _Pragma("omp parallel num_threads(nt)") \
    { const int64_t i_ = omp_get_thread_num(), n_ = omp_get_num_threads(); \
      const int64_t b0 = (B) * i_ / n_, b1 = (B) * (i_ + 1) / n_; (void)b0; (void)b1; call; }

void gmn_scan_fwd_omp(int64_t nt, int64_t B, int64_t L, int64_t S, int64_t D,
                      const float *u, const float *dt, const float *At, const float *Bm, const float *Cm,
                      const float *h0, const float *keep, float *y, float *hT) {
    GMN_TEAM(nt, B, gmn_scan_fwd(b0, b1, L, S, D, u, dt, At, Bm, Cm, h0, keep, y, hT))
}

/* dAt: nt accumulators of (S, D), thread i adds into the i-th. */
void gmn_scan_bwd_omp(int64_t nt, int64_t B, int64_t L, int64_t S, int64_t D,
                      const float *u, const float *dt, const float *At, const float *Bm, const float *Cm,
                      const float *h0, const float *keep, const float *dy, const float *dhT,
                      float *du, float *ddt, float *dAt, float *dB, float *dC, float *dh0) {
    GMN_TEAM(nt, B, gmn_scan_bwd(b0, b1, L, S, D, u, dt, At, Bm, Cm, h0, keep, dy, dhT, du, ddt,
                                 dAt + i_ * S * D, dB, dC, dh0))
}

void gmn_conv_silu_fwd_omp(int64_t nt, int64_t B, int64_t L, int64_t D, int64_t K, const float *x, int64_t ldx,
                           const float *prev, const float *keep, const float *wT, const float *bias, float *out) {
    GMN_TEAM(nt, B, gmn_conv_silu_fwd(b0, b1, L, D, K, x, ldx, prev, keep, wT, bias, out))
}

/* acc: nt accumulators of (K + 1) * D, thread i adds into the i-th. */
void gmn_conv_silu_bwd_omp(int64_t nt, int64_t B, int64_t L, int64_t D, int64_t K, const float *x, int64_t ldx,
                           const float *prev, const float *keep, const float *wT, const float *bias,
                           const float *dout, float *dx, float *dprev, float *acc) {
    GMN_TEAM(nt, B, gmn_conv_silu_bwd(b0, b1, L, D, K, x, ldx, prev, keep, wT, bias, dout, dx, dprev,
                                      acc + i_ * (K + 1) * D))
}

void gmn_inner_fwd_omp(int64_t nt, int64_t B, int64_t L, int64_t S, int64_t D,
                       const float *u, const float *dtr, const float *dtb, const float *valid, const float *At,
                       const float *Bm, const float *Cm, const float *Dsk, const float *z, int64_t ldz,
                       const float *h0, const float *keep, float *y, float *hT, float *ys) {
    GMN_TEAM(nt, B, gmn_inner_fwd(b0, b1, L, S, D, u, dtr, dtb, valid, At, Bm, Cm, Dsk, z, ldz, h0, keep, y, hT, ys))
}

/* acc: nt accumulators of S * D + 2 * D, thread i adds into the i-th. */
void gmn_inner_bwd_omp(int64_t nt, int64_t B, int64_t L, int64_t S, int64_t D,
                       const float *u, const float *dtr, const float *dtb, const float *valid, const float *At,
                       const float *Bm, const float *Cm, const float *Dsk, const float *z, int64_t ldz,
                       const float *h0, const float *keep, const float *ys, const float *dy, const float *dhT,
                       float *du, float *ddtr, float *dz, float *dB, float *dC, float *dh0, float *acc) {
    GMN_TEAM(nt, B, gmn_inner_bwd(b0, b1, L, S, D, u, dtr, dtb, valid, At, Bm, Cm, Dsk, z, ldz, h0, keep, ys, dy,
                                  dhT, du, ddtr, dz, dB, dC, dh0, acc + i_ * (S * D + 2 * D)))
}
#endif
"""

# -fno-trapping-math: without it gcc keeps exp_neg's clamp as a branch and no loop vectorises (gcc 12,
# -fopt-info-vec: "control flow in loop"); with it the forward is bit-identical and 6.5x faster
# (docs/training.md, *Throughput*). It changes no rounding or denormal mode, unlike -ffast-math.
_FLAGS = ["-O3", "-march=native", "-mprefer-vector-width=512", "-fopenmp-simd", "-fno-math-errno",
          "-fno-trapping-math", "-shared", "-fPIC"]
_KERNELS = ("gmn_scan_fwd", "gmn_scan_bwd", "gmn_conv_silu_fwd", "gmn_conv_silu_bwd", "gmn_inner_fwd", "gmn_inner_bwd")
_lib: Optional[ctypes.CDLL] = None
_omp = False  # the library runs its kernels on torch's OpenMP team (``_build``)
_lib_error: Optional[str] = None
_lock = threading.Lock()
_pool: Optional[ThreadPoolExecutor] = None


def _openmp_runtimes() -> set[str]:
    """Paths of the OpenMP runtimes mapped into this process (Linux; empty elsewhere)."""
    try:
        maps = Path("/proc/self/maps").read_text().splitlines()
    except OSError:
        return set()
    names = ("libgomp", "libiomp", "libomp")
    return {line.split()[-1] for line in maps if any(Path(line.split()[-1]).name.startswith(n) for n in names)}


def _build(flags: Optional[list[str]] = None) -> ctypes.CDLL:
    """Compile (once per source, flags and CPU) and load the shared library.

    With ``flags`` None: ``_FLAGS``, plus ``-fopenmp`` when torch itself runs on a libgomp — the
    library's NEEDED libgomp.so.1 then resolves to torch's already loaded copy, so the kernels run
    on torch's own OpenMP threads. *Why*: called from Python threads right after a torch op, the
    kernels competed for the 2 cores with torch's OpenMP workers, which spin-wait after each
    parallel region; one team instead of two made a window-rescan Mamba layer 14.7 → 12.5 ms
    (docs/training.md, *Throughput*). If loading would map a second OpenMP runtime, or the build
    with ``-fopenmp`` fails, the library is used through Python threads (``_omp`` False)."""
    global _omp
    if flags is not None:
        return _compile_and_load(flags)
    before = _openmp_runtimes()
    wants_omp = any(Path(r).name.startswith("libgomp") for r in before)
    try:
        lib = _compile_and_load(_FLAGS + (["-fopenmp"] if wants_omp else []))
    except (OSError, subprocess.CalledProcessError):
        if not wants_omp:
            raise
        wants_omp, lib = False, _compile_and_load(_FLAGS)
    _omp = wants_omp and hasattr(lib, "gmn_scan_fwd_omp") and _openmp_runtimes() == before
    return lib


def _compile_and_load(flags: list[str]) -> ctypes.CDLL:
    path = native.build("gmn_scan", _SOURCE, flags)
    lib = ctypes.CDLL(str(path))
    i64, ptr = ctypes.c_int64, ctypes.c_void_p
    lib.gmn_scan_fwd.argtypes = [i64] * 5 + [ptr] * 9
    lib.gmn_scan_bwd.argtypes = [i64] * 5 + [ptr] * 15
    lib.gmn_conv_silu_fwd.argtypes = [i64] * 5 + [ptr, i64, ptr, ptr, ptr, ptr, ptr]
    lib.gmn_conv_silu_bwd.argtypes = [i64] * 5 + [ptr, i64] + [ptr] * 8
    lib.gmn_inner_fwd.argtypes = [i64] * 5 + [ptr] * 9 + [i64] + [ptr] * 5
    lib.gmn_inner_bwd.argtypes = [i64] * 5 + [ptr] * 9 + [i64] + [ptr] * 12
    for name in _KERNELS:
        getattr(lib, name).restype = None
        if hasattr(lib, name + "_omp"):  # the same arguments after (threads, batch) instead of (b0, b1)
            fn = getattr(lib, name + "_omp")
            fn.argtypes, fn.restype = getattr(lib, name).argtypes, None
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


def _run(name: str, batch: int, args, thread_arg=None) -> None:
    """Run kernel ``name`` over [0, batch) split across torch's thread count: on torch's OpenMP team
    when the library has it (``_omp``), else on Python threads. ``thread_arg(i)`` (optional): thread
    i's value for the ``_BWD_DA`` placeholder in args (the backward's dA accumulator; the OpenMP
    kernel gets thread 0's and offsets it itself)."""
    global _pool
    n = max(1, min(torch.get_num_threads(), batch))
    if _omp:
        extra = () if thread_arg is None else (thread_arg(0),)
        getattr(_lib, name + "_omp")(n, batch, *_with_extra(args, extra))
        return
    fn = getattr(_lib, name)
    args_of = (lambda i: args) if thread_arg is None else (lambda i: _with_extra(args, (thread_arg(i),)))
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


_BWD_DA = object()  # placeholder for the per-thread dA pointer in gmn_scan_bwd's arguments


def _with_extra(args: tuple, extra: tuple) -> tuple:
    """args with the placeholder ``_BWD_DA`` replaced by extra's one value (args unchanged if none)."""
    if not extra:
        return args
    return tuple(extra[0] if a is _BWD_DA else a for a in args)


class _SelectiveScan(torch.autograd.Function):
    @staticmethod
    def forward(ctx, u, dt, At, Bm, Cm, h0, keep):
        batch, length, d = u.shape
        s = At.shape[0]
        y = u.new_empty(batch, length, d)
        hT = u.new_empty(batch, s, d)
        args = (length, s, d, _ptr(u), _ptr(dt), _ptr(At), _ptr(Bm), _ptr(Cm), _ptr(h0), _ptr(keep), _ptr(y), _ptr(hT))
        _run("gmn_scan_fwd", batch, args)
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
                _ptr(dhT), _ptr(du), _ptr(ddt), _BWD_DA, _ptr(dB), _ptr(dC), _ptr(dh0))
        _run("gmn_scan_bwd", batch, args, lambda i: dA[i].data_ptr())
        return du, ddt, dA.sum(0), dB, dC, dh0, None


def selective_scan(u: Tensor, dt: Tensor, At: Tensor, Bm: Tensor, Cm: Tensor, h0: Optional[Tensor] = None,
                   keep: Optional[Tensor] = None) -> tuple[Tensor, Tensor]:
    """u, dt (B, L, d_inner); At (d_state, d_inner) = Aᵀ (negative); Bm, Cm (B, L, d_state);
    h0 (B, d_state, d_inner) or None (zero); keep (B, L) or None. Returns y (B, L, d_inner) = Σ_n C h
    (no D skip, no gate) and the final state (B, d_state, d_inner). float32 CPU tensors; differentiable
    in u, dt, At, Bm, Cm, h0. Call only when ``available()``."""
    _float32_cpu([u, dt, At, Bm, Cm] + [x for x in (h0, keep) if x is not None], "selective_scan")
    c = [x.contiguous() for x in (u, dt, At, Bm, Cm)]
    h0 = None if h0 is None else h0.contiguous()
    keep = None if keep is None else keep.detach().contiguous()
    return _SelectiveScan.apply(*c, h0, keep)


def _float32_cpu(tensors, what: str) -> None:
    if any(x.dtype != torch.float32 or x.device.type != "cpu" for x in tensors):
        raise ValueError(f"{what}: expected float32 CPU tensors")


def _inference_ok(tensors) -> None:
    _float32_cpu(tensors, "fused Mamba inference")
    if torch.is_grad_enabled() and any(x.requires_grad for x in tensors):
        raise ValueError("fused Mamba inference: no backward; call it under torch.no_grad() or on tensors without grad")


def conv_silu(xz: Tensor, d_inner: int, prev: Optional[Tensor], wT: Tensor, bias: Optional[Tensor]) -> Tensor:
    """SiLU(depthwise causal conv) of the first ``d_inner`` channels of xz (B, L, C ≥ d_inner) —
    Mamba's conv inputs, the in-projection's u half — continuing from prev (B, d_conv - 1, d_inner)
    (None: a sequence start, zero padding); wT (d_conv, d_inner); bias (d_inner) or None.
    Returns (B, L, d_inner). Inference only (no backward). Call only when ``available()``."""
    batch, length, width = xz.shape
    k = wT.shape[0]
    _inference_ok([xz, wT] + [t for t in (prev, bias) if t is not None])
    xz, wT = xz.contiguous(), wT.contiguous()
    prev = None if prev is None else prev.contiguous()
    bias = None if bias is None else bias.contiguous()
    out = xz.new_empty(batch, length, d_inner)
    args = (length, d_inner, k, _ptr(xz), width, _ptr(prev), None, _ptr(wT), _ptr(bias), _ptr(out))
    _run("gmn_conv_silu_fwd", batch, args)
    return out


def mamba_inner(u: Tensor, dtr: Tensor, dt_bias: Tensor, valid: Optional[Tensor], At: Tensor, Bm: Tensor,
                Cm: Tensor, D: Tensor, xz: Tensor, h0: Optional[Tensor]) -> tuple[Tensor, Tensor]:
    """Mamba's inner forward after the conv, fused: Δ = softplus(dtr + dt_bias)·valid, the recurrence
    of ``selective_scan`` from h0, then (y + D u)·SiLU(z) with z the second half of xz (B, L, 2·d_inner).
    u, dtr (B, L, d_inner); valid (B, L) or None; At (d_state, d_inner); Bm, Cm (B, L, d_state);
    h0 (B, d_state, d_inner) or None. Returns (y (B, L, d_inner), final state (B, d_state, d_inner)).
    Inference only (no backward). Call only when ``available()``."""
    batch, length, d = u.shape
    s = At.shape[0]
    if xz.shape[-1] != 2 * d:
        raise ValueError(f"mamba_inner: xz has {xz.shape[-1]} channels, expected 2 * d_inner = {2 * d}")
    _inference_ok([u, dtr, dt_bias, At, Bm, Cm, D, xz] + [t for t in (valid, h0) if t is not None])
    u, dtr, dt_bias, At, Bm, Cm, D, xz = (t.contiguous() for t in (u, dtr, dt_bias, At, Bm, Cm, D, xz))
    valid = None if valid is None else valid.to(torch.float32).contiguous()
    h0 = None if h0 is None else h0.contiguous()
    y = u.new_empty(batch, length, d)
    hT = u.new_empty(batch, s, d)
    z = xz.data_ptr() + d * xz.element_size()  # the z half of each token's row
    args = (length, s, d, _ptr(u), _ptr(dtr), _ptr(dt_bias), _ptr(valid), _ptr(At), _ptr(Bm), _ptr(Cm), _ptr(D),
            z, 2 * d, _ptr(h0), None, _ptr(y), _ptr(hT), None)
    _run("gmn_inner_fwd", batch, args)
    return y, hT


# -- training: the same two passes with their backward ----------------------------------------------

def _rows(x: Tensor) -> tuple[Tensor, int]:
    """x (B, L, D) whose channels are contiguous (a view of the first or second half of the
    in-projection's (B, L, 2·D) output is fine) -> (x or a contiguous copy, row stride)."""
    if x.stride(2) != 1 or x.stride(0) != x.shape[1] * x.stride(1):
        x = x.contiguous()
    return x, x.stride(1)


def _accumulators(batch: int, width: int, like: Tensor) -> Tensor:
    """Zeroed per-thread accumulators (threads, width) for a backward over ``batch`` sequences."""
    return like.new_zeros(max(1, min(torch.get_num_threads(), batch)), width)


class _ConvSilu(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x, prev, keep, wT, bias):
        batch, length, d = x.shape
        k = wT.shape[0]
        x, ldx = _rows(x)
        out = x.new_empty(batch, length, d)
        _run("gmn_conv_silu_fwd", batch, (length, d, k, _ptr(x), ldx, _ptr(prev), _ptr(keep), _ptr(wT), _ptr(bias),
                                          _ptr(out)))
        ctx.save_for_backward(x, prev, keep, wT, bias)
        return out

    @staticmethod
    def backward(ctx, dout):
        x, prev, keep, wT, bias = ctx.saved_tensors
        batch, length, d = x.shape
        k = wT.shape[0]
        _, ldx = _rows(x)
        dout = dout.contiguous()
        dx = x.new_empty(batch, length, d)
        dprev = torch.empty_like(prev) if prev is not None and ctx.needs_input_grad[1] else None
        acc = _accumulators(batch, (k + 1) * d, x)
        args = (length, d, k, _ptr(x), ldx, _ptr(prev), _ptr(keep), _ptr(wT), _ptr(bias), _ptr(dout), _ptr(dx),
                _ptr(dprev), _BWD_DA)
        _run("gmn_conv_silu_bwd", batch, args, lambda i: acc[i].data_ptr())
        acc = acc.sum(0)
        dbias = acc[k * d:] if bias is not None else None
        return dx, dprev, None, acc[:k * d].view(k, d), dbias


class _Inner(torch.autograd.Function):
    @staticmethod
    def forward(ctx, u, dtr, dtb, valid, At, Bm, Cm, Dsk, z, h0, keep):
        batch, length, d = u.shape
        s = At.shape[0]
        z, ldz = _rows(z)
        y, ys = u.new_empty(batch, length, d), u.new_empty(batch, length, d)
        hT = u.new_empty(batch, s, d)
        _run("gmn_inner_fwd", batch, (length, s, d, _ptr(u), _ptr(dtr), _ptr(dtb), _ptr(valid), _ptr(At), _ptr(Bm),
                                      _ptr(Cm), _ptr(Dsk), _ptr(z), ldz, _ptr(h0), _ptr(keep), _ptr(y), _ptr(hT),
                                      _ptr(ys)))
        ctx.save_for_backward(u, dtr, dtb, valid, At, Bm, Cm, Dsk, z, h0, keep, ys)
        return y, hT

    @staticmethod
    def backward(ctx, dy, dhT):
        u, dtr, dtb, valid, At, Bm, Cm, Dsk, z, h0, keep, ys = ctx.saved_tensors
        batch, length, d = u.shape
        s = At.shape[0]
        _, ldz = _rows(z)
        dy = torch.zeros_like(u) if dy is None else dy.contiguous()
        dhT = None if dhT is None else dhT.contiguous()
        du, ddtr, dz = torch.empty_like(u), torch.empty_like(u), torch.empty_like(u)
        dB, dC = torch.empty_like(Bm), torch.empty_like(Cm)
        dh0 = torch.empty_like(h0) if h0 is not None else None
        acc = _accumulators(batch, s * d + 2 * d, u)
        args = (length, s, d, _ptr(u), _ptr(dtr), _ptr(dtb), _ptr(valid), _ptr(At), _ptr(Bm), _ptr(Cm), _ptr(Dsk),
                _ptr(z), ldz, _ptr(h0), _ptr(keep), _ptr(ys), _ptr(dy), _ptr(dhT), _ptr(du), _ptr(ddtr), _ptr(dz),
                _ptr(dB), _ptr(dC), _ptr(dh0), _BWD_DA)
        _run("gmn_inner_bwd", batch, args, lambda i: acc[i].data_ptr())
        acc = acc.sum(0)
        dAt, dD, ddtb = acc[:s * d].view(s, d), acc[s * d:s * d + d], acc[s * d + d:]
        return du, ddtr, ddtb, None, dAt, dB, dC, dD, dz, dh0, None


def conv_silu_train(x: Tensor, prev: Optional[Tensor], keep: Optional[Tensor], wT: Tensor,
                    bias: Optional[Tensor]) -> Tensor:
    """``conv_silu`` with a backward and resets: SiLU(depthwise causal conv) of x (B, L, d_inner)
    (e.g. the u half of the in-projection, a strided view) from prev (B, d_conv - 1, d_inner) or None
    (zero padding), where keep (B, L) = 0 drops every input before token t (None: no resets).
    Differentiable in x, prev, wT (d_conv, d_inner) and bias (d_inner). Call only when ``available()``."""
    _float32_cpu([x, wT] + [t for t in (prev, keep, bias) if t is not None], "fused Mamba training passes")
    prev = None if prev is None else prev.contiguous()
    keep = None if keep is None else keep.detach().to(torch.float32).contiguous()
    bias = None if bias is None else bias.contiguous()
    return _ConvSilu.apply(x, prev, keep, wT.contiguous(), bias)


def mamba_inner_train(u: Tensor, dtr: Tensor, dt_bias: Tensor, valid: Optional[Tensor], At: Tensor, Bm: Tensor,
                      Cm: Tensor, D: Tensor, z: Tensor, h0: Optional[Tensor],
                      keep: Optional[Tensor]) -> tuple[Tensor, Tensor]:
    """``mamba_inner`` with a backward and resets: Δ = softplus(dtr + dt_bias)·valid, the recurrence
    from h0 with the state × keep (B, L) before token t, then (y + D u)·SiLU(z), z (B, L, d_inner)
    (e.g. the second half of the in-projection, a strided view). Returns (y (B, L, d_inner), final
    state (B, d_state, d_inner)); differentiable in every tensor but valid and keep. The backward
    recomputes Δ and the states of one sequence at a time, as ``selective_scan``'s. Call only when
    ``available()``."""
    _float32_cpu([u, dtr, dt_bias, At, Bm, Cm, D, z] + [t for t in (valid, h0, keep) if t is not None],
                 "fused Mamba training passes")
    u, dtr, dt_bias, At, Bm, Cm, D = (t.contiguous() for t in (u, dtr, dt_bias, At, Bm, Cm, D))
    valid = None if valid is None else valid.detach().to(torch.float32).contiguous()
    keep = None if keep is None else keep.detach().to(torch.float32).contiguous()
    h0 = None if h0 is None else h0.contiguous()
    return _Inner.apply(u, dtr, dt_bias, valid, At, Bm, Cm, D, z, h0, keep)
