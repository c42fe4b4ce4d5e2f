"""Integration tests of the built FMUs: validation, interface, equivalence with the cores through fmpy,
isolation of the bundled code, instances side by side, rollback, faults.

The FMUs are built once per session into a temporary folder (never into models/)."""

import json
import math
import shutil
import subprocess
import sys
import textwrap
import uuid
import zipfile
from ctypes import byref
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy
from fmpy.validation import validate_fmu as fmpy_validate

from interop_fmus.probes import PYTHONFMU_EXIT_ABORT
from tethersim.cores import cable, controller, vehicle
from tethersim.fmus import build as fmubuild

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]

# design.md section 2: name -> (causality, unit)
VEHICLE_INTERFACE = {
    **{n: ("input", "N") for n in ("tau_X", "tau_Y", "tau_Z")},
    **{n: ("input", "N.m") for n in ("tau_K", "tau_M", "tau_N")},
    **{n: ("input", "N") for n in ("cable_force_x", "cable_force_y", "cable_force_z")},
    **{n: ("input", "m/s") for n in ("current_x", "current_y", "current_z")},
    **{n: ("output", "m") for n in ("x", "y", "z")},
    **{n: ("output", "rad") for n in ("phi", "theta", "psi")},
    **{n: ("output", "m/s") for n in ("u", "v", "w")},
    **{n: ("output", "rad/s") for n in ("p", "q", "r")},
    **{n: ("output", "m") for n in ("tether_x", "tether_y", "tether_z")},
    **{n: ("output", "m/s") for n in ("tether_vx", "tether_vy", "tether_vz")},
}
CABLE_INTERFACE = {
    **{n: ("input", "m") for n in ("end_x", "end_y", "end_z", "top_x", "top_y", "top_z", "length")},
    **{n: ("input", "m/s") for n in ("end_vx", "end_vy", "end_vz", "current_x", "current_y", "current_z")},
    **{n: ("output", "N") for n in ("end_force_x", "end_force_y", "end_force_z", "top_force_x", "top_force_y",
                                    "top_force_z", "end_tension", "top_tension")},
    "solver_residual": ("output", "m"),
    "solver_iterations": ("output", "1"),
    **{n: ("parameter", u) for n, u in (("diameter", "m"), ("wet_weight", "N/m"), ("EA", "N"), ("cd_normal", "1"),
                                        ("cd_tangential", "1"), ("rho_water", "kg/m3"))},
}
CABLE_FEEDTHROUGH = {"end_x", "end_y", "end_z", "top_x", "top_y", "top_z", "current_x", "current_y", "current_z",
                     "length", "end_vx", "end_vy", "end_vz", "top_vx", "top_vy", "top_vz"}
VEHICLE_OUTPUTS = [n for n, (c, _) in VEHICLE_INTERFACE.items() if c == "output"]
CABLE_OUTPUTS = [n for n, (c, _) in CABLE_INTERFACE.items() if c == "output"]
#: The cable's outputs for stiffness-aware coupling (not in design.md's table; declared after it).
CABLE_COUPLING_OUTPUTS = ([f"end_{kind}_{i}{j}" for kind in ("stiffness", "damping") for i in "xyz" for j in "xyz"]
                          + [f"end_ref_{a}" for a in ("x", "y", "z", "vx", "vy", "vz")])
#: ... then the estimated discretisation error of the forces and the shape (20 points, declared last).
CABLE_EXTRA_OUTPUTS = (["solver_error_estimate"] + [f"shape_{a}_{i}" for i in range(1, 21) for a in "xyz"]
                       + [f"shape_tension_{i}" for i in range(1, 21)])


# The cores as this test module imported them (above). The session's FMUs are built from these bytes, so
# that the comparisons with the imported cores stay exact even when a core file is edited while the
# tests run (the working tree is shared with other streams).
CORE_SNAPSHOT = {spec.model_identifier: spec.core.read_bytes() for spec in fmubuild.SPECS}


@pytest.fixture(scope="session")
def specs(tmp_path_factory):
    root = tmp_path_factory.mktemp("cores")
    out = {}
    for spec in fmubuild.SPECS:
        core = root / spec.model_identifier / spec.core.name
        core.parent.mkdir()
        core.write_bytes(CORE_SNAPSHOT[spec.model_identifier])
        out[spec.model_identifier] = fmubuild.FmuSpec(spec.model_identifier, spec.script, core, spec.prefix)
    return out


@pytest.fixture(scope="session")
def fmus(specs, tmp_path_factory):
    out = tmp_path_factory.mktemp("models")
    # validation is tested on its own below
    return {name: fmubuild.build_fmu(spec, out, validate=False) for name, spec in specs.items()}


def _skip_if_sources_changed_since_the_build():
    if any(spec.core.read_bytes() != CORE_SNAPSHOT[spec.model_identifier] for spec in fmubuild.SPECS):
        pytest.skip("a core changed after this session's build")


@pytest.fixture(scope="session")
def unzipped(fmus, tmp_path_factory):
    root = tmp_path_factory.mktemp("unzipped")
    return {name: (extract(str(path), str(root / name)), read_model_description(str(path)))
            for name, path in fmus.items()}


# fmpy's native logger proxy calls ONE process-wide Python callback, the one given to the last
# addLoggerProxy call, for the messages of every FMU instance. So the callback and the struct live as
# long as the process (a freed callback would be called by later messages and crash the host), and the
# messages are dispatched by instance name to the list each test registers.
_LOG_SINKS: dict = {}


