"""The cable names what is wrong with it: a tension beyond the tether's breaking load stops the run at the
cable with the tension, the strain and the breaking load (not at the vehicle, which used to refuse a
3918-degree pitch after the 200 % stretch of this case)."""
from __future__ import annotations

import pytest
from test_master_system import models  # noqa: F401  (fixture: the systems with FMUs built into a tmp folder)

from tethersim import cli
from tethersim.master.results import read_csv

pytestmark = pytest.mark.integration


def test_a_run_beyond_the_breaking_load_stops_at_the_cable_naming_it(models, tmp_path, capsys):
    out = tmp_path / "short.csv"
    code = cli.main(["run", str(models / "TetheredVehicle.ssd"), "--set", "cable.length=10", "--stop-time", "5",
                     "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 3
    line = next(line for line in err.splitlines() if line.startswith("tethersim: error:"))
    assert "FMU 'cable' returned Error" in line and "breaking load 1557 N" in line and "strain" in line
    assert "tension 199007 N (strain 199 %)" in line                 # 10 m of EA 1e5 N stretched to about 30 m
    assert "the tether would part (top = [0.0, 0.0, 0.0], end = [" in line and "length = 10.0 m)" in line
    assert "PITCH_LIMIT" not in err
    # at the first solve, during initialisation: no row to keep, and the CLI does not claim one
    assert "no rows: the run failed before its first one" in err and not out.exists()


def test_a_later_overload_keeps_the_rows_before_it(models, tmp_path, capsys):
    # 31 m of cable to a vehicle 30 m down, and a 40 N surge from rest: the tether runs out within a few
    # seconds (about 46 N, the thrust) and the run stops there, at the cable, with the rows up to it
    out = tmp_path / "run.csv"
    code = cli.main(["run", str(models / "TetheredVehicle.ssd"), "--set", "cable.length=31", "--set",
                     "cable.breaking_load=45", "--input", str(models / "manoeuvres" / "surge_step.csv"),
                     "--stop-time", "30", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 3 and "breaking load 45 N" in err and "fmi2DoStep" in err
    header, data = read_csv(out)
    assert len(data) > 5 and data[-1, 0] < 30.0
