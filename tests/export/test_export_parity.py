"""`gmn export`: ONNX policy == PyTorch over episodes with resets in every memory mode, at two batch
sizes; the verifier catches a wrong model; single-file output."""

from __future__ import annotations

import json

import numpy as np
import pytest

import torch

from gmn.export.onnx_export import QUANTIZED_ATOL, QUANTIZED_MIN_ACTION_AGREEMENT, QUANTIZED_RTOL, export
from gmn.export.verify import ParityError, synthetic_observations, verify_policy
from gmn.models.policy import OBS_KEYS
from gmn.models.checkpoint import load_policy_from_checkpoint


@pytest.mark.parametrize("mode", ["window", "write_back", "stream", "stream_view_change"])
def test_policy_parity_over_an_episode_with_resets(tmp_path, checkpoints, mode):
    sidecar = export(str(checkpoints[mode]), str(tmp_path), resnet=False)
    v = sidecar["verification"]["policy"]
    assert v["batch_sizes"] == [1, 2] and v["max_abs_logit_diff"] <= 1e-4
    assert v["steps"] > sidecar["model_config"]["memory_length"]  # the FIFO wraps before the reset
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gmn_model.json", "policy.onnx"]  # single file

    # Independently of the verifier: batch 3, ONNX state fed back, a reset of row 1 mid-episode.
    import onnxruntime as ort

    policy, _ = load_policy_from_checkpoint(checkpoints[mode])
    session = ort.InferenceSession(str(tmp_path / "policy.onnx"), providers=["CPUExecutionProvider"])
    entries = sidecar["state"]
    state = policy.initial_state(3)
    onnx_state = {s["name"]: np.zeros([3, *s["shape"][1:]], np.float32) for s in entries}
    names = [o.name for o in session.get_outputs()]
    actions_seen = set()
    for t, obs in enumerate(synthetic_observations(policy.num_nodes, 9, 3, seed=11)):
        if t == 5:
            done = torch.tensor([0.0, 1.0, 0.0])
            state = state.reset(done)
            for s in entries:
                onnx_state[s["name"]][1] = 0.0
        with torch.no_grad():
            logits, value, state = policy.step({k: torch.from_numpy(obs[k]) for k in OBS_KEYS}, state)
        out = dict(zip(names, session.run(None, {**obs, **{s["input"]: onnx_state[s["name"]] for s in entries}})))
        np.testing.assert_allclose(out["logits"], logits.numpy(), atol=1e-4)
        np.testing.assert_allclose(out["value"], value.numpy(), atol=1e-4)
        action = logits.argmax(-1)
        assert out["logits"].argmax(-1).tolist() == action.tolist()
        actions_seen.update(action.tolist())
        state = state.with_action(action)
        for s in entries:
            onnx_state[s["name"]] = (out[s["output"]] if s["update"] == "output"
                                     else np.eye(6, dtype=np.float32)[action.numpy()])
    assert len(actions_seen) > 1  # prev_action feedback was exercised with different actions


def test_verifier_rejects_a_model_that_differs(tmp_path, checkpoints):
    sidecar = export(str(checkpoints["stream"]), str(tmp_path), resnet=False, verify=False)
    policy, _ = load_policy_from_checkpoint(checkpoints["stream"])
    with torch.no_grad():
        policy.actor.bias.add_(torch.tensor([0.0, 0.0, 0.0, 0.0, 0.0, 0.01]))  # PyTorch side drifts by 1e-2
    with pytest.raises(ParityError, match="logit diff"):
        verify_policy(policy, str(tmp_path / "policy.onnx"), sidecar["state"])


def test_state_inputs_and_outputs_come_from_state_spec(tmp_path, checkpoints):
    from gmn.models.state import state_spec

    sidecar = export(str(checkpoints["stream"]), str(tmp_path), resnet=False, verify=False)
    policy, _ = load_policy_from_checkpoint(checkpoints["stream"])
    spec = state_spec(policy.config, 1, policy.num_nodes)
    assert [s["name"] for s in sidecar["state"]] == [s.name for s in spec]
    assert {"scan_conv", "scan_ssm", "memory", "lstm_h", "lstm_c", "prev_action"} <= {s["name"] for s in sidecar["state"]}
    for s, f in zip(sidecar["state"], spec):
        assert s["shape"] == ["B", *f.shape[1:]] and s["initial"] == f.initial
    inputs = {io["name"]: io for io in sidecar["models"]["policy"]["inputs"]}
    outputs = {io["name"] for io in sidecar["models"]["policy"]["outputs"]}
    assert list(inputs)[:5] == list(OBS_KEYS) and inputs["target"]["dtype"] == "int64"
    # the sidecar's observation list: gmn.observation's spec, batched, equal to the graph's inputs
    from gmn.observation import observation_spec

    obs_spec = observation_spec(policy.num_nodes)
    assert [(o["name"], o["shape"], o["dtype"]) for o in sidecar["observation"]] == [
        (k, ["B", *shape], dtype.name) for k, (shape, dtype) in obs_spec.items()]
    assert all({k: o[k] for k in ("name", "shape", "dtype")} == inputs[o["name"]] for o in sidecar["observation"])
    assert "state_in.prev_action" in inputs and "state_out.prev_action" not in outputs  # runtime writes it
    assert outputs == {"logits", "value"} | {f"state_out.{f.name}" for f in spec if f.name != "prev_action"}


