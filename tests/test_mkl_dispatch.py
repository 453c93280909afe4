"""gmn.mkl_dispatch: MKL's AVX-512 products on AMD CPUs, loaded by ``import gmn`` before torch."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from gmn import mkl_dispatch

AMD_AVX512 = "flags\t\t: fpu sse2 avx avx2 fma avx512f avx512dq avx512cd avx512bw avx512vl avx512_bf16"
AMD_AVX2 = "flags\t\t: fpu sse2 avx avx2 fma"


@pytest.mark.parametrize("setting, vendor, flags, expected", [
    ("auto", "AuthenticAMD", AMD_AVX512, True),
    ("auto", "AuthenticAMD", AMD_AVX2, False),  # MKL's AVX2 choice on AMD is left alone
    ("auto", "AuthenticAMD", AMD_AVX512.replace(" avx512bw", ""), False),
    ("auto", "GenuineIntel", AMD_AVX512, False),  # MKL trusts Intel CPUs already
    ("auto", "", "", False),  # no /proc/cpuinfo
    ("1", "GenuineIntel", AMD_AVX2, True),
    ("0", "AuthenticAMD", AMD_AVX512, False),
])
def test_wanted(setting, vendor, flags, expected):
    assert mkl_dispatch.wanted(setting, vendor, flags) is expected


def test_a_bad_setting_names_the_variable():
    with pytest.raises(ValueError, match="GMN_MKL_AVX512='yes': expected 'auto', '0' or '1'"):
        mkl_dispatch.wanted("yes", "AuthenticAMD", AMD_AVX512)


_PROBE = """
import json, sys
first = sys.argv[1]
if first == "torch":
    import torch, gmn
else:
    import gmn, torch
from gmn import mkl_dispatch
torch.manual_seed(0)
a, w = torch.randn(300, 256, dtype=torch.float64).float(), torch.randn(512, 256, dtype=torch.float64).float()
y = torch.nn.functional.linear(a, w)
print(json.dumps({"status": mkl_dispatch.status(), "path": mkl_dispatch.mkl_code_path(),
                  "y": y[::37, ::61].flatten().tolist()}))
"""


def _probe(setting: str, first: str = "gmn") -> dict:
    env = {**os.environ, "GMN_MKL_AVX512": setting}
    out = subprocess.run([sys.executable, "-c", _PROBE, first], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_shim_changes_mkls_code_path_not_the_products():
    off, on = _probe("0"), _probe("1")
    assert off["status"].startswith("off (GMN_MKL_AVX512=0")
    assert on["status"].startswith("on (GMN_MKL_AVX512=1") or on["status"].startswith("not applied: the shim could not")
    assert on["y"] == pytest.approx(off["y"], rel=1e-5, abs=1e-4)  # the same products, other kernels
    if on["status"].startswith("on") and off["path"] is not None:  # a torch with MKL
        assert on["path"] >= off["path"]
        if mkl_dispatch.vendor() == "AuthenticAMD":  # on AMD, MKL's own choice is a lesser path
            assert on["path"] > off["path"]


def test_torch_imported_first_is_reported_not_silent():
    late = _probe("1", first="torch")
    assert late["status"].startswith("not applied: torch was imported before gmn")


def test_the_test_session_itself_got_the_dispatch():
    # conftest imports gmn before anything loads torch, so the suite runs on the kernels users get
    assert not mkl_dispatch.status().startswith("not applied: torch was imported"), mkl_dispatch.status()


def test_no_compiler_warns_and_leaves_mkl_alone(tmp_path):
    env = {**os.environ, "GMN_MKL_AVX512": "1", "GMN_KERNEL_CACHE": str(tmp_path), "CC": str(tmp_path / "no-such-cc")}
    code = "import warnings; warnings.simplefilter('always'); import gmn; from gmn import mkl_dispatch; print(mkl_dispatch.status())"
    out = subprocess.run([sys.executable, "-W", "always", "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.startswith("not applied: the shim could not be built")
    assert "RuntimeWarning" in out.stderr and "GMN_MKL_AVX512=0 to silence" in out.stderr
