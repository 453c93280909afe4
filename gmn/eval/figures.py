"""The paper's figures from runs (matplotlib, PNG + SVG).

- Fig. 5: SR per target vs that target's relation variance in the prior, with a least-squares line;
- Fig. 4: SR and SPL vs memory length T over a sweep of otherwise identical runs;
- learning curves: train/SR and val/SR vs environment steps from Lightning's ``metrics.csv``;
  one training run's curve with its baselines' val SR (``plot_run_learning_curve``, drawn during
  training by ``gmn.train.callbacks.LearningCurve``).
"""

from __future__ import annotations

import csv
import math
import os
from collections import defaultdict
from pathlib import Path
from typing import Sequence

import numpy as np

from gmn.eval.tables import Run, metric_cell, relative_path

FORMATS = ("png", "svg")


def _plt():
    import matplotlib

    matplotlib.use("Agg")  # headless: never open a window, never need a display
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, out_stem: str | os.PathLike, dpi: int = 150, formats: Sequence[str] = FORMATS) -> list[Path]:
    """Save ``fig`` as ``<out_stem>.png`` and ``.svg`` (``formats``) atomically; close it; return the paths."""
    out_stem = Path(out_stem)
    out_stem.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = out_stem.with_suffix(f".{fmt}")
        tmp = path.with_name(f".{path.name}.tmp")
        fig.savefig(tmp, format=fmt, dpi=dpi, bbox_inches="tight")
        os.replace(tmp, path)
        paths.append(path)
    _plt().close(fig)
    return paths


# --------------------------------------------------------------------------- Fig. 5

def run_prior(model_config: dict) -> tuple[list[str], np.ndarray]:
    """(categories, A) exactly as the run's policy used it: its vocabulary, prior and prior noise."""
    from gmn.data.priors import corrupt_prior, load_prior
    from gmn.data.vocabulary import load_vocabulary

    vocab = load_vocabulary(model_config.get("vocabulary", "ai2thor"))
    A = load_prior(model_config.get("prior", "llm"), vocab)  # (N, N)
    if float(model_config.get("prior_noise", 0.0)) > 0:
        A = corrupt_prior(A, float(model_config["prior_noise"]), int(model_config.get("prior_noise_seed", 0)))
    return list(vocab.categories), A


def sr_vs_variance_points(runs: Run | Sequence[Run]) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """(targets, relation variance, SR mean, episodes) for every target the run(s) were tested on.
    Several runs of one row (seeds; same prior) pool: a target's SR is the mean over the runs that
    tested it, its episodes their sum."""
    from gmn.data.priors import relation_variance

    runs = [runs] if isinstance(runs, Run) else list(runs)
    if not runs:
        return [], np.array([]), np.array([]), np.array([])
    cats, A = run_prior(runs[0].model_config)
    var = relation_variance(A)  # (N,)
    srs: dict[str, list[float]] = defaultdict(list)
    eps: dict[str, int] = defaultdict(int)
    for run in runs:
        for name, cell in run.results["ours"].get("target", {}).items():
            sr = (cell.get("ALL") or {}).get("SR", {}).get("mean")
            if sr is None or name not in cats:
                continue
            srs[name].append(float(sr))
            eps[name] += int(cell["ALL"].get("n", 0))
    names = sorted(srs)
    return (names, np.array([float(var[cats.index(n)]) for n in names]), np.array([np.mean(srs[n]) for n in names]),
            np.array([eps[n] for n in names]))


def fit_line(x: np.ndarray, y: np.ndarray) -> tuple[float, float] | None:
    """Least-squares (slope, intercept) of y on x, or None when x has fewer than 2 distinct values."""
    if len(x) < 2 or np.ptp(x) == 0:
        return None
    slope, intercept = np.polyfit(x, y, 1)
    return float(slope), float(intercept)


