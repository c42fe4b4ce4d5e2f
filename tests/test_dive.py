"""A dive from just below the top in a strong current: the co-simulation runs through (issue: the cable
could not be solved with the vehicle 2 m below the top and 58 m of slack tether streamed by the current,
and the run stopped at t = 0)."""
from __future__ import annotations

import numpy as np
import pytest
from test_master_system import models  # noqa: F401  (fixture: the systems with FMUs built into a tmp folder)

from tethersim import cli
from tethersim.master.results import read_csv

pytestmark = pytest.mark.integration

#: 25 N of heave thrust (body z, down) from t = 0, held for the 60 s run.
DIVE_TABLE = ("time,vehicle.tau_X,vehicle.tau_Y,vehicle.tau_Z,vehicle.tau_K,vehicle.tau_M,vehicle.tau_N\n"
              "0,0,0,25,0,0,0\n60,0,0,25,0,0,0\n")


@pytest.mark.parametrize("speed", [0.5, 0.8])
def test_a_dive_from_2_m_below_the_top_runs_through_in_a_strong_current(models, tmp_path, capsys, speed):
    table = tmp_path / "dive.csv"
    table.write_text(DIVE_TABLE)
    out = tmp_path / "dive_result.csv"
    code = cli.main(["run", str(models / "TetheredVehicle.ssd"), "--set", "vehicle.z0=2", "--set",
                     f"current_x={speed}", "--input", str(table), "--stop-time", "60", "-o", str(out),
                     "--progress", "off"])
    err = capsys.readouterr().err
    assert code == 0, err
    header, data = read_csv(out)
    col = {name: i for i, name in enumerate(header)}
    assert data[-1, 0] == pytest.approx(60.0) and len(data) == 601
    force = data[:, [col["cable.end_force_x"], col["cable.end_force_y"], col["cable.end_force_z"]]]
    assert np.all(np.isfinite(force))
    # at the start the slack tether streams downstream: it pulls the vehicle with the current (+x), and
    # the vehicle, thrusting down, dives
    assert force[0, 0] > 0.0
    assert data[-1, col["vehicle.z"]] > 10.0
