"""The manifest: one JSON line per input and run, appended as each input ends."""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

STATUSES = ("done", "skipped", "failed")


@dataclass
class Record:
    """What became of one input: ``status`` ("done", "skipped" or "failed"), the wall
    ``seconds`` it took, the skeletal mesh's ``spheres``/``edges``/``faces``, the ``warnings``
    it raised, the ``error`` that failed it, and when the record was written (``finished``, Unix
    seconds: a batch's progress over time)."""

    input: str
    status: str
    seconds: float = 0.0
    spheres: int | None = None
    edges: int | None = None
    faces: int | None = None
    warnings: list[str] = field(default_factory=list)
    error: str | None = None
    finished: float | None = None


class Manifest:
    """Appends ``Record`` lines to ``path``, each flushed to disk as it is written, so that a
    killed run keeps every record but perhaps its last, half-written line (``latest_records``
    skips it). Use as a context manager."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._file = path.open("a", encoding="utf-8")

    def write(self, record: Record) -> None:
        """Append ``record``, stamped with the time it is written, and flush it to disk."""
        record.finished = round(time.time(), 3)
        self._file.write(json.dumps(asdict(record), sort_keys=True) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def __enter__(self) -> Manifest:
        return self

    def __exit__(self, *exc: object) -> None:
        self._file.close()


def latest_records(path: Path) -> dict[str, dict]:
    """The last record of each input in the manifest at ``path`` (empty if there is none), by
    input name; lines that do not parse (a run killed while writing one) are skipped."""
    if not path.is_file():
        return {}
    latest: dict[str, dict] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(record, dict) and isinstance(record.get("input"), str):
            latest[record["input"]] = record
    return latest
