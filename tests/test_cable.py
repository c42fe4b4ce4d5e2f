"""Tests of the cable core (tethersim.cores.cable): analytic solutions, invariants, independent peers.

Reference numbers come from: MoorPy's catenary() (PyPI moorpy, an independent FAST-v7-derived
elastic catenary, mapping in tests/cable_reference.py), a scipy-only shooting solution
(DOP853 + hybrid Powell, tests/cable_reference.py) and finite differences of the solver itself.
"""

import math
import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, example, given, settings as hsettings, strategies as st

from cable_equilibrium import equilibrium_residuals
from cable_reference import moorpy_forces, reference_shooting
from relative_drag_reference import scaled_error
from tethersim.cores import cable
from tethersim.cores.cable import (INEXTENSIBLE_TAUT_MARGIN, CableConvergenceError, CableParameterError,
    CableParams, CableSolver, InfeasibleCableError, SolverSettings)

TOP = np.zeros(3)
SHOOT = SolverSettings(force_shooting=1)


def rel(a, b):
    """Relative difference |a - b| / |b| of two vectors."""
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


# --- no-current grid: (end position [m, NED, top at origin], length [m]) ---------------------
# slack (span << L), moderate, nearly taut (span within 0.1 % of L), vertical, end above top.
GRID_GEOMETRY = [
    ((5.0, 0.0, 20.0), 60.0),      # very slack: horizontal 5 m, vertical 20 m, L = 60 m
    ((2.0, 1.0, 1.0), 60.0),       # extremely slack, ends almost together
    ((20.0, 10.0, 40.0), 60.0),    # moderate 3-D span
    ((40.0, -30.0, 10.0), 60.0),   # shallow, 3-D
    ((0.0, 0.0, 30.0), 60.0),      # vertical span, slack (folded)
    ((0.0, 0.0, 59.0), 60.0),      # vertical span, nearly taut
    ((47.9, 0.0, 36.0), 60.0),     # nearly taut: span 59.92 m
    ((30.0, 0.0, -20.0), 60.0),    # vehicle end above the top end
    ((59.97, 0.0, 0.0), 60.0),     # horizontal, nearly taut: span 0.05 % short of L
]
GRID_CABLES = [
    CableParams(),                                    # default umbilical, EA = 1e5 N
    CableParams(wet_weight=2.0, EA=1.0e3),            # heavy and soft
    CableParams(wet_weight=0.02, EA=1.0e8),           # light and stiff
]


def test_params_defaults_match_issue():
    p = CableParams()
    assert (p.length, p.diameter, p.wet_weight, p.EA, p.cd_normal, p.cd_tangential, p.rho_water) == \
        (60.0, 0.0076, -0.034, 1.0e5, 1.2, 0.015, 1025.0)
    # the Fathom slim tether's datasheet: 43 g/m in air, 7.6 mm OD, in sea water
    assert p.wet_weight == pytest.approx((0.043 - 1025.0 * math.pi * 0.0076 ** 2 / 4) * 9.81, abs=5e-4)


@pytest.mark.parametrize("field,value", [
    ("length", 0.0), ("length", -1.0), ("length", math.inf), ("diameter", -0.1),
    ("wet_weight", 0.0), ("wet_weight", math.nan), ("EA", -1.0), ("cd_normal", -1.0),
    ("cd_tangential", -0.1), ("rho_water", 0.0), ("rho_water", "x"),
])
def test_bad_params_raise_naming_field(field, value):
    with pytest.raises(CableParameterError, match=field):
        CableParams(**{field: value})


@pytest.mark.parametrize("field,value", [
    ("position_tolerance", 0.0), ("force_tolerance", -1.0), ("max_iterations", 0),
    ("max_step_length", 0.0), ("turn_per_step", 2.0), ("load_change_per_step", 0.0), ("max_steps", 0),
    ("max_integrations", 0), ("force_shooting", 2),
])
def test_bad_settings_raise_naming_field(field, value):
    with pytest.raises(CableParameterError, match=field):
        SolverSettings(**{field: value})


@pytest.mark.parametrize("kwargs,name", [
    (dict(end=(1.0, math.nan, 3.0)), "end"), (dict(top=(0.0, 0.0)), "top"),
    (dict(current=(math.inf, 0.0, 0.0)), "current"), (dict(length=-5.0), "length"),
    (dict(length=math.nan), "length"),
])
def test_bad_inputs_raise_naming_input(kwargs, name):
    args = dict(top=(0.0, 0.0, 0.0), end=(10.0, 0.0, 20.0))
    args.update(kwargs)
    with pytest.raises(CableParameterError, match=name):
        CableSolver().solve(**args)


def test_inextensible_shorter_than_span_is_infeasible():
    solver = CableSolver(CableParams(EA=0.0))
    with pytest.raises(InfeasibleCableError, match="50.0"):
        solver.solve(TOP, (30.0, 0.0, 40.0), length=49.0)          # span 50 m > L
    with pytest.raises(InfeasibleCableError):
        solver.solve(TOP, (30.0, 0.0, 40.0), length=50.0)          # exactly taut: infinite tension
    with pytest.raises(InfeasibleCableError):                      # within the named margin
        solver.solve(TOP, (30.0, 0.0, 40.0), length=50.0 * (1 + 0.5 * INEXTENSIBLE_TAUT_MARGIN))
    with pytest.raises(InfeasibleCableError):                      # also with current
        solver.solve(TOP, (30.0, 0.0, 40.0), current=(0.5, 0.0, 0.0), length=49.0)
    sol = solver.solve(TOP, (30.0, 0.0, 40.0), length=50.0 * (1 + 1e-3))  # just feasible
    assert np.all(np.isfinite(sol.end_force)) and sol.end_tension > 0


