"""The training loop end to end on a tiny generated scene: replay, fit, resume, test results."""

from __future__ import annotations

import json

import torch

from train_helpers import debug_args
from gmn.rl import update as upd
from gmn.rl.rollout import RolloutCollector
from gmn.rl.vec_env import make_vector_env
from gmn.train.cli import lightning_main


def test_sequence_replay_reproduces_rollout_logits(tiny_data, tmp_path):
    cli = lightning_main(["fit", *debug_args(tiny_data, tmp_path)], run=False)
    module = cli.model
    policy = module.policy.eval()
    envs = make_vector_env({"data_dir": str(tiny_data), "split": "train", "max_steps": 5}, 3, seed=1)
    col = RolloutCollector(envs, policy, num_steps=12, device="cpu", seed=1)
    for _ in range(2):  # the second rollout starts from a carried, non-zero state
        storage, next_value, next_done, episodes = col.collect()
    assert storage.dones.sum() > 0, "rollout should contain episode ends (max_steps=5 < 12)"
    adv, ret = upd.advantages(storage, next_value, next_done, module.algo)
    terms, err = upd.a2c_step(policy, storage, adv, ret, module.algo)
    assert float(err) < 1e-4
    logits, values, _ = policy.forward_sequence(storage.obs, storage.actions, storage.dones, storage.state0)
    torch.testing.assert_close(values.detach(), storage.values, atol=1e-4, rtol=1e-4)
    envs.close()


def test_fit_then_resume_continues_counters(tiny_data, tmp_path):
    run1 = tmp_path / "run"
    cli = lightning_main(["fit", *debug_args(tiny_data, run1, "--model.algo.total_env_steps", "64")])
    last = cli.trainer.checkpoint_callback.last_model_path
    assert last, "a checkpoint was written"
    ckpt = torch.load(last, weights_only=False)
    assert ckpt["gmn"]["schema_version"] == 1
    assert ckpt["gmn"]["env_steps"] == 64
    assert ckpt["gmn"]["model_config"]["d_model"] == 16
    # the training data's feature source travels with the checkpoint (a generated benchmark scene)
    assert ckpt["gmn"]["feature_source"] == {"det_features": "roi-resnet18", "resnet": "random-seed-0", "roi_seed": 0}
    opt_steps = max(s["step"] for s in ckpt["optimizer_states"][0]["state"].values())

    cli2 = lightning_main(["fit", *debug_args(tiny_data, run1, "--model.algo.total_env_steps", "128"),
                           "--ckpt_path", last])
    assert cli2.model.env_steps == 128
    assert cli2.model.updates == 8
    last2 = cli2.trainer.checkpoint_callback.last_model_path
    ckpt2 = torch.load(last2, weights_only=False)
    assert max(s["step"] for s in ckpt2["optimizer_states"][0]["state"].values()) == opt_steps * 2


