"""Wrapper tests of the two FMU slaves without a built binary: the slave classes are imported from
fmu_src/ (under test-only module names, so they never collide with a built FMU's modules) and driven
through the same Python entry points pythonfmu's C++ layer calls."""

import importlib.util
import math
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pythonfmu.enums import Fmi2Status

from tethersim.cores import cable, controller, vehicle
from tethersim.fmus import slave as fmuslave
from tethersim.fmus.build import UNIT_DEFINITIONS

SRC = Path(__file__).resolve().parents[1] / "fmu_src"

# design.md section 2, in registration (= value reference) order
VEHICLE_INPUTS = ["tau_X", "tau_Y", "tau_Z", "tau_K", "tau_M", "tau_N", "cable_force_x", "cable_force_y",
                  "cable_force_z", "current_x", "current_y", "current_z"]
VEHICLE_OUTPUTS = ["x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r", "tether_x", "tether_y",
                   "tether_z", "tether_vx", "tether_vy", "tether_vz"]
CABLE_INPUTS = ["end_x", "end_y", "end_z", "end_vx", "end_vy", "end_vz", "top_x", "top_y", "top_z",
                "top_vx", "top_vy", "top_vz", "current_x", "current_y", "current_z", "length"]
CABLE_OUTPUTS = ["end_force_x", "end_force_y", "end_force_z", "top_force_x", "top_force_y", "top_force_z",
                 "end_tension", "top_tension", "solver_residual", "solver_iterations"]


def _load(script: str):
    name = f"tethersim_test_dev_{script}"
    if name not in sys.modules:
        # The slave finds its core and support as <name>_core / <name>_support in sys.modules: give it the
        # very modules this test compares with (a core file may be edited while the tests run).
        sys.modules[f"{name}_core"] = {"UnderwaterVehicle": vehicle, "UmbilicalCable": cable,
                                        "HoverController": controller}[script]
        sys.modules[f"{name}_support"] = fmuslave
        spec = importlib.util.spec_from_file_location(name, SRC / f"{script}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


class Driver:
    """Calls a slave the way pythonfmu's C++ layer does, by value reference."""

    def __init__(self, script: str, name: str = "inst"):
        module = _load(script)
        self.module = module
        self.slave = getattr(module, script)(instance_name=name, resources=str(SRC))
        self.vr = {var.name: vr for vr, var in self.slave.vars.items()}

    def set(self, **values):
        for name, value in values.items():
            if isinstance(value, int) and self.slave.fmu_variable_info[name]["unit"] is None:
                self.slave.set_integer([self.vr[name]], [value])
            else:
                self.slave.set_real([self.vr[name]], [float(value)])

    def get(self, *names):
        return self.slave.get_real([self.vr[n] for n in names])

    def init(self, **values):
        self.slave.setup_experiment(0.0, None, None)
        self.slave.enter_initialization_mode()
        self.set(**values)
        self.slave.exit_initialization_mode()

    def messages(self):
        out = [(m.status, m.category, m.msg) for m in self.slave.log_queue]
        self.slave.log_queue.clear()
        return out


def _causality(slave, name):
    return slave.vars[[vr for vr, v in slave.vars.items() if v.name == name][0]].causality.name


# ---------------------------------------------------------------------------------------------------
# Interface
# ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("script, inputs, outputs", [
    ("UnderwaterVehicle", VEHICLE_INPUTS, VEHICLE_OUTPUTS),
    ("UmbilicalCable", CABLE_INPUTS, CABLE_OUTPUTS),
])
def test_interface_comes_first_in_design_order(script, inputs, outputs):
    d = Driver(script)
    names = [v.name for v in d.slave.vars.values()]
    assert names[:len(inputs) + len(outputs)] == inputs + outputs
    assert [d.slave.vars[i].value_reference for i in range(len(names))] == list(range(len(names)))
    for n in inputs:
        assert _causality(d.slave, n) == "input"
    for n in outputs:
        assert _causality(d.slave, n) == "output"


def test_vehicle_parameters_are_the_core_flat_names_with_core_defaults():
    d = Driver("UnderwaterVehicle")
    defaults = vehicle.VehicleParams().flat()
    extra = ["x0", "y0", "z0", "phi0", "theta0", "psi0", "u0", "v0", "w0", "p0", "q0", "r0", "sub_step"]
    assert d.slave.parameter_names == list(defaults) + extra
    for name, value in defaults.items():
        assert d.slave.value(name) == value
    assert d.slave.value("sub_step") == vehicle.DEFAULT_SUB_STEP


