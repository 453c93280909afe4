#!/bin/bash
# data/qs18: the quickstart's 40 scenes (hard links) plus scenes 11-18 of each room type (same generator seed 0,
# scene seeds depend on (seed, name) only), all 15 non-val/test scenes per type in train; val (8, 10) and test (9)
# are the quickstart's own, so the val episode lists are the same.
set -eu
cd "$(dirname "$0")/../../.."
cp -al data/quickstart data/qs18 && rm -f data/qs18/.gmn-synth.lock
.venv/bin/gmn data synth --out data/qs18 --scenes_per_type 18 --room_size "[2.0, 3.0]" --images false
.venv/bin/python - <<'P'
import json
o = (0, 200, 300, 400)  # room-type offsets: kitchen, living room, bedroom, bathroom
s = {"train": [f"FloorPlan{b + k}" for b in o for k in [*range(1, 8), *range(11, 19)]],
     "val": [f"FloorPlan{b + k}" for b in o for k in (8, 10)], "test": [f"FloorPlan{b + 9}" for b in o]}
old = json.load(open("data/quickstart/splits.json"))
assert s["val"] == old["val"] and s["test"] == old["test"]
json.dump(s, open("data/qs18/splits.json", "w"))
P
