"""`gmn quickstart` (= `make quickstart`): generate the built-in benchmark, train, test, compare.

Everything happens through the same commands a user runs by hand:
``gmn fit --config configs/quickstart.yaml`` (which generates the scenes on first use and draws
``<run_dir>/learning_curve.png``), then ``gmn test`` on the best checkpoint, which writes
``<run_dir>/test_results.json`` with the baseline rows (random, rule, oracle) beside the policy.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path


def _learning_curve(metrics_csv: Path, points: int = 8) -> list[tuple[int, float]]:
    """(env_steps, train SR) pairs sampled evenly from Lightning's CSV log."""
    if not metrics_csv.is_file():
        return []
    rows = []
    with metrics_csv.open() as f:
        for r in csv.DictReader(f):
            if r.get("train/SR") and r.get("env_steps"):
                rows.append((int(float(r["env_steps"])), float(r["train/SR"])))
    if len(rows) <= points:
        return rows
    idx = [round(i * (len(rows) - 1) / (points - 1)) for i in range(points)]
    return [rows[i] for i in idx]


def _fit(args: list[str]) -> tuple[str, Path]:
    """``gmn fit`` with ``args``; returns (best checkpoint by val/SR, else last; the run folder)."""
    from gmn.train.cli import lightning_main

    trainer = lightning_main(["fit", *args]).trainer
    best = trainer.checkpoint_callback.best_model_path or trainer.checkpoint_callback.last_model_path
    if not best:
        raise SystemExit(f"gmn quickstart: `gmn fit {' '.join(args)}` wrote no checkpoint")
    return best, Path(trainer.log_dir)


def quickstart(config: str = "configs/quickstart.yaml", finetune: str | None = None) -> dict:
    """Train on the built-in benchmark and print test SR/SPL beside the random, rule and oracle agents.

    Args:
        config: the LightningCLI YAML to run (its env.synth_scenes_per_type generates the scenes).
        finetune: a second YAML (e.g. configs/quickstart_finetune.yaml) trained from the first run's
            best checkpoint (``--model.algo.init_weights``); its best checkpoint is then tested.
    """
    from gmn.eval.run_results import failures_table, sampling_note, format_results
    from gmn.io import atomic_write_text
    from gmn.train.callbacks import LearningCurve
    from gmn.train.cli import lightning_main

    for name in (config, finetune):
        if name is not None and not Path(name).is_file():
            raise SystemExit(f"gmn quickstart: config {name!r} not found (run from the repository root)")
    t0 = time.perf_counter()
    best, run_dir = _fit(["--config", config])
    tested = config
    if finetune is not None:
        print(f"\ngmn quickstart: fine-tuning {best} with {finetune}", flush=True)
        best, run_dir = _fit(["--config", finetune, "--model.algo.init_weights", best])
        tested = finetune
    t_fit = time.perf_counter() - t0
    # exactly `gmn test --config <tested> --ckpt_path <best>` (a test trainer: the checkpoint's average is played)
    tester = lightning_main(["test", "--config", tested, "--trainer.logger", "false", "--ckpt_path", best]).trainer
    results = json.loads((Path(tester.default_root_dir) / "test_results.json").read_text())
    final = run_dir / "test_results.json"
    atomic_write_text(final, json.dumps(results, indent=2))
    t_total = time.perf_counter() - t0

    print()
    print(f"gmn quickstart — {results['episodes']} test episodes × {results['runs']} runs, checkpoint {best}")
    mode = ("greedy (argmax) actions" if results.get("greedy") else
            f"sampled actions{sampling_note(results.get('sample_done_offset'), results.get('sample_temperature'))}; "
            "Ours (greedy): argmax")
    print(f"(Ours: {mode}; the baselines played the same episodes)")
    print(format_results(results))
    print(failures_table(results), end="")
    curve = _learning_curve(run_dir / "metrics.csv")
    if curve:
        print("\nlearning curve (train SR over the last 200 episodes):")
        for steps, sr in curve:
            print(f"  {steps:>9,d} env steps  SR {sr:5.1f} %")
    png = run_dir / LearningCurve.FILE
    if png.is_file():
        print(f"\nlearning curve (train/val SR vs env steps, with the random and rule agents' val SR): {png}")
    print(f"\ntrain {t_fit / 60:.1f} min, total {t_total / 60:.1f} min; results: {final}")
    return results