def test_cable_parameters_are_the_core_fields_with_core_defaults():
    d = Driver("UmbilicalCable")
    params, settings = cable.CableParams(), cable.SolverSettings()
    expected = {**{k: getattr(params, k) for k in ("diameter", "wet_weight", "EA", "cd_normal", "cd_tangential",
                                                    "rho_water", "relative_drag")},
                **{f: getattr(settings, f) for f in settings.__dataclass_fields__},
                "breaking_load": 1557.0, "working_load_fraction": 0.2}   # the tether's rating (fmuslave)
    assert set(d.slave.parameter_names) == set(expected)
    for name, value in expected.items():
        assert d.slave.value(name) == value
    assert d.slave.value("length") == params.length  # an input with the core's default as start


@pytest.mark.parametrize("script", ["UnderwaterVehicle", "UmbilicalCable"])
def test_every_real_has_a_defined_unit_and_a_description(script):
    d = Driver(script)
    for var in d.slave.vars.values():
        info = d.slave.fmu_variable_info[var.name]
        assert var.description, var.name
        if type(var).__name__ == "Real":
            assert info["unit"] in UNIT_DEFINITIONS, var.name


# ---------------------------------------------------------------------------------------------------
# Behaviour against the cores
# ---------------------------------------------------------------------------------------------------
def test_vehicle_steps_like_the_core():
    d = Driver("UnderwaterVehicle")
    d.init(x0=1.0, psi0=0.4, u0=0.3, mass=14.0)
    ref = vehicle.Vehicle(vehicle.VehicleParams(mass=14.0), [1, 0, 0, 0, 0, 0.4], [0.3, 0, 0, 0, 0, 0])
    assert d.get("x", "psi", "u") == [1.0, 0.4, 0.3]
    assert d.get("tether_x", "tether_y", "tether_z") == list(ref.tether_position())
    tau, force, current = [5.0, -1.0, 2.0, 0.1, -0.2, 0.3], [1.0, 2.0, -3.0], [0.2, -0.1, 0.0]
    d.set(**dict(zip(VEHICLE_INPUTS, tau + force + current)))
    for k in range(5):
        assert d.slave.do_step(0.1 * k, 0.1) is True
        ref.step(0.1 * k, 0.1, tau, force, current)
    assert d.get(*VEHICLE_OUTPUTS) == list(ref.x) + list(ref.tether_position()) + list(ref.tether_velocity())


def test_cable_outputs_are_consistent_right_after_inputs_are_set_in_initialisation():
    d = Driver("UmbilicalCable")
    d.slave.setup_experiment(0.0, None, None)
    d.slave.enter_initialization_mode()
    d.set(end_x=20.0, end_z=35.0, length=50.0, EA=2.0e5)
    sol = cable.CableSolver(cable.CableParams(EA=2.0e5)).solve((0, 0, 0), (20.0, 0, 35.0), (0, 0, 0), 50.0)
    assert d.get("end_force_x", "end_force_y", "end_force_z") == list(sol.end_force)
    assert d.get("top_tension", "solver_iterations") == [sol.top_tension, sol.iterations]
    d.set(end_x=21.0)  # a further change before exitInitializationMode is seen as well
    sol = cable.CableSolver(cable.CableParams(EA=2.0e5)).solve((0, 0, 0), (21.0, 0, 35.0), (0, 0, 0), 50.0)
    assert d.get("end_force_x") == [sol.end_force[0]]


def test_cable_does_not_resolve_when_an_input_is_set_to_its_old_value(monkeypatch):
    d = Driver("UmbilicalCable")
    d.init()
    calls = []
    solve = d.slave._solver.solve
    monkeypatch.setattr(d.slave._solver, "solve", lambda *a: calls.append(a) or solve(*a))
    d.set(end_x=d.slave.value("end_x"), current_x=0.0)
    assert d.slave.do_step(0.0, 0.1) is True
    assert calls == []
    d.set(end_x=31.0)
    assert d.slave.do_step(0.1, 0.1) is True
    d.get("end_force_x")
    assert len(calls) == 1


