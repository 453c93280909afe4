"""This folder's tables: the val probe (probe1/probe2.jsonl: every offset, five seeds) and the test lists played
once with the chosen offset beside the same checkpoints without it (docs/results/quickstart_ema)."""
import collections, json, statistics as st, sys
from pathlib import Path
sys.path.insert(0, "docs/results/quickstart_stop_offset")
from helpers import fmt, ours, paired  # noqa: E402
HERE = Path("docs/results/quickstart_stop_offset"); BASE = Path("docs/results/quickstart_ema")
SEEDS = range(5)


print("val (192 episodes), sampled SR (3 runs) and greedy SR per Done-logit offset, seeds 0-4:")
rows = [json.loads(l) for f in ("probe1.jsonl", "probe2.jsonl", "probe_spl.jsonl") for l in open(HERE / f)]
by = collections.defaultdict(dict)
for r in rows:
    by[r["offset"]][int(r["ckpt"].split("/seed")[1].split("/")[0])] = r
for off in sorted(by, reverse=True):
    d = by[off]; seeds = sorted(d)
    s = [d[k]["sampled"][0] for k in seeds]
    line = f"  offset {off:+.1f}: sampled {fmt(s)} (wrong Dones {st.mean(d[k]['sampled'][1] for k in seeds):.1f})"
    if all(len(d[k]["sampled"]) > 2 for k in seeds):
        line += f" SPL {st.mean(d[k]['sampled'][2] for k in seeds):.1f}"
    if all("greedy" in d[k] for k in seeds):
        g = [d[k]["greedy"][0] for k in seeds]
        line += f" | greedy {fmt(g)} (wrong Dones {st.mean(d[k]['greedy'][1] for k in seeds):.1f})"
    print(line + ("" if len(seeds) == 5 else f"  [seeds {seeds}]"))
for lst, name in (("test200", "test (200)"), ("gen1_test100", "other generator (100)")):
    files = [HERE / f"seed{s}_{lst}_offset-2.md" for s in SEEDS]
    if not all(f.exists() for f in files):
        continue
    new = [ours(f) for f in files]; old = [ours(BASE / f"seed{s}_{lst}.md") for s in SEEDS]
    print(f"{name}: rule {new[0][4]:.1f}")
    print(f"  sampled, offset 0 (shipped): {fmt([x[0] for x in old])}  L>=5 {st.mean(x[2] for x in old):.1f}")
    print(f"  sampled, offset -2:          {fmt([x[0] for x in new])}  L>=5 {st.mean(x[2] for x in new):.1f}"
          f"  paired {paired([x[0] for x in new], [x[0] for x in old])}")
    print(f"  sampled SPL ALL: {st.mean(x[6] for x in old):.1f} -> {st.mean(x[6] for x in new):.1f} (rule {new[0][7]:.1f})")
    print(f"  wrong Dones per run (sampled): {st.mean(x[5] for x in old):.1f} -> {st.mean(x[5] for x in new):.1f}")
    print(f"  greedy (unchanged):          {fmt([x[1] for x in new])} (shipped files {fmt([x[1] for x in old])})")
    print(f"  margin over the rule: sampled {st.mean(x[0] for x in new) - new[0][4]:+.1f}, greedy {st.mean(x[1] for x in new) - new[0][4]:+.1f}")
