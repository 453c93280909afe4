"""MKL's float32 matrix products at AVX-512 speed on AMD CPUs (loaded by ``import gmn``, before torch).

torch's x86 wheels do their float32 ``Linear`` / ``matmul`` products in Intel MKL, which picks its
code path by CPU vendor: on an AMD CPU with AVX-512 (Zen 4 / Zen 5 EPYC, Ryzen 7000+) it runs its
generic path (``mkl_serv_cpu_detect()`` = 0), at 56–60 GFLOP/s on one core of the reference
machine where its AVX-512 path (7) gives 142–153 and onnxruntime's MLAS 156 (docs/training.md,
*MKL's code path on AMD CPUs*). MKL asks ``mkl_serv_intel_cpu_true()`` whether to trust the CPU's
feature flags; a one-line library that answers 1, loaded with global symbols before torch (so
torch's MKL binds to it), makes MKL dispatch on the flags alone — the same kernels it runs on
Intel CPUs with AVX-512, which this CPU has.

``GMN_MKL_AVX512``: ``auto`` (default: only on an AMD CPU whose flags include AVX-512 F, BW, DQ
and VL), ``1`` (always), ``0`` (never). It cannot act once torch is imported (MKL has bound its
symbols); ``status()`` says what happened, and the benchmarks print it.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import warnings
from pathlib import Path

from gmn import native

SHIM_SOURCE = "/* gmn.mkl_dispatch: MKL trusts the CPU's feature flags. */\nint mkl_serv_intel_cpu_true(void) { return 1; }\n"
AVX512_FLAGS = ("avx512f", "avx512bw", "avx512dq", "avx512vl")
ENV = "GMN_MKL_AVX512"

_status = "not tried"


def vendor() -> str:
    """The CPU's ``vendor_id`` from /proc/cpuinfo ('' where unknown)."""
    return native.cpuinfo_value("vendor_id")


def wanted(setting: str, cpu_vendor: str, flags: str) -> bool:
    """Whether to load the shim for ``GMN_MKL_AVX512=setting`` on a CPU (vendor id, cpuinfo flags)."""
    if setting not in ("auto", "0", "1"):
        raise ValueError(f"{ENV}={setting!r}: expected 'auto', '0' or '1'")
    if setting != "auto":
        return setting == "1"
    have = set(flags.split(":", 1)[-1].split())
    return cpu_vendor == "AuthenticAMD" and all(f in have for f in AVX512_FLAGS)


def enable() -> str:
    """Load the shim if wanted and still possible; returns (and keeps) the status line."""
    global _status
    setting = os.environ.get(ENV, "auto").strip().lower() or "auto"
    if not wanted(setting, vendor(), native.cpu_flags()):
        _status = f"off ({ENV}={setting}: MKL picks its own code path)"
    elif "torch" in sys.modules:
        _status = "not applied: torch was imported before gmn (import gmn first)"
    else:
        try:
            ctypes.CDLL(str(native.build("gmn_mkl_dispatch", SHIM_SOURCE, ["-O2", "-shared", "-fPIC"])),
                        mode=ctypes.RTLD_GLOBAL)
            _status = f"on ({ENV}={setting}: MKL dispatches on the CPU's feature flags)"
        except (OSError, subprocess.CalledProcessError) as e:  # no compiler: MKL keeps its own choice
            _status = f"not applied: the shim could not be built ({(getattr(e, 'stderr', '') or str(e)).strip()[:160]})"
            warnings.warn(f"gmn: {_status}; torch's float32 products run MKL's generic path on this CPU "
                          f"(2-3x slower; set {ENV}=0 to silence)", RuntimeWarning, stacklevel=2)
    return _status


def status() -> str:
    """What ``enable()`` did, plus the code path MKL chose (``mkl_serv_cpu_detect``) once torch is loaded."""
    path = mkl_code_path()
    return _status + ("" if path is None else f"; MKL code path {path}")


def mkl_code_path():
    """``mkl_serv_cpu_detect()`` of torch's MKL (0 = its generic path), or None (torch not loaded,
    or a torch without MKL)."""
    torch = sys.modules.get("torch")
    if torch is None:
        return None
    lib = Path(torch.__file__).parent / "lib" / "libtorch_cpu.so"
    try:
        return int(ctypes.CDLL(str(lib)).mkl_serv_cpu_detect())
    except (OSError, AttributeError):
        return None