def _record(component, instance_name, status, category, message):
    sink = _LOG_SINKS.get(instance_name.decode())
    if sink is not None:
        sink.append((instance_name.decode(), status, (category or b"").decode(), message.decode()))


_LOGGER = fmi2CallbackLoggerTYPE(_record)
_CALLBACKS = fmi2CallbackFunctions()
_CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
_CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)


class Instance:
    """An FMU2Slave whose log messages are recorded as (instance, status, category, message) in `log`."""

    def __init__(self, unzipped, model, name, log):
        unzipdir, md = unzipped[model]
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        _LOG_SINKS[name] = log
        _CALLBACKS.logger = _LOGGER
        addLoggerProxy(byref(_CALLBACKS))  # (re)claim the proxy: another module may have pointed it elsewhere
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=model, instanceName=name)
        self.fmu.instantiate(callbacks=_CALLBACKS, loggingOn=True)

    def init(self, **values):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(**values)
        self.fmu.exitInitializationMode()

    def set(self, **values):
        if values:
            self.fmu.setReal([self.vr[n] for n in values], [float(v) for v in values.values()])

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


# ---------------------------------------------------------------------------------------------------
# Validation and modelDescription.xml
# ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", ["UnderwaterVehicle", "UmbilicalCable", "HoverController"])
def test_fmpy_and_fmutool_find_no_problem(fmus, model):
    assert fmpy_validate(str(fmus[model])) == []
    proc = subprocess.run([sys.executable, "-m", "fmu_manipulation_toolbox.cli.fmutool", "-input",
                           str(fmus[model]), "-check"], capture_output=True, text=True, timeout=120)
    report = proc.stdout + proc.stderr
    assert proc.returncode == 0, report
    assert "No semantic error" in report and "compliant with FMI-2.0" in report, report
    assert "ERROR" not in report and "WARNING" not in report, report


def test_validate_fmu_reports_a_missing_unit(fmus, tmp_path):
    broken = tmp_path / "UmbilicalCable.fmu"
    with zipfile.ZipFile(fmus["UmbilicalCable"]) as zin, zipfile.ZipFile(broken, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'unit="N/m"', b'unit="N per m"', 1)
            zout.writestr(item, data)
    problems = fmubuild.validate_fmu(broken)
    assert any('"N per m"' in p and p.startswith("fmpy") for p in problems), problems
    assert fmubuild.validate_fmu(fmus["UmbilicalCable"]) == []


def test_build_script_builds_validated_fmus_from_any_folder(tmp_path):
    proc = subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--out", str(tmp_path / "out")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    built = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert built == ["HoverController.fmu", "UmbilicalCable.fmu", "UmbilicalCable_OspModelDescription.xml",
                     "UnderwaterVehicle.fmu", "UnderwaterVehicle_OspModelDescription.xml"]  # and no partial file left
    from tethersim.interop import osp

    for model in ("UmbilicalCable", "UnderwaterVehicle"):   # the OSP descriptions fit the FMUs beside them
        description = osp.read_model_description(tmp_path / "out" / f"{model}_OspModelDescription.xml")
        fmu = osp.FmuInterface.from_fmu(tmp_path / "out" / f"{model}.fmu")
        assert osp.check_model_description(description, fmu) == []
    assert len(proc.stdout.splitlines()) == 3 and "KiB" in proc.stdout


@pytest.mark.parametrize("model, interface", [("UnderwaterVehicle", VEHICLE_INTERFACE),
                                              ("UmbilicalCable", CABLE_INTERFACE)])
def test_every_design_variable_has_its_causality_and_unit(fmus, model, interface):
    md = read_model_description(str(fmus[model]))
    variables = {v.name: v for v in md.modelVariables}
    for name, (causality, unit) in interface.items():
        assert name in variables, name
        assert (variables[name].causality, variables[name].unit) == (causality, unit), name
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units, v.name
    # SI base-unit exponents of a few units (FMI 2.0 BaseUnit)
    n = units["N"]
    assert (n.kg, n.m, n.s) == (1, 1, -2)
    if "N.m" in units:
        assert (units["N.m"].kg, units["N.m"].m, units["N.m"].s) == (1, 2, -2)
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert md.defaultExperiment is not None and md.defaultExperiment.stepSize is not None
    assert md.generationTool.startswith("tethersim")


def test_parameters_carry_core_defaults_and_ranges(fmus):
    md = read_model_description(str(fmus["UnderwaterVehicle"]))
    variables = {v.name: v for v in md.modelVariables}
    for name, value in vehicle.VehicleParams().flat().items():
        assert variables[name].causality == "parameter" and variables[name].variability == "fixed"
        assert float(variables[name].start) == value, name
    assert float(variables["mass"].min) == 0.0
    assert float(variables["theta0"].max) == vehicle.PITCH_LIMIT
    assert float(variables["sub_step"].start) == vehicle.DEFAULT_SUB_STEP
    md = read_model_description(str(fmus["UmbilicalCable"]))
    variables = {v.name: v for v in md.modelVariables}
    assert float(variables["length"].start) == cable.CableParams().length
    assert float(variables["EA"].start) == cable.CableParams().EA
    assert variables["max_iterations"].type == "Integer"
    assert int(variables["max_iterations"].start) == cable.SolverSettings().max_iterations
    assert float(variables["turn_per_step"].max) == 1.0