def test_bad_checkpoint_path_is_a_value_error(tmp_path):
    with pytest.raises(ValueError, match="ckpt="):
        export(str(tmp_path / "missing.ckpt"), str(tmp_path / "out"))


def test_gmn_export_command_line(tmp_path, checkpoints):
    from gmn.cli import main

    main(["export", "--ckpt", str(checkpoints["window"]), "--out", str(tmp_path), "--resnet", "false"])
    sidecar = json.loads((tmp_path / "gmn_model.json").read_text())
    assert sidecar["model_config"]["memory_mode"] == "window" and sidecar["verification"]["policy"]["batch_sizes"] == [1, 2]


def test_failed_verification_keeps_the_previous_export(tmp_path, checkpoints, monkeypatch):
    export(str(checkpoints["stream"]), str(tmp_path), resnet=False, verify=False)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def disagree(*args, **kwargs):
        raise ParityError("simulated disagreement")

    monkeypatch.setattr("gmn.export.verify.verify_policy", disagree)
    with pytest.raises(ParityError):
        export(str(checkpoints["window"]), str(tmp_path), resnet=False)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # the good export, untouched
    assert not [p for p in tmp_path.parent.iterdir() if p.name.startswith(f".{tmp_path.name}.export-")]


def _int8_weights(path) -> list[np.ndarray]:
    import onnx
    from onnx import numpy_helper

    return [numpy_helper.to_array(t) for t in onnx.load(str(path)).graph.initializer if t.data_type == onnx.TensorProto.INT8]


@pytest.mark.parametrize("mode", ["lstm", "all"])
def test_int8_export_is_smaller_close_and_runs_in_the_edge_runtime(tmp_path, checkpoints, mode):
    import onnx

    from gmn_edge.model import EdgeModel

    fp32 = export(str(checkpoints["stream"]), str(tmp_path / "fp32"), resnet=False, verify=False)
    sidecar = export(str(checkpoints["stream"]), str(tmp_path / "int8"), resnet=False, quantize=mode)
    entry = sidecar["models"]["policy"]
    assert entry["quantization"]["mode"] == mode and fp32["models"]["policy"]["quantization"] is None
    ops = {n.op_type for n in onnx.load(str(tmp_path / "int8" / "policy.onnx")).graph.node}
    assert "DynamicQuantizeLSTM" in ops and "LSTM" not in ops
    assert bool(ops & {"DynamicQuantizeMatMul", "MatMulInteger"}) == (mode == "all")
    assert entry["bytes"] < fp32["models"]["policy"]["bytes"]
    # 7-bit weights by default (reduce_range): exact u8s8 products on x86 without VNNI too
    assert entry["quantization"]["reduce_range"] is True and "7-bit" in entry["quantization"]["weights"]
    weights = _int8_weights(tmp_path / "int8" / "policy.onnx")
    assert weights and max(int(np.abs(w.astype(np.int16)).max()) for w in weights) <= 64
    v = sidecar["verification"]["policy"]
    assert (v["atol"], v["rtol"]) == (QUANTIZED_ATOL, QUANTIZED_RTOL) and v["max_abs_logit_diff"] > 1e-4  # not fp32
    assert v["min_action_agreement"] == QUANTIZED_MIN_ACTION_AGREEMENT
    assert v["actions_total"] == 3 * v["steps"] and v["actions_agree"] >= 0.9 * v["actions_total"]
    # same IO contract as the float32 export: the runtime runs it unchanged
    assert entry["inputs"] == fp32["models"]["policy"]["inputs"] and entry["outputs"] == fp32["models"]["policy"]["outputs"]
    edge = EdgeModel(str(tmp_path / "int8"), perception=False)
    obs = synthetic_observations(22, 1, 1)[0]
    logits, value, _ = edge.policy.step(obs, edge.policy.initial_state(1))
    assert logits.shape == (1, 6) and np.isfinite(logits).all()


def test_full_range_int8_uses_8_bits_and_the_runtime_warns_where_it_saturates(tmp_path, checkpoints, monkeypatch):
    from gmn_edge.model import EdgeModel

    sidecar = export(str(checkpoints["stream"]), str(tmp_path), resnet=False, quantize="lstm",
                     int8_reduce_range=False, verify=False)
    q = sidecar["models"]["policy"]["quantization"]
    assert q["reduce_range"] is False and "full 8-bit" in q["weights"]
    assert max(int(np.abs(w.astype(np.int16)).max()) for w in _int8_weights(tmp_path / "policy.onnx")) > 64
    from gmn_edge.model import int8_saturates_here

    logs: list[str] = []
    edge = EdgeModel(str(tmp_path), perception=False, log=logs.append)  # warns at start on this host iff it saturates
    assert sum("8-bit" in m for m in logs) == int(int8_saturates_here())
    logs.clear()
    import gmn_edge.model

    monkeypatch.setattr(gmn_edge.model, "int8_saturates_here", lambda: False)
    edge._check_int8(sidecar["models"])
    assert not logs
    monkeypatch.setattr(gmn_edge.model, "int8_saturates_here", lambda: True)
    edge._check_int8(sidecar["models"])
    assert len(logs) == 1 and "policy" in logs[0] and "--int8_reduce_range true" in logs[0]


