"""A killed run is recognisable: SIGKILL during a long run leaves a CSV complete up to its last flushed
row, and a JSON that says the run never finished (status 'running' with the process gone), which
`tethersim plot` and `compare` report."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from test_master_system import models  # noqa: F401  (fixture: the systems with FMUs built into a tmp folder)

from tethersim import cli
from tethersim.master.results import read_csv, read_csv_rows, run_state

pytestmark = pytest.mark.integration


def test_a_run_killed_with_sigkill_is_told_from_a_running_one_and_read_up_to_its_cut(models, tmp_path, capsys):
    out = tmp_path / "long.csv"
    proc = subprocess.Popen([sys.executable, "-m", "tethersim.cli", "run", str(models / "Hovering.ssd"),
                             "--stop-time", "3000", "--progress", "off", "-o", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    meta_path = out.with_suffix(".json")
    try:
        deadline = time.monotonic() + 120.0
        meta = {}
        while time.monotonic() < deadline:          # until the JSON knows of a second flushed row batch
            if meta_path.is_file():
                try:
                    meta = json.loads(meta_path.read_text())
                except ValueError:
                    meta = {}
                if (meta.get("rows_flushed") or 0) > 100 and proc.poll() is None:
                    break
            time.sleep(0.2)
        assert meta.get("status") == "running" and meta.get("pid") == proc.pid
        state = run_state(out)
        assert state is not None and state.status == "running"        # alive: not yet called killed
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    meta = json.loads(meta_path.read_text())
    assert meta["status"] == "running" and meta["last_flushed_time"] > 0.0   # never set to a final status
    state = run_state(out)
    assert state.status == "killed" and state.last_time == meta["last_flushed_time"]
    header, data, _ = read_csv_rows(out)                  # complete rows, at least up to the last flush
    assert header[0] == "time" and data[-1, 0] >= meta["last_flushed_time"] and data[-1, 0] < 3000.0
    assert read_csv(out)[1].shape == data.shape
    assert cli.main(["plot", str(out), "--variables", "vehicle.x", "-o", str(tmp_path / "long.png")]) == 0
    err = capsys.readouterr().err
    assert "is cut" in err and "never finished" in err and (tmp_path / "long.png").is_file()
    cli.main(["compare", str(out), str(out)])
    assert "is cut" in capsys.readouterr().err


def test_a_csv_that_ends_inside_a_row_is_read_up_to_its_last_complete_row(tmp_path, capsys):
    path = tmp_path / "cut.csv"
    path.write_text("time,a.x\n0,1\n0.1,2\n0.2,3.00")        # killed while writing the last row
    header, data, cut = read_csv_rows(path)
    assert header == ["time", "a.x"] and data.tolist() == [[0.0, 1.0], [0.1, 2.0]] and cut
    assert cli.main(["plot", str(path), "-o", str(tmp_path / "cut.png")]) == 0
    assert "ends inside a row" in capsys.readouterr().err
