"""Vehicle core: invariants, analytical solutions, API behaviour.

Reference numbers: the default parameters are von Benzon et al. 2022 Table A1 (see vehicle.PARAMETER_SOURCES);
every expected value below is derived in the test from the parameters by the closed-form expression named beside
it (no golden numbers from a run).
"""

import dataclasses
import json
import math
import pathlib
import pickle

import numpy as np
import pytest

from tethersim.cores import vehicle as V
from tethersim.cores.vehicle import (AttitudeSingularityError, Vehicle, VehicleError, VehicleParameterError,
    VehicleParams)

ZERO3 = (0.0, 0.0, 0.0)
ZERO6 = (0.0,) * 6
REPO = pathlib.Path(__file__).resolve().parents[1]

DEFAULT = VehicleParams()


def neutral(**changes) -> VehicleParams:
    """Default vehicle with its mass trimmed to neutral buoyancy (m = rho V), other fields as given."""
    p = dataclasses.replace(DEFAULT, **changes)
    return dataclasses.replace(p, mass=p.rho_water * p.volume)


def undamped(p: VehicleParams) -> VehicleParams:
    return dataclasses.replace(p, **{f"damping_{k}_{d}": 0.0 for k in ("linear", "quadratic") for d in "uvwpqr"})


OFFSET = dataclasses.replace(DEFAULT, xg=0.01, yg=-0.02, zg=0.03, Ixy=0.01, Ixz=-0.02, Iyz=0.005)


# ------------------------------------------------------------------------------------------------ invariants
@pytest.mark.parametrize("params", [DEFAULT, OFFSET], ids=["default", "cg-offset-products"])
def test_mass_matrix_symmetric_positive_definite(params):
    m = V.mass_matrix(params)
    np.testing.assert_array_equal(m, m.T)
    assert np.linalg.eigvalsh(m).min() > 0.0


def test_added_mass_is_added_not_subtracted():
    # M = M_RB + M_A with M_A = diag(+A): m11 = m + A_u = 13.68 + 6.36 kg (Table A1's 13.5 kg with 0.18 kg
    # of trim ballast), m66 = Izz + A_r.
    m = V.mass_matrix(DEFAULT)
    assert m[0, 0] == pytest.approx(13.68 + 6.36, rel=1e-15)
    assert m[2, 2] == pytest.approx(13.68 + 18.68, rel=1e-15)
    assert m[5, 5] == pytest.approx(0.37 + 0.222, rel=1e-15)


@pytest.mark.parametrize("seed", range(5))
def test_coriolis_does_no_work(seed):
    # nu^T C(nu) nu = 0 for C_RB (linear-velocity-independent form), C_A (skew-symmetric) and their sum.
    rng = np.random.default_rng(seed)
    nu = rng.normal(size=6)
    c_rb = V.coriolis_rigid_body(nu, OFFSET)
    c_a = V.coriolis_added_mass(nu, OFFSET)
    scale = np.abs(c_rb).max() * nu @ nu + np.abs(c_a).max() * nu @ nu
    for c in (c_rb, c_a, c_rb + c_a):
        assert abs(nu @ c @ nu) <= 1e-14 * scale
    np.testing.assert_allclose(c_a, -c_a.T, atol=0.0)


@pytest.mark.parametrize("seed", range(3))
def test_rigid_body_terms_may_be_written_in_relative_velocity(seed):
    # Fossen 2021 ch. 10: with C_RB independent of linear velocity and nu_c = [R^T v_c; 0] (v_c constant in NED),
    # M_RB nu_dot + C_RB(nu) nu = M_RB nu_r_dot + C_RB(nu_r) nu_r, where nu_dot = nu_r_dot - [omega x nu_c1; 0].
    rng = np.random.default_rng(seed)
    eta, nu, v_c, nu_r_dot = rng.normal(size=6), rng.normal(size=6), rng.normal(size=3), rng.normal(size=6)
    nu_c = np.r_[V.rotation_matrix(*eta[3:]).T @ v_c, ZERO3]
    nu_r = nu - nu_c
    nu_dot = nu_r_dot - np.r_[np.cross(nu[3:], nu_c[:3]), ZERO3]
    m_rb = V.rigid_body_mass_matrix(OFFSET)
    lhs = m_rb @ nu_dot + V.coriolis_rigid_body(nu, OFFSET) @ nu
    rhs = m_rb @ nu_r_dot + V.coriolis_rigid_body(nu_r, OFFSET) @ nu_r
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-12 * np.abs(lhs).max())