def test_test_writes_results_with_random_baseline(tiny_data, tmp_path):
    # 2 updates of 2 envs × 8 steps; validation after the second (val_check_interval 2).
    cli = lightning_main(["fit", *debug_args(tiny_data, tmp_path / "fit", "--model.algo.total_env_steps", "32",
                                             "--trainer.val_check_interval", "2")], run=False)
    before = {k: v.clone() for k, v in cli.model.policy.named_parameters()}
    cli.trainer.fit(cli.model)
    module, logged = cli.model, cli.trainer.callback_metrics
    assert (module.env_steps, module.updates) == (32, 2)
    assert float(logged["env_steps"]) == 32
    assert torch.isfinite(logged["train/loss"]) and torch.isfinite(logged["train/grad_norm"])
    # The update reached every part of the model: the encoder, the LSTM and both heads moved.
    after = dict(module.policy.named_parameters())
    for name in ("spatial.node_proj.weight", "fusion.pointwise.weight", "lstm.weight_ih_l0", "actor.weight",
                 "critic.2.weight"):
        assert not torch.equal(after[name], before[name]), f"{name} did not change in 2 updates"
    val_sr = float(logged["val/SR"])  # 4 val episodes: SR is a multiple of 25
    assert val_sr in (0.0, 25.0, 50.0, 75.0, 100.0)
    best = cli.trainer.checkpoint_callback.last_model_path
    out = tmp_path / "test"
    cli2 = lightning_main(["test", *debug_args(tiny_data, out)], run=False)
    cli2.trainer.test(cli2.model, ckpt_path=best)
    res = json.loads((out / "test_results.json").read_text())
    assert res["checkpoint"] == best
    for method in ("ours", "random"):
        ov = res[method]["overall"]["ALL"]
        assert ov["n"] == res["episodes"] > 0
        assert 0.0 <= ov["SR"]["mean"] <= 100.0 and 0.0 <= ov["SPL"]["mean"] <= ov["SR"]["mean"] + 1e-9
        assert len(res[method]["runs"]) == 2
        assert "kitchen" in res[method]["room_type"]
        # The mean is over the runs, and each run's SR counts whole episodes.
        runs_sr = [r["overall"]["ALL"]["SR"] for r in res[method]["runs"]]
        assert abs(ov["SR"]["mean"] - sum(runs_sr) / len(runs_sr)) < 1e-6
        assert all(abs(sr * ov["n"] / 100.0 - round(sr * ov["n"] / 100.0)) < 1e-6 for sr in runs_sr)
    # The oracle row checks the metric pipeline end to end: it succeeds optimally on every episode.
    oracle = res["oracle"]["overall"]["ALL"]
    assert oracle["n"] == res["episodes"] and oracle["SR"]["mean"] == 100.0 and oracle["SPL"]["mean"] == 100.0


def test_missing_data_dir_is_a_clear_error(tmp_path):
    import pytest

    with pytest.raises(ValueError, match="data_dir"):
        lightning_main(["fit", *debug_args(tmp_path / "nowhere", tmp_path, "--model.env.synth_scenes_per_type", "null")])


def test_fit_generates_missing_benchmark_first(tmp_path):
    # configs/debug.yaml sets env.synth_scenes_per_type: a missing data_dir is generated in prepare_data
    # (the path `make quickstart` takes on a fresh machine).
    data = tmp_path / "generated"
    cli = lightning_main(["fit", *debug_args(data, tmp_path / "run", "--model.algo.total_env_steps", "16")])
    assert (data / "splits.json").is_file() and (data / "FloorPlan1" / "metadata.json").is_file()
    assert cli.model.env_steps == 16


def test_init_weights_starts_a_new_run_from_a_checkpoints_policy(tiny_data, tmp_path):
    """algo.init_weights: a fine-tune starts from the checkpoint's policy (own step count and
    algorithm); a checkpoint of another architecture is refused, naming the field."""
    import pytest

    cli = lightning_main(["fit", *debug_args(tiny_data, tmp_path / "a", "--model.algo.total_env_steps", "64")])
    last = cli.trainer.checkpoint_callback.last_model_path
    trained = {k: v.clone() for k, v in cli.model.policy.state_dict().items()}
    cli2 = lightning_main(["fit", *debug_args(tiny_data, tmp_path / "b", "--model.algo.total_env_steps", "16",
                                              "--model.algo.algorithm", "ppo", "--model.algo.init_weights", last)],
                          run=False)
    cli2.model.on_fit_start()  # the hook that loads the weights (and builds the rollout envs)
    try:
        loaded = cli2.model.policy.state_dict()
        assert all(torch.equal(loaded[k], v) for k, v in trained.items())
        assert cli2.model.env_steps == 0
    finally:
        cli2.model.on_fit_end()
    cli3 = lightning_main(["fit", *debug_args(tiny_data, tmp_path / "c", "--model.config.d_model", "8",
                                              "--model.algo.init_weights", last)], run=False)
    with pytest.raises(ValueError, match="d_model=8"):
        cli3.model.on_fit_start()
    with pytest.raises(ValueError, match="no such checkpoint"):
        cli3.model._load_init_weights(str(tmp_path / "missing.ckpt"))