def test_model_structure_declares_the_direct_dependencies(fmus):
    md = read_model_description(str(fmus["UmbilicalCable"]))
    for unknown in md.outputs:
        assert {d.name for d in unknown.dependencies} == CABLE_FEEDTHROUGH, unknown.variable.name
    assert [u.variable.name for u in md.initialUnknowns] == CABLE_OUTPUTS + CABLE_COUPLING_OUTPUTS + CABLE_EXTRA_OUTPUTS
    md = read_model_description(str(fmus["UnderwaterVehicle"]))
    assert [u.variable.name for u in md.outputs] == VEHICLE_OUTPUTS
    assert all(u.dependencies == [] for u in md.outputs)  # no direct feedthrough
    initial = {u.variable.name: {d.name for d in u.dependencies} for u in md.initialUnknowns}
    assert initial["x"] == {"x0"} and initial["r"] == {"r0"}
    assert {"x0", "psi0", "tether_point_x"} <= initial["tether_x"]


def test_guid_and_version_follow_the_sources(fmus, specs, tmp_path):
    for spec in specs.values():
        md = read_model_description(str(fmus[spec.model_identifier]))
        digest = fmubuild.source_digest(spec)
        assert md.guid == "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"tethersim:{spec.model_identifier}:{digest}")) + "}"
        assert md.guid == fmubuild.expected_guid(spec)
        assert md.version.endswith("+" + digest[:fmubuild.DIGEST_LENGTH])
        changed_core = tmp_path / spec.core.name
        changed_core.write_bytes(spec.core.read_bytes() + b"\n# a change\n")
        changed = fmubuild.FmuSpec(spec.model_identifier, spec.script, changed_core, spec.prefix)
        assert fmubuild.source_digest(changed) != digest


def test_needs_build_sees_missing_and_stale_fmus(fmus, tmp_path):
    _skip_if_sources_changed_since_the_build()
    assert fmubuild.needs_build(next(iter(fmus.values())).parent) is False
    assert fmubuild.needs_build(tmp_path) is True  # empty folder
    for path in fmus.values():
        shutil.copy(path, tmp_path)
    assert fmubuild.needs_build(tmp_path) is False
    stale = tmp_path / "UmbilicalCable.fmu"
    with zipfile.ZipFile(fmus["UmbilicalCable"]) as zin, zipfile.ZipFile(stale, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'guid="{', b'guid="{0', 1)
            zout.writestr(item, data)
    assert fmubuild.needs_build(tmp_path) is True


# ---------------------------------------------------------------------------------------------------
# Equivalence with the cores through fmpy.simulate_fmu (inputs from a table)
# ---------------------------------------------------------------------------------------------------
H = 0.1
N_STEPS = 20
TOL = 1e-12  # the FMU runs the same code on the same floats: only an interface mistake can exceed this


def _table(columns: dict) -> np.ndarray:
    t = np.arange(N_STEPS + 1) * H
    table = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in columns])
    table["time"] = t
    for n, f in columns.items():
        table[n] = f(t)
    return table


def test_vehicle_fmu_reproduces_the_core(fmus):
    table = _table({
        "tau_X": lambda t: 20.0 * np.sin(0.7 * t), "tau_Y": lambda t: 5.0 * np.cos(t),
        "tau_Z": lambda t: -3.0 + 0 * t, "tau_K": lambda t: 0.2 * np.sin(t), "tau_M": lambda t: -0.1 + 0 * t,
        "tau_N": lambda t: 0.5 * np.cos(0.3 * t), "cable_force_x": lambda t: -2.0 - 0.1 * t,
        "cable_force_y": lambda t: 0.3 + 0 * t, "cable_force_z": lambda t: 1.5 * np.sin(t),
        "current_x": lambda t: 0.2 + 0 * t, "current_y": lambda t: -0.1 + 0 * t, "current_z": lambda t: 0 * t,
    })
    start = {"x0": 1.0, "z0": 5.0, "psi0": 0.5, "u0": 0.2, "mass": 14.0, "damping_linear_v": 3.0}
    result = simulate_fmu(str(fmus["UnderwaterVehicle"]), stop_time=N_STEPS * H, output_interval=H,
                          input=table, start_values=start, output=VEHICLE_OUTPUTS)
    assert len(result) == N_STEPS + 1
    np.testing.assert_array_equal(result["time"], table["time"])  # fmpy's grid: k * h

    params = vehicle.VehicleParams(mass=14.0, damping_linear_v=3.0)
    ref = vehicle.Vehicle(params, [1.0, 0, 5.0, 0, 0, 0.5], [0.2, 0, 0, 0, 0, 0])
    names = list(table.dtype.names[1:])
    expected = [list(ref.x) + list(ref.tether_position()) + list(ref.tether_velocity())]
    for k in range(N_STEPS):
        u = [table[n][k] for n in names]
        t0, t1 = table["time"][k], table["time"][k + 1]
        ref.step(t0, t1 - t0, u[0:6], u[6:9], u[9:12])  # fmpy's step size is t_{k+1} - t_k
        expected.append(list(ref.x) + list(ref.tether_position()) + list(ref.tether_velocity()))
    got = np.array([[row[n] for n in VEHICLE_OUTPUTS] for row in result])
    np.testing.assert_allclose(got, np.array(expected), rtol=0, atol=TOL)
    assert abs(got[-1, 0] - got[0, 0]) > 0.1  # it moved: the comparison is not trivially of constants


