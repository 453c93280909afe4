"""The fused CPU selective scan == the PyTorch reference recurrence (values and gradients), the
Mamba scan with episode resets (keep) == the loop of reset + step, and the fallback without a
compiler."""

import re
import subprocess
import sys

import pytest
import torch

from gmn.models import selective_scan as fused
from gmn.models.mamba import Mamba, MambaState

pytestmark = pytest.mark.skipif(not fused.available(), reason="no C compiler for the fused scan")


def reference(u, dt, At, Bm, Cm, h0=None, keep=None):
    """h_t = keep_t · exp(Δ_t A) h_{t-1} + Δ_t u_t B_t ; y_t = Σ_n C_t[n] h_t[n] — literally."""
    h = torch.zeros(u.shape[0], *At.shape) if h0 is None else h0
    ys = []
    for t in range(u.shape[1]):
        if keep is not None:
            h = h * keep[:, t].view(-1, 1, 1)
        h = torch.exp(dt[:, t].unsqueeze(1) * At) * h + (dt[:, t] * u[:, t]).unsqueeze(1) * Bm[:, t].unsqueeze(-1)
        ys.append(torch.einsum("bnd,bn->bd", h, Cm[:, t]))
    return torch.stack(ys, 1), h


@pytest.mark.parametrize("batch,length,d_state,d_inner,with_h0,with_keep", [
    (1, 1, 1, 1, False, False), (3, 7, 4, 10, False, False), (5, 9, 16, 33, True, True), (4, 22, 16, 128, True, False),
])
@pytest.mark.parametrize("threads", [1, 2])
def test_fused_equals_reference_values_and_gradients(batch, length, d_state, d_inner, with_h0, with_keep, threads):
    torch.manual_seed(batch * 100 + length)
    old = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        u = torch.randn(batch, length, d_inner, requires_grad=True)
        dt = (torch.rand(batch, length, d_inner) * 0.5).requires_grad_()
        At = (-torch.rand(d_state, d_inner) * 5 - 0.01).requires_grad_()
        Bm = torch.randn(batch, length, d_state, requires_grad=True)
        Cm = torch.randn(batch, length, d_state, requires_grad=True)
        h0 = torch.randn(batch, d_state, d_inner, requires_grad=True) if with_h0 else None
        keep = (torch.rand(batch, length) > 0.3).float() if with_keep else None
        inputs = [u, dt, At, Bm, Cm] + ([h0] if with_h0 else [])
        y_ref, h_ref = reference(u, dt, At, Bm, Cm, h0, keep)
        y, h = fused.selective_scan(u, dt, At, Bm, Cm, h0, keep)
        torch.testing.assert_close(y, y_ref, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(h, h_ref, atol=1e-5, rtol=1e-5)
        gy, gh = torch.randn_like(y), torch.randn_like(h)
        g_ref = torch.autograd.grad((y_ref * gy).sum() + (h_ref * gh).sum(), inputs)
        g = torch.autograd.grad((y * gy).sum() + (h * gh).sum(), inputs)
        for name, a, b in zip(["u", "dt", "A", "B", "C", "h0"], g, g_ref):
            torch.testing.assert_close(a, b, atol=1e-4, rtol=1e-4, msg=lambda m: f"d{name}: {m}")
    finally:
        torch.set_num_threads(old)


def test_fused_rejects_other_dtypes():
    x = torch.zeros(1, 2, 3, dtype=torch.float64)
    with pytest.raises(ValueError, match="float32 CPU"):
        fused.selective_scan(x, x, torch.zeros(2, 3), torch.zeros(1, 2, 2), torch.zeros(1, 2, 2))


@pytest.mark.parametrize("method", ["fused", "sequential", "fast"])
def test_scan_with_resets_equals_reset_then_step_loop(method):
    """keep_t = 0 resets conv inputs and SSM state before token t: one scan == the rollout loop."""
    torch.manual_seed(3)
    m = Mamba(16, expand=2, d_conv=4)
    batch, length = 4, 12
    x = torch.randn(batch, length, 16)
    keep = torch.ones(batch, length)
    keep[0, 3] = keep[1, 1] = keep[1, 2] = keep[2, 11] = keep[3, 0] = 0  # resets anywhere, back to back too
    state0 = m.init_state(batch)
    state0 = type(state0)(torch.randn_like(state0.conv), torch.randn_like(state0.ssm))
    y, final = m.scan(x, state0, keep=keep, method=method)
    state, ys = state0, []
    for t in range(length):
        k = keep[:, t]
        state = type(state)(state.conv * k.view(-1, 1, 1), state.ssm * k.view(-1, 1, 1))
        y_t, state = m.step(x[:, t], state)
        ys.append(y_t)
    torch.testing.assert_close(y, torch.stack(ys, 1), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(final.conv, state.conv, atol=1e-6, rtol=0)
    torch.testing.assert_close(final.ssm, state.ssm, atol=1e-5, rtol=1e-5)


def test_mamba_fused_and_reference_gradients_agree():
    torch.manual_seed(4)
    m = Mamba(24, expand=2)
    x = torch.randn(3, 10, 24, requires_grad=True)
    grads = []
    for method in ("sequential", "fused"):
        y, state = m.scan(x, None, method=method)
        params = [x, m.A_log, m.in_proj.weight, m.dt_proj.bias]
        grads.append(torch.autograd.grad(y.square().sum() + state.ssm.sum(), params))
    for a, b in zip(*grads):
        torch.testing.assert_close(b, a, atol=1e-4, rtol=1e-4)


def test_without_a_compiler_mamba_falls_back_with_a_warning(tmp_path):
    code = (
        "import warnings, torch\n"
        "from gmn.models import selective_scan as f\n"
        "from gmn.models.mamba import Mamba\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    ok = f.available()\n"
        "assert not ok and any('could not be built' in str(x.message) for x in w), w\n"
        "y = Mamba(8)(torch.randn(2, 5, 8))\n"  # the PyTorch loop still runs
        "assert y.shape == (2, 5, 8)\n"
    )
    env = {"GMN_KERNEL_CACHE": str(tmp_path), "CC": str(tmp_path / "no-such-compiler"), "PATH": "/usr/bin:/bin"}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=120)


def test_disabled_by_environment(monkeypatch):
    monkeypatch.setenv("GMN_FUSED_SCAN", "0")
    assert not fused.available()
    m = Mamba(8)
    x = torch.randn(2, 5, 8, requires_grad=True)
    y, _ = m.scan(x)  # auto: the PyTorch path, with autograd
    y.sum().backward()
    assert x.grad is not None
    with pytest.raises(ValueError, match="method='fused'.*not available"):
        m.scan(x, method="fused")


def test_the_kernel_loops_vectorise_with_gcc(tmp_path):
    """Each ``#pragma omp simd`` loop (the forward token, the backward's recompute and its token) is vectorised: with
    gcc's default -ftrapping-math they silently stayed scalar, 6.5x slower (docs/training.md)."""
    import os
    import shutil

    cc = os.environ.get("CC", "cc")
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout if shutil.which(cc) else ""
    if "gcc" not in version.lower() and "free software foundation" not in version.lower():
        pytest.skip(f"{cc} is not gcc (-fopt-info-vec is gcc's report)")
    src = tmp_path / "scan.c"
    src.write_text(fused._SOURCE)
    flags = [f for f in fused._FLAGS if f != "-shared"]
    report = subprocess.run([cc, *flags, "-c", str(src), "-o", str(tmp_path / "scan.o"), "-fopt-info-vec-optimized"],
                            capture_output=True, text=True, check=True).stderr
    lines = fused._SOURCE.splitlines()
    simd_loops = [i + 2 for i, line in enumerate(lines) if "#pragma omp simd" in line]  # 1-based line after it
    # scan fwd, the recompute, the reverse token, the conv's sum, conv + SiLU fwd (2) and bwd (3), softplus Δ,
    # inner fwd, inner bwd (2)
    assert len(simd_loops) == 13
    vectorised = {int(m) for m in re.findall(r"scan\.c:(\d+):\d+: optimized: loop vectorized", report)}
    for n in simd_loops:  # gcc names the loop's line or its body's first line
        assert vectorised & {n, n + 1}, (n, report)


def _mamba_across_softplus(d: int) -> Mamba:
    """A Mamba(d, d_state 8) with random D and conv bias whose Δ biases put 8 channels above softplus'
    threshold (20) and 8 deep in its tail (-30)."""
    m = Mamba(d, d_state=8)
    with torch.no_grad():
        m.D.normal_()
        m.conv1d.bias.normal_()
        m.dt_proj.bias[:8] = 25.0
        m.dt_proj.bias[8:16] = -30.0
    return m


@pytest.mark.parametrize("length", [1, 2, 35])
@pytest.mark.parametrize("with_state,with_valid", [(False, False), (False, True), (True, False), (True, True)])
@pytest.mark.parametrize("threads", [1, 2])
def test_fused_inference_scan_equals_the_pytorch_path(length, with_state, with_valid, threads):
    """Mamba.scan under no_grad (conv + SiLU and softplus + scan + D + gate fused) == the PyTorch
    path, to float rounding; Δ biases reach both sides of softplus' threshold (20) and its tail."""
    torch.manual_seed(length * 10 + 2 * with_state + with_valid)
    old = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        m = _mamba_across_softplus(32)
        x = torch.randn(3, length, 32) * 3
        valid = (torch.rand(3, length) > 0.3).float() if with_valid else None
        state = MambaState(torch.randn(3, 3, 64), torch.randn(3, 8, 64)) if with_state else None
        calls = []
        real = fused.mamba_inner
        fused.mamba_inner = lambda *a: calls.append(1) or real(*a)
        try:
            with torch.no_grad():
                y, st = m.scan(x, state, valid)
        finally:
            fused.mamba_inner = real
        assert calls, "the fused inference path was not taken under no_grad"
        y_ref, st_ref = m.scan(x, state, valid, method="sequential")  # the PyTorch reference loop
        torch.testing.assert_close(y, y_ref, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(st.ssm, st_ref.ssm, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(st.conv, st_ref.conv, atol=0, rtol=0)
    finally:
        torch.set_num_threads(old)


def test_fused_inference_step_equals_the_pytorch_step_on_tracks():
    torch.manual_seed(3)
    m = Mamba(16, d_state=4)
    with torch.no_grad():
        m.D.normal_()
    x = torch.randn(2, 5, 16)  # (B, N) tracks
    state = MambaState(torch.randn(2, 5, 3, 32), torch.randn(2, 5, 4, 32))
    with torch.no_grad():
        y, st = m.step(x, state)
    y_ref, st_ref = m.step(x.requires_grad_(), state)
    assert st.conv.shape == state.conv.shape and st.ssm.shape == state.ssm.shape
    torch.testing.assert_close(y, y_ref, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(st.ssm, st_ref.ssm, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(st.conv, st_ref.conv, atol=0, rtol=0)


def test_fused_inference_refuses_what_needs_a_gradient():
    u = torch.randn(1, 2, 4, requires_grad=True)
    with pytest.raises(ValueError, match="no backward"):
        fused.conv_silu(torch.cat([u, u], -1), 4, None, torch.randn(4, 4), None)
    with pytest.raises(ValueError, match="2 \\* d_inner"):
        with torch.no_grad():
            fused.mamba_inner(u, u, torch.zeros(4), None, -torch.ones(2, 4), torch.ones(1, 2, 2), torch.ones(1, 2, 2),
                              torch.ones(4), torch.ones(1, 2, 6), None)


def test_the_openmp_team_and_python_threads_agree_bitwise():
    """With torch on libgomp the kernels run on torch's OpenMP team, without a second runtime;
    they split the batch as the Python-thread path does, so values and gradients are bitwise equal."""
    runtimes = fused._openmp_runtimes()
    if not any("libgomp" in r for r in runtimes):
        pytest.skip("torch does not run on libgomp here")
    assert fused._omp and len(runtimes) == 1, runtimes
    torch.manual_seed(0)
    old = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        u = torch.randn(5, 9, 33, requires_grad=True)
        dt = (torch.rand(5, 9, 33) * 0.5).requires_grad_()
        At = (-torch.rand(4, 33) * 5).requires_grad_()
        Bm, Cm = torch.randn(5, 9, 4, requires_grad=True), torch.randn(5, 9, 4, requires_grad=True)
        results = []
        for omp in (True, False):
            fused._omp = omp
            y, h = fused.selective_scan(u, dt, At, Bm, Cm)
            grads = torch.autograd.grad((y * y).sum() + h.sum(), [u, dt, At, Bm, Cm])
            with torch.no_grad():
                xz = torch.randn(5, 9, 66, generator=torch.Generator().manual_seed(1))
                c = fused.conv_silu(xz, 33, None, torch.randn(4, 33, generator=torch.Generator().manual_seed(2)), None)
                yi, hi = fused.mamba_inner(u, dt, torch.zeros(33), None, At, Bm, Cm, torch.ones(33), xz, None)
            xt = xz[..., :33].clone().requires_grad_()
            zt = xz[..., 33:].clone().requires_grad_()
            wT = torch.randn(4, 33, generator=torch.Generator().manual_seed(4)).requires_grad_()
            keep = (torch.rand(5, 9, generator=torch.Generator().manual_seed(3)) > 0.3).float()
            ut = fused.conv_silu_train(xt, None, keep, wT, None)
            yt, ht = fused.mamba_inner_train(ut, dt, torch.zeros(33, requires_grad=True), None, At, Bm, Cm,
                                             torch.ones(33, requires_grad=True), zt, None, keep)
            train_grads = torch.autograd.grad((yt * yt).sum() + ht.sum(), [xt, zt, wT, dt, At, Bm, Cm])
            results.append([y, h, *grads, c, yi, hi, yt, ht, *train_grads])
        for i, (a, b) in enumerate(zip(*results)):
            assert torch.equal(a, b), i
    finally:
        fused._omp = True
        torch.set_num_threads(old)


def _mamba_grads(m, x, state, valid, keep, method):
    """Values and every gradient (parameters, input, initial state) of a weighted sum of Mamba.scan's
    outputs and final state."""
    x = x.clone().requires_grad_()
    st = None if state is None else MambaState(*(t.clone().requires_grad_() for t in state))
    m.zero_grad()
    y, fin = m.scan(x, st, valid, keep=keep, method=method)
    g = torch.Generator().manual_seed(1)
    loss = sum((t * torch.randn(t.shape, generator=g)).sum() for t in (y, fin.conv, fin.ssm))
    loss.backward()
    out = {"y": y.detach(), "conv": fin.conv.detach(), "ssm": fin.ssm.detach(), "dx": x.grad}
    out.update({n: p.grad.clone() for n, p in m.named_parameters()})
    if st is not None:
        out.update(dconv0=st.conv.grad, dssm0=st.ssm.grad)
    return out


@pytest.mark.parametrize("batch,length", [(3, 1), (4, 2), (5, 7), (2, 35)])
@pytest.mark.parametrize("with_state,with_valid,with_keep", [(False, False, False), (True, False, True),
                                                             (False, True, False), (True, True, True),
                                                             (False, False, True)])
@pytest.mark.parametrize("threads", [1, 2])
def test_fused_training_scan_equals_the_pytorch_path(batch, length, with_state, with_valid, with_keep, threads):
    """Mamba.scan with autograd on the CPU (conv + SiLU and softplus + scan + D + gate as fused passes
    with their own backward) == the PyTorch reference loop: outputs, final state and every gradient
    to float rounding, with resets, skipped tokens and a carried state; Δ biases reach both sides of
    softplus' threshold (20)."""
    torch.manual_seed(batch * 100 + length * 10 + 4 * with_state + 2 * with_valid + with_keep)
    old = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        m = _mamba_across_softplus(16)
        x = torch.randn(batch, length, 16) * 2
        state = (torch.randn(batch, m.d_conv - 1, m.d_inner), torch.randn(batch, m.d_state, m.d_inner)) if with_state else None
        valid = (torch.rand(batch, length) > 0.3).float() if with_valid else None
        keep = (torch.rand(batch, length) > 0.4).float() if with_keep else None
        fast = _mamba_grads(m, x, state, valid, keep, "auto")
        ref = _mamba_grads(m, x, state, valid, keep, "sequential")
        assert fast.keys() == ref.keys()
        for name in ref:
            scale = ref[name].abs().max().clamp_min(1e-6)
            assert (fast[name] - ref[name]).abs().max() <= 2e-6 * scale, name
        assert torch.equal(fast["conv"], ref["conv"])  # the carried conv inputs are copies, bit for bit
    finally:
        torch.set_num_threads(old)


def test_the_training_passes_refuse_other_dtypes():
    x = torch.randn(2, 3, 4, dtype=torch.float64)
    with pytest.raises(ValueError, match="float32 CPU"):
        fused.conv_silu_train(x, None, None, torch.randn(4, 4, dtype=torch.float64), None)
