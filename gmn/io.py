"""Atomic file writes: a reader never sees a half-written file, a failed write leaves the old one."""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path
from typing import Iterable, Optional

DISK_FULL_ERRNOS = (errno.ENOSPC, errno.EDQUOT)


def os_error_in_chain(error: Optional[BaseException], errnos: Optional[Iterable[int]] = None) -> Optional[OSError]:
    """The first OSError in ``error``'s chain (``__cause__``, else ``__context__``), with an errno in
    ``errnos`` if given, else None. Libraries often re-raise a failed write as something else (torch's
    zip writer as ``RuntimeError: [enforce fail at inline_container.cc]``), keeping the OSError behind it."""
    wanted = None if errnos is None else set(errnos)
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, OSError) and (wanted is None or error.errno in wanted):
            return error
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return None


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to a temp file beside ``path``, then rename it over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
