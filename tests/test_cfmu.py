"""The C FMU ElasticTether (fmu_src/cfmu/ElasticTether, built by tethersim.fmus.cbuild): a model from a
non-Python tool chain in our master, in place of the cable, against analytical results."""
from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from tethersim.fmus.cbuild import C_FMUS, CFmuBuildError, build_c_fmu, c_compiler
from tethersim.interop.interface import check_interface, replace_component
from test_master_system import systems_with_built_fmus
from tethersim.master import RunSettings, Simulation, read_system
from tethersim.master.results import read_csv

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(c_compiler() is None, reason="no C compiler: the C FMU cannot be built")]
TESTS = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    fmubuild = pytest.importorskip("tethersim.fmus.build")
    folder = systems_with_built_fmus(tmp_path_factory.mktemp("models"))
    # the optional FMUs as `tethersim build` makes them: with a compiler, the C FMUs among them
    # (fmpy-validated by the builder); LumpedMassCable too where moordyn is installed
    paths, skipped = fmubuild.build_optional(folder)
    assert {"ElasticTether.fmu", "ElasticTether3.fmu"} <= {p.name for p in paths}, skipped
    return folder


def spring_force(end, top, length, EA):
    """Analytical force ON the vehicle end [N]: -EA/length (|d| - length)+ d/|d|, d = end - top."""
    d = np.asarray(end, float) - np.asarray(top, float)
    dist = np.linalg.norm(d, axis=-1, keepdims=True)
    return -EA / length * np.clip(dist - length, 0.0, None) * d / dist


def test_the_c_fmus_are_listed_and_an_unknown_one_is_refused(tmp_path):
    assert {"ElasticTether", "ElasticTether3"} <= set(C_FMUS)
    with pytest.raises(CFmuBuildError, match="no C FMU 'Nope'"):
        build_c_fmu("Nope", tmp_path)


@pytest.mark.parametrize("name", ["ElasticTether", "ElasticTether3"])
def test_elastic_tether_passes_the_interface_check_for_the_cable(built, name):
    report = check_interface(built / "UmbilicalCable.fmu", built / f"{name}.fmu")
    assert report.ok, report.problems


def run_with_tether(built, tmp_path, name):
    """TetheredVehicle with the component `cable` taken from the C FMU `name`: 25 m of a soft tether
    (EA 100 N: 4 N/m) to a vehicle 30 m down, stretched all along; 5 s of the surge manoeuvre."""
    system = replace_component(read_system(built / "TetheredVehicle.ssd"), "cable", built / f"{name}.fmu")
    record = ("vehicle.x", "vehicle.z", "vehicle.theta", "cable.end_x", "cable.end_y", "cable.end_z",
              "cable.end_force_x", "cable.end_force_y", "cable.end_force_z", "cable.end_tension")
    result = Simulation(system, RunSettings(stop_time=5.0, step_size=STEP, output=tmp_path / f"{name}.csv", record=record,
                                            overrides={"cable.length": LENGTH, "cable.EA": EA})).run()
    assert result.status == "completed" and result.steps == 100
    header, data = read_csv(result.csv_path)
    return {n: data[:, i] for i, n in enumerate(header)}


LENGTH, EA = 25.0, 100.0
#: Communication step of these runs [s] (fixed here, not the system default): 100 steps in 5 s.
STEP = 0.05


@pytest.mark.parametrize("name", ["ElasticTether", "ElasticTether3"])
def test_elastic_tether_runs_in_place_of_the_cable_and_gives_the_analytical_force(built, tmp_path, monkeypatch,
                                                                                  name):
    monkeypatch.chdir(tmp_path)
    col = run_with_tether(built, tmp_path, name)
    end = np.column_stack([col["cable.end_x"], col["cable.end_y"], col["cable.end_z"]])
    force = np.column_stack([col["cable.end_force_x"], col["cable.end_force_y"], col["cable.end_force_z"]])
    np.testing.assert_allclose(force, spring_force(end, (0.0, 0.0, 0.0), LENGTH, EA), rtol=1e-12, atol=1e-12)
    assert col["cable.end_tension"].min() > 10.0          # stretched all along: the formula was exercised


