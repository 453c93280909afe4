"""This folder's tables: the val probe (probe1/probe2.jsonl: every offset, five seeds) and the test lists played
once with the chosen offset beside the same checkpoints without it (docs/results/quickstart_ema)."""
import collections, json, statistics as st, sys
from pathlib import Path
sys.path.insert(0, "docs/results/quickstart_stop_offset")
from helpers import compare_test_lists, fmt  # noqa: E402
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
compare_test_lists(HERE, BASE, f"offset-2", "offset 0 (shipped)", f"offset -2", SEEDS)
