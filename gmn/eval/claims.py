"""The paper's claims, tested on a set of runs: held, not resolved (within noise), or contradicted.

Each claim compares rows of the paper's tables by SR ALL (docs/studies.md). The replicates are the
training runs (seeds) of a row: one SR per run, the mean over its evaluation runs. A comparison of
two rows is Welch's two-sided t-test over those per-seed SRs at α = 0.05: a significant difference
in the paper's direction *held*, in the other direction *contradicted*, anything else is *not
resolved*. Fig. 4's claim (SR rises then falls with T) and Fig. 5's (SR grows with the target's
relation variance) have their own tests, named in their lines.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gmn.eval.tables import ROWS, Run, Table, _short

ALPHA = 0.05
HELD, OPEN, CONTRA, NOT_RUN = "held", "not resolved", "contradicted", "not run"


@dataclass(frozen=True)
class Claim:
    key: str
    text: str  # the claim as the paper states it, with its figures
    lower: str  # the row the paper puts below ...
    higher: str  # ... this one


# The list (Tables IV, V). "Comparable" claims (L-R ≈ F-LLM) are not tests of a difference.
CLAIMS: tuple[Claim, ...] = (
    Claim("ls_over_none", "LS improves on no graph (Table IV: 63.83 → 66.15)", "baseline", "ls"),
    Claim("gs_over_ls", "GS improves on LS (Table IV: 66.15 → 78.34)", "ls", "ls_gs"),
    Claim("ts_over_ls_gs", "TS improves on LS + GS (Table IV: 78.34 → 83.22)", "ls_gs", "full"),
    Claim("target_order_over_random", "GS over a random order is worse than the target-aware order "
          "(Table IV: 73.67 vs 83.22)", "ro_gs", "full"),
    Claim("learnable_over_fixed_random", "learnable random LS edges beat fixed random ones (Table IV: 66.26 vs 77.59)",
          "fr_edges", "lr_edges"),
    Claim("learnable_llm_over_fixed_llm", "the learnable LLM prior beats the fixed one (Table IV: 77.49 vs 83.22)",
          "fllm_edges", "full"),
    Claim("pc_over_cp", "past-to-current TS beats current-to-past (Table IV: 81.24 vs 83.22)", "cp_ts", "full"),
    Claim("noise10", "10 % noisy relations lower SR (Table V: 83.22 → 82.31)", "noise10", "full"),
    Claim("noise20", "20 % noisy relations lower SR (Table V: 83.22 → 80.46)", "noise20", "full"),
    Claim("noise30", "30 % noisy relations lower SR (Table V: 83.22 → 77.92)", "noise30", "full"),
)


def seed_srs(runs: Sequence[Run], bucket: str = "ALL") -> list[float]:
    """One SR per training run: its mean over evaluation runs."""
    out = []
    for r in runs:
        m = r.results.get("ours", {}).get("overall", {}).get(bucket, {}).get("SR", {}).get("mean")
        if m is not None:
            out.append(float(m))
    return out


def welch(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float] | None:
    """(t, Welch–Satterthwaite df, two-sided p) for mean(b) − mean(a); None with < 2 values a side."""
    from scipy import stats

    if len(a) < 2 or len(b) < 2:
        return None
    a, b = np.asarray(a, float), np.asarray(b, float)
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    if va + vb == 0:
        diff = float(b.mean() - a.mean())
        return (float("inf") if diff > 0 else float("-inf") if diff < 0 else 0.0, float(len(a) + len(b) - 2),
                0.0 if diff else 1.0)
    res = stats.ttest_ind(b, a, equal_var=False)
    return float(res.statistic), float(res.df), float(res.pvalue)


def _verdict(diff: float, p: float) -> str:
    if p < ALPHA:
        return HELD if diff > 0 else CONTRA
    return OPEN


def _fmt(xs: Sequence[float]) -> str:
    if not xs:
        return "–"
    m = float(np.mean(xs))
    return f"{m:.1f} ± {float(np.std(xs, ddof=1)):.1f} (n={len(xs)})" if len(xs) > 1 else f"{m:.1f} (n=1)"


def pairwise(claim: Claim, rows: dict[str, list[Run]]) -> dict:
    lo, hi = seed_srs(rows.get(claim.lower, [])), seed_srs(rows.get(claim.higher, []))
    out = {"claim": claim.key, "text": claim.text, "here": f"{ROWS[claim.lower].label}: {_fmt(lo)}; "
           f"{ROWS[claim.higher].label}: {_fmt(hi)}", "lower": lo, "higher": hi}
    if not lo or not hi:
        missing = [ROWS[k].label for k, v in ((claim.lower, lo), (claim.higher, hi)) if not v]
        return {**out, "verdict": NOT_RUN, "test": "no run of " + " / ".join(missing)}
    diff = float(np.mean(hi) - np.mean(lo))
    w = welch(lo, hi)
    if w is None:
        return {**out, "verdict": OPEN, "diff": diff,
                "test": f"difference {diff:+.1f}; fewer than 2 seeds in a row: no test over seeds"}
    t, df, p = w
    return {**out, "verdict": _verdict(diff, p), "diff": diff, "t": t, "df": df, "p": p,
            "test": f"difference {diff:+.1f}; Welch's t = {t:.2f}, df = {df:.1f}, p = {p:.3f}"}


def memory_claim(runs: Sequence[Run], bench: str) -> dict:
    """Fig. 4: SR rises then falls with T. Held when the best T is interior and beats both end T
    (Welch, p < α each); contradicted when an end T is best and beats the best interior T; else open."""
    by_t: dict[int, list[Run]] = defaultdict(list)
    for r in runs:
        if r.benchmark == bench and r.row.key == "full":
            by_t[r.memory_length].append(r)
    out = {"claim": "memory_length", "text": "SR rises then falls as the memory length T grows (Fig. 4)"}
    ts = sorted(by_t)
    srs = {t: seed_srs(by_t[t]) for t in ts}
    out["here"] = "; ".join(f"T={t}: {_fmt(srs[t])}" for t in ts) or "–"
    if len(ts) < 3:
        return {**out, "verdict": NOT_RUN, "test": f"the full model at {len(ts)} T value(s); 3 or more are needed"}
    means = {t: float(np.mean(v)) for t, v in srs.items() if v}
    best = max(means, key=means.get)
    if best not in (ts[0], ts[-1]):
        tests = [welch(srs[e], srs[best]) for e in (ts[0], ts[-1])]
        if any(w is None for w in tests):
            return {**out, "verdict": OPEN, "test": f"best T = {best}; fewer than 2 seeds at some T: no test"}
        ps = [w[2] for w in tests]
        verdict = HELD if all(p < ALPHA for p in ps) else OPEN
        return {**out, "verdict": verdict, "test": f"best T = {best} (interior); Welch's t vs T={ts[0]}: p = {ps[0]:.3f}, "
                f"vs T={ts[-1]}: p = {ps[1]:.3f}"}
    interior = max(ts[1:-1], key=lambda t: means.get(t, -1.0))
    w = welch(srs[interior], srs[best])
    if w is None:
        return {**out, "verdict": OPEN, "test": f"best T = {best} (an end); fewer than 2 seeds: no test"}
    return {**out, "verdict": CONTRA if w[2] < ALPHA else OPEN,
            "test": f"best T = {best} (an end of the sweep); Welch's t vs the best interior T={interior}: p = {w[2]:.3f}"}


def variance_claim(rows: dict[str, list[Run]]) -> dict:
    """Fig. 5: SR grows with the target's relation variance. Per target, the full model's SR (mean
    over seeds) against the variance of its prior row; least-squares slope, its two-sided p (over
    targets, scipy's linregress)."""
    from scipy import stats

    from gmn.eval.figures import sr_vs_variance_points

    out = {"claim": "relation_variance", "text": "SR grows with the target's relation variance (Fig. 5)"}
    runs = rows.get("full", [])
    names, x, y, _ = sr_vs_variance_points(runs)
    if len(names) < 3:
        return {**out, "here": "–", "verdict": NOT_RUN,
                "test": f"the full model on {len(names)} target(s); 3 or more are needed"}
    if np.ptp(x) == 0:
        return {**out, "here": f"{len(names)} targets", "verdict": OPEN, "test": "every target has the same variance"}
    fit = stats.linregress(x, y)
    here = f"{len(names)} targets, {len(runs)} run(s): slope {fit.slope:+.1f} SR % per unit variance, r = {fit.rvalue:.2f}"
    return {**out, "here": here, "verdict": _verdict(float(fit.slope), float(fit.pvalue)), "slope": float(fit.slope),
            "p": float(fit.pvalue), "test": f"least-squares slope over targets, p = {fit.pvalue:.3f}"}


def claims(selected: dict, runs: Sequence[Run]) -> list[dict]:
    """Every claim's verdict on every benchmark of ``selected`` ({benchmark: {row: [runs]}})."""
    out = []
    for bench in sorted(selected):
        rows = selected[bench]
        found = [pairwise(c, rows) for c in CLAIMS] + [memory_claim(runs, bench), variance_claim(rows)]
        out += [{**c, "benchmark": bench} for c in found]
    return out


def table_claims(found: list[dict]) -> Table:
    t = Table("claims", "The paper's claims on this benchmark", ["Benchmark", "Claim (paper)", "Here (SR ALL, mean ± std "
              "over seeds)", "Test", "Verdict"], [])
    for c in found:
        t.rows.append([_short(c["benchmark"]), c["text"], c["here"], c["test"], f"**{c['verdict']}**"])
    t.notes.append(f"held: a difference in the paper's direction, significant at α = {ALPHA} (two-sided); "
                   "contradicted: significant the other way; not resolved: within noise (or one seed); "
                   "not run: a row the runs do not have. The replicates are the training seeds.")
    return t
