"""A CSV logger that continues a run's ``metrics.csv`` on resume instead of deleting it.

Lightning's ``CSVLogger`` pointed at an existing version folder deletes its ``metrics.csv``.
``ResumedCSVLogger`` keeps it, drops the rows logged after the checkpoint being resumed (they
belong to the lost stretch after it, and are logged again), and appends. ``gmn fit --ckpt_path``
puts it in place of a ``CSVLogger`` of the resumed run (``gmn.train.cli``).
"""

from __future__ import annotations

import csv
import io
import os
from typing import Optional

from lightning.pytorch.loggers import CSVLogger
from lightning.pytorch.loggers.csv_logs import ExperimentWriter

from gmn.io import atomic_write_text


class _AppendingWriter(ExperimentWriter):
    def __init__(self, log_dir: str, resume_env_steps: Optional[float]) -> None:
        self._resume_env_steps = resume_env_steps
        super().__init__(log_dir)

    def _check_log_dir_exists(self) -> None:  # Lightning's deletes metrics.csv here
        if not os.path.isfile(self.metrics_file_path):
            return
        with open(self.metrics_file_path, newline="") as f:
            reader = csv.DictReader(f)
            header = list(reader.fieldnames or [])
            rows = list(reader)
        if self._resume_env_steps is not None:
            rows = [r for r in rows if not r.get("env_steps") or float(r["env_steps"]) <= self._resume_env_steps]
        self.metrics_keys = header
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=header)
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(self.metrics_file_path, buf.getvalue())


class ResumedCSVLogger(CSVLogger):
    """``CSVLogger`` that appends to an existing ``metrics.csv`` (rows after ``resume_env_steps`` dropped)."""

    def __init__(self, *args, resume_env_steps: Optional[float] = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._resume_env_steps = resume_env_steps

    @property
    def experiment(self) -> _AppendingWriter:
        if self._experiment is None:
            os.makedirs(self.root_dir, exist_ok=True)
            self._experiment = _AppendingWriter(log_dir=self.log_dir, resume_env_steps=self._resume_env_steps)
        return self._experiment

    @classmethod
    def like(cls, logger: CSVLogger, version, resume_env_steps: Optional[float]) -> "ResumedCSVLogger":
        """The same logger (folder, name, prefix, flush interval) pointed at ``version``."""
        return cls(save_dir=logger._root_dir, name=logger._name, version=version, prefix=logger._prefix,
                   flush_logs_every_n_steps=logger._flush_logs_every_n_steps, resume_env_steps=resume_env_steps)


def logger_kind(class_name: str) -> str:
    """A logger class as the YAML names it: the ``ResumedCSVLogger`` a resume puts in place is the
    config's ``CSVLogger``. Checkpoints record this name and resumes match on it, so the second and
    later resumes find the run again (checkpoints from before recorded the subclass: also matched)."""
    return CSVLogger.__name__ if class_name == ResumedCSVLogger.__name__ else class_name
