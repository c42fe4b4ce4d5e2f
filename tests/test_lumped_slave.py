"""LumpedMassCable.py without a built binary: the slave class with the modules it would bundle
(tethersim.cores.lumped as its core, tethersim.fmus.slave as support, tethersim.cores.cable for the initial shape)."""
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from tethersim.cores import cable, lumped
from tethersim.fmus import slave as fmuslave

pytest.importorskip("moordyn")
SRC = Path(__file__).resolve().parents[1] / "fmu_src"
# design.md section 2, in registration (= value reference) order: the UmbilicalCable interface
CABLE_INPUTS = ["end_x", "end_y", "end_z", "end_vx", "end_vy", "end_vz", "top_x", "top_y", "top_z",
                "current_x", "current_y", "current_z", "length"]
CABLE_OUTPUTS = ["end_force_x", "end_force_y", "end_force_z", "top_force_x", "top_force_y", "top_force_z",
                 "end_tension", "top_tension", "solver_residual", "solver_iterations"]


def _load():
    name = "tethersim_test_dev_LumpedMassCable"
    if name not in sys.modules:
        sys.modules[f"{name}_core"] = lumped
        sys.modules[f"{name}_support"] = fmuslave
        sys.modules[f"{name}_qs"] = cable
        spec = importlib.util.spec_from_file_location(name, SRC / "LumpedMassCable.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


@pytest.fixture
def slave():
    s = _load().LumpedMassCable(instance_name="inst", resources=str(SRC))
    yield s
    s.terminate()


def _vr(slave):
    return {var.name: vr for vr, var in slave.vars.items()}


def test_interface_is_that_of_umbilical_cable_in_design_order(slave):
    names = [v.name for v in slave.vars.values()]
    assert names[:len(CABLE_INPUTS) + len(CABLE_OUTPUTS)] == CABLE_INPUTS + CABLE_OUTPUTS
    units = {n: slave.fmu_variable_info[n]["unit"] for n in CABLE_INPUTS + CABLE_OUTPUTS}
    assert units["end_x"] == "m" and units["end_vx"] == "m/s" and units["end_force_z"] == "N"


def test_in_a_current_the_outputs_start_at_the_quasi_static_solution(slave):
    vr = _vr(slave)
    current, end = (0.1, 0.15, 0.0), (20.0, 15.0, 42.0)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.set_real([vr[n] for n in ("end_x", "end_y", "end_z", "current_x", "current_y", "current_z")],
                   list(end) + list(current))
    slave.exit_initialization_mode()
    force = np.array(slave.get_real([vr["end_force_x"], vr["end_force_y"], vr["end_force_z"]]))
    ref = cable.CableSolver().solve((0.0, 0.0, 0.0), end, current).end_force
    assert np.linalg.norm(force - ref) <= 0.01 * np.linalg.norm(ref)
    assert slave.do_step(0.0, 0.05)
    assert any(m.msg.startswith("MoorDyn: ") for m in slave.log_queue)    # its console output, logged
    assert not [m for m in slave.log_queue if m.status.value >= 1]      # and no warning, no error


def test_a_current_change_between_steps_is_taken_by_the_next_step(slave):
    """The wrapper passes the current inputs to every core step (no Discard any more): a new current_y
    is accepted and pulls the vehicle end towards east at once; setting it does not change the outputs
    before the step (the lumped cable's outputs change in doStep only)."""
    vr = _vr(slave)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.set_integer([vr["n_segments"]], [5])
    slave.exit_initialization_mode()
    assert slave.do_step(0.0, 0.05)
    before = slave.get_real([vr["end_force_y"]])[0]
    slave.set_real([vr["current_y"]], [0.3])
    assert slave.get_real([vr["end_force_y"]])[0] == before
    assert slave.do_step(0.05, 0.05)
    assert slave.get_real([vr["end_force_y"]])[0] > before + 0.01
    assert not [m for m in slave.log_queue if m.status.value >= 1]


def test_the_lumped_cable_rates_its_tension_as_the_quasi_static_one_does(slave):
    vr = _vr(slave)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.set_real([vr["breaking_load"]], [30.0])            # working load 6 N; 5.3 N at the top at rest
    slave.exit_initialization_mode()
    assert slave.do_step(0.0, 0.05)
    assert not [m for m in slave.log_queue if m.status.value >= 1]
    errors, k = [], 0
    while not errors and k < 200:                            # pull the end away at 1 m/s until it parts
        k += 1
        slave.set_real([vr["end_x"], vr["end_vx"]], [30.0 + 0.05 * k, 1.0])
        assert slave.do_step(0.05 * k, 0.05)                  # True, with the Error logged: fmi2Error via the shim
        errors = [m.msg for m in slave.log_queue if m.status.value == 3]
    # (the working-load Warning, shared with the quasi-static cable in fmuslave, is tested there)
    assert errors and "exceeds its breaking load 30 N" in errors[-1]
    assert "strain" in errors[-1] and k < 200
    assert not slave.do_step(0.05 * (k + 1), 0.05)           # and it refuses to go on


def test_shape_outputs_are_moordyns_nodes_resampled_from_top_to_end(slave):
    """shape_* of the lumped cable: MoorDyn's nodes (equally spaced in unstretched length) resampled at
    SHAPE_POINTS points; the first is the top, the last the vehicle end, and at rest in still water the shape
    and tension are the quasi-static cable's (the catenary) to MoorDyn's discretisation."""
    module = _load()
    n = module.SHAPE_POINTS
    vr = _vr(slave)
    end = (30.0, 0.0, 40.0)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.set_real([vr[k] for k in ("end_x", "end_y", "end_z")], list(end))
    slave.exit_initialization_mode()
    assert slave.do_step(0.0, 0.05)
    points = np.array(slave.get_real([vr[f"shape_{a}_{i}"] for i in range(1, n + 1) for a in "xyz"])).reshape(n, 3)
    tension = np.array(slave.get_real([vr[f"shape_tension_{i}"] for i in range(1, n + 1)]))
    assert np.allclose(points[0], (0.0, 0.0, 0.0), atol=1e-6) and np.allclose(points[-1], end, atol=1e-6)
    ref = cable.CableSolver().solve((0.0, 0.0, 0.0), end)
    assert np.abs(points - ref.shape(n)).max() <= 0.05                      # 5 cm of a 60 m cable
    ref_tension = np.linalg.norm(ref.tension_profile(n), axis=1)
    assert np.abs(tension - ref_tension).max() <= 0.02 * ref_tension.max()
