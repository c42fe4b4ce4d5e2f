"""LumpedMassCable.fmu (MoorDyn inside a pythonfmu FMU) built into a temporary folder, run through fmpy
and through our master in place of the quasi-static cable."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from cable_equilibrium import end_work_and_potential
from tethersim.cores.cable import CableSolver
from test_master_system import systems_with_built_fmus
from tethersim.master import RunSettings, Simulation, read_system
from tethersim.master.results import read_csv

pytest.importorskip("moordyn")
fmubuild = pytest.importorskip("tethersim.fmus.build")

pytestmark = pytest.mark.integration
LUMPED_SPEC = next(spec for spec in fmubuild.OPTIONAL_SPECS if spec.model_identifier == "LumpedMassCable")


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    folder = systems_with_built_fmus(tmp_path_factory.mktemp("models"))
    fmubuild.build_fmu(LUMPED_SPEC, folder)   # validated (fmpy and fmutool) by build_fmu
    return folder


def with_cable(system, fmu: Path):
    """The same system with the component `cable` taken from another FMU (as run --replace does: the
    stiffness-aware coupling, which the lumped cable does not offer, is dropped)."""
    from tethersim.interop.interface import replace_component

    return replace_component(system, "cable", fmu)


#: Communication step of these runs [s] (fixed here, not the system default): 100 steps in 5 s.
STEP = 0.05
#: What the energy check needs: the vehicle end's path and the force on it.
ENERGY_RECORD = ("vehicle.tether_x", "vehicle.tether_y", "vehicle.tether_z", "vehicle.tether_vx", "vehicle.tether_vy",
                 "vehicle.tether_vz", "cable.end_force_x", "cable.end_force_y", "cable.end_force_z")
RECORD = ("vehicle.x", "vehicle.z", "cable.end_tension") + ENERGY_RECORD
#: Relative error of the lumped-mass cable's static end force at 50 segments (issue 7; measured 0.26 % for
#: the standard geometry, tests/test_lumped.py's convergence table).
STATIC_TOLERANCE = 0.01


def run(system, out: Path, **overrides):
    settings = RunSettings(stop_time=5.0, step_size=STEP, output=out, record=RECORD,
                           overrides={"current_x": 0.0, **overrides})
    result = Simulation(system, settings).run()
    assert result.status == "completed" and result.steps == 100
    header, data = read_csv(result.csv_path)
    return {n: data[:, i] for i, n in enumerate(header)}


def passivity_margin(run, static_error):
    """min over the run of W(t) - dE_min(t) + static_error path(t) + quadrature(t) (see
    cable_equilibrium.end_work_and_potential): >= 0 for a passive cable. static_error: the relative error
    of the cable's static force against the quasi-static core (its E_min is off by at most that times
    path). Returns (margin [J], W(end) [J], dE_min(end) [J])."""
    vec = lambda name: np.stack([run[f"{name}_{c}"] for c in "xyz"], axis=1)  # noqa: E731
    W, dE, path, quadrature = end_work_and_potential(run["time"], vec("vehicle.tether"),
                                                     np.stack([run[f"vehicle.tether_v{c}"] for c in "xyz"], axis=1),
                                                     vec("cable.end_force"))
    return float(np.min(W - dE + static_error * path + quadrature)), float(W[-1]), float(dE[-1])


def test_lumped_cable_stands_in_for_the_quasi_static_cable_in_the_master(models, tmp_path, monkeypatch, capfd):
    """The surge manoeuvre (5 s, no current) with either cable. Checked against physics: at rest both
    give the static force (within the lumped model's discretisation, STATIC_TOLERANCE), and both are
    passive: the work the vehicle does on the cable is at least the rise of its least potential energy
    (cable_equilibrium.end_work_and_potential; measured: lumped W = 3.07 J against dE_min = 1.00 J, the
    2.07 J of drag and kinetic energy; quasi-static W = dE_min = 0.61 J to 7e-5 J). A dynamic cable whose
    force had the wrong sign in x and y, or whose end moved in the wrong frame, gives back energy it
    never got (replayed through tethersim.cores.lumped: margins -1.3 J and -5.3 J). The figures of the
    comparison (position and tension differences) are benchmarks/bench_lumped.py's: no bound holds them."""
    monkeypatch.chdir(tmp_path)   # design.md section 5: nothing may come from the source folder
    system = read_system(models / "TetheredVehicle.ssd")
    qs = run(system, tmp_path / "qs.csv")
    lumped_system = with_cable(system, models / "LumpedMassCable.fmu")
    assert Simulation(lumped_system, RunSettings()).plan.step_order == ["vehicle", "cable"]
    dyn = run(lumped_system, tmp_path / "lumped.csv")
    # static start: the same force at t0. The standard geometry (vehicle right below the top, 60 m of
    # cable over a 30 m drop) hangs in a U; measured with the core: 8.9 % off at 20 segments, 0.26 % at
    # the default 50.
    f_qs = np.array([qs[f"cable.end_force_{c}"][0] for c in "xyz"])
    f_dyn = np.array([dyn[f"cable.end_force_{c}"][0] for c in "xyz"])
    assert np.linalg.norm(f_dyn - f_qs) <= STATIC_TOLERANCE * np.linalg.norm(f_qs)
    assert np.all(np.isfinite(dyn["cable.end_tension"]))
    margin_qs, *energy_qs = passivity_margin(qs, 0.0)
    margin_dyn, *energy_dyn = passivity_margin(dyn, STATIC_TOLERANCE)
    assert margin_qs >= 0.0, (margin_qs, energy_qs)
    assert margin_dyn >= 0.0, (margin_dyn, energy_dyn)
    out, err = capfd.readouterr()
    assert "MoorDyn" not in out and "MoorDyn" not in err   # its console output goes to the FMI logger


def test_fmu_state_gives_identical_continuation(models, tmp_path, monkeypatch):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    monkeypatch.chdir(tmp_path)
    path = models / "LumpedMassCable.fmu"
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(str(path), unzipdir=str(tmp_path / "unz"))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="LumpedMassCable",
                    instanceName="cable")
    fmu.instantiate()
    try:
        fmu.setInteger([vr["n_segments"]], [10])
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        forces = [vr[n] for n in ("end_force_x", "end_force_y", "end_force_z", "top_force_z")]
        h = 0.05
        for k in range(5):
            fmu.setReal([vr["end_z"], vr["end_vz"]], [40.0 + 0.02 * (k + 1), 0.4])
            fmu.doStep(k * h, h)
        blob = fmu.serializeFMUstate(fmu.getFMUstate())

        def continue_run():
            # the current changes from step 10 on: the restore must give MoorDyn the saved current again
            out = []
            for k in range(5, 25):
                fmu.setReal([vr["end_x"], vr["end_vx"]], [30.0 - 0.03 * (k - 4), -0.6])
                if k >= 10:
                    fmu.setReal([vr["current_x"], vr["current_y"]], [0.02 * k, 0.1])
                fmu.doStep(k * h, h)
                out.append(fmu.getReal(forces))
            return np.array(out)

        first = continue_run()
        fmu.setFMUstate(fmu.deSerializeFMUstate(blob))
        second = continue_run()
        np.testing.assert_array_equal(first, second)
        assert np.any(first[0] != first[-1])   # it did move
        fmu.terminate()
    finally:
        fmu.freeInstance()


