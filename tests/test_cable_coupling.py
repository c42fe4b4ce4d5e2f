"""The cable's derivatives for stiffness-aware coupling, and the vehicle's use of them.

The damping C = d(end force)/d(end velocity) is checked against differences of whole solves (each
solve converged to round-off, so the difference quotient is the derivative of the solver's answer,
not of its internals); both matrices for independence of the warm-start history; the vehicle's
linearised force against the wrench of the force it should apply.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from cable_domain import solved_force_derivatives
from tethersim.cores import cable, vehicle

TOP, CURRENT = (0.0, 0.0, 0.0), (0.3, 0.0, 0.0)
CASES = [((30.0, 0.0, 30.0), (0.3, 0.0, 0.0)), ((20.0, 5.0, 40.0), (0.5, -0.2, 0.1)), ((45.0, 0.0, 37.0), (0.3, 0.0, -0.3))]


def solve(end, end_velocity, relative_drag=1):
    # a sinking 0.10 N/m tether: the finite-difference reference at 1e-5 m/s needs a discrete map smooth to
    # 1e-10, which the default buoyant tether's is not (its forces scatter by up to 8e-8 relative between
    # nearby inputs: tests/test_cable.py, warm start)
    params = cable.CableParams(relative_drag=relative_drag, wet_weight=0.10)
    return cable.CableSolver(params).solve(TOP, end, CURRENT, 60.0, end_velocity=end_velocity)


@pytest.mark.parametrize("end, v", CASES)
def test_damping_is_the_derivative_of_the_solved_force_in_the_end_velocity(end, v):
    sol = solve(end, v)
    delta = 1e-5
    fd = np.empty((3, 3))
    for j in range(3):
        dv = np.zeros(3)
        dv[j] = delta
        fd[:, j] = (solve(end, np.add(v, dv)).end_force - solve(end, np.subtract(v, dv)).end_force) / (2 * delta)
    scale = np.abs(fd).max()
    assert scale > 0.1                      # the drag of the moving end does matter (N s/m)
    np.testing.assert_allclose(sol.damping, fd, atol=1e-4 * scale)


#: Configurations (cable, end [m], current [m/s], end velocity [m/s]; relative drag) of the domain benchmark's
#: regimes where the stiffness and damping from central differences of the shooting map were 0.6-4.3 % off
#: the differences of whole solves (the discrete map's step rule has kinks there, which a central difference
#: straddles); the forward sensitivities are within 1.8e-7 of them.
KINKED = [
    (cable.CableParams(relative_drag=1), (0.3302649772287334, -16.090820214936294, 25.54632336401296),
     (0.13946546368383367, 0.08508921584207357, -0.0036948431389542133),
     (0.1302128203916384, -0.10792666788078722, 0.11616938945522393)),
    (cable.CableParams(length=145.82484959822466, wet_weight=0.1, relative_drag=1),
     (4.712073505121611, 19.021228507747395, 16.617922751975385),
     (-0.36682566536723465, -0.8056266820889515, -0.04104781512486473),
     (-0.005406157783515553, 0.10479733112291306, 0.2645170502473441)),
    (cable.CableParams(length=90.73791238179936, wet_weight=0.1, relative_drag=1),
     (-11.491822951580815, 11.686203861232526, -0.2350668295042943),
     (-0.18736484630470848, 0.18958527101214237, -0.001934501558723264),
     (-0.28496456524930297, -0.1660778854719708, 0.07792072208140982)),
]


@pytest.mark.parametrize("params, end, current, v", KINKED)
def test_stiffness_and_damping_are_the_derivatives_of_the_solved_force_where_the_map_has_kinks(params, end, current,
                                                                                                 v):
    solver = cable.CableSolver(params)
    solver.solve(TOP, end, current, None, end_velocity=v)
    moved = tuple(np.add(end, 0.01))
    sol = solver.solve(TOP, moved, current, None, end_velocity=v)
    assert sol.method == "shooting"
    K, C = solved_force_derivatives(params, moved, current, v, start=end)   # each warm from a cold solve at end
    np.testing.assert_allclose(sol.stiffness, K, atol=1e-5 * np.abs(K).max())
    np.testing.assert_allclose(sol.damping, C, atol=1e-5 * np.abs(C).max())


@pytest.mark.parametrize("relative_drag", [0, 1])
@pytest.mark.parametrize("case", [0, 2])
def test_stiffness_and_damping_do_not_depend_on_the_warm_start_history(relative_drag, case):
    # Two masters solve the same inputs after other histories; the forces agree to round-off (6e-14),
    # and so must the derivatives they apply within a step. Measured: at most 2.7e-9 of the largest
    # entry (STIFFNESS_FD_RELATIVE_STEP 1e-6; at the Newton Jacobian's 1e-7 it was 3.5e-9 where now
    # 1.3e-10). Within one orientation: a history ending in the other one integrates another discrete
    # map (forces 1e-6 apart, see cable.py).
    end, v = np.array(CASES[case][0]), CASES[case][1]
    first = cable.CableSolver(cable.CableParams(relative_drag=relative_drag))
    cold = first.solve(TOP, end, CURRENT, 60.0, end_velocity=v)
    solver = cable.CableSolver(cable.CableParams(relative_drag=relative_drag))
    for moved in (end + (0.05, 0.0, 0.02), end - (0.03, 0.01, 0.0)):
        solver.solve(TOP, moved, CURRENT, 60.0, end_velocity=v)
    warm = solver.solve(TOP, end, CURRENT, 60.0, end_velocity=v)
    assert warm.iterations < cold.iterations      # really another path to the same answer
    assert first._warm["flip"] == solver._warm["flip"]
    assert np.abs(cold.end_force - warm.end_force).max() < 1e-12
    for a, b in ((cold.stiffness, warm.stiffness), (cold.damping, warm.damping)):
        scale = max(np.abs(a).max(), 1e-300)
        assert np.abs(a - b).max() <= 1e-8 * scale


def test_without_relative_drag_the_damping_is_zero_and_the_velocities_change_nothing():
    sol = solve(*CASES[0], relative_drag=0)
    assert not sol.damping.any()
    np.testing.assert_array_equal(sol.end_force, solve(CASES[0][0], (0.0, 0.0, 0.0), relative_drag=0).end_force)


def test_the_vehicle_applies_the_linearised_force_at_each_stage_tether_point():
    params = vehicle.VehicleParams()
    x = np.array([1.0, 2.0, 30.0, 0.1, -0.2, 0.3, 0.4, 0.1, -0.1, 0.05, 0.02, -0.03])
    R = vehicle.rotation_matrix(*x[3:6])
    p_t = x[0:3] + R @ params.r_t
    omega = x[9:12]
    v_t = R @ (x[6:9] + np.cross(omega, params.r_t))
    rng = np.random.default_rng(7)
    K, C = rng.normal(size=(3, 3)) * 50.0, rng.normal(size=(3, 3)) * 5.0
    p_ref, v_ref = p_t - (0.1, -0.05, 0.2), v_t - (0.02, 0.01, -0.03)
    F0 = np.array([1.0, -0.5, 2.0])
    lin = vehicle.CableLinearisation(K.ravel(), C.ravel(), p_ref, v_ref)
    expected_force = F0 + K @ (p_t - p_ref) + C @ (v_t - v_ref)
    tau, current = np.zeros(6), np.array(CURRENT)
    with_lin = vehicle.state_derivative(0.0, x, tau, F0, current, params, lin)
    held = vehicle.state_derivative(0.0, x, tau, expected_force, current, params)
    np.testing.assert_allclose(with_lin, held, rtol=1e-12, atol=1e-12)
    # and with zero matrices the force is held exactly
    zero = vehicle.CableLinearisation((0.0,) * 9, (0.0,) * 9, p_ref, v_ref)
    assert zero.is_zero


def test_a_stiff_linearisation_shortens_the_sub_step():
    v = vehicle.Vehicle(vehicle.VehicleParams(), (0, 0, 30, 0, 0, 0))
    md = v._model
    soft = vehicle.CableLinearisation((1.0,) * 9, (0.0,) * 9, (0, 0, 30), (0, 0, 0))
    taut = vehicle.CableLinearisation(np.diag([1.7e3, 1.0, 1.0]).ravel(), (0.0,) * 9, (0, 0, 30), (0, 0, 0))
    assert soft.sub_step(md) > vehicle.DEFAULT_SUB_STEP          # no change for a slack cable
    assert 0.02 < taut.sub_step(md) < vehicle.DEFAULT_SUB_STEP    # about 0.028 s on a taut 60 m cable
    assert taut.sub_step(md) == pytest.approx(vehicle.COUPLING_RATE_DT / np.sqrt(md.mobility * 1.7e3), rel=1e-3)


def test_the_secant_of_two_linearisations_gives_a_quadratic_force_field_exactly():
    # F(p) = F0 + K0 d + 1/2 a d_x^2 e_x (d = p - p0): K(p) = K0 + a d_x e_x e_x^T, so the secant of K between
    # two references along x is exact, and so is the model force anywhere on that line.
    params = vehicle.VehicleParams()
    a, F0 = 300.0, np.array([0.5, 0.0, 1.0])
    K0 = np.array([[-40.0, 0.0, 5.0], [0.0, -10.0, 0.0], [2.0, 0.0, -30.0]])
    p0 = np.array([10.0, 0.0, 30.0])

    def force(p):
        d = p - p0
        return F0 + K0 @ d + 0.5 * a * d[0] ** 2 * np.array([1.0, 0.0, 0.0])

    def stiffness(p):
        return K0 + a * (p - p0)[0] * np.outer([1.0, 0.0, 0.0], [1.0, 0.0, 0.0])

    previous_ref, ref = p0 + (0.02, 0.0, 0.0), p0 + (0.05, 0.0, 0.0)
    n = np.linalg.norm(ref - previous_ref)
    secant = (tuple(((stiffness(ref) - stiffness(previous_ref)) / n).ravel()), tuple((ref - previous_ref) / n))
    lin = vehicle.CableLinearisation(stiffness(ref).ravel(), (0.0,) * 9, ref, (0.0, 0.0, 0.0), secant)
    x = np.zeros(12)
    x[0:3] = p0 + (0.11, 0.0, 0.0) - params.r_t          # level attitude: tether point p0 + 0.11 e_x, at rest
    with_model = vehicle.state_derivative(0.0, x, np.zeros(6), force(ref), np.zeros(3), params, lin)
    exact = vehicle.state_derivative(0.0, x, np.zeros(6), force(x[0:3] + params.r_t), np.zeros(3), params)
    np.testing.assert_allclose(with_model, exact, rtol=1e-12, atol=1e-12)


def test_the_parabola_of_three_linearisations_gives_a_cubic_force_field_exactly():
    # F(p) = F0 + K0 d + (1/2 a d_x^2 + 1/6 b d_x^3) e_x: K(p) = K0 + (a d_x + 1/2 b d_x^2) e_x e_x^T is a
    # parabola along x, so the slope and curvature of the parabola through three references are exact, and
    # so is the model force F + K dp + 1/2 (u . dp) K' dp + 1/6 (u . dp)^2 K'' dp anywhere on that line.
    params = vehicle.VehicleParams()
    a, b, F0 = 300.0, 4000.0, np.array([0.5, 0.0, 1.0])
    K0 = np.array([[-40.0, 0.0, 5.0], [0.0, -10.0, 0.0], [2.0, 0.0, -30.0]])
    p0 = np.array([10.0, 0.0, 30.0])
    ex = np.array([1.0, 0.0, 0.0])

    def force(p):
        dx = (p - p0)[0]
        return F0 + K0 @ (p - p0) + (0.5 * a * dx ** 2 + b * dx ** 3 / 6.0) * ex

    def lin(p):
        dx = (p - p0)[0]
        K = K0 + (a * dx + 0.5 * b * dx ** 2) * np.outer(ex, ex)
        return vehicle.CableLinearisation(K.ravel(), (0.0,) * 9, p, (0.0, 0.0, 0.0))

    before, previous, ref = p0 + (0.01, 0.0, 0.0), p0 + (0.03, 0.0, 0.0), p0 + (0.07, 0.0, 0.0)
    model = vehicle._with_secant(lin(ref), lin(previous), lin(before))
    assert model.secant is not None and len(model.secant) == 3          # the curvature was taken
    x = np.zeros(12)
    x[0:3] = p0 + (0.16, 0.0, 0.0) - params.r_t          # level attitude: tether point p0 + 0.16 e_x, at rest
    with_model = vehicle.state_derivative(0.0, x, np.zeros(6), force(ref), np.zeros(3), params, model)
    exact = vehicle.state_derivative(0.0, x, np.zeros(6), force(x[0:3] + params.r_t), np.zeros(3), params)
    np.testing.assert_allclose(with_model, exact, rtol=1e-10, atol=1e-10)
    # the secant alone (no curvature) misses the cubic part: the check above can fail
    secant_only = vehicle._with_secant(lin(ref), lin(previous), None)
    assert len(secant_only.secant) == 2
    off = vehicle.state_derivative(0.0, x, np.zeros(6), force(ref), np.zeros(3), params, secant_only)
    assert np.abs(off - exact).max() > 1e-6


def test_through_a_turn_the_secant_takes_no_curvature():
    # a tether point going back and forth (hovering): the three references are not on one line of the path
    K = [np.diag([-100.0 - 50.0 * k, -1.0, -20.0]).ravel() for k in range(3)]
    refs = [(10.0, 0.0, 30.0), (10.02, 0.0, 30.0), (10.0, 0.0, 30.0)]   # out and back
    lins = [vehicle.CableLinearisation(K[k], (0.0,) * 9, refs[k], (0.0, 0.0, 0.0)) for k in range(3)]
    model = vehicle._with_secant(lins[2], lins[1], lins[0])
    assert model.secant is not None and len(model.secant) == 2


def test_the_vehicle_takes_the_secant_from_its_last_step_and_keeps_it_in_its_state():
    def lin(k):
        K = np.diag([-100.0 - 50.0 * k, -1.0, -20.0]).ravel()
        return vehicle.CableLinearisation(K, (0.0,) * 9, (0.01 * k, 0.0, 30.0), (0.0, 0.0, 0.0))

    v = vehicle.Vehicle(vehicle.VehicleParams(), (0.0, 0.0, 30.0, 0.0, 0.0, 0.0))
    v.step(0.0, 0.1, (10, 0, 0, 0, 0, 0), (1.0, 0.0, 0.5), (0.3, 0.0, 0.0), lin(0))
    saved = v.get_state()
    v.step(0.1, 0.1, (10, 0, 0, 0, 0, 0), (1.0, 0.0, 0.5), (0.3, 0.0, 0.0), lin(1))
    after_secant = v.x
    restored = vehicle.Vehicle()
    restored.set_state(saved)
    restored.step(0.1, 0.1, (10, 0, 0, 0, 0, 0), (1.0, 0.0, 0.5), (0.3, 0.0, 0.0), lin(1))
    np.testing.assert_array_equal(restored.x, after_secant)     # the secant came back with the state
    fresh = vehicle.Vehicle()
    fresh.set_state({**saved, "previous_linearisation": None})
    fresh.step(0.1, 0.1, (10, 0, 0, 0, 0, 0), (1.0, 0.0, 0.5), (0.3, 0.0, 0.0), lin(1))
    assert np.abs(fresh.x - after_secant).max() > 0.0             # and it made a difference


def test_reading_the_stiffness_gives_the_next_warm_solve_the_exact_jacobian(monkeypatch):
    # Two solvers follow the same path; the host of the first reads the stiffness after every solve. Its
    # warm start then holds the exact inverse Jacobian at the last solution instead of the Broyden estimate:
    # fewer iterations (measured: 2 instead of 3 for 286 of 300 1-cm moves), the same answer to round-off.
    # (The prediction to first order: on this straight path the extrapolation of the last three solves gives the
    # plain solver the same 2 iterations, test_the_extrapolated_warm_start_...)
    monkeypatch.setattr(cable, "WARM_HISTORY", 1)
    params = cable.CableParams()
    reading, plain = cable.CableSolver(params), cable.CableSolver(params)
    move = np.array((0.01, 0.002, -0.005))
    iterations = {"reading": [], "plain": []}
    for k in range(20):
        end = np.array((20.0, 0.0, 30.0)) + k * move
        a = reading.solve(TOP, end, CURRENT, 60.0)
        b = plain.solve(TOP, end, CURRENT, 60.0)
        assert a.method == b.method == "shooting"
        assert np.abs(a.end_force - b.end_force).max() <= 1e-12 * b.end_tension
        a.stiffness
        if k:
            iterations["reading"].append(a.iterations)
            iterations["plain"].append(b.iterations)
    # T(0) differs in its last bits between the two histories; the exact derivatives there by round-off (measured:
    # 5.8e-15 of the largest entry)
    assert np.abs(a.stiffness - b.stiffness).max() <= 1e-12 * np.abs(b.stiffness).max()
    assert sum(iterations["reading"]) <= sum(iterations["plain"]) - 10, iterations


@pytest.mark.parametrize("curved", [False, True])
def test_the_extrapolated_warm_start_needs_fewer_iterations_for_the_same_answer(monkeypatch, curved):
    """Along a smooth path the warm start extrapolates the last four solves cubically (cable.WARM_HISTORY): fewer Newton
    iterations than the quadratic extrapolation of three (cable.WARM_HISTORY = 3) and than the first-order prediction
    (cable.WARM_HISTORY = 1) on the same path, the same forces to round-off. Measured on 19 moves of 1.1 cm: straight
    23 / 39 / 56, on a circle of 0.5 m radius 41 / 49 / 57."""
    params = cable.CableParams()
    path = [np.array((20.0, 0.0, 30.0)) + (0.5 * np.array((math.cos(0.022 * k) - 1.0, math.sin(0.022 * k), 0.0))
                                             if curved else k * np.array((0.01, 0.002, -0.005))) for k in range(20)]

    def run():
        solver = cable.CableSolver(params)
        solved = [solver.solve(TOP, end, CURRENT, 60.0) for end in path]
        assert all(s.method == "shooting" for s in solved)
        return [s.end_force for s in solved], sum(s.iterations for s in solved[1:])

    forces, iterations = run()
    monkeypatch.setattr(cable, "WARM_HISTORY", 3)
    forces_quadratic, iterations_quadratic = run()
    monkeypatch.setattr(cable, "WARM_HISTORY", 1)
    forces_first_order, iterations_first_order = run()
    for a, b, c in zip(forces, forces_quadratic, forces_first_order):
        assert np.abs(a - c).max() <= 1e-12 * np.linalg.norm(c)
        assert np.abs(b - c).max() <= 1e-12 * np.linalg.norm(c)
    assert iterations <= iterations_quadratic - 5, (iterations, iterations_quadratic)
    assert iterations_quadratic <= iterations_first_order - 5, (iterations_quadratic, iterations_first_order)


@pytest.mark.parametrize("end0, current", [((30.0, 0.0, 30.0), (0.3, 0.0, 0.0)),    # solved from the vehicle end
                                           ((20.0, 0.0, 40.0), (0.3, 0.0, 0.0))])   # solved from the top
def test_reading_the_damping_lets_the_next_warm_solve_predict_a_change_of_the_end_velocity(end0, current,
                                                                                           monkeypatch):
    # With relative drag the end force depends on the end velocity (the damping, 14 N s/m here), so an
    # accelerating vehicle changes the solve at every step even where it hardly moves. Once the damping has
    # been read, the warm start predicts T(0) from dT(0)/dv too; measured: 195 instead of 259 and 236 instead
    # of 292 iterations over 39 steps of 0.05 s at 0.1 m/s^2, the answers the same to round-off (4e-15, 1.3e-13).
    # The other solver reads the damping as well, but its warm start is stripped of that derivative. Both predict to
    # first order (cable.WARM_HISTORY = 1): the extrapolation of the last three solves follows this smooth
    # acceleration too, and with it both take 182 - 202 iterations, the derivative then saving 1 %.
    monkeypatch.setattr(cable, "WARM_HISTORY", 1)
    params = cable.CableParams(relative_drag=1)
    predicting, plain = cable.CableSolver(params), cable.CableSolver(params)
    acceleration = np.array((0.1, 0.05, -0.05))
    iterations = {"predicting": 0, "plain": 0}
    flipped = set()
    for k in range(40):
        t = 0.05 * k
        end, velocity = np.add(end0, 0.5 * acceleration * t * t), acceleration * t
        a = predicting.solve(TOP, end, current, 60.0, end_velocity=velocity)
        b = plain.solve(TOP, end, current, 60.0, end_velocity=velocity)
        assert a.method == b.method == "shooting"
        assert np.abs(a.end_force - b.end_force).max() <= 1e-12 * b.end_tension
        a.damping
        b.damping
        plain._warm.pop("dT0_dv")
        flipped.add(a._flipped)
        if k:
            iterations["predicting"] += a.iterations
            iterations["plain"] += b.iterations
    assert flipped == {end0[2] == 30.0}   # the orientation the case is there for
    assert iterations["predicting"] <= 0.9 * iterations["plain"], iterations


def _exact_inverse(M):
    """The inverse of the 3x3 matrix M (floats taken as exact rationals) by the adjugate in rational
    arithmetic, rounded once to floats: the reference for cable._inverse3."""
    from fractions import Fraction

    F = [[Fraction(x) for x in row] for row in M]
    adj = [[F[(j + 1) % 3][(i + 1) % 3] * F[(j + 2) % 3][(i + 2) % 3]
            - F[(j + 1) % 3][(i + 2) % 3] * F[(j + 2) % 3][(i + 1) % 3] for j in range(3)] for i in range(3)]
    det = sum(F[0][j] * adj[j][0] for j in range(3))
    return np.array([[float(adj[i][j] / det) for j in range(3)] for i in range(3)])


def test_the_3x3_inverse_is_within_its_condition_of_the_exact_inverse():
    """_inverse3 (the shooting Jacobians' inverse: warm starts, stiffness, damping) against the exact rational
    inverse, on matrices of condition 1e5 - 1e10 and norms 1e-6 - 1e6 (the shooting Jacobians near a fold
    reach 1e7): the relative error is within cond(M) eps, as for LAPACK's; a row swap is needed for a zero
    leading entry, and a singular matrix has none."""
    rng = np.random.default_rng(7)
    eps = np.finfo(float).eps
    for _ in range(200):
        U, _r = np.linalg.qr(rng.normal(size=(3, 3)))
        V, _r = np.linalg.qr(rng.normal(size=(3, 3)))
        sv = np.array([1.0, 10.0 ** rng.uniform(-5, 0), 10.0 ** rng.uniform(-10, -5)]) * 10.0 ** rng.uniform(-6, 6)
        M = (U @ np.diag(sv) @ V.T).tolist()
        exact = _exact_inverse(M)
        error = np.linalg.norm(np.array(cable._inverse3(M)) - exact) / np.linalg.norm(exact)
        assert error <= np.linalg.cond(np.array(M)) * eps
    swapped = ((0.0, 2.0, 0.0), (4.0, 0.0, 0.0), (0.0, 0.0, 0.5))
    assert cable._inverse3(swapped) == ((0.0, 0.25, 0.0), (0.5, 0.0, 0.0), (0.0, 0.0, 2.0))
    assert cable._inverse3(((1.0, 2.0, 3.0), (2.0, 4.0, 6.0), (0.0, 0.0, 1.0))) is None


@pytest.mark.parametrize("flip", [False, True])
def test_the_central_difference_linearisation_is_the_tangents_fallback_in_the_same_form(flip):
    """_central_linearisation (where the map has no derivative: a tension through exactly zero) gives the four
    3x3 blocks in the form of _linearisation (row tuples: the inverse, the products and the warm start take
    either), and where the map is smooth the same matrices within the differences' truncation, from the top
    and from the vehicle end, with relative drag (the velocity blocks too)."""
    solver = cable.CableSolver(cable.CableParams(relative_drag=1))
    solver.solve(TOP, (30.0, 5.0, 35.0), CURRENT, 60.0, end_velocity=(0.05, -0.02, 0.01))
    warm = solver._warm
    prob = solver._oriented(cable._Problem(solver.params, solver.settings, (30.0, 5.0, 35.0), 60.0, CURRENT,
                                           (-0.05 / 60.0, 0.02 / 60.0, -0.01 / 60.0)), flip)
    T0 = warm["T0"] if flip == warm["flip"] else solver._newton(prob, solver._initial_guess(prob, None), None,
                                                                  None, approach_iterations=20)[0]
    tangent = solver._linearisation(prob, T0, flip, None)
    central = solver._central_linearisation(prob, T0, flip, None)
    for exact, differenced in zip(tangent, central):
        assert isinstance(differenced, tuple) and all(isinstance(row, tuple) and len(row) == 3 for row in differenced)
        exact, differenced = np.array(exact), np.array(differenced)
        assert np.max(np.abs(differenced - exact)) <= 1e-8 * np.max(np.abs(exact))   # measured: 8e-11 - 5e-10
    assert solver._invert(central[1], T0, None) == cable._inverse3(central[1])
