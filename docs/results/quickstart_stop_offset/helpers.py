"""Reading the result tables of gmn test (.md) for this folder's and ../quickstart_temperature's table.py."""
import math, statistics as st
from pathlib import Path


def ours(path):  # (sampled SR ALL, greedy SR ALL, sampled L>=5, greedy L>=5, rule SR ALL, sampled wrong Dones per run, sampled SPL ALL, rule SPL ALL)
    lines = Path(path).read_text().splitlines()
    row = lambda name: [l for l in lines if l.startswith(f"| {name} |")]  # noqa: E731
    val = lambda l, i: float(l.split("|")[i].split("±")[0])  # noqa: E731
    s, g, r = row("Ours")[0], row("Ours (greedy)")[0], row("Rule agent")[0]
    wrong = float(row("Ours")[-1].split("|")[2].split("±")[0]) if len(row("Ours")) > 1 else float("nan")
    spl = lambda l: float(l.split("|")[2 + len(lines[next(i for i, x in enumerate(lines) if x.startswith("| Method"))].split("|")[2:-1]) // 2].split("±")[0])  # noqa: E731
    return val(s, 2), val(g, 2), val(s, 3), val(g, 3), val(r, 2), wrong, spl(s), spl(r)


def fmt(xs):
    return " / ".join(f"{x:.1f}" for x in xs) + f" -> {st.mean(xs):.1f} ± {st.stdev(xs):.1f}"


def paired(a, b):
    d = [x - y for x, y in zip(a, b)]
    t = st.mean(d) / (st.stdev(d) / math.sqrt(len(d)))
    return f"{st.mean(d):+.1f} ± {st.stdev(d):.1f} (t {t:.1f})"
