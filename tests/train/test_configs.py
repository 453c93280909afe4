"""Every shipped YAML parses and instantiates (LightningCLI, run=False); bad values fail early."""

from __future__ import annotations

from pathlib import Path

import pytest

from gmn.train.cli import lightning_main

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
BASES = sorted(p for p in CONFIGS.glob("*.yaml"))
ABLATIONS = sorted((CONFIGS / "ablations").glob("*.yaml"))


def _parse(args, tmp_path):
    # default_root_dir and loggers are pointed into tmp so parsing writes nothing in the repo.
    return lightning_main(["fit", *args, "--trainer.logger", "false", "--trainer.default_root_dir", str(tmp_path)],
                          run=False)


@pytest.mark.parametrize("path", BASES, ids=lambda p: p.name)
def test_base_config_instantiates(path, tmp_path):
    cli = _parse(["--config", str(path)], tmp_path)
    assert cli.model.config.vocabulary in ("ai2thor", "robothor")


@pytest.mark.parametrize("path", ABLATIONS, ids=lambda p: p.name)
def test_ablation_composes_with_debug_base(path, tmp_path):
    # Ablations are deltas: they compose with any base (here the tiny debug model, for speed).
    cli = _parse(["--config", str(CONFIGS / "debug.yaml"), "--config", str(path)], tmp_path)
    import yaml

    delta = yaml.safe_load(path.read_text())["model"]["config"]
    for key, value in delta.items():
        assert getattr(cli.model.config, key) == value


def test_every_table_row_has_a_config():
    names = {p.stem for p in ABLATIONS}
    for row in ["table4_1_baseline", "table4_2_ls", "table4_3_ls_gs", "table4_4_full", "table4_5_fixed_random_edges",
                "table4_6_learnable_random_edges", "table4_7_fixed_llm_edges", "table4_8_random_order",
                "table4_9_current_to_past", "table5_top5", "table5_top10", "table5_top15", "table5_top20",
                "table5_noise10", "table5_noise20", "table5_noise30", "table1_transformer"]:
        assert row in names


@pytest.mark.parametrize("override, match", [
    (["--model.config.memory_mode", "sideways"], "memory_mode"),
    (["--model.config.memory_length", "0"], "memory_length"),
    (["--model.algo.algorithm", "sac"], "algorithm"),
    (["--model.env.max_steps", "0"], "max_steps"),
])
def test_bad_values_fail_before_work(override, match, tmp_path, capsys):
    with pytest.raises((SystemExit, ValueError)) as exc:
        _parse(["--config", str(CONFIGS / "debug.yaml"), *override], tmp_path)
    out = capsys.readouterr()
    assert match in out.err + out.out + str(exc.value)


def test_model_config_error_names_the_key():
    from gmn.models.config import ModelConfig

    with pytest.raises(ValueError, match="memory_mode"):
        ModelConfig(memory_mode="sideways")
    with pytest.raises(ValueError, match="memory_length"):
        ModelConfig(memory_length=0)


def test_gmn_commands_pass_their_config_flag(monkeypatch, capsys):
    """``gmn quickstart|model-info|complexity --config X`` run X (jsonargparse alone drops a
    function parameter named config, and the command silently ran its default)."""
    import gmn.quickstart
    from gmn.cli import main

    seen = []
    monkeypatch.setattr(gmn.quickstart, "quickstart", lambda config="configs/quickstart.yaml": seen.append(config))
    main(["quickstart", "--config", "configs/other.yaml"])
    main(["quickstart", "--config=configs/third.yaml"])
    main(["quickstart"])
    assert seen == ["configs/other.yaml", "configs/third.yaml", "configs/quickstart.yaml"]
    main(["model-info", "--config", "configs/quickstart.yaml"])
    out = capsys.readouterr().out
    assert "configs/quickstart.yaml" in out and "stream, T=8" in out
