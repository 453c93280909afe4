"""The EMA study's table from the result files: shipped vs EMA, per seed, val192 / test200 / gen1."""
import re, statistics as st
from pathlib import Path
E = Path("docs/results/quickstart_ema"); F = Path("docs/results/quickstart_fused"); S = Path("docs/results/quickstart_study/runs/full")
def ours(path):
    rows = [l for l in Path(path).read_text().splitlines() if l.startswith("| Ours")]
    samp = [float(x.split("±")[0]) for x in rows[0].split("|")[2:4]]
    greedy = [float(x.split("±")[0]) for x in rows[1].split("|")[2:4]]
    return samp[0], greedy[0], samp[1], greedy[1]
def base(kind, s):
    if kind == "val192":
        return ours(E / "shipped_seed0_1thread_val192.md" if s == 0 else F / f"seed{s}_val192.md")
    if kind == "gen1":
        return ours(E / "shipped_seed0_1thread_gen1_test100.md" if s == 0 else F / f"seed{s}_gen1_test100.md")
    return ours(S / f"seed{s}" / "test_results.md")
def mine(kind, s):
    return ours(E / f"seed{s}_{ {'val192':'val192','test200':'test200','gen1':'gen1_test100'}[kind] }.md")
for kind in ("val192", "test200", "gen1"):
    b = [base(kind, s) for s in range(5)]; m = [mine(kind, s) for s in range(5)]
    for name, rows in (("shipped", b), ("ema 0.98", m)):
        cols = list(zip(*rows))
        print(f"{kind:8s} {name:9s} sampled " + " / ".join(f"{x:.1f}" for x in cols[0]) + f" -> {st.mean(cols[0]):.1f} ± {st.stdev(cols[0]):.1f}"
              f" | greedy " + " / ".join(f"{x:.1f}" for x in cols[1]) + f" -> {st.mean(cols[1]):.1f} ± {st.stdev(cols[1]):.1f}"
              f" | L>=5 {st.mean(cols[2]):.1f} / {st.mean(cols[3]):.1f} | greedy-sampled " + ", ".join(f"{g-s:+.1f}" for s, g in zip(cols[0], cols[1])))
    ds = [mm[0] - bb[0] for mm, bb in zip(m, b)]; dg = [mm[1] - bb[1] for mm, bb in zip(m, b)]
    def t(d):
        import math
        return st.mean(d) / (st.stdev(d) / math.sqrt(len(d))) if st.stdev(d) > 0 else float("inf")
    print(f"{kind:8s} paired    sampled {st.mean(ds):+.1f} ± {st.stdev(ds):.1f} (t {t(ds):.2f}) | greedy {st.mean(dg):+.1f} ± {st.stdev(dg):.1f} (t {t(dg):.2f})")
