"""``gmn report``: the paper's comparison tables and figures from a set of runs.

    gmn report --runs 'runs/**/test_results.json' --out reports/ablations
    gmn report --runs runs/full,runs/ls_gs --out reports/ablations

Writes into ``out``: ``tables.md`` (Tables II–V with the paper's figures beside ours, other runs,
the paper's claims with a verdict each (``claims.json``; docs/studies.md), sources, skipped runs), ``tables.csv``
(one line per cell, long format), ``fig5_sr_vs_relation_variance.{png,svg}``,
``fig4_memory_length.{png,svg}`` (when a row was run at two or more T) and
``learning_curves.{png,svg}`` (when the runs' Lightning ``metrics.csv`` can be found). A run that
cannot be read is skipped with a one-line reason; only when no run is readable is it an error.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional, Union

from gmn.eval.run_results import to_csv
from gmn.eval.tables import CSV_FIELDS, build_tables, load_runs


def report(runs: Union[list[str], str], out: str = "reports", memory_length: Optional[int] = None, figures: bool = True) -> dict:
    """Assemble runs into the paper's tables (II method comparison, III path length, IV ablations,
    V ordering/noise) and figures (Fig. 4, Fig. 5, learning curves).

    Args:
        runs: run folders, ``test_results.json`` files or globs (quote them), comma-separated or as a
            list (``--runs '[a, b]'``); a folder stands for every ``test_results.json`` at or below it.
        out: output folder.
        memory_length: only runs with this T fill the tables (a T sweep still feeds Fig. 4).
        figures: also draw the figures.
    Returns:
        {"tables": path, "csv": path, "figures": [paths], "runs": n, "skipped": [reasons], "claims": [verdicts]}.
    """
    from gmn.io import atomic_write_text

    if isinstance(runs, str):
        runs = [r.strip() for r in runs.split(",") if r.strip()]
    if not runs:
        raise SystemExit("gmn report: no runs given (--runs DIR_OR_GLOB ...)")
    loaded, errors = load_runs(runs)
    for e in errors:
        print(f"gmn report: skipped {e}")
    if not loaded:
        raise SystemExit("gmn report: no readable run among " + ", ".join(map(repr, runs))
                         + ("\n  " + "\n  ".join(errors) if errors else ""))
    tables, notes = build_tables(loaded, memory_length)
    if not tables:
        raise SystemExit(f"gmn report: no run has memory_length={memory_length} "
                         f"(found T = {sorted({r.memory_length for r in loaded})})")
    out_dir = Path(out)
    md = ["# gmn report", "", f"{len(loaded)} run(s). Cells: mean ± std over the repeated evaluation runs of a "
          "results file (over training runs when several fill one row); – : no such run / no episode in "
          "the bucket.", ""]
    from gmn.eval.claims import claims, table_claims
    from gmn.eval.tables import select_runs

    verdicts = claims(select_runs(loaded, memory_length)[0], loaded)
    for t in [*tables[:-1], table_claims(verdicts), tables[-1]]:  # the claims before the sources
        md.append(t.markdown())
    if notes:
        md += ["### Notes", ""] + notes + [""]
    if errors:
        md += ["### Skipped runs", ""] + [f"- {e}" for e in errors] + [""]

    figs: list[str] = []
    fits: list[dict] = []
    if figures:
        from gmn.eval.figures import plot_learning_curves, plot_memory_length, plot_sr_vs_relation_variance
        from gmn.eval.tables import select_runs

        selected, _ = select_runs(loaded, memory_length)
        # Fig. 5 compares the full model with the no-graph baseline (the paper: with TSOG); without
        # either, every row is drawn. A row's seeds pool into one scatter.
        fig5_runs = [rs for b in sorted(selected) for k, rs in selected[b].items() if k in ("full", "baseline")]
        fig5_runs = fig5_runs or [rs for b in sorted(selected) for rs in selected[b].values()]
        p, fits = plot_sr_vs_relation_variance(fig5_runs, out_dir / "fig5_sr_vs_relation_variance")
        figs += map(str, p)
        figs += map(str, plot_memory_length(loaded, out_dir / "fig4_memory_length"))
        figs += map(str, plot_learning_curves(loaded, out_dir / "learning_curves"))
        if fits:
            md += ["### Fig. 5 — SR vs relation variance: fitted lines", "",
                   "| Run | targets | slope (SR % per unit variance) | intercept | Pearson r |", "|---|---|---|---|---|"]
            for f in fits:
                fmt = lambda v, d=1: "–" if v is None else f"{v:.{d}f}"  # noqa: E731
                md.append(f"| {f['label']} | {f['targets']} | {fmt(f['slope'])} | "
                          f"{fmt(f['intercept'])} | {fmt(f['pearson_r'], 2)} |")
            md.append("")
        if figs:
            md += ["### Figures", ""] + [f"- `{Path(f).name}`" for f in figs if f.endswith(".png")] + [""]

    md_path, csv_path = out_dir / "tables.md", out_dir / "tables.csv"
    atomic_write_text(md_path, "\n".join(md))
    atomic_write_text(csv_path, to_csv((r for t in tables for r in t.records), CSV_FIELDS))
    atomic_write_text(out_dir / "fits.json", json.dumps(fits, indent=2))
    atomic_write_text(out_dir / "claims.json", json.dumps(verdicts, indent=2))
    print("\n".join(md))
    print(f"gmn report: {md_path}, {csv_path}" + (f", {len(figs)} figure files" if figs else ""))
    return {"tables": str(md_path), "csv": str(csv_path), "figures": figs, "runs": len(loaded), "skipped": errors,
            "claims": verdicts}