# ---------------------------------------------------------------------------------------------------
# Faults: statuses and messages (pythonfmu: do_step False -> fmi2Discard; an exception -> fmi2Fatal)
# ---------------------------------------------------------------------------------------------------
def test_non_finite_vehicle_input_discards_the_step_naming_it_and_keeps_the_state():
    d = Driver("UnderwaterVehicle")
    d.init()
    d.set(tau_X=1.0)
    assert d.slave.do_step(0.0, 0.1)
    before = d.get(*VEHICLE_OUTPUTS)
    d.messages()
    d.set(cable_force_y=math.inf)
    assert d.slave.do_step(0.1, 0.1) is False
    ((status, category, msg),) = d.messages()
    assert status == Fmi2Status.discard and category == "logStatusDiscard"
    assert "cable_force_y = inf" in msg
    assert d.get(*VEHICLE_OUTPUTS) == before
    d.set(cable_force_y=0.0)  # a retry with a finite input succeeds
    assert d.slave.do_step(0.1, 0.1) is True


def test_infeasible_cable_discards_with_the_core_message_and_recovers():
    d = Driver("UmbilicalCable")
    d.init(EA=0.0)
    d.messages()
    d.set(end_x=70.0, end_z=0.0)  # inextensible, 60 m long, 70 m span
    assert d.slave.do_step(0.0, 0.1) is False
    messages = d.messages()
    assert any(s == Fmi2Status.discard and "no static solution" in m and "70.0" in m for s, _, m in messages)
    assert all(math.isnan(x) for x in d.get(*CABLE_OUTPUTS))
    d.set(end_x=30.0, end_z=40.0)
    assert d.slave.do_step(0.0, 0.1) is True
    assert math.isfinite(d.get("end_tension")[0])


def test_non_finite_cable_input_names_the_variable():
    d = Driver("UmbilicalCable")
    d.init()
    d.messages()
    d.set(top_z=math.nan)
    assert all(math.isnan(x) for x in d.get("end_force_x", "end_tension"))
    assert d.slave.do_step(0.0, 0.1) is False
    assert any("top_z = nan" in m for _, _, m in d.messages())


@pytest.mark.parametrize("script, name, value, fragment", [
    ("UnderwaterVehicle", "mass", -1.0, "mass = -1.0"),
    ("UnderwaterVehicle", "theta0", 1.6, "PITCH_LIMIT"),
    ("UnderwaterVehicle", "sub_step", 0.0, "sub_step = 0.0"),
    ("UmbilicalCable", "diameter", -0.01, "diameter = -0.01"),
    ("UmbilicalCable", "max_iterations", 0, "max_iterations"),
])
def test_parameter_out_of_range_is_an_error_at_initialisation_and_every_step_is_refused(script, name, value,
                                                                                        fragment):
    d = Driver(script)
    d.init(**{name: value})
    messages = d.messages()
    assert any(s == Fmi2Status.error and fragment in m for s, _, m in messages), messages
    assert d.slave.do_step(0.0, 0.1) is False
    assert d.slave.do_step(0.0, 0.1) is False
    assert any(s == Fmi2Status.discard and fragment in m for s, _, m in d.messages())


def test_parameters_are_fixed_after_initialisation():
    d = Driver("UnderwaterVehicle")
    d.init()
    d.messages()
    d.set(mass=20.0)
    assert d.slave.value("mass") == vehicle.VehicleParams().mass
    ((status, _, msg),) = d.messages()
    assert status == Fmi2Status.error and "mass" in msg and "fixed" in msg


def test_api_misuse_is_logged_not_raised():
    d = Driver("UmbilicalCable")
    d.init()
    d.messages()
    assert d.slave.get_real([999])[0] != d.slave.get_real([999])[0]  # NaN
    d.slave.set_real([d.vr["end_tension"]], [1.0])  # an output
    assert d.slave.get_integer([d.vr["end_x"]]) == [0]  # a Real asked as Integer
    assert d.slave.get_boolean([0]) == [False]
    assert d.slave.get_string([0]) == [""]
    assert d.slave.do_step(0.0, -0.1) is False
    messages = d.messages()
    assert len(messages) == 7 and all(s >= Fmi2Status.error or s == Fmi2Status.discard for s, _, _ in messages)


