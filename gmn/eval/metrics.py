"""ObjectNav metrics (docs/task.md, *Metrics*): SR and SPL over path-length buckets, per room type and target.

An episode record is a dict with at least ``success`` (bool), ``path_length`` P and
``shortest_path_length`` L. The field's convention (SAVN ``compute_spl``): P is the episode length
in actions, the final Done included; L counts the nodes of the shortest path (its moves + 1). An
optimal episode — d moves, then Done — has P = d + 1 = L and SPL 1 (the shortest-path oracle's
SPL is exactly 100, tested). SPL = S · L / max(L, P) (Anderson et al. 2018).
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Iterable

BUCKETS = {"ALL": 0, "L>=5": 5, "L>=10": 10, "L>=15": 15, "L>=20": 20}


def spl(success: bool, shortest: float, path: float) -> float:
    if shortest <= 0 or path <= 0:
        raise ValueError(f"spl: path lengths must be positive (shortest={shortest}, path={path})")
    return float(success) * shortest / max(shortest, path)


def summarize(episodes: Iterable[dict]) -> dict:
    """{"overall": {bucket: {SR, SPL, n}}, "room_type": {room: {...}}, "target": {name: {...}}}.

    SR and SPL are percentages; an empty bucket has n = 0 and SR/SPL None (never a made-up 0).
    """
    episodes = list(episodes)

    def buckets(eps: list[dict]) -> dict:
        out = {}
        for name, min_l in BUCKETS.items():
            sel = [e for e in eps if e["shortest_path_length"] >= min_l]
            if not sel:
                out[name] = {"SR": None, "SPL": None, "n": 0}
                continue
            sr = 100.0 * sum(bool(e["success"]) for e in sel) / len(sel)
            s = 100.0 * sum(spl(bool(e["success"]), e["shortest_path_length"], e["path_length"]) for e in sel) / len(sel)
            out[name] = {"SR": sr, "SPL": s, "n": len(sel)}
        return out

    by_room, by_target = defaultdict(list), defaultdict(list)
    for e in episodes:
        by_room[e.get("room_type", "unknown")].append(e)
        by_target[e.get("target_name", "unknown")].append(e)
    return {
        "overall": buckets(episodes),
        "room_type": {k: buckets(v) for k, v in sorted(by_room.items())},
        "target": {k: buckets(v) for k, v in sorted(by_target.items())},
    }


def mean_std(values: list[float | None]) -> tuple[float | None, float | None]:
    """Mean and sample standard deviation over repeated runs (paper: three runs, mean ± std)."""
    vals = [v for v in values if v is not None]
    if not vals:
        return None, None
    m = sum(vals) / len(vals)
    if len(vals) == 1:
        return m, 0.0
    return m, math.sqrt(sum((v - m) ** 2 for v in vals) / (len(vals) - 1))
