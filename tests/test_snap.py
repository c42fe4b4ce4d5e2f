"""The taut-cable snap against the monolithic reference: stiffness-aware coupling vs the held force.

The case is tests/monolithic_reference.py's snap (40 N surge from rest, 60 m cable runs out near
57.6 s, 75 s; with the vehicle and tether it was measured with, OPEN_LOOP_OVERRIDES). The reference (one ODE, the cable solved in every RK4 stage) is independent of the
coupling: the expectations come from it, not from a co-simulation. Measured
(benchmarks/bench_snap.py; reference peak 60.070 N at 57.61 s at dt = 0.01 s, 60.065 N on the 0.1 s
grid): held force, Gauss-Seidel +5.70 % (h = 0.1 s) and +12.8 % (0.2 s), Jacobi +24 % and +261 %
(diverging); stiffness-aware with the secant and its curvature, Gauss-Seidel -0.004 % and +0.065 %,
path within 0.034 mm and 0.41 mm; Jacobi -0.020 % and +1.06 % (path 0.40 mm, 4.3 mm). With the secant
alone it was +0.040 % / +0.34 % and +0.40 % / +3.4 %; without it (linear model only) +0.33 % / +1.33 %
and +2.4 % / +10.4 %.
"""
from __future__ import annotations

import monolithic_reference as mono
import pytest
from test_master_system import models  # noqa: F401  (fixture: the systems with FMUs built into a tmp folder)

from tethersim.master import RunSettings, Simulation, read_system
from tethersim.master.results import read_csv

pytestmark = pytest.mark.integration

#: RK4 step of the reference [s]: on the 0.1 s grid its peak is within 1e-4 N of dt = 0.01 s (measured).
REFERENCE_STEP = 0.02
NAMES = ("vehicle.x", "vehicle.y", "vehicle.z", "cable.end_tension")


@pytest.fixture(scope="module")
def reference(models):
    return mono.simulate(mono.snap_problem(models), mono.SNAP_STOP, REFERENCE_STEP)


def run(system, h, algorithm, out):
    settings = RunSettings(stop_time=mono.SNAP_STOP, step_size=h, algorithm=algorithm, output=out, progress=False,
                           inputs=(system.parent / "manoeuvres" / mono.SNAP_TABLE,), record=NAMES,
                           overrides=mono.OPEN_LOOP_OVERRIDES)
    result = Simulation(read_system(system), settings).run()
    header, data = read_csv(result.csv_path)
    return data[:, 0], data[:, [header.index(n) for n in NAMES[:3]]], data[:, header.index(NAMES[3])]


def errors(reference, t, p, tension):
    """(relative peak error on the run's grid, max position error [m])."""
    ref_peak = mono.end_tension(reference)[mono.on_grid(t, reference)].max()
    return tension.max() / ref_peak - 1.0, mono.position_error(t, p, reference).max_error


def test_the_reference_sees_the_snap(reference):
    tension = mono.end_tension(reference)
    assert tension.max() > 10 * tension[0]            # 60 N against 2.7 N at rest: the tether ran out
    assert 55.0 < reference.t[tension.argmax()] < 60.0


@pytest.mark.parametrize("h, peak_bound, path_bound", [(0.1, 0.001, 0.001), (0.2, 0.005, 0.002)])
def test_stiffness_aware_gauss_seidel_keeps_the_peak(models, reference, tmp_path, h, peak_bound, path_bound):
    peak, path = errors(reference, *run(models / "TetheredVehicle.ssd", h, "gauss-seidel", tmp_path / "r.csv"))
    assert abs(peak) < peak_bound and path < path_bound, (peak, path)


def test_the_held_force_loses_the_peak_that_the_coupling_keeps(models, reference, tmp_path):
    held = mono.held_force_system(models / "TetheredVehicle.ssd", models)
    peak, _ = errors(reference, *run(held, 0.1, "gauss-seidel", tmp_path / "held.csv"))
    assert peak > 0.03, peak                          # measured +5.7 %: this check can fail


@pytest.mark.parametrize("h, peak_bound", [(0.1, 0.005), (0.2, 0.02)])
def test_stiffness_aware_jacobi_keeps_the_peak(models, reference, tmp_path, h, peak_bound):
    # Jacobi's cable force is one step late (taken at the previous tether position) and the model
    # carries it over two steps: the bounds are 0.5 % at h = 0.1 s and 2 % at 0.2 s. With the
    # secant alone +0.40 % and +3.4 % (0.2 s not met); with its curvature -0.020 % and +1.06 %; without
    # the coupling +24 % and a divergence.
    peak, path = errors(reference, *run(models / "TetheredVehicle.ssd", h, "jacobi", tmp_path / "j.csv"))
    assert abs(peak) < peak_bound and path < 0.01, (peak, path)