def test_cable_fmu_reproduces_the_core(fmus):
    # The vehicle end moves on a small circle in a weak current: warm-started shooting every step.
    table = _table({
        "end_x": lambda t: 30.0 + 0.5 * np.cos(t), "end_y": lambda t: 0.5 * np.sin(t),
        "end_z": lambda t: 40.0 + 0.1 * t, "current_x": lambda t: 0.05 + 0 * t,
        "current_y": lambda t: 0.02 + 0 * t, "length": lambda t: 60.0 + 0 * t,
    })
    start = {"EA": 2.0e5, "wet_weight": 0.12}
    result = simulate_fmu(str(fmus["UmbilicalCable"]), stop_time=N_STEPS * H, output_interval=H,
                          input=table, start_values=start, output=CABLE_OUTPUTS)
    assert len(result) == N_STEPS + 1

    solver = cable.CableSolver(cable.CableParams(EA=2.0e5, wet_weight=0.12))

    def outputs(k):
        row = table[k]
        sol = solver.solve((0.0, 0.0, 0.0), (row["end_x"], row["end_y"], row["end_z"]),
                           (row["current_x"], row["current_y"], 0.0), row["length"])
        return [*sol.end_force, *sol.top_force, sol.end_tension, sol.top_tension, sol.residual, sol.iterations]

    # the initial outputs come from the inputs at t0; after the step from t_k they are those of inputs(t_k)
    # (one solve for t0: setting an input to the value it has causes no new solve)
    initial = outputs(0)
    expected = [initial, initial] + [outputs(k) for k in range(1, N_STEPS)]
    got = np.array([[row[n] for n in CABLE_OUTPUTS] for row in result])
    np.testing.assert_allclose(got, np.array(expected), rtol=0, atol=TOL)
    assert np.all(got[2:, -1] >= 1)  # shooting iterations happened (not the closed form)


# ---------------------------------------------------------------------------------------------------
# Instances side by side, rollback, faults (fmpy's low-level FMU2Slave, in this process)
# ---------------------------------------------------------------------------------------------------
def test_cable_outputs_follow_inputs_set_in_initialisation_mode(unzipped):
    """What a master needs to propagate initial values through the direct feedthrough."""
    inst = Instance(unzipped, "UmbilicalCable", "initial_values", [])
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    solver = cable.CableSolver()
    for end in ((25.0, 5.0, 35.0), (26.0, 5.0, 35.0)):
        inst.set(end_x=end[0], end_y=end[1], end_z=end[2])
        sol = solver.solve((0, 0, 0), end, (0, 0, 0), 60.0)
        assert inst.get("end_force_x", "end_force_y", "end_force_z") == sol.end_force.tolist()
    inst.fmu.exitInitializationMode()
    assert inst.get("top_tension") == [sol.top_tension]
    inst.free()


def test_the_controller_fmu_computes_what_its_core_does_and_restores_its_state(unzipped):
    """Through fmpy: the delivered wrench and thrusts equal the controller core's for the same inputs,
    step after step, and an FMU state taken mid-run reproduces the rest of it bitwise."""
    log = []
    inst = Instance(unzipped, "HoverController", "ctl", log)
    inst.init(z=30.0, z_ref=30.0, x_ref=1.0)
    ref = controller.HoverController(controller.ControllerParams())
    ref.output([0, 0, 30, 0, 0, 0], [0] * 6, (1.0, 0, 30, 0), (0,) * 6)   # latched where the FMU latched
    outputs = [f"tau_{a}" for a in "XYZKMN"] + [f"thrust_{i}" for i in range(1, 9)]
    eta, nu = [0.0, 0.0, 30.0, 0.0, 0.0, 0.0], [0.0] * 6
    rows, state = [], None
    for k in range(8):
        eta[0], nu[0] = 0.01 * k, 0.05
        inst.set(x=eta[0], u=nu[0])
        res = ref.output(eta, nu, (1.0, 0, 30, 0), (0,) * 6)
        got = inst.get(*outputs)
        assert got == list(res.wrench) + list(res.thrusts)
        if k == 3:
            state = inst.fmu.getFMUstate()
        inst.fmu.doStep(0.1 * k, 0.1)
        ref.advance(0.1, eta, nu, (1.0, 0, 30, 0), (0,) * 6)
        rows.append(got)
    inst.fmu.setFMUstate(state)
    again = []
    for k in range(3, 8):
        eta[0], nu[0] = 0.01 * k, 0.05
        inst.set(x=eta[0], u=nu[0])
        again.append(inst.get(*outputs))
        inst.fmu.doStep(0.1 * k, 0.1)
    assert again == rows[3:]
    inst.fmu.freeFMUstate(state)
    assert not [m for m in log if m[1] != 0], log
    inst.free()