def test_an_internal_error_is_logged_with_traceback_and_refuses_later_steps(monkeypatch):
    d = Driver("UnderwaterVehicle")
    d.init()

    def boom(*args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(d.slave._vehicle, "step", boom)
    assert d.slave.do_step(0.0, 0.1) is False  # not an exception: pythonfmu would make it fmi2Fatal
    monkeypatch.undo()
    assert d.slave.do_step(0.0, 0.1) is False
    messages = d.messages()
    assert "ZeroDivisionError: a bug" in messages[0][2] and "Traceback" in messages[0][2]
    assert "refused" in messages[1][2]


# ---------------------------------------------------------------------------------------------------
# FMU state
# ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("script, inputs", [
    ("UnderwaterVehicle", {"tau_X": 5.0, "tau_N": 0.3, "current_y": 0.2}),
    ("UmbilicalCable", {"current_x": 0.05, "end_x": 30.5}),
    # relative drag with both ends moving, and the stiffness-aware coupling's inputs and lazy outputs
    ("UmbilicalCable", {"current_x": 0.3, "end_x": 30.5, "end_vx": 0.4, "end_vz": 0.1, "top_vx": 0.1}),
    ("UnderwaterVehicle", {"tau_X": 5.0, "cable_force_x": 1.0, "cable_stiffness_xx": -50.0,
                           "cable_stiffness_zx": 3.0, "cable_damping_zz": -2.0, "cable_ref_z": 29.0}),
])
def test_state_round_trip_through_bytes_is_bitwise_and_can_be_reused(script, inputs):
    d = Driver(script)
    d.init()
    d.set(**inputs)
    names = [v.name for v in d.slave.vars.values() if v.causality.name == "output"]
    assert d.slave.do_step(0.0, 0.1)
    state = d.slave._fmu_state_from_bytes(d.slave._fmu_state_to_bytes(d.slave._get_fmu_state()))

    def run():
        out = []
        for k in range(1, 4):
            d.set(end_x=30.5 + 0.1 * k) if script == "UmbilicalCable" else d.set(tau_Y=float(k))
            assert d.slave.do_step(0.1 * k, 0.1)
            out.append(d.get(*names))
        return out

    first = run()
    d.slave._set_fmu_state(state)
    second = run()
    d.slave._set_fmu_state(state)  # the same state twice: it must not have been changed by the first use
    third = run()
    assert first == second == third


def test_a_state_from_another_build_is_refused():
    d = Driver("UmbilicalCable")
    d.init()
    state = d.slave._get_fmu_state()
    state["build"] = "tethersim_umbilicalcable_000000000000"
    d.messages()
    d.slave._set_fmu_state(state)
    assert "another build" in d.messages()[0][2]
    garbage = d.slave._fmu_state_from_bytes(b"not a state")
    d.slave._set_fmu_state(garbage)
    assert "not a serialized state" in d.messages()[0][2]


def test_a_solve_close_to_the_iteration_limit_is_logged_as_a_warning_with_its_inputs():
    end, current = (30.0, 0.0, 40.0), (0.05, 0.0, 0.0)
    needed = cable.CableSolver().solve((0, 0, 0), end, current, 60.0).iterations  # cold, default settings
    assert needed >= 1
    d = Driver("UmbilicalCable")
    d.init(max_iterations=2 * needed - 1, current_x=current[0])  # still enough, but > half of it is used
    messages = d.messages()
    assert d.get("solver_iterations") == [needed]
    ((status, category, msg),) = messages
    assert status == Fmi2Status.warning and category == "logStatusWarning"
    assert f"needed {needed} Newton iterations in all (max_iterations = {2 * needed - 1} bounds each of its stages)" \
        in msg and "current = (0.05, 0.0, 0.0)" in msg


