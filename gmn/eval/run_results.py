"""One run's outputs beside its ``test_results.json`` (written by ``gmn test``): the CSV records and
the Markdown, the one writer of a run's tables. The paper's cross-run tables are ``tables.py``.

``test_results.md`` is shaped like paper Tables II–III (every row of the file over all buckets),
then per room type and per target; ``gmn quickstart`` prints the same method table for ALL and
L≥5, in Table II's layout (``format_results``).
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Iterable, Sequence

from gmn.eval.metrics import BUCKETS
from gmn.io import atomic_write_text

RESULTS_FILE = "test_results.json"

# The rows of one results file (gmn.eval.evaluate.run_test), in table order. "ours" and "random" are
# in every file; "rule", "oracle" and "ours_greedy" (absent when the test itself is greedy) in files
# written since the baselines were added — older files show "–" there.
METHOD_LABELS = {"random": "Random", "rule": "Rule agent", "oracle": "Shortest-path oracle", "ours": "Ours",
                 "ours_greedy": "Ours (greedy)"}


def format_mean_std(mean: float | None, std: float | None, digits: int = 2) -> str:
    """``"m ± s"``; ``"m"`` without a std; ``"–"`` for no number (a number is never made up)."""
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "–"
    if std is None:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _fmt(m: dict | None, digits: int = 2) -> str:
    if not m or m.get("mean") is None:
        return "–"
    return format_mean_std(float(m["mean"]), None if m.get("std") is None else float(m["std"]), digits)


def to_csv(records: Iterable[dict], fieldnames: Sequence[str]) -> str:
    """Records as CSV text with a header; None is written as an empty field."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(fieldnames), lineterminator="\n")
    w.writeheader()
    for r in records:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in fieldnames})
    return buf.getvalue()


def _line(cells: Sequence[str]) -> str:
    return "|" + "|".join(f" {c} " if c else " " for c in cells) + "|"


def methods_table(results: dict, buckets: Sequence[str] = BUCKETS, digits: int = 2, group_by: str = "metric") -> str:
    """One line per row of the results (``METHOD_LABELS`` order), mean ± std over the evaluation
    runs, and a last line with the episodes per bucket. ``group_by="metric"``: SR for every bucket,
    then SPL (paper Table III's layout); ``"bucket"``: SR and SPL per bucket (Table II's)."""
    if group_by not in ("metric", "bucket"):
        raise ValueError(f"group_by={group_by!r}: expected 'metric' or 'bucket'")
    cols = ([(m, b) for m in ("SR", "SPL") for b in buckets] if group_by == "metric"
            else [(m, b) for b in buckets for m in ("SR", "SPL")])
    names = [n for n in METHOD_LABELS if n in results]
    header = ["Method"] + [f"{m} {b.replace('>=', '≥')} (%)" for m, b in cols]
    lines = [_line(header), "|" + "---|" * len(header)]
    for name in names:
        ov = results[name]["overall"]
        lines.append(_line([METHOD_LABELS[name]] + [_fmt(ov[b][m], digits) for m, b in cols]))
    if names:
        n = results["ours" if "ours" in results else names[0]]["overall"]
        lines.append(_line(["n (episodes)"] + [str(n[b]["n"]) if m == "SR" else "" for m, b in cols]))
    return "\n".join(lines)


def failures_table(results: dict) -> str:
    """How each row's failed episodes ended (mean ± std episodes per run): a Done away from the
    target, or the step limit. Empty for files written before the count was kept."""
    names = [n for n in METHOD_LABELS if n in results and "failures" in results[n]]
    if not names:
        return ""
    lines = ["", "### Failed episodes (per run)", "", "| Method | Done away from the target | step limit |", "|---|---|---|"]
    for name in names:
        f = results[name]["failures"]
        lines.append(_line([METHOD_LABELS[name]] + [format_mean_std(f[k]["mean"], f[k]["std"], 1)
                                                    for k in ("wrong_done", "step_limit")]))
    return "\n".join(lines) + "\n"


def format_results(results: dict, buckets: tuple[str, ...] = ("ALL", "L>=5")) -> str:
    """The short table ``gmn quickstart`` prints: ``methods_table`` for ALL and L≥5 in Table II's
    layout, one decimal."""
    return methods_table(results, buckets, digits=1, group_by="bucket")