def plot_sr_vs_relation_variance(runs: Sequence[Run | Sequence[Run]], out_stem: str | os.PathLike) -> tuple[list[Path], list[dict]]:
    """Paper Fig. 5: one scatter + fitted line per run, or per group of runs (a row's seeds, pooled
    by ``sr_vs_variance_points``); returns the files and the fit per scatter."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    fits = []
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, group in enumerate(runs):
        group = [group] if isinstance(group, Run) else list(group)
        names, x, y, n = sr_vs_variance_points(group)
        if len(names) == 0:
            continue
        run = group[0]
        c = colors[i % len(colors)]
        label = run.row.label + (f" ({len(group)} runs)" if len(group) > 1 else f" ({run.dir.name})" if len(runs) > 1 else "")
        ax.scatter(x, y, s=18 + 4 * np.sqrt(n), color=c, alpha=0.8, label=label, edgecolor="k", linewidth=0.4)
        for name, xi, yi in zip(names, x, y):
            ax.annotate(name, (xi, yi), fontsize=6, xytext=(3, 2), textcoords="offset points")
        fit = fit_line(x, y)
        if fit is not None:
            xx = np.linspace(x.min(), x.max(), 50)
            ax.plot(xx, fit[0] * xx + fit[1], color=c, linewidth=1.5, linestyle="--")
            r = float(np.corrcoef(x, y)[0, 1]) if np.ptp(y) > 0 else float("nan")
        else:
            r = float("nan")
        fits.append({"run": relative_path(run.path), "runs": [relative_path(g.path) for g in group], "label": label, "targets": len(names),
                     "slope": None if fit is None else fit[0], "intercept": None if fit is None else fit[1],
                     "pearson_r": None if math.isnan(r) else r})
    if not fits:
        plt.close(fig)
        return [], []
    ax.set_xlabel("relation variance of the target's prior row (var$_{j\\neq i}$ A[i, j])")
    ax.set_ylabel("SR (%)")
    ax.set_title("SR vs relation variance per target (paper Fig. 5)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, out_stem), fits


# --------------------------------------------------------------------------- Fig. 4

def memory_sweep(runs: Sequence[Run]) -> dict[tuple[str, str], list[tuple[int, list[Run]]]]:
    """{(benchmark, row label): [(T, runs at that T), ...]} for every row measured at two or more T."""
    groups: dict[tuple[str, str], dict[int, list[Run]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        groups[(r.benchmark, r.row.label)][r.memory_length].append(r)
    return {k: sorted(v.items()) for k, v in groups.items() if len(v) >= 2}


def plot_memory_length(runs: Sequence[Run], out_stem: str | os.PathLike, bucket: str = "ALL") -> list[Path]:
    """Paper Fig. 4: SR and SPL (mean ± std, over seeds where a T has several runs) vs T; the best T
    of each curve marked by a red pentagon."""
    sweep = memory_sweep(runs)
    if not sweep:
        return []
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for (bench, label), pts in sorted(sweep.items()):
        ts = np.array([t for t, _ in pts])
        for ax, metric in zip(axes, ("SR", "SPL")):
            cells = [metric_cell(rs, "ours", bucket, metric) for _, rs in pts]  # over seeds, as the tables
            m = np.array([np.nan if c.mean is None else c.mean for c in cells], dtype=float)
            s = np.array([c.std or 0.0 for c in cells], dtype=float)
            line = ax.errorbar(ts, m, yerr=s, marker="o", capsize=3, label=f"{label} — {Path(bench.split(' (')[0]).name}")
            if np.isfinite(m).any():
                best = int(np.nanargmax(m))
                ax.plot(ts[best], m[best], marker="p", color="red", markersize=12, zorder=5)
            for t, v, c in zip(ts, m, cells):  # how many training runs each point pools
                if np.isfinite(v):
                    ax.annotate(f"n={c.runs}", (t, v), textcoords="offset points", xytext=(6, -10), fontsize=7)
            ax.set_xlabel("memory length T")
            ax.set_ylabel(f"{metric} {bucket.replace('>=', '≥')} (%)")
            ax.grid(alpha=0.3)
            del line
    axes[0].legend(fontsize=7)
    fig.suptitle("Navigation performance vs T (paper Fig. 4; red pentagon = best)")
    fig.text(0.5, 0.005, "error bars: std over the n training runs (seeds); at n=1, over that run's evaluation runs",
             ha="center", va="bottom", fontsize=7)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return save_figure(fig, out_stem)


# --------------------------------------------------------------------------- learning curves

def find_metrics_csv(run: Run) -> Path | None:
    """Lightning's ``metrics.csv`` of the training behind a run: beside the results, or beside the
    checkpoint's folder (``<version>/checkpoints/x.ckpt`` -> ``<version>/metrics.csv``)."""
    candidates = [run.dir / "metrics.csv"]
    ckpt = run.results.get("checkpoint")
    if ckpt:
        c = Path(ckpt)
        candidates += [c.parent.parent / "metrics.csv", c.parent / "metrics.csv"]
    return next((p for p in candidates if p.is_file()), None)