@pytest.mark.parametrize("seed", range(5))
def test_rotation_matrix_orthonormal(seed):
    angles = np.random.default_rng(seed).uniform(-3.0, 3.0, size=3)
    r = V.rotation_matrix(*angles)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-15)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)


def test_rotation_matrix_convention():
    # zyx, body to NED: yaw +90 deg turns body x to east; pitch +90 deg (nose up) turns body x to up (-z).
    np.testing.assert_allclose(V.rotation_matrix(0, 0, math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(V.rotation_matrix(0, math.pi / 2, 0) @ [1, 0, 0], [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(V.rotation_matrix(math.pi / 2, 0, 0) @ [0, 1, 0], [0, 0, 1], atol=1e-15)


@pytest.mark.parametrize("seed", range(3))
def test_tether_velocity_is_derivative_of_tether_position(seed):
    # J(eta) maps nu to eta_dot: the tether velocity R (nu1 + omega x r_t) must equal the central finite
    # difference of the tether position p + R r_t along eta_dot = J(eta) nu (error O(eps^2) ~ 1e-12).
    rng = np.random.default_rng(seed)
    eta = rng.normal(size=6) * [5, 5, 5, 0.5, 0.5, 2.0]
    nu = rng.normal(size=6)
    eta_dot = V.J(eta) @ nu
    eps = 1e-6
    pos = [Vehicle(DEFAULT, eta + s * eps * eta_dot, nu).tether_position() for s in (1, -1)]
    fd = (pos[0] - pos[1]) / (2 * eps)
    np.testing.assert_allclose(Vehicle(DEFAULT, eta, nu).tether_velocity(), fd, rtol=0, atol=1e-8)


def test_tether_velocity_matches_simulated_motion():
    # Same along a simulated trajectory (all terms active): central difference of tether_position over +-h
    # against tether_velocity at the middle; error O(h^2 |a_dot|) with h = 1e-3 s.
    veh = Vehicle(OFFSET, [1, 2, 10, 0.1, -0.1, 0.4], [0.3, -0.1, 0.05, 0.1, 0.2, -0.3], sub_step=1e-4)
    args = ([5, -3, 2, 0.2, -0.1, 0.3], [-4, 3, 6], [0.2, -0.1, 0.05])
    h = 1e-3
    p0 = veh.tether_position()
    veh.step(0.0, h, *args)
    v_mid = veh.tether_velocity()
    veh.step(h, h, *args)
    np.testing.assert_allclose((veh.tether_position() - p0) / (2 * h), v_mid, rtol=0, atol=1e-6)


def test_fused_derivative_equals_book_form():
    # The integrated right-hand side (fused floats) against the matrices of the book form, composed here.
    rng = np.random.default_rng(7)
    for _ in range(5):
        x = rng.normal(size=12)
        tau, f_n, v_c = rng.normal(size=6) * 5, rng.normal(size=3) * 10, rng.normal(size=3) * 0.3
        eta, nu = x[:6], x[6:]
        nu_c = np.r_[V.rotation_matrix(*eta[3:]).T @ v_c, ZERO3]
        nu_r = nu - nu_c
        rhs = (tau + V.cable_wrench(eta, f_n, OFFSET.r_t) - V.coriolis_rigid_body(nu_r, OFFSET) @ nu_r
               - V.coriolis_added_mass(nu_r, OFFSET) @ nu_r - V.damping_matrix(nu_r, OFFSET) @ nu_r
               - V.restoring_forces(eta, OFFSET))
        nu_dot = np.linalg.solve(V.mass_matrix(OFFSET), rhs) - np.r_[np.cross(nu[3:], nu_c[:3]), ZERO3]
        expected = np.r_[V.J(eta) @ nu, nu_dot]
        got = V.state_derivative(0.0, x, tau, f_n, v_c, OFFSET)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def test_restoring_forces_closed_form():
    # Fossen 2021 ch. 4, component form of g(eta), for an arbitrary attitude and CG/CB.
    p = dataclasses.replace(DEFAULT, xg=0.02, yg=-0.01, zg=0.03, xb=-0.01, yb=0.015, zb=-0.02)
    phi, th = 0.3, -0.2
    w, b = p.weight, p.buoyancy
    s, c = math.sin, math.cos
    expected = [
        (w - b) * s(th),
        -(w - b) * c(th) * s(phi),
        -(w - b) * c(th) * c(phi),
        -(p.yg * w - p.yb * b) * c(th) * c(phi) + (p.zg * w - p.zb * b) * c(th) * s(phi),
        (p.zg * w - p.zb * b) * s(th) + (p.xg * w - p.xb * b) * c(th) * c(phi),
        -(p.xg * w - p.xb * b) * c(th) * s(phi) - (p.yg * w - p.yb * b) * s(th),
    ]
    np.testing.assert_allclose(V.restoring_forces([0, 0, 0, phi, th, 1.1], p), expected, rtol=1e-14, atol=1e-14)


# ------------------------------------------------------------------------------------------------ cable wrench
def test_cable_force_through_origin_gives_no_moment():
    eta = [1.0, 2.0, 3.0, 0.2, -0.3, 1.0]
    f_n = np.array([10.0, -20.0, 30.0])
    w = V.cable_wrench(eta, f_n, ZERO3)
    np.testing.assert_array_equal(w[3:], ZERO3)
    np.testing.assert_allclose(w[:3], V.rotation_matrix(*eta[3:]).T @ f_n, rtol=1e-15)
    # and in the dynamics: with r_t = 0 the angular accelerations equal those without the cable (M diagonal
    # for the default CG at the origin, so no coupling from the force into rotation)
    p = dataclasses.replace(DEFAULT, tether_point_x=0.0, tether_point_y=0.0, tether_point_z=0.0)
    x = np.r_[eta, 0.1, 0.2, -0.1, 0.05, -0.02, 0.1]
    with_cable = V.state_derivative(0, x, ZERO6, f_n, ZERO3, p)
    without = V.state_derivative(0, x, ZERO6, ZERO3, ZERO3, p)
    np.testing.assert_allclose(with_cable[9:], without[9:], rtol=0, atol=1e-15)


def test_cable_force_at_lever_arm_hand_computed():
    r_t = (-0.2, 0.0, -0.1)
    # level vehicle, 100 N pulling down: F^b = (0, 0, 100), r_t x F^b = (0*100 - (-0.1)*0, (-0.1)*0 - (-0.2)*100, 0)
    np.testing.assert_allclose(V.cable_wrench([0, 0, 0, 0, 0, 0.7], [0, 0, 100], r_t)[3:], [0, 20, 0], atol=1e-13)
    # heading east (psi = 90 deg), 10 N pulling north = -y in {b}: F^b = (0, -10, 0),
    # r_t x F^b = (0*0 - (-0.1)(-10), (-0.1)*0 - (-0.2)*0, (-0.2)(-10) - 0*0) = (-1, 0, 2)
    w = V.cable_wrench([0, 0, 0, 0, 0, math.pi / 2], [10, 0, 0], r_t)
    np.testing.assert_allclose(w, [0, -10, 0, -1, 0, 2], atol=1e-14)


def test_cable_wrench_enters_dynamics_like_thrust():
    rng = np.random.default_rng(3)
    x = rng.normal(size=12) * 0.5
    f_n = [30.0, -10.0, 20.0]
    wrench = V.cable_wrench(x[:6], f_n, OFFSET.r_t)
    a = V.state_derivative(0, x, ZERO6, f_n, [0.1, 0.2, 0], OFFSET)
    b = V.state_derivative(0, x, wrench, ZERO3, [0.1, 0.2, 0], OFFSET)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)


# ------------------------------------------------------------------------------------------------ analytical runs
def test_kinetic_energy_conserved_without_damping_and_restoring():
    # No damping, thrust, current or cable; W = B and CG = CB (here off the origin, so M_RB is coupled):
    # g = 0 and nu^T C nu = 0, so T = 1/2 nu^T M nu is constant. Issue 3: relative drift <= 1e-6 over 100 s at
    # the default sub-step.
    cg = dict(xg=0.01, yg=-0.01, zg=0.02, xb=0.01, yb=-0.01, zb=0.02, Ixy=0.005, Ixz=-0.01, Iyz=0.003)
    p = undamped(neutral(**cg))
    m = V.mass_matrix(p)
    nu0 = np.array([0.05, 0.03, 0.01, 0.1, -0.08, 1.5])  # a spin about the major axis: pitch stays < 60 deg
    veh = Vehicle(p, [0, 0, 10, 0.1, 0.05, 0.0], nu0)
    assert veh.sub_step == V.DEFAULT_SUB_STEP
    t0 = 0.5 * nu0 @ m @ nu0
    h = 0.05
    drift, max_pitch = 0.0, 0.0
    for k in range(2000):  # 100 s
        veh.step(k * h, h, ZERO6, ZERO3, ZERO3)
        nu = veh.nu
        drift = max(drift, abs(0.5 * nu @ m @ nu - t0) / t0)
        max_pitch = max(max_pitch, abs(veh.eta[4]))
    assert drift <= 1e-6
    assert max_pitch < math.radians(70)  # the run stays away from the Euler singularity (test precondition)
    assert np.abs(veh.nu[3:5]).max() > 0.01  # and it is a genuinely 3-D tumble, not a planar motion


def _steady(params, tau, t_end=40.0, h=0.05):
    veh = Vehicle(params)
    for k in range(round(t_end / h)):
        veh.step(k * h, h, tau, ZERO3, ZERO3)
    return veh


@pytest.mark.parametrize("dof,tau", [(0, 10.0), (1, 10.0), (2, 10.0), (5, 0.5), (0, -6.0)],
                         ids=["surge", "sway", "heave", "yaw", "surge-astern"])
def test_steady_speed_is_root_of_damping_law(dof, tau):
    # Constant thrust in one DOF of a neutrally buoyant vehicle: steady speed s solves tau = D_l s + D_q |s| s,
    # s = sign(tau) (-D_l + sqrt(D_l^2 + 4 D_q |tau|)) / (2 D_q). Issue 3: relative error <= 1e-6.
    p = neutral()
    name = "uvwpqr"[dof]
    d_l, d_q = getattr(p, "damping_linear_" + name), getattr(p, "damping_quadratic_" + name)
    expected = math.copysign((-d_l + math.sqrt(d_l * d_l + 4 * d_q * abs(tau))) / (2 * d_q), tau)
    forces = [0.0] * 6
    forces[dof] = tau
    nu = _steady(p, forces).nu
    assert nu[dof] == pytest.approx(expected, rel=1e-6)
    others = np.delete(nu, dof)
    np.testing.assert_allclose(others, 0.0, atol=1e-12)


def test_steady_heave_includes_net_buoyancy():
    # Default vehicle (B > W by rho g V - m g): steady heave solves tau_Z + W - B = Z_w w + Z_ww |w| w.
    p = DEFAULT
    net = 10.0 + p.weight - p.buoyancy
    d_l, d_q = p.damping_linear_w, p.damping_quadratic_w
    expected = (-d_l + math.sqrt(d_l * d_l + 4 * d_q * net)) / (2 * d_q)
    assert _steady(p, [0, 0, 10.0, 0, 0, 0]).nu[2] == pytest.approx(expected, rel=1e-6)


def test_vehicle_moving_with_current_feels_no_force():
    # Zero thrust, uniform current, vehicle already moving with the water (nu = [R^T v_c; 0]) at a heading:
    # nu_r = 0, no damping/added-mass force remains, the vehicle keeps drifting at exactly v_c.
    p = neutral()
    v_c = np.array([0.3, -0.2, 0.1])
    eta0 = np.array([1.0, 2.0, 10.0, 0.0, 0.0, 0.7])
    nu0 = np.r_[V.rotation_matrix(*eta0[3:]).T @ v_c, ZERO3]
    np.testing.assert_allclose(V.state_derivative(0, np.r_[eta0, nu0], ZERO6, ZERO3, v_c, p)[6:], 0, atol=1e-15)
    veh = Vehicle(p, eta0, nu0)
    for k in range(400):
        veh.step(k * 0.05, 0.05, ZERO6, ZERO3, v_c)
    np.testing.assert_allclose(veh.eta[:3], eta0[:3] + v_c * 20.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(veh.eta[3:], eta0[3:], atol=1e-14)
    np.testing.assert_allclose(veh.nu, nu0, atol=1e-14)


def test_spinning_vehicle_drifts_straight_with_current():
    # A vehicle spinning at a constant yaw rate r0 (yaw damping off) with nu_r = 0: the current seen in {b}
    # rotates, nu1(t) = R(psi(t))^T v_c with psi = psi0 + r0 t, but the track over ground is the straight line
    # p0 + v_c t. This is exactly the nu_dot = nu_r_dot - omega x nu_c1 term: without it the vehicle would
    # trace a circle.
    p = neutral(damping_linear_r=0.0, damping_quadratic_r=0.0)
    v_c = np.array([0.25, 0.1, 0.0])
    r0, psi0 = 0.4, 0.3
    eta0 = np.array([0.0, 0.0, 5.0, 0.0, 0.0, psi0])
    nu0 = np.r_[V.rotation_matrix(0, 0, psi0).T @ v_c, 0.0, 0.0, r0]
    veh = Vehicle(p, eta0, nu0, sub_step=0.01)
    t_end = 30.0
    for k in range(3000):
        veh.step(k * 0.01, 0.01, ZERO6, ZERO3, v_c)
    psi = psi0 + r0 * t_end
    np.testing.assert_allclose(veh.eta[:3], eta0[:3] + v_c * t_end, rtol=0, atol=1e-9)
    assert veh.eta[5] == pytest.approx(psi, abs=1e-10)  # round-off of 3000 additions at |psi| ~ 12
    np.testing.assert_allclose(veh.nu[:3], V.rotation_matrix(0, 0, psi).T @ v_c, rtol=0, atol=1e-9)


def test_vehicle_at_rest_is_carried_to_current_speed():
    # Vehicle at rest in a current along its own x axis: only the relative surge u_r = u - v_c decays,
    # m11 u_r_dot = -(X_u + X_uu |u_r|) u_r, closed form for s = -u_r > 0 with a = X_u/m11, b = X_uu/m11:
    #   s(t) = a s0 exp(-a t) / (a + b s0 (1 - exp(-a t))),   x(t) = v_c t - ln(1 + b s0 (1 - exp(-a t)) / a) / b
    p = neutral()
    v_c, t_end = 0.3, 20.0
    m11 = p.mass + p.added_mass_u
    a, b = p.damping_linear_u / m11, p.damping_quadratic_u / m11
    e = math.exp(-a * t_end)
    s = a * v_c * e / (a + b * v_c * (1 - e))
    x = v_c * t_end - math.log(1 + b * v_c * (1 - e) / a) / b
    veh = Vehicle(p, sub_step=0.01)
    for k in range(round(t_end / 0.05)):
        veh.step(k * 0.05, 0.05, ZERO6, ZERO3, [v_c, 0, 0])
    assert veh.nu[0] == pytest.approx(v_c - s, rel=1e-8)
    assert veh.eta[0] == pytest.approx(x, rel=1e-8)
    assert v_c - veh.nu[0] < 1e-5  # carried to the current's speed: no relative velocity left


def test_vehicle_at_rest_in_oblique_current_drifts_to_current_velocity():
    # Default (neutral) vehicle at rest at a heading in an oblique current: it is carried along until its
    # velocity over ground is v_c. Sway has quadratic damping only (Y_v = 0, Table A1), so the last relative
    # velocity decays algebraically, |v_r| ~ m22 / (Y_vv t) (solution of m22 v_dot = -Y_vv |v| v); asserted within
    # a factor 2 of that law at t = 100 s and 200 s (the factor covers the yaw the Munk moment adds).
    p = neutral()
    v_c = np.array([0.2, 0.15, 0.05])
    law = (p.mass + p.added_mass_v) / p.damping_quadratic_v
    veh = Vehicle(p, [0.0, 0.0, 10.0, 0.0, 0.0, 0.4])
    errors = {}
    for k in range(4000):
        veh.step(k * 0.05, 0.05, ZERO6, ZERO3, v_c)
        if (k + 1) % 2000 == 0:
            ground_velocity = V.rotation_matrix(*veh.eta[3:]) @ veh.nu[:3]
            errors[(k + 1) * 0.05] = np.abs(ground_velocity - v_c).max()
    for t, err in errors.items():
        assert err <= 2.0 * law / t
    assert errors[200.0] < 0.6 * errors[100.0]  # still shrinking like 1/t


def _period(params, eta0, dof, t_end, h=0.05):
    """Mean period of eta[dof] from its upward zero crossings (linear interpolation)."""
    veh = Vehicle(params, eta0)
    prev, crossings = veh.eta[dof], []
    for k in range(round(t_end / h)):
        veh.step(k * h, h, ZERO6, ZERO3, ZERO3)
        cur = veh.eta[dof]
        if prev < 0.0 <= cur:
            crossings.append(k * h + h * (-prev) / (cur - prev))
        prev = cur
    assert len(crossings) >= 4
    return (crossings[-1] - crossings[0]) / (len(crossings) - 1)


@pytest.mark.parametrize("zg", [0.0, 0.05], ids=["cg-at-origin", "cg-5cm-below-origin"])
@pytest.mark.parametrize("dof", [3, 4], ids=["roll", "pitch"])
def test_small_angle_roll_pitch_period(dof, zg):
    # Neutrally buoyant, undamped, 0.02 rad initial angle. Restoring coefficient (Fossen 2021 ch. 4, linearised
    # g): G = z_g W - z_b B. With the CG off the origin M couples sway-roll (M[1,3] = -m z_g) and surge-pitch
    # (M[0,4] = m z_g); the translation has no restoring force, so eliminating it from the linearised 2x2 system
    # [M_tt M_ta; M_at M_aa] [v_dot; a_ddot] + [0; G a] = 0 gives the effective inertia M_aa - M_at^2 / M_tt and
    #   T = 2 pi sqrt((M_aa - M_at^2 / M_tt) / G).
    # Issue 3 asks for 1 %; asserted here to 0.1 % (amplitude correction ~ a0^2/16 = 3e-5).
    p = undamped(neutral(zg=zg))
    m = V.mass_matrix(p)
    trans = 1 if dof == 3 else 0
    inertia = m[dof, dof] - m[trans, dof] ** 2 / m[trans, trans]
    g_coeff = p.zg * p.weight - p.zb * p.buoyancy
    expected = 2 * math.pi * math.sqrt(inertia / g_coeff)
    eta0 = [0.0] * 6
    eta0[dof] = 0.02
    measured = _period(p, eta0, dof, t_end=6 * expected)
    assert measured == pytest.approx(expected, rel=1e-3)
    if zg:  # the coupling matters at this resolution: the uncoupled period would fail the same check
        uncoupled = 2 * math.pi * math.sqrt(m[dof, dof] / g_coeff)
        assert abs(uncoupled / measured - 1) > 1e-2


# ------------------------------------------------------------------------------------------------ singularity
def test_initial_pitch_beyond_limit_raises():
    with pytest.raises(AttitudeSingularityError, match="theta"):
        Vehicle(DEFAULT, [0, 0, 0, 0, math.radians(89.5), 0])


def test_state_derivative_near_pitch_singularity_raises():
    x = np.zeros(12)
    x[4] = math.radians(90.0)
    with pytest.raises(AttitudeSingularityError, match="PITCH_LIMIT"):
        V.state_derivative(0, x, ZERO6, ZERO3, ZERO3, DEFAULT)
    x[4] = V.PITCH_LIMIT * 0.999  # just inside: finite
    assert np.isfinite(V.state_derivative(0, x, ZERO6, ZERO3, ZERO3, DEFAULT)).all()


def test_step_into_pitch_singularity_raises_and_keeps_state():
    # Pitching up at 1 rad/s from 80 deg with a nose-up moment: a few steps succeed, then the step that would
    # pass PITCH_LIMIT raises the typed error and leaves the state of the last good step.
    veh = Vehicle(DEFAULT, [0, 0, 0, 0, math.radians(80.0), 0], [0, 0, 0, 0, 1.0, 0])
    good_steps, last_good = 0, veh.get_state()
    with pytest.raises(AttitudeSingularityError, match="theta"):
        for k in range(20):
            veh.step(k * 0.05, 0.05, [0, 0, 0, 0, 3.0, 0], ZERO3, ZERO3)
            good_steps, last_good = good_steps + 1, veh.get_state()
    assert good_steps >= 2
    assert veh.get_state() == last_good
    assert abs(veh.eta[4]) <= V.PITCH_LIMIT and np.isfinite(veh.x).all()


# ------------------------------------------------------------------------------------------------ parameters
@pytest.mark.parametrize("field,value,fragment", [
    ("mass", 0.0, "> 0"),
    ("mass", -13.5, "> 0"),
    ("mass", float("nan"), "finite"),
    ("Ixx", 0.0, "> 0"),
    ("rho_water", -1025.0, "> 0"),
    ("gravity", 0.0, "> 0"),
    ("volume", -0.0134, ">= 0"),
    ("added_mass_u", -6.36, "entered positive"),
    ("added_mass_r", -0.1, ">= 0"),
    ("damping_linear_w", -33.0, ">= 0"),
    ("damping_quadratic_p", -1.19, ">= 0"),
    ("xg", float("inf"), "finite"),
    ("tether_point_z", "top", "finite real"),
    ("zb", True, "finite real"),
])
def test_parameter_validation_names_field_value_and_range(field, value, fragment):
    with pytest.raises(VehicleParameterError) as info:
        dataclasses.replace(DEFAULT, **{field: value})
    msg = str(info.value)
    assert field in msg and repr(value) in msg and fragment in msg


def test_inertia_must_be_physical():
    with pytest.raises(VehicleParameterError, match="positive definite"):
        VehicleParams(Ixx=0.1, Iyy=0.1, Izz=0.1, Ixy=0.2)
    with pytest.raises(VehicleParameterError, match="triangle"):
        VehicleParams(Ixx=1.0, Iyy=0.1, Izz=0.1)


def test_parameter_error_is_value_error_and_vehicle_error():
    assert issubclass(VehicleParameterError, ValueError) and issubclass(VehicleParameterError, VehicleError)
    assert issubclass(AttitudeSingularityError, VehicleError)


def test_flat_round_trip_and_names():
    flat = OFFSET.flat()
    assert all(isinstance(v, float) for v in flat.values())
    assert VehicleParams.from_flat(flat) == OFFSET
    expected_names = (["mass", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz", "xg", "yg", "zg", "xb", "yb", "zb",
                       "volume", "rho_water", "gravity"]
                      + [f"added_mass_{d}" for d in "uvwpqr"]
                      + [f"damping_linear_{d}" for d in "uvwpqr"] + [f"damping_quadratic_{d}" for d in "uvwpqr"]
                      + ["tether_point_x", "tether_point_y", "tether_point_z"])
    assert list(flat) == expected_names  # the contract's FMU parameter names, in a stable order
    assert VehicleParams.from_flat({"mass": 14}) == dataclasses.replace(DEFAULT, mass=14.0)
    with pytest.raises(VehicleParameterError, match="unknown vehicle parameter"):
        VehicleParams.from_flat({"mas": 14.0})


def test_file_round_trip(tmp_path):
    path = tmp_path / "p.json"
    OFFSET.to_file(path, comments={"mass": "test"})
    assert VehicleParams.from_file(path) == OFFSET
    assert json.loads(path.read_text())["_sources"] == {"mass": "test"}
    (tmp_path / "bad.json").write_text("[1, 2]")
    with pytest.raises(VehicleParameterError, match="JSON object"):
        VehicleParams.from_file(tmp_path / "bad.json")
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(VehicleParameterError, match="not valid JSON"):
        VehicleParams.from_file(tmp_path / "broken.json")


def test_shipped_parameter_file_is_the_default_with_sources():
    path = REPO / "models" / "parameters" / "bluerov2_heavy.json"
    assert VehicleParams.from_file(path) == VehicleParams()
    data = json.loads(path.read_text())
    assert set(data["_sources"]) == set(VehicleParams().flat())
    assert data["_sources"] == V.PARAMETER_SOURCES


def test_the_default_vehicle_is_trimmed_slightly_buoyant_in_sea_water():
    # B - W with B = rho g V = 1025 * 9.82 * 0.0134 N and W = m g: +0.54 N, about 55 g of reserve
    assert DEFAULT.buoyancy - DEFAULT.weight == pytest.approx(1025 * 9.82 * 0.0134 - 13.68 * 9.82, rel=1e-12)
    assert 0.3 < DEFAULT.buoyancy - DEFAULT.weight < 1.0


def test_every_parameter_has_a_source():
    assert set(V.PARAMETER_SOURCES) == set(DEFAULT.flat())


# ------------------------------------------------------------------------------------------------ API / stepping
def test_state_derivative_is_pure():
    x = np.arange(12, dtype=float) * 0.01
    tau, f_n, v_c = np.ones(6), np.ones(3), np.ones(3) * 0.1
    copies = [a.copy() for a in (x, tau, f_n, v_c)]
    out = V.state_derivative(0.0, x, tau, f_n, v_c, DEFAULT)
    for a, c in zip((x, tau, f_n, v_c), copies):
        np.testing.assert_array_equal(a, c)
    assert out is not x and out.shape == (12,)
    np.testing.assert_array_equal(V.state_derivative(0.0, x, tau, f_n, v_c, DEFAULT), out)


@pytest.mark.parametrize("h,sub,expected", [
    (0.05, 0.01, [0.01] * 5),
    (0.05, 0.02, [0.02, 0.02, 0.01]),
    (0.01, 0.05, [0.01]),
    (0.3, 0.1, [0.1, 0.1, 0.1]),  # 0.3 / 0.1 = 2.9999999999999996: three steps, not four
    (0.05, 0.05, [0.05]),
])
def test_sub_step_sizes(h, sub, expected):
    sizes = V.sub_step_sizes(h, sub)
    assert len(sizes) == len(expected)
    np.testing.assert_allclose(sizes, expected, rtol=1e-12)
    assert sizes[-1] == h - (len(sizes) - 1) * sub  # last one closes the interval, from the integer count


def test_step_is_rk4_with_held_inputs():
    # Vehicle.step over h = 0.05 with sub_step 0.02 equals two 0.02 and one 0.01 classical RK4 steps written
    # out here with the inputs held.
    p, x0 = OFFSET, np.array([1, 2, 3, 0.1, -0.2, 0.3, 0.4, -0.1, 0.2, 0.1, 0.2, -0.3])
    args = ([5, -3, 2, 0.2, -0.1, 0.3], [-4, 3, 6], [0.2, -0.1, 0.05])
    veh = Vehicle(p, x0[:6], x0[6:], sub_step=0.02)
    veh.step(1.0, 0.05, *args)
    x = x0.copy()
    for dt in (0.02, 0.02, 0.01):
        def f(y):
            return V.state_derivative(0.0, y, *args, p)
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(veh.x, x, rtol=1e-14, atol=1e-15)


def test_get_set_state_round_trip_through_pickle():
    args = ([5, -3, 2, 0.2, -0.1, 0.3], [-4, 3, 6], [0.2, -0.1, 0.05])
    a = Vehicle(OFFSET, [0, 0, 5, 0.1, 0, 0], [0.2, 0, 0, 0, 0, 0.1], sub_step=0.025)
    a.step(0.0, 0.05, *args)
    saved = pickle.loads(pickle.dumps(a.get_state()))
    a.step(0.05, 0.05, *args)
    b = Vehicle()
    b.set_state(saved)
    assert b.params == OFFSET and b.sub_step == 0.025
    b.step(0.05, 0.05, *args)
    np.testing.assert_array_equal(a.x, b.x)
    eta = a.eta
    eta[0] = 99.0  # copies: changing them leaves the vehicle alone
    assert a.eta[0] != 99.0


@pytest.mark.parametrize("bad", [
    dict(tau=[0, 0, float("nan"), 0, 0, 0]),
    dict(cable_force_ned=[0, 0]),
    dict(current_ned=[0, float("inf"), 0]),
    dict(h=0.0),
    dict(h=-0.05),
])
def test_bad_step_inputs_raise(bad):
    kwargs = dict(t=0.0, h=0.05, tau=ZERO6, cable_force_ned=ZERO3, current_ned=ZERO3)
    kwargs.update(bad)
    veh = Vehicle()
    with pytest.raises(VehicleParameterError):
        veh.step(**kwargs)
    np.testing.assert_array_equal(veh.x, np.zeros(12))


@pytest.mark.parametrize("kwargs", [dict(sub_step=0.0), dict(sub_step=float("nan")), dict(eta0=[0, 0, 0]),
                                    dict(nu0=[0, 0, 0, 0, 0, float("nan")]), dict(params={"mass": 1.0})])
def test_bad_constructor_arguments_raise(kwargs):
    with pytest.raises(VehicleParameterError):
        Vehicle(**kwargs)


def test_outputs_at_rest():
    # At rest the tether point is p + R r_t and does not move.
    veh = Vehicle(DEFAULT, [1, 2, 3, 0, 0, math.pi / 2])
    np.testing.assert_allclose(veh.tether_position(), [1 + 0.0, 2 - 0.2, 3 - 0.1], atol=1e-15)
    np.testing.assert_array_equal(veh.tether_velocity(), ZERO3)


def test_core_is_self_contained():
    # Contract: the core imports only the standard library, numpy and scipy (the FMU bundles it as one file).
    import ast
    import sys

    tree = ast.parse(pathlib.Path(V.__file__).read_text())
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, "no relative imports"
            roots.add(node.module.split(".")[0])
    assert roots - set(sys.stdlib_module_names) <= {"numpy", "scipy"}


def test_rk4_integrate_time_grid_is_exact():
    # x_dot = t^3 is integrated exactly by RK4 (Simpson's rule is exact for cubics) only if every stage is
    # evaluated at the right time, including the shortened last sub-step: t0 + k sub_step, never accumulated.
    t0, h, sub = 0.3, 0.05, 0.02
    x = V.rk4_integrate(lambda t, x: [t ** 3], t0, [0.0], h, sub)
    assert x[0] == pytest.approx(((t0 + h) ** 4 - t0 ** 4) / 4, rel=1e-13)
    seen = []
    V.rk4_integrate(lambda t, x: seen.append(t) or [0.0], t0, [0.0], h, sub)
    np.testing.assert_allclose(sorted({round(t, 12) for t in seen}), [0.3, 0.31, 0.32, 0.33, 0.34, 0.345, 0.35],
                               rtol=0, atol=1e-15)


def test_outputs_are_the_state_and_the_tether_point_bit_for_bit():
    """Vehicle.outputs() (the FMU's outputs after each step, R computed once) is x, tether_position() and
    tether_velocity() to the bit, at a general attitude and rates after a step."""
    veh = Vehicle(DEFAULT, [1.0, -2.0, 3.0, 0.3, -0.2, 2.5], [0.4, -0.1, 0.2, 0.05, -0.03, 0.1])
    veh.step(0.0, 0.1, [5.0, 2.0, -3.0, 0.1, 0.2, -0.3], [1.0, -2.0, 3.0], [0.2, 0.1, 0.0])
    expected = list(veh.x) + list(veh.tether_position()) + list(veh.tether_velocity())
    assert veh.outputs() == expected
    assert [math.copysign(1.0, v) for v in veh.outputs()] == [math.copysign(1.0, v) for v in expected]
