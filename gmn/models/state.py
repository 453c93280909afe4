"""The ONE recurrent-state definition of the policy (docs/DESIGN.md, "Recurrent state").

``PolicyState`` is a NamedTuple of tensors, every one **batch-first**, so one convention serves
all of them: an episode start multiplies the state by ``1 - done`` (``reset``), rollout storage
slices ``[:, env]`` / ``index(idx)`` uniformly, and the zero state is the initial state.

==============  ==================================  ===========================================
field           shape                               meaning
==============  ==================================  ===========================================
lstm_h          (B, lstm_layers, H)                 LSTM hidden state (nn.LSTM's (layers, B, H)
lstm_c          (B, lstm_layers, H)                 transposed inside ``step``)
memory          (B, N, T, d)                        FIFO memory M, track-major, oldest slot first
memory_valid    (B, T) float                        1 = filled slot
scan_conv       (B, L_t, N, d_conv - 1, d_inner)    ``stream``: per-track Mamba conv states
scan_ssm        (B, L_t, N, d_state, d_inner)       ``stream``: per-track Mamba SSM states
prev_action     (B, num_actions) float              one-hot of the previous action, 0 = none
prev_view       (B, 49)                             ``view_change``: the previous frame's ResNet
                                                    map averaged over channels, 0 = none
==============  ==================================  ===========================================

A field a configuration does not use keeps its place in the tuple with a size-0 dimension
(``memory`` without the graph: T = 0; ``scan_*`` outside ``stream``: L_t = 0; ``prev_view``
without ``view_change``: 0 cells) and is *omitted*
from ``state_spec``, which lists only the tensors that really flow; exporters and the edge
runtime read ``state_spec`` and rebuild the full tuple with ``PolicyState.from_dict``.
"""

from __future__ import annotations

from typing import NamedTuple, Optional

import torch
from torch import Tensor

from gmn.models.config import ModelConfig
from gmn.observation import RESNET_CELLS

FIELDS = ("lstm_h", "lstm_c", "memory", "memory_valid", "scan_conv", "scan_ssm", "prev_action", "prev_view")


class StateField(NamedTuple):
    """One entry of ``state_spec``."""

    name: str
    shape: tuple[int, ...]
    dtype: torch.dtype
    initial: float  # every element of the initial state has this value


def _num_nodes(config: ModelConfig, num_nodes: Optional[int]) -> int:
    if num_nodes is not None:
        return num_nodes
    from gmn.data.vocabulary import load_vocabulary

    return len(load_vocabulary(config.vocabulary))


def field_shapes(config: ModelConfig, batch_size: int, num_nodes: Optional[int] = None) -> dict[str, tuple[int, ...]]:
    """Shapes of every field (size 0 where the configuration does not use it).

    ``num_nodes`` defaults to the size of ``config.vocabulary``.
    """
    c = config
    num_nodes = _num_nodes(c, num_nodes)
    d_inner = c.expand * c.d_model
    memory_slots = c.memory_length if c.graph else 0
    scan_layers = c.temporal_layers if (c.graph and c.temporal_scan and c.memory_mode == "stream") else 0
    return {
        "lstm_h": (batch_size, c.lstm_layers, c.lstm_hidden),
        "lstm_c": (batch_size, c.lstm_layers, c.lstm_hidden),
        "memory": (batch_size, num_nodes, memory_slots, c.d_model),
        "memory_valid": (batch_size, memory_slots),
        "scan_conv": (batch_size, scan_layers, num_nodes, c.d_conv - 1, d_inner),
        "scan_ssm": (batch_size, scan_layers, num_nodes, c.d_state, d_inner),
        "prev_action": (batch_size, c.num_actions),
        "prev_view": (batch_size, RESNET_CELLS if c.view_change else 0),
    }


def state_spec(config: ModelConfig, batch_size: int, num_nodes: Optional[int] = None) -> list[StateField]:
    """Ordered (name, shape, dtype, initial value) of the state tensors this configuration uses.

    ONNX exporters name them ``state_in.<name>`` / ``state_out.<name>``; ``prev_action``'s next
    value is not produced by ``step``: the runtime writes the one-hot of the chosen action.
    """
    shapes = field_shapes(config, batch_size, num_nodes)
    return [StateField(name, shapes[name], torch.float32, 0.0) for name in FIELDS if 0 not in shapes[name][1:]]


def reset_rows(t: Tensor, keep: Tensor) -> Tensor:
    """t (B, ...) × keep (B,) broadcast over the trailing dims: the one episode-start rule."""
    return t * keep.view(-1, *([1] * (t.dim() - 1)))


class PolicyState(NamedTuple):
    """Recurrent state of ``GraphMambaNavPolicy`` (see the module docstring for shapes)."""

    lstm_h: Tensor
    lstm_c: Tensor
    memory: Tensor
    memory_valid: Tensor
    scan_conv: Tensor
    scan_ssm: Tensor
    prev_action: Tensor
    prev_view: Tensor

    @classmethod
    def zeros(cls, config: ModelConfig, batch_size: int, num_nodes: Optional[int] = None, device=None) -> "PolicyState":
        """The initial state: everything zero (LSTM zero, memory empty, no previous action)."""
        shapes = field_shapes(config, batch_size, num_nodes)
        return cls(*(torch.zeros(shapes[name], device=device) for name in FIELDS))

    @classmethod
    def from_dict(cls, tensors: dict[str, Tensor], config: ModelConfig, num_nodes: Optional[int] = None) -> "PolicyState":
        """Rebuild the tuple from the ``state_spec`` tensors; omitted fields become size-0 zeros."""
        batch = tensors["lstm_h"].shape[0]
        ref = tensors["lstm_h"]
        shapes = field_shapes(config, batch, num_nodes)
        return cls(*(tensors[name] if name in tensors else ref.new_zeros(shapes[name]) for name in FIELDS))

    def to_dict(self) -> dict[str, Tensor]:
        """The ``state_spec`` tensors by name, in spec order (the fields without a size-0 dim)."""
        return {name: t for name, t in zip(FIELDS, self) if 0 not in t.shape[1:]}

    def reset(self, done: Tensor) -> "PolicyState":
        """state · (1 - done) per batch row; done (B,) float or bool, 1 = a new episode starts. Pure.

        With no row starting it returns ``self``: bitwise what the multiply by 1 gives, without
        rewriting every field at every rollout step (docs/training.md, *Throughput*)."""
        if not bool(done.any()):
            return self
        keep = 1.0 - done.to(self.lstm_h.dtype)
        return PolicyState(*(reset_rows(t, keep) for t in self))

    def with_action(self, action: Tensor) -> "PolicyState":
        """New state whose prev_action is the one-hot of action (B,) int64. Pure."""
        num_actions = self.prev_action.shape[-1]
        one_hot = (action.unsqueeze(-1) == torch.arange(num_actions, device=action.device)).to(self.prev_action.dtype)
        return self._replace(prev_action=one_hot)

    def index(self, idx) -> "PolicyState":
        """Select batch rows (an int tensor, slice or bool mask) from every field."""
        return PolicyState(*(t[idx] for t in self))

    def clone(self) -> "PolicyState":
        """A copy that later in-place writes to the original do not reach."""
        return PolicyState(*(t.clone() for t in self))
