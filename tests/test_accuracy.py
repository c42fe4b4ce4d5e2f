"""Accuracy of the co-simulation (master, Gauss-Seidel, real FMUs) against the monolithic reference.

The surge-with-cable manoeuvre of models/TetheredVehicle.ssd, run by the master at several
communication steps h, against tests/monolithic_reference.py (the same cores as one ODE system, RK4
with the cable solved in every stage). The master holds the thrust table over a step (first order in
h); the cable force follows the tether point within the step through the cable's stiffness and damping
(stiffness-aware coupling, third order), or is held (first order) in the system without those
connections. Measured (benchmarks/bench_accuracy.py, 60 s,
reference dt = 0.01 s): max error 5.4e-2, 2.7e-2, 1.3e-2, 5.3e-3, 2.6e-3 m for h = 0.2, 0.1, 0.05, 0.02,
0.01 s over 42.8 m travelled; observed order 1.00 +- 0.01. Two first-order parts (bench_accuracy.py
--split): the master's hold of the thrust table over a step during the 2 s ramp (max 1.2e-2 m at h = 0.05
s) and the coupling, i.e. the held cable force (7.6e-3 m at h = 0.05 s over 60 s, mostly as the cable
goes taut near the end; over the first 10 s it is 35 times smaller than the thrust part).
"""
from __future__ import annotations

import dataclasses
import json

import monolithic_reference as mono
import pytest
from test_master_system import models  # noqa: F401  (fixture: the systems with FMUs built into a tmp folder)

from tethersim.master import Simulation, read_system

pytestmark = pytest.mark.integration

#: Issue 5: the position error at the default step must stay below 1 % of the distance travelled.
ERROR_BUDGET = 0.01
#: "Roughly first order": the observed order between consecutive steps within these bounds.
ORDER_RANGE = (0.8, 1.25)
#: The same for third order (the coupling error with the cable's stiffness and its secant applied within
#: the step).
THIRD_ORDER_RANGE = (2.6, 3.5)
#: RK4 step of the reference [s]: at dt = 0.05 s it is within 1.1e-6 m of dt = 0.01 s after the 60 s
#: manoeuvre (measured), three orders of magnitude below the co-simulation errors tested here.
REFERENCE_STEP = 0.05
#: Short horizon of the default-run test [s]: covers the thrust ramp (0-2 s) and the acceleration.
SHORT_STOP = 10.0


def sweep(models, steps, stop_time, tmp_path):
    ssd = models / "TetheredVehicle.ssd"
    sim = Simulation(read_system(ssd))
    problem = mono.problem_from_system(ssd, sim.tables[0].source, mono.OPEN_LOOP_OVERRIDES)
    ref = mono.simulate(problem, stop_time, REFERENCE_STEP)
    errors, results = {}, {}
    for h in steps:
        t, p, results[h] = mono.cosim_positions(ssd, h, stop_time, tmp_path / f"h{h:g}.csv",
                                                overrides=mono.OPEN_LOOP_OVERRIDES)
        errors[h] = mono.position_error(t, p, ref)
    return sim, problem, ref, errors, results


def check_reference(problem, ref, stop_time, smallest_error):
    """The reference's own error (against itself at twice the step) is far below what it judges."""
    coarse = mono.simulate(problem, stop_time, 2 * REFERENCE_STEP)
    own = mono.position_error(coarse.t, coarse.x[:, 0:3], ref).max_error
    assert own < 0.01 * smallest_error, (own, smallest_error)


def check_orders(errors):
    steps = sorted(errors, reverse=True)
    orders = mono.observed_orders(steps, [errors[h].max_error for h in steps])
    assert all(ORDER_RANGE[0] < q < ORDER_RANGE[1] for q in orders), dict(zip(steps[1:], orders))
    final = mono.observed_orders(steps, [errors[h].final_error for h in steps])
    assert all(ORDER_RANGE[0] < q < ORDER_RANGE[1] for q in final), dict(zip(steps[1:], final))


def test_reference_solves_the_problem_the_fmus_were_given(models, tmp_path):
    # the reference reads the system file itself; the FMUs report what they were set to
    ssd = models / "TetheredVehicle.ssd"
    sim = Simulation(read_system(ssd))
    problem = mono.problem_from_system(ssd, sim.tables[0].source, mono.OPEN_LOOP_OVERRIDES)
    _, _, result = mono.cosim_positions(ssd, 0.05, 0.1, tmp_path / "p.csv", overrides=mono.OPEN_LOOP_OVERRIDES)
    effective = json.loads(result.json_path.read_text())["effective_parameters"]
    for name, value in problem.vehicle.flat().items():
        assert effective[f"vehicle.{name}"] == value, name
    for name in ("diameter", "wet_weight", "EA", "cd_normal", "cd_tangential", "rho_water"):
        assert effective[f"cable.{name}"] == getattr(problem.cable, name), name
    assert [effective[f"vehicle.{n}"] for n in mono.INITIAL_STATE_NAMES] == list(problem.x0)
    assert problem.with_cable and problem.current == (0.3, 0.0, 0.0) and problem.length == 60.0


