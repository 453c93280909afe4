"""``gmn export`` and ``gmn edge-sim`` run without the trainer: no Lightning, no gmn.train, no gmn.rl."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import sys
    from gmn.cli import main

    main(["export", "--ckpt", CKPT, "--out", OUT, "--resnet", "false", "--verify_steps", "4"])
    main(["edge-sim", "--model", OUT, "--data_dir", DATA, "--episodes_per_room_type", "1", "--max_steps", "4",
          "--out", RESULTS])
    print(sorted({m if m.startswith("gmn.") else m.split(".")[0] for m in sys.modules
                  if m.split(".")[0] in ("lightning", "pytorch_lightning") or m.startswith(("gmn.train", "gmn.rl"))}))
""")


def test_export_and_edge_sim_import_no_lightning(tmp_path, edge_checkpoints, scene_root):
    out, results = tmp_path / "exported", tmp_path / "edge_sim.json"
    script = (f"CKPT, OUT, DATA, RESULTS = {str(edge_checkpoints['stream'])!r}, {str(out)!r}, {str(scene_root)!r}, "
              f"{str(results)!r}\n" + SCRIPT)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert (out / "gmn_model.json").is_file() and json.loads(results.read_text())["overall"]["ALL"]["n"] > 0
    assert proc.stdout.strip().splitlines()[-1] == "[]"  # the trainer's modules, if any were imported