def test_from_the_source_tree_a_slave_loads_its_core_by_path_under_its_own_name():
    name = "tethersim_test_tree_UmbilicalCable"
    spec = importlib.util.spec_from_file_location(name, SRC / "UmbilicalCable.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    try:
        assert module.core.__name__ == f"{name}_core" and module.core is sys.modules[f"{name}_core"]
        assert Path(module.core.__file__) == SRC / "tethersim" / "cores" / "cable.py"
        assert module.core is not cable  # never the imported package's module
        assert Path(module.support.__file__) == SRC / "tethersim" / "fmus" / "slave.py"
    finally:
        for key in (f"{name}_core", f"{name}_support"):
            sys.modules.pop(key, None)


# Any inputs, including non-finite ones and infeasible geometry: the slave answers OK or Discard with a
# message, never an internal error (which would mean a core exception other than its documented errors).
_value = st.one_of(st.floats(-200.0, 200.0), st.sampled_from([math.nan, math.inf, -math.inf, 0.0]))


@settings(max_examples=40, deadline=None)
@given(ea=st.sampled_from([0.0, 1.0e3, 1.0e5, 1.0e9]), wet_weight=st.sampled_from([-0.2, 0.01, 0.1, 5.0]),
       steps=st.lists(st.tuples(_value, _value, _value, st.floats(-1.5, 1.5), st.floats(-10.0, 200.0)),
                      min_size=1, max_size=4))
def test_cable_slave_answers_any_input_with_ok_or_a_discard_message(ea, wet_weight, steps):
    # or, for a tension beyond the breaking load, an Error that names it and Discards that repeat it
    d = Driver("UmbilicalCable")
    d.init(EA=ea, wet_weight=wet_weight)
    parted = any("would part" in m for _, _, m in d.messages())
    for k, (x, y, z, current, length) in enumerate(steps):
        d.set(end_x=x, end_y=y, end_z=z, current_x=current, length=length)
        ok = d.slave.do_step(0.1 * k, 0.1)
        messages = d.messages()
        assert not any("internal error" in m for _, _, m in messages), messages
        if parted:
            assert not ok and "would part" in messages[0][2]
        elif ok:
            parted = any(s == Fmi2Status.error and "would part" in m for s, _, m in messages)
            assert all(math.isfinite(v) for v in d.get(*CABLE_OUTPUTS))
        else:
            assert any(s == Fmi2Status.discard for s, _, _ in messages)
            assert all(math.isnan(v) for v in d.get(*CABLE_OUTPUTS))


@settings(max_examples=40, deadline=None)
@given(steps=st.lists(st.tuples(*[st.one_of(st.floats(-1.0e4, 1.0e4), st.sampled_from([math.nan, 1.0e300]))] * 12),
                      min_size=1, max_size=4))
def test_vehicle_slave_answers_any_input_with_ok_or_a_discard_message(steps):
    d = Driver("UnderwaterVehicle")
    d.init()
    d.messages()
    for k, inputs in enumerate(steps):
        before = d.get(*VEHICLE_OUTPUTS)
        d.set(**dict(zip(VEHICLE_INPUTS, inputs)))
        ok = d.slave.do_step(0.1 * k, 0.1)
        messages = d.messages()
        assert not any("internal error" in m for _, _, m in messages), messages
        after = d.get(*VEHICLE_OUTPUTS)
        assert all(math.isfinite(v) for v in after)
        if not ok:
            assert any(s == Fmi2Status.discard for s, _, _ in messages)
            assert after == before  # a refused step leaves the state as it was


def test_one_warning_per_run_when_the_end_moves_faster_than_the_quasi_static_model_covers():
    limit = cable.CableParams().quasi_static_speed
    assert 0.085 < limit < 0.086              # sqrt(0.034 / (0.5 * 1025 * 0.0076 * 1.2)) = 0.0853 m/s
    d = Driver("UmbilicalCable")
    d.init(end_vx=0.9 * limit)                 # slower: no warning
    assert d.messages() == []
    for k, speed in enumerate((1.5 * limit, 2.0 * limit, 1.6 * limit)):
        d.set(end_vx=speed, end_x=30.0 + 0.01 * k)
        d.slave.do_step(0.1 * k, 0.1)
    warnings = [m for m in d.messages() if m[0] == Fmi2Status.warning and "relative to the top" in m[2]]
    ((status, category, msg),) = warnings      # once per run, with the speed, the limit and the alternative
    assert category == "logStatusWarning" and f"{1.5 * limit:.3g} m/s" in msg and f"{limit:.3g} m/s" in msg
    assert "LumpedMassCable" in msg


def test_a_cable_beyond_its_breaking_load_is_an_error_naming_the_tension_and_the_load():
    # 10 m of the default cable (EA 1e5 N) to an end 30 m away: strain about 200 %, 2e5 N
    d = Driver("UmbilicalCable")
    d.init(length=10.0, end_x=0.0, end_y=0.0, end_z=30.0)
    errors = [m for m in d.messages() if m[0] == Fmi2Status.error]
    ((_, category, msg),) = errors
    assert category == "logStatusError" and "inst: tension" in msg and "breaking load 1557 N" in msg
    assert "strain" in msg and "would part" in msg
    assert d.slave.do_step(0.0, 0.1) is False                      # and the instance refuses to go on
    assert "would part" in d.messages()[0][2]


def test_the_working_load_warns_once_per_crossing():
    d = Driver("UmbilicalCable")
    # a sinking 0.10 N/m tether (the default buoyant one is far tauter near the taut span)
    d.init(breaking_load=30.0, current_x=0.3, end_z=30.0, wet_weight=0.10)  # working load 6 N; starts at 4.7 N
    tensions = []
    for k, end_x in enumerate((30.0, 51.9, 51.95, 30.0, 51.9)):      # 4.7 N, about 9 N, more, 4.7 N, 9 N
        d.set(end_x=end_x, end_z=30.0)
        assert d.slave.do_step(0.1 * k, 0.1)
        tensions.append(max(d.get("end_tension", "top_tension")))
    warnings = [m[2] for m in d.messages() if m[0] == Fmi2Status.warning and "working load" in m[2]]
    assert tensions[0] < 6.0 < min(tensions[1], tensions[2], tensions[4]) and tensions[3] < 6.0, tensions
    assert len(warnings) == 2 and "above the working load 6 N" in warnings[0]     # rising twice: two warnings


def test_an_overload_at_start_values_the_host_never_set_is_only_a_warning():
    # fmpy.ssp leaves the connected inputs at their start values until after initialisation: the cable
    # then solves its top (set) against the end's start value (never set) and may find it overloaded
    d = Driver("UmbilicalCable")
    d.init(top_x=0.2, top_z=-29.9)                        # 76 m from the end's start (30, 0, 40)
    messages = d.messages()
    assert not [m for m in messages if m[0] == Fmi2Status.error]
    ((_, _, msg),) = [m for m in messages if m[0] == Fmi2Status.warning and "would part" in m[2]]
    assert "start values of end_x, end_y, end_z" in msg
    d.set(end_x=0.0, end_y=0.0, end_z=0.0)                # the true end: 30 m below the top, slack
    assert d.slave.do_step(0.0, 0.1) and not [m for m in d.messages() if m[0] == Fmi2Status.error]


def test_one_warning_per_run_when_the_buoyant_tether_rises_above_its_top():
    """The default tether is slightly buoyant: in a weak current the solution rises above the top end
    (a top at the surface: out of the water, where the model has no surface). Measured against the
    shape: top_force_z < 0 exactly where the shape's highest point is above the top."""
    d = Driver("UmbilicalCable")
    d.init(current_x=0.3, end_x=-0.2, end_y=0.0, end_z=29.9)     # held down by the current: no warning
    assert d.slave.do_step(0.0, 0.1)
    assert d.get("top_force_z")[0] > 0.0
    assert not [m for m in d.messages() if "rises above its top" in m[2]]
    for k, current in enumerate((0.1, 0.05, 0.1)):
        d.set(current_x=current)
        assert d.slave.do_step(0.1 * (k + 1), 0.1)
    assert d.get("top_force_z")[0] < 0.0
    warnings = [m for m in d.messages() if "rises above its top" in m[2]]
    assert len(warnings) == 1 and warnings[0][0] == Fmi2Status.warning
    solver = cable.CableSolver()
    shape = solver.solve((0, 0, 0), (-0.2, 0, 29.9), (0.1, 0, 0)).shape(200)
    assert min(p[2] for p in shape) < -1.0                     # metres above the top


def test_cable_error_estimate_is_the_cores_and_computed_only_when_read(monkeypatch):
    """solver_error_estimate publishes the core's estimate of the last solve; a step whose estimate nobody
    reads does not compute it (it costs about 4 integrations), and reading the stiffness does not either."""
    d = Driver("UmbilicalCable")
    current = (0.4, 0.1, 0.0)
    d.init(end_x=25.0, end_z=30.0, current_x=current[0], current_y=current[1])
    ref = cable.CableSolver().solve((0, 0, 0), (25.0, 0, 30.0), current)
    expected = ref.error_estimate
    calls = []
    original = d.module.core.CableSolution.error_estimate.fget
    monkeypatch.setattr(d.module.core.CableSolution, "error_estimate",
                        property(lambda sol: calls.append(1) or original(sol)))
    assert d.slave.do_step(0.0, 0.1) is True
    d.get("end_force_x", "end_stiffness_xx")
    assert calls == []
    (estimate,) = d.get("solver_error_estimate")
    assert calls == [1] and estimate == expected and 0.0 < estimate < 1e-3 * ref.end_tension
    d.set(end_x=25.5)
    assert d.slave.do_step(0.1, 0.1) is True
    d.get("end_force_x")
    assert calls == [1]


def test_cable_fmu_solves_a_folded_cable_in_a_strong_current():
    """The vehicle 2 m below the top with 58 m of slack tether in 0.8 m/s (the start of a dive): single
    shooting cannot solve it from any start the solver has; the FMU steps with finite forces (multiple
    shooting) and follows the vehicle down."""
    d = Driver("UmbilicalCable")
    d.init(end_z=2.0, current_x=0.8)
    for k in range(5):
        d.set(end_z=2.0 + 0.05 * k)
        assert d.slave.do_step(0.1 * k, 0.1) is True
        assert all(math.isfinite(v) for v in d.get("end_force_x", "end_force_y", "end_force_z"))
    assert d.get("top_force_x")[0] > 0.0        # the current streams the cable downstream (+x)
    assert not [m for m in d.messages() if m[0] != Fmi2Status.ok]


def test_cable_shape_outputs_are_the_cores_profile_and_computed_only_when_read(monkeypatch):
    """shape_{x,y,z}_<i> and shape_tension_<i> (i = 1 top .. SHAPE_POINTS vehicle end) are the core's profile
    of the last solution, at points equally spaced in arc length; not computed unless read."""
    d = Driver("UmbilicalCable")
    n = d.module.SHAPE_POINTS
    current = (0.3, 0.0, 0.0)
    d.init(end_x=20.0, end_z=30.0, current_x=current[0])
    calls = []
    original = d.module.core.CableSolution._profile
    monkeypatch.setattr(d.module.core.CableSolution, "_profile",
                        lambda sol, k: calls.append(k) or original(sol, k))
    assert d.slave.do_step(0.0, 0.1) is True
    d.get("end_force_x", "end_stiffness_xx", "solver_error_estimate")
    assert calls == []
    points = d.get(*[f"shape_{a}_{i}" for i in range(1, n + 1) for a in "xyz"])
    tensions = d.get(*[f"shape_tension_{i}" for i in range(1, n + 1)])
    assert calls == [n]
    ref = cable.CableSolver().solve((0, 0, 0), (20.0, 0, 30.0), current)
    assert points == ref.shape(n).ravel().tolist()
    assert tensions == [math.hypot(*t) for t in ref.tension_profile(n).tolist()]
    assert points[:3] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9) and points[-3:] == pytest.approx([20.0, 0.0, 30.0], abs=1e-6)
    assert tensions[0] == pytest.approx(ref.top_tension) and tensions[-1] == pytest.approx(ref.end_tension)