def test_elastic_cable_shorter_than_span_stretches():
    # EA > 0: a solution always exists; a nearly weightless straight cable obeys T = EA (span/L - 1).
    p = CableParams(wet_weight=1e-6, EA=1.0e4)
    sol = CableSolver(p).solve(TOP, (0.0, 60.0, 0.0), length=59.0)
    assert sol.end_tension == pytest.approx(1.0e4 * (60.0 / 59.0 - 1.0), rel=1e-6)


@pytest.mark.parametrize("params", GRID_CABLES)
@pytest.mark.parametrize("end,length", GRID_GEOMETRY)
def test_closed_form_matches_moorpy(params, end, length):
    """Closed form vs MoorPy catenary() (Tol 1e-10 m, no seabed): <= 1e-6 relative, both ends.

    Exception: the exactly vertical *slack* span. MoorPy 1.3 switches below XF ~ 1e-3 m to its
    vertical profile (ProfileType 6), which returns the lower leg's force with the wrong sign
    (its two end forces then sum to 3.0 N instead of w L = 6.0 N for end (0, 0, 30), L = 60 m),
    while its own result at XF = 0.01 m agrees with ours. That case is checked against the
    folded-line statics and against MoorPy's near-vertical limit below.
    """
    if end[:2] == (0.0, 0.0) and length > abs(end[2]):
        end = (0.01, 0.0, end[2])
    sol = CableSolver(params).solve(TOP, end, length=length)
    ref_end, ref_top = moorpy_forces(TOP, end, params, length)
    assert rel(sol.end_force, ref_end) <= 1e-6
    assert rel(sol.top_force, ref_top) <= 1e-6


@pytest.mark.parametrize("params", GRID_CABLES + [CableParams(EA=0.0), CableParams(EA=0.0, wet_weight=3.0)])
@pytest.mark.parametrize("end,length", GRID_GEOMETRY)
def test_shooting_matches_closed_form_without_current(params, end, length):
    """Shooting (forced) vs closed form, no current, incl. inextensible: <= 1e-8 relative."""
    closed = CableSolver(params).solve(TOP, end, length=length)
    shot = CableSolver(params, SHOOT).solve(TOP, end, length=length)
    assert closed.method == "catenary" and shot.method == "shooting"
    assert rel(shot.end_force, closed.end_force) <= 1e-8
    assert rel(shot.top_force, closed.top_force) <= 1e-8


@pytest.mark.parametrize("w", [0.10, -0.034])
def test_vertical_slack_closed_form_is_folded_line(w):
    # Vertical span d = 30 m, L = 60 m, inextensible. Sinking (w > 0): the cable hangs 45 m down from
    # the top, folds (T = 0 at the fold) and rises 15 m to the vehicle; the statics of the two straight
    # legs give the force on the top w (L + d)/2 downward and on the vehicle w (L - d)/2 downward (the
    # lower leg hangs from the vehicle). Buoyant (w < 0, the default tether): mirrored, the cable rises
    # 15 m above the top and folds down 45 m to the vehicle: |w| (L - d)/2 up on the top, |w| (L + d)/2
    # up on the vehicle.
    p = CableParams(EA=0.0, wet_weight=w)
    sol = CableSolver(p).solve(TOP, (0.0, 0.0, 30.0))
    top_leg, end_leg = ((90.0, 30.0) if w > 0 else (30.0, 90.0))
    assert sol.top_force == pytest.approx([0.0, 0.0, w * top_leg / 2], abs=1e-12)
    assert sol.end_force == pytest.approx([0.0, 0.0, w * end_leg / 2], abs=1e-12)


# --- with current ----------------------------------------------------------------------------
CURRENT_CASES = [
    ((20.0, 0.0, 40.0), (0.3, 0.0, 0.0)),      # cross current
    ((40.0, 30.0, 10.0), (1.0, 0.5, 0.2)),     # drag >> weight (normal drag ~ 47 w), 3-D
    ((5.0, 3.0, 20.0), (0.3, 0.0, 0.0)),       # slack, sharp bottom
    ((0.0, 0.0, 30.0), (0.3, 0.0, 0.0)),       # vertical span
    ((0.0, 0.0, 50.0), (0.0, 0.0, 0.5)),       # vertical span, current along the span (down)
    ((30.0, 0.0, 0.0), (0.2, 0.0, 0.0)),       # current along a horizontal span
    ((0.0, 10.0, 50.0), (0.0, 0.3, 0.3)),      # current with a vertical component
    ((-20.0, 0.0, 5.0), (0.5, 0.5, 0.0)),      # end up-stream of the top
    ((10.0, 0.0, 30.0), (2.0, 0.0, 0.0)),      # very strong current: drag ~ 190 w
]


#: The solver's forces against the DOP853 reference at the default settings (issue 13's target), relative to the force
#: scale max(|F_ref|, |w| L) as in benchmarks/bench_cable_domain.py: measured with the sixth-order scheme at most
#: 6.3e-8 (the current along a horizontal span; 1.4e-7 of its 0.92 N alone). With RK4 3.5e-6, against the 1e-5 of
#: |F_ref| asserted then.
REFERENCE_TOLERANCE = 1e-7


