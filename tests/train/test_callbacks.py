"""LearningCurve: a short fit writes <run_dir>/learning_curve.png with the baselines' val SR, cached
for a resume; the curve survives the resume through the checkpoint."""

from __future__ import annotations

import json

import matplotlib.image as mpimg

from train_helpers import debug_args
from gmn.train.callbacks import LearningCurve
from gmn.train.cli import lightning_main


def _curve(cli) -> LearningCurve:
    return next(c for c in cli.trainer.callbacks if isinstance(c, LearningCurve))


def test_fit_writes_learning_curve_and_resume_reuses_baselines(tiny_data, tmp_path, monkeypatch):
    run = tmp_path / "run"
    cli = lightning_main(["fit", *debug_args(tiny_data, run, "--model.algo.total_env_steps", "128")])
    png, cached = run / LearningCurve.FILE, run / LearningCurve.BASELINES_FILE
    img = mpimg.imread(png)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300
    assert not list(run.glob(".*.tmp"))  # written atomically: no temp file left behind
    base = json.loads(cached.read_text())
    val_episodes = cli.model.eval_cfg.val_episodes
    for name in ("random", "rule"):
        assert base[name]["n"] == val_episodes and 0.0 <= base[name]["SR"] <= 100.0
    curve = _curve(cli)
    assert [s for s, _ in curve.val] == [64.0, 128.0]  # debug.yaml: validation every 4 updates of 16 env steps
    assert curve.train and curve.train[-1][0] == 128.0

    # Resume with a larger budget: the baselines are not played again, the curve goes on.
    import gmn.eval.evaluate as evaluate

    def no_replay(*args, **kwargs):
        raise AssertionError("the val baselines were recomputed on resume")

    monkeypatch.setattr(evaluate, "evaluate_split", no_replay)
    cached.unlink()  # the checkpoint's callback state alone is enough ...
    last = cli.trainer.checkpoint_callback.last_model_path
    cli2 = lightning_main(["fit", *debug_args(tiny_data, run, "--model.algo.total_env_steps", "160",
                                              "--trainer.num_sanity_val_steps", "0",
                                              "--trainer.limit_val_batches", "0"), "--ckpt_path", last])
    curve2 = _curve(cli2)
    assert curve2.train[0][0] < 128.0 < curve2.train[-1][0] == 160.0  # pre-resume points kept
    assert curve2.val[:2] == curve.val
    assert json.loads(cached.read_text()) == base  # ... and the run folder gets its JSON back
    assert png.stat().st_mtime_ns > 0


def test_draw_logs_the_png_to_an_active_wandb_logger(tmp_path):
    from types import SimpleNamespace

    logged = []

    class WandbLogger:  # the callback recognises the logger by its class name, like run_test's W&B logging
        experiment = SimpleNamespace(log=logged.append)

    cb = LearningCurve()
    cb.train, cb.val = [(16.0, 0.0), (32.0, 50.0)], [(32.0, 25.0)]
    cb.baselines = {"random": {"SR": 0.0, "SPL": 0.0, "n": 4}, "rule": {"SR": 75.0, "SPL": 40.0, "n": 4}}
    trainer = SimpleNamespace(log_dir=str(tmp_path), default_root_dir=str(tmp_path), loggers=[WandbLogger()])
    path = cb.draw(trainer)
    assert path == tmp_path / LearningCurve.FILE and mpimg.imread(path).ndim == 3
    assert len(logged) == 1 and logged[0]["env_steps"] == 32.0
    assert type(logged[0]["train/learning_curve"]).__name__ == "Image"
