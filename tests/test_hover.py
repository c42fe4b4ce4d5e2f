"""Hovering with the umbilical through the master and the real FMUs (Hovering.ssd), and the hover study.

Expectations come from outside the code under test: the vehicle's force balance at rest written out here
(damping at nu_r = -R^T v_c, net buoyancy, the Munk moment), the cable force from the independent scipy
reference (tests/cable_reference.py), and the thrust the BlueROV2 Heavy's layout can give (the T200's
ratings on 45-degree thrusters) against the vehicle's drag.
"""
from __future__ import annotations

import csv
import importlib.util
import json
import math

import numpy as np
import pytest
from cable_reference import reference_shooting
from test_master_system import models  # noqa: F401  (fixture: the systems with FMUs built into a tmp folder)

from tethersim.cores import controller
from tethersim.studies import hover
from tethersim.cores.cable import CableParams
from tethersim.master import RunSettings, Simulation, read_system
from tethersim.master.results import read_csv
from tethersim.cores.vehicle import VehicleParams

pytestmark = pytest.mark.integration

C45 = math.sqrt(0.5)
#: the largest horizontal force of the layout along one body axis: two thrusters forward and two reversed at
#: 45 degrees, T200 at 16 V (5.25 kgf forward, 4.1 kgf reverse)
AXIS_CAPACITY = 2 * C45 * (controller.T200_FORWARD_MAX + controller.T200_REVERSE_MAX)


def run(models, tmp_path, stop, overrides=None, inputs=(), name="hover.csv"):
    system = read_system(models / "Hovering.ssd")
    settings = RunSettings(stop_time=stop, output=tmp_path / name, progress=False, overrides=dict(overrides or {}),
                           inputs=tuple(inputs))
    result = Simulation(system, settings).run()
    header, data = read_csv(result.csv_path)
    return result, {n: data[:, i] for i, n in enumerate(header)}


def balance_at_rest(params: VehicleParams, current, psi, cable_force, tether_arm):
    """The wrench that holds the vehicle level at rest (the vehicle's equation of relative motion with
    nu_dot = 0, written out): D(nu_r) nu_r + C_A(nu_r) nu_r + g(eta) - [F_b ; r_t x F_b]."""
    c, s = math.cos(psi), math.sin(psi)
    u, v, w = -(c * current[0] + s * current[1]), -(-s * current[0] + c * current[1]), -current[2]
    damp = [params.damping_linear_u * u + params.damping_quadratic_u * abs(u) * u,
            params.damping_linear_v * v + params.damping_quadratic_v * abs(v) * v,
            params.damping_linear_w * w + params.damping_quadratic_w * abs(w) * w]
    munk_n = (params.added_mass_v - params.added_mass_u) * u * v
    fb = np.array([c * cable_force[0] + s * cable_force[1], -s * cable_force[0] + c * cable_force[1],
                   cable_force[2]])
    moment = np.cross(tether_arm, fb)
    return np.array([damp[0] - fb[0], damp[1] - fb[1], damp[2] + params.buoyancy - params.weight - fb[2],
                     -moment[0], -moment[1], munk_n - moment[2]])


def test_the_default_hover_holds_the_static_force_balance_with_the_cable(models, tmp_path):
    """Hovering.ssd as it is (integrators from 0, the current pushes the vehicle off first): after settling
    the vehicle is back on station within 5 cm and the thrust it holds is the static balance with the cable
    force of the independent reference at the held tether point, to 1 %."""
    result, r = run(models, tmp_path, 240.0)
    assert result.status == "completed"
    late = r["time"] >= 180.0
    error = np.sqrt(r["vehicle.x"][late] ** 2 + r["vehicle.y"][late] ** 2 + (r["vehicle.z"][late] - 30.0) ** 2)
    assert error.max() < 0.05
    tether = np.array([r[f"vehicle.tether_{a}"][late].mean() for a in "xyz"])
    guess = np.array([r[f"cable.top_force_{a}"][-1] for a in "xyz"]) * 1.1
    ref_end, _ = reference_shooting(CableParams(), (0.0, 0.0, 0.0), tether, (0.3, 0.0, 0.0), guess)
    expected = balance_at_rest(VehicleParams(), (0.3, 0.0, 0.0), r["vehicle.psi"][late].mean(), ref_end,
                               VehicleParams().r_t)
    held = np.array([r[f"controller.tau_{a}"][late].mean() for a in "XYZKMN"])
    np.testing.assert_allclose(held[:3], expected[:3], rtol=0.01, atol=0.01)
    np.testing.assert_allclose(held[3:], expected[3:], rtol=0.01, atol=0.005)
    assert abs(held[0]) > 10.0     # it is a real load: the current's drag and the tether's pull


