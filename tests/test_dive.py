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


#: Initial heading [rad]: 1 degree off the current. The vehicle has no autopilot here, and facing exactly
#: into the current it sits on an unstable equilibrium (it weathervanes as soon as anything breaks the
#: symmetry): started exactly symmetric in 0.8 m/s it stays symmetric (the cable's forces have y = 0 to the
#: bit) and pitches up to the Euler-angle limit (see the test below). This test's earlier version (heading
#: 0) got through only because the cable's multiple-shooting start, with finite-difference Jacobians, left
#: a y-force of 1e-35 N at t = 0, which that instability grew until the vehicle turned downstream at 30 s.
HEADING = 0.0174533


def _dive(models, tmp_path, speed, heading):
    table = tmp_path / "dive.csv"
    table.write_text(DIVE_TABLE)
    out = tmp_path / "dive_result.csv"
    code = cli.main(["run", str(models / "TetheredVehicle.ssd"), "--set", "vehicle.z0=2", "--set",
                     f"vehicle.psi0={heading}", "--set", f"current_x={speed}", "--input", str(table),
                     "--stop-time", "60", "-o", str(out), "--progress", "off"])
    header, data = read_csv(out)
    return code, {name: i for i, name in enumerate(header)}, data


@pytest.mark.parametrize("speed", [0.5, 0.8])
def test_a_dive_from_2_m_below_the_top_runs_through_in_a_strong_current(models, tmp_path, capsys, speed):
    code, col, data = _dive(models, tmp_path, speed, HEADING)
    err = capsys.readouterr().err
    assert code == 0, err
    assert data[-1, 0] == pytest.approx(60.0) and len(data) == 601
    force = data[:, [col["cable.end_force_x"], col["cable.end_force_y"], col["cable.end_force_z"]]]
    assert np.all(np.isfinite(force))
    # at the start the slack tether streams downstream: it pulls the vehicle with the current (+x), and
    # the vehicle, thrusting down, dives
    assert force[0, 0] > 0.0
    assert data[-1, col["vehicle.z"]] > 10.0
    # and it weathervanes: within 20 s it faces downstream
    assert abs(abs(np.degrees(data[200, col["vehicle.psi"]])) - 180.0) < 20.0


def test_started_exactly_into_a_strong_current_the_open_loop_vehicle_pitches_up_to_its_limit(
        models, tmp_path, capsys):
    """The same dive at heading 0 in 0.8 m/s: symmetric to the bit, the cable solved at every step, the
    run stopped by the vehicle's pitch limit (Discard), the rows before it kept."""
    code, col, data = _dive(models, tmp_path, 0.8, 0.0)
    err = capsys.readouterr().err
    assert code != 0 and "PITCH_LIMIT" in err and "'vehicle'" in err, err
    assert 30.0 < data[-1, 0] < 60.0
    assert np.all(data[:, col["cable.end_force_y"]] == 0.0) and np.all(data[:, col["vehicle.psi"]] == 0.0)
    assert np.all(np.isfinite(data[:, col["cable.end_force_x"]]))
    assert np.degrees(abs(data[-1, col["vehicle.theta"]])) > 80.0


def test_a_vehicle_docked_at_the_top_holds_station_in_the_default_hover_system(models, tmp_path, capsys, caplog):
    """The main job's system (the autopilot, the cable with relative drag) with the vehicle docked at the cable's top
    in 0.3 m/s: its tether point is 0.2 m aft of and 5 cm above its origin, 3.4e-3 L from the top, where multiple
    shooting found no hairpin with RK4 (before the limit: the run stopped at t = 0 with the cable's outputs NaN). Since
    the sixth-order scheme multiple shooting converges there (its estimate 7e-3 N of a 0.75 N force), and the limit of
    ends together takes over where it fails later (the FMU's one warning); the force is along the current,
    downstream, the run goes through, the vehicle held within 1 m of its setpoint."""
    out = tmp_path / "docked.csv"
    code = cli.main(["run", str(models / "Hovering.ssd"), "--set", "vehicle.z0=0.05", "--set", "controller.z_ref=0.05",
                     "--set", "current_x=0.3", "--stop-time", "10", "-o", str(out), "--progress", "off"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert caplog.text.count("the limit of ends together") == 1      # the FMU's one warning
    header, data = read_csv(out)
    col = {name: i for i, name in enumerate(header)}
    assert len(data) == 101 and np.all(np.isfinite(data))
    force = data[0, [col["cable.end_force_x"], col["cable.end_force_y"], col["cable.end_force_z"]]]
    assert force[0] > 0.0 and abs(force[1]) < 1e-12
    span = np.linalg.norm(data[0, [col[f"cable.shape_{a}_20"] for a in "xyz"]])
    assert span == pytest.approx(np.hypot(0.2, 0.05), rel=1e-6)
    assert data[0, col["cable.solver_error_estimate"]] < 0.05 * np.linalg.norm(force)
    offset = np.hypot(data[:, col["vehicle.x"]], data[:, col["vehicle.z"]] - 0.05)
    assert offset.max() < 1.0