@pytest.mark.parametrize("end,current", CURRENT_CASES + [
    ((35.0, 9.0, 25.0), (0.4, 0.1, 0.05)),   # shooting from the top is ill-conditioned here
])
def test_current_matches_independent_reference(end, current):
    """Shooting vs scipy DOP853 (rtol 1e-12) + hybr root on the same equations: within REFERENCE_TOLERANCE."""
    params = CableParams()
    sol = CableSolver(params).solve(TOP, end, current)
    ref_end, ref_top = reference_shooting(params, TOP, end, current, sol.top_force)
    assert scaled_error(sol.end_force, ref_end, params) <= REFERENCE_TOLERANCE
    assert scaled_error(sol.top_force, ref_top, params) <= REFERENCE_TOLERANCE


@pytest.mark.parametrize("end,current", CURRENT_CASES[:4])
def test_inextensible_with_current_matches_reference(end, current):
    params = CableParams(EA=0.0)
    sol = CableSolver(params).solve(TOP, end, current)
    ref_end, ref_top = reference_shooting(params, TOP, end, current, sol.top_force)
    assert scaled_error(sol.end_force, ref_end, params) <= REFERENCE_TOLERANCE
    assert scaled_error(sol.top_force, ref_top, params) <= REFERENCE_TOLERANCE


#: Solver settings fine enough that its discretisation error (RK4 steps, at most 10 m long by default)
#: falls below the quadrature error of cable_equilibrium at 2001 points: with them the equilibrium
#: residual measures the quadrature, with the defaults the solver's own discretisation.
FINE = SolverSettings(max_step_length=0.5, turn_per_step=0.02, load_change_per_step=1e-4, max_steps=200_000,
                      max_integrations=100_000)
#: Error of the independent quadrature (cable_equilibrium: 4th-order differences of the shape and
#: composite Simpson, O(h^4), 2001 points): its Richardson estimate (2001 vs 1001 points) is at most
#: 2.5e-8 of the scale over the cases below (the heavy, soft cable's sharp bottom in (5, 3, 20) m).
#: With FINE settings the residuals equal that estimate (max 2.4e-8 force, 9e-9 moment, 2.5e-8 length):
#: the solver's own error is below it. Bound: 4x the measured.
QUADRATURE_TOLERANCE = 1e-7
EQUILIBRIUM_CABLES = [CableParams(), CableParams(EA=0.0), CableParams(wet_weight=2.0, EA=1.0e3)]


@pytest.mark.parametrize("settings,tolerance", [(SolverSettings(), "discretisation"), (FINE, "quadrature")])
@pytest.mark.parametrize("params", EQUILIBRIUM_CABLES, ids=["default", "inextensible", "heavy-soft"])
@pytest.mark.parametrize("end,current", CURRENT_CASES + [((20.0, 10.0, 40.0), (0.0, 0.0, 0.0)),
                                                         ((35.0, 9.0, 25.0), (0.4, 0.1, 0.05))])
def test_global_equilibrium_from_the_shape(end, current, params, settings, tolerance):
    """Equilibrium of the whole cable, computed independently of the solver's forces: the load of
    the docstring's model (weight + normal and tangential drag of the uniform current, per unit
    unstretched length) integrated along the returned shape, tangent and length element taken from
    the positions (tests/cable_equilibrium.py), balances the two end forces (force and moment about
    the top), and the shape's unstretched length, int |dr| / (1 + |T|/EA), is L.

    Tolerances: with the default settings the solver's discretisation (DISCRETISATION_TOLERANCE, as
    against the scipy reference; measured max 2.7e-6 force, 2.3e-6 moment, 1.9e-7 length); with FINE
    settings the quadrature's (QUADRATURE_TOLERANCE). The quadrature's own Richardson estimate must
    stay below QUADRATURE_TOLERANCE / 2 so that a residual above it is the solver's. (The former
    check, -F_end - F_top + W + total_drag, was an identity: total_drag is T(0) - T(L) - W.)

    Broken physics fails it (scratch copies of cable.py, largest residual over these cases): c_n x 2:
    0.91 (force), c_t x 2: 0.39, tangential drag reversed: 1.5, 1/EA x 2: 1.3e-3 (length, default
    cable) and 9.3e-2 (heavy-soft), weight + 1 %: 1.0e-2, the integrator's Simpson correction dropped:
    1.1e-3 default / 8.9e-6 FINE. The identity gave 0.0 for all but the weight."""
    sol = CableSolver(params, settings).solve(TOP, end, current)
    residuals, quadrature, _ = equilibrium_residuals(sol, params, current, n_points=2001)
    bound = DISCRETISATION_TOLERANCE if tolerance == "discretisation" else QUADRATURE_TOLERANCE
    assert max(quadrature.values()) <= 0.5 * QUADRATURE_TOLERANCE, quadrature
    assert max(residuals.values()) <= bound, residuals


@pytest.mark.parametrize("end,current", [((20.0, 10.0, 40.0), (0.0, 0.0, 0.0)), ((30.0, 0.0, -20.0), (0.0, 0.0, 0.0))])
def test_swapping_ends_swaps_forces_no_current(end, current):
    a = CableSolver().solve(TOP, end, current)
    b = CableSolver().solve(end, TOP, current)
    assert rel(b.end_force, a.top_force) <= 1e-9
    assert rel(b.top_force, a.end_force) <= 1e-9


@pytest.mark.parametrize("end,current", CURRENT_CASES[:3])
def test_swapping_ends_swaps_forces_with_current(end, current):
    """Swapped problem is integrated from the other physical end: agreement to the
    discretisation error of each (<= 1e-5 relative, as against the reference)."""
    a = CableSolver().solve(TOP, end, current)
    b = CableSolver().solve(end, TOP, current)
    assert rel(b.end_force, a.top_force) <= 1e-5
    assert rel(b.top_force, a.end_force) <= 1e-5


