"""A model folder that does not match its sidecar is refused at start (exit 2), before any command."""

from __future__ import annotations

import json
import shutil

import pytest

from gmn_edge.cli import main
from gmn_edge.faults import EXIT_REFUSED, ModelMismatch
from gmn_edge.model import EdgeModel


@pytest.fixture
def copy_model(tmp_path, model_dir):
    def make():
        dst = tmp_path / "model"
        shutil.copytree(model_dir, dst)
        return dst

    return make


def run(model, frames_dir, capsys, *extra):
    code = main(["run", "--model", str(model), "--camera", str(frames_dir), "--target", "Fridge", "--quiet", *extra])
    out = capsys.readouterr()
    return code, out


def edit_sidecar(path, fn):
    sc = json.loads((path / "gmn_model.json").read_text())
    fn(sc)
    (path / "gmn_model.json").write_text(json.dumps(sc))


def test_swapped_policy_file_is_refused(copy_model, policy_dirs, frames_dir, capsys):
    m = copy_model()
    shutil.copy(policy_dirs["window"] / "policy.onnx", m / "policy.onnx")  # another model's file
    code, out = run(m, frames_dir, capsys)
    assert code == EXIT_REFUSED and out.out == ""  # nothing was sent to the actuator
    assert "refused to start" in out.err and "SHA-256" in out.err


def test_sidecar_shape_that_the_graph_does_not_have_is_refused(copy_model):
    m = copy_model()
    edit_sidecar(m, lambda sc: sc["models"]["policy"]["inputs"][1]["shape"].__setitem__(1, 21))
    with pytest.raises(ModelMismatch, match="det_features.*shape"):
        EdgeModel(m, check_digest=False)


def test_sidecar_state_not_in_the_graph_is_refused(copy_model):
    m = copy_model()
    edit_sidecar(m, lambda sc: sc["state"][0].__setitem__("input", "state_in.nonexistent"))
    with pytest.raises(ModelMismatch, match="state 'lstm_h'"):
        EdgeModel(m)


def test_other_schema_version_is_refused(copy_model, frames_dir, capsys):
    m = copy_model()
    edit_sidecar(m, lambda sc: sc.__setitem__("schema_version", 99))
    code, out = run(m, frames_dir, capsys)
    assert code == EXIT_REFUSED and "schema_version=99" in out.err


def test_missing_file_unknown_target_and_missing_detector_are_refused(copy_model, frames_dir, capsys):
    m = copy_model()
    code, out = main(["run", "--model", str(m), "--camera", str(frames_dir), "--target", "Dragon"]), capsys.readouterr()
    assert code == EXIT_REFUSED and "'Dragon' is not in the model's vocabulary" in out.err
    (m / "detector.onnx").unlink()
    code, out = run(m, frames_dir, capsys)
    assert code == EXIT_REFUSED and "detector.onnx" in out.err
    edit_sidecar(m, lambda sc: sc["models"].pop("detector"))
    code, out = run(m, frames_dir, capsys, "--max-steps", "1")
    assert code == EXIT_REFUSED and "--no-detector" in out.err
    code, out = run(m, frames_dir, capsys, "--max-steps", "1", "--no-detector")
    assert code in (0, 1) and json.loads(out.out.splitlines()[-1])["action"] == "Stop"
    code, out = run(tmp := m.parent / "nothing", frames_dir, capsys)
    assert code == EXIT_REFUSED and "gmn_model.json" in out.err and not tmp.exists()


def test_policy_feeds_the_observation_inputs_the_sidecar_lists(copy_model):
    m = copy_model()
    sc = json.loads((m / "gmn_model.json").read_text())
    assert sc["schema_version"] == 2
    listed = [o["name"] for o in sc["observation"]]
    assert listed == ["resnet", "det_features", "det_boxes", "det_scores", "target"]
    assert EdgeModel(m, perception=False).policy.obs_keys == listed
    edit_sidecar(m, lambda sc: sc["observation"].pop(1))  # det_features no longer listed: nothing would feed it
    with pytest.raises(ModelMismatch, match=r"\['det_features'\] are neither observation inputs nor state"):
        EdgeModel(m, perception=False, check_digest=False)


