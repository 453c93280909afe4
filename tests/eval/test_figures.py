"""Figures: Fig. 5 (SR vs relation variance + fitted line), Fig. 4 (T sweep), learning curves."""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from gmn.data.priors import load_prior, relation_variance
from gmn.data.vocabulary import load_vocabulary
from gmn.eval.figures import (fit_line, plot_learning_curves, plot_memory_length, plot_sr_vs_relation_variance,
                              read_learning_curve)
from gmn.eval.tables import load_run


def assert_figure(paths, stem: str):
    assert [p.suffix for p in paths] == [".png", ".svg"]
    img = cv2.imread(str(paths[0]))
    assert img is not None and img.shape[0] > 150 and img.shape[1] > 200
    svg = paths[1].read_text()
    assert svg.lstrip().startswith("<?xml") and "</svg>" in svg
    assert all(p.stem == stem for p in paths)


def test_fig5_points_and_fit_match_the_prior_and_results(two_runs, tmp_path):
    run = load_run(two_runs["full"])
    paths, fits = plot_sr_vs_relation_variance([run], tmp_path / "fig5")
    assert_figure(paths, "fig5")
    vocab = load_vocabulary("ai2thor")
    var = relation_variance(load_prior("llm", vocab))
    targets = run.results["ours"]["target"]
    x = np.array([var[vocab.index(t)] for t in sorted(targets)])
    y = np.array([targets[t]["ALL"]["SR"]["mean"] for t in sorted(targets)])
    assert fits[0]["targets"] == len(targets) >= 2
    slope, intercept = np.polyfit(x, y, 1)
    assert fits[0]["slope"] == pytest.approx(slope) and fits[0]["intercept"] == pytest.approx(intercept)


def test_fit_line_needs_two_distinct_x():
    assert fit_line(np.array([0.1, 0.1]), np.array([1.0, 2.0])) is None
    assert fit_line(np.array([0.0, 1.0, 2.0]), np.array([1.0, 3.0, 5.0])) == pytest.approx((2.0, 1.0))


def test_fig4_memory_sweep(two_runs, tmp_path):
    base = json.loads((two_runs["full"] / "test_results.json").read_text())
    for t, sr in ((4, 10.0), (8, 30.0), (16, 20.0)):  # the same run re-labelled as a T sweep
        d = tmp_path / f"T{t}"
        d.mkdir()
        res = json.loads(json.dumps(base))
        res["model_config"]["memory_length"] = t
        res["ours"]["overall"]["ALL"]["SR"]["mean"] = sr
        (d / "test_results.json").write_text(json.dumps(res))
    runs = [load_run(tmp_path / f"T{t}") for t in (4, 8, 16)]
    assert_figure(plot_memory_length(runs, tmp_path / "fig4"), "fig4")
    assert plot_memory_length(runs[:1], tmp_path / "single") == []  # one T is no sweep
    assert not (tmp_path / "single.png").exists()


def test_learning_curves_from_lightning_csv(two_runs, tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "test_results.json").write_text((two_runs["full"] / "test_results.json").read_text())
    # Lightning's CSVLogger: one row per step, columns empty where nothing was logged
    (run_dir / "metrics.csv").write_text(
        "env_steps,epoch,sps,step,train/SR,val/SPL,val/SR\n"
        "16.0,0,100.0,0,0.0,,\n"
        "32.0,0,100.0,1,50.0,,\n"
        ",0,,1,,10.0,25.0\n"
        "48.0,0,100.0,2,33.3,,\n")
    curve = read_learning_curve(run_dir / "metrics.csv")
    assert curve["train/SR"] == [(16.0, 0.0), (32.0, 50.0), (48.0, 33.3)]
    assert curve["val/SR"] == [(32.0, 25.0)]  # the val row takes env_steps of its step
    paths = plot_learning_curves([load_run(run_dir)], tmp_path / "curves")
    assert_figure(paths, "curves")
    assert not any(f.startswith(".") for f in os.listdir(tmp_path))  # atomic writes leave no temp files


def test_fig4_and_fig5_pool_the_seeds_of_a_row(two_runs, tmp_path):
    from gmn.eval.figures import memory_sweep, sr_vs_variance_points
    from gmn.eval.tables import metric_cell

    base = json.loads((two_runs["full"] / "test_results.json").read_text())
    for name, t, sr in (("a", 4, 10.0), ("b", 8, 30.0), ("c", 8, 50.0)):
        d = tmp_path / name
        d.mkdir()
        res = json.loads(json.dumps(base))
        res["model_config"]["memory_length"] = t
        res["ours"]["overall"]["ALL"]["SR"]["mean"] = sr
        for cell in res["ours"]["target"].values():
            cell["ALL"]["SR"]["mean"] = sr
        (d / "test_results.json").write_text(json.dumps(res))
    runs = [load_run(tmp_path / n) for n in "abc"]
    (_, pts), = memory_sweep(runs).items()
    assert [(t, len(rs)) for t, rs in pts] == [(4, 1), (8, 2)]
    c = metric_cell(pts[1][1], "ours", "ALL", "SR")  # what Fig. 4 draws at T = 8
    assert (c.mean, c.std) == pytest.approx((40.0, np.std([30.0, 50.0], ddof=1)))
    names, _, y, n = sr_vs_variance_points(runs[1:])
    assert names and np.allclose(y, 40.0)
    assert list(n) == [2 * base["ours"]["target"][k]["ALL"]["n"] for k in names]