def test_the_trim_is_the_independent_force_balance():
    """hover.trim (what the study starts each case from) against the balance written out here with the
    reference cable force, in a beam current with a 80 m cable."""
    system = read_system(hover_models() / "Hovering.ssd")
    overrides = {"current_x": 0.0, "current_y": 0.4, "cable.length": 80.0}
    wrench, solution = hover.trim(system, overrides)
    params = VehicleParams()
    tether = np.array([0.0, 0.0, 30.0]) + params.r_t
    ref_end, _ = reference_shooting(CableParams(length=80.0), (0.0, 0.0, 0.0), tether, (0.0, 0.4, 0.0),
                                    solution.top_force * 1.1)
    expected = balance_at_rest(params, (0.0, 0.4, 0.0), 0.0, ref_end, params.r_t)
    np.testing.assert_allclose(wrench, expected, rtol=1e-5, atol=1e-6)


def hover_models():
    from tethersim.studies import project

    return project.models_dir()


def test_a_2m_setpoint_step_settles_without_saturating(models, tmp_path):
    """From the trimmed equilibrium in the 0.3 m/s current with the cable, the setpoint steps 2 m north at
    10 s (a time table on the controller's unconnected input): the setpoint filter keeps every thruster
    inside its range, and the vehicle settles on the new station."""
    system = read_system(models / "Hovering.ssd")
    overrides = hover.case_overrides(system, 0.3, "following", None)
    table = tmp_path / "step.csv"
    table.write_text("time,controller.x_ref\n0,0\n9.999,0\n10,2\n200,2\n")
    result, r = run(models, tmp_path, 90.0, overrides, inputs=(table,))
    assert result.status == "completed"
    assert r["controller.thrust_demand"].max() < 1.0 and r["controller.saturated_thrusters"].max() == 0.0
    assert r["vehicle.x"].max() < 2.10                       # overshoot below 10 cm
    late = r["time"] >= 60.0
    assert np.abs(r["vehicle.x"][late] - 2.0).max() < 0.05
    assert np.abs(r["vehicle.z"][late] - 30.0).max() < 0.05


def test_a_current_beyond_the_envelope_is_reported_as_saturation(models, tmp_path):
    """1.2 m/s head current: the vehicle's drag alone (13.7 u + 141 u^2 = 220 N) is beyond the layout's
    130 N along its axis; the run goes on, the thrusters report it (demand > 1, thrusters at their limit)
    and the vehicle is pushed off station."""
    system = read_system(models / "Hovering.ssd")
    overrides = hover.case_overrides(system, 1.2, "head", None)
    result, r = run(models, tmp_path, 30.0, overrides)
    assert 13.7 * 1.2 + 141 * 1.2 ** 2 > AXIS_CAPACITY
    assert r["controller.thrust_demand"][r["time"] > 1.0].min() > 1.0
    assert r["controller.saturated_thrusters"][r["time"] > 1.0].min() >= 1.0
    assert r["controller.tau_X"].max() == pytest.approx(AXIS_CAPACITY, rel=1e-6)   # all it can give, forward
    assert r["vehicle.x"][-1] < -1.0


def test_a_following_current_does_not_set_the_heading_swinging(models, tmp_path):
    """A following current streams the tether ahead of the vehicle, so it pulls forward on the aft tether
    point: a destabilising yaw stiffness |F| |x_t| (about 3 N m/rad at 0.6 m/s) that the heading loop must
    beat (at the first tuning, 1.3 N m/rad, the vehicle swung through +-90 deg). Trimmed, 120 s."""
    system = read_system(models / "Hovering.ssd")
    overrides = hover.case_overrides(system, 0.6, "following", 60.0)
    result, r = run(models, tmp_path, 120.0, overrides)
    assert result.status == "completed"
    assert r["cable.end_force_x"].min() > 10.0                         # it does pull forward
    assert np.degrees(np.abs(r["vehicle.psi"])).max() < 1.0
    error = np.sqrt(r["vehicle.x"] ** 2 + r["vehicle.y"] ** 2 + (r["vehicle.z"] - 30.0) ** 2)
    assert error.max() < 0.05


# -- the study --------------------------------------------------------------------------------------------
def capacity_speed(quadratic, linear, extra=0.0):
    """The current at which the drag linear u + quadratic u^2 plus `extra` [N] equals AXIS_CAPACITY."""
    c = AXIS_CAPACITY - extra
    return (-linear + math.sqrt(linear * linear + 4 * quadratic * c)) / (2 * quadratic)


@pytest.fixture(scope="module")
def study_result(models, tmp_path_factory):
    settings = hover.HoverSettings(models=models, speeds=(0.3, 0.85, 1.0), directions=("head", "beam"),
                                   lengths=(60.0,), stop_time=60.0, refine=5, build=False)
    return hover.run_hover_study(tmp_path_factory.mktemp("hover"), settings)


