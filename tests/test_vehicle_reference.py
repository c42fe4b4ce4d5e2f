"""Vehicle core against scipy's solve_ivp (DOP853, tight tolerances) and the RK4 convergence order.

The reference is an independent integrator of the same right-hand side (state_derivative); the book-form
right-hand side is checked against the fused one in test_vehicle.py. No numbers here come from a previous run:
the expected error is what RK4 itself predicts from step halving (Richardson: e(h) ~ (x_h - x_h/2) 16/15).
"""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tethersim.cores import vehicle as V
from tethersim.cores.vehicle import Vehicle, VehicleParams

# A manoeuvre with every term active: thrust in all six DOF, a cable force at the aft-top tether point, an
# oblique current, net buoyancy (default B > W), CG off the origin below the CB and a product of inertia (coupled M),
# added mass and both damping laws.
PARAMS = dataclasses.replace(VehicleParams(), xg=0.005, yg=-0.003, zg=0.02, Ixz=-0.01)
ETA0 = np.array([0.0, 0.0, 20.0, 0.05, -0.05, 0.3])
NU0 = np.array([0.2, 0.05, -0.05, 0.02, 0.03, 0.1])
TAU = np.array([15.0, -6.0, 8.0, 0.3, -0.4, 0.6])
F_N = np.array([-8.0, 4.0, 5.0])
V_C = np.array([0.25, -0.15, 0.05])
H_COMM = 0.1  # communication interval of the runs below [s]

# Same manoeuvre, but the quadratic damping replaced by linear damping. |nu_r| nu_r has a discontinuous second
# derivative at nu_r = 0, and the angular rates of the default vehicle cross zero ~40 times in these runs, each
# crossing costing RK4 an O(h^3) local error; the clean 4th-order check therefore uses the smooth variant.
SMOOTH = dataclasses.replace(
    PARAMS, **{f"damping_quadratic_{d}": 0.0 for d in "uvwpqr"},
    damping_linear_u=20.0, damping_linear_v=25.0, damping_linear_w=40.0,
    damping_linear_p=0.3, damping_linear_q=0.8, damping_linear_r=0.4)


def _reference(params, t_end):
    sol = solve_ivp(lambda t, x: V.state_derivative(t, x, TAU, F_N, V_C, params), (0.0, t_end),
                    np.r_[ETA0, NU0], method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    return sol.y[:, -1]


def _rk4(params, t_end, sub_step):
    veh = Vehicle(params, ETA0, NU0, sub_step=sub_step)
    for k in range(round(t_end / H_COMM)):
        veh.step(k * H_COMM, H_COMM, TAU, F_N, V_C)
    return veh.x


def test_rk4_converges_with_fourth_order():
    # Error ratio on halving the step: 2^4 = 16 for a 4th-order method; asserted in [15, 17]. The reference's
    # own error (DOP853 at rtol 1e-12, ~1e-11 here) is < 1 % of the smallest RK4 error compared.
    t_end = 20.0
    ref = _reference(SMOOTH, t_end)
    steps = (0.1, 0.05, 0.025, 0.0125)
    runs = [_rk4(SMOOTH, t_end, h) for h in steps]
    errors = [np.abs(x - ref).max() for x in runs]
    ratios = [errors[i] / errors[i + 1] for i in range(len(errors) - 1)]
    assert all(15.0 <= r <= 17.0 for r in ratios), ratios
    for i in range(len(runs) - 1):  # the error RK4 predicts from step halving is the error it makes (5 %)
        predicted = np.abs(runs[i] - runs[i + 1]).max() * 16.0 / 15.0
        assert errors[i] == pytest.approx(predicted, rel=0.05)


@pytest.mark.parametrize("sub_step", [V.DEFAULT_SUB_STEP, V.DEFAULT_SUB_STEP / 2])
def test_rk4_matches_dop853_on_full_manoeuvre(sub_step):
    # All terms active including quadratic damping, 60 s. The RK4 error is what step halving predicts:
    # within a factor 2 of (x_h - x_h/2) 16/15 (the factor covers the order dropping from 4 towards 3 at the
    # |nu_r| nu_r kinks), and small in absolute terms (position <= 1e-5 m, the README's accuracy statement).
    t_end = 60.0
    ref = _reference(PARAMS, t_end)
    x_h = _rk4(PARAMS, t_end, sub_step)
    x_h2 = _rk4(PARAMS, t_end, sub_step / 2)
    error = np.abs(x_h - ref).max()
    predicted = np.abs(x_h - x_h2).max() * 16.0 / 15.0
    assert 0.5 * predicted <= error <= 2.0 * predicted
    assert np.abs(x_h[:3] - ref[:3]).max() <= 1e-5
    # the manoeuvre really goes somewhere: tens of metres, a turn, tilts
    assert np.linalg.norm(ref[:3] - ETA0[:3]) > 10.0 and abs(ref[5] - ETA0[5]) > 0.1


@pytest.mark.slow
def test_rk4_long_run_with_fine_step_matches_dop853():
    # 300 s at a 0.01 s sub-step: position within 1e-6 m of DOP853.
    t_end = 300.0
    ref = _reference(PARAMS, t_end)
    x = _rk4(PARAMS, t_end, 0.01)
    assert np.abs(x[:3] - ref[:3]).max() <= 1e-6
