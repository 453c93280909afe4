"""TargetAttention: the query-side projection == the usual keys/values attention."""

import pytest
import torch

from gmn.models.fusion import TargetAttention


@pytest.mark.parametrize("d,heads,t", [(16, 4, 5), (32, 1, 1), (24, 3, 7)])
def test_attention_equals_key_value_reference(d, heads, t):
    torch.manual_seed(d + heads + t)
    att = TargetAttention(d, 12, heads)
    for p in att.parameters():  # non-zero biases everywhere, so the bias terms are exercised
        torch.nn.init.normal_(p, std=0.3)
    b, n = 3, 4
    memory = torch.randn(b, n, t, d)  # track-major
    valid = torch.ones(b, t)
    valid[1, : t // 2] = 0  # leading unfilled slots
    valid[2] = 0  # nothing filled yet: every weight 0, H = out_proj.bias
    text = torch.randn(b, 12)
    out = att(text, memory, valid)
    assert out.shape == (b, n, d)
    torch.testing.assert_close(out, att.reference_forward(text, memory, valid), atol=1e-5, rtol=1e-5)


def test_attention_ignores_unfilled_slots():
    torch.manual_seed(0)
    att = TargetAttention(16, 8, 2)
    memory = torch.randn(2, 3, 4, 16)  # (B, N, T, d)
    valid = torch.tensor([[0.0, 0.0, 1.0, 1.0], [0.0, 1.0, 1.0, 1.0]])
    garbage = memory.clone()
    garbage[0, :, :2] = 1e3
    garbage[1, :, 0] = -1e3
    text = torch.randn(2, 8)
    torch.testing.assert_close(att(text, garbage, valid), att(text, memory, valid), atol=1e-6, rtol=0)