def test_optimizer_is_fused_adam_and_steps_like_the_per_tensor_loop(tiny_data, tmp_path):
    cli = lightning_main(["fit", *debug_args(tiny_data, tmp_path)], run=False)
    policy = cli.model.policy
    opt = cli.model.configure_optimizers()
    assert isinstance(opt, torch.optim.Adam) and opt.param_groups[0]["fused"] is True
    params = list(policy.parameters())
    twins = [p.detach().clone().requires_grad_() for p in params]
    loop = torch.optim.Adam(twins, lr=cli.model.algo.lr, foreach=False)
    gen = torch.Generator().manual_seed(0)
    for _ in range(3):
        for p, q in zip(params, twins):
            p.grad = torch.randn(p.shape, generator=gen)
            q.grad = p.grad.clone()
        opt.step()
        loop.step()
    gap = max((p.detach() - q.detach()).abs().max().item() for p, q in zip(params, twins))
    assert gap < 1e-6, f"fused Adam left the per-tensor loop by {gap}"
    start = [p.detach().clone() for p in cli.model.policy.parameters()]
    opt.step()
    assert any((p.detach() != s).any() for p, s in zip(params, start)), "the fused step moved no parameter"


def test_validation_can_also_play_greedily(tiny_data, tmp_path):
    # evaluation.val_greedy: the val episodes are played a second time with argmax actions; the
    # logged greedy SR is that of evaluate_split(greedy=True) on the final weights (deterministic).
    from gmn.eval.evaluate import evaluate_split

    cli = lightning_main(["fit", *debug_args(tiny_data, tmp_path / "fit", "--model.algo.total_env_steps", "32",
                                             "--trainer.val_check_interval", "2",
                                             "--model.evaluation.val_greedy", "true")], run=False)
    cli.trainer.fit(cli.model)
    module, logged = cli.model, cli.trainer.callback_metrics
    sr, sr_greedy, sr_mean = (float(logged[k]) for k in ("val/SR", "val/SR_greedy", "val/SR_mean"))
    assert sr_mean == (sr + sr_greedy) / 2
    ev = module.eval_cfg
    res = evaluate_split(module.policy, module.env_kwargs("val", False), module.env_cfg.data_dir, "val",
                         episodes_per_room_type=ev.val_episodes, greedy=True, num_envs=ev.num_envs,
                         seed=ev.episode_seed, device="cpu", total_episodes=ev.val_episodes,
                         vocabulary=module.config.vocabulary)
    assert sr_greedy == float(res["overall"]["ALL"]["SR"] or 0.0)


