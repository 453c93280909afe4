"""Eager GINE sums messages over observed pairs only; it equals the dense form the export traces."""

import pytest
import torch

from gmn.models.gine import DenseGINE


@pytest.mark.parametrize("p_observed", [0.15, 0.9])  # the observed-pairs sum, and the dense fallback
def test_eager_observed_pairs_sum_equals_the_traced_dense_form(p_observed, monkeypatch):
    torch.manual_seed(2)
    b, n, d, edge_dim = 40, 9, 8, 5
    g = DenseGINE(d, edge_dim, eps=0.2)
    x = torch.randn(b, n, d, requires_grad=True)
    edge_attr = torch.randn(n, n, edge_dim)
    mask = (torch.rand(b, n) < p_observed).float()
    mask[0] = 0.0  # a graph with no observed node
    mask[1] = 0.0
    mask[1, 3] = 1.0  # one with a single observed node: no pairs
    out = g(x, edge_attr, mask)
    grads = torch.autograd.grad(out.square().sum(), [x, *g.parameters()])
    with monkeypatch.context() as m:
        m.setattr(torch.jit, "is_tracing", lambda: True)  # what the export sees
        ref = g(x, edge_attr, mask)
    ref_grads = torch.autograd.grad(ref.square().sum(), [x, *g.parameters()])
    torch.testing.assert_close(out, ref, atol=1e-5, rtol=1e-5)
    for a, r in zip(grads, ref_grads):
        torch.testing.assert_close(a, r, atol=1e-4, rtol=1e-4)


def test_the_sparse_path_is_taken_at_low_density(monkeypatch):
    """At a frame's typical density the eager forward never builds the (B, N, N, d) messages."""
    from gmn.models import gine

    calls = []
    real = gine.observed_pairs_aggregate
    monkeypatch.setattr(gine, "observed_pairs_aggregate", lambda *a: calls.append(1) or real(*a))
    g = DenseGINE(8, 4)
    mask = torch.zeros(16, 22)
    mask[:, :2] = 1.0
    g(torch.randn(16, 22, 8), torch.randn(22, 22, 4), mask)
    assert calls == [1]


def test_observed_pairs_backward_is_bitwise_repeatable():
    # Many batch rows hit the same shared edge rows e[i, j]: their gradients must be summed in a
    # fixed order, or two identical training runs drift apart (seed_everything would not reproduce).
    from gmn.models.gine import observed_pairs_aggregate

    threads = torch.get_num_threads()
    torch.set_num_threads(max(2, threads))
    try:
        torch.manual_seed(0)
        b, n, d = 512, 22, 64
        x = torch.randn(b, n, d, requires_grad=True)
        e = torch.randn(n, n, d, requires_grad=True)
        adj = (torch.rand(b, n, n) < 0.05).float()
        w = torch.randn(b, n, d)
        grads = [torch.autograd.grad((observed_pairs_aggregate(x, e, adj) * w).sum(), [x, e]) for _ in range(4)]
    finally:
        torch.set_num_threads(threads)
    for g in grads[1:]:
        assert all(torch.equal(a, r) for a, r in zip(g, grads[0])), "gradients differ between identical passes"