def fd_stiffness(solver_factory, end, current, step=1e-4):
    """Central finite differences of end_force w.r.t. the end position (fresh solver each)."""
    K = np.empty((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = step
        fp = solver_factory().solve(TOP, np.asarray(end) + e, current).end_force
        fm = solver_factory().solve(TOP, np.asarray(end) - e, current).end_force
        K[:, j] = (fp - fm) / (2 * step)
    return K


@pytest.mark.parametrize("end,current", [
    ((20.0, 10.0, 40.0), (0.0, 0.0, 0.0)), ((55.0, 0.0, 10.0), (0.0, 0.0, 0.0)),
    # vertical, stretched (a slack vertical fold has a non-differentiable transverse stiffness: not tested)
    ((0.0, 0.0, 60.02), (0.0, 0.0, 0.0)),
    ((20.0, 0.0, 40.0), (0.3, 0.0, 0.0)),
    ((40.0, 30.0, 10.0), (1.0, 0.5, 0.2)),   # drag-dominated (normal drag ~ 47 w), 3-D
])
def test_stiffness_matches_finite_differences(end, current):
    """Analytic (closed form) or shooting-Jacobian stiffness vs central differences (1e-4 m):
    <= 1e-4 relative to the largest entry. Measured 3e-11 to 1.9e-9 (the drag-dominated case 1.3e-9,
    flat from 1e-3 m to 1e-5 m steps: the solver's own finite-difference Jacobian's noise); the top
    formula used for a solve integrated from the vehicle end gives 1.9 there."""
    sol = CableSolver().solve(TOP, end, current)
    K_fd = fd_stiffness(CableSolver, end, current)
    assert np.abs(sol.stiffness - K_fd).max() <= 1e-4 * np.abs(K_fd).max()


def test_warm_stiffness_matches_finite_differences():
    solver = CableSolver()
    solver.solve(TOP, (20.0, 0.0, 40.0), (0.3, 0.0, 0.0))
    sol = solver.solve(TOP, (20.01, 0.0, 40.0), (0.3, 0.0, 0.0))
    K_fd = fd_stiffness(CableSolver, (20.01, 0.0, 40.0), (0.3, 0.0, 0.0))
    assert np.abs(sol.stiffness - K_fd).max() <= 1e-4 * np.abs(K_fd).max()


#: Two solves of the same inputs after different warm-start histories agree to this (relative,
#: end force). Measured: at most 6.1e-14 over the cases of test_result_is_independent_of_the_
#: warm_start_history and 5.7e-14 in test_warm_start_after_1cm_move (kernel and pure Python give
#: the same bits). With the former convergence rule (stop before the last Newton correction,
#: force_tolerance 1e-9) the same comparisons gave 4e-10 to 7e-9.
HISTORY_TOLERANCE = 3e-13
#: Agreement of two different discretisations (the two orientations of the shooting method):
#: their error against the scipy reference, as in test_current_matches_independent_reference.
DISCRETISATION_TOLERANCE = 1e-5


@pytest.mark.parametrize("end,current", CURRENT_CASES[:3] + CURRENT_CASES[6:])
def test_warm_start_after_1cm_move(end, current):
    """A 1 cm move of the vehicle end converges in at most 3 Newton iterations (the last one
    the applied final correction), to the same answer as a cold solve (both converge to the
    round-off floor of the same discrete equations)."""
    solver = CableSolver()
    solver.solve(TOP, end, current)
    moved = np.asarray(end) + (0.01, -0.005, 0.007)
    warm = solver.solve(TOP, moved, current)
    cold = CableSolver().solve(TOP, moved, current)
    assert warm.iterations <= 3
    assert rel(warm.end_force, cold.end_force) <= HISTORY_TOLERANCE
    assert rel(warm.top_force, cold.top_force) <= HISTORY_TOLERANCE


def _circle_path(end, n, step=0.01, radius=0.5):
    """n end positions [m] along a circle of the given radius with a vertical wobble, `step` [m]
    apart, starting next to `end` (the path of benchmarks/bench_cable.py)."""
    for k in range(1, n + 1):
        ang = step * k / radius
        yield np.asarray(end) + radius * np.array([math.cos(ang) - 1.0, math.sin(ang), 0.3 * math.sin(2 * ang)])


@pytest.mark.parametrize("end,current", CURRENT_CASES[:3] + CURRENT_CASES[6:] + [
    ((35.0, 9.0, 25.0), (0.4, 0.1, 0.05)),   # shooting from the top is ill-conditioned here
    ((47.0, 0.0, 36.0), (0.5, 0.5, 0.0)),    # nearly taut: |T(0)| ~ 150 N
])
def test_result_is_independent_of_the_warm_start_history(end, current):
    """The same end positions solved after two different histories (cold start at the path's
    start, or elsewhere followed by a warm solve at a third point) and by a cold solve give
    the same forces to the round-off floor (HISTORY_TOLERANCE; a co-simulation run by two
    masters whose call histories differ must see the same cable)."""
    a, b = CableSolver(), CableSolver()
    a.solve(TOP, end, current)
    b.solve(TOP, np.asarray(end) + (0.3, -0.2, 0.1), current)
    b.solve(TOP, np.asarray(end) + (0.1, -0.05, 0.02), current)
    for p in _circle_path(end, 10):
        sa, sb = a.solve(TOP, p, current), b.solve(TOP, p, current)
        assert rel(sa.end_force, sb.end_force) <= HISTORY_TOLERANCE
        assert rel(sa.top_force, sb.top_force) <= HISTORY_TOLERANCE
    # A cold solve chooses its orientation (integrate from the top or from the vehicle end) by
    # the conditioning at its own initial guess, a warm solve keeps the one its history chose.
    # The two orientations are two discretisations of the same cable (for end (10, 0, 30) m in
    # 2 m/s they differ by 1.4e-7 relative), so only the same orientation agrees to round-off.
    cold = CableSolver().solve(TOP, p, current)
    tolerance = HISTORY_TOLERANCE if cold._flipped == sa._flipped else DISCRETISATION_TOLERANCE
    assert rel(sa.end_force, cold.end_force) <= tolerance
    assert rel(sa.top_force, cold.top_force) <= tolerance


@pytest.mark.parametrize("end,current", [CURRENT_CASES[0], CURRENT_CASES[1], CURRENT_CASES[2], CURRENT_CASES[6]])
def test_warm_solve_needs_few_iterations(end, current):
    """Warm solves along the benchmark's path of 1 cm moves (its four cases): at most 4 Newton
    iterations, the applied final correction included (measured over 120 moves per case: 3 in
    72 % of the solves, else 4, once 2; the former rule stopped after 1 or 2 iterations at a
    1e-9 error). The first-order prediction misses by about 1e-5 m and each Broyden iteration
    contracts the miss by ~1e-3 down to the round-off floor of ~1e-14 m."""
    solver = CableSolver()
    solver.solve(TOP, end, current)
    iterations = [solver.solve(TOP, p, current).iterations for p in _circle_path(end, 40)]
    assert max(iterations) <= 4


@pytest.mark.parametrize("w, agreement", [(0.10, 1e-8), (-0.034, 2e-7)])
@pytest.mark.parametrize("length,current", [(60.02, (0.3, 0.0, 0.0)), (61.0, (0.3, 0.0, 0.0)),
                                            (60.0, (0.31, 0.01, 0.0))])
def test_warm_start_after_length_or_current_change(length, current, w, agreement):
    """A winch (length) or current change restarts from the last solution: same answer as a cold solve in
    fewer iterations. Same to 1e-8 relative for a sinking tether; for the slightly buoyant default, whose
    shape the current alone sets, the two converge (miss 1e-13 m) to discretised solutions up to 8e-8
    apart: the adaptive steps make the discrete shooting map non-smooth at that level, far below the
    solver's 1.6e-6 accuracy against the references (README, "Umbilical cable")."""
    p = CableParams(wet_weight=w)
    solver = CableSolver(p)
    solver.solve(TOP, (20.0, 0.0, 40.0), (0.3, 0.0, 0.0), length=60.0)
    warm = solver.solve(TOP, (20.0, 0.0, 40.0), current, length=length)
    cold = CableSolver(p).solve(TOP, (20.0, 0.0, 40.0), current, length=length)
    assert rel(warm.end_force, cold.end_force) <= agreement
    assert warm.iterations < cold.iterations


def test_state_roundtrip_reproduces_results():
    solver = CableSolver()
    solver.solve(TOP, (20.0, 0.0, 40.0), (0.3, 0.0, 0.0))
    state = pickle.loads(pickle.dumps(solver.get_state()))
    a = solver.solve(TOP, (20.01, 0.0, 40.0), (0.3, 0.0, 0.0))
    other = CableSolver()
    other.set_state(state)
    b = other.solve(TOP, (20.01, 0.0, 40.0), (0.3, 0.0, 0.0))
    assert np.array_equal(a.end_force, b.end_force) and a.iterations == b.iterations
    other.reset()
    c = other.solve(TOP, (20.01, 0.0, 40.0), (0.3, 0.0, 0.0))
    assert c.iterations > a.iterations      # cold again after reset


@pytest.mark.parametrize("current", [(0.0, 0.0, 0.0), (0.3, 0.1, 0.0)])
def test_shape_ends_and_length(current):
    params = CableParams()
    sol = CableSolver(params).solve(TOP, (20.0, 5.0, 40.0), current)
    shape = sol.shape(200)
    assert shape.shape == (200, 3)
    # the integration starts exactly at one end (top, or vehicle end if the solver integrated
    # from there) and lands on the other within the solver's miss (position_tolerance 1e-6 m)
    assert np.allclose(shape[0], TOP, atol=1e-6)
    assert np.allclose(shape[-1], (20.0, 5.0, 40.0), atol=1e-6)
    # polyline length <= stretched length, and close to it (200 points)
    seg = np.linalg.norm(np.diff(shape, axis=0), axis=1).sum()
    stretched = params.length * (1 + max(sol.top_tension, sol.end_tension) / params.EA)
    assert params.length * 0.999 <= seg <= stretched


def test_shape_matches_inextensible_catenary_formula():
    # Inextensible catenary in Lagrangian form (Irvine, Cable Structures 1981, ch. 1; s from the top, z down,
    # T(0) = (H, 0, u0)):  x(s) = (H/w) [asinh(u0/H) - asinh((u0 - w s)/H)],
    #                      z(s) = (1/w) [sqrt(H^2 + u0^2) - sqrt(H^2 + (u0 - w s)^2)].
    params = CableParams(EA=0.0)
    sol = CableSolver(params).solve(TOP, (30.0, 0.0, 20.0))
    H, u0, w = sol.top_force[0], sol.top_force[2], params.wet_weight
    s = np.linspace(0.0, params.length, 50)
    x = (H / w) * (np.arcsinh(u0 / H) - np.arcsinh((u0 - w * s) / H))
    z = (np.hypot(H, u0) - np.hypot(H, u0 - w * s)) / w
    shape = sol.shape(50)
    assert np.abs(shape[:, 0] - x).max() <= 1e-9 and np.abs(shape[:, 2] - z).max() <= 1e-9
    assert np.abs(shape[:, 1]).max() == 0.0


def test_solution_is_immutable():
    sol = CableSolver().solve(TOP, (20.0, 0.0, 40.0), (0.3, 0.0, 0.0))
    with pytest.raises(AttributeError):
        sol.end_tension = 1.0
    with pytest.raises(ValueError):
        sol.end_force[0] = 1.0          # read-only numpy view
    K1 = sol.stiffness
    assert sol.stiffness is K1          # cached after the first access


def test_no_convergence_raises_with_reproducer():
    solver = CableSolver(settings=SolverSettings(max_iterations=1))
    with pytest.raises(CableConvergenceError, match="reproduce with: CableSolver"):
        solver.solve(TOP, (40.0, 30.0, 10.0), (1.0, 0.5, 0.2))


def test_a_failure_that_quotes_several_attempts_names_its_reproducer_once(monkeypatch):
    """Every stage of a warm solve made to fail (Newton, the hybrid method's starts, each widening of the span): the
    message quotes each attempt and then the reproducer, once (it quoted it at every attempt: four times, 2,500
    characters, where a docked hover's hairpin branch ended), and that reproducer is the call that failed."""
    solver = CableSolver()
    args = dict(top=(0.0, 0.0, 0.0), end=(20.0, 0.0, 40.0), current=(0.5, 0.0, 0.0), end_velocity=(0.02, 0.0, 0.0))
    solver.solve(**args)                                   # a warm start, so that its failure is quoted too

    def fails(self, *a, **k):
        reproducer = next(x for x in a if isinstance(x, cable._Reproducer))
        raise CableConvergenceError(f"stage failed; reproduce with: {reproducer}")

    monkeypatch.setattr(CableSolver, "_newton", fails)
    monkeypatch.setattr(CableSolver, "_warm_continuation", fails)
    monkeypatch.setattr(CableSolver, "_ms_global", lambda self, *a, **k: None)
    monkeypatch.setattr(CableSolver, "_ms_span_continuation", fails)
    with pytest.raises(CableConvergenceError) as info:
        solver.solve(**dict(args, end=(20.5, 0.0, 40.0)))
    message = str(info.value)
    assert message.count("reproduce with") == 1
    assert "then continuation from a span widened along on 24 segments: stage failed" in message
    assert "then continuation from a span widened along on 96 segments: stage failed" in message   # ends 0.75 L apart
    assert "after the warm start failed" in message
    # and then, once, what a user can do where there is no static equilibrium
    assert message.count(cable.NO_EQUILIBRIUM_HINT) == 1 and "LumpedMassCable.fmu" in cable.NO_EQUILIBRIUM_HINT
    assert message.index(cable.NO_EQUILIBRIUM_HINT) < message.index("reproduce with")
    reproducer = message.split("reproduce with: ", 1)[1]
    assert reproducer.startswith("CableSolver(CableParams(") and "end=[20.5, 0.0, 40.0]" in reproducer


def test_integration_budget_bounds_a_hopeless_solve():
    # Slack hairpin in a strong current (a known non-convergent case, see cable.py "Known gap"):
    # the budget turns it into CableConvergenceError after max_integrations integrations.
    params = CableParams(length=26.27881741853923, wet_weight=0.8125030789789253, EA=0.0)
    solver = CableSolver(params, SolverSettings(max_integrations=50))
    with pytest.raises(CableConvergenceError, match="max_integrations = 50"):
        solver.solve(TOP, (0.8591405041577982, 0.0, -1.1789602191735176),
                     (0.4783154167337029, 0.6377538889782707, 0.11986605817293941))


def test_cold_solve_is_not_cut_off_in_its_last_iterations():
    # Very slack inextensible cable in a 0.74 m/s current (span/L = 0.07, found by a random
    # search): the cold Newton from the catenary guess needs 21 iterations to reach the round-off
    # floor, more than COLD_DIRECT_ITERATIONS = 20, but its miss is within position_tolerance
    # before that. Capping all iterations at 20 abandoned it, and the fallbacks (other
    # orientation, continuation) ran out of max_integrations: CableConvergenceError.
    params = CableParams(length=137.82094721342824, wet_weight=0.5100369698999878, EA=0.0)
    end = (-0.37664389440686424, 2.442900860753656, 9.783988790497997)
    current = (0.5812862438003601, -0.4507144554491216, -0.09735917322503611)
    sol = CableSolver(params).solve(TOP, end, current)
    assert sol.residual <= SolverSettings().position_tolerance
    residuals, quadrature, _ = equilibrium_residuals(sol, params, current)   # measured: 7.1e-7 (force)
    assert max(quadrature.values()) <= 0.5 * QUADRATURE_TOLERANCE
    assert max(residuals.values()) <= DISCRETISATION_TOLERANCE


def test_step_limit_raises_instead_of_hanging():
    solver = CableSolver(settings=SolverSettings(max_steps=3))
    with pytest.raises(CableConvergenceError, match="max_steps"):
        solver.solve(TOP, (20.0, 0.0, 40.0), (0.3, 0.0, 0.0))


# --- sharp bottoms under the default step rule (a known gap until 2026-12-24) -----------------------
#: Heavy, slack cables in a weak current whose tension minimum is narrower than RESOLVED_BEND_LENGTH
#: (T_min / (w + (c_n + c_t)|V|^2) = 0.2-0.4 m): inside the property test's convergence domain, found by
#: the independent equilibrium (tests/cable_equilibrium.py). RK4's default steps gave forces 6e-4 to 2e-3
#: away from the scipy reference; FINE steps agree with it. (end [m], current [m/s], length [m], w [N/m], EA [N])
SHARP_BOTTOM_CASES = [
    ((-0.02080362686650369, 1.6896185060537638, 13.96531444873057),
     (-0.10801145349103808, 0.2783326799603408, -0.08945983633798257), 29.205293911685022, 4.403429806622151, 0.0),
    ((-0.36607752096990537, 0.30178507315260805, -0.09403849842686995),
     (0.059752176651043286, -0.11402861818934162, 0.000227780839585138), 5.749700106934417, 3.0484188613215037,
     42001103.72012964),
    ((-0.8103043145331443, -0.05929676371303939, 7.131763237828091),
     (-0.20236014163902194, -0.22505698953351605, -0.008326644745338499), 12.504278638526902, 4.580635056351835,
     68608383.25224507),
]


def _sharp_bottom_error(end, current, length, w, EA, settings):
    params = CableParams(length=length, wet_weight=w, EA=EA)
    sol = CableSolver(params, settings).solve(TOP, end, current)
    ref_end, ref_top = reference_shooting(params, TOP, end, current, sol.top_force)
    return max(rel(sol.end_force, ref_end), rel(sol.top_force, ref_top))


#: The gap that was: the default step rule did not resolve a tension minimum narrower than ~0.5 m. With RK4 the three
#: cases were 6.0e-4, 2.1e-3, 1.2e-3 off the reference (a strict xfail); the sixth-order scheme alone 1.3e-4, 1.9e-4,
#: 1.3e-6; with its rule on the tension's change per step (TENSION_TURN_FACTOR) 2.2e-9, 6.6e-9, 8.9e-10.
@pytest.mark.parametrize("end,current,length,w,EA", SHARP_BOTTOM_CASES)
def test_default_steps_resolve_a_sharp_bottom(end, current, length, w, EA):
    assert _sharp_bottom_error(end, current, length, w, EA, SolverSettings()) <= REFERENCE_TOLERANCE


@pytest.mark.parametrize("end,current,length,w,EA", SHARP_BOTTOM_CASES)
def test_error_estimate_shows_the_sharp_bottom_gap(end, current, length, w, EA):
    """Where the default steps do not resolve the bottom, the solution's error_estimate says so: it is the
    same order as the true error against the reference (measured ratios 0.59, 1.04, 0.87 with RK4; 1.007, 1.008,
    1.001 now)."""
    params = CableParams(length=length, wet_weight=w, EA=EA)
    sol = CableSolver(params).solve(TOP, end, current)
    ref_end, ref_top = reference_shooting(params, TOP, end, current, sol.top_force)
    error = max(np.linalg.norm(sol.end_force - ref_end), np.linalg.norm(sol.top_force - ref_top))
    assert 0.4 * error <= sol.error_estimate <= 2.5 * error


@pytest.mark.parametrize("end,current,length,w,EA", SHARP_BOTTOM_CASES)
def test_fine_steps_resolve_a_sharp_bottom(end, current, length, w, EA):
    """The same cases with FINE steps agree with the reference: the gap is the step rule's."""
    assert _sharp_bottom_error(end, current, length, w, EA, FINE) <= DISCRETISATION_TOLERANCE


# --- property test over the admissible domain ------------------------------------------------
#: The part of the domain the property test excluded until 2026-12-24: in a current, span/L below 0.02 (a hairpin
#: whose plane only the tiny span and the weight fix), where a solve could end in CableConvergenceError: measured then
#: (this test's distribution, speeds to 2 m/s, scans of 600 + 1500 cases): 4 failures in 2100, all with span/L <
#: 0.0067. Since the limit of ends together reaches 3e-2 L, it answers there (benchmarks/bench_cable_domain.py --near:
#: the distribution restricted to span/L < 0.02, 1,000 configurations, none failing), and the test covers the
#: whole domain; where the limit answers it checks what the limit is (its accuracy is tested in test_cable_domain.py).
#: The fastest current of the domain [m/s] (the strongest of CURRENT_CASES).
MAX_CURRENT_SPEED = 2.0
#: The independent equilibrium (cable_equilibrium) is asserted to PROPERTY_EQUILIBRIUM_TOLERANCE where
#: the cable's tension minimum is wider than RESOLVED_BEND_LENGTH [m]: T_min / (w + (c_n + c_t)|V|^2),
#: the length over which the load turns the tangent at the sharpest bend. Below it the default step
#: rule does not resolve the bend (a known gap, test_default_steps_resolve_a_sharp_bottom): measured
#: over the 2489 converged uniform cases, all 2303 with a wider minimum are within 5.2e-6, of the
#: narrower ones 45 of 187 exceed 1e-5 (up to 3e-2 against the scipy reference).
RESOLVED_BEND_LENGTH = 0.5
#: Tolerance of that check over the domain: the solver's discretisation, at most 5.2e-6 where the
#: drag law is smooth, but up to 1.8e-5 against the scipy reference (1.5e-5 here) where the tangent
#: passes through the direction of the current (c_n |V_n| V_n is not smooth at V_n = 0 and RK4 loses
#: its order; found by hypothesis: a taut, stretched 5 m cable along a 1.66 m/s current).
PROPERTY_EQUILIBRIUM_TOLERANCE = 1e-4
finite = dict(allow_nan=False, allow_infinity=False)


@hsettings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
           phases=(Phase.explicit, Phase.reuse, Phase.generate))  # no shrinking: each example is a full solve
# ends 0.3 mm apart in 0.64 m/s (tests/test_cable_domain.py's ENDS_TOGETHER[2]): multiple shooting fails, the limit answers
@example(length=85.70906601595486, frac=3.76709643140627e-06, az=6.175153059726506, el=-0.24474389301737767, w=0.1,
         inextensible=True, EA=1.0e5, speed=0.6447767229477493, caz=4.596017409730299, cel=-0.08420279450076179)
@given(
    length=st.floats(5.0, 200.0, **finite),
    frac=st.floats(0.0, 1.3, **finite),           # span / length
    az=st.floats(0.0, 2 * math.pi, **finite),
    el=st.floats(-math.pi / 2, math.pi / 2, **finite),
    w=st.floats(0.01, 5.0, **finite),
    inextensible=st.booleans(),
    EA=st.floats(1.0e3, 1.0e8, **finite),
    # Normal drag c_n |V|^2 up to 18.7 N/m: 3.7x to 1870x the weight at 2 m/s.
    speed=st.floats(0.0, MAX_CURRENT_SPEED, **finite),
    caz=st.floats(0.0, 2 * math.pi, **finite),
    cel=st.floats(-0.5, 0.5, **finite),
)
def test_property_converges_or_infeasible_exactly_when_no_solution(length, frac, az, el, w, inextensible,
                                                                    EA, speed, caz, cel):
    """Converges (small residual, finite forces, the equilibrium of cable_equilibrium) or raises
    InfeasibleCableError exactly when EA = 0 and L <= span (1 + INEXTENSIBLE_TAUT_MARGIN), the
    documented no-solution set, everywhere (folded and slack cables included: multiple shooting), or, with the
    ends within ENDS_TOGETHER_FRACTION L in a current, gives the limit of ends together."""
    params = CableParams(length=length, wet_weight=w, EA=0.0 if inextensible else EA)
    span = frac * length
    end = span * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    current = speed * np.array([math.cos(cel) * math.cos(caz), math.cos(cel) * math.sin(caz), math.sin(cel)])
    infeasible = inextensible and length <= float(np.linalg.norm(end)) * (1 + INEXTENSIBLE_TAUT_MARGIN)
    solver = CableSolver(params)
    if infeasible:
        with pytest.raises(InfeasibleCableError):
            solver.solve(TOP, end, current)
        return
    sol = solver.solve(TOP, end, current)
    assert np.all(np.isfinite(sol.end_force)) and np.all(np.isfinite(sol.top_force))
    if sol.method == "ends together":
        # the cable folded in half (test_cable_domain.py checks the limit against its definition and references)
        assert bool(np.any(current)) and span <= cable.ENDS_TOGETHER_FRACTION * length
        np.testing.assert_array_equal(sol.top_force, sol.end_force)
        assert sol.error_estimate == pytest.approx(8.0 * frac * max(sol.top_tension, w * length), rel=1e-12)
        return
    assert sol.residual <= SolverSettings().position_tolerance
    residuals, quadrature, profile = equilibrium_residuals(sol, params, current)
    cn = 0.5 * params.rho_water * params.diameter * params.cd_normal
    ct = 0.5 * params.rho_water * math.pi * params.diameter * params.cd_tangential
    bend = profile["min_tension"] / (w + (cn + ct) * speed ** 2)
    if bend >= RESOLVED_BEND_LENGTH:
        assert max(quadrature.values()) <= 0.1 * PROPERTY_EQUILIBRIUM_TOLERANCE, (quadrature, bend)
        assert max(residuals.values()) <= PROPERTY_EQUILIBRIUM_TOLERANCE, (residuals, quadrature, bend)


@pytest.mark.parametrize("case", ["closed form", "shooting from the top", "shooting with relative drag",
                                  "multiple shooting"])
def test_the_float_forms_of_a_solution_are_its_arrays_numbers(case):
    """forces() and stiffness_and_damping() (what the FMU publishes, without building arrays) hold the same numbers
    as end_force, top_force, the tensions, stiffness and damping, to the bit and as Python floats, whichever is read
    first."""
    params, current, end, end_velocity = CableParams(relative_drag=0), (0.3, 0.0, 0.0), (20.0, 0.0, 40.0), (0.0,) * 3
    if case == "closed form":
        current = (0.0, 0.0, 0.0)
    elif case == "shooting with relative drag":
        params, end_velocity = CableParams(), (0.05, -0.02, 0.01)
    elif case == "multiple shooting":   # tests/test_cable_domain.py's case along the current in 3-D
        end = (-14.555378813402886, -1.1041441013953757, -0.12677092846031762)
        current = (-0.33544726718589674, -0.014934811169765383, 0.0022552742920516978)
    expected_method = {"closed form": "catenary", "multiple shooting": "multiple shooting"}.get(case, "shooting")
    for floats_first in (True, False):
        sol = CableSolver(params).solve(TOP, end, current, end_velocity=end_velocity)
        assert sol.method == expected_method
        if floats_first:
            forces, coupling = sol.forces(), sol.stiffness_and_damping()
        arrays = (tuple(sol.end_force.tolist() + sol.top_force.tolist() + [sol.end_tension, sol.top_tension]),
                  tuple(sol.stiffness.ravel().tolist() + sol.damping.ravel().tolist()))
        if not floats_first:
            forces, coupling = sol.forces(), sol.stiffness_and_damping()
        assert (forces, coupling) == arrays
        assert all(type(x) is float for x in forces + coupling)
        assert [math.copysign(1.0, x) for x in forces + coupling] == \
            [math.copysign(1.0, x) for x in arrays[0] + arrays[1]]
    if case == "shooting with relative drag":
        assert any(coupling[9:])          # the damping is there to compare
