"""``GraphMambaNavPolicy``: spatial graph → temporal scan → fusion → LSTM actor-critic (paper §IV).

    obs_t ──► SpatialGraph ──► X_t ──► TemporalScan (FIFO M) ──► TargetAttention ──► H
                                                                                    │
    V_t, prev action ───────────────────────────────────────────────► Fusion ◄─────┘
                                                                        │ z (3136)
                                                  LSTM(3136, 512, 2) ──►  actor (6), critic (1)

``step`` is the one function that runs everywhere — in the rollout, inside ``forward_sequence`` for
the update (cleanrl style: the same code, so the two cannot drift apart), and in the ONNX export.
It is pure (state in, new state out), has no Python branches on tensor values or shapes (only on
the configuration), and leaves ``prev_action`` as it found it: the caller writes the chosen action
with ``state.with_action(action)``.

Input checking lives in ``validate_obs`` / ``forward_sequence`` / ``act``, outside the traced path.
"""

from __future__ import annotations

from typing import Optional

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from gmn.models.config import ModelConfig
from gmn.models.fusion import Fusion, TargetAttention
from gmn.models.spatial import SpatialGraph
from gmn.models.state import PolicyState, field_shapes, reset_rows
from gmn.models.temporal import TemporalScan, fifo_windows, push
from gmn.observation import OBS_KEYS, RESNET_CELLS, observation_spec


def validate_obs(obs: dict[str, Tensor], num_nodes: int, lead: int = 1) -> None:
    """Raise ValueError naming the offending key unless obs matches the observation contract.

    ``lead`` is the number of leading dims: 1 for a batch (B, ...), 2 for a sequence (L, B, ...).
    Checks: every key present, shapes (leading dims consistent across keys), float keys finite,
    ``target`` integer in [0, num_nodes).
    """
    if not isinstance(obs, dict):
        raise ValueError(f"obs: expected a dict with keys {list(OBS_KEYS)}, got {type(obs).__name__}")
    missing = [k for k in OBS_KEYS if k not in obs]
    if missing:
        raise ValueError(f"obs: missing keys {missing} (expected {list(OBS_KEYS)})")
    leading = None
    names = "(L, B, " if lead == 2 else "(B, "
    for key, (shape, _) in observation_spec(num_nodes).items():
        x = obs[key]
        if not isinstance(x, Tensor):
            raise ValueError(f"obs[{key!r}]: expected a torch.Tensor, got {type(x).__name__}")
        expected = names + ", ".join(str(s) for s in shape) + ")" if shape else names.rstrip(", ") + ")"
        if x.dim() != lead + len(shape) or tuple(x.shape[lead:]) != shape:
            raise ValueError(f"obs[{key!r}]: expected shape {expected}, got {tuple(x.shape)}")
        if leading is None:
            leading = tuple(x.shape[:lead])
        elif tuple(x.shape[:lead]) != leading:
            raise ValueError(f"obs[{key!r}]: leading dims {tuple(x.shape[:lead])} differ from obs['resnet']'s {leading}")
        if key == "target":
            if x.dtype.is_floating_point or x.dtype == torch.bool:
                raise ValueError(f"obs['target']: expected an integer tensor (int64), got {x.dtype}")
            if x.numel() and (int(x.min()) < 0 or int(x.max()) >= num_nodes):
                raise ValueError(f"obs['target']: expected indices in [0, {num_nodes}), got min {int(x.min())} max {int(x.max())}")
        else:
            if not x.dtype.is_floating_point:
                raise ValueError(f"obs[{key!r}]: expected a floating tensor (float32), got {x.dtype}")
            # One reduction instead of an elementwise test (the update checks L·B observations):
            # any NaN/inf makes the sum non-finite; a finite sum that overflowed is checked fully.
            if not torch.isfinite(x.sum()) and not torch.isfinite(x).all():
                raise ValueError(f"obs[{key!r}]: contains NaN or inf")