def test_ema_weights_validate_checkpoint_and_resume_exactly(tiny_data, tmp_path):
    # algo.ema_decay: θ̄ ← d·θ̄ + (1 − d)·θ after each update (the first copies θ); validation plays θ̄,
    # every checkpoint's state_dict is θ̄ (with θ kept for a resume), and a resume continues both exactly.
    import lightning as L

    from gmn.models.checkpoint import load_policy_from_checkpoint

    d = 0.6

    class Record(L.Callback):
        def __init__(self):
            self.live, self.validated, self.start = [], [], None

        def on_train_start(self, trainer, pl_module):
            self.start = [p.detach().clone() for p in pl_module.policy.parameters()]

        def on_train_batch_end(self, trainer, pl_module, *args):
            self.live.append([p.detach().clone() for p in pl_module.policy.parameters()])

        def on_validation_batch_start(self, trainer, pl_module, *args):
            self.validated.append([p.detach().clone() for p in pl_module.policy.parameters()])

    def fit(run, steps, ckpt_path=None):
        cli = lightning_main(["fit", *debug_args(tiny_data, run, "--model.algo.total_env_steps", str(steps),
                                                 "--model.algo.ema_decay", str(d),
                                                 "--trainer.val_check_interval", "2")], run=False)
        rec = Record()
        cli.trainer.callbacks.append(rec)
        cli.trainer.fit(cli.model, ckpt_path=ckpt_path)
        return cli, rec

    cli, rec = fit(tmp_path / "full", 64)  # 4 updates, validations after 2 and 4
    avg = [p.clone() for p in rec.live[0]]
    averages = [avg]
    for live in rec.live[1:]:
        avg = [d * a + (1 - d) * p for a, p in zip(avg, live)]
        averages.append(avg)
    assert len(rec.validated) == 2
    for got, want in zip(rec.validated, (averages[1], averages[3])):
        for g, w in zip(got, want):
            torch.testing.assert_close(g, w, rtol=1e-6, atol=1e-7)
    assert any((a != p).any() for a, p in zip(averages[3], rec.live[3])), "the average equals the live weights"
    # the model after fit and the file's policy are θ̄; the file keeps θ for a resume
    for g, w in zip(cli.model.policy.parameters(), averages[3]):
        torch.testing.assert_close(g.detach(), w, rtol=1e-6, atol=1e-7)
    last = cli.trainer.checkpoint_callback.last_model_path
    saved, _ = load_policy_from_checkpoint(last)
    for g, w in zip(saved.parameters(), averages[3]):
        torch.testing.assert_close(g.detach(), w, rtol=1e-6, atol=1e-7)
    current = torch.load(last, weights_only=False)["current_model_state"]
    names = [n for n, _ in cli.model.named_parameters()]
    for n, w in zip(names, rec.live[3]):
        assert torch.equal(current[n], w)

    # 2 updates, then a resume to 4 (fresh envs, so other trajectories): the resumed run starts from the
    # file's live weights and goes on averaging from the file's average
    half, _ = fit(tmp_path / "half", 32)
    path = half.trainer.checkpoint_callback.last_model_path
    ckpt = torch.load(path, weights_only=False)
    resumed, rec2 = fit(tmp_path / "half", 64, path)
    assert len(rec2.live) == 2
    avg = [ckpt["state_dict"][n] for n in names]
    for live in rec2.live:
        avg = [d * a + (1 - d) * p for a, p in zip(avg, live)]
    for g, w in zip(resumed.model.policy.parameters(), avg):
        torch.testing.assert_close(g.detach(), w, rtol=1e-6, atol=1e-7)
    for g, n in zip(rec2.start, names):  # the resume trains on from the live weights, not the average
        assert torch.equal(g, ckpt["current_model_state"][n])
    assert any((ckpt["current_model_state"][n] != ckpt["state_dict"][n]).any() for n in names)


def test_an_averaged_run_resumes_only_with_its_average_and_tests_without_a_warning(tiny_data, tmp_path):
    # Its state_dict is θ̄ and only AveragedWeights restores the live θ: a resume with ema_decay 0 would
    # silently train on from the average, so it is refused; a test plays θ̄ and Lightning's note that the
    # fit's callback is missing is not shown (the callback matters to a fit only).
    import warnings

    import pytest

    steps = ["--model.algo.total_env_steps", "32"]
    cli = lightning_main(["fit", *debug_args(tiny_data, tmp_path, *steps, "--model.algo.ema_decay", "0.5")], run=False)
    cli.trainer.fit(cli.model)
    last = cli.trainer.checkpoint_callback.last_model_path
    with pytest.raises(ValueError, match=r"trained with averaged weights .* --model\.algo\.ema_decay"):
        lightning_main(["fit", *debug_args(tiny_data, tmp_path, "--model.algo.total_env_steps", "64"),
                        "--ckpt_path", last])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        lightning_main(["test", *debug_args(tiny_data, tmp_path / "test", "--model.evaluation.test_episodes_per_room_type",
                                            "1", "--model.evaluation.runs", "1"), "--ckpt_path", last])
    assert (tmp_path / "test" / "test_results.json").exists()
    assert not [w for w in caught if "AveragedWeights" in str(w.message) or "WeightAveraging" in str(w.message)], [str(w.message) for w in caught]


def test_ema_decay_must_be_below_one():
    import pytest

    from gmn.rl.config import AlgoConfig

    for bad in (1.0, -0.1):
        with pytest.raises(ValueError, match="algo.ema_decay"):
            AlgoConfig(ema_decay=bad)
