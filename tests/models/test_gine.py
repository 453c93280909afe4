"""Dense masked GINE == torch_geometric GINEConv; unobserved nodes are isolated."""

import pytest
import torch

from gmn.models.gine import DenseGINE

pyg = pytest.importorskip("torch_geometric.nn", reason="torch_geometric (dev extra) is needed for the parity test")


def _pyg_conv(dense: DenseGINE, d: int, edge_dim: int):
    conv = pyg.GINEConv(torch.nn.Sequential(torch.nn.Linear(d, d), torch.nn.ReLU(), torch.nn.Linear(d, d)),
                        edge_dim=edge_dim)
    conv.load_state_dict(dense.state_dict())  # same parameter names: nn.*, lin.*, eps
    return conv


@pytest.mark.parametrize("eps", [0.0, 0.3])
def test_dense_gine_equals_pyg_gineconv(eps):
    torch.manual_seed(0)
    b, n, d, edge_dim = 3, 7, 16, 5
    dense = DenseGINE(d, edge_dim, eps=eps)
    conv = _pyg_conv(dense, d, edge_dim)
    x = torch.randn(b, n, d)
    edge_attr = torch.randn(n, n, edge_dim)
    mask = (torch.rand(b, n) > 0.4).float()
    mask[0] = 1.0  # one fully observed graph
    mask[1] = 0.0
    mask[1, 2] = 1.0  # a single observed node: no edges at all
    out = dense(x, edge_attr, mask)
    for g in range(b):
        obs = mask[g].nonzero().flatten().tolist()
        pairs = [(j, i) for i in obs for j in obs if i != j]  # source j -> target i
        edge_index = torch.tensor(pairs, dtype=torch.long).t().reshape(2, -1)
        ea = torch.stack([edge_attr[i, j] for j, i in pairs]) if pairs else torch.zeros(0, edge_dim)
        ref = conv(x[g], edge_index, ea)
        torch.testing.assert_close(out[g], ref, atol=1e-5, rtol=1e-5)


def test_unobserved_nodes_send_and_receive_nothing():
    torch.manual_seed(1)
    n, d = 6, 8
    g = DenseGINE(d, 4)
    x = torch.randn(1, n, d)
    e = torch.randn(n, n, 4)
    mask = torch.tensor([[1.0, 1.0, 0.0, 1.0, 0.0, 0.0]])
    out = g(x, e, mask)
    x2 = x.clone()
    x2[0, 2] += 10.0  # change an unobserved node
    out2 = g(x2, e, mask)
    torch.testing.assert_close(out2[0, [0, 1, 3]], out[0, [0, 1, 3]])  # it sent nothing
    # its own output is MLP((1 + eps) x_i): it received nothing
    torch.testing.assert_close(out[0, 4], g.nn(x[0, 4]))
    # and an observed node's output does change when an observed neighbour changes
    x3 = x.clone()
    x3[0, 1] += 1.0
    assert not torch.allclose(g(x3, e, mask)[0, 0], out[0, 0])
