"""``step`` is exportable: ONNX (TorchScript exporter, fastest here) == PyTorch over an episode.

The real exporter lives in export/; this only guards the model side of the contract (pure step, no
value-dependent branches, state in == state out) so a model change that breaks tracing fails here.
"""

import warnings

import numpy as np
import pytest
import torch

from gmn.models.config import ModelConfig
from gmn.models.policy import OBS_KEYS, GraphMambaNavPolicy
from gmn.models.state import PolicyState
from model_inputs import N, make_obs, random_vocabulary

ort = pytest.importorskip("onnxruntime")


class StepGraph(torch.nn.Module):
    def __init__(self, policy, names):
        super().__init__()
        self.policy, self.names = policy, names

    def forward(self, *inputs):
        obs = dict(zip(OBS_KEYS, inputs[: len(OBS_KEYS)]))
        state = PolicyState.from_dict(dict(zip(self.names, inputs[len(OBS_KEYS):])), self.policy.config, N)
        logits, value, new = self.policy.step(obs, state)
        return (logits, value, *new.to_dict().values())


@pytest.mark.parametrize("mode", ["window", "stream"])
def test_onnx_step_matches_pytorch_over_an_episode(tmp_path, mode):
    e, a = random_vocabulary()
    torch.manual_seed(0)
    policy = GraphMambaNavPolicy(ModelConfig(d_model=32, lstm_hidden=64, memory_length=4, memory_mode=mode), e, a).eval()
    state = policy.initial_state(1)
    names = list(state.to_dict())
    example = tuple(make_obs((1,))[k] for k in OBS_KEYS) + tuple(state.to_dict().values())
    path = tmp_path / "step.onnx"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(StepGraph(policy, names), example, str(path), dynamo=False,
                          input_names=list(OBS_KEYS) + [f"state_in.{n}" for n in names],
                          output_names=["logits", "value"] + [f"state_out.{n}" for n in names])
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    session = ort.InferenceSession(str(path), options)
    onnx_state = {n: t.numpy() for n, t in state.to_dict().items()}
    for t in range(7):  # > T: the FIFO wraps
        obs = make_obs((1,), seed=t)
        feed = {k: obs[k].numpy() for k in OBS_KEYS} | {f"state_in.{n}": v for n, v in onnx_state.items()}
        out = dict(zip([o.name for o in session.get_outputs()], session.run(None, feed)))
        with torch.no_grad():
            logits, _, state = policy.step(obs, state)
        np.testing.assert_allclose(out["logits"], logits.numpy(), atol=1e-4)
        action = logits.argmax(-1)
        assert int(np.argmax(out["logits"])) == int(action)
        state = state.with_action(action)
        onnx_state = {n: out[f"state_out.{n}"] for n in names if n != "prev_action"}
        onnx_state["prev_action"] = np.eye(6, dtype=np.float32)[[int(action)]]
        onnx_state = {n: onnx_state[n] for n in names}
