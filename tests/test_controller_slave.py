"""The HoverController slave without a built binary (driven through pythonfmu's Python entry points, as
tests/test_fmu_slaves.py does for the other two): interface of design.md section 2, units, dependencies,
status behaviour, state save/restore, and that it computes what its core computes."""
import math

import numpy as np
import pytest
from pythonfmu.enums import Fmi2Status

from tethersim.cores import controller as C
from tethersim.fmus.build import UNIT_DEFINITIONS
from test_fmu_slaves import Driver, _causality

STATE = ["x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"]
INPUTS = STATE + ["x_ref", "y_ref", "z_ref", "psi_ref"] + [f"tau_ff_{a}" for a in "XYZKMN"]
OUTPUTS = [f"tau_{a}" for a in "XYZKMN"] + [f"thrust_{i}" for i in range(1, 9)] + ["thrust_demand",
                                                                                   "saturated_thrusters"]


def test_interface_is_the_design_one_in_order_with_units_and_direct_dependencies():
    d = Driver("HoverController")
    names = [v.name for v in d.slave.vars.values()]
    assert names[:len(INPUTS)] == INPUTS
    for n in INPUTS:
        assert _causality(d.slave, n) == "input"
    outputs = [n for n in names if _causality(d.slave, n) == "output"]
    assert outputs == OUTPUTS
    for var in d.slave.vars.values():
        info = d.slave.fmu_variable_info[var.name]
        assert var.description, var.name
        if type(var).__name__ == "Real":
            assert info["unit"] in UNIT_DEFINITIONS, var.name
    for n in OUTPUTS:   # a sampled controller without delay: every output depends on every input
        assert set(d.slave.fmu_variable_info[n]["depends_on"]) == set(INPUTS)
    assert d.slave.value("mode") == C.MODES["station_keeping"]
    for name, value in C.DEFAULT_GAINS.items():
        assert d.slave.value(name) == value
    assert d.slave.value("thruster_5_axis_z") == -1.0 and d.slave.value("thruster_1_x") == 0.156


def test_outputs_are_the_cores_for_the_same_inputs_and_steps():
    d = Driver("HoverController")
    d.init(z=30.0, z_ref=30.0)
    core = C.HoverController(C.ControllerParams())
    state = {"x": 0.3, "y": -0.1, "z": 30.2, "phi": 0.01, "theta": -0.02, "psi": 0.1, "u": 0.05, "r": 0.01}
    setpoint = (0.0, 0.0, 30.0, 0.0)
    # the core's filter latches where the vehicle is at its first output: the slave's first get is at z = 30
    core.output([0, 0, 30, 0, 0, 0], [0] * 6, setpoint, (0,) * 6)
    assert d.get("tau_X") == [0.0]
    for k in range(5):
        d.set(**state)
        eta = [state.get(n, 0.0) for n in STATE[:6]]
        nu = [state.get(n, 0.0) for n in STATE[6:]]
        res = core.output(eta, nu, setpoint, (0,) * 6)
        np.testing.assert_array_equal(d.get(*OUTPUTS[:6]), np.array(res.wrench))
        np.testing.assert_array_equal(d.get(*OUTPUTS[6:14]), np.array(res.thrusts))
        assert d.slave.do_step(0.1 * k, 0.1)
        core.advance(0.1, eta, nu, setpoint, (0,) * 6)
        state["x"] += 0.01


def test_feed_forward_passes_through_when_off_and_saturation_is_reported():
    d = Driver("HoverController")
    d.init(mode=0, tau_ff_X=30.0, tau_ff_N=1.0)
    x, n = d.get("tau_X", "tau_N")
    assert x == pytest.approx(30.0) and n == pytest.approx(1.0)
    assert d.get("thrust_demand")[0] < 1.0 and d.get("saturated_thrusters") == [0.0]
    d.set(tau_ff_X=400.0)
    assert d.get("thrust_demand")[0] > 1.0 and d.get("saturated_thrusters")[0] >= 1.0
    assert d.get("tau_X")[0] < 400.0
    thrusts = d.get(*OUTPUTS[6:14])
    assert max(thrusts) <= C.T200_FORWARD_MAX + 1e-9 and min(thrusts) >= -C.T200_REVERSE_MAX - 1e-9


@pytest.mark.parametrize("name, value, fragment", [
    ("mode", 7, "mode = 7"),
    ("Kp_X", -1.0, "Kp_X = -1.0"),
    ("thrust_forward_max", 0.0, "thrust_forward_max = 0.0"),
    ("thruster_3_axis_x", 0.2, "thruster_3's axis"),
])
def test_a_bad_parameter_is_an_error_at_initialisation_and_steps_are_refused(name, value, fragment):
    d = Driver("HoverController")
    d.init(**{name: value})
    messages = d.messages()
    assert any(s == Fmi2Status.error and fragment in m for s, _, m in messages), messages
    assert d.slave.do_step(0.0, 0.1) is False
    assert any(s == Fmi2Status.discard and fragment in m for s, _, m in d.messages())


def test_a_non_finite_input_discards_the_step_naming_it():
    d = Driver("HoverController")
    d.init()
    d.messages()
    d.set(theta=math.nan)
    assert d.slave.do_step(0.0, 0.1) is False
    assert any("theta = nan" in m for _, _, m in d.messages())
    d.set(theta=0.0)
    assert d.slave.do_step(0.0, 0.1)


def test_state_round_trip_is_bitwise():
    d = Driver("HoverController")
    d.init(z=30.0, z_ref=30.0, x_ref=2.0)
    assert d.slave.do_step(0.0, 0.1)
    state = d.slave._fmu_state_from_bytes(d.slave._fmu_state_to_bytes(d.slave._get_fmu_state()))

    def run():
        out = []
        for k in range(1, 6):
            d.set(x=0.02 * k, u=0.05)
            assert d.slave.do_step(0.1 * k, 0.1)
            out.append(d.get(*OUTPUTS))
        return out

    first = run()
    d.slave._set_fmu_state(state)
    second = run()
    d.slave._set_fmu_state(state)
    assert first == second == run()
