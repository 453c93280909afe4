"""build_policy resolves the shipped vocabulary/E/A; model-info reads YAMLs and counts FLOPs."""

import pytest
import torch

from gmn.models.config import ModelConfig
from gmn.models.info import count_parameters, load_model_config, model_info, step_flops

pytest.importorskip("gmn.data.embeddings", reason="gmn.data.embeddings (E tables) not available")
pytest.importorskip("gmn.data.priors", reason="gmn.data.priors (affinity priors) not available")

from gmn.models.build import build_policy  # noqa: E402

TINY = dict(d_model=16, lstm_hidden=32, memory_length=3, attention_heads=2, spatial_layers=1, temporal_layers=1)


def test_build_policy_uses_vocabulary_embeddings_and_prior():
    from gmn.data.priors import corrupt_prior, load_prior
    from gmn.data.vocabulary import load_vocabulary

    p = build_policy(ModelConfig(vocabulary="robothor", edge_prior="llm_fixed", **TINY))
    vocab = load_vocabulary("robothor")
    assert p.num_nodes == len(vocab) == 12
    prior = torch.from_numpy(load_prior("llm", vocab)).float()
    torch.testing.assert_close(p.spatial.order_prior, prior)
    torch.testing.assert_close(p.spatial.edge_affinity(), prior)
    noisy = build_policy(ModelConfig(vocabulary="robothor", prior_noise=0.3, prior_noise_seed=1, **TINY))
    torch.testing.assert_close(noisy.spatial.order_prior, torch.from_numpy(corrupt_prior(prior.numpy(), 0.3, 1)))
    assert not torch.equal(noisy.spatial.order_prior, prior)
    logits, value, _ = p.step(
        {"resnet": torch.zeros(1, 512, 7, 7), "det_features": torch.zeros(1, 12, 256), "det_boxes": torch.zeros(1, 12, 4),
         "det_scores": torch.zeros(1, 12), "target": torch.tensor([0])}, p.initial_state(1))
    assert logits.shape == (1, 6) and torch.isfinite(logits).all()


def test_load_model_config_lightning_and_plain_yaml(tmp_path):
    lightning = tmp_path / "fit.yaml"
    lightning.write_text("trainer: {max_epochs: 1}\nmodel:\n  config:\n    d_model: 64\n    memory_mode: stream\n")
    assert load_model_config(lightning) == ModelConfig(d_model=64, memory_mode="stream")
    plain = tmp_path / "model.yaml"
    plain.write_text("d_model: 32\nsequence_model: transformer\n")
    assert load_model_config(plain) == ModelConfig(d_model=32, sequence_model="transformer")
    with pytest.raises(ValueError, match="no such file"):
        load_model_config(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("d_modle: 3\n")
    with pytest.raises(ValueError, match="unknown keys"):
        load_model_config(bad)


def test_model_info_prints_params_and_flops(tmp_path, capsys):
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text("".join(f"{k}: {v}\n" for k, v in TINY.items()) + "vocabulary: robothor\n")
    model_info(str(cfg), memory_length=4, memory_mode="write_back")
    out = capsys.readouterr().out
    assert "write_back, T=4" in out and "params trainable" in out and "FLOPs / step" in out


def test_flops_grow_with_memory_in_window_mode_not_in_stream_mode():
    def flops(**kw):
        return step_flops(build_policy(ModelConfig(vocabulary="robothor", **{**TINY, **kw})).eval())

    assert flops(memory_length=8) > flops(memory_length=2)
    assert flops(memory_length=8, memory_mode="stream") < flops(memory_length=8)
    p = build_policy(ModelConfig(vocabulary="robothor", **TINY))
    counts = count_parameters(p)
    assert counts["trainable"] == sum(x.numel() for x in p.parameters()) and counts["frozen"] == 0
