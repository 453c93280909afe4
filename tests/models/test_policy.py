"""GraphMambaNavPolicy: sequence == step loop with resets (every mode), resets clear, memory modes,
gradients, purity, state spec, bad input."""

import pytest
import torch

from gmn.models.config import ModelConfig
from gmn.models.policy import GraphMambaNavPolicy
from gmn.models.state import FIELDS, PolicyState, state_spec

from model_inputs import N, make_obs

SMALL = dict(d_model=32, lstm_hidden=64, memory_length=5, attention_heads=4)
VARIANTS = {
    "window": {},
    "write_back": dict(memory_mode="write_back"),
    "stream": dict(memory_mode="stream"),
    "transformer": dict(sequence_model="transformer"),
    "transformer_write_back": dict(sequence_model="transformer", memory_mode="write_back"),
    "baseline": dict(graph=False),
    "ts_off": dict(temporal_scan=False),
    "ls_only": dict(global_scan=False, temporal_scan=False),
    "reversed": dict(temporal_order="reversed"),
    "top_k_degree": dict(ordering="degree", top_k=2),
    "random_order": dict(ordering="random"),
    "random_fixed_edges": dict(edge_prior="random_fixed"),
    "view_change": dict(memory_mode="stream", view_change=True),
    "stream_one_layer": dict(memory_mode="stream", temporal_layers=1),  # the quickstart's: states as views
}


def make_policy(embeddings, seed=0, **overrides):
    torch.manual_seed(seed)
    e, a = embeddings
    return GraphMambaNavPolicy(ModelConfig(**{**SMALL, **overrides}), e, a).eval()


def _rollout_inputs(length, batch, seed=0):
    g = torch.Generator().manual_seed(seed + 100)
    actions = torch.randint(0, 6, (length, batch), generator=g)
    dones = (torch.rand(length, batch, generator=g) < 0.25).float()
    dones[0] = 1.0
    dones[min(3, length - 1), 0] = 1.0  # at least one reset inside the sequence
    return make_obs((length, batch), seed), actions, dones


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_forward_sequence_equals_per_episode_step_loop(embeddings, variant):
    """The batched sequence with resets == every episode of every row run alone from a fresh state."""
    policy = make_policy(embeddings, **VARIANTS[variant])
    length, batch = 7, 2  # > T = 5, so the FIFO wraps
    obs, actions, dones = _rollout_inputs(length, batch)
    state0 = policy.initial_state(batch)
    with torch.no_grad():
        logits, values, final = policy.forward_sequence(obs, actions, dones, state0)
        assert logits.shape == (length, batch, 6) and values.shape == (length, batch)
        for b in range(batch):
            state = None
            for t in range(length):
                if dones[t, b] == 1:
                    state = policy.initial_state(1)  # a really fresh state, not a reset one
                o = {k: v[t, b:b + 1] for k, v in obs.items()}
                lt, vt, state = policy.step(o, state)
                torch.testing.assert_close(lt[0], logits[t, b], atol=2e-5, rtol=1e-4)
                torch.testing.assert_close(vt[0], values[t, b], atol=2e-5, rtol=1e-4)
                state = state.with_action(actions[t, b:b + 1])
            for name, x, y in zip(FIELDS, state, final.index(slice(b, b + 1))):
                torch.testing.assert_close(x, y, atol=2e-5, rtol=1e-4, msg=lambda m: f"{name}: {m}")