@pytest.mark.slow
def test_heave_manoeuvre_quasi_static_against_lumped_mass(models, tmp_path, monkeypatch):
    """The study's comparison: the heave manoeuvre (models/manoeuvres/heave.csv, 30 N down), 60 s, no
    current, the same system with the quasi-static and with the lumped-mass cable (50 segments). Both
    passive (see the surge test; measured: the vehicle sinks from 30 m to 48 m, quasi-static W = dE_min =
    -18.71 J, lumped W = -12.41 J against dE_min = -18.96 J: 6.55 J dissipated). The figures for issue 7
    are benchmarks/bench_lumped.py's."""
    monkeypatch.chdir(tmp_path)
    system = read_system(models / "TetheredVehicle.ssd")
    record = ("vehicle.z", "vehicle.w", "cable.end_tension", "cable.top_tension") + ENERGY_RECORD
    out = {}
    for name, sys_ in (("quasi-static", system), ("lumped", with_cable(system, models / "LumpedMassCable.fmu"))):
        settings = RunSettings(stop_time=60.0, output=tmp_path / f"{name}.csv", record=record,
                               inputs=(models / "manoeuvres" / "heave.csv",), overrides={"current_x": 0.0})
        result = Simulation(sys_, settings).run()
        assert result.status == "completed"
        header, data = read_csv(result.csv_path)
        out[name] = {n: data[:, i] for i, n in enumerate(header)}
    qs, lm = out["quasi-static"], out["lumped"]
    assert np.all(np.isfinite(lm["cable.end_tension"]))
    margin_qs, *energy_qs = passivity_margin(qs, 0.0)
    margin_lm, *energy_lm = passivity_margin(lm, STATIC_TOLERANCE)
    assert margin_qs >= 0.0, (margin_qs, energy_qs)
    assert margin_lm >= 0.0, (margin_lm, energy_lm)


