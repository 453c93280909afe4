"""MKL's code path on this CPU, off and on side by side: matrix products, training steps, Table I.

    python scripts/bench_mkl.py [--rounds 2] [--threads 1 2]
        [--train "--data_dir data/quickstart --iters 3 --warmup 4 --threads 2"] [--complexity]

``gmn.mkl_dispatch`` acts per process (before torch loads), so each measurement runs in a fresh
subprocess with ``GMN_MKL_AVX512=0`` (MKL's own choice) and then ``=1`` (the shim), alternating
for ``--rounds`` rounds so that a change of load hits both; the tables give the median of the
rounds. Measured: torch's float32 ``linear`` rate (best of 20 calls) on the shapes that dominate
the models; with ``--train`` the rows of ``scripts/bench_train.py`` run with those arguments;
with ``--complexity`` the steps/s of ``gmn complexity --config configs/ai2thor.yaml
--memory_length 35`` (Table I). The load average is printed (docs/training.md, *MKL's code path
on AMD CPUs*).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = ("0", "1")
SHAPES = {  # (rows, in, out): the products that dominate the models' steps
    "square 1024³": (1024, 1024, 1024),
    "paper window in-proj 770×256→1024": (770, 256, 1024),
    "paper LSTM input 4×3136→2048": (4, 3136, 2048),
    "quickstart rollout 352×64→256": (352, 64, 256),
}


def _worker_matmul(threads: list[int]) -> None:
    """Print {"status": ... (with MKL's code path), "rates": {shape: {threads: GFLOP/s}}} (this process)."""
    import gmn  # noqa: F401  before torch
    import torch

    from gmn import mkl_dispatch

    rates = {}
    for name, (m, k, n) in SHAPES.items():
        a, w = torch.randn(m, k), torch.randn(n, k)
        rates[name] = {}
        for t in threads:
            torch.set_num_threads(t)
            for _ in range(3):
                torch.nn.functional.linear(a, w)
            best = float("inf")
            for _ in range(20):
                t0 = time.perf_counter()
                torch.nn.functional.linear(a, w)
                best = min(best, time.perf_counter() - t0)
            rates[name][str(t)] = 2 * m * k * n / best / 1e9
    print(json.dumps({"status": mkl_dispatch.status(), "rates": rates}))


def _run(cmd: list[str], setting: str) -> str:
    env = {**os.environ, "GMN_MKL_AVX512": setting}
    out = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"bench_mkl: {' '.join(cmd)} (GMN_MKL_AVX512={setting}) failed:\n{out.stderr[-2000:]}")
    return out.stdout


def _table_rows(text: str, value_col: int) -> dict[str, float]:
    """{first cell: float of column ``value_col``} of the first Markdown table in ``text``."""
    rows, started = {}, False
    for line in text.splitlines():
        if not line.startswith("|"):
            if started:
                break  # the first table only
            continue
        started = True
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) > value_col and not set(cells[0]) <= set("-") and cells[0] not in ("config", "Method"):
            m = re.match(r"[-+]?\d+(\.\d+)?", cells[value_col])
            if m:
                rows[cells[0]] = float(m.group(0))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--train", default=None, help="arguments of scripts/bench_train.py (its rows off and on)")
    ap.add_argument("--complexity", action="store_true", help="also gmn complexity's Table I steps/s")
    ap.add_argument("--_worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args._worker == "matmul":
        return _worker_matmul(args.threads)

    load0 = os.getloadavg()
    matmul = {s: [] for s in SETTINGS}
    train = {s: [] for s in SETTINGS}
    table1 = {s: [] for s in SETTINGS}
    info = {}
    for _ in range(args.rounds):
        for s in SETTINGS:
            cmd = [sys.executable, __file__, "--_worker", "matmul", "--threads", *map(str, args.threads)]
            res = json.loads(_run(cmd, s).strip().splitlines()[-1])
            info[s] = res
            matmul[s].append(res["rates"])
            if args.train is not None:
                train[s].append(_table_rows(_run([sys.executable, "scripts/bench_train.py", *shlex.split(args.train)], s), 2))
            if args.complexity:
                cmd = [sys.executable, "-m", "gmn.cli", "complexity", "--config", "configs/ai2thor.yaml", "--memory_length", "35"]
                table1[s].append(_table_rows(_run(cmd, s), 4))
    med = statistics.median
    print(f"\n# {args.rounds} rounds, GMN_MKL_AVX512=0 and =1 alternating, each a fresh process; load average "
          f"{load0[0]:.2f} before, {os.getloadavg()[0]:.2f} after")
    for s in SETTINGS:
        print(f"# GMN_MKL_AVX512={s}: {info[s]['status']}")
    print("\n| float32 linear, best of 20 (GFLOP/s) | threads | MKL's choice | shim | ratio |\n|---|---|---|---|---|")
    for name in SHAPES:
        for t in map(str, args.threads):
            off, on = (med(r[name][t] for r in matmul[s]) for s in SETTINGS)
            print(f"| {name} | {t} | {off:.1f} | {on:.1f} | {on / off:.2f}× |")
    for title, runs in (("bench_train.py " + (args.train or ""), train), ("gmn complexity (Table I)", table1)):
        if not runs["0"] or not runs["0"][0]:
            continue
        unit = "env steps/s" if runs is train else "steps/s"
        print(f"\n| {title}: {unit} | MKL's choice | shim | ratio |\n|---|---|---|---|")
        for row in runs["0"][0]:
            off, on = (med(r[row] for r in runs[s] if row in r) for s in SETTINGS)
            print(f"| {row} | {off:.1f} | {on:.1f} | {on / off:.2f}× |")


if __name__ == "__main__":
    main()
