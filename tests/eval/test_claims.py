"""The paper's claims in gmn report: Welch's t over seeds gives held / not resolved / contradicted."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from gmn.eval.claims import CONTRA, HELD, NOT_RUN, OPEN, welch
from gmn.eval.report import report


def _seed_runs(two_runs, root: Path, name: str, srs, **config) -> None:
    """One results file per seed, copied from a real run, with its SR ALL set and switches changed."""
    base = json.loads((two_runs["full"] / "test_results.json").read_text())
    for i, sr in enumerate(srs):
        res = json.loads(json.dumps(base))
        res["ours"]["overall"]["ALL"]["SR"] = {"mean": float(sr), "std": 1.0}
        res["model_config"].update(config)
        d = root / name / f"seed{i}"
        d.mkdir(parents=True)
        (d / "test_results.json").write_text(json.dumps(res))


def _verdicts(out: dict) -> dict[str, dict]:
    return {c["claim"]: c for c in out["claims"]}


def test_welch_matches_the_textbook_formula():
    a, b = [50.0, 53.0, 51.5], [60.0, 58.0, 63.0, 61.0]
    t, df, p = welch(a, b)
    va, vb = np.var(a, ddof=1) / 3, np.var(b, ddof=1) / 4
    assert t == pytest.approx((np.mean(b) - np.mean(a)) / np.sqrt(va + vb))
    assert df == pytest.approx((va + vb) ** 2 / (va ** 2 / 2 + vb ** 2 / 3))
    assert p == pytest.approx(2 * stats.t.sf(abs(t), df))
    assert welch([1.0], [2.0, 3.0]) is None


def test_claims_held_contradicted_unresolved_and_not_run(two_runs, tmp_path):
    root = tmp_path / "study"
    _seed_runs(two_runs, root, "full", [80, 82, 81])
    _seed_runs(two_runs, root, "ls_gs", [60, 61, 59], temporal_scan=False)  # TS helps: held
    _seed_runs(two_runs, root, "cp", [90, 91, 92], temporal_order="reversed", memory_mode="window")  # C-P better
    _seed_runs(two_runs, root, "ro", [70, 90, 81], ordering="random")  # within noise
    _seed_runs(two_runs, root, "noise30", [70], prior_noise=0.3)  # one seed: no test
    out = report(str(root), out=str(tmp_path / "rep"), figures=False)
    v = _verdicts(out)
    assert v["ts_over_ls_gs"]["verdict"] == HELD and v["ts_over_ls_gs"]["p"] < 0.05
    assert v["pc_over_cp"]["verdict"] == CONTRA
    assert v["target_order_over_random"]["verdict"] == OPEN
    assert v["noise30"]["verdict"] == OPEN and "fewer than 2 seeds" in v["noise30"]["test"]
    assert v["ls_over_none"]["verdict"] == NOT_RUN
    assert v["memory_length"]["verdict"] == NOT_RUN
    md = Path(out["tables"]).read_text()
    line = next(x for x in md.splitlines() if "TS improves on LS + GS" in x)
    assert "81.0 ± 1.0 (n=3)" in line and "60.0 ± 1.0 (n=3)" in line and line.endswith("**held** |")
    assert json.loads((tmp_path / "rep" / "claims.json").read_text()) == json.loads(json.dumps(out["claims"]))
    # the paper's figures stand beside ours
    row4 = next(x for x in md.splitlines() if x.startswith("| 4 | I |"))
    assert row4.endswith("| 83.22 / 76.09 |") and "81.00 ± 1.00 /" in row4
    assert any(x.startswith("| All-") and "77.92 ± 1.12" in x for x in md.splitlines())


def test_the_memory_length_claim_needs_an_interior_best_t(two_runs, tmp_path):
    root = tmp_path / "sweep"
    for t, srs in ((4, [60, 61, 62]), (8, [80, 81, 79]), (16, [70, 71, 69])):
        _seed_runs(two_runs, root, f"T{t}", srs, memory_length=t)
    v = _verdicts(report(str(root), out=str(tmp_path / "rep"), figures=False, memory_length=8))
    assert v["memory_length"]["verdict"] == HELD and "best T = 8 (interior)" in v["memory_length"]["test"]
    root2 = tmp_path / "monotone"
    for t, srs in ((4, [60, 61, 62]), (8, [70, 71, 69]), (16, [80, 81, 79])):
        _seed_runs(two_runs, root2, f"T{t}", srs, memory_length=t)
    v = _verdicts(report(str(root2), out=str(tmp_path / "rep2"), figures=False, memory_length=8))
    assert v["memory_length"]["verdict"] == CONTRA
