"""Mamba: step loop == forward, scan continues from a state, valid-masking == sequence start;
the same numbers as mamba-ssm's reference selective scan on the same weights (when installed)."""

import math

import pytest
import torch
import torch.nn.functional as F

from gmn.models.mamba import Mamba


@pytest.mark.parametrize("d_model,expand", [(8, 1), (16, 2), (40, 1), (24, 2)])
def test_step_loop_equals_forward(d_model, expand):
    torch.manual_seed(d_model + expand)
    m = Mamba(d_model, expand=expand)
    for length in (1, 2, 7, 23, 40):
        x = torch.randn(3, length, d_model)
        y = m(x)
        state = m.init_state(3)
        ys = []
        for t in range(length):
            y_t, state = m.step(x[:, t], state)
            ys.append(y_t)
        torch.testing.assert_close(torch.stack(ys, 1), y, atol=1e-5, rtol=0)


def test_scan_then_step_continues_and_final_state_matches():
    torch.manual_seed(0)
    m = Mamba(16, d_conv=4)
    x = torch.randn(2, 30, 16)
    y_full = m(x)
    y_a, state = m.scan(x[:, :13])
    ys = [y_a]
    for t in range(13, 20):
        y_t, state = m.step(x[:, t], state)
        ys.append(y_t.unsqueeze(1))
    y_b, state = m.scan(x[:, 20:], state)
    ys.append(y_b)
    torch.testing.assert_close(torch.cat(ys, 1), y_full, atol=1e-5, rtol=0)
    # final state of one scan == state after the step loop
    _, s_scan = m.scan(x)
    s_step = m.init_state(2)
    for t in range(30):
        _, s_step = m.step(x[:, t], s_step)
    torch.testing.assert_close(s_scan.conv, s_step.conv, atol=1e-6, rtol=0)
    torch.testing.assert_close(s_scan.ssm, s_step.ssm, atol=1e-5, rtol=0)


def test_leading_invalid_tokens_equal_a_shorter_sequence():
    torch.manual_seed(1)
    m = Mamba(12)
    x = torch.randn(2, 9, 12)
    valid = torch.zeros(2, 9)
    valid[:, 4:] = 1
    garbage = x.clone()
    garbage[:, :4] = 100.0  # invalid slots must not leak, whatever they hold
    y = m(garbage, valid)
    torch.testing.assert_close(y[:, 4:], m(x[:, 4:]), atol=1e-5, rtol=0)
    assert y[:, :4].abs().max() == 0


def test_step_is_pure():
    m = Mamba(8)
    state = m.init_state(2)
    state = type(state)(torch.randn_like(state.conv), torch.randn_like(state.ssm))
    before = [t.clone() for t in state]
    m.step(torch.randn(2, 8), state)
    for a, b in zip(before, state):
        assert torch.equal(a, b)


def test_parameterisation_matches_mamba_ssm():
    d = 40
    m = Mamba(d, d_state=16, d_conv=4, expand=2)
    d_inner, dt_rank = 80, math.ceil(d / 16)
    shapes = {k: tuple(v.shape) for k, v in m.state_dict().items()}
    assert shapes == {
        "A_log": (d_inner, 16), "D": (d_inner,), "in_proj.weight": (2 * d_inner, d),
        "conv1d.weight": (d_inner, 1, 4), "conv1d.bias": (d_inner,),
        "x_proj.weight": (dt_rank + 32, d_inner), "dt_proj.weight": (d_inner, dt_rank), "dt_proj.bias": (d_inner,),
        "out_proj.weight": (d, d_inner),
    }
    assert m.conv1d.padding == (3,)
    torch.testing.assert_close(m.A_log, torch.log(torch.arange(1, 17.0)).repeat(d_inner, 1))
    dt = torch.nn.functional.softplus(m.dt_proj.bias)
    assert dt.min() >= 1e-4 - 1e-7 and dt.max() <= 0.1 + 1e-6
    assert getattr(m.dt_proj.bias, "_no_reinit", False)