def test_default_step_error_below_one_percent_and_first_order(models, tmp_path):
    steps = sorted({0.2, 0.1, 0.05, Simulation(read_system(models / "TetheredVehicle.ssd")).step_size},
                   reverse=True)
    sim, problem, ref, errors, results = sweep(models, steps, SHORT_STOP, tmp_path)
    assert all(r.status == "completed" for r in results.values())
    default = errors[sim.step_size]
    assert default.distance > 5.0      # the vehicle really moved (7.2 m in 10 s, measured)
    assert default.max_relative < ERROR_BUDGET, (sim.step_size, default)
    check_orders({h: errors[h] for h in (0.2, 0.1, 0.05)})
    check_reference(problem, ref, SHORT_STOP, min(e.max_error for e in errors.values()))


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_coupling_error_alone_first_order_held_third_order_with_stiffness(models, tmp_path, algorithm):
    # Against a reference whose thrust is held over each step as the master holds the table input, what
    # is left is the coupling error. Holding the cable force over the step (the system without the
    # stiffness-aware connections) is first order: measured over 10 s, Gauss-Seidel 1.36e-3, 6.9e-4,
    # 3.4e-4 m and Jacobi 4.1e-3, 2.1e-3, 1.0e-3 m for h = 0.2, 0.1, 0.05 s. With the cable's stiffness
    # and damping applied in every RK4 stage (the standard system) it was second order (Gauss-Seidel
    # 1.5e-5, 3.7e-6, 9.3e-7 m); with the stiffness's secant along the path it is third order:
    # Gauss-Seidel 3.5e-7, 4.1e-8, 5.1e-9 m; Jacobi 3.6e-6, 4.2e-7, 5.2e-8 m. Since the cable integrates at sixth
    # order (2026-12-24) the force's discretisation noise along the path (the step mesh moves with the ends) no
    # longer adds to the finer steps' errors: Gauss-Seidel 6.2e-8, 5.3e-9, 5.2e-10 m (orders 3.55, 3.34, and 3.73
    # from h = 0.4 s), the order falling towards 3 as h shrinks. So every pair is at least third order and the
    # finest pair is third order.
    ssd = models / "TetheredVehicle.ssd"
    problem = mono.problem_from_system(ssd, Simulation(read_system(ssd)).tables[0].source,
                                       mono.OPEN_LOOP_OVERRIDES)
    held_force = mono.held_force_system(ssd, models)
    held_errors, coupled_errors = {}, {}
    for h in (0.2, 0.1, 0.05):
        held = mono.simulate(dataclasses.replace(problem, thrust_hold=h), SHORT_STOP, REFERENCE_STEP)
        t, p, _ = mono.cosim_positions(held_force, h, SHORT_STOP, tmp_path / f"held{h:g}.csv", algorithm,
                                       overrides=mono.OPEN_LOOP_OVERRIDES)
        held_errors[h] = mono.position_error(t, p, held)
        t, p, _ = mono.cosim_positions(ssd, h, SHORT_STOP, tmp_path / f"coupled{h:g}.csv", algorithm,
                                       overrides=mono.OPEN_LOOP_OVERRIDES)
        coupled_errors[h] = mono.position_error(t, p, held)
    assert held_errors[0.05].max_error > 1e-4     # not zero: the held cable force does cost accuracy
    check_orders(held_errors)
    steps = (0.2, 0.1, 0.05)
    orders = mono.observed_orders(steps, [coupled_errors[h].max_error for h in steps])
    assert all(THIRD_ORDER_RANGE[0] < q for q in orders), orders
    assert orders[-1] < THIRD_ORDER_RANGE[1], orders
    for h in steps:   # and far smaller at every step
        assert coupled_errors[h].max_error < 0.05 * held_errors[h].max_error, (h, coupled_errors[h], held_errors[h])


@pytest.mark.slow
def test_full_manoeuvre_all_steps(models, tmp_path):
    sim = Simulation(read_system(models / "TetheredVehicle.ssd"))
    steps = (0.2, 0.1, 0.05, 0.02, 0.01)
    sim, problem, ref, errors, _ = sweep(models, steps, sim.stop_time, tmp_path)
    assert errors[sim.step_size].max_relative < ERROR_BUDGET
    check_orders(errors)
    check_reference(problem, ref, sim.stop_time, min(e.max_error for e in errors.values()))
