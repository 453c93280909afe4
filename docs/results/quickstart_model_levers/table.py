"""This folder's table from the result files: the shipped recipe (docs/results/quickstart_ema, the same
seeds) beside each lever, val (192 episodes) after the PPO stage; the DAgger stage's in-training curves."""
import csv, math, statistics as st
from pathlib import Path
HERE = Path("docs/results/quickstart_model_levers"); BASE = Path("docs/results/quickstart_ema")
def ours(path):  # (sampled SR ALL, greedy SR ALL, sampled L>=5, greedy L>=5)
    rows = [l for l in Path(path).read_text().splitlines() if l.startswith("| Ours")]
    samp = [float(x.split("±")[0]) for x in rows[0].split("|")[2:4]]
    greedy = [float(x.split("±")[0]) for x in rows[1].split("|")[2:4]]
    return samp[0], greedy[0], samp[1], greedy[1]
def fmt(xs):
    return " / ".join(f"{x:.1f}" for x in xs) + (f" -> {st.mean(xs):.1f} ± {st.stdev(xs):.1f}" if len(xs) > 1 else "")
arms = sorted({p.name.split("_seed")[0] for p in HERE.glob("*_seed*_val192.md")})
for arm in arms:
    seeds = sorted(int(p.name.split("_seed")[1].split("_")[0]) for p in HERE.glob(f"{arm}_seed*_val192.md") if "dagger" not in p.name)
    if not seeds:
        continue
    b = [ours(BASE / f"seed{s}_val192.md") for s in seeds]; m = [ours(HERE / f"{arm}_seed{s}_val192.md") for s in seeds]
    d = [ours(HERE / f"{arm}_seed{s}_dagger_val192.md") for s in seeds]
    print(f"seeds {seeds}")
    print(f"  shipped       sampled {fmt([x[0] for x in b])} | greedy {fmt([x[1] for x in b])}")
    print(f"  {arm:13s} sampled {fmt([x[0] for x in m])} | greedy {fmt([x[1] for x in m])}")
    for k, name in ((0, "sampled"), (1, "greedy")):
        diff = [mm[k] - bb[k] for mm, bb in zip(m, b)]
        t = st.mean(diff) / (st.stdev(diff) / math.sqrt(len(diff))) if len(diff) > 1 and st.stdev(diff) > 0 else float("nan")
        print(f"  paired {name:8s} " + ", ".join(f"{x:+.1f}" for x in diff) + f" -> {st.mean(diff):+.1f} (t {t:.2f})")
    print(f"  {arm} DAgger best (val 192) sampled {fmt([x[0] for x in d])} | greedy {fmt([x[1] for x in d])}")
curves = HERE / "val_curves.csv"
if curves.exists():
    rows = list(csv.DictReader(open(curves)))
    for key in sorted({(r["arm"], r["seed"], r["stage"]) for r in rows}):
        pts = [r for r in rows if (r["arm"], r["seed"], r["stage"]) == key]
        print(f"{key[0]:8s} seed {key[1]} {key[2]:8s} " + "  ".join(f"{float(r['env_steps'])/1000:.0f}k {float(r['val_SR']):.1f}/{float(r['val_SR_greedy']) if r['val_SR_greedy'] else float('nan'):.1f}" for r in pts))
