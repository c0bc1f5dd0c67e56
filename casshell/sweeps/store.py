"""The checkpoint store of a sweep: one JSON file per finished task, named by its key.

Each record is written atomically (a temporary file in the same folder, then renamed)
as soon as its task has finished, so a run killed at any moment leaves only complete
records; rerunning the sweep skips every task whose record is there (a failed task too:
its reason is kept; ``retry_failed=True`` runs those again).  A record that cannot be
read (a file damaged outside casshell), or whose version or fields are not those this
casshell writes, counts as missing and is recomputed, with a warning.
"""
from __future__ import annotations

import warnings
from pathlib import Path

from ..errors import CasshellWarning, InputError
from ..files import check_folder
from ..results import strict_loads, write_json
from .task import RECORD_FORMAT, record_problem

__all__ = ["CheckpointStore"]


class CheckpointStore:
    """Records of finished tasks in the folder ``path`` (created if needed)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise InputError(f"checkpoint store {self.path} exists and is not a folder")
        check_folder(self.path)  # (created; InputError where it cannot be)

    def file(self, key: str) -> Path:
        return self.path / f"task-{key}.json"

    def get(self, key: str) -> dict | None:
        """The record of a task, or None if it is not there (or unreadable)."""
        try:
            data = strict_loads(self.file(key).read_text())
        except (OSError, ValueError, UnicodeDecodeError):
            return None
        if not isinstance(data, dict) or data.get("format") != RECORD_FORMAT or data.get("key") != key:
            return None
        why = record_problem(data)
        if why:
            warnings.warn(f"checkpoint record {self.file(key)} is not usable ({why}): the task "
                          f"is run again", CasshellWarning, stacklevel=2)
            return None
        return data

    def put(self, record: dict) -> Path:
        return write_json(self.file(record["key"]), record)

    def keys(self) -> set[str]:
        return {p.stem[len("task-"):] for p in self.path.glob("task-*.json")}
