"""The cable solver over the configurations a diving ROV meets, against checks that are not the solver.

benchmarks/bench_cable_domain.py runs 1,000 configurations of tests/cable_domain.py's regimes and prints
the figures; this file asserts on a sample of each regime, on the error estimate against an independent
reference, and on multiple shooting (the fallback for folded cables): its equilibrium computed from the
shape alone, its stiffness against differences of whole solves, its warm solves along a dive.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cable_domain import REGIMES, multiple_shooting_from, refined_richardson, sample
from cable_equilibrium import equilibrium_residuals
from relative_drag_reference import ReferenceError as ReferenceFailed, reference_relative
from tethersim.cores import cable
from tethersim.cores.cable import CableParams, CableSolver, SolverSettings

TOP = (0.0, 0.0, 0.0)
#: Configurations per regime in the default test run (the benchmark runs 200).
SAMPLE = 12
#: Independent equilibrium of a solution, computed from its shape (tests/cable_equilibrium.py), relative
#: to the force scale: the solver's discretisation at the default steps (at most 4.3e-6 on these
#: samples where the tension minimum is wider than RESOLVED_BEND_LENGTH) and the quadrature's error.
EQUILIBRIUM_TOLERANCE = 1e-4
RESOLVED_BEND_LENGTH = 0.5


def _bend_length(sol, params, current, profile):
    cn = 0.5 * params.rho_water * params.diameter * params.cd_normal
    ct = 0.5 * params.rho_water * math.pi * params.diameter * params.cd_tangential
    return profile["min_tension"] / (abs(params.wet_weight) + (cn + ct) * float(np.dot(current, current)))


@pytest.mark.parametrize("regime", REGIMES)
def test_every_regime_solves_to_an_independent_equilibrium(regime):
    """Every sampled configuration converges (finite forces, miss within the tolerance) and, where its
    tension minimum is resolved by the steps, the equilibrium integrated along its shape closes."""
    rng = np.random.default_rng([REGIMES.index(regime), 7])
    methods = set()
    for index in range(SAMPLE):
        params, end, current = sample(regime, rng, index)
        sol = CableSolver(params).solve(TOP, end, current)
        methods.add(sol.method)
        assert np.all(np.isfinite(sol.end_force)) and np.all(np.isfinite(sol.top_force)), (end, current)
        assert sol.residual <= SolverSettings().position_tolerance
        residuals, quadrature, profile = equilibrium_residuals(sol, params, current)
        if _bend_length(sol, params, current, profile) >= RESOLVED_BEND_LENGTH:
            assert max(residuals.values()) <= EQUILIBRIUM_TOLERANCE, (regime, index, sol.method, residuals)
    if regime == "short":
        assert "multiple shooting" in methods   # the fallback is what this regime exercises


#: (end [m], current [m/s], wet weight [N/m]): ordinary, strong and 3-D currents, slack and folded cables
#: (the vehicle 2 m below the top in 0.5 m/s, a hairpin streamed along the span).
ESTIMATE_CASES = [
    ((20.0, 0.0, 40.0), (0.3, 0.0, 0.0), -0.034),
    ((40.0, 30.0, 10.0), (1.0, 0.5, 0.2), 0.10),
    ((0.0, 10.0, 50.0), (0.0, 0.3, 0.3), -0.034),
    ((35.0, 9.0, 25.0), (0.4, 0.0, 0.0), 0.10),
    ((5.0, 3.0, 10.0), (0.0, 0.9, 0.0), -0.034),
    ((0.0, 0.0, 2.0), (0.5, 0.0, 0.0), -0.034),
]


@pytest.mark.parametrize("end, current, w", ESTIMATE_CASES)
def test_error_estimate_tracks_the_error_against_an_independent_reference(end, current, w):
    """error_estimate (Richardson from the solver's own equations at half the steps) against the true
    error, measured with tests/relative_drag_reference.py (DOP853 at rtol 1e-12 + root finding, own
    accuracy about 1e-12 of the force). Measured ratios estimate/error: 0.94-1.00 (RK4), 1.000-1.016 (the sixth-order
    scheme). The reference's DOP853 shooting converges on the hairpin 2 m below the top only from within about 1e-5 of
    its root: it is started from the solver's force and, where that fails, from it 1e-6 larger or smaller (the start
    only seeds its root finder; its answer is its own equations' to 1e-12)."""
    params = CableParams(wet_weight=w, relative_drag=0)
    sol = CableSolver(params).solve(TOP, end, current)
    for start in (1.0, 1.0 + 1e-6, 1.0 - 1e-6):
        try:
            ref_end, ref_top = reference_relative(params, TOP, end, current, T0_guess=start * np.array(sol.top_force))
            break
        except ReferenceFailed:
            if start == 1.0 - 1e-6:
                raise
    error = max(np.linalg.norm(sol.end_force - ref_end), np.linalg.norm(sol.top_force - ref_top))
    assert 0.5 * error <= sol.error_estimate <= 2.0 * error, (sol.method, sol.error_estimate, error)


#: (length, wet weight, EA, end, current): the worst of 20 configurations of the domain benchmark's regimes along the
#: current and short span (seed 2, index 9 of each), slack cables in a strong current whose tension is low (0.7 - 1.8 N)
#: and whose tangent barely turns: 6.4e-7 and 1.2e-7 of the force off the reference before the step rule on the drag's
#: sensitivity per unit tension (SENSITIVITY_TURN_FACTOR), 3.8e-8 and 1.2e-8 with it.
LOW_TENSION_CASES = [
    (29.02652278489076, 0.1, 100000.0, (-6.3806541107778205, 2.3655352633462354, 1.1279261202722728),
     (0.4731416218343837, -0.1368285165814534, 0.03365930648055835)),
    (25.539262716037, 0.1, 100000.0, (-0.31880861624127055, -2.498833933400593, 3.416353563567169),
     (0.8186283551515801, -0.4677362044682685, 0.07714205226824535)),
]


@pytest.mark.parametrize("length, w, EA, end, current", LOW_TENSION_CASES)
def test_slack_cables_of_low_tension_in_a_strong_current_are_within_1e_7_of_the_reference(length, w, EA, end, current):
    """Issue 13's accuracy where the tension equations couple fastest for the step the turning allows (lambda h of 1.3
    before the sensitivity rule): both forces within 1e-7 of max(|F|, |w| L) of tests/relative_drag_reference.py, and
    the error estimate says so."""
    params = CableParams(length=length, wet_weight=w, EA=EA, relative_drag=0)
    sol = CableSolver(params).solve(TOP, end, current)
    assert sol.method == "shooting"
    ref_end, ref_top = reference_relative(params, TOP, end, current, T0_guess=np.array(sol.top_force))
    scale = max(sol.top_tension, sol.end_tension, abs(w) * length)
    error = max(np.linalg.norm(sol.end_force - ref_end), np.linalg.norm(sol.top_force - ref_top))
    assert error <= 1e-7 * scale, error / scale
    assert sol.error_estimate <= 1e-7 * scale


def test_multiple_shooting_along_the_current_in_3d_matches_collocation_within_its_error_estimate():
    """A slack cable with the current 2.0 degrees off the span line, not quite planar (the domain benchmark's regime
    along the current, seed 3, index 0; multiple shooting): against scipy's solve_bvp collocation (its own equations,
    no shooting, tol 1e-10, 6,010 nodes; the solver's profile only seeds its Newton) the forces are 8.8e-9 N off
    (4.3e-9 of the force) and the error estimate is 1.005 of that. The DOP853 shooting reference
    (tests/relative_drag_reference.py) is 1.7e-8 off both here: it restarts at the drag's kinks only where the problem
    is exactly planar, so against it the estimate looked 0.32 of the error."""
    params = CableParams(relative_drag=0)
    end, current = (-14.555378813402886, -1.1041441013953757, -0.12677092846031762), \
        (-0.33544726718589674, -0.014934811169765383, 0.0022552742920516978)
    sol = CableSolver(params).solve(TOP, end, current)
    assert sol.method == "multiple shooting"
    top_force, end_force = _collocated(params, end, current, (0.0, 0.0, 0.0), sol, tol=1e-10)
    error = max(np.linalg.norm(sol.end_force - end_force), np.linalg.norm(sol.top_force - top_force))
    assert error <= 1e-8 * max(sol.top_tension, sol.end_tension)
    assert 0.5 * error <= sol.error_estimate <= 2.0 * error, (sol.error_estimate, error)


@pytest.mark.parametrize("regime", ["short", "along"])
def test_a_warm_solves_error_estimate_is_the_converged_refined_solutions(regime):
    """A host reads the stiffness, then the error estimate, of every warm solve. The estimate is Richardson's
    16/15 |F(h/2) - F(h)|: here F(h/2) from a fresh solve at the refined settings, converged to 1e-14 of the force,
    against the estimate's chord steps from the solution. On folded and slack cables (these two regimes) the old
    stopping test, the miss down 100-fold, left 0.83 - 1.44 times that on these samples (0.6 - 3.9 on others); the
    step test gives 0.96 - 1.02 (benchmarks/bench_cable_domain.py --estimate: 0.994 - 1.019 over 300)."""
    rng = np.random.default_rng([11, REGIMES.index(regime)])
    checked = 0
    for index in range(30):
        params, end, current = sample(regime, rng, index)
        solver = CableSolver(params)
        moved = tuple(np.add(end, (0.01, 0.0, 0.0)).tolist())
        solver.solve(TOP, end, current)
        sol = solver.solve(TOP, moved, current)
        if sol.method != "shooting":
            continue
        sol.stiffness
        richardson = refined_richardson(params, moved, current, sol)
        if richardson is None:
            continue
        assert sol.error_estimate == pytest.approx(richardson, rel=0.08), (index, end, current)
        checked += 1
    assert checked >= 12


def _folded_differences(solve, x):
    """Central differences (1e-4) of the end force of cold solves of a folded cable in the 3-vector x."""
    D = np.empty((3, 3))
    step = 1e-4
    for j in range(3):
        e = np.zeros(3)
        e[j] = step
        plus, minus = solve(x + e), solve(x - e)
        assert plus.method == minus.method == "multiple shooting"
        D[:, j] = (plus.end_force - minus.end_force) / (2 * step)
    return D


def test_multiple_shooting_stiffness_matches_differences_of_whole_solves():
    """The stiffness of a folded cable (multiple shooting) against central differences of cold solves."""
    end, current = np.array([0.0, 0.0, 2.0]), (0.8, 0.0, 0.0)
    sol = CableSolver().solve(TOP, end, current)
    assert sol.method == "multiple shooting"
    K = _folded_differences(lambda p: CableSolver().solve(TOP, p, current), end)
    assert np.abs(sol.stiffness - K).max() <= 1e-4 * np.abs(K).max(), (sol.stiffness, K)


def test_multiple_shooting_damping_matches_differences_of_whole_solves():
    """The damping of a folded cable (multiple shooting, relative drag), from the segments' forward
    sensitivities in the end velocity, against central differences of cold solves."""
    end, current, v = np.array([0.0, 0.0, 2.0]), (0.8, 0.0, 0.0), np.array([0.1, 0.05, -0.1])
    sol = CableSolver().solve(TOP, end, current, end_velocity=v)
    assert sol.method == "multiple shooting"
    C = _folded_differences(lambda u: CableSolver().solve(TOP, end, current, end_velocity=u), v)
    assert np.abs(C).max() > 0.1
    assert np.abs(sol.damping - C).max() <= 1e-4 * np.abs(C).max(), (sol.damping, C)


#: (length [m], wet weight [N/m], EA [N], end [m], current [m/s]): the vehicle end 2.4e-5 to 3.9e-3 L from
#: the top in 0.69-0.95 m/s (tests/cable_domain.py, regime "short"), the tether streamed into a hairpin. With the
#: multiple-shooting Jacobian from finite differences (condition up to 1e7 there, their error 1e-7 of an
#: entry) and the span widened across the current only, all of these ended in CableConvergenceError.
_HAIRPIN_CASES = [
    (60.0, -0.034, 100000.0, (0.0013748006869380878, -0.004144168946784638, -0.003991305549514695),
     (0.7881253997654093, -0.21941209414324683, 0.0035797958589465994)),
    (36.19676253446904, 0.1, 100000.0, (-0.007923265695870985, -0.0011573271067160885, -0.0003716817100173968),
     (-0.8512893110614218, -0.42588191928774893, -0.006933602373480722)),
    (61.13009029079591, 0.1, 100000.0, (-0.009209755913614283, -0.01244000373631532, -0.02220485573342508),
     (-0.4058138953359336, -0.7934428303709182, 0.051131413057250316)),
    (50.56369049587542, 0.1, 100000.0, (0.11694990591769659, 0.1598329166754664, -0.018503561932227314),
     (-0.3548646205398455, -0.6339907905263543, -0.04913835331553867)),
    (60.0, -0.034, 100000.0, (0.19648443429817097, 0.06174951503047642, -0.03905097577232801),
     (-0.7129864041474502, -0.23682060940063016, -0.03413953841329339)),
    (60.0, -0.034, 100000.0, (-0.014430316060582187, 0.01255220483759651, -0.045013338427203675),
     (-0.47789103214367173, 0.7938509138592437, -0.06477053111700949)),
    (60.0, -0.034, 100000.0, (-0.0006227352340965778, 0.001096042931347075, 0.0006973114675829342),
     (-0.5296097882554992, 0.4412143788086882, 0.01897403386497263)),
]
#: The configurations of the domain benchmark's short-span regime (seeds 0-4, 3,000 in all) that multiple shooting
#: could not solve with RK4: sinking tethers with the ends 0.3 mm to 8 cm apart in 0.6-0.9 m/s (length, w, EA, end,
#: current).
_RK4_ENDS_TOGETHER_CASES = [
    (36.42792101421203, 0.1, 0.0, (0.03162832235072233, 0.023519383086160126, -0.024667567259688123),
     (-0.44932564805491737, -0.6982692213671599, -0.06487032422074011)),
    (42.05466477680949, 0.1, 100000.0, (0.004891608937476886, 0.0039531690541809526, 0.0074397957175176),
     (0.6683505172684407, -0.42851299674744825, 0.03347416481702996)),
    (85.70906601595486, 0.1, 0.0, (0.0003114262703412654, -3.377558013868092e-05, -7.823498405516686e-05),
     (-0.07459919750319992, -0.6381467859788644, -0.054227868591367745)),
    (136.75312037013876, 0.1, 100000.0, (0.00019862881679359417, -0.0007547457281378559, 0.0016496120091386579),
     (0.30243899338301866, 0.6146638429875093, 0.038931548993301514)),
    (47.2583638230913, 0.1, 100000.0, (-0.04120692847203185, -0.0015143737004122903, -0.06996230526824063),
     (0.9189402085606663, 0.11976747743744309, 0.0535999936139628)),
]
#: Which of them multiple shooting solves depends on the discrete map. With the sixth-order scheme and its step rule on
#: the tension's change (a fold's tip resolved: TENSION_TURN_FACTOR; 2026-12-24) it solved nine of the twelve cold;
#: with the rule on the drag's sensitivity per unit tension (SENSITIVITY_TURN_FACTOR, 2026-12-24, later) seven, two
#: of them among the five that failed with RK4, and the limit of ends together answers the other five (a floor of that
#: rule at 1e-3 L instead of 1e-4 L lost another one: the set moves with any change of the steps at the tip). So the
#: hairpins multiple shooting solves ...
HAIRPINS = _HAIRPIN_CASES[:1] + _HAIRPIN_CASES[2:6] + [_RK4_ENDS_TOGETHER_CASES[i] for i in (0, 4)]
#: ... and the configurations where it fails and the limit answers (span/L 3.8e-6 to 2.3e-4).
ENDS_TOGETHER = [_RK4_ENDS_TOGETHER_CASES[2], _RK4_ENDS_TOGETHER_CASES[3], _HAIRPIN_CASES[6], _HAIRPIN_CASES[1],
                 _RK4_ENDS_TOGETHER_CASES[1]]
#: A fold with an independent reference: the ends 1.3e-3 L apart in 0.83 m/s (the first RK4 ends-together case).
FOLDED_REFERENCE_CASE = _RK4_ENDS_TOGETHER_CASES[0]
#: tests/folded_reference.py on it: its collocation at tol 1e-10 (residual 1e-10; at tol 1e-8 the same to 1e-15),
#: whose multiple-shooting polish does not converge there: (top force, end force) [N].
FOLDED_REFERENCE = ((-1.310250303952858, -2.0361790241692996, 0.2383947858426711),
                    (-1.313867316766532, -2.041800000066501, 0.23905288679661932))


def _without_multiple_shooting(monkeypatch):
    """Multiple shooting fails (cold and warm): the solver's last fallback, the limit of ends together, answers."""
    def fails(self, *args, **kwargs):
        raise cable.CableConvergenceError("multiple shooting disabled by the test")
    monkeypatch.setattr(CableSolver, "_multiple_shooting", fails)
    monkeypatch.setattr(CableSolver, "_warm_multiple_shooting", fails)


@pytest.mark.parametrize("length, w, EA, end, current", ENDS_TOGETHER)
def test_ends_together_where_multiple_shooting_fails_give_the_cable_folded_at_the_free_hanging_angle(
        length, w, EA, end, current):
    """The limit of a vanishing span, checked by what defines it (with the tests' own load function): both ends
    pulled by lam L / 2 along the direction t in which the load lies along the cable (f(t) = lam t, lam > 0), the
    shape two straight legs out and back along t, and an error estimate of 8 span/L of the force."""
    from cable_reference import _load
    params = CableParams(length=length, wet_weight=w, EA=EA, relative_drag=0)
    sol = CableSolver(params).solve(TOP, end, current)
    assert sol.method == "ends together"
    np.testing.assert_array_equal(sol.top_force, sol.end_force)
    cn = 0.5 * params.rho_water * params.diameter * params.cd_normal
    ct = 0.5 * params.rho_water * math.pi * params.diameter * params.cd_tangential
    t = sol.top_force / np.linalg.norm(sol.top_force)
    f = _load(t, np.array(current), w, cn, ct)
    lam = float(f @ t)
    assert lam > 0.0
    assert np.linalg.norm(f - lam * t) <= 1e-12 * np.linalg.norm(f)          # the load lies along the legs
    assert np.linalg.norm(sol.top_force) == pytest.approx(0.5 * lam * length, rel=1e-12)
    shape = sol.shape(5)
    np.testing.assert_allclose(shape[0], 0.0, atol=1e-12)                  # out to the tip and back to the end
    np.testing.assert_allclose(shape[4], end, atol=1e-12)
    tip = shape[2] - 0.5 * np.asarray(end)                                 # the share of the span removed
    stretch = 0.0 if EA == 0.0 else lam * length ** 2 / (8.0 * EA)     # the leg's tension falls linearly to 0
    assert np.linalg.norm(np.cross(tip, t)) <= 1e-12 * length
    assert tip @ t == pytest.approx(0.5 * length + stretch, rel=1e-12)
    span = np.linalg.norm(end)
    assert sol.error_estimate == pytest.approx(8.0 * span / length * max(sol.top_tension, w * length), rel=1e-12)
    assert not sol.stiffness.any()


def _folded_reference_error(sol):
    top, end_force = (np.array(v) for v in FOLDED_REFERENCE)
    return max(np.linalg.norm(sol.top_force - top), np.linalg.norm(sol.end_force - end_force))


def test_the_folded_limit_is_within_its_error_estimate_of_the_independent_reference(monkeypatch):
    """The limit on the fold with a reference (where multiple shooting now converges, so it is disabled here)."""
    _without_multiple_shooting(monkeypatch)
    length, w, EA, end, current = FOLDED_REFERENCE_CASE
    sol = CableSolver(CableParams(length=length, wet_weight=w, EA=EA, relative_drag=0)).solve(TOP, end, current)
    assert sol.method == "ends together"
    error = _folded_reference_error(sol)
    assert error <= sol.error_estimate, (error, sol.error_estimate)   # measured 1.3e-2 N against 3.7e-2 N
    assert error >= sol.error_estimate / 20.0                           # and the estimate is not absurdly loose


def test_multiple_shooting_on_a_fold_is_within_its_error_estimate_of_the_independent_reference():
    """On the same fold multiple shooting converges (since the sixth-order scheme and its rule on the tension's change,
    which resolves the tip): 3.2e-8 N off the reference (1.3e-8 of the force; issue 13's folded cables: 1e-6), its
    estimate 3.2e-8 N. Without the tension rule it converged 5.6e-3 N off, where halving estimated 9e-5 N and the
    quarter steps' solution was 7.6e-3 N away (the estimate measured that distance too until the sensitivity rule;
    over 130 multiple-shooting hairpins it is now 1.012 times the half steps', at most 2.02)."""
    length, w, EA, end, current = FOLDED_REFERENCE_CASE
    sol = CableSolver(CableParams(length=length, wet_weight=w, EA=EA, relative_drag=0)).solve(TOP, end, current)
    assert sol.method == "multiple shooting"
    error = _folded_reference_error(sol)
    assert error <= 1e-6 * np.linalg.norm(sol.top_force)
    assert 0.5 * error <= sol.error_estimate <= 2.0 * error, (error, sol.error_estimate)


@pytest.mark.parametrize("length, w, EA, end, current", HAIRPINS)
def test_ends_nearly_together_in_a_strong_current_converge(length, w, EA, end, current):
    """They converge, to the solver's own tolerance, with finite forces and error estimate. What this does
    not show: their accuracy. The tip of such a hairpin has a tension of 1e-3 to 0.1 N and turns within
    millimetres; neither tests/relative_drag_reference.py nor the equilibrium of the shape resolves it
    (the latter closes to 1e-3 - 6e-2 on these, as on a quarter of the configurations with ends within
    0.02 L that were solved before), and the error estimate reports 1e-7 to 1e-2 of the force."""
    params = CableParams(length=length, wet_weight=w, EA=EA, relative_drag=0)
    sol = CableSolver(params).solve(TOP, end, current)
    assert sol.method == "multiple shooting"
    assert sol.residual <= SolverSettings().position_tolerance
    assert np.all(np.isfinite(sol.end_force)) and np.all(np.isfinite(sol.top_force))
    assert math.isfinite(sol.error_estimate)



def test_a_warm_solve_follows_a_hairpin():
    """Ends 6 mm apart in 0.82 m/s, then the vehicle end 1 cm on: the warm solve converges on the segments, the force
    moves by 3.1e-4 of itself, and a cold solve of the moved point gives the same hairpin within their error estimates
    (measured 1.1e-9 N apart, estimates 4.3e-9 and 2.9e-9 N). With RK4 the cold solve of the point 1 cm on found no
    hairpin at all (the limit of ends together answered, within its estimate of 1.9e-3 N of the warm solution)."""
    length, w, EA, end, current = HAIRPINS[0]
    params = CableParams(length=length, wet_weight=w, EA=EA, relative_drag=0)
    solver = CableSolver(params)
    first = solver.solve(TOP, end, current)
    moved = np.add(end, (0.01, 0.0, 0.0))
    second = solver.solve(TOP, moved, current)
    assert second.method == "multiple shooting" and second.residual <= SolverSettings().position_tolerance
    assert np.linalg.norm(second.end_force - first.end_force) <= 1e-3 * np.linalg.norm(first.end_force)
    cold = CableSolver(params).solve(TOP, moved, current)
    assert max(np.linalg.norm(cold.end_force - second.end_force),
               np.linalg.norm(cold.top_force - second.top_force)) <= 2.0 * (cold.error_estimate + second.error_estimate)


def test_warm_solves_follow_a_dive_from_the_folded_start():
    """The vehicle dives from 2 m below the top to 40 m in 0.8 m/s, 0.2 m per solve, with the end drifting
    downstream: every warm solve converges, agrees with a cold solve of the same point within a few error
    estimates (another segmentation or single shooting: another discrete map), and once single shooting is
    well conditioned the solves are single shooting again."""
    current = (0.8, 0.0, 0.0)
    warm = CableSolver()
    methods = []
    for k in range(190):
        end = (0.1 * k, 0.0, 2.0 + 0.2 * k)
        sol = warm.solve(TOP, end, current)
        methods.append(sol.method)
        if k % 19 == 0:
            cold = CableSolver().solve(TOP, end, current)
            gap = max(np.linalg.norm(sol.end_force - cold.end_force), np.linalg.norm(sol.top_force - cold.top_force))
            assert gap <= 5.0 * max(sol.error_estimate, cold.error_estimate) + 1e-9, (k, sol.method, cold.method, gap)
    assert methods[0] == "multiple shooting" and methods[-1] == "shooting"
    assert methods.count("multiple shooting") < 190


def _count_searches(solver, monkeypatch):
    """A list that grows by one at each multiple-shooting search of ``solver`` (its _multiple_shooting wrapped)."""
    searched = []
    original = solver._multiple_shooting

    def counted(*args, **kwargs):
        searched.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(solver, "_multiple_shooting", counted)
    return searched


def test_while_the_ends_stay_together_the_next_solves_give_the_limit_without_searching_again(monkeypatch):
    """A docked vehicle moves a little with the ship: the solve after the limit gives the limit again, without the
    multiple-shooting attempts that failed (a second each), and in the same current without scanning for the
    free-hanging direction again (10 ms); once the ends are apart solving resumes cold."""
    length, w, EA, end, current = ENDS_TOGETHER[0]
    solver = CableSolver(CableParams(length=length, wet_weight=w, EA=EA, relative_drag=0))
    assert solver.solve(TOP, end, current).method == "ends together"
    searched = _count_searches(solver, monkeypatch)
    again = solver.solve(TOP, np.multiply(end, 3.0), (current[0], current[1] * 1.01, current[2]))
    assert again.method == "ends together" and not searched
    fresh = CableSolver(solver.params).solve(TOP, np.multiply(end, 3.0), (current[0], current[1] * 1.01, current[2]))
    np.testing.assert_array_equal(again.top_force, fresh.top_force)   # the same answer as a cold solve's
    scans = []
    monkeypatch.setattr(CableSolver, "_free_hanging", staticmethod(lambda prob: scans.append(1)))
    same_current = solver.solve(TOP, np.multiply(end, 2.0), (current[0], current[1] * 1.01, current[2]))
    assert same_current.method == "ends together" and not scans and not searched   # the direction kept, no scan
    np.testing.assert_array_equal(same_current.top_force, fresh.top_force)
    monkeypatch.undo()
    apart = solver.solve(TOP, (5.0, 0.0, 20.0), current)
    assert apart.method in ("shooting", "multiple shooting")


def test_past_the_end_of_a_hairpins_branch_the_error_names_it():
    """The main job docked at the top in 0.8 m/s with relative drag stops at 9.0 s (benchmarks/bench_docked.py): the
    vehicle 2.37 m (4e-2 L) downstream, beyond the limit of ends together, moving off at 0.096 m/s. Followed there by
    continuation in the end velocity, the hairpin's tip tension falls linearly towards zero (1.6e-2 N at 0.75 of that
    velocity, 2.8e-4 N at 0.99) and at 0.995 no equilibrium is found: the error says that the branch ended, with the
    tip's last tension, instead of only that multiple shooting failed."""
    params = CableParams(relative_drag=1)
    end, current = (2.374660557638342, 0.0, -0.06297373823337571), (0.8, 0.0, 0.0)
    velocity = np.array((0.09626789526303779, 0.0, 0.0013945974239453272))
    solver = CableSolver(params)
    tips = []
    for fraction in np.linspace(0.75, 0.99, 9):
        sol = solver.solve(TOP, end, current, end_velocity=tuple(fraction * velocity))
        assert sol.method == "multiple shooting"
        tips.append(float(np.linalg.norm(sol.tension_profile(20001), axis=1).min()))
    assert all(b < a for a, b in zip(tips, tips[1:]))                  # falling ...
    slope = (tips[0] - tips[-1]) / (0.99 - 0.75)
    assert tips[-1] / slope < 0.02                                       # ... to reach zero within 2 % more velocity
    with pytest.raises(cable.CableBranchEndError, match="tip carried"):
        solver.solve(TOP, end, current, end_velocity=tuple(0.995 * velocity))


@pytest.mark.parametrize("w, current", [(-0.034, (0.8, 0.0, 0.0)), (0.1, (0.5, 0.3, 0.0))])
def test_a_launch_from_the_cage_in_a_strong_current_runs_through(w, current):
    """The vehicle leaves the cage at the top, 2 cm down per solve: the first solves (ends within 2e-3 L = 0.12 m)
    give the limit of ends together, then multiple shooting takes over from a cold start, and no solve fails
    (measured over 200 solves, to 4 m, in three currents for each tether: the same)."""
    solver = CableSolver(CableParams(wet_weight=w, relative_drag=0))
    methods = [solver.solve(TOP, (0.0, 0.0, 0.02 * k), current).method for k in range(20)]
    assert methods[:7] == ["ends together"] * 7
    assert set(methods[7:]) <= {"multiple shooting", "shooting"}


#: The vehicle end jittering by millimetres per second at 2 - 4 cm from the top, relative drag (the default cable):
#: multiple shooting fails (5 of 100 such configurations at 1e-3 - 6e-3 m/s failed before the limit took the water
#: velocity at mid-length), and the limit is within its error estimate of solve_bvp's collocation of the same
#: equations (tests/relative_drag_reference.py, started from the limit's own shape): (end, current, end velocity,
#: what the collocation found: top force, end force [N]).
MOVING_TOGETHER = [
    ((0.0, 0.0, 0.04), (0.8, 0.0, 0.0), (0.0, 0.0, 0.003),
     (3.57526437, 0.0, -0.383317922), (3.57626189, 0.0, -0.394773796)),
    ((0.0, 0.0, 0.02), (0.8, 0.0, 0.0), (0.0, 0.0, 0.003),
     (3.58163474, 0.0, -0.38400282), (3.58201785, 0.0, -0.39540745)),
]


def _collocated(params, end, current, end_velocity, sol, tol=None):
    """solve_bvp's solution of the same boundary value problem from ``sol``'s shape: (top force, end force) [N], to
    ``tol`` (None: collocation_solution's default)."""
    from relative_drag_reference import COLLOCATION_GUESS_TOL, collocation_solution
    s = np.linspace(0.0, params.length, 4000)
    shape, tension = sol.profile(len(s))
    bvp = collocation_solution(params, TOP, end, current, (0.0, 0.0, 0.0), end_velocity,
                               tol=COLLOCATION_GUESS_TOL if tol is None else tol,
                               start=(s, np.vstack([tension.T, shape.T])), max_nodes=400_000)
    assert bvp.status == 0, bvp.message
    return bvp.y[:3, 0], -bvp.y[:3, -1]


@pytest.mark.parametrize("end, current, end_velocity, top_force, end_force", MOVING_TOGETHER)
def test_ends_together_with_relative_drag_while_the_end_moves_give_the_limit_in_the_water_velocity_at_mid_length(
        monkeypatch, end, current, end_velocity, top_force, end_force):
    """With relative drag the water velocity varies along the cable, V(s) = current - (s/L) v_end; the limit is taken
    in V(L/2), checked by its definition with the tests' own load function, and its error estimate grows by twice
    the spread |v_end| / |V(L/2)|. Against the collocation: 6.6e-3 and 1.1e-2 N off, estimates 4.6e-2 and 3.7e-2 N
    (the collocation was computed once, from the limit's shape; the values are pinned here). Multiple shooting is
    disabled (it fails there, but which hairpins it finds moves with the discrete map)."""
    from cable_reference import _load
    _without_multiple_shooting(monkeypatch)
    params = CableParams()
    assert params.relative_drag == 1
    sol = CableSolver(params).solve(TOP, end, current, end_velocity=end_velocity)
    assert sol.method == "ends together"
    tip = np.subtract(current, 0.5 * np.asarray(end_velocity))
    cn = 0.5 * params.rho_water * params.diameter * params.cd_normal
    ct = 0.5 * params.rho_water * math.pi * params.diameter * params.cd_tangential
    t = sol.top_force / np.linalg.norm(sol.top_force)
    f = _load(t, tip, params.wet_weight, cn, ct)
    lam = float(f @ t)
    assert lam > 0.0 and np.linalg.norm(f - lam * t) <= 1e-12 * np.linalg.norm(f)
    assert np.linalg.norm(sol.top_force) == pytest.approx(0.5 * lam * params.length, rel=1e-12)
    scale = max(sol.top_tension, abs(params.wet_weight) * params.length)
    spread = np.linalg.norm(end_velocity) / np.linalg.norm(tip)
    assert sol.error_estimate == pytest.approx(
        (8.0 * np.linalg.norm(end) / params.length + 2.0 * spread) * scale, rel=1e-12)
    error = max(np.linalg.norm(sol.top_force - top_force), np.linalg.norm(sol.end_force - end_force))
    assert error <= sol.error_estimate, (error, sol.error_estimate)


def test_with_relative_drag_the_limits_damping_is_the_derivative_of_its_end_force_in_the_end_velocity(monkeypatch):
    """The limit's force depends on the end velocity through the tip's water velocity V(L/2) = current - v_end / 2: its
    damping against central differences (1e-4 m/s) of whole solves that give the limit (held after the first),
    within 1e-7 of its largest entry (measured 9e-10). Resisting, like multiple shooting's nearby: diagonal -4.3,
    -2.2, -2.3 N s/m against -6.0, -3.9, -4.9 at 2 cm/s. (Multiple shooting disabled, as above.)"""
    _without_multiple_shooting(monkeypatch)
    end, current, velocity = MOVING_TOGETHER[0][:3]
    solver = CableSolver()
    sol = solver.solve(TOP, end, current, end_velocity=velocity)
    assert sol.method == "ends together"
    C = sol.damping
    differences = np.empty((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1e-4
        plus, minus = (solver.solve(TOP, end, current, end_velocity=tuple(np.add(velocity, sign * e).tolist()))
                       for sign in (1.0, -1.0))
        assert plus.method == minus.method == "ends together"
        differences[:, j] = (plus.end_force - minus.end_force) / 2e-4
    np.testing.assert_allclose(C, differences, rtol=0, atol=1e-7 * np.abs(C).max())
    assert np.all(np.diag(C) < 0.0)
    assert not CableSolver(CableParams(relative_drag=0)).solve(TOP, end, current).damping.any()


@pytest.mark.slow
@pytest.mark.parametrize("end, current, end_velocity, top_force, end_force", MOVING_TOGETHER)
def test_the_pinned_collocations_of_the_moving_ends_are_what_solve_bvp_finds(
        end, current, end_velocity, top_force, end_force):
    """The pinned references above, computed again (solve_bvp from the limit's shape; a few seconds each)."""
    params = CableParams()
    sol = CableSolver(params).solve(TOP, end, current, end_velocity=end_velocity)
    top, far = _collocated(params, end, current, end_velocity, sol)
    np.testing.assert_allclose(top, top_force, atol=1e-8)
    np.testing.assert_allclose(far, end_force, atol=1e-8)


def _docked_solve_and_its_collocation_error(method):
    """The default tether from the top to the docked tether point (-0.2, 0, -0.05) m in 0.5 m/s, solved by ``method``:
    (the solution, its force error against solve_bvp's collocation started from its shape [N])."""
    params = CableParams()
    end, current = (-0.2, 0.0, -0.05), (0.5, 0.0, 0.0)
    sol = CableSolver(params).solve(TOP, end, current)
    assert sol.method == method
    top, far = _collocated(params, end, current, (0.0, 0.0, 0.0), sol)
    return sol, max(np.linalg.norm(sol.top_force - top), np.linalg.norm(sol.end_force - far))


def test_the_default_tether_docked_at_the_top_multiple_shooting_within_its_estimate_of_the_collocation():
    """The vehicle docked at the cage: its tether point 0.2 m aft of and 5 cm above its origin, at the top (3.4e-3 L
    from it) in 0.5 m/s along the tether point's line. With RK4 multiple shooting failed there (and in 0.2 and 0.3
    m/s); since the sixth-order scheme's tension rule it converges, 1.9e-7 N off solve_bvp's collocation (started
    from its shape), its estimate 1.9e-7 N."""
    sol, error = _docked_solve_and_its_collocation_error("multiple shooting")
    assert 0.5 * error <= sol.error_estimate <= 2.0 * error, (error, sol.error_estimate)


def test_the_default_tether_docked_at_the_top_gives_the_limit_within_its_estimate_of_the_collocation(monkeypatch):
    """The same where multiple shooting fails (disabled here): the limit, within its estimate of solve_bvp's
    collocation (1.6e-2 N off, estimate 5.6e-2 N)."""
    _without_multiple_shooting(monkeypatch)
    sol, error = _docked_solve_and_its_collocation_error("ends together")
    assert error <= sol.error_estimate, (error, sol.error_estimate)
    assert error >= sol.error_estimate / 20.0


def test_after_a_failed_search_the_limit_holds_while_the_span_stays_within_half_again_of_it(monkeypatch):
    """Found where the search failed at 0.206 m (3.4e-3 L, beyond ENDS_TOGETHER_HOLD_FRACTION's 2e-3 L; multiple
    shooting disabled, as it converges there since the sixth-order scheme), the limit is given again without searching
    up to 1.5 times that span; beyond it the search resumes."""
    _without_multiple_shooting(monkeypatch)
    solver = CableSolver(CableParams())
    assert solver.solve(TOP, (-0.2, 0.0, -0.05), (0.5, 0.0, 0.0)).method == "ends together"
    searched = _count_searches(solver, monkeypatch)
    held = solver.solve(TOP, (-0.25, 0.0, -0.1), (0.5, 0.0, 0.0))       # 0.27 m
    assert held.method == "ends together" and not searched
    solver.solve(TOP, (-0.30, 0.0, -0.1), (0.5, 0.0, 0.0))              # 0.316 m > 1.5 x 0.206 m
    assert searched


def test_a_docked_vehicle_drifting_off_with_relative_drag_gets_the_limit_and_never_beyond_its_reach(monkeypatch):
    """Docked in 0.5 m/s with relative drag the autopilot lets the vehicle drift 1.06 m (1.8e-2 L) downstream, where the
    hairpin's quasi-static branch ends and multiple shooting finds none: the limit (its estimate 8 span/L + twice the
    spread of the water velocity, of the force scale). Held after a search failed further out, the limit is still
    not given beyond ENDS_TOGETHER_FRACTION L (1.8 m) without searching. (Since the sixth-order scheme multiple
    shooting converges at that point, estimate 4.9e-3 N; it is disabled here.)"""
    _without_multiple_shooting(monkeypatch)
    solver = CableSolver()
    end, current, velocity = (1.056177831775062, 0.0, -0.06262917884669736), (0.5, 0.0, 0.0), (0.0195739, 0.0, 0.0015171)
    sol = solver.solve(TOP, end, current, end_velocity=velocity)
    assert sol.method == "ends together"
    tip = np.subtract(current, 0.5 * np.asarray(velocity))
    scale = max(sol.top_tension, 0.034 * 60.0)
    assert sol.error_estimate == pytest.approx(
        (8.0 * np.linalg.norm(end) / 60.0 + 2.0 * np.linalg.norm(velocity) / np.linalg.norm(tip)) * scale, rel=1e-12)
    V, hanging, _ = solver._warm["together"]
    solver._warm = {"together": (V, hanging, 1.3)}    # as if the search had failed at 1.3 m: held up to 1.95 m ...
    searched = _count_searches(solver, monkeypatch)
    beyond = 1.01 * cable.ENDS_TOGETHER_FRACTION * 60.0   # ... but not beyond the reach
    with pytest.raises(cable.CableConvergenceError):       # (where the disabled multiple shooting is all there is)
        solver.solve(TOP, (beyond, 0.0, 0.0), current, end_velocity=velocity)
    assert searched


def test_the_free_hanging_direction_followed_from_the_last_is_the_one_the_scan_finds(monkeypatch):
    """A docked vehicle's velocity changes every step, and with relative drag so does the water velocity at the tip:
    the direction is then found next to the last one (a few dozen load evaluations instead of the scan's 720 and its
    bisections), and it is the scan's. Given a direction far from any root (the opposite one, whose lam < 0) the
    scan is made."""
    settings = SolverSettings()
    calls = []
    original = cable._Problem.load

    def counted(self, t, s=0.0):
        calls.append(1)
        return original(self, t, s)

    monkeypatch.setattr(cable._Problem, "load", counted)
    last = None
    for k in range(6):
        velocity = (0.8 + 0.002 * k, -0.001 * k, 0.003 * (k % 2))
        prob = cable._Problem(CableParams(), settings, (0.0, 0.0, 0.02), 60.0, velocity)
        calls.clear()
        scanned = CableSolver._free_hanging(prob)
        scan_calls = len(calls)
        if last is not None:
            calls.clear()
            followed = CableSolver._free_hanging(prob, near=last)
            assert len(calls) < scan_calls / 5
            np.testing.assert_allclose(followed[0], scanned[0], rtol=0, atol=1e-15)
            assert followed[1] == pytest.approx(scanned[1], rel=1e-14)
            opposite = CableSolver._free_hanging(prob, near=-scanned[0])
            np.testing.assert_allclose(opposite[0], scanned[0], rtol=0, atol=1e-15)
        last = scanned[0]


@pytest.mark.parametrize("w, current", [(-0.034, (0.8, 0.0, 0.0)), (0.1, (0.5, 0.3, 0.0))])
def test_a_vehicle_jittering_in_its_cage_with_relative_drag_is_solved_every_time(w, current):
    """The end 2-4 cm from the top, its velocity a random walk of 2 mm/s per solve (clipped to 1 cm/s), 40 solves
    with the default relative drag: none fails (before the limit took the water velocity at mid-length, 32 of 1,200
    such solves failed; benchmarks/bench_cable_domain.py --together prints the 1,200)."""
    rng = np.random.default_rng(5)
    solver = CableSolver(CableParams(wet_weight=w))
    velocity = np.zeros(3)
    for _ in range(40):
        velocity = np.clip(velocity + rng.normal(scale=2.0e-3, size=3), -0.01, 0.01)
        sol = solver.solve(TOP, tuple((np.array([0.0, 0.0, 0.03]) + velocity).tolist()), current,
                           end_velocity=tuple(velocity.tolist()))
        assert np.all(np.isfinite(sol.end_force)) and math.isfinite(sol.error_estimate)


#: A rising tether (the default, buoyant) in water running down faster than across, its ends 10.8 m apart on 123 m:
#: bench_cable_domain.py --vertical's third failure of seed 1 at the ratio 2, its inputs rounded as the benchmark
#: prints them. MoorDyn's lumped-mass line settles there (at rest after 1,700 s), solve_bvp's collocation started from
#: its shape converges (tol 1e-10, 16,070 nodes, smallest tension 0.037 N) to these forces, and the solver's multiple
#: shooting started from the collocation's shape converges to them (4e-10 of the force): the equilibrium exists and
#: the solver can hold it. Until the continuation from a widened span was given 96 segments (2026-12-24) its own
#: starts did not find it. Of seed 1's nine failures at that ratio this is the one with an equilibrium; in the other
#: eight MoorDyn's line is still moving after 3,000 s (bench_cable_domain.py ... --settle 8). MoorDyn's own rest is
#: not these forces (its top force 3.3, 2.1, 2.2 times theirs on 40, 80, 160 segments: the tip bends on about 5 cm,
#: far below its segments), but the collocation and 192-segment multiple shooting started from its 80-segment shape
#: converge to them too.
VERTICAL_GAP = dict(length=123.0, end=(0.78, 6.38, -8.66), current=(-0.023, -0.201, 0.363),
                    top_force=(-0.019607223720891995, -0.17135008556083875, 0.21724527147262274),
                    end_force=(-0.02246738325413841, -0.19634539278616614, 0.24893543541934493))


def _vertical_gap_scale(params):
    return max(float(np.linalg.norm(VERTICAL_GAP["top_force"])), abs(params.wet_weight) * VERTICAL_GAP["length"])


def test_a_rising_tether_in_water_running_down_finds_the_equilibrium_moordyn_settles_to():
    """Multiple shooting's continuation from a widened span, on 96 segments where 24 lose the tip (see
    cable.MULTIPLE_SHOOTING_CONTINUATION_SEGMENTS), converges to the collocation's forces."""
    params = CableParams(length=VERTICAL_GAP["length"], relative_drag=0)
    sol = CableSolver(params).solve(TOP, VERTICAL_GAP["end"], VERTICAL_GAP["current"])
    assert sol.method == "multiple shooting"
    scale = _vertical_gap_scale(params)
    assert np.linalg.norm(sol.top_force - VERTICAL_GAP["top_force"]) <= 1e-6 * scale
    assert np.linalg.norm(sol.end_force - VERTICAL_GAP["end_force"]) <= 1e-6 * scale


@pytest.mark.slow
def test_the_pinned_equilibrium_of_the_rising_tether_is_what_moordyn_and_collocation_find():
    """VERTICAL_GAP's forces computed again (MoorDyn settled, about 80 s; then solve_bvp from its shape), and the
    solver's multiple-shooting equations solved from the collocation's shape alone converging to them."""
    pytest.importorskip("moordyn")
    from folded_reference import collocation, moordyn_equilibrium
    params = CableParams(length=VERTICAL_GAP["length"], relative_drag=0)
    end, current = VERTICAL_GAP["end"], VERTICAL_GAP["current"]
    md = moordyn_equilibrium(params, TOP, end, current)
    fine = collocation(params, TOP, end, current, md["s"], np.vstack([md["T"].T, md["r"].T]))[-1]
    np.testing.assert_allclose(fine.top_tension, VERTICAL_GAP["top_force"], atol=1e-8)
    np.testing.assert_allclose(-fine.end_tension, VERTICAL_GAP["end_force"], atol=1e-8)
    T0 = multiple_shooting_from(params, end, current, fine.segment_start_tensions)
    assert T0 is not None
    assert np.linalg.norm(np.asarray(T0) - VERTICAL_GAP["top_force"]) <= 1e-6 * _vertical_gap_scale(params)
