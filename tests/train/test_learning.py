"""A short training run on one tiny generated kitchen beats a random policy clearly (slow: ~2-3 min)."""

from __future__ import annotations

import json

import pytest

from train_helpers import debug_args
from gmn.train.cli import lightning_main

LEARN = [
    "--model.config.d_model", "64", "--model.config.memory_length", "8", "--model.config.attention_heads", "4",
    "--model.config.d_state", "16", "--model.config.expand", "2", "--model.config.visual_channels", "32",
    "--model.config.fusion_channels", "16", "--model.config.lstm_hidden", "128", "--model.config.action_embedding", "10",
    "--model.algo.num_envs", "8", "--model.algo.rollout_steps", "20", "--model.algo.lr", "0.0005",
    "--model.algo.total_env_steps", "9600",
    "--model.env.max_steps", "30", "--model.env.eval_max_steps", "50", "--model.env.shaping_coef", "0.1",
    "--model.env.curriculum_start", "4", "--model.env.curriculum_growth_steps", "5000",
    "--model.evaluation.val_episodes", "40", "--model.evaluation.test_episodes_per_room_type", "60",
    "--model.evaluation.runs", "2", "--model.evaluation.num_envs", "8",
    "--trainer.val_check_interval", "30",
]


@pytest.mark.slow
def test_short_training_beats_random(tiny_data, tmp_path):
    cli = lightning_main(["fit", *debug_args(tiny_data, tmp_path / "fit", *LEARN)])
    best = cli.trainer.checkpoint_callback.best_model_path
    out = tmp_path / "test"
    cli2 = lightning_main(["test", *debug_args(tiny_data, out, *LEARN)], run=False)
    cli2.trainer.test(cli2.model, ckpt_path=best)
    res = json.loads((out / "test_results.json").read_text())
    ours, rand = res["ours"]["overall"]["ALL"]["SR"]["mean"], res["random"]["overall"]["ALL"]["SR"]["mean"]
    print(f"SR ours {ours:.1f} vs random {rand:.1f} over {res['episodes']} episodes x {res['runs']} runs")
    assert ours >= rand + 10.0