def read_learning_curve(path: str | os.PathLike, columns: Sequence[str] = ("train/SR", "val/SR")) -> dict[str, list[tuple[float, float]]]:
    """{column: [(env_steps, value), ...]} from a Lightning CSV log.

    Lightning writes one row per logging call with the other columns empty, so a value logged
    without ``env_steps`` on its row takes the last ``env_steps`` seen at or before its ``step``.
    """
    out: dict[str, list[tuple[float, float]]] = {c: [] for c in columns}
    last_env = None
    env_at_step: dict[str, float] = {}
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        if r.get("env_steps"):
            env_at_step[r.get("step", "")] = float(r["env_steps"])
    for r in rows:
        if r.get("env_steps"):
            last_env = float(r["env_steps"])
        x = env_at_step.get(r.get("step", ""), last_env)
        if x is None:
            continue
        for c in columns:
            v = r.get(c)
            if v not in (None, ""):
                out[c].append((x, float(v)))
    return out


def plot_learning_curves(runs: Sequence[Run], out_stem: str | os.PathLike) -> list[Path]:
    """train/SR (thin) and val/SR (markers) vs environment steps of the training behind each run
    (its checkpoint's stage); one colour per table row, its seeds drawn alike and named once."""
    curves = []
    for r in runs:
        p = find_metrics_csv(r)
        if p is not None:
            c = read_learning_curve(p)
            if any(c.values()):
                curves.append((r, c))
    if not curves:
        return []
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    labels = list(dict.fromkeys(r.row.label for r, _ in curves))
    seeds = {lab: sum(r.row.label == lab for r, _ in curves) for lab in labels}
    named: set[str] = set()
    for r, c in curves:
        lab = r.row.label
        col = colors[labels.index(lab) % len(colors)]
        name = f"{lab} ({seeds[lab]} runs)" if seeds[lab] > 1 else f"{lab} ({r.dir.name})"
        first = lab not in named
        named.add(lab)
        if c["train/SR"]:
            x, y = zip(*c["train/SR"])
            ax.plot(x, y, color=col, alpha=0.5, linewidth=0.8, label=f"{name} train" if first else None)
        if c["val/SR"]:
            x, y = zip(*c["val/SR"])
            ax.plot(x, y, color=col, marker="o", markersize=3, linestyle="--", label=f"{name} val" if first else None)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("SR (%)")
    ax.set_title("Learning curves")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6)
    return save_figure(fig, out_stem)


def plot_run_learning_curve(train: Sequence[tuple[float, float]], val: Sequence[tuple[float, float]],
                            baselines: dict[str, float], out_png: str | os.PathLike, title: str = "Learning curve") -> Path:
    """One run's train SR and val SR vs environment steps, with a horizontal line per baseline
    (``{label: val SR}``); written atomically as a PNG."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    if train:
        x, y = zip(*train)
        ax.plot(x, y, color=colors[0], alpha=0.8, label="train SR (last 200 episodes)")
    if val:
        x, y = zip(*val)
        ax.plot(x, y, color=colors[0], marker="o", linestyle="--", label="val SR")
    for i, (label, sr) in enumerate(baselines.items()):
        style, c = (":", "-.", (0, (5, 2)))[i % 3], ("0.4", colors[1], colors[2])[i % 3]
        ax.axhline(sr, color=c, linestyle=style, linewidth=1.2, label=f"{label} agent, val SR {sr:.1f}")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("SR (%)")
    ax.set_ylim(-2, 102)  # baselines at 0 or 100 stay visible
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    out = Path(out_png)
    return save_figure(fig, out.with_suffix(""), formats=("png",))[0]
