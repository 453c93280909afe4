"""This folder's tables: the val probe (probe.jsonl: every temperature, five seeds; probe_offsets.jsonl: two of them with
a Done-logit offset) and the test lists played
once with the chosen temperature (no offset) beside the same checkpoints at temperature 1 (docs/results/quickstart_ema)."""
import collections, json, statistics as st, sys
from pathlib import Path
sys.path.insert(0, "docs/results/quickstart_stop_offset")
from helpers import compare_test_lists, fmt  # noqa: E402
HERE = Path("docs/results/quickstart_temperature"); BASE = Path("docs/results/quickstart_ema")
SEEDS, CHOSEN = range(5), 0.4

print("val (192 episodes), sampled 3 runs, per temperature, seeds 0-4 (greedy, temperature -> 0: 80.9 SR / 51.7 SPL):")
by = collections.defaultdict(dict)
for line in open(HERE / "probe.jsonl"):
    r = json.loads(line)
    by[r["tau"]][int(r["ckpt"].split("/seed")[1].split("/")[0])] = r
for tau in sorted(by, reverse=True):
    d = by[tau]; seeds = sorted(d)
    sr = [st.mean(d[k]["SR"]) for k in seeds]
    print(f"  temperature {tau:.2f}: SR {fmt(sr)}  SPL {st.mean(st.mean(d[k]['SPL']) for k in seeds):.1f}"
          f"  wrong Dones {st.mean(st.mean(d[k]['wrong_done']) for k in seeds):.1f}")
print("val, the same, with a Done-logit offset added before the division (probe_offsets.jsonl):")
by = collections.defaultdict(dict)
for line in open(HERE / "probe_offsets.jsonl"):
    r = json.loads(line)
    by[(r["tau"], r["offset"])][int(r["ckpt"].split("/seed")[1].split("/")[0])] = r
for (tau, off), d in sorted(by.items()):
    seeds = sorted(d)
    print(f"  temperature {tau:.2f}, offset {off:+.1f}: SR {fmt([st.mean(d[k]['SR']) for k in seeds])}"
          f"  SPL {st.mean(st.mean(d[k]['SPL']) for k in seeds):.1f}"
          f"  wrong Dones {st.mean(st.mean(d[k]['wrong_done']) for k in seeds):.1f}")
compare_test_lists(HERE, BASE, f"temp{CHOSEN}", "temperature 1 (before)", f"temperature {CHOSEN}", SEEDS)
