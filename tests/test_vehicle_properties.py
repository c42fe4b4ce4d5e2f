"""Property-based checks of the vehicle core over random valid parameter sets and states (hypothesis)."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tethersim.cores import vehicle as V
from tethersim.cores.vehicle import VehicleParams

finite = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False)
positive = st.floats(min_value=0.0, max_value=50.0, allow_nan=False)


@st.composite
def params(draw):
    # principal moments satisfying the triangle inequality, small products of inertia, CG/CB within 10 cm
    i1, i2 = draw(st.floats(0.05, 1.0)), draw(st.floats(0.05, 1.0))
    i3 = draw(st.floats(abs(i1 - i2) + 0.01, i1 + i2 - 0.01)) if i1 + i2 - 0.01 > abs(i1 - i2) + 0.01 else i1
    prod = [draw(st.floats(-0.01, 0.01)) * min(i1, i2, i3) for _ in range(3)]
    pos = [draw(st.floats(-0.1, 0.1)) for _ in range(6)]
    added = [draw(positive) for _ in range(6)]
    damp = [draw(positive) for _ in range(12)]
    values = dict(mass=draw(st.floats(1.0, 100.0)), Ixx=i1, Iyy=i2, Izz=i3, Ixy=prod[0], Ixz=prod[1], Iyz=prod[2],
                  xg=pos[0], yg=pos[1], zg=pos[2], xb=pos[3], yb=pos[4], zb=pos[5],
                  volume=draw(st.floats(0.0, 0.1)))
    for d, a in zip("uvwpqr", added):
        values["added_mass_" + d] = a
    for d, a, b in zip("uvwpqr", damp[:6], damp[6:]):
        values["damping_linear_" + d], values["damping_quadratic_" + d] = a, b
    return VehicleParams(**values)


@settings(max_examples=60, deadline=None)
@given(params(), st.lists(finite, min_size=6, max_size=6))
def test_mass_matrix_spd_and_coriolis_work_free(p, nu):
    m = V.mass_matrix(p)
    assert np.allclose(m, m.T, rtol=0, atol=0)
    assert np.linalg.eigvalsh(m).min() > 0
    nu = np.array(nu)
    c = V.coriolis_rigid_body(nu, p) + V.coriolis_added_mass(nu, p)
    assert abs(nu @ c @ nu) <= 1e-12 * (1.0 + np.abs(c).max()) * (1.0 + nu @ nu)


@settings(max_examples=60, deadline=None)
@given(params())
def test_flat_round_trip(p):
    assert VehicleParams.from_flat(p.flat()) == p


@settings(max_examples=40, deadline=None)
@given(params(), st.lists(finite, min_size=12, max_size=12), st.lists(finite, min_size=3, max_size=3))
def test_energy_balance_of_the_right_hand_side(p, x, v_c):
    # Without current, thrust and cable: d/dt (1/2 nu^T M nu) = nu^T M nu_dot = -nu^T D(nu) nu - nu^T g(eta)
    # (the Coriolis terms do no work). Checked on the right-hand side itself.
    x = np.array(x)
    x[4] = max(min(x[4], 1.4), -1.4)
    nu = x[6:]
    xdot = V.state_derivative(0.0, x, np.zeros(6), np.zeros(3), np.zeros(3), p)
    power = nu @ V.mass_matrix(p) @ xdot[6:]
    expected = -nu @ V.damping_matrix(nu, p) @ nu - nu @ V.restoring_forces(x[:6], p)
    scale = 1.0 + abs(expected) + np.abs(V.mass_matrix(p)).max() * np.abs(xdot[6:]).max() * np.abs(nu).max()
    assert math.isclose(power, expected, rel_tol=0, abs_tol=1e-11 * scale)
