"""The two new seeds (5, 6) beside the five the temperature was chosen with (0-4), at temperature 0.4 and 1."""
import statistics as st, sys
from pathlib import Path
sys.path.insert(0, "docs/results/quickstart_stop_offset")
from helpers import fmt, ours, paired  # noqa: E402
HERE, TEMP, EMA = Path("docs/results/quickstart_new_seeds"), Path("docs/results/quickstart_temperature"), Path("docs/results/quickstart_ema")


def files(lst, t):  # seeds 0-4 then 5, 6
    old = [TEMP / f"seed{s}_{lst}_temp0.4.md" if t == "0.4" else EMA / f"seed{s}_{lst}.md" for s in range(5)]
    new = [HERE / "runs/full" / f"seed{s}" / "test_results.md" if (lst, t) == ("test200", "0.4") else HERE / f"seed{s}_{lst}_temp{t}.md"
           for s in (5, 6)]
    return [ours(f) for f in old], [ours(f) for f in new]


for lst, name in (("test200", "test (200)"), ("gen1_test100", "other generator (100)")):
    o4, n4 = files(lst, "0.4"); o1, n1 = files(lst, "1.0")
    rule = n4[0][4]
    print(f"{name}: rule {rule:.1f} / SPL {n4[0][7]:.1f}")
    print(f"  new seeds 5, 6: sampled T 1 -> 0.4: {' / '.join(f'{a[0]:.1f} -> {b[0]:.1f}' for a, b in zip(n1, n4))};"
          f" SPL {' / '.join(f'{a[6]:.1f} -> {b[6]:.1f}' for a, b in zip(n1, n4))}; greedy {' / '.join(f'{b[1]:.1f}' for b in n4)}")
    for label, xs in (("sampled at 0.4", [x[0] for x in o4 + n4]), ("sampled at 1", [x[0] for x in o1 + n1]),
                      ("greedy", [x[1] for x in o4 + n4])):
        print(f"  seven seeds, {label}: {fmt(xs)}  margin {st.mean(xs) - rule:+.1f} (standard error {st.stdev(xs) / len(xs) ** 0.5:.1f})")
    print(f"  seven seeds, SPL at 0.4: {st.mean(x[6] for x in o4 + n4):.1f}, at 1: {st.mean(x[6] for x in o1 + n1):.1f};"
          f" paired SR {paired([x[0] for x in o4 + n4], [x[0] for x in o1 + n1])},"
          f" SPL {paired([x[6] for x in o4 + n4], [x[6] for x in o1 + n1])}")