def _mamba_ssm_reference(m: Mamba, x: torch.Tensor, selective_scan_ref):
    """``mamba_ssm.modules.mamba_simple.Mamba.forward``'s reference path (no fused kernels) on m's
    parameters, read by their mamba_ssm names, in mamba_ssm's (B, D, L) layout; the scan itself is
    mamba_ssm's ``selective_scan_ref``. x (B, L, d_model) -> y (B, L, d_model), last SSM state
    (B, d_inner, d_state)."""
    b, length, _ = x.shape
    xz = m.in_proj(x).transpose(1, 2)  # (B, 2·d_inner, L)
    u, z = xz.chunk(2, dim=1)  # (B, d_inner, L) each
    u = F.silu(m.conv1d(u)[..., :length])  # conv1d pads d_conv - 1 on both sides: keep the causal part
    x_dbl = m.x_proj(u.transpose(1, 2).reshape(b * length, m.d_inner))  # ((B L), dt_rank + 2·d_state)
    dt, B, C = torch.split(x_dbl, [m.dt_rank, m.d_state, m.d_state], dim=-1)
    dt = (m.dt_proj.weight @ dt.t()).view(m.d_inner, b, length).permute(1, 0, 2)  # (B, d_inner, L), bias not yet
    B = B.view(b, length, m.d_state).transpose(1, 2).contiguous()  # (B, d_state, L)
    C = C.view(b, length, m.d_state).transpose(1, 2).contiguous()  # (B, d_state, L)
    A = -torch.exp(m.A_log.float())  # (d_inner, d_state)
    y, last = selective_scan_ref(u, dt, A, B, C, m.D.float(), z=z, delta_bias=m.dt_proj.bias.float(),
                                 delta_softplus=True, return_last_state=True)  # (B, d_inner, L), (B, d_inner, d_state)
    return m.out_proj(y.transpose(1, 2)), last


@pytest.mark.parametrize("d_model,expand", [(16, 2), (24, 1)])
def test_mamba_equals_mamba_ssm_reference_scan(d_model, expand):
    """The numbers behind "state dicts interchange with mamba-ssm": a state dict loads into
    mamba_ssm's own ``Mamba`` and back (names and shapes), and on the same weights every scan method
    and the step loop give mamba_ssm's reference outputs and final SSM state. Skipped without
    mamba-ssm (the optional extra ``mamba``; it builds only with CUDA), as the GINE test is
    without torch_geometric."""
    pytest.importorskip("mamba_ssm", reason="mamba-ssm (extra 'mamba') is needed for the reference scan")
    try:
        from mamba_ssm.modules.mamba_simple import Mamba as MambaSsm
        from mamba_ssm.ops.selective_scan_interface import selective_scan_ref
    except ImportError as e:  # installed, but its compiled extension does not load here
        pytest.skip(f"mamba_ssm does not import its selective scan: {e}")
    from gmn.models import selective_scan as fused_scan

    torch.manual_seed(7 * d_model + expand)
    m = Mamba(d_model, d_state=16, d_conv=4, expand=expand)
    with torch.no_grad():
        m.dt_proj.bias.add_(1.0)  # larger steps Δ: decays far from 1, so a wrong recurrence shows
    theirs = MambaSsm(d_model, d_state=16, d_conv=4, expand=expand)
    theirs.load_state_dict(m.state_dict())  # strict: the same parameter names and shapes
    back = Mamba(d_model, d_state=16, d_conv=4, expand=expand)
    back.load_state_dict(theirs.state_dict())
    assert all(torch.equal(v, back.state_dict()[k]) for k, v in m.state_dict().items())

    x = torch.randn(3, 29, d_model)
    methods = ["sequential", "fast"] + (["fused"] if fused_scan.available() else [])
    with torch.no_grad():
        y_ref, last_ref = _mamba_ssm_reference(m, x, selective_scan_ref)
        for method in methods:
            y, state = m.scan(x, method=method)
            torch.testing.assert_close(y, y_ref, atol=1e-5, rtol=1e-4, msg=lambda e: f"{method}: {e}")
            torch.testing.assert_close(state.ssm.transpose(1, 2), last_ref, atol=1e-5, rtol=1e-4)
        state, ys = m.init_state(3), []
        for t in range(x.shape[1]):
            y_t, state = m.step(x[:, t], state)
            ys.append(y_t)
        torch.testing.assert_close(torch.stack(ys, 1), y_ref, atol=1e-5, rtol=1e-4)
        torch.testing.assert_close(state.ssm.transpose(1, 2), last_ref, atol=1e-5, rtol=1e-4)


