"""onnxruntime session settings of the robot loop: no busy-waiting between calls unless asked for,
and the setting changes no output (docs/edge_runtime.md, *Latency*)."""

from __future__ import annotations

import numpy as np
import pytest

from gmn_edge import cli
from gmn_edge.faults import EXIT_DONE, EXIT_STEP_LIMIT
from gmn_edge.model import EdgeModel, make_session

SPIN = "session.intra_op.allow_spinning"


def _spin_entries(model: EdgeModel) -> dict[str, str]:
    sessions = {"policy": model.policy.session, "resnet": model.resnet, "detector": model.detector}
    return {name: s.get_session_options().get_session_config_entry(SPIN) for name, s in sessions.items()}


def test_make_session_does_not_spin_unless_asked(model_dir):
    path = model_dir / "policy.onnx"
    assert make_session(path, 2).get_session_options().get_session_config_entry(SPIN) == "0"
    assert make_session(path, 2, spinning=True).get_session_options().get_session_config_entry(SPIN) == "1"


def test_every_session_of_a_model_folder_follows_the_setting(model_dir):
    assert set(_spin_entries(EdgeModel(model_dir, threads=2)).values()) == {"0"}
    assert set(_spin_entries(EdgeModel(model_dir, threads=2, spinning=True)).values()) == {"1"}


def test_spinning_changes_no_output(model_dir):
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (3, 64, 64, 3), dtype=np.uint8)
    outs = []
    for spinning in (False, True):
        edge = EdgeModel(model_dir, threads=2, spinning=spinning)
        state = edge.policy.initial_state(1)
        target = np.array([edge.target_index("Fridge")])
        logits_seq = []
        for frame in frames:
            obs = edge.perceive(frame)
            obs["target"] = target
            logits, _, state = edge.policy.step(obs, state)
            logits_seq.append(logits)
        outs.append(np.concatenate(logits_seq))
    np.testing.assert_array_equal(outs[0], outs[1])


@pytest.mark.parametrize("extra,expected", [((), False), (("--spin",), True)])
def test_gmn_edge_run_passes_spin_through(model_dir, frames_dir, capsys, monkeypatch, extra, expected):
    import gmn_edge.model as model_module

    seen = []
    real = model_module.EdgeModel

    def recording(*args, **kwargs):
        seen.append(kwargs.get("spinning"))
        return real(*args, **kwargs)

    monkeypatch.setattr(model_module, "EdgeModel", recording)
    code = cli.main(["run", "--model", str(model_dir), "--camera", str(frames_dir), "--target", "Fridge",
                     "--quiet", "--threads", "2", "--max-steps", "3", *extra])
    capsys.readouterr()
    assert code in (EXIT_DONE, EXIT_STEP_LIMIT) and seen == [expected]
