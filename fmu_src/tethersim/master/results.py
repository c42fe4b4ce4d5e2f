"""Recording (libcosim's *observer*): results streamed to CSV, run metadata to JSON.

The CSV has `time` first and one column per recorded `component.variable`. Rows are written as
the run goes and flushed at least every FLUSH_INTERVAL seconds of wall time, so an interrupted
run keeps what it computed (at most that much is lost on a hard kill). Memory does not grow with
the run: no row is kept.
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

FLUSH_INTERVAL = 1.0   # [s] wall time between flushes


class CsvRecorder:
    """Streams rows of (time, values...) to path."""

    def __init__(self, path: Path, columns: list[str]):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.columns = ["time"] + list(columns)
        self._file = open(self.path, "w", newline="", buffering=1 << 16)
        self._file.write(",".join(self.columns) + "\n")
        self._format = ",".join(["%.17g"] * len(self.columns)) + "\n"
        self._next_flush = time.monotonic() + FLUSH_INTERVAL
        self.rows = 0

    def write(self, row: tuple) -> None:
        """row = (t, v1, v2, ...) in column order."""
        self._file.write(self._format % row)
        self.rows += 1
        now = time.monotonic()
        if now >= self._next_flush:
            self._file.flush()
            self._next_flush = now + FLUSH_INTERVAL

    def close(self) -> None:
        if not self._file.closed:
            self._file.flush()
            self._file.close()


def write_metadata(path: Path, metadata: dict[str, Any]) -> None:
    """Write the run's metadata as JSON (atomically: a reader never sees half a file)."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(metadata, indent=2, sort_keys=False, default=str) + "\n")
    tmp.replace(path)


def read_csv(path: Path):
    """(columns, data) of a results CSV; data is a float array (rows, columns). Header cells are stripped
    (other tools write "time, x"); numpy's ValueError for rows that are not numbers."""
    import numpy as np

    path = Path(path)
    with open(path) as f:
        header = [cell.strip() for cell in f.readline().strip().split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header, data
