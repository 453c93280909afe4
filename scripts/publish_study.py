"""Copy a study's results into the repository and render its report there.

    python scripts/publish_study.py runs/studies/ablations docs/results/ablations [--memory_length 8]

A study whose YAML has ``publish: DEST`` does this by itself after every finished run
(docs/studies.md); this script is for a study without it, or to publish again by hand.
Copies the study YAML and status (``study.yaml``, ``study.json``) and, for every finished run, what
``gmn.study.publish_run`` keeps (``run.json``, stage configs, ``test_results.md``, a compact
``test_results.json``) into ``DEST/runs/<row>/seed<k>/``; then ``gmn report --runs DEST/runs --out DEST``.
Checkpoints, logs and learning curves stay in the study folder. Every file is written atomically.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gmn.eval.report import report
from gmn.io import atomic_write_text
from gmn.study import publish_run


def publish(study: Path, dest: Path, memory_length: int | None = None) -> dict:
    runs = sorted(p.parent for p in study.glob("*/seed*/test_results.json"))
    if not runs:
        raise SystemExit(f"publish_study: no finished run (<row>/seed<k>/test_results.json) in {study}")
    for name in ("study.yaml", "study.json"):
        if (study / name).is_file():
            atomic_write_text(dest / name, (study / name).read_text())
    for run in runs:
        publish_run(run, dest / "runs" / run.relative_to(study))
    return report([str(dest / "runs")], out=str(dest), memory_length=memory_length)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("study", type=Path, help="the study folder (gmn study's out)")
    ap.add_argument("dest", type=Path, help="where the results go, e.g. docs/results/ablations")
    ap.add_argument("--memory_length", type=int, default=None, help="the T whose runs fill the tables")
    a = ap.parse_args()
    publish(a.study, a.dest, a.memory_length)


if __name__ == "__main__":
    main()
