"""Data-parallel training on 2 CPU processes (gloo): parameters stay identical across ranks.

Each rank steps its own environments with its own seed (seed + 1000·rank), so the ranks see
different rollouts; identical weights after several updates mean the gradients were averaged.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from train_helpers import debug_args


def test_ddp_two_cpu_ranks_stay_in_sync(tiny_data, tmp_path):
    digest = tmp_path / "digest"
    gmn = Path(sys.executable).with_name("gmn")
    cmd = [str(gmn), "fit", *debug_args(tiny_data, tmp_path / "run"),
           "--trainer.strategy", "ddp", "--trainer.devices", "2", "--trainer.accelerator", "cpu",
           "--model.algo.total_env_steps", "96",
           "--trainer.callbacks+=gmn.train.callbacks.ParameterDigest", "--trainer.callbacks.out_dir", str(digest)]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ranks = [json.loads((digest / f"rank{r}.json").read_text()) for r in (0, 1)]
    assert all(r["world_size"] == 2 for r in ranks)
    # 96 env steps = 3 updates of 2 ranks × 2 envs × 8 steps.
    assert [r["updates"] for r in ranks] == [3, 3]
    assert ranks[0]["digest"] == ranks[1]["digest"]
    # The learning-curve callback (rank 0 draws; trainer.log_dir is a collective) neither hangs nor skips.
    assert (tmp_path / "run" / "learning_curve.png").is_file()
