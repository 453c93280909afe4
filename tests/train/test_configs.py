"""Every shipped YAML parses and instantiates (LightningCLI, run=False) and builds the model it
describes (its ``model.config`` switches land on the built modules); bad values fail early."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import pytest
import torch
import yaml

from gmn.models.config import ModelConfig
from gmn.train.cli import lightning_main

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
BASES = sorted(p for p in CONFIGS.glob("*.yaml"))
ABLATIONS = sorted((CONFIGS / "ablations").glob("*.yaml"))
PAPER_BASE = CONFIGS / "ai2thor.yaml"


def _model_section(path: Path) -> dict:
    """The YAML's ``model.config`` mapping, as written (no LightningCLI in between)."""
    return (yaml.safe_load(path.read_text()).get("model") or {}).get("config") or {}


def _check_built(policy, config: ModelConfig) -> None:
    """``policy`` is the model ``config`` describes: every switch of paper Tables I, IV and V shows
    in the built modules, the state and one step. Switches read at call time (ordering, top_k) are
    checked on the node order itself; temporal_order on the config the temporal scan holds."""
    from gmn.data.priors import corrupt_prior, load_prior
    from gmn.data.vocabulary import load_vocabulary
    from gmn.models.gine import DenseGINE
    from gmn.models.mamba import Mamba
    from gmn.models.sequence import TransformerLayer

    vocab = load_vocabulary(config.vocabulary)
    n, c = len(vocab), config
    assert policy.config == c and policy.num_nodes == n
    assert sum(p.numel() for p in policy.parameters() if p.requires_grad) > 0
    assert (policy.lstm.input_size, policy.lstm.hidden_size, policy.lstm.num_layers) == \
        (c.fusion_channels * 49, c.lstm_hidden, c.lstm_layers)
    assert policy.actor.out_features == c.num_actions
    assert policy.fusion.visual.out_channels == c.visual_channels
    assert policy.fusion.action.out_features == c.action_embedding

    for name in ("spatial", "temporal", "attention"):
        assert hasattr(policy, name) == c.graph, f"graph={c.graph} but policy.{name} is {'absent' if c.graph else 'built'}"
    state = policy.initial_state(1)
    scan_layers = c.temporal_layers if (c.graph and c.temporal_scan and c.memory_mode == "stream") else 0
    assert tuple(state.memory.shape) == (1, n, c.memory_length if c.graph else 0, c.d_model)
    assert tuple(state.scan_ssm.shape) == (1, scan_layers, n, c.d_state, c.expand * c.d_model)
    if c.graph:
        mixer = Mamba if c.sequence_model == "mamba" else TransformerLayer
        sp = policy.spatial
        assert sp.node_proj.out_features == c.d_model and len(sp.layers) == c.spatial_layers
        for layer in sp.layers:
            assert isinstance(layer.local, DenseGINE) if c.local_scan else layer.local is None
            assert isinstance(layer.node_mixer, mixer) if c.global_scan else layer.node_mixer is None
        assert len(policy.temporal.mixers) == (c.temporal_layers if c.temporal_scan else 0)
        assert all(isinstance(m, mixer) for m in policy.temporal.mixers)
        # Edge prior (Table IV group II): learnable or a fixed buffer; initialised from A or random.
        assert isinstance(sp.edge_affinity_raw, torch.nn.Parameter) == c.edge_prior.endswith("learnable")
        # Prior noise (Table V): the order prior is the named prior, corrupted with the config's seed.
        prior = load_prior(c.prior, vocab)
        if c.prior_noise > 0:
            prior = corrupt_prior(prior, c.prior_noise, c.prior_noise_seed)
            assert not torch.equal(sp.order_prior, torch.from_numpy(load_prior(c.prior, vocab)).float())
        assert torch.equal(sp.order_prior, torch.from_numpy(prior).float())
        assert torch.equal(sp.edge_affinity_raw.detach(), sp.order_prior) == c.edge_prior.startswith("llm")
        assert sp.config == c and policy.temporal.config == c  # what they read at call time
        # Node order of the global scan, every node observed, one row per target (eval mode: RO fixed).
        sp.eval()
        targets = torch.arange(n)
        rank = sp.node_rank(targets, torch.ones(n, n))  # ρ⁻¹ (N targets, N nodes)
        order = torch.argsort(rank, dim=1)  # ρ: the node at each scan position
        a = sp.order_prior
        if c.ordering == "random":
            assert (rank == rank[:1]).all()  # blind to the target
        else:
            assert (order[:, -1] == targets).all()  # the target last
        if c.ordering == "target":
            k = n - 1 if c.top_k is None else min(c.top_k, n - 1)
            head, tail = order[:, : n - 1 - k], order[:, n - 1 - k: -1]
            h_head, h_tail = a[head, targets[:, None]], a[tail, targets[:, None]]  # A[node, target]
            assert (head[:, 1:] > head[:, :-1]).all()  # outside the top-k: index order
            assert (h_tail[:, 1:] >= h_tail[:, :-1]).all()  # the top-k: ascending relevance
            if head.shape[1]:
                assert (h_tail.min(1).values >= h_head.max(1).values).all()  # and they are the top k
        if c.ordering == "degree":
            degree = (a * (1 - torch.eye(n))).sum(-1)  # weighted degree in the fully observed graph
            d = degree[order[:, :-1]]
            assert (d[:, 1:] >= d[:, :-1]).all()

    obs = {"resnet": torch.zeros(1, 512, 7, 7), "det_features": torch.zeros(1, n, 256),
           "det_boxes": torch.zeros(1, n, 4), "det_scores": torch.zeros(1, n), "target": torch.zeros(1, dtype=torch.long)}
    obs["det_features"][0, :3] = 1.0  # three observed objects, so the graph has edges
    with torch.no_grad():
        logits, value, new_state = policy.step(obs, state)
    assert tuple(logits.shape) == (1, c.num_actions) and tuple(value.shape) == (1,)
    assert torch.isfinite(logits).all() and torch.isfinite(value).all()
    assert [tuple(t.shape) for t in new_state] == [tuple(t.shape) for t in state]


