"""Print the table of README.md here from val_curves.csv: the PPO stage with averaged weights, resumed from
102.4 k to 204.8 k env steps, in-training val SR (192 episodes) per seed.

    python docs/results/quickstart_ema_budget/table.py
"""
import csv
import pathlib
import statistics as st

rows: dict[int, list[tuple[float, float]]] = {}
for r in csv.DictReader(open(pathlib.Path(__file__).with_name("val_curves.csv"))):
    rows.setdefault(int(r["seed"]), []).append((float(r["val_SR"]), float(r["val_SR_greedy"])))


def fmt(points):
    return " ".join(f"{a:.1f}/{b:.1f}" for a, b in points)


print("| seed | 25.6 / 51.2 / 76.8 / 102.4 k (the shipped stage) | 128 / 153.6 / 179.2 / 204.8 k (resumed) | later mean − 102.4 k |")
print("|---|---|---|---|")
d_s, d_g = [], []
for seed, v in sorted(rows.items()):
    ds, dg = st.mean(p[0] for p in v[4:]) - v[3][0], st.mean(p[1] for p in v[4:]) - v[3][1]
    d_s.append(ds)
    d_g.append(dg)
    print(f"| {seed} | {fmt(v[:4])} | {fmt(v[4:])} | {ds:+.1f} / {dg:+.1f} |")
at = [v[3] for v in rows.values()]
later = [(st.mean(p[0] for p in v[4:]), st.mean(p[1] for p in v[4:])) for v in rows.values()]
for name, pts in (("at 102.4 k", at), ("mean of 128 … 204.8 k", later)):
    print(f"| {name}, 5 seeds | sampled {st.mean(p[0] for p in pts):.1f} ± {st.stdev(p[0] for p in pts):.1f} | "
          f"greedy {st.mean(p[1] for p in pts):.1f} ± {st.stdev(p[1] for p in pts):.1f} | |")
t = lambda d: st.mean(d) / (st.stdev(d) / len(d) ** 0.5)
print(f"| paired difference | sampled {st.mean(d_s):+.1f} ± {st.stdev(d_s):.1f} (t {t(d_s):.1f}) | "
      f"greedy {st.mean(d_g):+.1f} ± {st.stdev(d_g):.1f} (t {t(d_g):.1f}) | |")
