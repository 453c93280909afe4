"""Checkpoint writing that never leaves a half-written file: write to a temp file, then rename.

The temp file sits beside the target (same file system, so ``os.replace`` is atomic), is flushed
and fsync'ed before the rename, and is removed if anything fails; the previous checkpoint stays
until the new one is whole. A full disk is reported as such, naming the file, instead of torch's
``[enforce fail at inline_container.cc]``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any, Optional

import torch
from lightning.pytorch.plugins.io import TorchCheckpointIO

from gmn.io import DISK_FULL_ERRNOS, os_error_in_chain

TMP_SUFFIX = ".tmp"


def _open_for_write(path: str):
    """The temp file's handle (a function of its own so a test can put a full disk under it)."""
    return open(path, "wb")


def stale_temp_files(directory: str | os.PathLike) -> list[Path]:
    """Temp files a killed writer left in ``directory`` (``.<name>.<random>.tmp``)."""
    d = Path(directory)
    return sorted(p for p in d.glob(f".*.ckpt.*{TMP_SUFFIX}") if p.is_file()) if d.is_dir() else []


class AtomicCheckpointIO(TorchCheckpointIO):
    def save_checkpoint(self, checkpoint: dict[str, Any], path, storage_options: Optional[Any] = None) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TMP_SUFFIX)
        os.close(fd)
        try:
            with _open_for_write(tmp) as f:
                torch.save(checkpoint, f)
                f.flush()
                os.fsync(f.fileno())  # the rename must not become visible before the data (power loss)
            os.replace(tmp, path)  # atomic on POSIX: the old checkpoint stays until the new one is whole
        except Exception as e:  # noqa: BLE001 - re-raised, naming the file
            cause = os_error_in_chain(e)  # torch's zip writer hides it in a RuntimeError
            if cause is None:
                raise
            full = cause.errno in DISK_FULL_ERRNOS
            what = "no space left on device" if full else (cause.strerror or str(cause))
            hint = f"; free space in {path.parent}" if full else ""
            raise OSError(cause.errno, f"{what} while writing {path} (the previous checkpoint there, if any, "
                                       f"is intact{hint})") from e
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