def test_one_warning_per_run_when_the_ends_together_give_the_folded_limit():
    """A vehicle docked at its cage in 0.64 m/s: the ends 0.3 mm apart, where multiple shooting finds no hairpin. The
    step succeeds with the core's limit of a vanishing span (tests/test_cable_domain.py checks it), publishes its
    error estimate and zero stiffness, and says so once per run."""
    d = Driver("UmbilicalCable")
    end, current = (0.0003114262703412654, -3.377558013868092e-05, -7.823498405516686e-05), (-0.0746, -0.6381, -0.0542)
    d.init(wet_weight=0.1, EA=0.0, relative_drag=0, length=85.7, end_x=end[0], end_y=end[1], end_z=end[2],
           current_x=current[0], current_y=current[1], current_z=current[2])
    assert d.slave.do_step(0.0, 0.1)
    d.set(end_x=2.0 * end[0])
    assert d.slave.do_step(0.1, 0.1)
    warnings = [m for m in d.messages() if "folded in half" in m[2]]
    assert len(warnings) == 1 and warnings[0][0] == Fmi2Status.warning
    sol = cable.CableSolver(cable.CableParams(length=85.7, wet_weight=0.1, EA=0.0, relative_drag=0)).solve(
        (0, 0, 0), (2.0 * end[0], end[1], end[2]), current)
    assert sol.method == "ends together"
    assert d.get("end_force_x", "end_force_y", "end_force_z") == sol.end_force.tolist()
    assert d.get("solver_error_estimate") == [sol.error_estimate]
    assert d.get(*(f"end_stiffness_{i}{j}" for i in "xyz" for j in "xyz")) == [0.0] * 9