def sampling_note(offset: float | None = None, temperature: float | None = None) -> str:
    """``", Done logit -2.0, temperature 0.4"`` for a sampled row played with ``evaluation.sample_done_offset``
    and ``evaluation.sample_temperature``; each part empty at its neutral value (0 / 1) or None.
    The one wording of the results heading, ``gmn quickstart`` and ``gmn edge-sim``."""
    note = f", Done logit {offset:+.1f}" if offset else ""
    return note + (f", temperature {temperature:g}" if temperature not in (None, 1.0) else "")


def run_markdown(results: dict) -> str:
    """One run's results shaped like paper Tables II–III (all buckets), then per room type and target."""
    split = results.get("split", "test")
    head = f"## {split.capitalize()} results — {results.get('episodes', '?')} episodes × {results.get('runs', '?')} runs" \
           f"{' (greedy)' if results.get('greedy') else ' (sampled actions' + sampling_note(results.get('sample_done_offset'), results.get('sample_temperature')) + ')'}\n\n"
    if results.get("checkpoint"):
        head += f"checkpoint: `{results['checkpoint']}`; data: `{results.get('data_dir', '?')}`\n\n"
    out = head + methods_table(results) + "\n" + failures_table(results)
    for group, title in (("room_type", "Per room type"), ("target", "Per target")):
        keys = sorted(set(results["ours"].get(group, {})) | set(results["random"].get(group, {})))
        if not keys:
            continue
        others = [m for m in METHOD_LABELS if m != "ours" and m in results]
        hdr = [title.split()[-1].replace("type", "room type"), "n", "SR ALL (%)", "SPL ALL (%)", "SR L≥5 (%)",
               "SPL L≥5 (%)"] + [f"{METHOD_LABELS[m]} SR ALL (%)" for m in others]
        rows = ["| " + " | ".join(hdr) + " |", "|" + "---|" * len(hdr)]
        for k in keys:
            o = results["ours"].get(group, {}).get(k, {})
            rows.append("| " + " | ".join([k, str(o.get("ALL", {}).get("n", 0)), _fmt(o.get("ALL", {}).get("SR")),
                                           _fmt(o.get("ALL", {}).get("SPL")), _fmt(o.get("L>=5", {}).get("SR")),
                                           _fmt(o.get("L>=5", {}).get("SPL"))]
                                          + [_fmt(results[m].get(group, {}).get(k, {}).get("ALL", {}).get("SR"))
                                             for m in others]) + " |")
        out += f"\n### {title}\n\n" + "\n".join(rows) + "\n"
    return out


RUN_CSV_FIELDS = ["method", "group", "key", "bucket", "n", "SR_mean", "SR_std", "SPL_mean", "SPL_std"]


def run_records(results: dict) -> list[dict]:
    """One CSV record per (method, group, key, bucket) of a results dict."""
    recs = []
    for method in [m for m in METHOD_LABELS if m in results]:
        res = results[method]
        groups = [("overall", "", res["overall"])] + [(g, k, v) for g in ("room_type", "target")
                                                       for k, v in sorted(res.get(g, {}).items())]
        for group, key, node in groups:
            for b in BUCKETS:
                c = node.get(b) or {}
                recs.append({"method": method, "group": group, "key": key, "bucket": b, "n": c.get("n", 0),
                             "SR_mean": (c.get("SR") or {}).get("mean"), "SR_std": (c.get("SR") or {}).get("std"),
                             "SPL_mean": (c.get("SPL") or {}).get("mean"), "SPL_std": (c.get("SPL") or {}).get("std")})
    return recs


def write_run_tables(results: dict, run_dir: str | os.PathLike) -> tuple[Path, Path]:
    """Write ``<split>_results.csv`` and ``.md`` beside ``<split>_results.json`` (``test_results.*``
    unless the results are of the val split)."""
    run_dir = Path(run_dir)
    stem = f"{results.get('split', 'test')}_results"
    csv_path, md_path = run_dir / f"{stem}.csv", run_dir / f"{stem}.md"
    atomic_write_text(csv_path, to_csv(run_records(results), RUN_CSV_FIELDS))
    atomic_write_text(md_path, run_markdown(results))
    return csv_path, md_path