def test_two_instances_of_each_and_both_types_interleaved_do_not_interfere(unzipped):
    log = []
    v1, v2 = (Instance(unzipped, "UnderwaterVehicle", f"v{i}", log) for i in (1, 2))
    c1, c2 = (Instance(unzipped, "UmbilicalCable", f"c{i}", log) for i in (1, 2))
    v1.init(mass=12.0, x0=1.0)
    v2.init(mass=16.0, x0=-1.0)
    c1.init(EA=1.0e5, wet_weight=0.10)   # sinking: in 0.05 m/s the buoyant default would (rightly) warn that
    c2.init(EA=0.0, wet_weight=0.3)      # it rises above its top
    rv1 = vehicle.Vehicle(vehicle.VehicleParams(mass=12.0), [1.0, 0, 0, 0, 0, 0])
    rv2 = vehicle.Vehicle(vehicle.VehicleParams(mass=16.0), [-1.0, 0, 0, 0, 0, 0])
    rc1 = cable.CableSolver(cable.CableParams(EA=1.0e5, wet_weight=0.10))
    rc2 = cable.CableSolver(cable.CableParams(EA=0.0, wet_weight=0.3))
    for k in range(10):
        t = k * H
        for inst, ref, tau in ((v1, rv1, 10.0), (v2, rv2, -7.0)):
            inst.set(tau_X=tau, tau_N=0.1 * k)
            inst.fmu.doStep(t, H)
            ref.step(t, H, [tau, 0, 0, 0, 0, 0.1 * k], [0, 0, 0], [0, 0, 0])
            assert inst.get("x", "psi", "tether_y") == [ref.x[0], ref.x[5], ref.tether_position()[1]]
        for inst, ref, end, current in ((c1, rc1, (30.0 + 0.1 * k, 0.0, 40.0), 0.05),
                                        (c2, rc2, (20.0, 0.1 * k, 45.0), 0.0)):
            inst.set(end_x=end[0], end_y=end[1], end_z=end[2], current_x=current)
            inst.fmu.doStep(t, H)
            sol = ref.solve((0, 0, 0), end, (current, 0, 0), 60.0)
            assert inst.get("end_force_x", "end_force_z", "top_tension") == \
                [sol.end_force[0], sol.end_force[2], sol.top_tension]
    assert not [m for m in log if m[1] != 0], log
    for inst in (v1, v2, c1, c2):
        inst.free()


@pytest.mark.parametrize("model, drive", [
    ("UnderwaterVehicle", lambda inst, k: inst.set(tau_X=10.0 * math.sin(k), tau_M=0.1, current_y=0.1)),
    ("UmbilicalCable", lambda inst, k: inst.set(end_x=30.0 + 0.2 * k, end_y=0.1 * k, current_x=0.05)),
])
def test_rollback_and_serialization_are_bitwise(unzipped, model, drive):
    log = []
    inst = Instance(unzipped, model, "rollback", log)
    inst.init()
    outputs = VEHICLE_OUTPUTS if model == "UnderwaterVehicle" else CABLE_OUTPUTS
    for k in range(3):
        drive(inst, k)
        inst.fmu.doStep(k * H, H)
    state = inst.fmu.getFMUstate()
    serialized = inst.fmu.serializeFMUstate(state)

    def run():
        rows = []
        for k in range(3, 8):
            drive(inst, k)
            inst.fmu.doStep(k * H, H)
            rows.append(inst.get(*outputs))
        return rows

    first = run()
    inst.fmu.setFMUstate(state)
    second = run()
    restored = inst.fmu.deSerializeFMUstate(serialized)
    inst.fmu.setFMUstate(restored)
    third = run()
    assert first == second == third  # to the last bit
    other = Instance(unzipped, model, "restored_elsewhere", log)  # a fresh instance continues the same way
    other.init()
    other.fmu.setFMUstate(other.fmu.deSerializeFMUstate(serialized))
    assert [row for row in (lambda: [(drive(other, k), other.fmu.doStep(k * H, H), other.get(*outputs))[2]
                                     for k in range(3, 8)])()] == first
    inst.fmu.freeFMUstate(state)
    inst.fmu.freeFMUstate(restored)
    assert not [m for m in log if m[1] != 0], log
    inst.free()
    other.free()


def test_reset_gives_a_fresh_instance(unzipped):
    log = []
    inst = Instance(unzipped, "UnderwaterVehicle", "reset", log)
    inst.init(x0=2.0)
    inst.set(tau_Y=5.0)
    for k in range(3):
        inst.fmu.doStep(k * H, H)
    moved = inst.get("y")[0]
    inst.fmu.reset()
    assert inst.get("x", "y") == [0.0, 0.0]  # parameters back to their start values
    inst.init(x0=2.0)
    inst.set(tau_Y=5.0)
    for k in range(3):
        inst.fmu.doStep(k * H, H)
    assert inst.get("x", "y") == [2.0, moved] and moved > 0.0
    assert not [m for m in log if m[1] != 0], log
    inst.free()


RESTORE_SCRIPT = textwrap.dedent("""
    import json, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    fmu_path, state_file, model, names = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:-1:2]
    values = [float(v) for v in sys.argv[5:-1:2]]
    md = read_model_description(fmu_path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu_path), modelIdentifier=model, instanceName="elsewhere")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setFMUstate(fmu.deSerializeFMUstate(open(state_file, "rb").read()))
    rows = []
    for k in range(3, 6):
        fmu.setReal([vr[n] for n in names], [v * k for v in values])
        fmu.doStep(k * 0.1, 0.1)
        rows.append(fmu.getReal([vr[n] for n in json.loads(sys.argv[-1])]))
    print(json.dumps(rows))
    # free before exit: pythonfmu's library can corrupt the heap when a process exits with a live
    # instance (its teardown then runs after Python's), seen as "corrupted double-linked list"
    fmu.terminate()
    fmu.freeInstance()
""")


@pytest.mark.parametrize("model, drive", [("UnderwaterVehicle", {"tau_X": 3.0, "tau_M": 0.05}),
                                          ("UmbilicalCable", {"end_x": 5.0, "current_x": 0.02})])
