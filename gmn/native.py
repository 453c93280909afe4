"""Small C libraries compiled on first use with the system C compiler, cached per source and CPU.

Used by the fused selective scan (``gmn.models.selective_scan``) and the MKL dispatch shim
(``gmn.mkl_dispatch``). No torch here: the shim must be built before torch is imported.
The cache is ``$GMN_KERNEL_CACHE`` (default ``~/.cache/gmn/kernels``); a library is keyed by its
source, flags and this CPU's flags, so a changed source or a different host builds afresh.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import tempfile
from pathlib import Path


def cache_dir() -> Path:
    return Path(os.environ.get("GMN_KERNEL_CACHE", Path.home() / ".cache" / "gmn" / "kernels"))


def cpuinfo_line(field: str) -> str:
    """The first /proc/cpuinfo line of ``field`` (``"flags"``, ``"vendor_id"``, ``"model name"``), whole;
    empty where there is none (not Linux, or unreadable)."""
    try:
        return next(l for l in Path("/proc/cpuinfo").read_text().splitlines() if l.startswith(field))
    except (OSError, StopIteration):
        return ""


def cpuinfo_value(field: str) -> str:
    """The value of ``cpuinfo_line(field)`` after its colon ('' where there is none)."""
    return cpuinfo_line(field).partition(":")[2].strip()


def cpu_flags() -> str:
    """The ``flags`` line of /proc/cpuinfo (empty where there is none: not Linux, or unreadable)."""
    return cpuinfo_line("flags")


def build(stem: str, source: str, flags: list[str]) -> Path:
    """Path of the shared library compiled from C ``source`` with ``flags`` (built once, cached).

    Raises ``OSError`` (no compiler) or ``subprocess.CalledProcessError`` (it failed; its stderr
    says why). The build writes into a temporary folder and renames the finished file, so
    concurrent builders each see a complete library or none."""
    cpu = (platform.processor() or platform.machine()) + cpu_flags()
    key = hashlib.sha256("\n".join([source, " ".join(flags), cpu]).encode()).hexdigest()[:16]
    path = cache_dir() / f"{stem}_{key}.so"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        compiler = os.environ.get("CC", "cc")
        with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
            src, out = Path(tmp) / f"{stem}.c", Path(tmp) / f"{stem}.so"
            src.write_text(source)
            subprocess.run([compiler, *flags, str(src), "-o", str(out)], check=True, capture_output=True, text=True)
            os.replace(out, path)
    return path