def test_the_envelope_without_the_cable_is_where_the_drag_exceeds_what_the_thrusters_give(study_result):
    """The vehicle alone holds station up to the current at which its drag equals the largest force the
    layout gives along that axis (surge: 13.7 u + 141 u^2; sway: 217 u^2, von Benzon et al. Table A1):
    0.912 m/s head, 0.773 m/s beam. The envelope brackets it within its bisection's resolution."""
    p = VehicleParams()
    limits = {"head": capacity_speed(p.damping_quadratic_u, p.damping_linear_u),
              "beam": capacity_speed(p.damping_quadratic_v, p.damping_linear_v)}
    assert limits["head"] == pytest.approx(0.912, abs=1e-3) and limits["beam"] == pytest.approx(0.773, abs=1e-3)
    for e in study_result.envelope:
        if e["case"] == "without_cable":
            assert e["highest_current_held"] <= limits[e["direction"]] <= e["first_current_not_held"], e
            assert e["first_current_not_held"] - e["highest_current_held"] < 0.03


def test_the_cable_lowers_the_envelope_by_its_pull_at_the_limit(study_result):
    """With the 60 m cable the head-current limit is where drag plus the cable's pull along the axis (the
    independent reference's force at the station, at that current) use up the thrust: found by fixed-point
    iteration on the reference here, and bracketed by the study's envelope."""
    p = VehicleParams()
    tether = np.array([0.0, 0.0, 30.0]) + p.r_t
    speed, guess = 0.8, np.array([-20.0, 0.0, 5.0])
    for _ in range(8):
        end, guess = reference_shooting(CableParams(relative_drag=1), (0, 0, 0), tether, (-speed, 0.0, 0.0), guess)
        speed = capacity_speed(p.damping_quadratic_u, p.damping_linear_u, extra=-end[0])
    e = next(e for e in study_result.envelope if e["case"] == "with_cable" and e["direction"] == "head")
    assert e["highest_current_held"] <= speed <= e["first_current_not_held"], (e, speed)
    alone = next(e for e in study_result.envelope if e["case"] == "without_cable" and e["direction"] == "head")
    assert e["highest_current_held"] < alone["highest_current_held"]


def test_the_study_writes_its_tables_from_the_runs(study_result):
    out = study_result.out_dir
    for name in ("cases.csv", "envelope.csv", "envelope.md", "envelope.png", "thrust.png", "hover.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0
    with open(study_result.cases_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(study_result.cases) == sum(e["runs"] for e in study_result.envelope)
    for row in rows:   # every number is the run's: recompute one from its CSV
        if row["status"] == "completed":
            assert (out / row["csv"]).with_suffix(".html").is_file()     # its 3-D replay (tethersim.analysis.animate)
            header, data = read_csv(out / row["csv"])
            # the shape for the replay is recorded, the error estimate (costly, read by nothing) is not
            assert "cable.solver_error_estimate" not in header
            assert row["case"] != "with_cable" or "cable.shape_x_20" in header
            late = data[:, 0] >= hover.SETTLE_TIME
            x, y, z = (data[late, header.index(f"vehicle.{a}")] for a in "xyz")
            error = np.sqrt(x ** 2 + y ** 2 + (z - 30.0) ** 2).max()
            assert float(row["position_error_max"]) == pytest.approx(error, rel=1e-12, abs=1e-15)
            final = data[:, 0] >= data[-1, 0] - 0.1 * data[-1, 0]
            drift = np.sqrt(x[final[late]] ** 2 + y[final[late]] ** 2 + (z[final[late]] - 30.0) ** 2).mean()
            assert (row["held"] == "True") == (error <= 0.5 and drift <= 0.05)
    md = study_result.envelope_md.read_text()
    assert "| 60 m |" in md and "| none |" in md
    assert len(study_result.animations) == json.loads(study_result.summary.read_text())["animations"] == \
        sum(1 for row in rows if row["csv"])


@pytest.mark.skipif(importlib.util.find_spec("moordyn") is None, reason="the dynamic cable needs moordyn")
def test_the_dynamic_cable_runs_at_each_envelope_speed(models, tmp_path):
    settings = hover.HoverSettings(models=models, speeds=(0.5, 0.9), directions=("head",), lengths=(60.0,),
                                   stop_time=40.0, refine=1, without_cable=False, dynamic=True)
    result = hover.run_hover_study(tmp_path / "dyn", settings)
    (envelope,) = result.envelope
    (dynamic,) = [c for c in result.cases if c["case"] == hover.DYNAMIC_CASE]
    assert dynamic["current"] == envelope["highest_current_held"] and dynamic["status"] == "completed"
    assert "LumpedMassCable" in json.loads(result.summary.read_text())["dynamic_cable"]
    assert "With the dynamic cable" in result.envelope_md.read_text()


def test_command_line_mistakes_give_one_line(capsys):
    from tethersim import cli

    assert cli.main(["hover-study", "--lengths", "20", "--depth", "30", "--no-build", "-o", "/tmp/x"]) == 1
    assert "cannot reach the station" in capsys.readouterr().err
    assert cli.main(["hover-study", "--speeds", "0.5", "0.2", "--no-build"]) == 1
    assert "ascending" in capsys.readouterr().err
    assert cli.main(["hover-study", "--stop-time", "10"]) == 2