def test_a_serialized_state_continues_identically_in_another_process(fmus, unzipped, tmp_path, model, drive):
    inst = Instance(unzipped, model, f"serialize_{model}", [])
    inst.init()
    for k in range(3):
        inst.set(**{n: v * k for n, v in drive.items()})
        inst.fmu.doStep(k * H, H)
    state = inst.fmu.getFMUstate()
    (tmp_path / "state.bin").write_bytes(inst.fmu.serializeFMUstate(state))
    outputs = VEHICLE_OUTPUTS if model == "UnderwaterVehicle" else CABLE_OUTPUTS
    here = []
    for k in range(3, 6):
        inst.set(**{n: v * k for n, v in drive.items()})
        inst.fmu.doStep(k * H, H)
        here.append(inst.get(*outputs))
    inst.fmu.freeFMUstate(state)
    inst.free()
    script = tmp_path / "restore.py"
    script.write_text(RESTORE_SCRIPT)
    args = [str(fmus[model]), str(tmp_path / "state.bin"), model]
    args += [x for n, v in drive.items() for x in (n, repr(v))] + [json.dumps(outputs)]
    proc = subprocess.run([sys.executable, "-I", str(script), *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == here  # to the last bit


def _status_of(call):
    try:
        call()
    except FMICallException as exc:
        return exc.status
    return 0


def test_bad_inputs_and_parameters_return_discard_or_error_with_a_message_and_the_host_survives(unzipped):
    """Bad inputs give fmi2Discard at doStep (a retry with other inputs works); what the slave can only
    log as an Error (pythonfmu 0.7 returns OK) returns fmi2Error through the status shim in front of
    pythonfmu's library (tethersim/fmus/fmi2_status_shim.c): a getReal of outputs the cable could not solve,
    a parameter out of range at exitInitializationMode."""
    log = []
    v = Instance(unzipped, "UnderwaterVehicle", "bad_vehicle", log)
    v.init()
    v.set(tau_Z=float("nan"))
    assert _status_of(lambda: v.fmu.doStep(0.0, H)) == 2  # fmi2Discard
    assert log[-1][:3] == ("bad_vehicle", 2, "logStatusDiscard") and "tau_Z = nan" in log[-1][3]
    v.set(tau_Z=0.0)
    assert _status_of(lambda: v.fmu.doStep(0.0, H)) == 0  # the instance still works

    c = Instance(unzipped, "UmbilicalCable", "bad_cable", log)
    c.init(EA=0.0)
    c.set(end_x=100.0, end_z=0.0)  # 60 m inextensible cable, 100 m span
    assert _status_of(lambda: c.get("end_force_x")) == 3  # fmi2Error, from the shim
    assert log[-1][1] == 3 and "no static solution" in log[-1][3]  # the message behind it
    assert _status_of(lambda: c.fmu.doStep(0.0, H)) == 2
    assert log[-1][1] == 2 and "100.0" in log[-1][3]
    c.set(end_x=30.0, end_z=40.0)
    assert _status_of(lambda: c.fmu.doStep(0.0, H)) == 0 and math.isfinite(c.get("end_tension")[0])

    p = Instance(unzipped, "UmbilicalCable", "bad_parameter", log)
    p.fmu.setupExperiment(startTime=0.0)
    p.fmu.enterInitializationMode()
    p.set(rho_water=-5.0)
    assert _status_of(p.fmu.exitInitializationMode) == 3  # pythonfmu alone would answer OK
    assert log[-1][1] == 3 and "rho_water = -5.0" in log[-1][3]
    assert _status_of(lambda: p.fmu.doStep(0.0, H)) == 2
    assert "rho_water = -5.0" in log[-1][3]
    for inst in (v, c, p):
        inst.free()


def test_status_shim_sits_in_front_of_pythonfmu_and_fmpy_raises_on_a_refused_parameter(fmus):
    from tethersim.fmus.kernelbuild import c_compiler

    if c_compiler() is None:
        pytest.skip("no C compiler: the FMUs carry pythonfmu's library alone")
    for model, path in fmus.items():
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
        assert {f"binaries/linux64/{model}.so", f"binaries/linux64/{model}_pythonfmu.so"} <= names
    # fmpy's default: logging off. pythonfmu alone would drop the message and answer OK (the run then
    # stopped early without an exception); through the shim the message arrives and the call fails.
    # (Where fmpy prints it depends on which Python callback its process-wide logger proxy holds; the
    # message itself is checked with our own logger in the test of bad inputs above.)
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode failed with status 3"):
        simulate_fmu(str(fmus["UmbilicalCable"]), stop_time=0.2, output_interval=0.1,
                     start_values={"end_z": 30.0, "diameter": -1.0})
    result = simulate_fmu(str(fmus["UmbilicalCable"]), stop_time=0.2, output_interval=0.1, start_values={"end_z": 30.0})
    assert len(result) == 3 and np.all(np.isfinite(result["end_tension"]))   # a good run is untouched


# ---------------------------------------------------------------------------------------------------
# Bundling: the FMU runs its own code, from anywhere, whatever the host imported
# ---------------------------------------------------------------------------------------------------
HOST_SCRIPT = textwrap.dedent('''
    """Run both FMUs in a fresh host; print their outputs as JSON. argv: fmu_dir mode [tree]"""
    import importlib.abc, json, sys
    from pathlib import Path
    import numpy as np
    fmu_dir, mode = Path(sys.argv[1]), sys.argv[2]
    repo_src = Path(sys.argv[3]).resolve()
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != repo_src]  # the repo is not visible
    extra = {}
    if mode == "altered":  # the host imports the altered source copy of tethersim and monkey-patches it
        tree = Path(sys.argv[4])
        sys.path.insert(0, str(tree / "fmu_src"))
        import tethersim.cores.cable, tethersim.cores.vehicle
        assert Path(tethersim.__file__).resolve().is_relative_to(tree.resolve())
        ref = tethersim.cores.vehicle.Vehicle(tethersim.cores.vehicle.VehicleParams())
        ref.step(0.0, 0.1, [10.0, 0, 0, 0, 0, 0], [0, 0, 0], [0, 0, 0])
        extra["host_vehicle_x"] = float(ref.x[0])
        solver = tethersim.cores.cable.CableSolver(tethersim.cores.cable.CableParams())
        extra["host_cable_fx"] = float(solver.solve((0, 0, 0), (30.0, 0, 40.0)).end_force[0])
        def refuse(*args, **kwargs):
            raise RuntimeError("the host's tethersim.cores.cable was used")
        tethersim.cores.cable.CableSolver.solve = refuse
        tethersim.cores.vehicle.Vehicle.step = refuse
    elif mode == "absent":  # as on a machine without the package: tethersim cannot be imported at all
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name == "tethersim" or name.startswith("tethersim."):
                    raise ModuleNotFoundError(name)
        sys.meta_path.insert(0, Block())
    from fmpy import simulate_fmu
    table = np.array([(0.0, 10.0, 30.0), (0.5, 10.0, 30.5)],
                     dtype=[("time", float), ("tau_X", float), ("end_x", float)])
    out = {}
    for model, names in (("UnderwaterVehicle", ["x", "u", "tether_x"]),
                         ("UmbilicalCable", ["end_force_x", "end_force_z", "top_tension"])):
        res = simulate_fmu(str(fmu_dir / f"{model}.fmu"), stop_time=0.5, output_interval=0.1,
                           input=table[["time"] + (["tau_X"] if model == "UnderwaterVehicle" else ["end_x"])],
                           output=names)
        out[model] = [[float(row[n]) for n in names] for row in res]
    out["tethersim_modules"] = sorted(m for m in sys.modules if m == "tethersim" or m.startswith("tethersim."))
    out["bundled_modules"] = sorted(m for m in sys.modules if m.startswith("tethersim_"))
    out.update(extra)
    print(json.dumps(out), flush=True)
    # End without the interpreter's finalisation: pythonfmu 0.7's library can abort a process at exit after
    # all output (glibc "corrupted double-linked list"; seen in two of this project's test runs, one a
    # clean-clone CI run of this test; README, "Non-Python hosts"). What this host checks is above; the C
    # hosts of test_fmu_hosts check a clean exit.
    import os
    os._exit(0)
''')

# Appended to the COPY of each core after the build: every default parameter (a model constant) doubled.
ALTERATION = {
    "vehicle.py": "\nVehicleParams.__init__.__defaults__ = "
                  "tuple(2.0 * d for d in VehicleParams.__init__.__defaults__)\n",
    "cable.py": "\nCableParams.__init__.__defaults__ = tuple(2.0 * d if isinstance(d, float) else d\n"
                "                                         for d in CableParams.__init__.__defaults__)\n",
}


def _host(fmu_dir, mode, cwd, tree=None):
    script = cwd / "host.py"
    script.write_text(HOST_SCRIPT)
    args = [sys.executable, "-I", str(script), str(fmu_dir), mode, str(REPO / "fmu_src")]
    proc = subprocess.run(args + ([str(tree)] if tree else []), cwd=cwd, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_bundled_code_runs_from_anywhere_and_is_never_shadowed(tmp_path):
    tree = tmp_path / "tree"  # a copy of the sources: the real repository is never modified
    shutil.copytree(REPO / "fmu_src", tree / "fmu_src", ignore=shutil.ignore_patterns("*.egg-info", "__pycache__"))
    build = subprocess.run(
        [sys.executable, "-I", "-c", "import sys; sys.path.insert(0, sys.argv[1]); from tethersim.fmus import build as fmubuild; "
         "assert fmubuild.SRC == __import__('pathlib').Path(sys.argv[1]).resolve(); "
         "fmubuild.build_all(__import__('pathlib').Path(sys.argv[2]), validate=False)",
         str(tree / "fmu_src"), str(tmp_path / "built")], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    for model in ("UnderwaterVehicle", "UmbilicalCable"):
        shutil.copy(tmp_path / "built" / f"{model}.fmu", elsewhere)
    cwd = tmp_path / "cwd"
    cwd.mkdir()

    built = _host(elsewhere, "plain", cwd)
    assert built["tethersim_modules"] == []  # the FMUs imported nothing called tethersim
    assert {m.split("_")[1] for m in built["bundled_modules"]} == {"underwatervehicle", "umbilicalcable"}
    assert len(built["bundled_modules"]) == 6  # slave, core and support of each, under their own names

    for name, text in ALTERATION.items():
        with open(tree / "fmu_src" / "tethersim" / "cores" / name, "a") as fh:
            fh.write(text)
    altered = _host(elsewhere, "altered", cwd, tree)
    assert altered["UnderwaterVehicle"] == built["UnderwaterVehicle"]
    assert altered["UmbilicalCable"] == built["UmbilicalCable"]
    # ... while the altered source really gives other numbers (so the equality above proves something)
    assert altered["host_vehicle_x"] != built["UnderwaterVehicle"][1][0]
    assert altered["host_cable_fx"] != built["UmbilicalCable"][0][0]
    assert "tethersim.cores.cable" in altered["tethersim_modules"]

    absent = _host(elsewhere, "absent", cwd)
    assert absent["UnderwaterVehicle"] == built["UnderwaterVehicle"]
    assert absent["UmbilicalCable"] == built["UmbilicalCable"]


# ---------------------------------------------------------------------------------------------------
# A non-Python host (C, dlopen): the README's LD_PRELOAD recipe
# ---------------------------------------------------------------------------------------------------
C_HOST = r"""
/* Minimal FMI 2.0 co-simulation host: argv = library guid resource_uri vr_in value vr_out n_steps h */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
typedef void *Component;
typedef unsigned int VR;
typedef struct {
  void (*logger)(void *, const char *, int, const char *, const char *, ...);
  void *(*allocateMemory)(size_t, size_t);
  void (*freeMemory)(void *);
  void *stepFinished;
  void *componentEnvironment;
} Callbacks;
static void logger(void *env, const char *name, int status, const char *category, const char *message, ...) {
  va_list ap;
  va_start(ap, message);
  fprintf(stderr, "[%s %d] ", name, status);
  vfprintf(stderr, message, ap);
  fprintf(stderr, "\n");
  va_end(ap);
}
int main(int argc, char **argv) {
  void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 2; }
  Component (*instantiate)(const char *, int, const char *, const char *, const Callbacks *, int, int) =
      dlsym(lib, "fmi2Instantiate");
  int (*setup)(Component, int, double, double, int, double) = dlsym(lib, "fmi2SetupExperiment");
  int (*enter)(Component) = dlsym(lib, "fmi2EnterInitializationMode");
  int (*leave)(Component) = dlsym(lib, "fmi2ExitInitializationMode");
  int (*set_real)(Component, const VR *, size_t, const double *) = dlsym(lib, "fmi2SetReal");
  int (*get_real)(Component, const VR *, size_t, double *) = dlsym(lib, "fmi2GetReal");
  int (*do_step)(Component, double, double, int) = dlsym(lib, "fmi2DoStep");
  int (*terminate)(Component) = dlsym(lib, "fmi2Terminate");
  void (*free_instance)(Component) = dlsym(lib, "fmi2FreeInstance");
  Callbacks cb = {logger, calloc, free, NULL, NULL};
  Component c = instantiate("c_host", 1, argv[2], argv[3], &cb, 0, 1);
  if (!c) { fprintf(stderr, "instantiate failed\n"); return 3; }
  VR in = (VR)atoi(argv[4]), out = (VR)atoi(argv[6]);
  double value = atof(argv[5]), result = 0.0, h = atof(argv[8]);
  int n = atoi(argv[7]);
  int status = setup(c, 0, 0.0, 0.0, 0, 0.0) | enter(c) | set_real(c, &in, 1, &value) | leave(c);
  for (int k = 0; k < n; k++) status |= do_step(c, k * h, h, 1);
  status |= get_real(c, &out, 1, &result);
  printf("%d %.17g\n", status, result);
  terminate(c);
  free_instance(c);
  return status;
}
"""


def _libpython():
    import sysconfig
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    path = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    return path if path.is_file() else None


@pytest.mark.skipif(shutil.which("gcc") is None or _libpython() is None or sys.platform != "linux",
                    reason="needs Linux, gcc and a shared libpython")
def test_a_c_host_runs_the_fmu_with_ld_preload_of_libpython(unzipped, tmp_path):
    import site
    source = tmp_path / "host.c"
    source.write_text(C_HOST)
    host = tmp_path / "host"
    subprocess.run(["gcc", "-O1", "-o", str(host), str(source), "-ldl"], check=True, timeout=120)
    unzipdir, md = unzipped["UnderwaterVehicle"]
    vr = {v.name: v.valueReference for v in md.modelVariables}
    env = {"PATH": "/usr/bin:/bin", "LD_PRELOAD": str(_libpython()), "PYTHONHOME": sys.base_prefix,
           "PYTHONPATH": site.getsitepackages()[0]}  # numpy and scipy of this environment
    library = Path(unzipdir) / "binaries" / "linux64" / "UnderwaterVehicle.so"
    proc = subprocess.run([str(host), str(library), md.guid, (Path(unzipdir) / "resources").as_uri(),
                           str(vr["tau_X"]), "10.0", str(vr["x"]), "10", "0.1"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    # pythonfmu 0.7's library may abort a non-Python process at exit, after all output is written: its
    # interpreter finalisation resets a static that the C++ exit handlers already freed (README,
    # "Non-Python hosts"; tests/interop_fmus/probes.py PYTHONFMU_EXIT_ABORT). That abort, and only it, is
    # accepted; the numbers below must be complete and exact either way.
    assert proc.returncode in (0, PYTHONFMU_EXIT_ABORT), proc.stderr
    status, x = proc.stdout.split()
    # the same calls from this (Python) host give the same number to the last bit
    inst = Instance(unzipped, "UnderwaterVehicle", "python_host", [])
    inst.init(tau_X=10.0)
    for k in range(10):
        inst.fmu.doStep(k * 0.1, 0.1)
    assert (int(status), float(x)) == (0, inst.get("x")[0])
    assert float(x) > 0.1  # 10 N forward for 1 s moved it
    inst.free()