def test_fmi3_tether_in_a_mixed_system_gives_the_all_fmi2_result(built, tmp_path, monkeypatch):
    """FMI 2.0 vehicle + FMI 3.0 tether (fmpy FMU3Slave) against FMI 2.0 vehicle + FMI 2.0 tether: the
    same equations compiled twice, so the same numbers to the last bit."""
    monkeypatch.chdir(tmp_path)
    fmi2 = run_with_tether(built, tmp_path, "ElasticTether")
    fmi3 = run_with_tether(built, tmp_path, "ElasticTether3")
    for name, values in fmi2.items():
        np.testing.assert_array_equal(fmi3[name], values, err_msg=name)
    assert np.ptp(fmi2["vehicle.x"]) > 0.1   # the vehicle moved: the exchange was exercised


@pytest.fixture(scope="module")
def mass_fmu(tmp_path_factory):
    """The master tests' point mass (tests/mock_fmus/TsMockMass.py, semi-implicit Euler)."""
    pytest.importorskip("pythonfmu")
    from pythonfmu.builder import FmuBuilder

    sys.path.insert(0, str(TESTS))
    try:
        from mock_fmus.build import HERE, MOCKS, complete_model_description
    finally:
        sys.path.remove(str(TESTS))
    out = tmp_path_factory.mktemp("mass")
    fmu = Path(FmuBuilder.build_FMU(HERE / "TsMockMass.py", dest=out))
    complete_model_description(fmu, *MOCKS["TsMockMass"])
    return fmu


def test_mass_on_the_c_tether_oscillates_as_the_closed_form_says(built, mass_fmu, tmp_path, monkeypatch):
    """A 1 kg point mass on the tether along x with a constant pull F0 (SSP offset on the force
    connection): x_eq = L + F0/k, k = EA/L, released at x_eq + A. Gauss-Seidel (mass, then tether)
    with the mass's semi-implicit Euler is the recurrence e[k+1] = (2 - h^2 w^2) e[k] - e[k-1]
    (e = x - x_eq, w^2 = k/m), solved exactly by e[k] = C cos(k th) + D sin(k th), cos th = 1 - h^2 w^2/2,
    e[0] = A, e[1] = A (1 - h^2 w^2). It must match to rounding, and the continuous A cos(w t) to O(h)."""
    sys.path.insert(0, str(TESTS))
    try:
        from mock_fmus.systems import make_system
    finally:
        sys.path.remove(str(TESTS))
    monkeypatch.chdir(tmp_path)
    L, EA, F0, A, m, h, stop = 10.0, 400.0, 80.0, 1.0, 1.0, 0.01, 2.0
    k = EA / L
    x_eq = L + F0 / k
    path = make_system(tmp_path / "MassOnTether.ssd", {"mass": mass_fmu, "tether": built / "ElasticTether.fmu"},
                       connections=[("mass.x", "tether.end_x"), ("tether.end_force_x", "mass.F", 1.0, F0)],
                       parameters={"mass.m": m, "mass.x0": x_eq + A, "mass.v0": 0.0, "tether.length": L,
                                   "tether.EA": EA, "tether.end_z": 0.0},
                       stop_time=stop, step_size=h, algorithm="gauss-seidel")
    sim = Simulation(read_system(path), RunSettings(output=tmp_path / "r.csv", record=("mass.x",)))
    assert sim.plan.step_order == ["mass", "tether"]
    result = sim.run()
    header, data = read_csv(result.csv_path)
    t, x = data[:, 0], data[:, header.index("mass.x")]
    n = np.rint((t - t[0]) / h)
    w2 = k / m
    theta = math.acos(1 - h * h * w2 / 2)
    e0, e1 = A, A * (1 - h * h * w2)
    D = (e1 - e0 * math.cos(theta)) / math.sin(theta)
    closed_form = x_eq + e0 * np.cos(n * theta) + D * np.sin(n * theta)
    np.testing.assert_allclose(x, closed_form, rtol=0, atol=1e-9)
    continuous = x_eq + A * np.cos(math.sqrt(w2) * t)
    # first order: the D sin term is A w h / 2 at most, the phase drift of th - w h over the run is smaller
    drift = np.max(np.abs(x - continuous))
    print(f"\nmax |x - A cos(w t)| = {drift:.3e} m (A w h = {A * math.sqrt(w2) * h:.3e} m)")
    assert drift < A * math.sqrt(w2) * h
    assert np.min(x) > L   # the tether stayed stretched: the spring law, not the slack branch, was tested
