"""A failed export never destroys the previous one; parity never passes on NaN."""

from __future__ import annotations

import json

import pytest
import torch

from gmn.export.onnx_export import export
from gmn.export.verify import ParityError, verify_policy
from gmn.models.checkpoint import load_policy_from_checkpoint


def _nan_checkpoint(good, path):
    ckpt = torch.load(good, weights_only=False)
    ckpt["state_dict"]["policy.actor.bias"] = torch.full_like(ckpt["state_dict"]["policy.actor.bias"], float("nan"))
    torch.save(ckpt, path)
    return path


def _files(d):
    return {p.name: p.read_bytes() for p in d.iterdir()}


def test_a_failed_export_leaves_the_previous_export_untouched(tmp_path, checkpoints):
    out = tmp_path / "exported"
    export(str(checkpoints["stream"]), str(out), resnet=False, verify=False)
    before = _files(out)
    bad = _nan_checkpoint(checkpoints["stream"], tmp_path / "nan.ckpt")
    with pytest.raises(ValueError, match="NaN or inf.*actor.bias"):
        export(str(bad), str(out), resnet=False)
    assert _files(out) == before
    with pytest.raises(ValueError, match="no such file"):
        export(str(tmp_path / "missing.ckpt"), str(out), resnet=False)
    assert _files(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exported", "nan.ckpt"]  # no temp folders left


def test_parity_fails_on_non_finite_outputs(tmp_path, checkpoints):
    out = tmp_path / "exported"
    sidecar = export(str(checkpoints["window"]), str(out), resnet=False, verify=False)
    policy, _ = load_policy_from_checkpoint(checkpoints["window"])
    verify_policy(policy, str(out / "policy.onnx"), sidecar["state"])  # the real pair agrees
    with torch.no_grad():
        policy.actor.bias.fill_(float("nan"))
    with pytest.raises(ParityError, match="non-finite"):
        verify_policy(policy, str(out / "policy.onnx"), sidecar["state"])


def test_export_replaces_a_previous_export_but_refuses_other_folders(tmp_path, checkpoints):
    out = tmp_path / "exported"
    export(str(checkpoints["stream"]), str(out), resnet=False, verify=False)
    (out / "edge_sim.json").write_text("{}")  # the user's own file beside the export
    (out / "detector.onnx").write_bytes(b"stale")  # a model file the new export does not write
    sidecar = export(str(checkpoints["window"]), str(out), resnet=False, verify=False)
    assert json.loads((out / "gmn_model.json").read_text())["model_config"]["memory_mode"] == "window"
    assert sidecar["model_config"]["memory_mode"] == "window"
    assert sorted(p.name for p in out.iterdir()) == ["edge_sim.json", "gmn_model.json", "policy.onnx"]
    home = tmp_path / "home"
    home.mkdir()
    (home / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="neither empty nor a `gmn export` folder"):
        export(str(checkpoints["stream"]), str(home), resnet=False, verify=False)
    assert _files(home) == {"notes.txt": b"mine"}


def _fake_disk(free_bytes):
    import collections
    return lambda path: collections.namedtuple("usage", "total used free")(10 ** 12, 10 ** 12 - free_bytes, free_bytes)


def test_a_full_disk_during_quantization_is_reported_as_such(tmp_path, checkpoints, monkeypatch):
    # A full disk leaves onnxruntime's quantizer with a truncated model, which onnx then fails to parse:
    # the export must say "out of disk space", name the folder, and keep the previous export.
    from google.protobuf.message import DecodeError

    from gmn.export import onnx_export

    out = tmp_path / "exported"
    export(str(checkpoints["stream"]), str(out), resnet=False, verify=False)
    before = _files(out)

    def truncated(path, quantize, reduce_range=True):
        path.write_bytes(path.read_bytes()[:100])
        raise DecodeError("Error parsing message with type 'onnx.ModelProto'")

    monkeypatch.setattr(onnx_export, "quantize_policy", truncated)
    monkeypatch.setattr(onnx_export.shutil, "disk_usage", _fake_disk(50 * 10 ** 6))
    with pytest.raises(OSError, match=r"ran out of disk space: 50 MB free .*as it was before.*DecodeError") as info:
        export(str(checkpoints["stream"]), str(out), resnet=False, quantize="lstm")
    assert str(tmp_path) in str(info.value) and isinstance(info.value.__cause__, DecodeError)
    assert _files(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exported"]  # no staging folder left
    # With room to spare the same failure is not blamed on the disk.
    monkeypatch.setattr(onnx_export.shutil, "disk_usage", _fake_disk(100 * 10 ** 9))
    with pytest.raises(DecodeError):
        export(str(checkpoints["stream"]), str(out), resnet=False, quantize="lstm")
    assert _files(out) == before


def test_an_enospc_anywhere_in_the_chain_is_a_full_disk(tmp_path, monkeypatch):
    import errno

    from gmn.export import onnx_export
    from gmn.export.onnx_export import out_of_space

    monkeypatch.setattr(onnx_export.shutil, "disk_usage", _fake_disk(100 * 10 ** 9))  # the space is back by now

    staging = tmp_path / "staging"
    staging.mkdir()
    try:
        try:
            raise OSError(errno.ENOSPC, "No space left on device")
        except OSError as inner:
            raise RuntimeError("[enforce fail at inline_container.cc]") from inner
    except RuntimeError as e:
        err = out_of_space(e, staging, tmp_path / "out")
    assert err is not None and err.errno == errno.ENOSPC and "ran out of disk space" in str(err)
    assert out_of_space(RuntimeError("a bug"), staging, tmp_path / "out") is None
