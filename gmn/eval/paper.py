"""The numbers the paper reports on AI2-THOR (its Tables II, IV and V), for ``gmn report``'s "paper"
column and its verdict lines (docs/studies.md). SR and SPL in %; a missing entry is not in the paper.
"""

from __future__ import annotations

# Table II, AI2-THOR: (SR ALL, SPL ALL, SR L≥5, SPL L≥5). Our "baseline" row is the no-graph variant;
# the paper's Table II Baseline is [Zhu 2017], so the Table IV row 1 figures are in TABLE4.
TABLE2: dict[str, tuple[float, float, float, float]] = {
    "random": (3.56, 1.73, 0.27, 0.07),
    "baseline": (57.35, 33.78, 45.77, 30.65),
    "full": (83.22, 46.52, 76.09, 46.20),
}

# Table IV: (SR ALL, SR L≥5, SPL ALL, SPL L≥5).
TABLE4: dict[str, tuple[float, float, float, float]] = {
    "baseline": (63.83, 52.45, 33.75, 30.33),
    "ls": (66.15, 61.42, 41.35, 35.43),
    "ls_gs": (78.34, 71.66, 43.39, 42.85),
    "full": (83.22, 76.09, 46.52, 46.20),
    "fr_edges": (66.26, 62.98, 40.34, 38.23),
    "lr_edges": (77.59, 68.81, 45.27, 42.49),
    "fllm_edges": (77.49, 72.31, 44.61, 44.66),
    "ro_gs": (73.67, 70.74, 41.39, 41.05),
    "cp_ts": (81.24, 73.46, 43.82, 42.03),
}

# Table V: (SR, SR std, SPL, SPL std) on ALL.
TABLE5: dict[str, tuple[float, float, float, float]] = {
    "top5": (77.05, 0.91, 43.10, 0.76),
    "top10": (81.56, 0.78, 45.65, 0.64),
    "top15": (82.63, 0.72, 46.32, 0.59),
    "top20": (82.84, 0.69, 46.30, 0.57),
    "full": (83.22, 0.75, 46.52, 0.61),
    "noise10": (82.31, 0.83, 45.51, 0.71),
    "noise20": (80.46, 0.96, 43.09, 0.84),
    "noise30": (77.92, 1.12, 41.71, 0.93),
}

