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


def _stacked_memories(memory0, valid0, pushed, keep):
    """The step loop's memories: reset by keep[t], then push pushed[t]; (L·B, N, T, d), (L·B, T)."""
    from gmn.models.state import reset_rows
    from gmn.models.temporal import push

    memory, valid, reads, valids = memory0, valid0, [], []
    for t in range(pushed.shape[0]):
        memory, valid = reset_rows(memory, keep[t]), reset_rows(valid, keep[t])
        memory, valid = push(memory, valid, pushed[t])
        reads.append(memory)
        valids.append(valid)
    return torch.stack(reads).flatten(0, 1), torch.stack(valids).flatten(0, 1), memory, valid


@pytest.mark.parametrize("t,length", [(5, 7), (8, 3), (1, 4)])
def test_attention_over_fifo_windows_equals_the_stacked_memories(t, length):
    """forward_windows on [memory0, pushed values] == forward on every step's stacked memory,
    values and gradients, with resets (one at step 0 of env 1, several later) and a memory0 that
    is partly filled; fifo_windows' last row is the loop's final valid flags exactly."""
    from gmn.models.temporal import fifo_windows

    torch.manual_seed(t * 10 + length)
    d, heads, b, n = 16, 4, 3, 4
    att = TargetAttention(d, 12, heads)
    for p in att.parameters():
        torch.nn.init.normal_(p, std=0.3)
    valid0 = (torch.rand(b, t) < 0.6).float()
    valid0[0] = 0.0  # env 0: an empty memory0
    memory0 = torch.randn(b, n, t, d) * valid0.view(b, 1, t, 1)
    keep = (torch.rand(length, b) > 0.3).float()
    keep[0, 1] = 0.0
    text = torch.randn(length * b, 12)
    pushed = torch.randn(length, b, n, d, requires_grad=True)
    weights = torch.randn(length * b, n, d)

    read, read_valid, memory, valid = _stacked_memories(memory0, valid0, pushed, keep)
    ref = att(text, read, read_valid)
    ref_grads = torch.autograd.grad((ref * weights).sum(), [pushed, *att.parameters()])

    slot_valid = fifo_windows(keep, valid0, t)
    assert torch.equal(slot_valid[-1, :, length:].float(), valid)
    seq = torch.cat([memory0, pushed.permute(1, 2, 0, 3)], 2)
    out = att.forward_windows(text, seq, slot_valid)
    torch.testing.assert_close(out, ref, atol=1e-5, rtol=1e-5)
    for chunk in sorted({1, 2, max(1, length - 1)}):  # a long rollout goes in chunks of steps, each with its own slots
        chunked = att.forward_windows(text, seq, slot_valid, chunk=chunk)
        torch.testing.assert_close(chunked, ref, atol=1e-5, rtol=1e-5)
        chunk_grads = torch.autograd.grad((chunked * weights).sum(), [pushed, *att.parameters()])
        for g, r in zip(chunk_grads, ref_grads):
            torch.testing.assert_close(g, r, atol=1e-4, rtol=1e-4)
    grads = torch.autograd.grad((out * weights).sum(), [pushed, *att.parameters()])
    for (name, _), g, r in zip([("pushed", None), *att.named_parameters()], grads, ref_grads):
        torch.testing.assert_close(g, r, atol=1e-4, rtol=1e-4, msg=lambda m: f"{name}: {m}")
    torch.testing.assert_close(seq[:, :, length:] * valid[:, None, :, None], memory, atol=0, rtol=0)