def _parse(args, tmp_path):
    # default_root_dir and loggers are pointed into tmp so parsing writes nothing in the repo.
    return lightning_main(["fit", *args, "--trainer.logger", "false", "--trainer.default_root_dir", str(tmp_path)],
                          run=False)


@pytest.mark.parametrize("path", BASES, ids=lambda p: p.name)
def test_base_config_instantiates(path, tmp_path):
    cli = _parse(["--config", str(path)], tmp_path)
    assert cli.model.config.vocabulary in ("ai2thor", "robothor")
    # The YAML's model.config reaches the model unchanged, and the built policy is that model.
    assert cli.model.config == ModelConfig.from_dict(_model_section(path))
    _check_built(cli.model.policy, cli.model.config)


@pytest.mark.parametrize("path", ABLATIONS, ids=lambda p: p.name)
def test_ablation_builds_its_row_on_the_paper_base(path):
    """Each ablation on the paper's config (``configs/ai2thor.yaml``, full size: a build is a
    fraction of a second) builds the model of its table row, and every row but the full model
    (Table IV rows 4 and 10, the paper's defaults) changes that model."""
    from gmn.models.build import build_policy

    base, delta = _model_section(PAPER_BASE), _model_section(path)
    assert delta, f"{path.name}: no model.config section"
    config = ModelConfig.from_dict({**base, **delta})
    paper = ModelConfig.from_dict(base)
    changed = {k for k, v in asdict(config).items() if v != getattr(paper, k)}
    assert changed or path.stem == "table4_4_full", f"{path.name} leaves the paper's model as it is"
    _check_built(build_policy(config), config)


@pytest.mark.parametrize("path", ABLATIONS, ids=lambda p: p.name)
def test_ablation_composes_with_debug_base(path, tmp_path):
    # Ablations are deltas: they compose with any base (here the tiny debug model, for speed).
    cli = _parse(["--config", str(CONFIGS / "debug.yaml"), "--config", str(path)], tmp_path)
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
    monkeypatch.setattr(gmn.quickstart, "quickstart",
                        lambda config="configs/quickstart.yaml", finetune=None: seen.append(config if finetune is None else (config, finetune)))
    main(["quickstart", "--config", "configs/other.yaml"])
    main(["quickstart", "--config=configs/third.yaml"])
    main(["quickstart"])
    main(["quickstart", "--finetune", "configs/ft.yaml"])
    main(["quickstart", "--finetune", "none"])
    # The default quickstart fine-tunes with PPO; another --config does not unless asked.
    assert seen == ["configs/other.yaml", "configs/third.yaml",
                    ("configs/quickstart.yaml", "configs/quickstart_finetune.yaml"),
                    ("configs/quickstart.yaml", "configs/ft.yaml"), "configs/quickstart.yaml"]
    main(["model-info", "--config", "configs/quickstart.yaml"])
    out = capsys.readouterr().out
    assert "configs/quickstart.yaml" in out and "stream, T=8" in out


def test_quickstart_with_a_finetune_stage_tests_the_finetuned_checkpoint(tiny_data, tmp_path, capsys):
    """``gmn quickstart --finetune F``: F trains from the first run's best checkpoint and F's best is tested."""
    import warnings

    import yaml

    from gmn.quickstart import quickstart

    def write(name: str, algo: dict) -> str:
        cfg = yaml.safe_load((CONFIGS / "debug.yaml").read_text())
        run = tmp_path / name
        cfg["trainer"].update(default_root_dir=str(run), enable_progress_bar=False)
        cfg["trainer"]["logger"] = [{"class_path": "lightning.pytorch.loggers.CSVLogger",
                                     "init_args": {"save_dir": str(run), "name": "csv"}}]
        cfg["model"]["env"]["data_dir"] = str(tiny_data)
        cfg["model"]["algo"].update(algo)
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(cfg))
        return str(path)

    first = write("first", {"total_env_steps": 64})
    # with averaged weights, as the shipped fine-tune: its test plays the average without Lightning's
    # missing-callback note
    second = write("second", {"algorithm": "ppo", "total_env_steps": 32, "init_weights": "set/by/quickstart.ckpt",
                              "ema_decay": 0.5})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = quickstart(first, finetune=second)
    assert not [w for w in caught if "AveragedWeights" in str(w.message) or "WeightAveraging" in str(w.message)], [str(w.message)[:150] for w in caught]
    out = capsys.readouterr().out
    assert "fine-tuning" in out and str(tmp_path / "first") in out  # the first run's checkpoint is the start
    assert str(tmp_path / "second") in results["checkpoint"]  # the fine-tune's checkpoint was tested
    assert (Path(results["checkpoint"]).parents[1] / "test_results.json").is_file()
    assert results["oracle"]["overall"]["ALL"]["SR"]["mean"] == 100.0
    assert "Failed episodes" in out and results["oracle"]["failures"]["wrong_done"]["mean"] == 0