def test_reset_really_clears_the_state(embeddings):
    policy = make_policy(embeddings)
    obs, actions, dones = _rollout_inputs(7, 2, seed=3)
    dones.zero_()
    with torch.no_grad():
        _, _, used = policy.forward_sequence(obs, actions, dones, policy.initial_state(2))
        assert all(t.abs().sum() > 0 for t in used if t.numel())
        cleared = used.reset(torch.ones(2))
        for x, y in zip(cleared, policy.initial_state(2)):
            assert torch.equal(x, y)
        o = make_obs((2,), seed=9)
        la, va, _ = policy.step(o, cleared)
        lb, vb, _ = policy.step(o, policy.initial_state(2))
    assert torch.equal(la, lb) and torch.equal(va, vb)
    # resetting one row leaves the other untouched
    partial = used.reset(torch.tensor([0.0, 1.0]))
    for x, y in zip(partial, used):
        assert torch.equal(x[0], y[0]) and x[1].abs().sum() == 0
    # no row starting: the state itself, bit for bit what the multiply by 1 would give
    assert used.reset(torch.zeros(2)) is used
    assert all(torch.equal(x * 1.0, x) for x in used)


def test_window_equals_stream_for_the_first_T_steps(embeddings):
    """Unfilled slots are skipped by the scan, so a window of k filled slots == k stream steps."""
    window = make_policy(embeddings)
    stream = make_policy(embeddings, memory_mode="stream")
    stream.load_state_dict(window.state_dict())
    T = SMALL["memory_length"]
    obs, actions, dones = _rollout_inputs(T + 2, 2, seed=5)
    dones.zero_()
    dones[0] = 1.0
    with torch.no_grad():
        lw, _, _ = window.forward_sequence(obs, actions, dones, window.initial_state(2))
        ls, _, _ = stream.forward_sequence(obs, actions, dones, stream.initial_state(2))
    torch.testing.assert_close(ls[:T], lw[:T], atol=1e-5, rtol=1e-4)
    assert not torch.allclose(ls[T + 1], lw[T + 1], atol=1e-5)  # afterwards the stream remembers more


def test_write_back_stores_scanned_memory_window_stores_raw(embeddings):
    window = make_policy(embeddings)
    write_back = make_policy(embeddings, memory_mode="write_back")
    write_back.load_state_dict(window.state_dict())
    obs = make_obs((2,), seed=7)
    with torch.no_grad():
        lw, _, sw = window.step(obs, window.initial_state(2))
        lb, _, sb = write_back.step(obs, write_back.initial_state(2))
        x_t = window.spatial(window.text_embeddings, obs["det_features"], obs["det_boxes"], obs["det_scores"], obs["target"])
    torch.testing.assert_close(lw, lb)  # one filled slot: both attend to the same scan
    torch.testing.assert_close(sw.memory[:, :, -1], x_t)  # raw X_t
    torch.testing.assert_close(sb.memory, window.temporal.scan(sw.memory, sw.memory_valid))
    assert torch.equal(sw.memory_valid, torch.tensor([[0.0, 0, 0, 0, 1]] * 2))


def test_fifo_fills_then_slides(embeddings):
    policy = make_policy(embeddings, temporal_scan=False)
    state = policy.initial_state(1)
    xs = []
    with torch.no_grad():
        for t in range(7):
            o = make_obs((1,), seed=t)
            xs.append(policy.spatial(policy.text_embeddings, o["det_features"], o["det_boxes"], o["det_scores"], o["target"]))
            _, _, state = policy.step(o, state)
            assert state.memory_valid.sum() == min(t + 1, 5)
    torch.testing.assert_close(state.memory[0].transpose(0, 1), torch.cat(xs[-5:]))  # chronological, oldest first


