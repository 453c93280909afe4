"""A short DAgger run on one tiny generated kitchen beats the rule agent (greedy), matches it (sampled)
and beats random (slow: ~3 min).

The tiny benchmark has one scene, in every split: the val episodes are the scene trained on, which
is what "ours > rule on val scenes" can test here; held-out figures are the quickstart's (README).
"""

from __future__ import annotations

import json

import pytest

from train_helpers import debug_args
from gmn.train.cli import lightning_main

LEARN = [
    "--model.config.d_model", "64", "--model.config.memory_length", "8", "--model.config.attention_heads", "4",
    "--model.config.d_state", "16", "--model.config.expand", "2", "--model.config.visual_channels", "32",
    "--model.config.fusion_channels", "16", "--model.config.lstm_hidden", "128", "--model.config.action_embedding", "10",
    "--model.algo.algorithm", "dagger", "--model.algo.imitation_coef", "1.0", "--model.algo.imitation_target", "optimal_set",
    "--model.algo.expert_mix_steps", "12000", "--model.algo.dagger_replay", "1", "--model.algo.value_coef", "0.1",
    "--model.algo.num_envs", "16", "--model.algo.rollout_steps", "16", "--model.algo.lr", "0.001",
    "--model.algo.max_grad_norm", "10.0", "--model.algo.total_env_steps", "40960",
    "--model.env.max_steps", "30", "--model.env.eval_max_steps", "50",
    "--model.evaluation.val_episodes", "40", "--model.evaluation.test_episodes_per_room_type", "60",
    "--model.evaluation.runs", "2", "--model.evaluation.num_envs", "8",
    "--trainer.val_check_interval", "80",
]


@pytest.mark.slow
def test_short_dagger_training_matches_the_rule_and_beats_random(tiny_data, tmp_path):
    cli = lightning_main(["fit", *debug_args(tiny_data, tmp_path / "fit", *LEARN)])
    best = cli.trainer.checkpoint_callback.best_model_path
    out = tmp_path / "test"
    cli2 = lightning_main(["test", *debug_args(tiny_data, out, *LEARN)], run=False)
    cli2.trainer.test(cli2.model, ckpt_path=best)
    res = json.loads((out / "test_results.json").read_text())
    sr = {k: res[k]["overall"]["ALL"]["SR"]["mean"] for k in ("ours", "ours_greedy", "rule", "random")}
    print("SR " + ", ".join(f"{k} {v:.1f}" for k, v in sr.items()) + f" over {res['episodes']} episodes x {res['runs']} runs")
    # The rule is near the ceiling on this one small kitchen (93.3 SR; one episode is 1.7 points):
    # the greedy policy beats it, the sampled one is within 3 episodes of it (with the fused scan:
    # greedy 95.0, sampled 90.8; before it 93.3 = 93.3; 75.8 sampled at 20 k steps).
    assert sr["ours_greedy"] > sr["rule"]
    assert sr["ours"] >= sr["rule"] - 5.0 and sr["ours"] >= sr["random"] + 20.0
    assert sr["ours_greedy"] >= sr["ours"] - 10.0  # the greedy policy moves (no turning in place)