class Instance:
    """LumpedMassCable.fmu through fmpy's FMU2Slave with our own FMI logger (fmpy's default logger is a
    process-wide proxy that another FMU of the session may have taken over): log = [(status, text)]."""

    def __init__(self, path: Path, unzipdir: Path):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)

        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=str(unzipdir)),
                             modelIdentifier="LumpedMassCable", instanceName="cable")
        self.log = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, message:
                                                       self.log.append((status, message.decode())))
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu.instantiate(loggingOn=True, callbacks=self.callbacks)

    def init(self, integers=None, reals=None):
        fmu = self.fmu
        for name, value in (integers or {}).items():
            fmu.setInteger([self.vr[name]], [value])
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        for name, value in (reals or {}).items():
            fmu.setReal([self.vr[name]], [value])
        fmu.exitInitializationMode()

    def get(self, *names):
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))


def test_a_current_change_during_the_run_is_taken(models, tmp_path, monkeypatch):
    """current_x set to 0.3 m/s before doStep(0.05, 0.05): accepted, and the outputs at 0.1 s are those of
    the core (tethersim.cores.lumped, the same inputs; the FMU runs its bundled copy with the same MoorDyn) with
    the current changed for that step, bitwise; without the change they would be the first run's."""
    from tethersim.cores.lumped import LumpedCable, LumpedParams

    monkeypatch.chdir(tmp_path)
    inst = Instance(models / "LumpedMassCable.fmu", tmp_path / "unz")
    fmu, vr = inst.fmu, inst.vr
    names = ("end_force_x", "end_force_y", "end_force_z", "top_force_x", "top_force_y", "top_force_z")
    try:
        inst.init(integers={"n_segments": 5})
        fmu.doStep(0.0, 0.05)
        fmu.setReal([vr["current_x"]], [0.3])
        fmu.doStep(0.05, 0.05)              # raises FMICallException on anything but OK
        changed = inst.get(*names)
        fmu.setReal([vr["current_x"], vr["current_z"]], [0.0, -0.1])
        fmu.doStep(0.1, 0.05)
        changed_again = inst.get(*names)
        fmu.terminate()
    finally:
        fmu.freeInstance()
    core = [LumpedCable(LumpedParams(n_segments=5)) for _ in range(2)]
    try:
        expected = []
        for cable, currents in zip(core, (((0.0, 0.0, 0.0), (0.3, 0.0, 0.0), (0.0, 0.0, -0.1)),
                                          ((0.0, 0.0, 0.0),) * 3)):
            rows = []
            for current in currents:
                cable.step(0.05, (0.0, 0.0, 0.0), (30.0, 0.0, 40.0), (0.0, 0.0, 0.0), current=current)
                rows.append(np.r_[cable.end_force, cable.top_force])
            expected.append(rows)
    finally:
        for cable in core:
            cable.close()
    np.testing.assert_array_equal(changed, expected[0][1])
    np.testing.assert_array_equal(changed_again, expected[0][2])
    assert changed[0] > expected[1][1][0] + 0.01   # the current towards north pulls the end north at once
    assert not [text for status, text in inst.log if status >= 2]   # no Discard, no Error
    assert any(text.startswith("MoorDyn:  Running MoorDyn") for _, text in inst.log)   # its console output


def test_in_a_current_the_built_fmu_starts_from_the_quasi_static_shape_if_it_bundles_that_core(
        models, tmp_path, monkeypatch):
    """The quasi-static initial shape needs tethersim/cores/cable.py inside the FMU (resources/<module>_qs.py),
    which fmubuild's LumpedMassCable spec bundles; an FMU built without it warns and starts from
    MoorDyn's no-current equilibrium. Either way the behaviour is stated, not silent."""
    import zipfile

    from fmpy.fmi2 import fmi2Warning

    monkeypatch.chdir(tmp_path)
    path = models / "LumpedMassCable.fmu"
    with zipfile.ZipFile(path) as zf:
        bundles_qs = any(n.startswith("resources/") and n.endswith("_qs.py") for n in zf.namelist())
    assert bundles_qs   # the project's build (fmubuild.OPTIONAL_SPECS) carries the quasi-static core
    current, end = (0.1, 0.15, 0.0), (20.0, 15.0, 42.0)
    inst = Instance(path, tmp_path / "unz")
    try:
        inst.init(reals=dict(zip(("end_x", "end_y", "end_z", "current_x", "current_y", "current_z"),
                                 end + current)))
        force = inst.get("end_force_x", "end_force_y", "end_force_z")
        inst.fmu.terminate()
    finally:
        inst.fmu.freeInstance()
    ref = CableSolver().solve((0.0, 0.0, 0.0), end, current).end_force
    warned = [text for status, text in inst.log if status == fmi2Warning]
    if bundles_qs:
        assert not warned
        assert np.linalg.norm(force - ref) <= 0.01 * np.linalg.norm(ref)
    else:
        assert any("carries no quasi-static cable core" in text for text in warned)
