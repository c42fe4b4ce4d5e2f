"""The autopilot core (tethersim.cores.controller): allocation, saturation, deadband, gains, and the closed loop
with the vehicle core. Expectations come from hand-built geometry, the force balance of the vehicle's own
equations written out here, and limits the thrusters' ratings give, not from the controller's output."""
from __future__ import annotations

import math
import numpy as np
import pytest

from tethersim.cores import controller as C
from tethersim.cores import vehicle as V

C45 = math.sqrt(0.5)


def test_configuration_matrix_is_the_hand_built_one_for_two_thrusters():
    T = C.configuration_matrix(C.DEFAULT_THRUSTERS)
    # thruster 1 at (0.156, 0.111, 0.085) pushing along (c, -c, 0): moment r x e by hand
    r, e = (0.156, 0.111, 0.085), (C45, -C45, 0.0)
    moment = (r[1] * e[2] - r[2] * e[1], r[2] * e[0] - r[0] * e[2], r[0] * e[1] - r[1] * e[0])
    np.testing.assert_allclose(T[:, 0], [*e, *moment], atol=1e-15)
    # thruster 5 at (0.12, 0.218, 0) pushing up: Z = -1, roll moment -0.218, pitch moment +0.12
    np.testing.assert_allclose(T[:, 4], [0, 0, -1, -0.218, 0.12, 0], atol=1e-15)
    assert np.linalg.matrix_rank(T) == 6


def test_allocation_delivers_a_feasible_wrench_exactly_with_the_least_thrust():
    alloc = C.Allocation(C.DEFAULT_THRUSTERS, 50.0, 40.0, 0.0)
    rng = np.random.default_rng(1)
    for _ in range(50):
        tau = rng.normal(size=6) * np.array([10, 10, 10, 1, 1, 1])
        res = alloc.allocate(tau)
        np.testing.assert_allclose(res.wrench, tau, atol=1e-10)
        assert res.demand < 1.0 and res.saturated == 0
        # least squares: any other f with T f = tau differs by a null-space vector, orthogonal to f
        null = np.linalg.svd(alloc.T)[2][6:]
        np.testing.assert_allclose(null @ np.array(res.thrusts), 0.0, atol=1e-10)


def test_saturation_respects_the_asymmetric_limits_and_keeps_attitude_first():
    alloc = C.Allocation(C.DEFAULT_THRUSTERS, 50.0, 40.0, 0.0)
    # a surge demand far beyond what four 45-degree thrusters give, with a roll moment to hold
    tau = np.array([500.0, 0, 0, 3.0, 0, 0])
    res = alloc.allocate(tau)
    assert res.demand > 1.0 and res.saturated >= 2
    assert max(res.thrusts) <= 50.0 + 1e-9 and min(res.thrusts) >= -40.0 - 1e-9
    assert res.wrench[3] == pytest.approx(3.0, abs=1e-9)            # the roll moment is kept
    # the surge the layout can give at most: two thrusters forward, two reversed, at 45 degrees
    assert res.wrench[0] == pytest.approx(2 * C45 * (50.0 + 40.0), rel=1e-9)


def test_deadband_rounds_small_commands_to_nothing():
    alloc = C.Allocation(C.DEFAULT_THRUSTERS, 50.0, 40.0, 0.5)
    res = alloc.allocate(np.array([0.0, 0.0, 1.2, 0.0, 0.0, 0.0]))  # 0.3 N per vertical thruster
    assert all(x == 0.0 for x in res.thrusts) and all(x == 0.0 for x in res.wrench)
    res = alloc.allocate(np.array([0.0, 0.0, 4.0, 0.0, 0.0, 0.0]))  # 1 N each: delivered
    assert res.wrench[2] == pytest.approx(4.0)


def test_default_gains_are_pole_placement_for_the_default_vehicle():
    p = V.VehicleParams()
    masses = [p.mass + p.added_mass_u, p.mass + p.added_mass_v, p.mass + p.added_mass_w,
              p.Ixx + p.added_mass_p, p.Iyy + p.added_mass_q, p.Izz + p.added_mass_r]
    damping = [getattr(p, f"damping_linear_{d}") for d in "uvwpqr"]
    np.testing.assert_allclose(C.DEFAULT_TUNING["masses"], masses, rtol=1e-12)
    np.testing.assert_allclose(C.DEFAULT_TUNING["linear_damping"], damping, rtol=1e-12)
    w, zeta = C.DEFAULT_TUNING["bandwidths"], C.DEFAULT_TUNING["damping_ratio"]
    for i, axis in enumerate(C.GAIN_AXES):
        assert C.DEFAULT_GAINS[f"Kp_{axis}"] == pytest.approx(masses[i] * w[i] ** 2)
        assert C.DEFAULT_GAINS[f"Kd_{axis}"] == pytest.approx(max(2 * zeta * w[i] * masses[i] - damping[i], 0.0))
        assert C.DEFAULT_GAINS[f"Ki_{axis}"] == pytest.approx(w[i] / 10 * masses[i] * w[i] ** 2)


