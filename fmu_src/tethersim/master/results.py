"""Recording (libcosim's *observer*): results streamed to CSV, run metadata to JSON.

The CSV has `time` first and one column per recorded `component.variable`. Rows are written as
the run goes and flushed at least every FLUSH_INTERVAL seconds of wall time, so an interrupted
run keeps what it computed (at most that much is lost on a hard kill). Memory does not grow with
the run: no row is kept.

The JSON beside it says "running" from the start, with the process id and, at every flush, the time
of the last row on disk; only the end of the run sets its final status. So a run that was killed
(SIGKILL, a crash: no final status) is told from a live one by run_state(): "running" only while
that process lives. read_csv reads a cut CSV up to its last complete row.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

FLUSH_INTERVAL = 1.0   # [s] wall time between flushes


class CsvRecorder:
    """Streams rows of (time, values...) to path."""

    def __init__(self, path: Path, columns: list[str], on_flush: Callable[[float, int], None] | None = None):
        """on_flush(t, rows): called after each periodic flush with the time of the last row written."""
        self.path = Path(path)
        self._on_flush = on_flush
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
            if self._on_flush is not None:
                self._on_flush(row[0], self.rows)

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
    (other tools write "time, x"); numpy's ValueError for rows that are not numbers. A last row cut short
    (a run killed while writing it: no line end) is left out: see read_csv_rows."""
    header, data, _ = read_csv_rows(path)
    return header, data


def read_csv_rows(path: Path):
    """(columns, data, cut): as read_csv, and cut True when the file ended inside a row (left out)."""
    import io

    import numpy as np

    text = Path(path).read_text()
    head, _, body = text.partition("\n")
    header = [cell.strip() for cell in head.strip().split(",")]
    cut = bool(body) and not body.endswith("\n")
    if cut:
        body = body[:body.rfind("\n") + 1]
    data = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2) if body.strip() else \
        np.empty((0, len(header)))
    return header, data, cut


@dataclass(frozen=True)
class RunState:
    """What the JSON beside a results CSV says about its run. status: completed / failed / interrupted
    / running (its process alive) / killed (status running, but its process is gone: a SIGKILL or a
    crash); last_time [s]: the time of the last row known on disk (None if not recorded)."""

    status: str
    last_time: float | None
    message: str


def run_state(csv_path: Path) -> RunState | None:
    """The state of the run that wrote csv_path (its .json beside it), or None without one."""
    json_path = Path(csv_path).with_suffix(".json")
    try:
        meta = json.loads(json_path.read_text())
    except (OSError, ValueError):
        return None
    status = meta.get("status")
    last = meta.get("end_time") if status != "running" else meta.get("last_flushed_time")
    if status == "running" and not _alive(meta.get("pid"), meta.get("host")):
        return RunState("killed", last, f"the run that wrote it never finished (status 'running' in {json_path.name}, "
                                        f"its process {meta.get('pid')} is gone: killed or crashed); "
                                        f"last flushed row t = {last} s")
    if status == "completed":
        return RunState(status, last, "completed")
    return RunState(status or "unknown", last, f"the run {status} at t = {last} s"
                    + (f": {meta['error']}" if meta.get("error") else ""))


def _alive(pid, host) -> bool:
    """Is process pid on host alive? True when that cannot be told here (another machine, no pid)."""
    if (host is not None and host != os.uname().nodename) or not isinstance(pid, int):
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True   # it exists, under another user
    return True


def cut_note(csv_path: Path, data, cut: bool) -> str | None:
    """One line saying that csv_path holds a cut run (killed, failed, interrupted, or a last row cut short),
    up to which time it goes; None for a completed run (or a file without a JSON beside it that ends
    with a complete row). data, cut: what read_csv_rows(csv_path) gave (the file is not read again)."""
    state = run_state(csv_path)
    last = float(data[-1, 0]) if data.size else None
    if state is not None and state.status not in ("completed", "running"):
        return f"note: {csv_path} is cut: {state.message}; read up to its last complete row, t = {last} s"
    if cut:
        return f"note: {csv_path} ends inside a row (a run cut while writing); read up to t = {last} s"
    return None