def test_bad_d_conv():
    with pytest.raises(ValueError, match="d_conv"):
        Mamba(8, d_conv=1)


@pytest.mark.parametrize("d_model,expand", [(8, 1), (16, 2), (40, 1), (24, 2)])
def test_linear_scan_equals_sequential_reference(d_model, expand):
    """The fast path (linear_scan) == the reference loop: outputs and final state, from a zero
    or a carried state, with and without valid masks (leading and interior gaps)."""
    torch.manual_seed(10 * d_model + expand)
    m = Mamba(d_model, expand=expand)
    with torch.no_grad():
        m.dt_proj.bias.add_(2.0)  # larger steps Δ: decays far from 1, so an ordering error would show
    for length in (1, 2, 7, 22, 23, 35, 40):
        x = torch.randn(3, length, d_model)
        valid = (torch.rand(3, length) > 0.3).float()
        valid[0] = 1
        valid[1, : length // 2] = 0
        start = m.init_state(3)
        start = type(start)(torch.randn_like(start.conv), torch.randn_like(start.ssm))
        for state in (None, start):
            for v in (None, valid):
                y_ref, s_ref = m.scan_ref(x, state, v)
                y_par, s_par = m.scan(x, state, v, method="fast")
                torch.testing.assert_close(y_par, y_ref, atol=1e-5, rtol=0)
                torch.testing.assert_close(s_par.ssm, s_ref.ssm, atol=1e-5, rtol=0)
                assert torch.equal(s_par.conv, s_ref.conv)


def test_linear_scan_gradients_match_reference():
    torch.manual_seed(3)
    m = Mamba(16)
    x = torch.randn(2, 13, 16, requires_grad=True)
    grads = []
    for method in ("sequential", "fast"):
        x.grad = None
        m.zero_grad()
        m.scan(x, method=method)[0].square().sum().backward()
        grads.append((x.grad.clone(), m.A_log.grad.clone()))
    torch.testing.assert_close(grads[1][0], grads[0][0], atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(grads[1][1], grads[0][1], atol=1e-4, rtol=1e-4)


def test_auto_method_fast_only_when_traced_and_small(monkeypatch):
    import gmn.models.mamba as mamba_module

    calls = []
    real = mamba_module.linear_scan
    monkeypatch.setattr(mamba_module, "linear_scan", lambda *a: calls.append(1) or real(*a))
    m = Mamba(8).requires_grad_(False)
    x = torch.randn(2, 5, 8)
    with torch.no_grad():
        y = m(x)
        assert not calls  # eager: the reference loop
        traced = torch.jit.trace(m, (x,), check_trace=False)
        assert len(calls) == 1  # traced (export): the fast path
        torch.testing.assert_close(traced(x), y, atol=1e-5, rtol=0)
        monkeypatch.setattr(mamba_module, "FAST_SCAN_MAX_ELEMENTS", 2 * 5 * m.d_inner * m.d_state - 1)
        torch.jit.trace(m, (x,), check_trace=False)
        assert len(calls) == 1  # too large: the reference loop even when traced
    with pytest.raises(ValueError, match="method"):
        m.scan(x, method="parallel")