@pytest.mark.parametrize("change,match", [
    (dict(mode=4), "mode = 4"),
    (dict(setpoint_speed=0.0), "setpoint_speed"),
    (dict(thrust_reverse_max=-1.0), "thrust_reverse_max"),
    (dict(thrust_deadband=60.0), "thrust_deadband"),
    (dict(trim=(0, 0, math.nan, 0, 0, 0)), "trim_Z"),
    (dict(thrusters=C.DEFAULT_THRUSTERS[:4] * 2), "rank < 6"),
])
def test_bad_parameters_are_refused_with_their_name(change, match):
    with pytest.raises(C.ControllerParameterError, match=match):
        C.ControllerParams(**change)


def test_bad_gain_is_refused_with_its_name():
    gains = dict(C.DEFAULT_GAINS, Kp_M=-1.0)
    with pytest.raises(C.ControllerParameterError, match="Kp_M = -1.0"):
        C.ControllerParams(gains=gains)


def test_wrap_angle():
    assert C.wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert C.wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert C.wrap_angle(0.1) == 0.1


# ------------------------------------------------------------------------------------------------ closed loop
def fly(seconds, h=0.1, current=(0.3, 0.0, 0.0), setpoint=lambda t: (0.0, 0.0, 30.0, 0.0), params=None,
        eta0=(0, 0, 30, 0, 0, 0), vehicle=None, cable_force=(0.0, 0.0, 0.0)):
    """Fly the vehicle core with the controller core (the sampled loop the FMUs form); rows of
    (t, eta, nu, delivered wrench, demand, saturated, force integral)."""
    veh = V.Vehicle(vehicle or V.VehicleParams(), list(eta0), [0.0] * 6)
    ctl = C.HoverController(params or C.ControllerParams())
    rows = []
    for k in range(round(seconds / h)):
        t = k * h
        x = veh.x
        cur = current(t) if callable(current) else current
        res = ctl.output(x[:6], x[6:], setpoint(t), (0.0,) * 6)
        rows.append((t, *x, *res.wrench, res.demand, res.saturated, *ctl.force_integral))
        ctl.advance(h, x[:6], x[6:], setpoint(t), (0.0,) * 6, scale=res.scale)
        veh.step(t, h, res.wrench, cable_force, cur)
    return np.array(rows)


def held_wrench_at_rest(params: V.VehicleParams, current_ned, psi=0.0):
    """The thrust that holds the vehicle level at rest in a current, from its equations written out:
    tau = D(nu_r) nu_r + C_A(nu_r) nu_r + g(eta) with nu_r = -R^T v_c (no cable)."""
    c, s = math.cos(psi), math.sin(psi)
    u_r = -(c * current_ned[0] + s * current_ned[1])
    v_r = -(-s * current_ned[0] + c * current_ned[1])
    w_r = -current_ned[2]
    dl = [params.damping_linear_u, params.damping_linear_v, params.damping_linear_w]
    dq = [params.damping_quadratic_u, params.damping_quadratic_v, params.damping_quadratic_w]
    nu = [u_r, v_r, w_r]
    damping = [dl[i] * nu[i] + dq[i] * abs(nu[i]) * nu[i] for i in range(3)]
    net = params.buoyancy - params.weight          # g_z = -(W - B): a buoyant vehicle is pushed down
    munk_n = (params.added_mass_v - params.added_mass_u) * u_r * v_r
    # g(eta) level: [0, 0, -(W - B), 0, 0, 0]: the CB above the CG gives no moment when level
    return np.array([damping[0], damping[1], damping[2] + net, 0.0, 0.0, munk_n])


