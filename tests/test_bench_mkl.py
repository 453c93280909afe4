"""scripts/bench_mkl.py: its worker measures both settings in fresh processes; its table reader."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("bench_mkl", ROOT / "scripts" / "bench_mkl.py")
bench_mkl = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_mkl)


def test_the_table_reader_takes_the_first_table_only():
    text = ("Device: CPU\n\n| Method | Params (M) | steps/s |\n|---|---|---|\n| A | 1.0 | 12.5 [11–13] |\n"
            "| B (stream) | 2.0 | 100 |\n\nMemory: ...\n| A | 9 | 999 |\n")
    assert bench_mkl._table_rows(text, 2) == {"A": 12.5, "B (stream)": 100.0}


def test_the_worker_reports_its_setting_and_a_rate_per_shape_and_thread_count():
    for setting, status in (("0", "off"), ("1", ("on", "not applied: the shim could not"))):
        out = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench_mkl.py"), "--_worker", "matmul",
                              "--threads", "1"], env={**os.environ, "GMN_MKL_AVX512": setting},
                             capture_output=True, text=True, check=True)
        res = json.loads(out.stdout.strip().splitlines()[-1])
        assert res["status"].startswith(status)
        assert set(res["rates"]) == set(bench_mkl.SHAPES)
        assert all(r["1"] > 0 for r in res["rates"].values())
