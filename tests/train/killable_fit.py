"""`gmn fit` for the kill-and-resume tests, run as a script: ``python killable_fit.py PROGRESS [SLOW] -- FIT_ARGS``.

After every training update it appends ``<updates> <env_steps>`` to PROGRESS (flushed, fsync'ed:
what had certainly been done when the process was killed). With SLOW, every checkpoint write is
slowed down (64 KiB per 20 ms) and ``<PROGRESS>.writing`` is created when a write starts, so the
test can kill the process in the middle of a write.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path


def main() -> None:
    sep = sys.argv.index("--")
    progress, slow = Path(sys.argv[1]), "slow" in sys.argv[2:sep]
    fit_args = sys.argv[sep + 1:]

    from gmn.train import checkpoint_io
    from gmn.train.module import NavigationModule

    if slow:
        class SlowFile:
            def __init__(self, f):
                self.f = f

            def write(self, b):
                (progress.parent / (progress.name + ".writing")).touch()
                view = memoryview(b)
                for i in range(0, len(view), 1 << 16):
                    self.f.write(view[i:i + (1 << 16)])
                    time.sleep(0.02)
                return len(view)

            def __getattr__(self, name):
                return getattr(self.f, name)

            def __enter__(self):
                return self

            def __exit__(self, *exc):
                self.f.close()

        real_open = checkpoint_io._open_for_write
        checkpoint_io._open_for_write = lambda path: SlowFile(real_open(path))

    def on_train_batch_end(self, outputs, batch, batch_idx):
        with open(progress, "a") as f:
            f.write(f"{self.updates} {self.env_steps}\n")
            f.flush()
            os.fsync(f.fileno())

    NavigationModule.on_train_batch_end = on_train_batch_end
    from gmn.cli import main as gmn_main

    gmn_main(["fit", *fit_args])


if __name__ == "__main__":
    main()