@pytest.mark.parametrize("current", [(0.3, 0.0, 0.0), (0.0, 0.3, 0.0), (0.2, -0.2, 0.0)])
def test_station_keeping_holds_the_force_balance_of_the_vehicle_at_rest(current):
    params = V.VehicleParams()
    rows = fly(240.0, current=current)
    last = rows[rows[:, 0] > 180.0]       # the last minute, after settling
    eta, nu = last[:, 1:7], last[:, 7:13]
    assert np.hypot(eta[:, 0], eta[:, 1]).max() < 0.01 and np.abs(eta[:, 2] - 30.0).max() < 0.01
    assert np.abs(nu[:, :3]).max() < 1e-3 and np.abs(eta[:, 3:5]).max() < 1e-3   # at rest, level
    assert np.abs(nu[:, 3:]).max() < 0.02
    # the deadband leaves a limit cycle where a thruster pair's share is below the smallest thrust (the
    # oblique current): the held thrust is its mean, at the mean heading, a fraction of a degree off
    psi = eta[:, 5].mean()
    assert abs(psi) < math.radians(1.0)
    wrench = last[:, 13:19].mean(axis=0)
    expected = held_wrench_at_rest(params, current, psi=psi)
    np.testing.assert_allclose(wrench[:3], expected[:3], rtol=0.01, atol=0.005)
    assert wrench[5] == pytest.approx(expected[5], rel=0.01, abs=1e-3)


def test_a_2m_setpoint_step_settles_without_saturating():
    rows = fly(80.0, current=(0.3, 0.0, 0.0), setpoint=lambda t: (2.0 if t >= 5.0 else 0.0, 0.0, 30.0, 0.0),
               params=C.ControllerParams(trim=tuple(held_wrench_at_rest(V.VehicleParams(), (0.3, 0, 0)))))
    x = rows[:, 1]
    assert rows[:, 19].max() < 1.0                     # never saturated
    assert x.max() < 2.0 + 0.10                        # overshoot below 10 cm
    assert abs(x[-1] - 2.0) < 0.01
    settled = rows[np.abs(x - 2.0) > 0.05, 0].max()
    assert settled < 40.0


def test_saturation_beyond_the_envelope_is_reported_and_does_not_wind_up():
    """A current the thrusters cannot hold for 60 s, then back to 0.3 m/s: the integrators stay bounded
    by what the thrusters can give and unwind, so the vehicle comes back to its station."""
    strong = 1.5  # m/s: drag 13.7 u + 141 u^2 = 338 N, beyond the 130 N the layout gives in surge
    rows = fly(300.0, current=lambda t: (strong if t < 60.0 else 0.3, 0.0, 0.0))
    demand, force_integral = rows[:, 19], rows[:, 21:24]
    assert demand[(rows[:, 0] > 5) & (rows[:, 0] < 60)].min() > 1.0     # reported
    assert rows[(rows[:, 0] > 5) & (rows[:, 0] < 60), 20].min() >= 1
    capacity = C.Allocation(C.DEFAULT_THRUSTERS, C.T200_FORWARD_MAX, C.T200_REVERSE_MAX, 0.0).axis_capacity
    assert np.abs(force_integral).max() <= capacity[:3].max() + 1e-9
    after = rows[rows[:, 0] > 60.0]
    # it was blown far downstream; it comes back, and the integral force ends at what 0.3 m/s needs
    assert rows[rows[:, 0] <= 60.0, 1].max() > 10.0
    assert np.hypot(after[-1, 1], after[-1, 2]) < 0.05
    held = held_wrench_at_rest(V.VehicleParams(), (0.3, 0.0, 0.0), psi=after[-1, 6])
    assert after[-1, 21] == pytest.approx(held[0], rel=0.02)