def view_change(resnet: Tensor, prev_view: Tensor) -> tuple[Tensor, Tensor]:
    """resnet (B, 512, 7, 7), prev_view (B, 49) -> (this view (B, 49), change (B, 1) in [0, 1]).

    The view is the map averaged over channels; the change is mean |v − v_prev| over
    mean |v| + mean |v_prev|: 0 for the same frame (a blocked MoveAhead), 1 against an empty
    prev_view (an episode's first step) or a disjoint one (``ModelConfig.view_change``)."""
    view = resnet.mean(1).flatten(1)  # (B, 49)
    return view, relative_change(view, prev_view)


def relative_change(view: Tensor, prev_view: Tensor) -> Tensor:
    """view, prev_view (..., 49) -> mean |v − v_prev| / (mean |v| + mean |v_prev|), shape (..., 1)."""
    norm = view.abs().mean(-1, keepdim=True) + prev_view.abs().mean(-1, keepdim=True) + 1e-6
    return (view - prev_view).abs().mean(-1, keepdim=True) / norm


class GraphMambaNavPolicy(nn.Module):
    """Graph-MambaNav encoder + LSTM actor-critic.

    Args:
        config: the model configuration.
        text_embeddings: E (N, k), category text embeddings in vocabulary order (a fixed buffer).
        affinity: A (N, N), the symmetric affinity prior in vocabulary order (node order; edge init).
    """

    def __init__(self, config: ModelConfig, text_embeddings: Tensor, affinity: Tensor) -> None:
        super().__init__()
        text_embeddings = torch.as_tensor(text_embeddings, dtype=torch.float32)
        affinity = torch.as_tensor(affinity, dtype=torch.float32)
        if text_embeddings.dim() != 2:
            raise ValueError(f"text_embeddings: expected shape (N, k), got {tuple(text_embeddings.shape)}")
        n, k = text_embeddings.shape
        if tuple(affinity.shape) != (n, n):
            raise ValueError(f"affinity: expected shape ({n}, {n}) to match text_embeddings (N={n}), got {tuple(affinity.shape)}")
        if not (torch.isfinite(text_embeddings).all() and torch.isfinite(affinity).all()):
            raise ValueError("text_embeddings / affinity: contain NaN or inf")
        self.config = config
        self.num_nodes = n
        self.register_buffer("text_embeddings", text_embeddings.clone())  # E (N, k), frozen
        if config.graph:
            self.spatial = SpatialGraph(config, k, affinity)
            self.temporal = TemporalScan(config)
            self.attention = TargetAttention(config.d_model, k, config.attention_heads)
        self.fusion = Fusion(config, n)
        self.lstm = nn.LSTM(config.fusion_channels * RESNET_CELLS, config.lstm_hidden, num_layers=config.lstm_layers)
        self.actor = nn.Linear(config.lstm_hidden, config.num_actions)
        self.critic = nn.Sequential(nn.Linear(config.lstm_hidden, 64), nn.ReLU(), nn.Linear(64, 1))
        if config.distance_head:  # training only: forward_sequence(features=True) feeds it (ModelConfig)
            self.distance_head = nn.Linear(config.lstm_hidden, 1)

    # -- state -----------------------------------------------------------------------------------
    def initial_state(self, batch_size: int, device=None) -> PolicyState:
        """The zero state of ``batch_size`` rows (on the policy's device unless given)."""
        if device is None:
            device = self.text_embeddings.device
        return PolicyState.zeros(self.config, batch_size, self.num_nodes, device=device)

    def validate_state(self, state: PolicyState, batch_size: int) -> None:
        """ValueError naming the field unless state matches this policy at ``batch_size``."""
        if not isinstance(state, PolicyState):
            raise ValueError(f"state: expected a PolicyState, got {type(state).__name__}")
        for (name, shape), t in zip(field_shapes(self.config, batch_size, self.num_nodes).items(), state):
            if tuple(t.shape) != shape:
                raise ValueError(f"state.{name}: expected shape {shape}, got {tuple(t.shape)}")

    # -- one step (the exported function) ---------------------------------------------------------
    def step(self, obs: dict[str, Tensor], state: PolicyState) -> tuple[Tensor, Tensor, PolicyState]:
        """obs: dict of (B, ...) tensors; returns logits (B, A), value (B,), new state. Pure."""
        target = obs["target"]
        memory, valid, conv, ssm = state.memory, state.memory_valid, state.scan_conv, state.scan_ssm
        attended = None
        if self.config.graph:
            x_t = self.spatial(self.text_embeddings, obs["det_features"], obs["det_boxes"], obs["det_scores"], target)
            read, memory, valid, conv, ssm = self.temporal(x_t, memory, valid, conv, ssm)  # read (B, N, T, d)
            attended = self.attention(self.text_embeddings.index_select(0, target), read, valid)  # H (B, N, d)
        action_in, prev_view = state.prev_action, state.prev_view
        if self.config.view_change:
            prev_view, change = view_change(obs["resnet"], state.prev_view)  # (B, 49), (B, 1)
            action_in = torch.cat([action_in, change], -1)  # (B, A + 1)
        z = self.fusion(obs["resnet"], action_in, attended)  # (B, 3136)
        h0 = state.lstm_h.transpose(0, 1)  # (layers, B, H)
        c0 = state.lstm_c.transpose(0, 1)
        if torch.jit.is_tracing():  # the export: one ONNX LSTM node (it needs contiguous h0, c0)
            out, (h, c) = self.lstm(z.unsqueeze(0), (h0.contiguous(), c0.contiguous()))  # out (1, B, H)
        else:  # eager: the same cell written out, 3-5x faster at paper size (_lstm_sequence)
            out, h, c = self._lstm_sequence(z.unsqueeze(0), None, h0, c0)
        out = out.squeeze(0)
        logits = self.actor(out)  # (B, A)
        value = self.critic(out).squeeze(-1)  # (B,)
        new_state = PolicyState(h.transpose(0, 1), c.transpose(0, 1), memory, valid, conv, ssm, state.prev_action,
                                prev_view)
        return logits, value, new_state

    # -- sequences (the update) -------------------------------------------------------------------
    def forward_sequence(
        self, obs_seq: dict[str, Tensor], actions: Tensor, dones: Tensor, state0: PolicyState, features: bool = False
    ) -> tuple[Tensor, Tensor, PolicyState] | tuple[Tensor, Tensor, PolicyState, Tensor]:
        """Replay a rollout. obs_seq: dict of (L, B, ...); actions (L, B) int64 taken at each step;
        dones (L, B) float, 1 where a new episode starts at step t (state reset before step t).

        Returns logits (L, B, A), values (L, B) and the state after the last step (including the
        last action). Equals: for t: reset(dones[t]); step(obs[t]); with_action(actions[t]).
        ``features=True`` also returns the LSTM output (L, B, H) that the heads read (for
        auxiliary heads such as ``distance_head``).
        """
        validate_obs(obs_seq, self.num_nodes, lead=2)
        length, batch = obs_seq["target"].shape
        for name, x in (("actions", actions), ("dones", dones)):
            if not isinstance(x, Tensor) or tuple(x.shape) != (length, batch):
                got = tuple(x.shape) if isinstance(x, Tensor) else type(x).__name__
                raise ValueError(f"{name}: expected shape (L, B) = ({length}, {batch}), got {got}")
        if actions.dtype.is_floating_point or (actions.numel() and (int(actions.min()) < 0 or int(actions.max()) >= self.config.num_actions)):
            raise ValueError(f"actions: expected int64 indices in [0, {self.config.num_actions})")
        if not ((dones == 0) | (dones == 1)).all():  # the episode-start flags; NaN fails too
            raise ValueError("dones: expected 0 or 1 (1 where a new episode starts), got other values")
        self.validate_state(state0, batch)
        # Encoder over all L·B steps at once (cleanrl's ppo_atari_lstm, habitat-baselines): only the
        # parts that read the recurrent state — the temporal scan's memory and the LSTM — loop over t.
        keep = 1.0 - dones.to(state0.lstm_h.dtype)  # (L, B): state × (1 − done[t]) before step t
        flat = {k: obs_seq[k].reshape(length * batch, *obs_seq[k].shape[2:]) for k in OBS_KEYS}  # (L·B, ...)
        one_hot = F.one_hot(actions, self.config.num_actions).to(state0.prev_action.dtype)  # (L, B, A)
        prev = torch.cat([state0.prev_action.unsqueeze(0), one_hot[:-1]], 0) * keep.unsqueeze(-1)  # (L, B, A)
        memory, valid, conv, ssm = state0.memory, state0.memory_valid, state0.scan_conv, state0.scan_ssm
        attended = None
        if self.config.graph:
            target = flat["target"]
            x = self.spatial(self.text_embeddings, flat["det_features"], flat["det_boxes"], flat["det_scores"], target)
            x = x.view(length, batch, *x.shape[1:])  # X_t for every step: (L, B, N, d)
            query = self.text_embeddings.index_select(0, target)  # e_{i*} of every step: (L·B, k)
            memory, valid, conv, ssm, attended = self._temporal_sequence(x, keep, memory, valid, conv, ssm, query)  # H (L·B, N, d)
        prev_view = state0.prev_view
        if self.config.view_change:  # each step's view against the step before's (0 after a reset)
            views = flat["resnet"].mean(1).flatten(1).view(length, batch, -1)  # (L, B, 49)
            before = torch.cat([state0.prev_view.unsqueeze(0), views[:-1]], 0) * keep.unsqueeze(-1)
            prev = torch.cat([prev, relative_change(views, before)], -1)  # (L, B, A + 1)
            prev_view = views[-1]
        z = self.fusion(flat["resnet"], prev.reshape(length * batch, -1), attended).view(length, batch, -1)  # (L, B, 3136)
        out, h, c = self._lstm_sequence(z, keep, state0.lstm_h.transpose(0, 1), state0.lstm_c.transpose(0, 1))
        logits = self.actor(out)  # (L, B, A)
        values = self.critic(out).squeeze(-1)  # (L, B)
        final = PolicyState(h.transpose(0, 1), c.transpose(0, 1), memory, valid, conv, ssm, one_hot[-1], prev_view)
        if features:
            return logits, values, final, out
        return logits, values, final

    def forward_sequence_steps(
        self, obs_seq: dict[str, Tensor], actions: Tensor, dones: Tensor, state0: PolicyState
    ) -> tuple[Tensor, Tensor, PolicyState]:
        """``forward_sequence`` as the literal loop of reset, ``step``, ``with_action`` (the
        reference it is tested against, and the old training replay in scripts/bench_train.py)."""
        validate_obs(obs_seq, self.num_nodes, lead=2)
        self.validate_state(state0, obs_seq["target"].shape[1])
        state = state0
        logits, values = [], []
        for t in range(obs_seq["target"].shape[0]):
            state = state.reset(dones[t])
            logit_t, value_t, state = self.step({k: obs_seq[k][t] for k in OBS_KEYS}, state)
            state = state.with_action(actions[t])
            logits.append(logit_t)
            values.append(value_t)
        return torch.stack(logits), torch.stack(values), state

    def _lstm_sequence(self, z: Tensor, keep: Optional[Tensor], h: Tensor, c: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """``self.lstm`` over z (L, B, in) with the state × keep[t] (L, B) before step t (None: no
        resets); h, c (layers, B, H). Returns out (L, B, H) and the final h, c (layers, B, H).

        The cell written out with nn.LSTM's weights (gates i, f, g, o), layer by layer, so each
        layer's input product runs once for all L·B steps and only h @ W_hhᵀ loops. *Why*: the
        resets force one nn.LSTM call per step, and its per-step oneDNN call took 40 ms forward +
        backward at the quickstart's L = B = 16 against 10 ms for this, and 1.2 s against 72 ms at
        paper size (3136 → 512 × 2, B = 4); even one eager step at paper size took 5–6 ms in
        nn.LSTM against 1–2 ms here (docs/training.md, *Throughput*). Only the traced ``step``
        keeps nn.LSTM (one ONNX LSTM node); the two agree to float rounding (tests/models/test_policy.py)."""
        lstm, hidden = self.lstm, self.lstm.hidden_size
        x, hs, cs = z, [], []
        for layer in range(lstm.num_layers):
            w_hh = getattr(lstm, f"weight_hh_l{layer}")
            bias = getattr(lstm, f"bias_ih_l{layer}") + getattr(lstm, f"bias_hh_l{layer}")
            gates_x = F.linear(x, getattr(lstm, f"weight_ih_l{layer}"), bias)  # (L, B, 4H)
            h_l, c_l, outs = h[layer], c[layer], []
            for t in range(x.shape[0]):
                if keep is not None:
                    k = keep[t].unsqueeze(-1)  # (B, 1)
                    h_l, c_l = h_l * k, c_l * k
                gates = torch.addmm(gates_x[t], h_l, w_hh.t())  # (B, 4H)
                sig = torch.sigmoid(gates)
                c_l = sig[:, hidden:2 * hidden] * c_l + sig[:, :hidden] * torch.tanh(gates[:, 2 * hidden:3 * hidden])
                h_l = sig[:, 3 * hidden:] * torch.tanh(c_l)
                outs.append(h_l)
            x = torch.stack(outs)  # (L, B, H): the next layer's input
            hs.append(h_l)
            cs.append(c_l)
        return x, torch.stack(hs), torch.stack(cs)

    def _temporal_sequence(self, x: Tensor, keep: Tensor, memory: Tensor, valid: Tensor, conv: Tensor, ssm: Tensor,
                           query: Tensor):
        """The temporal scan and the target attention over a rollout: x (L, B, N, d), keep (L, B),
        query (L·B, k) the target embedding of every step. Returns the final (memory, valid, conv,
        ssm) and H (L·B, N, d) of every step. ``stream`` scans every track over all L steps first
        (``TemporalScan.scan_stream``, resets from keep); then, as without the temporal scan
        (``raw``), every step's memory is a window of one sequence — memory0's slots followed by
        the L pushed values — which the attention reads in place (``fifo_windows``,
        ``TargetAttention.forward_windows``). ``window`` pushes in a loop and rescans every step's
        window in one batched scan afterwards (the windows are independent given the memory);
        ``write_back`` steps the module."""
        length = keep.shape[0]
        temporal = self.temporal
        mode = temporal.config.memory_mode if temporal.config.temporal_scan else "raw"
        if mode == "stream":
            x, conv, ssm = temporal.scan_stream(x, keep, conv, ssm)
        if mode in ("stream", "raw"):
            seq = torch.cat([memory, x.permute(1, 2, 0, 3)], 2)  # (B, N, T + L, d)
            slot_valid = fifo_windows(keep, valid, memory.shape[2])  # (L, B, T + L)
            attended = self.attention.forward_windows(query, seq, slot_valid)
            valid = slot_valid[-1, :, length:].to(valid.dtype)  # the memory after the last push: (B, T)
            memory = seq[:, :, length:] * valid[:, None, :, None]  # unfilled slots 0, as reset_rows leaves them
            return memory, valid, conv, ssm, attended
        reads, valids = [], []
        for t in range(length):
            if mode == "window":
                memory, valid = (reset_rows(x_, keep[t]) for x_ in (memory, valid))
                memory, valid = push(memory, valid, x[t])
                read = memory
            else:
                memory, valid, conv, ssm = (reset_rows(x_, keep[t]) for x_ in (memory, valid, conv, ssm))
                read, memory, valid, conv, ssm = temporal(x[t], memory, valid, conv, ssm)
            reads.append(read)
            valids.append(valid)
        read = torch.stack(reads).flatten(0, 1)  # (L·B, N, T, d)
        read_valid = torch.stack(valids).flatten(0, 1)  # (L·B, T)
        if mode == "window":
            read = temporal.scan(read, read_valid)
        return memory, valid, conv, ssm, self.attention(query, read, read_valid)

    # -- convenience for rollouts / evaluation ----------------------------------------------------
    def act(self, obs: dict[str, Tensor], state: PolicyState, deterministic: bool = False,
            generator: Optional[torch.Generator] = None) -> tuple[Tensor, Tensor, Tensor, PolicyState]:
        """Validate, step, choose an action. Returns (action (B,), logits, value, state with the action)."""
        validate_obs(obs, self.num_nodes)
        self.validate_state(state, obs["target"].shape[0])
        logits, value, state = self.step(obs, state)
        if deterministic:
            action = logits.argmax(-1)
        else:
            action = torch.multinomial(F.softmax(logits, -1), 1, generator=generator).squeeze(-1)
        return action, logits, value, state.with_action(action)