def test_too_few_agreeing_actions_fail_the_verification(tmp_path, checkpoints):
    """The int8 check's action-agreement floor (here set above 100 % so that even float32 misses it)."""
    sidecar = export(str(checkpoints["stream"]), str(tmp_path), resnet=False, verify=False)
    policy, _ = load_policy_from_checkpoint(str(checkpoints["stream"]))
    with pytest.raises(ParityError, match=r"greedy actions agree on (\d+)/\1 steps, fewer than 101%"):
        verify_policy(policy.eval(), str(tmp_path / "policy.onnx"), sidecar["state"], min_action_agreement=1.01)


def test_int8_saturates_here_reads_the_cpu_flags(tmp_path, monkeypatch):
    import platform

    from gmn_edge.model import int8_saturates_here

    monkeypatch.setattr(platform, "machine", lambda: "x86_64")
    for flags, expected in [("fpu avx2 fma", True), ("fpu avx2 avx512f avx512_vnni", False), ("avx2 avx_vnni", False)]:
        (tmp_path / "cpuinfo").write_text(f"processor : 0\nflags\t\t: {flags}\n")
        assert int8_saturates_here(tmp_path / "cpuinfo") is expected
    assert int8_saturates_here(tmp_path / "missing") is False  # unknown: no warning
    monkeypatch.setattr(platform, "machine", lambda: "aarch64")
    (tmp_path / "cpuinfo").write_text("flags : fp asimd\n")
    assert int8_saturates_here(tmp_path / "cpuinfo") is False


def test_unknown_quantize_mode_is_a_value_error(tmp_path, checkpoints):
    with pytest.raises(ValueError, match="quantize='fp16'"):
        export(str(checkpoints["stream"]), str(tmp_path), resnet=False, quantize="fp16")
    assert not (tmp_path / "gmn_model.json").exists()


def test_no_graph_baseline_exports_and_runs_in_the_edge_runtime(tmp_path):
    """Table IV row 1 (V + action only): the exporter drops the detection inputs the graph never reads."""
    from gmn_edge.model import EdgeModel
    from gmn_export_helpers import save_checkpoint, tiny_config

    ckpt = save_checkpoint(tmp_path / "baseline.ckpt", tiny_config(graph=False))
    sidecar = export(str(ckpt), str(tmp_path / "out"), resnet=False)
    assert sidecar["verification"]["policy"]["max_abs_logit_diff"] <= 1e-4
    assert [i["name"] for i in sidecar["models"]["policy"]["inputs"]][0] == "resnet"
    assert sidecar["observation"] == [{"name": "resnet", "shape": ["B", 512, 7, 7], "dtype": "float32",
                                       "source": "resnet:feature_map"}]  # what the runtime feeds
    assert {s["name"] for s in sidecar["state"]} == {"lstm_h", "lstm_c", "prev_action"}
    runner = EdgeModel(str(tmp_path / "out"), perception=False).policy
    obs = synthetic_observations(22, 1, 1)[0]  # the runtime still hands every observation key
    logits, _, state = runner.step(obs, runner.initial_state(1))
    assert logits.shape == (1, 6) and set(state) == {"lstm_h", "lstm_c", "prev_action"}


def test_view_change_state_flows_through_the_export_and_the_edge_runtime(tmp_path, checkpoints):
    """``prev_view`` is one more state_in / state_out pair the runtime feeds back like the LSTM's;
    a repeated frame then gives the torch policy's logits in the runtime too."""
    from gmn_edge.model import EdgeModel

    sidecar = export(str(checkpoints["stream_view_change"]), str(tmp_path), resnet=False)
    entry = {s["name"]: s for s in sidecar["state"]}["prev_view"]
    assert entry["shape"][1:] == [49] and entry["update"] == "output"
    policy, _ = load_policy_from_checkpoint(checkpoints["stream_view_change"])
    runner = EdgeModel(str(tmp_path), perception=False).policy
    obs = synthetic_observations(policy.num_nodes, 1, 1, seed=3)[0]
    state, rstate = policy.initial_state(1), runner.initial_state(1)
    for _ in range(3):  # the same frame three times: a MoveAhead into a wall
        with torch.no_grad():
            logits, _, state = policy.step({k: torch.from_numpy(obs[k]) for k in OBS_KEYS}, state)
        rlogits, _, rstate = runner.step(obs, rstate)
        np.testing.assert_allclose(rlogits, logits.numpy(), atol=1e-4)
        np.testing.assert_allclose(rstate["prev_view"], state.prev_view.numpy(), atol=1e-5)
        state = state.with_action(torch.tensor([0]))
        rstate["prev_action"] = np.eye(6, dtype=np.float32)[[0]]