def test_stabilise_mode_holds_attitude_against_a_moment_and_passes_the_pilot_through():
    """Mode 1 under a pitching cable pull: the pitch stays near level while surge is the pilot's."""
    params = C.ControllerParams(mode=C.MODES["stabilise"])
    veh = V.Vehicle(V.VehicleParams(), [0, 0, 30, 0, 0, 0], [0.0] * 6)
    ctl = C.HoverController(params)
    h, pitch = 0.1, []
    for k in range(600):
        x = veh.x
        ff = (20.0, 0, 0, 0, 0, 0)
        res = ctl.output(x[:6], x[6:], (0, 0, 0, 0), ff)
        ctl.advance(h, x[:6], x[6:], (0, 0, 0, 0), ff, scale=res.scale)
        assert res.wrench[0] == pytest.approx(20.0, abs=1e-9)
        veh.step(k * h, h, res.wrench, (-5.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # 5 N aft at a point 0.1 m up
        pitch.append(veh.x[4])
    assert max(abs(p) for p in pitch[100:]) < math.radians(1.0)
    # open loop (mode off) the same pull pitches the vehicle far more
    veh = V.Vehicle(V.VehicleParams(), [0, 0, 30, 0, 0, 0], [0.0] * 6)
    for k in range(600):
        veh.step(k * h, h, (20.0, 0, 0, 0, 0, 0), (-5.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert abs(veh.x[4]) > math.radians(5.0)


def test_state_round_trip_reproduces_the_run():
    params = C.ControllerParams()
    a = C.HoverController(params)
    eta, nu = [0.1, 0, 30, 0, 0, 0.05], [0.01] * 6
    a.output(eta, nu, (1, 0, 30, 0), (0,) * 6)
    a.advance(0.1, eta, nu, (1, 0, 30, 0), (0,) * 6)
    state = a.get_state()
    b = C.HoverController(params)
    b.set_state(state)
    for ctl in (a, b):
        ctl.advance(0.1, eta, nu, (1, 0, 30, 0), (0,) * 6)
    np.testing.assert_array_equal(a.output(eta, nu, (1, 0, 30, 0), (0,) * 6).wrench,
                                  b.output(eta, nu, (1, 0, 30, 0), (0,) * 6).wrench)


@pytest.mark.parametrize("deadband", [0.0, C.T200_DEADBAND])
def test_stabilise_holds_the_heading_the_pilot_leaves_and_lets_the_pilot_turn(deadband):
    """ArduSub-like stabilise: a yaw command turns the vehicle (no heading feedback against it); once the
    command is back to 0 the turn is braked and the heading where it stops (|r| < HOLD_RATE) is held.
    Without a deadband to within a degree; with
    the T200's, the four horizontal thrusters, idle in still water, give no yaw moment below 4 x deadband x
    their yaw arm, so the heading wanders within the error that moment needs, e = 4 d a / Kp_N. From 30 s
    a 0.1 N m yaw moment acts (without the hold it would turn the vehicle round)."""
    params = C.ControllerParams(mode=C.MODES["stabilise"], thrust_deadband=deadband)
    veh = V.Vehicle(V.VehicleParams(), [0, 0, 30, 0, 0, 0], [0.0] * 6)
    ctl = C.HoverController(params)
    h, psi, held = 0.1, [], None
    for k in range(900):
        t = k * h
        x = veh.x
        ff = (0, 0, 0, 0, 0, 0.5 if 5.0 <= t < 15.0 else 0.0)
        res = ctl.output(x[:6], x[6:], (0, 0, 0, 0), ff)
        ctl.advance(h, x[:6], x[6:], (0, 0, 0, 0), ff, scale=res.scale)
        if ff[5]:
            assert res.wrench[5] == pytest.approx(0.5, abs=1e-9)     # the pilot's yaw command, unopposed
        elif t > 15.0 and held is None and abs(x[11]) < C.HOLD_RATE:
            held = x[5]                                            # the heading where the turn stopped
        disturbance = np.array([0, 0, 0, 0, 0, 0.1 if t > 30.0 else 0.0])   # a yaw moment, 0.1 N m
        veh.step(t, h, np.array(res.wrench) + disturbance, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        psi.append(veh.x[5])
    psi = np.array(psi)
    assert psi[150] > 1.0                      # the pilot turned it by more than a radian
    arm = abs(C.configuration_matrix(C.DEFAULT_THRUSTERS)[5, 0])   # yaw moment of 1 N on a horizontal thruster
    band = math.radians(1.0) if deadband == 0.0 else 4 * deadband * arm / C.DEFAULT_GAINS["Kp_N"]
    # the disturbance pushes it off by at most what the heading stiffness allows before the integrator
    # takes it over, 0.1 / Kp_N; at the end it is back
    assert np.abs(psi[300:] - held).max() < band + 0.1 / C.DEFAULT_GAINS["Kp_N"] + math.radians(1.0)
    assert np.abs(psi[-100:] - held).max() < band + math.radians(1.0)


def test_the_controller_rotates_as_the_vehicle_does():
    for angles in ((0.1, -0.2, 2.5), (-0.4, 0.3, -1.0)):
        np.testing.assert_allclose(np.array(C.HoverController._rot(*angles)).reshape(3, 3),
                                   V.rotation_matrix(*angles), rtol=0, atol=1e-15)
