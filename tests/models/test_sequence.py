"""The Transformer replacement equals nn.TransformerEncoderLayer; masked softmax never NaNs."""

import torch
from torch import nn

from gmn.models.sequence import TransformerLayer, masked_softmax


def _reference(layer: TransformerLayer, d, heads):
    ref = nn.TransformerEncoderLayer(d, heads, 4 * d, dropout=0.0, batch_first=True)
    a = layer.self_attn
    with torch.no_grad():
        ref.self_attn.in_proj_weight.copy_(torch.cat([a.q_proj.weight, a.k_proj.weight, a.v_proj.weight]))
        ref.self_attn.in_proj_bias.copy_(torch.cat([a.q_proj.bias, a.k_proj.bias, a.v_proj.bias]))
        ref.self_attn.out_proj.load_state_dict(a.out_proj.state_dict())
        for name in ("linear1", "linear2", "norm1", "norm2"):
            getattr(ref, name).load_state_dict(getattr(layer, name).state_dict())
    return ref.eval()


def test_transformer_layer_equals_torch_encoder_layer():
    torch.manual_seed(0)
    d, heads, length = 16, 4, 9
    x = torch.randn(2, length, d)
    for causal in (False, True):
        layer = TransformerLayer(d, heads, causal=causal)
        ref = _reference(layer, d, heads)
        mask = nn.Transformer.generate_square_subsequent_mask(length) if causal else None
        torch.testing.assert_close(layer(x), ref(x, src_mask=mask, is_causal=causal), atol=1e-5, rtol=1e-5)


def test_causal_layer_with_leading_padding_equals_shorter_sequence():
    torch.manual_seed(1)
    layer = TransformerLayer(8, 2, causal=True)
    x = torch.randn(1, 6, 8)
    valid = torch.tensor([[0.0, 0, 1, 1, 1, 1]])
    y = layer(x, valid)
    torch.testing.assert_close(y[:, 2:], layer(x[:, 2:]), atol=1e-5, rtol=1e-5)
    assert y[:, :2].abs().max() == 0


def test_masked_softmax_all_masked_row_is_zero_not_nan():
    scores = torch.randn(2, 5)
    mask = torch.tensor([[True, False, True, False, False], [False] * 5])
    w = masked_softmax(scores, mask)
    assert torch.isfinite(w).all()
    torch.testing.assert_close(w[0].sum(), torch.tensor(1.0))
    assert w[0, 1] == 0 and w[1].abs().sum() == 0