def test_an_observation_input_the_runtime_cannot_feed_is_refused(copy_model):
    m = copy_model()
    edit_sidecar(m, lambda sc: sc["observation"].append({"name": "depth", "shape": ["B", 1], "dtype": "float32",
                                                         "source": "depth:map"}))
    with pytest.raises(ModelMismatch, match=r"\['depth'\] are not ones this gmn-edge feeds"):
        EdgeModel(m, perception=False)


def test_an_observation_input_of_another_shape_than_the_graph_is_refused(copy_model):
    m = copy_model()
    edit_sidecar(m, lambda sc: sc["observation"][1]["shape"].__setitem__(1, 21))
    with pytest.raises(ModelMismatch, match="'det_features' is float32.*21.*in the sidecar's observation list"):
        EdgeModel(m, perception=False)


def test_a_schema_1_sidecar_still_runs(copy_model, frames_dir, capsys):
    """Exports written before the observation list: its inputs are the policy inputs the old map names."""
    m = copy_model()

    def to_schema_1(sc):
        sc["schema_version"] = 1
        sc["observation"] = {o["name"]: o["source"] for o in sc["observation"]}

    edit_sidecar(m, to_schema_1)
    assert EdgeModel(m, perception=False).policy.obs_keys == ["resnet", "det_features", "det_boxes", "det_scores", "target"]
    code, out = run(m, frames_dir, capsys, "--max-steps", "2")
    assert code in (0, 1) and "refused" not in out.err


def test_the_export_records_the_checkpoints_sampling_and_the_robot_uses_it(edge_checkpoints, tmp_path, frames_dir,
                                                                          copy_model, capsys):
    import torch

    from gmn.export.onnx_export import export

    ck = torch.load(edge_checkpoints["stream"], map_location="cpu", weights_only=False)
    ck["gmn"]["evaluation"] = {"sample_temperature": 0.4, "sample_done_offset": -1.0}  # what its `gmn test` samples with
    torch.save(ck, tmp_path / "sampled.ckpt")
    export(str(tmp_path / "sampled.ckpt"), str(tmp_path / "out"), resnet=False, verify=False)
    sc = json.loads((tmp_path / "out" / "gmn_model.json").read_text())
    assert sc["sampling"] == {"temperature": 0.4, "done_offset": -1.0}
    assert EdgeModel(tmp_path / "out", perception=False).sampling == (0.4, -1.0)

    m = copy_model()  # an export of a checkpoint without evaluation settings: the neutral ones
    assert EdgeModel(m).sampling == (1.0, 0.0)
    edit_sidecar(m, lambda s: s.__setitem__("sampling", {"temperature": 0.4, "done_offset": 0.0}))
    code, out = run(m, frames_dir, capsys, "--actuator", "stdout", "--max-steps", "2", "--sample", "--seed", "0")
    assert code != EXIT_REFUSED and "softmax((logits + 0 on Done) / 0.4) (the model folder's)" in out.err
    code, out = run(m, frames_dir, capsys, "--actuator", "stdout", "--max-steps", "2", "--sample", "--seed", "0",
                    "--sample-temperature", "1")
    assert code != EXIT_REFUSED and "/ 1) (Done offset from the model folder)" in out.err  # the flag wins
    code, out = run(m, frames_dir, capsys, "--actuator", "stdout", "--max-steps", "2")
    assert code != EXIT_REFUSED and "sampled actions" not in out.err  # greedy: the folder's sampling plays no part


@pytest.mark.parametrize("bad", [{"temperature": 0.0}, {"temperature": "0.4"}, {"done_offset": float("nan")}, [0.4]])
def test_a_sidecar_sampling_that_is_not_finite_is_refused(copy_model, bad):
    m = copy_model()
    edit_sidecar(m, lambda s: s.__setitem__("sampling", bad))
    with pytest.raises(ModelMismatch, match="sampling"):
        EdgeModel(m)