def test_eager_step_equals_the_traced_step_with_nn_lstm(embeddings, monkeypatch):
    """Eager ``step`` writes the LSTM cell out; the traced one (the export) calls nn.LSTM. Same
    results, 2-layer LSTM, from a state that is not zero."""
    policy = make_policy(embeddings)
    obs, actions, dones = _rollout_inputs(3, 2, seed=13)
    with torch.no_grad():
        _, _, state = policy.forward_sequence(obs, actions, dones, policy.initial_state(2))
        o = make_obs((2,), seed=14)
        eager = policy.step(o, state)
        with monkeypatch.context() as m:
            m.setattr(torch.jit, "is_tracing", lambda: True)
            traced = policy.step(o, state)
    for x, y in zip((eager[0], eager[1], *eager[2]), (traced[0], traced[1], *traced[2])):
        torch.testing.assert_close(x, y, atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("variant", ["window", "stream", "write_back", "baseline", "view_change", "ts_off"])
def test_forward_sequence_gradients_equal_the_step_loop(embeddings, variant):
    """The update's fast paths (encoder over L·B, observed-pairs GINE, the LSTM cell written out,
    the stream scan) give the step loop's gradients, resets and a 2-layer LSTM included."""
    policy = make_policy(embeddings, **VARIANTS[variant]).train()
    obs, actions, dones = _rollout_inputs(6, 3, seed=12)
    obs["det_features"][..., 1:, :] *= (torch.rand(6, 3, N - 1, 1) < 0.3).float()  # sparse frames
    state0 = policy.initial_state(3)
    grads = []
    for replay in (policy.forward_sequence, policy.forward_sequence_steps):
        policy.zero_grad()
        logits, values, _ = replay(obs, actions, dones, state0)
        (logits.logsumexp(-1).sum() + values.square().sum()).backward()
        grads.append({n: p.grad.clone() for n, p in policy.named_parameters() if p.grad is not None})
    assert grads[0].keys() == grads[1].keys()
    for name in grads[0]:
        torch.testing.assert_close(grads[0][name], grads[1][name], atol=1e-4, rtol=1e-3, msg=lambda m: f"{name}: {m}")


@pytest.mark.parametrize("variant", ["window", "stream", "transformer", "baseline", "random_fixed_edges"])
def test_gradients_reach_every_trainable_parameter(embeddings, variant):
    policy = make_policy(embeddings, **VARIANTS[variant]).train()
    obs, actions, dones = _rollout_inputs(4, 2, seed=11)
    logits, values, _ = policy.forward_sequence(obs, actions, dones, policy.initial_state(2))
    (logits.logsumexp(-1).sum() + values.sum()).backward()
    missing = [n for n, p in policy.named_parameters() if p.grad is None or p.grad.abs().sum() == 0]
    assert not missing, f"no gradient: {missing}"


def test_fixed_prior_is_not_trained_learnable_prior_is_and_stays_symmetric(embeddings):
    fixed = make_policy(embeddings, edge_prior="llm_fixed")
    names = dict(fixed.named_parameters())
    assert "spatial.edge_affinity_raw" not in names
    assert "spatial.edge_affinity_raw" in dict(fixed.named_buffers())
    torch.testing.assert_close(fixed.spatial.edge_affinity(), embeddings[1])
    learn = make_policy(embeddings).train()
    p = learn.spatial.edge_affinity_raw
    assert p.requires_grad
    obs, actions, dones = _rollout_inputs(3, 2, seed=12)
    logits, values, _ = learn.forward_sequence(obs, actions, dones, learn.initial_state(2))
    values.sum().backward()
    assert p.grad.abs().sum() > 0
    with torch.no_grad():
        p.add_(torch.randn_like(p))  # an arbitrary (asymmetric) update
    a = learn.spatial.edge_affinity()
    torch.testing.assert_close(a, a.t())
    # random init: symmetric, unit diagonal, in [0, 1], reproducible
    r1 = make_policy(embeddings, edge_prior="random_learnable").spatial.edge_affinity().detach()
    r2 = make_policy(embeddings, seed=5, edge_prior="random_learnable").spatial.edge_affinity().detach()
    assert torch.equal(r1, r2) and torch.equal(r1, r1.t()) and (r1.diagonal() == 1).all()
    assert r1.min() >= 0 and r1.max() <= 1


def test_step_is_pure_and_keeps_prev_action(embeddings):
    policy = make_policy(embeddings, memory_mode="stream")
    obs = make_obs((2,), seed=1)
    state = policy.initial_state(2).with_action(torch.tensor([2, 5]))
    obs_before = {k: v.clone() for k, v in obs.items()}
    state_before = [t.clone() for t in state]
    with torch.no_grad():
        _, _, new = policy.step(obs, state)
    for k in obs:
        assert torch.equal(obs[k], obs_before[k])
    for x, y in zip(state, state_before):
        assert torch.equal(x, y)
    assert torch.equal(new.prev_action, state.prev_action)
    assert torch.equal(state.prev_action, torch.eye(6)[[2, 5]])


@pytest.mark.parametrize("variant,omitted", [("window", {"scan_conv", "scan_ssm", "prev_view"}), ("stream", {"prev_view"}),
                                             ("baseline", {"memory", "memory_valid", "scan_conv", "scan_ssm", "prev_view"}),
                                             ("view_change", set())])
def test_state_spec(embeddings, variant, omitted):
    policy = make_policy(embeddings, **VARIANTS[variant])
    c = policy.config
    spec = state_spec(c, 3, N)
    assert [f.name for f in spec] == [n for n in FIELDS if n not in omitted]
    state = policy.initial_state(3)
    d = state.to_dict()
    assert list(d) == [f.name for f in spec]
    for f in spec:
        assert tuple(d[f.name].shape) == f.shape and f.initial == 0.0 and f.dtype == torch.float32
    rebuilt = PolicyState.from_dict(d, c, N)
    assert all(torch.equal(x, y) for x, y in zip(rebuilt, state))
    if variant == "stream":
        assert dict((f.name, f.shape) for f in spec)["scan_ssm"] == (3, c.temporal_layers, N, c.d_state, 2 * c.d_model)
    # the default N comes from the configured vocabulary (ai2thor: 22)
    assert state_spec(c, 1)[0].shape == (1, c.lstm_layers, c.lstm_hidden)


def test_act_samples_and_writes_action(embeddings):
    policy = make_policy(embeddings)
    action, logits, value, state = policy.act(make_obs((4,)), policy.initial_state(4), deterministic=True)
    assert torch.equal(action, logits.argmax(-1))
    assert torch.equal(state.prev_action.argmax(-1), action) and state.prev_action.sum() == 4


def _bad(obs, key, value):
    out = dict(obs)
    out[key] = value
    return out


def test_bad_input_raises_value_error_naming_it(embeddings):
    policy = make_policy(embeddings)
    obs, actions, dones = _rollout_inputs(3, 2)
    s0 = policy.initial_state(2)
    nan = obs["det_features"].clone()
    nan[1, 0, 2, 5] = float("nan")
    inf = obs["resnet"].clone()
    inf[0, 1, 3, 0, 0] = float("inf")
    cases = {
        "det_features": _bad(obs, "det_features", torch.zeros(3, 2, N, 255)),
        "resnet": _bad(obs, "resnet", torch.zeros(3, 2, 512, 7)),
        r"det_boxes": _bad(obs, "det_boxes", torch.zeros(3, 1, N, 4)),
        r"target.*\[0, 6\)": _bad(obs, "target", torch.full((3, 2), N)),
        r"target.*integer": _bad(obs, "target", torch.zeros(3, 2)),
        r"det_features.*NaN": _bad(obs, "det_features", nan),
        r"resnet.*NaN or inf": _bad(obs, "resnet", inf),
        r"missing keys \['det_scores'\]": {k: v for k, v in obs.items() if k != "det_scores"},
    }
    for match, bad in cases.items():
        with pytest.raises(ValueError, match=match):
            policy.forward_sequence(bad, actions, dones, s0)
    with pytest.raises(ValueError, match="actions"):
        policy.forward_sequence(obs, actions[:2], dones, s0)
    with pytest.raises(ValueError, match="actions"):
        policy.forward_sequence(obs, torch.full((3, 2), 6), dones, s0)
    with pytest.raises(ValueError, match="dones"):
        policy.forward_sequence(obs, actions, dones[:, :1], s0)
    for bad_done in (0.5, float("nan")):  # an episode starts or it does not: fifo_windows reads 0 as a reset
        with pytest.raises(ValueError, match="dones: expected 0 or 1"):
            policy.forward_sequence(obs, actions, torch.full_like(dones, bad_done), s0)
    with pytest.raises(ValueError, match=r"state.memory: expected shape \(2, 6, 5, 32\)"):
        policy.forward_sequence(obs, actions, dones, s0._replace(memory=torch.zeros(2, N, 4, 32)))
    with pytest.raises(ValueError, match="det_scores"):
        policy.act(_bad(make_obs((2,)), "det_scores", torch.zeros(2, N + 1)), s0)
    e, a = embeddings
    with pytest.raises(ValueError, match="affinity"):
        GraphMambaNavPolicy(ModelConfig(**SMALL), e, a[:5])
    with pytest.raises(ValueError, match="text_embeddings"):
        GraphMambaNavPolicy(ModelConfig(**SMALL), e[0], a)
    with pytest.raises(ValueError, match="memory_mode"):
        ModelConfig(memory_mode="stream", temporal_order="reversed")


def test_view_change_sees_a_blocked_move(embeddings):
    """view_change: 1 at an episode's first step, 0 when the frame repeats (a MoveAhead into a
    wall), > 0 for another frame; the step writes the frame's view into prev_view."""
    from gmn.models.policy import view_change

    policy = make_policy(embeddings, memory_mode="stream", view_change=True)
    a, b = make_obs((1,), seed=1), make_obs((1,), seed=2)
    state = policy.initial_state(1)
    with torch.no_grad():
        _, _, s1 = policy.step(a, state)
        first = view_change(a["resnet"], state.prev_view)[1]
        same = view_change(a["resnet"], s1.prev_view)[1]
        other = view_change(b["resnet"], s1.prev_view)[1]
        # the same frame and state but for prev_view: the change alone moves the logits
        fresh_logits, _, _ = policy.step(a, state)
        repeat_logits, _, _ = policy.step(a, state._replace(prev_view=s1.prev_view))
    torch.testing.assert_close(s1.prev_view, a["resnet"].mean(1).flatten(1))
    assert float(first) == pytest.approx(1.0, abs=1e-5) and float(same) == 0.0 and 0.0 < float(other) <= 1.0
    assert not torch.allclose(fresh_logits, repeat_logits)


@pytest.mark.parametrize("variant", ["window", "stream", "write_back", "reversed"])
@pytest.mark.parametrize("batch", [1, 2])
def test_fused_inference_step_loop_equals_the_pytorch_path(embeddings, variant, batch, monkeypatch):
    """The eager step under no_grad (Mamba's fused inference passes) == the same steps with autograd
    on (the PyTorch path), over a rollout that wraps the FIFO and resets rows mid-way."""
    from gmn.models import selective_scan as fused

    if not fused.available():
        pytest.skip("no C compiler for the fused kernels")
    calls = []
    real = fused.mamba_inner
    monkeypatch.setattr(fused, "mamba_inner", lambda *a: calls.append(1) or real(*a))
    policy = make_policy(embeddings, **VARIANTS[variant])
    length = 8
    obs, actions, dones = _rollout_inputs(length, batch)
    states = {"fused": policy.initial_state(batch), "pytorch": policy.initial_state(batch)}
    for t in range(length):
        o = {k: v[t] for k, v in obs.items()}
        out = {}
        for path in states:
            s = states[path].reset(dones[t])
            with torch.set_grad_enabled(path == "pytorch"):
                logits, value, s = policy.step(o, s)
            out[path] = (logits, value, s)
            states[path] = s.with_action(actions[t])
        torch.testing.assert_close(out["fused"][0], out["pytorch"][0].detach(), atol=2e-5, rtol=1e-4)
        torch.testing.assert_close(out["fused"][1], out["pytorch"][1].detach(), atol=2e-5, rtol=1e-4)
        for name, x, y in zip(FIELDS, out["fused"][2], out["pytorch"][2]):
            torch.testing.assert_close(x, y.detach(), atol=2e-5, rtol=1e-4, msg=lambda m: f"{name}: {m}")
    assert calls, "the fused inference path was not taken"
