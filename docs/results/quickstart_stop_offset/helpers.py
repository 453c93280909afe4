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


def compare_test_lists(here, base, suffix, old_label, new_label, seeds=range(5)):
    """Print, for the test (200) and other-generator (100) lists, the tables ``seedS_<list>_<suffix>.md`` in
    ``here`` against the same checkpoints' ``seedS_<list>.md`` in ``base``: SR, SPL, failures, margins."""
    here, base = Path(here), Path(base)
    for lst, name in (("test200", "test (200)"), ("gen1_test100", "other generator (100)")):
        files = [here / f"seed{s}_{lst}_{suffix}.md" for s in seeds]
        if not all(f.exists() for f in files):
            continue
        new = [ours(f) for f in files]; old = [ours(base / f"seed{s}_{lst}.md") for s in seeds]
        print(f"{name}: rule {new[0][4]:.1f} / SPL {new[0][7]:.1f}")
        print(f"  sampled, {old_label}: {fmt([x[0] for x in old])}  L>=5 {st.mean(x[2] for x in old):.1f}")
        print(f"  sampled, {new_label}: {fmt([x[0] for x in new])}  L>=5 {st.mean(x[2] for x in new):.1f}"
              f"  paired {paired([x[0] for x in new], [x[0] for x in old])}")
        print(f"  sampled SPL ALL: {st.mean(x[6] for x in old):.1f} -> {st.mean(x[6] for x in new):.1f}"
              f"  paired {paired([x[6] for x in new], [x[6] for x in old])}")
        print(f"  wrong Dones per run (sampled): {st.mean(x[5] for x in old):.1f} -> {st.mean(x[5] for x in new):.1f}")
        print(f"  greedy (unchanged): {fmt([x[1] for x in new])} (the files before: {fmt([x[1] for x in old])})")
        print(f"  margin over the rule: sampled {st.mean(x[0] for x in new) - new[0][4]:+.1f} "
              f"(before {st.mean(x[0] for x in old) - new[0][4]:+.1f}), greedy {st.mean(x[1] for x in new) - new[0][4]:+.1f}")
