"""Quasi-static 3-D umbilical cable: elastic catenary and shooting solver with current drag.

Self-contained physics core (standard library, numpy, scipy only; no FMI, no other tethersim
module): the FMU build bundles this file on its own.

Model (design.md section 1)
---------------------------
A flexible cable of unstretched length ``L`` joins the *top* end (ship or winch) to the *end*
(vehicle tether point). Lagrangian coordinate ``s`` in [0, L] is unstretched arc length measured
from the top. All vectors are in the earth frame NED (x north, y east, z down) [m, N].

``T(s)`` is the tension vector: the force that the part of the cable beyond ``s`` exerts on the
part before ``s``; it points along the tangent ``dr/ds``. With the load ``f`` per unit unstretched
length, static equilibrium and the constitutive law read (Irvine 1981, ch. 1; MoorDyn uses the
same Lagrangian loads)::

    dT/ds = -f(T/|T|),        dr/ds = (1 + |T|/EA) T/|T|        (EA = 0: inextensible)

    f(t) = w e_z + c_n |V_n| V_n + c_t |V.t| (V.t) t,    V_n = V - (V.t) t
    c_n = 0.5 rho d Cd_n,     c_t = 0.5 rho (pi d) Cd_t

with the uniform current ``V`` relative to the static cable and the unit tangent ``t``. The load
depends on the tangent direction only, so the tension equation is autonomous in ``T`` alone.

The force of the cable ON the top end is ``+T(0)`` and ON the vehicle end ``-T(L)``. The ends act
on the cable with the opposite forces, so the cable's equilibrium reads
``-top_force - end_force + W + D = 0`` (W = w L e_z total weight, D total drag).

Without current the load is the constant ``w e_z``, ``T`` is linear in ``s`` and the position has
the closed form of the elastic catenary (Irvine, Cable Structures, 1981, ch. 1, in
Lagrangian form; here written for any load direction, see :func:`_constant_load_position`).
The closed form is solved by Newton's method on the two unknown components of ``T(0)`` in the
plane of load and span (as ``ln H`` and the slope angle ``asinh(u0/H)``, ``H`` perpendicular to
the load, ``u0`` along it) with the analytic Jacobian.

With current the same problem is solved by shooting: unknown ``T(0)`` (3 components), integrate
to ``s = L``, Newton (finite-difference Jacobian, backtracking line search) on the miss of the
vehicle end. The integrator is built to be exact without current at any step count:

* ``T`` is advanced on ``dT/ds = -f`` with Butcher's seven-stage explicit Runge-Kutta scheme of
  order 6 (J. C. Butcher, J. Austral. Math. Soc. 4, 1964; the B6_* constants; classical RK4 until
  2026-12-24); with a constant load every stage is equal, so ``T`` is exact.
* the position increment over a step is the exact integral of ``dr/ds`` along the straight
  tension path ``T_a - F (s - s_a)`` with the step's mean load ``F`` (closed form), plus the
  scheme's quadrature of what its stages add, ``h sum b_i [g(Y_i) - g(T_a - c_i h F)]``, which
  vanishes identically for a constant load and gives sixth order with current.
* step lengths follow the tangent's turning rate ``kappa = |f_perp|/|T|`` and the sensitivity of
  the drag to the tangent direction (see :class:`SolverSettings`), capped at ``max_step_length``,
  so slack cables with a sharp bottom and cables nearly aligned with a strong current stay
  accurate; near the water velocity's direction, where the normal drag |V_n| V_n is not smooth,
  V_n may change over a step by a fraction of itself only (ALIGNED_TURN_FACTOR), and a step that
  carries V.t through zero (the kink of the tangential drag) is taken again to end there
  (KINK_MIN_FRACTION). The step rule depends only on the local state, so the result is a function of the
  inputs alone (no dependence on the warm-start history beyond the Newton tolerance).

Orientation: the problem is normalised once to "integrate from the start end to the far end";
the start is the top or, by reversing the span, the vehicle end. In strong currents the tension
equation is unstable in one direction of s (|dr(L)/dT(0)| reaches 1e4-1e5 m/N from the top for
end (35, 9, 25) m in a 0.4 m/s current, 25 m/N from the vehicle end), so a cold solve tries the
orientation with the smaller shooting Jacobian at the initial guess first, then the other.

Newton, warm start and stiffness: cold solves use full Newton with a forward-difference
Jacobian (3 extra integrations per iteration) from the catenary guess, falling back to the
other orientation and then to multiple shooting (below) when the miss is not within
position_tolerance after COLD_DIRECT_ITERATIONS iterations. At convergence of a cold solve the
Jacobians are recomputed from forward sensitivities (one tangent integration, _linearisation): they
give the stiffness ``K = d(end_force)/d(end) = -(dT(L)/dT(0)) (dr(L)/dT(0))^-1`` and the warm start.
A warm solve (same cable, length and current) predicts ``T(0) + J^-1 dD`` from the last solution (with
relative drag, once the linearisation was read, plus ``dT(0)/dv dv`` for a change of the end velocity),
then iterates with Broyden updates of ``J^-1`` (no sensitivities), refreshing the Jacobian only if
progress stalls; the solved move itself gives a secant update. Its stiffness is computed on first
access (one tangent integration), and its exact ``J^-1`` then replaces the Broyden estimate in the
warm start.

Convergence: ``|miss| <= position_tolerance`` and the next Newton correction of ``T(0)`` below
``force_tolerance * |T(0)|`` (default 1e-12) plus its round-off floor
``ROUNDOFF_MISS_FRACTION * L * |J^-1|`` (or, at the noise floor of the discrete map where no step
reduces the miss, below ``STALL_FORCE_FRACTION * |T(0)|``). That last correction is then applied
and verified by one more integration (kept if the miss does not grow), unless it is below the
round-off floor. Why: a solve that stops *before* its last correction returns a T(0) up to that
correction away from the discrete solution, on the side its start came from, so the same end
position solved after two different warm-start histories gave forces 1e-9 apart (the old
default); applied, the remaining error is the iteration's contraction (~1e-2) times the
correction, i.e. the round-off floor (the same positions after different histories now agree to
about 1e-13, see tests/test_cable.py). The returned forces are those of the last integration
(never an unverified extrapolation). No solution: ``InfeasibleCableError``; no convergence:
``CableConvergenceError`` with a reproducer (formatted only when raised); both are raised within
a bounded amount of work (iteration, line-search, integration and step limits).

Cost of a warm solve after a 1 cm move (benchmarks/bench_cable.py): the prediction misses by
~1e-5 m, each Broyden iteration contracts the miss by ~1e-3, so it takes 3 or 4 iterations
(about 4 integrations, the final correction included). With the C kernel an integration of ~60
steps costs ~17 us; the iteration itself runs on plain float tuples (numpy's ~1 us per call on
3-vectors would be most of the time), so the Python part is a few tens of microseconds.

Multiple shooting (the fallback): a cable that folds in the current (a slack cable streamed into a
hairpin, the vehicle near its top in a strong current, ends nearly together, the current along the
span) makes single shooting hopeless: through the fold the end miss is 1e4-1e5 m/N sensitive to T(0).
The cable is then cut into MULTIPLE_SHOOTING_SEGMENTS (12, then 24, then 48) equal segments, each
integrated from its own start tension by the same integrator (the kernel), and the start tensions are
solved together: continuity at the joints and the far end's position. Breaking the integration bounds
the growth of perturbations, so the Jacobian stays well conditioned. From rough starts (the catenary
under the load on a cable across the current, the shape a current streams a slack cable into; the
catenary under the weight; after a failed warm solve, the last solution's profile) MINPACK's hybrid
Powell method (scipy.optimize.root "hybr", a dogleg trust region: a plain Newton line search stalls
in local minima of the miss there) finds the solution, Newton then converges it like single shooting.
Its Jacobians are the exact derivatives of each segment's discrete map, from forward sensitivities
integrated beside it (:func:`_tangent`; the kernel has its port): near a fold their condition reaches
1e7, and finite differences, 1e-7 off an entry, left a Newton step with no descent. Ends so close
together that no start works are first moved MULTIPLE_SHOOTING_WIDENING L apart (across the current,
then across and down, then along it) and brought back by continuation, on 24 segments, and where all three
fail with the ends beyond ENDS_TOGETHER_FRACTION L, on 96 (MULTIPLE_SHOOTING_CONTINUATION_SEGMENTS). Warm solves
continue on the segments (Newton from the first-order prediction, else continuation in the span from the last solution)
and return to single shooting once it is well conditioned (MULTIPLE_SHOOTING_HANDBACK). The
forces then differ from single shooting's at the discretisation level (another discrete map);
solution.method says which.

Every solution carries an ``error_estimate`` [N] (Richardson: the same equations once more at half
the steps, chord-Newton from the solution; computed when read): on the reference cases it matches the
true error within a few per cent (tests/test_cable_domain.py).

Which hairpins multiple shooting finds depends on the discrete map: with the sixth-order scheme it solved
two of the five short-span configurations where it had failed with RK4 and failed on four of seven it had
solved (all are answered, by the limit below). The converged ones are not always the accurate discrete
solution: before the step rule on the tension's change, at 1.3e-3 L in 0.83 m/s it converged 5.6e-3 N off an
independent collocation while halving the steps estimated 9e-5 N (the quarter steps' solution, 7.6e-3 N away,
showed it, and the estimate measured that distance too until 2026-12-24 evening); with that rule it converges
3.2e-8 N off, estimate 3.2e-8 N.

Ends together: where multiple shooting fails with the ends within ENDS_TOGETHER_FRACTION (3e-2) L of each
other (a vehicle docked at its cage or TMS in a current: 5 of the 3,000 short-span configurations of seeds
0-4, 600 each; 87 of 400 with span/L 1e-5 - 2e-3), the solution is the limit of a vanishing span: the cable
folded in half, both legs straight at the free-hanging angle of the water velocity at mid-length
(CableSolver._ends_together, method "ends together"), with an error estimate of 8 span/L of the force
(measured: 0.23 - 5.8 span/L against accurate solutions at span/L 1e-3 - 3e-2). With relative drag and the
ends moving relative to each other (the vehicle jittering in its cage: 5 of 100 configurations failed at
1e-3 - 6e-3 m/s) the water velocity varies along the cable; the limit applies where it varies by at most
ENDS_TOGETHER_GRADIENT_FRACTION (10 %) of itself, its estimate grown by twice that fraction.

Known gaps (README; benchmarks/bench_cable_domain.py --together 400 --seed 2, where none fails now): ends
further apart than that can still end in ``CableConvergenceError`` (before the reach of 3e-2 L: 3 of 400 at
span/L 1e-3 - 3e-2 in 0.6-1 m/s; with relative drag a docked vehicle drifting beyond it, where the quasi-static
hairpin's branch ends), and so can ends together with relative drag while they move apart faster. With RK4,
hairpins whose tip tension falls to 1e-3 - 0.1 N converged but no independent check resolved their tip; since the
sixth-order scheme's rule on the tension's change two of them are checked (a fold at 1.3e-3 L: 3.2e-8 N off an
independent collocation; the default tether docked at the top in 0.5 m/s: 1.9e-7 N), the rest is not.
With relative drag the linear velocity profile streams slack cables into hairpins whose quasi-static
branch ends (the open-loop surge start past t = 3.9 s, the end at 0.78 m/s). Slack cables with a tension minimum
narrower than about 0.5 m, 6e-4 to 2e-3 off with RK4, are within 1e-8 now (tests/test_cable.py).

Optional compiled kernel: the shooting integration (:func:`_integrate`, which is nearly all the time
of a solve with current; with or without recording the step nodes for the shape; and with forward
sensitivities, :func:`_tangent`), and the Broyden iterations of a shooting solve around it
(:meth:`CableSolver._newton` while it has an inverse Jacobian: a warm solve is then one call), can run in
a C port, ``tethersim/cores/cable_kernel.c``,
written operation for operation in the order of the Python code and compiled without FMA
contraction or fast-math, so its results are bit-identical to the pure-Python path
(``tests/test_cable_kernel.py`` compares them with ==). It is found only beside this file, as
``KERNEL_FILENAME``, loaded by path with ctypes (so two FMUs or builds never share one), and used
when present, loadable and of this file's ``KERNEL_ABI``, unless the environment variable
``TETHERSIM_CABLE_KERNEL=0`` is set. Otherwise the pure-Python integrator runs: it is the reference
and the fallback. ``KERNEL`` is
the path of the loaded library or None; ``KERNEL_STATUS`` says why. ``python build_fmu.py`` (or
``tethersim build``) compiles it beside this file and into the UmbilicalCable FMU's resources/
(``tethersim/fmus/kernelbuild.py``); without a C compiler nothing changes but the speed.

Frames: everything here is NED (z down). The only z-up frame is MoorPy's, used by the tests and
the benchmark; the mapping is written in ``tests/cable_reference.py``.
"""

from __future__ import annotations

import copy
import ctypes
import math
import os
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "CableError",
    "CableParameterError",
    "InfeasibleCableError",
    "CableConvergenceError",
    "CableParams",
    "SolverSettings",
    "CableSolution",
    "CableSolver",
    "KERNEL",
    "KERNEL_STATUS",
    "KERNEL_FILENAME",
]

# ---------------------------------------------------------------------------------------------
# Named thresholds
# ---------------------------------------------------------------------------------------------
#: Inextensible cable (EA = 0): a static solution requires L > span * (1 + this). At the limit the
#: tension grows without bound (it scales like w L / sqrt(24 * margin) for a horizontal span), so
#: the solver refuses the last part of the range instead of returning a meaningless huge force.
INEXTENSIBLE_TAUT_MARGIN = 1.0e-6
#: A span whose part perpendicular to the load is below this fraction of L is treated as parallel
#: to the load (vertical span without current): the closed form then uses H = 0 exactly.
PARALLEL_SPAN_FRACTION = 1.0e-12
#: Forward finite-difference step of the shooting Jacobian, relative to |T(0)|.
FD_RELATIVE_STEP = 1.0e-7
#: Central finite-difference step of the Jacobians behind the stiffness and damping where the shooting map
#: has no derivative (CableSolver._central_linearisation; until 2026-12-23 everywhere), relative to |T(0)|.
#: The stiffness must not depend on the warm-start history beyond round-off (a co-simulation applies it
#: within each step, and two masters that solve in another order must agree): the same inputs after
#: another history give a T(0) that differs in the last bits, and the difference quotient amplifies the
#: integration's round-off by 1/step. Measured: K after two histories 3.5e-9 apart at 1e-7, 1.3e-10 at
#: 1e-6, while the truncation error stays below 1e-7 up to 1e-6 (against differences of whole solves).
#: A history that ends in the other orientation gives another discrete map: forces then differ at the
#: discretisation error (1e-6) and, with relative drag, K by up to 2e-3.
STIFFNESS_FD_RELATIVE_STEP = 1.0e-6
#: Tension floor [N] used only to keep divisions finite when |T| is exactly zero.
TENSION_FLOOR = 1.0e-300
#: Armijo constant and number of halvings of the backtracking line search.
LINE_SEARCH_ARMIJO = 1.0e-4
LINE_SEARCH_HALVINGS = 30
#: Halvings of the shooting line search (each costs a full integration).
SHOOTING_LINE_SEARCH_HALVINGS = 8
#: Shooting accepts a point whose miss is within position_tolerance when a fresh Newton step
#: cannot reduce it and that step is below this fraction of |T(0)| (noise floor of the map).
STALL_FORCE_FRACTION = 1.0e-6
#: Round-off floor of the shooting map's miss, relative to L: the integration's rounding errors
#: leave |r(L) - D| at 2e-16 to 1.7e-15 L (measured at converged solutions of the test cases, incl.
#: taut cables of EA up to 1e8 N), so a Newton correction below ROUNDOFF_MISS_FRACTION L |J^-1| is
#: noise: it is neither applied nor required to fall below force_tolerance |T(0)| (stiff, nearly
#: taut cables, where |J^-1| ~ EA/L, have a relative force floor above 1e-12).
ROUNDOFF_MISS_FRACTION = 1.0e-15
#: Where the linearisation will be read (CableSolver._newton's linearise), a Newton step within this many times the
#: convergence threshold (force_tolerance |T(0)| plus the round-off floor) is integrated as the tangent integration:
#: its point is then nearly always the solution (the next correction falls below the round-off floor). On
#: benchmarks/bench_cable.py's path the last step before convergence is 1.0 - 4.4 times the threshold, the one before
#: it 200 - 1,700 times.
FINAL_TRIAL_FACTOR = 10.0
#: The end of the message of a solve that every method failed. Where the current keeps the cable moving no static
#: equilibrium exists: of the 16 failures of bench_cable_domain.py --vertical 450 (seeds 1 and 2) let settle in MoorDyn,
#: 15 are still moving after 3,000 s (two of them once MoorDyn's time step was divided by 4: with the default its own
#: integration failed), and one rests only in lines too coarse for its hairpin's tip (40 and 80 segments, not 160).
NO_EQUILIBRIUM_HINT = ("no static equilibrium was found; where the current keeps the cable moving there is none, and "
                       "the dynamic cable LumpedMassCable.fmu models it")
#: A warm (Broyden) iteration that does not reduce the residual at least by this factor
#: triggers a fresh finite-difference Jacobian.
BROYDEN_MIN_REDUCTION = 0.5
#: Cold shooting: Newton iterations from the catenary guess to bring the miss within
#: position_tolerance before trying the other orientation and then multiple shooting. Once the miss is
#: within position_tolerance, the last iterations to the round-off floor are bounded by max_iterations.
COLD_DIRECT_ITERATIONS = 20
#: Warm shooting: Newton/Broyden iterations from the first-order prediction to bring the miss within
#: position_tolerance (it takes 1-4 in a smooth run) before following the last solution instead.
WARM_DIRECT_ITERATIONS = 10
#: First step of a continuation parameter (0 -> 1; doubled after each success, halved after a failure).
CONTINUATION_FIRST_STEP = 0.25
#: Smallest step of the continuation from the last solution to a warm solve's problem (when the direct
#: warm solve fails); each halving costs a few integrations, the budget max_integrations still bounds it.
WARM_CONTINUATION_MIN_STEP = 1.0 / 64.0
#: Newton iterations allowed per continuation stage to bring the miss within position_tolerance: a stage
#: starts next to its solution, so one that needs more is a stage too long (halved) or a lost branch.
STAGE_ITERATIONS = 12
#: Multiple shooting (the fallback of single shooting, see CableSolver._multiple_shooting): the segment
#: counts tried in turn; the hybrid method's relative step tolerance, its evaluation limit, the largest
#: weighted residual (relative to L) it may leave for the Newton polish, and the residual [L] it sees where a
#: segment exceeds max_steps. A solve whose single-shooting miss sensitivity |d r(L)/d T(0)| |T| / L is below
#: MULTIPLE_SHOOTING_HANDBACK hands the next (warm) solve back to single shooting.
MULTIPLE_SHOOTING_SEGMENTS = (12, 24, 48)
#: the segment counts of the continuation from a widened span (CableSolver._ms_span_continuation), in turn: the
#: second only where every widening failed with the first, and only for ends more than ENDS_TOGETHER_FRACTION L
#: apart (closer, the limit of ends together answers, and a docked vehicle's solves keep their cost). 96 added on
#: 2026-12-24 for a hairpin whose tip carries 0.037 N (a rising tether in water running down,
#: tests/test_cable_domain.py VERTICAL_GAP): on 24 segments every widening's Newton lost it at the tip, on 96 the
#: first ("across") follows it to the true span, 1.4e-9 of the force off solve_bvp's collocation
MULTIPLE_SHOOTING_CONTINUATION_SEGMENTS = (24, 96)
MULTIPLE_SHOOTING_XTOL = 1.0e-12
MULTIPLE_SHOOTING_MAX_EVALUATIONS = 400
MULTIPLE_SHOOTING_ITERATIONS = 25
MULTIPLE_SHOOTING_ACCEPT = 1.0e-4
MULTIPLE_SHOOTING_PENALTY = 1.0e3
MULTIPLE_SHOOTING_HANDBACK = 100.0
#: The budget max_integrations counts a tangent sweep (the multiple-shooting Jacobian from forward
#: sensitivities) as the 3 sweeps of the forward differences it replaced, and a single-shooting tangent
#: integration (the stiffness and damping) as 3 integrations. Its time: 79 us for up to 4 seeds against
#: 28 us for the plain integration of the default cable (2026-12-23; 150 us before the kernel's dual
#: numbers kept their broadcasts in registers); 6 seeds take one pass (of 8 lanes since 2026-12-24, of 6 since
#: later that day: 15 % less).
TANGENT_SWEEP_COST = 3
#: Ends together: multiple shooting starts with the ends this fraction of L apart.
MULTIPLE_SHOOTING_WIDENING = 0.05
#: ... in these directions, in turn (see CableSolver._ms_span_continuation). Of 6 configurations with the ends
#: 2e-5 to 1.3e-3 L apart in 0.7-1 m/s that failed before the exact Jacobians, "across" solved 2, "across and
#: down" 1 more and "along" 1 more.
#: Such hairpins can have several equilibria (two found 0.6 % apart in force): the first that converges is
#: returned.
MULTIPLE_SHOOTING_WIDENINGS = ("across", "across and down", "along")
#: Ends together (a vehicle docked at its cage or TMS in a current): where multiple shooting fails with the ends
#: within this fraction of L of each other, the solution is the limit of a vanishing span
#: (CableSolver._ends_together): the cable folded in half, both legs straight at the free-hanging angle. Its
#: hairpin tip, of the span's size, carries a tension that falls with the span (1e-4 N for 0.3 mm), which neither
#: this solver nor the independent references resolve below about 1e-3 L (solve_bvp exceeds 787,321 mesh nodes).
#: 3e-2 L: the default tether's point 0.2 m from the vehicle's origin, docked at the top, is 3.4e-3 L from it, where
#: multiple shooting fails in 0.2 - 0.5 m/s; and the autopilot, taking up the tether's pull, lets the docked vehicle
#: drift up to 1.7 m (2.8e-2 L) in 0.4 - 0.6 m/s, where with relative drag the hairpin's quasi-static branch ends. The
#: limit's error, at most 5.8 span/L on 1e-3 - 3e-2 L, is within its estimate of 8 span/L (24 % at 3e-2 L).
ENDS_TOGETHER_FRACTION = 3.0e-2
#: ... and the next solves give the limit again without searching (each failed search costs about a second, which a
#: docked vehicle would pay every step, its force jumping between two answers) while the ends stay within this
#: fraction of L, or within ENDS_TOGETHER_HOLD_GROWTH times the span at which the search failed; beyond, the search
#: resumes (cold) and the limit is its fallback again.
ENDS_TOGETHER_HOLD_FRACTION = 2.0e-3
ENDS_TOGETHER_HOLD_GROWTH = 1.5
#: ... its error estimate: this factor times span / L times the force scale max(|T(0)|, |w| L). Against the solver's
#: converged solutions at span/L 1e-3 - 3e-2 (249 configurations of the short-span regime whose own error estimate is
#: below 5 % of the difference) the limit is off by 0.23 - 5.8 times span / L (benchmarks/bench_cable_domain.py
#: --together 400 --seed 2).
ENDS_TOGETHER_ERROR_FACTOR = 8.0
#: ... with relative drag the water velocity differs along the cable, V(s) = V + s G, by |G| L between the ends (the
#: difference of the ends' velocities). The limit then takes the water velocity at mid-length, the tip's, where that
#: difference is at most this fraction of it (a vehicle docked at its cage, moving with the cage or jittering by
#: millimetres per second: in 0.1 m/s the docked hover's autopilot moves it by up to 6 mm/s); beyond it the fallback
#: does not apply.
ENDS_TOGETHER_GRADIENT_FRACTION = 0.1
#: ... and its error estimate gains this factor times that fraction |G| L / |V(L/2)| times the force scale. Against the
#: solver's converged solutions at span/L 1e-3 - 3e-2 with the ends' velocities differing by 3e-4 - 0.1 m/s (the
#: configurations whose own error estimate is below 5 % of the difference; benchmarks/bench_cable_domain.py
#: --together 400 --seed 2: 355 solutions) the limit is off by at most 8 span/L + 1.02 |G| L / |V(L/2)|.
ENDS_TOGETHER_GRADIENT_ERROR_FACTOR = 2.0
#: ... its damping (with relative drag) by central differences of the free-hanging direction in the tip's water
#: velocity, at this fraction of it.
ENDS_TOGETHER_VELOCITY_STEP = 1.0e-5
#: ... the free-hanging angle is found by a scan of this many angles in the plane of the current and the vertical,
#: then bisection of each sign change of the load's normal part; while the ends stay together and the water velocity
#: changes, from the last angle: bisection of a sign change within FREE_HANGING_TRACK [rad] of it (the bracket
#: doubled up to FREE_HANGING_TRACK_DOUBLINGS times), the scan only where none is found.
FREE_HANGING_SCAN = 720
FREE_HANGING_TRACK = 1.0e-3
FREE_HANGING_TRACK_DOUBLINGS = 10
#: Richardson's factor for an integrator of order 6: the error of the solution at step h is about
#: 64/63 of its difference from the solution at h/2.
RICHARDSON_SIXTH_ORDER = 64.0 / 63.0
#: The single-shooting estimate's chord-Newton steps on the refined map: at most this many, stopping once the
#: next step is below ESTIMATE_CONTRACTION of the first (the estimate needs two digits, not the round-off floor;
#: where the map is nearly linear that is the first step: two refined integrations in all).
ESTIMATE_ITERATIONS = 4
ESTIMATE_CONTRACTION = 1.0e-2
#: Initial guess: if the chord load (weight + drag on the straight chord) is below this fraction
#: of the weight, the weight alone is used for the guess catenary.
GUESS_MIN_LOAD_FRACTION = 1.0e-3
#: Newton iterations of the 2-D closed-form catenary solve.
CATENARY_MAX_ITERATIONS = 300
#: 2-D catenary Newton: converged when the step in (ln H, slope angle) is below this, or when the
#: miss is below CATENARY_RESIDUAL_FRACTION * L (round-off level); a miss below
#: CATENARY_STALL_FRACTION * L that no step can reduce is accepted as the round-off floor.
#: Steps are limited to CATENARY_MAX_LOG_STEP in ln H and CATENARY_MAX_ANGLE_STEP [rad].
CATENARY_STEP_TOLERANCE = 1.0e-14
CATENARY_RESIDUAL_FRACTION = 1.0e-15
CATENARY_STALL_FRACTION = 1.0e-11
CATENARY_MAX_LOG_STEP = 2.0
CATENARY_MAX_ANGLE_STEP = 1.0
#: The part of CableSolver._key that a warm start needs unchanged (parameters and settings).
KEY_MODEL = slice(3, None)
#: A solve that finds no equilibrium after one whose smallest tension was below this fraction of its largest names
#: the end of a hairpin's branch (CableBranchEndError): the vehicle docked in 0.8 m/s with relative drag, followed by
#: continuation in its end velocity, has its tip's tension fall linearly, 1.6e-2 N at 0.75 of the failing step's
#: velocity, 2.8e-4 N (8e-5 of the largest tension) at 0.99, zero at about 0.995, where multiple shooting stops
#: converging (tests/test_cable_domain.py); in the run itself the last solution's tip carried 2.6e-3 N (7.4e-4). It is
#: a hint, not a proof: hairpins that converge have tips of 7e-5 to 0.13 of their largest tension (median 1e-2, 72
#: multiple-shooting solutions at span/L 1e-4 - 3e-2), the slackest where the ends are nearly together, where the limit
#: of ends together answers instead of an error.
BRANCH_END_TENSION_FRACTION = 1.0e-3
#: The warm start keeps the last WARM_HISTORY single-shooting solves of a cable along its path (span, T(0), water
#: gradient) to extrapolate the next one, cubically from 4, quadratically from 3 (CableSolver._warm_guess; below 3 it
#: predicts to first order). On a 0.5 m circle of 1 cm moves the cubic prediction misses by 1-3e-8 m where the
#: quadratic one missed by 7e-7 m: 3.46 integrations per warm solve instead of 3.82 (benchmarks/bench_cable.py).
WARM_HISTORY = 4
#: The seeds of _linearisation are kept for this many (length, orientation) pairs of a solver (then renewed).
LINEARISATION_SEEDS_KEPT = 16
#: Central finite-difference step [m/s] of the end velocity for the damping d(end_force)/d(end velocity), where
#: the map has no derivative (CableSolver._central_linearisation).
#: Not larger: with relative drag the step sequence moves with the velocity (the step that ends where |V|
#: is smallest), and at 1e-5 m/s the damping is 2e-3 off differences of whole solves (1e-4 at 1e-6).
VELOCITY_FD_STEP = 1.0e-6
#: Step rule with a water velocity that varies along the cable (relative drag): over a step |V + s G| may
#: change by this fraction of itself (h <= this |V| / |G|, but not below VELOCITY_STEP_FLOOR L), and a
#: step ends where |V| is smallest. Where V passes through zero the drag |V_n| V_n has a kink in its
#: second derivative that costs the scheme its order; measured against an independent DOP853 reference
#: (tests/test_cable_relative_reference.py) RK4's default settings gave 1.1e-4 without these rules. 0.05 for
#: RK4; the sixth-order scheme is as accurate at 0.1 (2.30e-8 against 2.32e-8 worst on those cases).
VELOCITY_CHANGE_PER_STEP = 0.1
VELOCITY_STEP_FLOOR = 1.0e-3
#: ... and no step is longer than this fraction of L (1.25 m for L = 60 m). With RK4: steps of 4-7 m (which
#: the turning rule allows on nearly straight parts) left errors of up to 1.5e-5 of the force against that
#: reference, at most L/64 1.3e-6, at most L/96 4.9e-7 (benchmarks/bench_relative_drag.py). With the
#: sixth-order scheme (and the gradient in the alignment rule): L/96 5.1e-9, L/48 2.3e-8, L/32 1.45e-7.
GRADED_STEP_FRACTION = 1.0 / 48.0
#: The integrator's scheme: J. C. Butcher's explicit seven-stage Runge-Kutta method of order 6 (J. Austral. Math.
#: Soc. 4 (1964) 179-194; the tableau of Butcher, Numerical Methods for Ordinary Differential Equations, 2008,
#: section 324): nodes c = (0, 1/3, 2/3, 1/3, 1/2, 1/2, 1), the stage coefficients A and the weights
#: b = (11/120, 0, 27/40, 27/40, -4/15, -4/15, 11/120). In place of classical RK4 since 2026-12-24: at about the
#: same load evaluations per integration it is 8e-9 - 1.6e-7 off the independent reference where RK4 was
#: 6.6e-7 - 3.5e-6 (benchmarks/bench_integrator_order.py).
B6_C13, B6_C23 = 1.0 / 3.0, 2.0 / 3.0
B6_A21 = 1.0 / 3.0
B6_A32 = 2.0 / 3.0
B6_A41, B6_A42, B6_A43 = 1.0 / 12.0, 1.0 / 3.0, -1.0 / 12.0
B6_A51, B6_A52, B6_A53, B6_A54 = -1.0 / 16.0, 9.0 / 8.0, -3.0 / 16.0, -3.0 / 8.0
B6_A62, B6_A63, B6_A64, B6_A65 = 9.0 / 8.0, -3.0 / 8.0, -3.0 / 4.0, 1.0 / 2.0
B6_A71, B6_A72, B6_A73, B6_A74, B6_A76 = 9.0 / 44.0, -9.0 / 11.0, 63.0 / 44.0, 18.0 / 11.0, -16.0 / 11.0
B6_B1, B6_B3, B6_B5 = 11.0 / 120.0, 27.0 / 40.0, -4.0 / 15.0
#: ... stages 2-7 as the dual integrator (_tangent_python) sums them: (stage, its (j, A_ij) with A_ij != 0 in the order
#: summed, the index of its node in (1/3, 2/3, 1/2, 1), where its water velocity is taken)
B6_STAGES = ((2, ((1, B6_A21),), 0), (3, ((2, B6_A32),), 1), (4, ((1, B6_A41), (2, B6_A42), (3, B6_A43)), 0),
             (5, ((1, B6_A51), (2, B6_A52), (3, B6_A53), (4, B6_A54)), 2),
             (6, ((2, B6_A62), (3, B6_A63), (4, B6_A64), (5, B6_A65)), 2),
             (7, ((1, B6_A71), (2, B6_A72), (3, B6_A73), (4, B6_A74), (6, B6_A76)), 3))
#: The step rule near the water velocity's direction: the normal drag |V_n| V_n is not smooth where V_n -> 0, and
#: the load-sensitivity rule takes long steps there (it falls with |V_n|), so a step also turns the tangent by at
#: most ALIGNED_TURN_FACTOR turn_per_step times |V_n|/|V| (the sine of its angle to the water); with relative drag
#: V_n also turns with the water's gradient G: over a step |dV_n| <= (kappa |V| + |G|) h <= ALIGNED_TURN_FACTOR
#: turn_per_step |V_n|. |V_n| is floored at ALIGNED_FLOOR times the fastest water along the cable (a straight cable
#: exactly in line with the current; water slowing to rest at an end, where the floor of the local |V| would shrink
#: the steps geometrically). Without the rule the sixth-order scheme was worse than RK4 on a cable whose tangent
#: passes within 0.4 degrees of the current (4.6e-6 against 3.5e-6); without G in it the taut cable of
#: tests/test_cable_relative_reference.py whose tangent passes within 1 degree of the water was 1.1e-6 off at the
#: L/48 steps (4.7e-10 with it).
ALIGNED_TURN_FACTOR = 2.5
ALIGNED_FLOOR = 1.0e-3
#: Where the load lies along the tangent the turning rate is small though the tension falls to a fraction of itself
#: within a step (a fold's tip, where it reverses), so a step also changes the tension by at most TENSION_TURN_FACTOR
#: turn_per_step of |T| (h <= 0.5 |T| / |f| at the default 0.4): the folded reference cases of
#: tests/test_cable_folded.py were up to 1.9e-6 off without it, 9.1e-8 with it; the uniform-current cases of
#: benchmarks/bench_integrator_order.py (|T| / |f| of 5 - 20 m) 12 % more steps, 1.4e-8 instead of 3.4e-8.
TENSION_TURN_FACTOR = 1.25
#: ... but a step is not shortened by that rule below this fraction of L (a straight cable whose tension passes
#: through zero, a vertical one with the current along it, would otherwise take ever shorter steps towards the zero).
TENSION_STEP_FLOOR = 1.0e-4
#: The drag's sensitivity to the tangent per unit tension, lambda = dfdt / |T| [1/m], is the rate at which the tension
#: equations couple their components (the norm of their Jacobian): a step also keeps lambda h below
#: SENSITIVITY_TURN_FACTOR turn_per_step (h <= 2 |T| / dfdt at the default 0.4). The load-sensitivity rule bounds the
#: load's change along the solution only (it falls with the turning rate); on a slack cable in a strong current, whose
#: tension is low and whose tangent barely turns, it allowed lambda h of 1.3, and the sixth-order scheme lost its
#: order there: the worst of 20 configurations per regime of benchmarks/bench_cable_domain.py (seed 2) was 6.4e-7 of
#: the force along the current and 1.2e-7 in a short span, 3.8e-8 and 1.2e-8 with the rule, at 9 % (ordinary) to
#: 16 % (short span) more steps (tests/test_cable_domain.py LOW_TENSION_CASES). Like the tension rule it does not
#: shorten a step below TENSION_STEP_FLOOR L (lambda grows without bound where the tension passes through zero: the
#: vertical cable with the current along it otherwise ran into max_steps).
SENSITIVITY_TURN_FACTOR = 5.0
#: A step that carries V.t through zero (the tangential drag |V.t| V.t has a kink in its second derivative there)
#: is taken again, once, ending at the secant estimate of that point, unless that is below this fraction of it.
KINK_MIN_FRACTION = 1.0e-6
#: Optional compiled integrator (see the module docstring): file name beside this module, the ABI
#: version it must report (bumped with every change of what it ports: _integrate, _constant_load_position,
#: _tangent_python, CableSolver._newton's Broyden iterations; in cable_kernel.c too), and the environment
#: variable that disables it when set to "0".
KERNEL_FILENAME = "tethersim_cable_kernel.so"
KERNEL_ABI = 14
KERNEL_ENVIRONMENT_VARIABLE = "TETHERSIM_CABLE_KERNEL"
#: max_steps above this (C long long range) runs the pure-Python integrator.
KERNEL_MAX_STEPS = 2 ** 62


# ---------------------------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------------------------
class CableError(Exception):
    """Base class of all cable errors."""


class CableParameterError(CableError, ValueError):
    """Bad, non-physical or non-finite parameter or input."""


class InfeasibleCableError(CableError):
    """No static solution exists (inextensible cable not longer than its span)."""


class CableConvergenceError(CableError):
    """No convergence within the iteration limit; the message holds a reproducer."""


class CableBranchEndError(CableConvergenceError):
    """No equilibrium found next to the last one, whose hairpin's tip carried almost no tension: likely the end of the
    hairpin's branch of quasi-static equilibria, which ends where the tip's tension reaches zero (past it the tip would
    carry compression; the real cable moves, which the lumped-mass cable models). Likely, not proven: the last
    solution's tension is all the solve knows of the trend (BRANCH_END_TENSION_FRACTION)."""


def _check_finite_range(name, value, low=None, high=None, low_open=False):
    """Raise CableParameterError unless ``value`` is a finite float in the given range."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise CableParameterError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise CableParameterError(f"{name} must be finite, got {v!r}")
    if low is not None and (v < low or (low_open and v == low)):
        bracket = "(" if low_open else "["
        upper = "inf)" if high is None else f"{high}]"
        raise CableParameterError(f"{name} = {v!r} is outside the allowed range {bracket}{low}, {upper}")
    if high is not None and v > high:
        raise CableParameterError(f"{name} = {v!r} is above the allowed maximum {high}")
    return v


# ---------------------------------------------------------------------------------------------
# Parameters and settings
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CableParams:
    """Physical parameters of the umbilical (scalar fields = FMU parameter names).

    length        [m]     unstretched deployed length L, > 0. 60 m: a small-ROV umbilical of the
                          size used in the paper's hovering study (Ocean Eng. 2017) and typical
                          of BlueROV2 tethers (sold in 25-300 m lengths).
    diameter      [m]     hydrodynamic diameter d, >= 0. 7.6 mm: Blue Robotics "Fathom slim"
                          ROV tether datasheet (7.6 mm nominal OD).
    wet_weight    [N/m]   weight in water per unit unstretched length, positive sinks, != 0.
                          -0.034 N/m: the Fathom slim ROV tether in sea water, from its datasheet
                          (43 g/m in air, 7.6 mm OD): (0.043 - 1025 pi 0.0076^2 / 4) 9.81 =
                          -0.034 N/m, slightly buoyant. With its top at the surface such a tether
                          floats up where the current is weak (the solution then rises above the
                          top end: the FMU warns, the model has no water surface).
    EA            [N]     axial stiffness, >= 0; 0 means inextensible. 1.0e5 N: order of a
                          Kevlar-strength-member tether of this size (E ~ 70 GPa on ~1.5 mm^2).
    cd_normal     [-]     normal drag coefficient on d, >= 0. 1.2: circular cylinder at
                          subcritical Reynolds number (Hoerner 1965; MoorDyn's usual Cdn).
    cd_tangential [-]     tangential drag coefficient on the perimeter pi d, >= 0. 0.015: the
                          skin-friction value used for cables in MoorDyn examples (CdAx).
    rho_water     [kg/m3] water density, > 0. 1025: sea water.
    relative_drag [-]     1: the drag takes the water velocity relative to the moving cable,
                          V(s) = V_c - v(s) with v(s) = v_top + (s/L)(v_end - v_top) (the end
                          velocities given to solve()); 0: the paper's model, the current alone
                          as if the cable were at rest (velocities ignored). Default 1.
    """

    length: float = 60.0
    diameter: float = 0.0076
    wet_weight: float = -0.034
    EA: float = 1.0e5
    cd_normal: float = 1.2
    cd_tangential: float = 0.015
    rho_water: float = 1025.0
    relative_drag: int = 1

    def __post_init__(self):
        _check_finite_range("length", self.length, 0.0, low_open=True)
        _check_finite_range("diameter", self.diameter, 0.0)
        w = _check_finite_range("wet_weight", self.wet_weight)
        if w == 0.0:
            raise CableParameterError(
                "wet_weight = 0.0 is not allowed (range: any finite value != 0); model a neutrally "
                "buoyant cable with a small positive or negative value")
        _check_finite_range("EA", self.EA, 0.0)
        _check_finite_range("cd_normal", self.cd_normal, 0.0)
        _check_finite_range("cd_tangential", self.cd_tangential, 0.0)
        _check_finite_range("rho_water", self.rho_water, 0.0, low_open=True)
        if self.relative_drag not in (0, 1):
            raise CableParameterError(f"relative_drag = {self.relative_drag!r} is not allowed (0 or 1)")

    @property
    def quasi_static_speed(self) -> float:
        """[m/s] The speed of the cable's own motion (end relative to top) up to which the quasi-static
        model holds: u* = sqrt(|w| / c_n), c_n = 0.5 rho d Cd_n, where the drag from that motion equals
        the wet weight (inf without normal drag). Below it the weight and the current shape the cable and
        its motion is a correction; above it the motion decides the shape, which a cable with inertia
        reaches only after a transient (0.146 m/s for the default cable). It is a scale, not a cliff
        (benchmarks/bench_relative_vs_lumped.py, end moving with the top fixed, against the lumped-mass
        cable): at v = u* the end force is 5-10 % off along the current and 11-25 % across or down with
        relative drag (20-67 % without), growing about as v / u*; the linear profile of relative_drag =
        1 streams a slack cable into hairpins whose quasi-static branch ends near 5-9 u* (the open-loop surge
        stops at t = 3.9 s, end at 0.78 m/s; the heave, which stopped at 1.4 s before multiple shooting,
        runs through). There the lumped-mass
        cable (LumpedMassCable) is the model."""
        cn = 0.5 * self.rho_water * self.diameter * self.cd_normal
        return math.inf if cn == 0.0 else math.sqrt(abs(self.wet_weight) / cn)


@dataclass(frozen=True)
class SolverSettings:
    """Numerical settings of :class:`CableSolver` (scalar fields = FMU parameter names).

    position_tolerance [m]   largest accepted miss of the vehicle end, > 0.
    force_tolerance    [-]   convergence when the next Newton correction of T(0) is below this
                             fraction of |T(0)| (or at the round-off floor); that correction is
                             then applied and verified, so the force is accurate to far less
                             than this w.r.t. the discrete equations, > 0. 1e-12: converges
                             to the round-off floor, independent of the warm-start history
                             (tests/test_cable.py measures the figure).
    max_iterations     [-]   Newton iterations per solve before CableConvergenceError, >= 1.
    max_step_length    [m]   largest integration step of the shooting method, > 0.
    turn_per_step      [rad] target turning of the tangent per step, in (0, 1] (near the water
                             velocity's direction less: ALIGNED_TURN_FACTOR).
    load_change_per_step [-] target change of the load over a step relative to |T| (bound
                             |df/dt| kappa h^2 / |T|, with |df/dt| <= |V| (2 c_n |V_n| + 3 c_t |V.t|)),
                             in (0, 1]. The step is h = 1/(1/max_step_length + kappa/turn +
                             sqrt(|df/dt| kappa / (|T| load_change))), kappa = |f_perp|/|T|.
                             Defaults (for the sixth-order scheme, 2026-12-24): at most 3.4e-8
                             relative force error on the uniform-current cases of
                             benchmarks/bench_integrator_order.py (2.5e-8 with a sinking
                             tether), 2.3e-8 on tests/test_cable_relative_reference.py; 37 - 60
                             steps (7 load evaluations each) for L = 60 m.
    max_steps          [-]   integration steps per shooting pass before CableConvergenceError.
    max_integrations   [-]   shooting integrations per solve (Newton, line search, finite
                             differences, continuation) before CableConvergenceError: with
                             max_steps this bounds the work of any solve, so a hopeless case
                             fails in well under a second instead of hanging.
    force_shooting     [-]   1: use the shooting method also without current (tests); 0: the
                             closed form is used when the current is zero.
    """

    position_tolerance: float = 1.0e-6
    force_tolerance: float = 1.0e-12
    max_iterations: int = 50
    max_step_length: float = 6.0
    turn_per_step: float = 0.4
    load_change_per_step: float = 4.0e-2
    max_steps: int = 2000
    max_integrations: int = 1500
    force_shooting: int = 0

    def __post_init__(self):
        _check_finite_range("position_tolerance", self.position_tolerance, 0.0, low_open=True)
        _check_finite_range("force_tolerance", self.force_tolerance, 0.0, low_open=True)
        _check_finite_range("max_iterations", self.max_iterations, 1.0)
        _check_finite_range("max_step_length", self.max_step_length, 0.0, low_open=True)
        _check_finite_range("turn_per_step", self.turn_per_step, 0.0, high=1.0, low_open=True)
        _check_finite_range("load_change_per_step", self.load_change_per_step, 0.0, high=1.0, low_open=True)
        _check_finite_range("max_steps", self.max_steps, 1.0)
        _check_finite_range("max_integrations", self.max_integrations, 1.0)
        _check_finite_range("force_shooting", self.force_shooting, 0.0, high=1.0)


# ---------------------------------------------------------------------------------------------
# The normalised problem
# ---------------------------------------------------------------------------------------------
class _Problem:
    """One solve, normalised: span D = end - top [m, NED], length L [m], the water velocity
    relative to the cable V + s G [m/s, NED] (V at s = 0, G [1/s] its constant gradient along s),
    and the load constants. Always integrated from the start (s = 0) to the far end (s = L).
    Not changed once built: :meth:`replaced` makes a variant (the kernel's packed copy of the
    constants is built once per problem)."""

    __slots__ = ("D", "L", "Ls", "V", "G", "top_water", "w", "cn", "ct", "iEA", "h_max", "turn", "load_change",
                 "max_steps", "_packed")

    def replaced(self, **changes):
        """A copy with the given fields (D, L, V, G, h_max, Ls, ...) changed. A new L is also the new
        length scale Ls of the graded step rules unless Ls is given (a segment of the cable keeps the
        whole cable's, so that it takes the steps the whole cable would)."""
        other = _Problem.__new__(_Problem)
        for name in _Problem.__slots__:
            setattr(other, name, getattr(self, name))
        if "L" in changes and "Ls" not in changes:
            changes = dict(changes, Ls=changes["L"])
        for name, value in changes.items():
            setattr(other, name, value)
        other._packed = None
        return other

    def kernel_problem(self):
        """The constants as the kernel's problem array (P_* layout of cable_kernel.c), built once."""
        if self._packed is None:
            Vx, Vy, Vz = self.V
            Gx, Gy, Gz = self.G
            self._packed = _KernelProblem(self.L, self.w, self.cn, self.ct, self.iEA, Vx, Vy, Vz, self.h_max,
                                          self.turn, self.load_change, Gx, Gy, Gz, self.Ls)
        return self._packed

    def __init__(self, params, settings, span, length, current, gradient=(0.0, 0.0, 0.0)):
        self.D = span
        self.L = self.Ls = length
        self.V = current
        self.G = gradient
        #: (V, G) as built, seen from the top: kept by replaced() unless given (so _oriented's reversed problem
        #: still has the top's exact values, which the warm start compares; see _warm_guess)
        self.top_water = (current, gradient)
        self.w = float(params.wet_weight)
        self.cn = 0.5 * params.rho_water * params.diameter * params.cd_normal
        self.ct = 0.5 * params.rho_water * math.pi * params.diameter * params.cd_tangential
        self.iEA = 0.0 if params.EA == 0.0 else 1.0 / params.EA
        self.h_max = float(settings.max_step_length)
        self.turn = float(settings.turn_per_step)
        self.load_change = float(settings.load_change_per_step)
        self.max_steps = int(settings.max_steps)
        self._packed = None

    def load(self, t, s=0.0):
        """Load per unit unstretched length [N/m, NED] for the unit tangent t (3 floats) at s [m]."""
        tx, ty, tz = t
        Vx, Vy, Vz = _add_scaled(self.V, s, self.G)
        vt = Vx * tx + Vy * ty + Vz * tz
        nx, ny, nz = Vx - vt * tx, Vy - vt * ty, Vz - vt * tz
        an = self.cn * math.sqrt(nx * nx + ny * ny + nz * nz)
        at = self.ct * abs(vt) * vt
        return (an * nx + at * tx, an * ny + at * ty, self.w + an * nz + at * tz)


# ---------------------------------------------------------------------------------------------
# Constant-load segment: the elastic catenary in any orientation
# ---------------------------------------------------------------------------------------------
def _constant_load_position(Tx, Ty, Tz, Fx, Fy, Fz, h, iEA):
    """Exact displacement over a segment of unstretched length h [m] whose tension is
    T(s) = T_a - F s (constant load F [N/m]); T_a = (Tx, Ty, Tz) [N]; iEA = 1/EA [1/N].

    In the frame of the load (unit e along F, P = part of T_a perpendicular to F, p = |P|,
    u = T.e, u1 = u0 - |F| h) the elastic catenary (Irvine 1981, ch. 1, Lagrangian form) reads
        r(h) = P (asinh(u0/p) - asinh(u1/p)) / |F| + e (|T_a| - |T_b|) / |F| + (T_a h - F h^2/2)/EA.
    Written with log1p and the identity |T_a| - |T_b| = |F| h (u0 + u1)/(|T_a| + |T_b|) so that it
    stays accurate for short segments, small loads and p -> 0.
    Returns (dx, dy, dz) [m].
    """
    fn = math.sqrt(Fx * Fx + Fy * Fy + Fz * Fz)
    if fn < TENSION_FLOOR:
        ex, ey, ez, fn = 0.0, 0.0, 1.0, TENSION_FLOOR
    else:
        ex, ey, ez = Fx / fn, Fy / fn, Fz / fn
    u0 = Tx * ex + Ty * ey + Tz * ez
    Px, Py, Pz = Tx - u0 * ex, Ty - u0 * ey, Tz - u0 * ez
    p2 = Px * Px + Py * Py + Pz * Pz
    u1 = u0 - fn * h
    n0 = math.sqrt(p2 + u0 * u0)
    n1 = math.sqrt(p2 + u1 * u1)
    q = (u0 + u1) / (n0 + n1) if n0 + n1 > 0.0 else 0.0
    if p2 == 0.0:
        a = 0.0  # P = 0: the term it multiplies vanishes (straight or folded on the load line)
    elif u0 >= 0.0 and u1 >= 0.0:
        a = math.log1p(fn * h * (1.0 + q) / (u1 + n1)) / fn
    elif u0 <= 0.0 and u1 <= 0.0:
        a = math.log1p(fn * h * (1.0 - q) / (n0 - u0)) / fn
    else:
        p = math.sqrt(p2)
        a = (math.asinh(u0 / p) - math.asinh(u1 / p)) / fn
    b = h * q
    e = h * iEA
    hh = 0.5 * h
    return (Px * a + ex * b + e * (Tx - Fx * hh),
            Py * a + ey * b + e * (Ty - Fy * hh),
            Pz * a + ez * b + e * (Tz - Fz * hh))


def _catenary_2d(H, u0, f, L, iEA):
    """Elastic catenary in its own plane (load of magnitude f [N/m] along +Z, from s = 0).

    H [N] >= 0 tension component perpendicular to the load, u0 [N] component of T(0) along the
    load. Returns X, Z [m] (displacement perpendicular to / along the load) and the analytic
    Jacobian dX/dH, dX/du0, dZ/dH, dZ/du0 (the elastic catenary differentiated), written
    without cancellation.
    """
    u1 = u0 - f * L
    n0 = math.sqrt(H * H + u0 * u0)
    n1 = math.sqrt(H * H + u1 * u1)
    q = (u0 + u1) / (n0 + n1)
    if u0 >= 0.0 and u1 >= 0.0:
        a = math.log1p(f * L * (1.0 + q) / (u1 + n1)) / f
    elif u0 <= 0.0 and u1 <= 0.0:
        a = math.log1p(f * L * (1.0 - q) / (n0 - u0)) / f
    else:
        a = (math.asinh(u0 / H) - math.asinh(u1 / H)) / f
    X = H * (a + L * iEA)
    Z = L * q + (u0 * L - 0.5 * f * L * L) * iEA
    c = L * (n0 - u0 * q) / (n0 * n1)          # (u0/n0 - u1/n1)/f
    cross = -H * L * q / (n0 * n1)             # H (1/n0 - 1/n1)/f
    return X, Z, a - c + L * iEA, cross, cross, c + L * iEA


def _catenary_initial_guess(Dh, Dv, f, L, iEA):
    """Initial (H, u0) for the 2-D catenary: a straight bar stretched to the chord if the chord
    exceeds L, else the Peyrot & Goulois (1979) / Jonkman (2007) slack-catenary guess."""
    chord = math.hypot(Dh, Dv)
    if L <= chord:
        T = (chord / L - 1.0) / iEA + 0.5 * f * L if iEA > 0.0 else f * L
        return max(T * Dh / chord, 1.0e-6 * f * L), T * Dv / chord + 0.5 * f * L
    else:
        lam = math.sqrt(3.0 * ((L * L - Dv * Dv) / (Dh * Dh) - 1.0)) if Dh > 0.0 else 1.0e6
    lam = min(max(lam, 0.2), 1.0e6)
    H = max(abs(0.5 * f * Dh / lam), 1.0e-6 * f * L)
    u0 = 0.5 * f * (Dv / math.tanh(lam) + L)
    return H, u0


def _solve_catenary_2d(Dh, Dv, f, L, iEA, reproducer):
    """Newton with the analytic Jacobian until (X, Z) = (Dh, Dv).

    Dh > 0 [m] span perpendicular to the load, Dv [m] span along the load, f > 0 [N/m] load.
    Unknowns eta = ln H and phi = asinh(u0/H) (the slope angle of T(0)): H stays positive, and
    nearly taut cables, whose geometry fixes phi while the stretch sets H, do not make Newton
    oscillate as they do in (H, u0). Steps are limited and backtracked on |residual|.
    Returns (H, u0, iterations).
    """
    H, u0 = _catenary_initial_guess(Dh, Dv, f, L, iEA)
    eta, phi = math.log(H), math.asinh(u0 / H)
    floor = CATENARY_RESIDUAL_FRACTION * max(L, math.hypot(Dh, Dv))
    for it in range(1, CATENARY_MAX_ITERATIONS + 1):
        H = math.exp(eta)
        u0 = H * math.sinh(phi)
        X, Z, XH, Xu, ZH, Zu = _catenary_2d(H, u0, f, L, iEA)
        rX, rZ = X - Dh, Z - Dv
        norm0 = math.hypot(rX, rZ)
        if norm0 <= floor:
            return H, u0, it - 1
        hc = H * math.cosh(phi)
        a11, a12, a21, a22 = XH * H + Xu * u0, Xu * hc, ZH * H + Zu * u0, Zu * hc
        det = a11 * a22 - a12 * a21
        if det == 0.0 or not math.isfinite(det):
            break
        d_eta = -(a22 * rX - a12 * rZ) / det
        d_phi = -(-a21 * rX + a11 * rZ) / det
        limit = max(abs(d_eta) / CATENARY_MAX_LOG_STEP, abs(d_phi) / CATENARY_MAX_ANGLE_STEP, 1.0)
        d_eta, d_phi = d_eta / limit, d_phi / limit
        step = 1.0
        for _ in range(LINE_SEARCH_HALVINGS):
            Hn = math.exp(eta + step * d_eta)
            Xn, Zn = _catenary_2d(Hn, Hn * math.sinh(phi + step * d_phi), f, L, iEA)[:2]
            if math.hypot(Xn - Dh, Zn - Dv) <= (1.0 - LINE_SEARCH_ARMIJO * step) * norm0:
                break
            step *= 0.5
        else:
            if norm0 <= CATENARY_STALL_FRACTION * max(L, 1.0):
                return H, u0, it - 1  # no decrease possible: at the round-off floor
            break
        eta += step * d_eta
        phi += step * d_phi
        if abs(step * d_eta) <= CATENARY_STEP_TOLERANCE and abs(step * d_phi) <= CATENARY_STEP_TOLERANCE:
            H = math.exp(eta)
            return H, H * math.sinh(phi), it
    raise CableConvergenceError(
        f"closed-form catenary did not converge in {CATENARY_MAX_ITERATIONS} iterations "
        f"(span perpendicular {Dh!r} m, along load {Dv!r} m, load {f!r} N/m, length {L!r} m); "
        f"reproduce with: {reproducer}")


def _solve_parallel_span(Dv, f, L, iEA, reproducer):
    """Span parallel to the load (H = 0): Z(u0) = 2 clip(u0/f, 0, L) - L + (u0 L - f L^2/2)/EA.

    Piecewise linear and increasing in u0; returns u0 [N] (component of T(0) along the load).
    """
    for lo, hi, slope_s in ((-math.inf, 0.0, 0.0), (0.0, f * L, 2.0 / f), (f * L, math.inf, 0.0)):
        # Z = const + slope*u0 on this branch
        base_s = -L if hi <= 0.0 else (L if lo >= f * L else -L)
        slope = slope_s + L * iEA
        const = base_s - 0.5 * f * L * L * iEA
        if slope == 0.0:
            continue
        u0 = (Dv - const) / slope
        if lo <= u0 <= hi:
            return u0
    raise InfeasibleCableError(
        f"no static solution: span {abs(Dv)!r} m along the load with length {L!r} m and EA = 0; "
        f"reproduce with: {reproducer}")


def _constant_load_jacobian(T0, F, L, iEA):
    """3x3 Jacobian d r(L) / d T(0) [m/N] for the constant load F (analytic, from _catenary_2d)."""
    T0 = np.asarray(T0, float)
    F = np.asarray(F, float)
    f = float(np.linalg.norm(F))
    e = F / f
    u0 = float(T0 @ e)
    P = T0 - u0 * e
    H = float(np.linalg.norm(P))
    if H > TENSION_FLOOR:
        eh = P / H
    else:
        eh = _any_perpendicular(e)
        H = TENSION_FLOOR
    ep = np.cross(e, eh)
    X, Z, XH, Xu, ZH, Zu = _catenary_2d(H, u0, f, L, iEA)
    B = np.column_stack((eh, e, ep))
    local = np.array([[XH, Xu, 0.0], [ZH, Zu, 0.0], [0.0, 0.0, X / H]])
    return B @ local @ B.T


def _any_perpendicular(e):
    """A unit vector perpendicular to the unit vector e."""
    trial = np.array([1.0, 0.0, 0.0]) if abs(e[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    v = trial - (trial @ e) * e
    return v / np.linalg.norm(v)


def _catenary_T0(D, F, L, iEA, reproducer):
    """T(0) [N, NED] of the elastic catenary under the constant load F [N/m] spanning D [m]."""
    D = np.asarray(D, float)
    F = np.asarray(F, float)
    f = float(np.linalg.norm(F))
    e = F / f
    Dv = float(D @ e)
    Dperp = D - Dv * e
    Dh = float(np.linalg.norm(Dperp))
    if Dh <= PARALLEL_SPAN_FRACTION * L:
        return _solve_parallel_span(Dv, f, L, iEA, reproducer) * e
    H, u0, _ = _solve_catenary_2d(Dh, Dv, f, L, iEA, reproducer)
    return H * (Dperp / Dh) + u0 * e


# ---------------------------------------------------------------------------------------------
# Shooting integrator (pure-Python float arithmetic: numpy costs ~1 us per small op; the
# optional C kernel below is its bit-identical port)
# ---------------------------------------------------------------------------------------------
def _integrate(prob, T0x, T0y, T0z, record=None):
    """Integrate from s = 0 (top) with T(0) = T0 [N] to s = L.

    Returns (T(L) x, y, z [N], r(L) - r(0) x, y, z [m], steps). ``record`` (a list) receives
    (s, Tx, Ty, Tz, rx, ry, rz) at the start of every step and at s = L (for the shape).
    Raises _StepLimit after prob.max_steps steps short of L (what was recorded is then unspecified).
    Runs the compiled kernel when it is loaded, else :func:`_integrate_python`; the results and the
    recorded nodes are the same bits.
    """
    if _kernel_integrate is not None and prob.max_steps <= KERNEL_MAX_STEPS:
        if record is not None:   # the kernel's recording (_recorded_nodes); its last node is s = L
            nodes = _recorded_nodes(prob, T0x, T0y, T0z).tolist()
            record.extend(map(tuple, nodes))
            _, Tx, Ty, Tz, rx, ry, rz = nodes[-1]
            return Tx, Ty, Tz, rx, ry, rz, len(nodes) - 1
        out = _KernelOutput()
        steps = _kernel_integrate(prob.kernel_problem(), prob.max_steps, T0x, T0y, T0z, out, None)
        if steps < 0:
            raise _StepLimit(prob.max_steps, out[6])
        return out[0], out[1], out[2], out[3], out[4], out[5], steps
    return _integrate_python(prob, T0x, T0y, T0z, record)


def _integrate_python(prob, T0x, T0y, T0z, record=None):
    """The pure-Python integrator: the reference of the kernel (arguments and result of _integrate).

    The water velocity relative to the cable is V(s) = V + s G (prob.V at s = 0, prob.G its
    gradient along s; G = 0 for a cable at rest or relative_drag = 0). With G = 0 (or |G|^2 below the
    smallest double) the loads use the constant V and the arithmetic is that of the uniform-current
    integrator, operation for operation; otherwise each stage takes V at its own s (s + c h) and the step
    rule takes |V| at the step's start (and |G| in the alignment term)."""
    L, w, cn, ct, iEA = prob.L, prob.w, prob.cn, prob.ct, prob.iEA
    V0x, V0y, V0z = prob.V
    Gx, Gy, Gz = prob.G
    g2 = Gx * Gx + Gy * Gy + Gz * Gz
    graded = g2 > 0.0   # a gradient whose square underflows (|G| below 1e-154 1/s) counts as none
    g_norm = 0.0
    if graded:
        # |V(s)| is smallest at s_min (where V passes through or near 0: the kink of |V| V)
        g_norm = math.sqrt(g2)
        inv_g = 1.0 / g_norm
        s_min = -(V0x * Gx + V0y * Gy + V0z * Gz) / g2
        h_floor = VELOCITY_STEP_FLOOR * prob.Ls
        h_graded = GRADED_STEP_FRACTION * prob.Ls
    inv_hmax, inv_turn, max_steps = 1.0 / prob.h_max, 1.0 / prob.turn, prob.max_steps
    speed = math.sqrt(V0x * V0x + V0y * V0y + V0z * V0z)
    # the alignment rule's floor of |V_n|: a fraction of the fastest water along the cable (at one of its ends)
    aligned_floor = speed
    if graded:
        VLx, VLy, VLz = V0x + L * Gx, V0y + L * Gy, V0z + L * Gz
        speed_far = math.sqrt(VLx * VLx + VLy * VLy + VLz * VLz)
        if speed_far > aligned_floor:
            aligned_floor = speed_far
    aligned_floor = ALIGNED_FLOOR * aligned_floor
    inv_tension_floor = 1.0 / (TENSION_STEP_FLOOR * prob.Ls)
    inv_eps = 1.0 / prob.load_change
    inv_sensitivity = inv_turn / SENSITIVITY_TURN_FACTOR
    tangential = ct > 0.0
    sqrt = math.sqrt

    def load(Tx, Ty, Tz, Vx, Vy, Vz):
        # f(t) and |T| (see module docstring); t = T/|T|, (Vx, Vy, Vz) the water velocity there
        n = sqrt(Tx * Tx + Ty * Ty + Tz * Tz)
        m = 1.0 / n if n > TENSION_FLOOR else 0.0
        tx, ty, tz = Tx * m, Ty * m, Tz * m
        vt = Vx * tx + Vy * ty + Vz * tz
        nx, ny, nz = Vx - vt * tx, Vy - vt * ty, Vz - vt * tz
        an = cn * sqrt(nx * nx + ny * ny + nz * nz)
        at = ct * abs(vt) * vt
        return an * nx + at * tx, an * ny + at * ty, w + an * nz + at * tz, n

    def inverse(n):
        return (1.0 / n if n > TENSION_FLOOR else 0.0) + iEA

    def advance(Tx, Ty, Tz, k1x, k1y, k1z, s, h):
        # one step of Butcher's scheme from (s, T) with k1 = f there: (T_b, k_b = f(T_b), |T_b|, the
        # position increment); stage velocities at s + c h (c = 1/3, 2/3, 1/3, 1/2, 1/2, 1)
        if graded:
            s1, s2, sm, se = s + h * B6_C13, s + h * B6_C23, s + 0.5 * h, s + h
            V1 = V0x + s1 * Gx, V0y + s1 * Gy, V0z + s1 * Gz
            V2 = V0x + s2 * Gx, V0y + s2 * Gy, V0z + s2 * Gz
            Vm = V0x + sm * Gx, V0y + sm * Gy, V0z + sm * Gz
            Ve = V0x + se * Gx, V0y + se * Gy, V0z + se * Gz
        else:
            V1 = V2 = Vm = Ve = V0x, V0y, V0z
        Y2x, Y2y, Y2z = Tx - h * (B6_A21 * k1x), Ty - h * (B6_A21 * k1y), Tz - h * (B6_A21 * k1z)
        k2x, k2y, k2z, _ = load(Y2x, Y2y, Y2z, *V1)
        Y3x, Y3y, Y3z = Tx - h * (B6_A32 * k2x), Ty - h * (B6_A32 * k2y), Tz - h * (B6_A32 * k2z)
        k3x, k3y, k3z, n3 = load(Y3x, Y3y, Y3z, *V2)
        Y4x = Tx - h * ((B6_A41 * k1x + B6_A42 * k2x) + B6_A43 * k3x)
        Y4y = Ty - h * ((B6_A41 * k1y + B6_A42 * k2y) + B6_A43 * k3y)
        Y4z = Tz - h * ((B6_A41 * k1z + B6_A42 * k2z) + B6_A43 * k3z)
        k4x, k4y, k4z, n4 = load(Y4x, Y4y, Y4z, *V1)
        Y5x = Tx - h * (((B6_A51 * k1x + B6_A52 * k2x) + B6_A53 * k3x) + B6_A54 * k4x)
        Y5y = Ty - h * (((B6_A51 * k1y + B6_A52 * k2y) + B6_A53 * k3y) + B6_A54 * k4y)
        Y5z = Tz - h * (((B6_A51 * k1z + B6_A52 * k2z) + B6_A53 * k3z) + B6_A54 * k4z)
        k5x, k5y, k5z, n5 = load(Y5x, Y5y, Y5z, *Vm)
        Y6x = Tx - h * (((B6_A62 * k2x + B6_A63 * k3x) + B6_A64 * k4x) + B6_A65 * k5x)
        Y6y = Ty - h * (((B6_A62 * k2y + B6_A63 * k3y) + B6_A64 * k4y) + B6_A65 * k5y)
        Y6z = Tz - h * (((B6_A62 * k2z + B6_A63 * k3z) + B6_A64 * k4z) + B6_A65 * k5z)
        k6x, k6y, k6z, n6 = load(Y6x, Y6y, Y6z, *Vm)
        Y7x = Tx - h * ((((B6_A71 * k1x + B6_A72 * k2x) + B6_A73 * k3x) + B6_A74 * k4x) + B6_A76 * k6x)
        Y7y = Ty - h * ((((B6_A71 * k1y + B6_A72 * k2y) + B6_A73 * k3y) + B6_A74 * k4y) + B6_A76 * k6y)
        Y7z = Tz - h * ((((B6_A71 * k1z + B6_A72 * k2z) + B6_A73 * k3z) + B6_A74 * k4z) + B6_A76 * k6z)
        k7x, k7y, k7z, n7 = load(Y7x, Y7y, Y7z, *Ve)
        Fx = (B6_B1 * (k1x + k7x) + B6_B3 * (k3x + k4x)) + B6_B5 * (k5x + k6x)
        Fy = (B6_B1 * (k1y + k7y) + B6_B3 * (k3y + k4y)) + B6_B5 * (k5y + k6y)
        Fz = (B6_B1 * (k1z + k7z) + B6_B3 * (k3z + k4z)) + B6_B5 * (k5z + k6z)
        Tbx, Tby, Tbz = Tx - h * Fx, Ty - h * Fy, Tz - h * Fz
        kbx, kby, kbz, nb = load(Tbx, Tby, Tbz, *Ve)
        dx, dy, dz = _constant_load_position(Tx, Ty, Tz, Fx, Fy, Fz, h, iEA)
        # the stages' quadrature minus the straight tension path's T - c h F at the same c (0 for a constant
        # load): the weights b of stages 3 (c = 2/3), 4 (1/3), 5 and 6 (1/2), 7 (1); stage 2's b is 0
        h1, h2, hm = h * B6_C13, h * B6_C23, 0.5 * h
        S1x, S1y, S1z = Tx - h1 * Fx, Ty - h1 * Fy, Tz - h1 * Fz
        S2x, S2y, S2z = Tx - h2 * Fx, Ty - h2 * Fy, Tz - h2 * Fz
        Mx, My, Mz = Tx - hm * Fx, Ty - hm * Fy, Tz - hm * Fz
        g1 = inverse(sqrt(S1x * S1x + S1y * S1y + S1z * S1z))
        g2 = inverse(sqrt(S2x * S2x + S2y * S2y + S2z * S2z))
        gm = 2.0 * inverse(sqrt(Mx * Mx + My * My + Mz * Mz))
        c3, c4, c5, c6, c7, cb = inverse(n3), inverse(n4), inverse(n5), inverse(n6), inverse(n7), inverse(nb)
        dx += h * (((B6_B3 * (c3 * Y3x - g2 * S2x) + B6_B3 * (c4 * Y4x - g1 * S1x))
                    + B6_B5 * ((c5 * Y5x + c6 * Y6x) - gm * Mx)) + B6_B1 * (c7 * Y7x - cb * Tbx))
        dy += h * (((B6_B3 * (c3 * Y3y - g2 * S2y) + B6_B3 * (c4 * Y4y - g1 * S1y))
                    + B6_B5 * ((c5 * Y5y + c6 * Y6y) - gm * My)) + B6_B1 * (c7 * Y7y - cb * Tby))
        dz += h * (((B6_B3 * (c3 * Y3z - g2 * S2z) + B6_B3 * (c4 * Y4z - g1 * S1z))
                    + B6_B5 * ((c5 * Y5z + c6 * Y6z) - gm * Mz)) + B6_B1 * (c7 * Y7z - cb * Tbz))
        return Tbx, Tby, Tbz, kbx, kby, kbz, nb, dx, dy, dz, Ve

    Vex, Vey, Vez = V0x, V0y, V0z
    Tx, Ty, Tz = T0x, T0y, T0z
    k1x, k1y, k1z, n = load(Tx, Ty, Tz, V0x, V0y, V0z)
    s = rx = ry = rz = 0.0
    steps = 0
    while True:
        if record is not None:
            record.append((s, Tx, Ty, Tz, rx, ry, rz))
        Vx, Vy, Vz = Vex, Vey, Vez   # the water velocity at the step's start (the end of the last step)
        if graded:
            speed = sqrt(Vx * Vx + Vy * Vy + Vz * Vz)
        # step length from the tangent's turning rate |f_perp|/|T|
        m = 1.0 / n if n > TENSION_FLOOR else 0.0
        ft = (k1x * Tx + k1y * Ty + k1z * Tz) * m * m
        px, py, pz = k1x - ft * Tx, k1y - ft * Ty, k1z - ft * Tz
        kappa = sqrt(px * px + py * py + pz * pz) * m          # turning rate [rad/m]
        # sensitivity of the load to the tangent direction [N/m per rad], local bound:
        # d(c_n |V_n| V_n) <= 2 c_n |V| |V_n|,  d(c_t |V.t| (V.t) t) <= 3 c_t |V| |V.t|
        vt = (Vx * Tx + Vy * Ty + Vz * Tz) * m
        vn = sqrt(max(speed * speed - vt * vt, 0.0))
        dfdt = speed * (2.0 * cn * vn + 3.0 * ct * abs(vt))
        inv_h = inv_hmax + kappa * inv_turn + sqrt(dfdt * inv_eps * kappa * m)
        # lambda h <= SENSITIVITY_TURN_FACTOR turn_per_step, the step not below TENSION_STEP_FLOOR L by this rule either
        sensitivity = dfdt * m * inv_sensitivity
        if sensitivity > inv_tension_floor:
            sensitivity = inv_tension_floor
        inv_h = inv_h + sensitivity
        # the tension changes over a step by at most TENSION_TURN_FACTOR turn_per_step of itself (a fold's tip), the
        # step not below TENSION_STEP_FLOOR L
        tension = sqrt(k1x * k1x + k1y * k1y + k1z * k1z) * m * inv_turn / TENSION_TURN_FACTOR
        if tension > inv_tension_floor:
            tension = inv_tension_floor
        inv_h = inv_h + tension
        if speed > 0.0:
            # the tangent close to the water velocity's direction: |V_n| V_n is not smooth at V_n = 0, so over a
            # step V_n changes (by the tangent's turning and the water's gradient) by at most ALIGNED_TURN_FACTOR
            # turn_per_step times |V_n|
            aligned = aligned_floor
            if vn > aligned:
                aligned = vn
            inv_h = inv_h + (kappa * speed + g_norm) * inv_turn / (ALIGNED_TURN_FACTOR * aligned)
        h = 1.0 / inv_h
        if graded:
            # the water velocity changes by at most VELOCITY_CHANGE_PER_STEP of itself over a step (the
            # length scale of its direction and of |V| is |V|/|G|), and a step ends at s_min
            hv = VELOCITY_CHANGE_PER_STEP * speed * inv_g
            if hv < h_floor:
                hv = h_floor
            if h_graded < hv:
                hv = h_graded
            if hv < h:
                h = hv
            if s < s_min < s + h:
                h = s_min - s
        rem = L - s
        last = h >= rem
        if last:
            h = rem  # a sliver of a last step is harmless and keeps r(L) continuous in T(0)
        step = advance(Tx, Ty, Tz, k1x, k1y, k1z, s, h)
        if tangential:
            # V.t through zero within the step (the kink of the tangential drag |V.t| V.t): the step is taken
            # again, once, ending at the secant estimate of that point
            Tbx, Tby, Tbz, _, _, _, nb, _, _, _, (Vbx, Vby, Vbz) = step
            mb = 1.0 / nb if nb > TENSION_FLOOR else 0.0
            vb = (Vbx * Tbx + Vby * Tby + Vbz * Tbz) * mb
            if vt * vb < 0.0:
                fraction = vt / (vt - vb)
                if fraction > KINK_MIN_FRACTION:
                    h = h * fraction
                    last = False
                    step = advance(Tx, Ty, Tz, k1x, k1y, k1z, s, h)
        Tx, Ty, Tz, k1x, k1y, k1z, n, dx, dy, dz, (Vex, Vey, Vez) = step
        rx += dx
        ry += dy
        rz += dz
        s += h
        steps += 1
        if last:
            break
        if steps >= max_steps:
            raise _StepLimit(steps, s)
    if record is not None:
        record.append((L, Tx, Ty, Tz, rx, ry, rz))
    return Tx, Ty, Tz, rx, ry, rz, steps


def _refined(prob):
    """The problem with every step of the step rule halved (and twice the step limit): for the error estimate."""
    return prob.replaced(h_max=0.5 * prob.h_max, turn=0.5 * prob.turn, load_change=0.25 * prob.load_change,
                         Ls=0.5 * prob.Ls, max_steps=2 * prob.max_steps)


def _recorded_nodes(prob, T0x, T0y, T0z):
    """The step nodes (s, T x y z, r x y z) of the integration from T(0) as an (n, 7) array (the kernel's
    buffer copied, or the pure-Python record); raises _StepLimit like _integrate."""
    if _kernel_integrate is not None and prob.max_steps <= KERNEL_MAX_STEPS:
        out, buffer = _KernelOutput(), _record_buffer(prob.max_steps)
        steps = _kernel_integrate(prob.kernel_problem(), prob.max_steps, T0x, T0y, T0z, out, buffer)
        if steps < 0:
            raise _StepLimit(prob.max_steps, out[6])
        return np.ctypeslib.as_array(buffer)[:7 * (steps + 1)].reshape(-1, 7).copy()
    record = []
    _integrate_python(prob, T0x, T0y, T0z, record)
    return np.array(record, dtype=float)


# ---------------------------------------------------------------------------------------------
# Forward sensitivities of the shooting map (multiple shooting's Jacobians)
# ---------------------------------------------------------------------------------------------
# A dual number is (value, [tangent_1 ... tangent_nt]): the value is computed by exactly the operations
# of _integrate_python (so it is the same bits), each tangent by the chain rule of that operation, in the
# order written here, which cable_kernel.c's tangent integrator follows operation for operation. Branches
# (the step rule's limits, the last step, the floors, the load frame's cases) go by the value: the tangents
# are the derivative of the discrete map on the side the value takes. Where a square root's argument is 0
# (|V_n| with the current along the tangent, a straight cable's turning rate) its tangent is set to 0: the
# products it enters (|V_n| V_n, sqrt(kappa ...)) are then differentiable with derivative 0 there.
def _dual(v, nt):
    return (v, [0.0] * nt)


def _dadd(a, b):
    return (a[0] + b[0], [x + y for x, y in zip(a[1], b[1])])


def _dsub(a, b):
    return (a[0] - b[0], [x - y for x, y in zip(a[1], b[1])])


def _dmul(a, b):
    av, ad = a
    bv, bd = b
    return (av * bv, [x * bv + av * y for x, y in zip(ad, bd)])


def _dscale(c, a):
    """c a for a constant float c."""
    return (c * a[0], [c * x for x in a[1]])


def _dshift(c, a):
    """c + a for a constant float c."""
    return (c + a[0], list(a[1]))


def _drsub(c, a):
    """c - a for a constant float c."""
    return (c - a[0], [-x for x in a[1]])


def _ddivc(a, c):
    """a / c for a constant float c."""
    return (a[0] / c, [x / c for x in a[1]])


def _ddiv(a, b):
    bv = b[0]
    v = a[0] / bv
    return (v, [(x - v * y) / bv for x, y in zip(a[1], b[1])])


def _dinverse(a):
    """1 / a if a > TENSION_FLOOR else 0 (the guarded inverse tension of _integrate_python)."""
    av = a[0]
    if not av > TENSION_FLOOR:
        return _dual(0.0, len(a[1]))
    v = 1.0 / av
    return (v, [-(v * x) / av for x in a[1]])


def _dsqrt(a):
    v = math.sqrt(a[0])
    c = 0.5 / v if v > 0.0 else 0.0
    return (v, [x * c for x in a[1]])


def _dlog1p(a):
    c = 1.0 / (1.0 + a[0])
    return (math.log1p(a[0]), [x * c for x in a[1]])


def _dasinh(a):
    c = 1.0 / math.sqrt(1.0 + a[0] * a[0])
    return (math.asinh(a[0]), [x * c for x in a[1]])


def _dabs(a):
    v = a[0]
    if v > 0.0:
        return (v, list(a[1]))
    if v < 0.0:
        return (-v, [-x for x in a[1]])
    return (abs(v), [0.0] * len(a[1]))


def _ddot(a, b):
    return _dadd(_dadd(_dmul(a[0], b[0]), _dmul(a[1], b[1])), _dmul(a[2], b[2]))


def _dload(T, V, w, cn, ct):
    """f and |T| of _integrate_python's load(), as duals."""
    n = _dsqrt(_ddot(T, T))
    m = _dinverse(n)
    t = tuple(_dmul(c, m) for c in T)
    vt = _ddot(V, t)
    nv = tuple(_dsub(V[i], _dmul(vt, t[i])) for i in range(3))
    an = _dscale(cn, _dsqrt(_ddot(nv, nv)))
    at = _dmul(_dscale(ct, _dabs(vt)), vt)
    return (_dadd(_dmul(an, nv[0]), _dmul(at, t[0])), _dadd(_dmul(an, nv[1]), _dmul(at, t[1])),
            _dadd(_dshift(w, _dmul(an, nv[2])), _dmul(at, t[2]))), n


def _dconstant_load_position(T, F, h, iEA):
    """_constant_load_position as duals (T, F: 3 duals; h a dual)."""
    nt = len(h[1])
    fn = _dsqrt(_ddot(F, F))
    if fn[0] < TENSION_FLOOR:
        e, fn = (_dual(0.0, nt), _dual(0.0, nt), _dual(1.0, nt)), _dual(TENSION_FLOOR, nt)
    else:
        e = tuple(_ddiv(c, fn) for c in F)
    u0 = _ddot(T, e)
    P = tuple(_dsub(T[i], _dmul(u0, e[i])) for i in range(3))
    p2 = _ddot(P, P)
    u1 = _dsub(u0, _dmul(fn, h))
    n0 = _dsqrt(_dadd(p2, _dmul(u0, u0)))
    n1 = _dsqrt(_dadd(p2, _dmul(u1, u1)))
    q = _ddiv(_dadd(u0, u1), _dadd(n0, n1)) if n0[0] + n1[0] > 0.0 else _dual(0.0, nt)
    if p2[0] == 0.0:
        a = _dual(0.0, nt)
    elif u0[0] >= 0.0 and u1[0] >= 0.0:
        a = _ddiv(_dlog1p(_ddiv(_dmul(_dmul(fn, h), _dshift(1.0, q)), _dadd(u1, n1))), fn)
    elif u0[0] <= 0.0 and u1[0] <= 0.0:
        a = _ddiv(_dlog1p(_ddiv(_dmul(_dmul(fn, h), _drsub(1.0, q)), _dsub(n0, u0))), fn)
    else:
        p = _dsqrt(p2)
        a = _ddiv(_dsub(_dasinh(_ddiv(u0, p)), _dasinh(_ddiv(u1, p))), fn)
    b = _dmul(h, q)
    el = _dscale(iEA, h)
    hh = _dscale(0.5, h)
    return tuple(_dadd(_dadd(_dmul(P[i], a), _dmul(e[i], b)), _dmul(el, _dsub(T[i], _dmul(F[i], hh))))
                 for i in range(3))


def _dvelocity(V0, G, s, graded):
    """The water velocity V0 + s G at s: with graded = False the value is V0 itself (as in
    _integrate_python, which takes V constant), the tangent still that of V0 + s G."""
    V = tuple(_dadd(V0[i], _dmul(s, G[i])) for i in range(3))
    return V if graded else tuple((V0[i][0], V[i][1]) for i in range(3))


#: The seeds of the derivatives in T(0) (see _tangent_python).
_UNIT_VECTORS = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
_TENSION_SEEDS = tuple(unit + (0.0,) * 6 for unit in _UNIT_VECTORS)
#: Tangents per pass of the kernel (TANGENTS_MAX in cable_kernel.c: a pass of 4 lanes for up to 4, of 6 for 5 or 6,
#: of 8 above); more are carried in several passes, whose values are the same bits (each tangent's arithmetic is its
#: own).
TANGENTS_MAX = 8


def _seed_array(seeds):
    """The seeds of one kernel pass as its C array (9 doubles each)."""
    return (ctypes.c_double * (9 * len(seeds)))(*(float(x) for seed in seeds for x in seed))


def _tangent(prob, T0x, T0y, T0z, seeds, packed=None):
    """The integration from T(0) with the derivatives of its results along ``seeds``: the kernel's
    tethersim_cable_tangent when it is loaded (in passes of TANGENTS_MAX seeds), else
    :func:`_tangent_python` (arguments, result and bits of the latter). packed: the seeds as _seed_array made
    them, for at most TANGENTS_MAX seeds (one pass), where a caller keeps it (building it took 10 us of the
    stiffness's Python)."""
    if _kernel_tangent is None or prob.max_steps > KERNEL_MAX_STEPS:
        return _tangent_python(prob, T0x, T0y, T0z, seeds)
    problem, columns = prob.kernel_problem(), [[] for _ in range(6)]
    for first in range(0, len(seeds), TANGENTS_MAX):
        chunk = seeds[first:first + TANGENTS_MAX]
        nt = len(chunk)
        out = (ctypes.c_double * (7 + 6 * nt))()
        flat = packed if packed is not None and nt == len(seeds) else _seed_array(chunk)
        steps = _kernel_tangent(problem, prob.max_steps, T0x, T0y, T0z, nt, flat, out)
        if steps < 0:
            raise _StepLimit(prob.max_steps, out[6 + 6 * nt])
        for i in range(6):
            columns[i].extend(out[6 + nt * i:6 + nt * (i + 1)])
    return tuple(out[0:3]), tuple(out[3:6]), tuple(map(tuple, columns)), steps


def _tangent_python(prob, T0x, T0y, T0z, seeds):
    """_integrate_python with forward sensitivities: the reference of the kernel's tangent integrator.

    seeds: nt directions, each 9 floats (dT(0) x y z [N], dV x y z [m/s], dG x y z [1/s]: the water
    velocity's value at s = 0 and gradient, see _integrate_python). Returns (T(L) x y z, r(L) x y z, the
    6 x nt matrix of their derivatives along the seeds as a tuple of 6 rows, steps); raises _StepLimit
    like _integrate. The values are _integrate's to the bit.
    """
    nt = len(seeds)
    L, w, cn, ct, iEA = prob.L, prob.w, prob.cn, prob.ct, prob.iEA
    seed = lambda k, v: (v, [float(d[k]) for d in seeds])  # noqa: E731
    T = (seed(0, T0x), seed(1, T0y), seed(2, T0z))
    V0 = tuple(seed(3 + i, prob.V[i]) for i in range(3))
    G = tuple(seed(6 + i, prob.G[i]) for i in range(3))
    g2 = _ddot(G, G)
    graded = g2[0] > 0.0
    zero = _dual(0.0, nt)
    g_norm = zero
    if graded:
        g_norm = _dsqrt(g2)
        inv_g = _ddiv(_dual(1.0, nt), g_norm)
        s_min = _dscale(-1.0, _ddiv(_ddot(V0, G), g2))
        h_floor = _dual(VELOCITY_STEP_FLOOR * prob.Ls, nt)
        h_graded = _dual(GRADED_STEP_FRACTION * prob.Ls, nt)
    inv_hmax, inv_turn, max_steps = 1.0 / prob.h_max, 1.0 / prob.turn, prob.max_steps
    speed = _dsqrt(_ddot(V0, V0))
    aligned_floor = speed
    if graded:
        VL = tuple(_dadd(V0[i], _dscale(L, G[i])) for i in range(3))
        speed_far = _dsqrt(_ddot(VL, VL))
        if speed_far[0] > aligned_floor[0]:
            aligned_floor = speed_far
    aligned_floor = _dscale(ALIGNED_FLOOR, aligned_floor)
    inv_tension_floor = 1.0 / (TENSION_STEP_FLOOR * prob.Ls)
    inv_eps = 1.0 / prob.load_change
    inv_sensitivity = inv_turn / SENSITIVITY_TURN_FACTOR
    tangential = ct > 0.0

    def combine(k, coefficients):
        # sum_j a_j k_j over the stages with a_j != 0, in the order written (as _integrate_python)
        acc = None
        for j, a in coefficients:
            term = tuple(_dscale(a, c) for c in k[j])
            acc = term if acc is None else tuple(_dadd(acc[i], term[i]) for i in range(3))
        return acc

    def advance(T, k1, s, h):
        # _integrate_python's advance() as duals
        nodes = tuple(_dvelocity(V0, G, _dadd(s, _dscale(c, h)), graded) for c in (B6_C13, B6_C23, 0.5))
        Ve = _dvelocity(V0, G, _dadd(s, h), graded)
        nodes += (Ve,)
        k = {1: k1}
        n = {}
        Y = {}
        for i, coefficients, node in B6_STAGES:
            a = combine(k, coefficients)
            Y[i] = tuple(_dsub(T[c], _dmul(h, a[c])) for c in range(3))
            k[i], n[i] = _dload(Y[i], nodes[node], w, cn, ct)
        F = tuple(_dadd(_dadd(_dscale(B6_B1, _dadd(k[1][c], k[7][c])), _dscale(B6_B3, _dadd(k[3][c], k[4][c]))),
                        _dscale(B6_B5, _dadd(k[5][c], k[6][c]))) for c in range(3))
        Tb = tuple(_dsub(T[c], _dmul(h, F[c])) for c in range(3))
        kb, nb = _dload(Tb, Ve, w, cn, ct)
        d = _dconstant_load_position(T, F, h, iEA)
        h1, h2, hm = _dscale(B6_C13, h), _dscale(B6_C23, h), _dscale(0.5, h)
        S1 = tuple(_dsub(T[c], _dmul(h1, F[c])) for c in range(3))
        S2 = tuple(_dsub(T[c], _dmul(h2, F[c])) for c in range(3))
        M = tuple(_dsub(T[c], _dmul(hm, F[c])) for c in range(3))
        g1 = _dshift(iEA, _dinverse(_dsqrt(_ddot(S1, S1))))
        g2_ = _dshift(iEA, _dinverse(_dsqrt(_ddot(S2, S2))))
        gm = _dscale(2.0, _dshift(iEA, _dinverse(_dsqrt(_ddot(M, M)))))
        c3, c4, c5, c6, c7, cb = (_dshift(iEA, _dinverse(x)) for x in (n[3], n[4], n[5], n[6], n[7], nb))
        Y3, Y4, Y5, Y6, Y7 = Y[3], Y[4], Y[5], Y[6], Y[7]
        d = tuple(_dadd(d[c], _dmul(h, _dadd(_dadd(_dadd(
            _dscale(B6_B3, _dsub(_dmul(c3, Y3[c]), _dmul(g2_, S2[c]))),
            _dscale(B6_B3, _dsub(_dmul(c4, Y4[c]), _dmul(g1, S1[c])))),
            _dscale(B6_B5, _dsub(_dadd(_dmul(c5, Y5[c]), _dmul(c6, Y6[c])), _dmul(gm, M[c])))),
            _dscale(B6_B1, _dsub(_dmul(c7, Y7[c]), _dmul(cb, Tb[c]))))))
            for c in range(3))
        return Tb, kb, nb, d, Ve

    s = zero
    Vs = Ve = V0
    k1, n = _dload(T, V0, w, cn, ct)
    r = (zero, zero, zero)
    steps = 0
    while True:
        if graded:
            Vs = Ve
            speed = _dsqrt(_ddot(Vs, Vs))
        m = _dinverse(n)
        ft = _dmul(_dmul(_ddot(k1, T), m), m)
        p = tuple(_dsub(k1[i], _dmul(ft, T[i])) for i in range(3))
        kappa = _dmul(_dsqrt(_ddot(p, p)), m)
        vt = _dmul(_ddot(Vs, T), m)
        vn2 = _dsub(_dmul(speed, speed), _dmul(vt, vt))
        vn = _dsqrt(zero if 0.0 > vn2[0] else vn2)
        dfdt = _dmul(speed, _dadd(_dscale(2.0 * cn, vn), _dscale(3.0 * ct, _dabs(vt))))
        inv_h = _dadd(_dshift(inv_hmax, _dscale(inv_turn, kappa)),
                      _dsqrt(_dmul(_dmul(_dscale(inv_eps, dfdt), kappa), m)))
        sensitivity = _dscale(inv_sensitivity, _dmul(dfdt, m))
        if sensitivity[0] > inv_tension_floor:
            sensitivity = _dual(inv_tension_floor, nt)
        inv_h = _dadd(inv_h, sensitivity)
        tension = _ddivc(_dscale(inv_turn, _dmul(_dsqrt(_ddot(k1, k1)), m)), TENSION_TURN_FACTOR)
        if tension[0] > inv_tension_floor:
            tension = _dual(inv_tension_floor, nt)
        inv_h = _dadd(inv_h, tension)
        if speed[0] > 0.0:
            aligned = aligned_floor
            if vn[0] > aligned[0]:
                aligned = vn
            inv_h = _dadd(inv_h, _ddiv(_dscale(inv_turn, _dadd(_dmul(kappa, speed), g_norm)),
                                       _dscale(ALIGNED_TURN_FACTOR, aligned)))
        h = _ddiv(_dual(1.0, nt), inv_h)
        if graded:
            hv = _dmul(_dscale(VELOCITY_CHANGE_PER_STEP, speed), inv_g)
            if hv[0] < h_floor[0]:
                hv = h_floor
            if h_graded[0] < hv[0]:
                hv = h_graded
            if hv[0] < h[0]:
                h = hv
            if s[0] < s_min[0] < s[0] + h[0]:
                h = _dsub(s_min, s)
        rem = _drsub(L, s)
        last = h[0] >= rem[0]
        if last:
            h = rem
        step = advance(T, k1, s, h)
        if tangential:
            Tb, _, nb, _, Vb = step
            vb = _dmul(_ddot(Vb, Tb), _dinverse(nb))
            if vt[0] * vb[0] < 0.0:
                fraction = _ddiv(vt, _dsub(vt, vb))
                if fraction[0] > KINK_MIN_FRACTION:
                    h = _dmul(h, fraction)
                    last = False
                    step = advance(T, k1, s, h)
        T, k1, n, d, Ve = step
        r = tuple(_dadd(r[i], d[i]) for i in range(3))
        s = _dadd(s, h)
        steps += 1
        if last:
            break
        if steps >= max_steps:
            raise _StepLimit(steps, s[0])
    out = T + r
    return tuple(c[0] for c in out[:3]), tuple(c[0] for c in out[3:]), tuple(tuple(c[1]) for c in out), steps


class _HybridLimit(Exception):
    """Internal: the hybrid method of multiple shooting used its iterations from one start."""


class _StepLimit(Exception):
    """Internal: the integrator reached max_steps (turned into CableConvergenceError)."""

    def __init__(self, steps, s):
        super().__init__(steps, s)
        self.steps, self.s = steps, s


#: ctypes types of the kernel's arguments: the problem (layout of the P_* enum in cable_kernel.c)
#: and the output (T(L) x y z, r(L) x y z, s reached).
_KernelProblem = ctypes.c_double * 15
_KernelOutput = ctypes.c_double * 7
#: ... and of the Broyden iterations (tethersim_cable_broyden): the state (T0, T(L), R, |R|, Jinv, iteration,
#: s, 1 where the derivatives of a verifying tangent integration came back), the settings (position_tolerance,
#: force_tolerance, L and three constants of this module), the span D.
_NewtonState = ctypes.c_double * 22
_NewtonSettings = ctypes.c_double * 7
_Vector3 = ctypes.c_double * 3
_ZEROS7 = (0.0,) * 7
_S_TANGENT = 21
#: Its outcomes (the NEWTON_* enum of cable_kernel.c).
_NEWTON_CONVERGED, _NEWTON_FRESH, _NEWTON_APPROACH, _NEWTON_MAX_ITERATIONS, _NEWTON_BUDGET = range(5)
_DOUBLE_POINTER = ctypes.POINTER(ctypes.c_double)
#: The kernel's node buffers, per thread (ctypes releases the GIL during the call: a host such as libcosim
#: may step two instances at once) and per size.
_RECORD_BUFFERS = threading.local()


def _record_buffer(max_steps):
    """This thread's node buffer for max_steps steps (7 (max_steps + 1) doubles), allocated once per size."""
    buffers = getattr(_RECORD_BUFFERS, "by_size", None)
    if buffers is None:
        buffers = _RECORD_BUFFERS.by_size = {}
    buffer = buffers.get(max_steps)
    if buffer is None:
        buffer = buffers[max_steps] = (ctypes.c_double * (7 * (max_steps + 1)))()
    return buffer


#: the instruction sets of the kernel's tangent passes (cable_kernel.c tethersim_cable_tangent_isa): "avx2" where
#: the processor has it (x86-64), else "baseline"; both give the same bits
TANGENT_INSTRUCTION_SETS = ("baseline", "avx2")


def _load_kernel(path):
    """((integrate, profile, tangent, broyden, tangent_isa) functions or None, status text) for the kernel library
    at ``path``."""
    if os.environ.get(KERNEL_ENVIRONMENT_VARIABLE) == "0":
        return None, f"disabled by {KERNEL_ENVIRONMENT_VARIABLE}=0"
    if not path.is_file():
        return None, f"not built ({path.name} absent beside {Path(__file__).name})"
    try:
        library = ctypes.CDLL(str(path))  # by path: a library elsewhere can never stand in for it
        abi, integrate = library.tethersim_cable_kernel_abi, library.tethersim_cable_integrate
        profile, tangent = library.tethersim_cable_profile, library.tethersim_cable_tangent
        broyden, isa = library.tethersim_cable_broyden, library.tethersim_cable_tangent_isa
    except (OSError, AttributeError) as exc:
        return None, f"unloadable ({path}): {exc}"
    abi.argtypes, abi.restype = (), ctypes.c_int
    if abi() != KERNEL_ABI:
        return None, f"ABI {abi()} of {path} differs from this module's KERNEL_ABI {KERNEL_ABI}: rebuild it"
    integrate.argtypes = (ctypes.POINTER(ctypes.c_double), ctypes.c_longlong, ctypes.c_double, ctypes.c_double,
                          ctypes.c_double, ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double))
    integrate.restype = ctypes.c_longlong
    profile.argtypes = (ctypes.POINTER(ctypes.c_double), ctypes.c_longlong, ctypes.POINTER(ctypes.c_double),
                        ctypes.c_longlong, ctypes.POINTER(ctypes.c_double), ctypes.c_longlong,
                        ctypes.POINTER(ctypes.c_double))
    profile.restype = ctypes.c_longlong
    tangent.argtypes = (ctypes.POINTER(ctypes.c_double), ctypes.c_longlong, ctypes.c_double, ctypes.c_double,
                        ctypes.c_double, ctypes.c_longlong, ctypes.POINTER(ctypes.c_double),
                        ctypes.POINTER(ctypes.c_double))
    tangent.restype = ctypes.c_longlong
    broyden.argtypes = (ctypes.POINTER(ctypes.c_double), ctypes.c_longlong, ctypes.POINTER(ctypes.c_double),
                        ctypes.POINTER(ctypes.c_double), ctypes.c_longlong, ctypes.c_longlong,
                        ctypes.POINTER(ctypes.c_longlong), ctypes.c_longlong, ctypes.POINTER(ctypes.c_double),
                        ctypes.c_longlong, ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double))
    broyden.restype = ctypes.c_longlong
    isa.argtypes, isa.restype = (ctypes.c_int,), ctypes.c_int
    return (integrate, profile, tangent, broyden, isa), \
        f"loaded from {path} (tangent passes: {TANGENT_INSTRUCTION_SETS[isa(-1)]})"


_kernel_functions, KERNEL_STATUS = _load_kernel(Path(__file__).resolve().with_name(KERNEL_FILENAME))
_kernel_integrate, _kernel_profile, _kernel_tangent, _kernel_broyden, _kernel_tangent_isa = (
    _kernel_functions if _kernel_functions is not None else (None,) * 5)

#: Path of the loaded kernel library, or None when the pure-Python integrator runs (KERNEL_STATUS: why).
KERNEL = Path(__file__).resolve().with_name(KERNEL_FILENAME) if _kernel_functions is not None else None


def kernel_tangent_instructions(request: str | None = None) -> str | None:
    """The instruction set the kernel's tangent passes use ("baseline" or "avx2"), after choosing ``request``
    (one of TANGENT_INSTRUCTION_SETS; "avx2" falls back to "baseline" where the processor lacks it); None without
    the kernel. The results are the same bits either way: this is for tests and benchmarks."""
    if _kernel_tangent_isa is None:
        return None
    if request is not None and request not in TANGENT_INSTRUCTION_SETS:
        raise ValueError(f"request = {request!r}: one of {TANGENT_INSTRUCTION_SETS}")
    return TANGENT_INSTRUCTION_SETS[_kernel_tangent_isa(-1 if request is None else
                                                        TANGENT_INSTRUCTION_SETS.index(request))]


# ---------------------------------------------------------------------------------------------
# Small vectors (hot path of the warm solve)
# ---------------------------------------------------------------------------------------------
# The Newton/Broyden iteration works on 3-vectors as tuples of 3 floats and on 3x3 matrices as
# tuples of 3 row tuples: a numpy operation on such small arrays costs about 1 us of call
# overhead, plain float arithmetic a tenth of that, and a warm solve does a few hundred of them.
# numpy is kept where it is not on that path (closed form, shape, multiple shooting's systems); the 3x3 inverse
# (_inverse3) and the stiffness's and damping's products (_matmul) are plain floats too.
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _scale(k, a):
    return (k * a[0], k * a[1], k * a[2])


def _add_scaled(a, k, b):
    """a + k b."""
    return (a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _extrapolated(a, b, c):
    """The quadratic extrapolation 3 a - 3 b + c of a sequence ..., c, b, a (3-vectors) to its next member."""
    return (3.0 * (a[0] - b[0]) + c[0], 3.0 * (a[1] - b[1]) + c[1], 3.0 * (a[2] - b[2]) + c[2])


def _extrapolated_cubic(a, b, c, d):
    """The cubic extrapolation 4 a - 6 b + 4 c - d of a sequence ..., d, c, b, a (3-vectors) to its next member."""
    return (4.0 * (a[0] + c[0]) - 6.0 * b[0] - d[0], 4.0 * (a[1] + c[1]) - 6.0 * b[1] - d[1],
            4.0 * (a[2] + c[2]) - 6.0 * b[2] - d[2])


def _norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def _matvec(M, v):
    """M v for the 3x3 matrix M (rows)."""
    return (_dot(M[0], v), _dot(M[1], v), _dot(M[2], v))


def _matmul(A, B):
    """A B for the 3x3 matrices A and B (rows), each entry summed as _dot sums."""
    return tuple((a[0] * B[0][0] + a[1] * B[1][0] + a[2] * B[2][0], a[0] * B[0][1] + a[1] * B[1][1] + a[2] * B[2][1],
                  a[0] * B[0][2] + a[1] * B[1][2] + a[2] * B[2][2]) for a in A)


def _negated(M):
    """-M for the 3x3 matrix M (rows)."""
    return tuple((-m[0], -m[1], -m[2]) for m in M)


def _vecmat(v, M):
    """v^T M (a row vector) for the 3x3 matrix M (rows)."""
    return _add_scaled(_add_scaled(_scale(v[0], M[0]), v[1], M[1]), v[2], M[2])


def _frobenius(M):
    return math.sqrt(_dot(M[0], M[0]) + _dot(M[1], M[1]) + _dot(M[2], M[2]))


def _from_columns(c0, c1, c2):
    """The 3x3 matrix (rows) with the given columns."""
    return tuple(zip(c0, c1, c2))


def _inverse3(M):
    """The inverse (rows) of the 3x3 matrix M (rows) by Gauss-Jordan elimination with partial pivoting, in
    plain floats, or None where a pivot is exactly 0 (M singular). As accurate as LAPACK's LU inverse behind
    numpy.linalg.inv on the shooting Jacobians (errors within cond(M) eps, their condition up to 1e7 near a
    fold), and about 4x faster on this path: numpy's call overhead on a 3x3 array was 30 - 50 us of the
    stiffness's ~100 us of Python in the hover run."""
    a = [[M[0][0], M[0][1], M[0][2], 1.0, 0.0, 0.0],
         [M[1][0], M[1][1], M[1][2], 0.0, 1.0, 0.0],
         [M[2][0], M[2][1], M[2][2], 0.0, 0.0, 1.0]]
    for c in range(3):
        p = c
        for r in range(c + 1, 3):
            if abs(a[r][c]) > abs(a[p][c]):
                p = r
        if p != c:
            a[c], a[p] = a[p], a[c]
        row = a[c]
        pivot = row[c]
        if pivot == 0.0:
            return None
        for j in range(c + 1, 6):
            row[j] = row[j] / pivot
        for r in range(3):
            if r != c:
                other = a[r]
                f = other[c]
                if f != 0.0:
                    for j in range(c + 1, 6):
                        other[j] = other[j] - f * row[j]
    return tuple(tuple(r[3:6]) for r in a)


def _all_finite(M):
    """True if no entry of the 3x3 matrix M is inf or NaN (a sum of finite entries that
    overflows, above 1e308, also counts as non-finite: harmless for the Jacobians here)."""
    return math.isfinite(sum(M[0]) + sum(M[1]) + sum(M[2]))


# ---------------------------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------------------------
def _read_only_array(v):
    a = np.array(v, dtype=float)
    a.setflags(write=False)
    return a


_ZERO_ROWS = ((0.0, 0.0, 0.0),) * 3


def _float_rows(M):
    """A 3x3 matrix as 3 row tuples of floats: the shooting's linearisation already is one (kept as it is), any
    other form (an array, lists) is converted."""
    if type(M) is tuple:
        return M
    return tuple(map(tuple, np.asarray(M, dtype=float).reshape(3, 3).tolist()))


class CableSolution:
    """Immutable result of one solve (all vectors NED).

    end_force    (3,) [N]    force of the cable ON the vehicle end, = -T(L)
    top_force    (3,) [N]    force of the cable ON the top end, = +T(0)
    end_tension, top_tension [N]  |T(L)|, |T(0)|
    total_drag   (3,) [N]    integrated current drag, = -(end_force + top_force) - w L e_z
                             (the integral of the solver's own discretisation)
    residual     [m]         miss of the vehicle end at the last integration
    iterations   [int]       Newton iterations of this solve (0: closed form needed none)
    method       str         "catenary" (closed form), "shooting" or "multiple shooting" (the
                             fallback where single shooting is ill-conditioned: folded cables)
    error_estimate [N]       estimated discretisation error of the forces (see the property)
    stiffness    (3, 3) [N/m] d(end_force)/d(end position), top end fixed; computed on first
                             access (closed form: analytic; shooting and multiple shooting:
                             forward sensitivities of the shooting map at the converged
                             start tensions) and cached
    damping      (3, 3) [N s/m] d(end_force)/d(end velocity), top end and its velocity fixed:
                             the drag relative to the cable's motion (zero when relative_drag
                             = 0); computed on first access (forward sensitivities in the
                             end velocity, as the stiffness) and cached
    shape(n_points)          (n, 3) [m] positions from top to end, equally spaced in s
    tension_profile(n_points) (n, 3) [N] T(s) at the same points
    profile(n_points)        both at once
    forces()                 (end_force, top_force, end_tension, top_tension) as 8 floats
    stiffness_and_damping()  the two matrices row by row as 18 floats (computed as the properties are)
    The force vectors are read-only numpy arrays; no attribute can be rebound. The two float forms are the
    same numbers without the arrays (which cost about as much as the rest of a warm solve's Python; a host
    that passes them on as floats, the FMU, uses these).
    """

    __slots__ = ("_end", "_top", "_drag", "_end_force", "_top_force", "end_tension", "top_tension", "residual",
                 "iterations", "method", "_total_drag", "_start", "_flipped", "_nodes", "_prob", "_K", "_stiffness",
                 "_stiffness_fn", "_C", "_damping", "_damping_fn", "_error_estimate", "_error_fn", "_profile_fn")

    #: the lazily computed attributes, the only ones that may be filled in after construction
    _LAZY = frozenset(("_end_force", "_top_force", "_total_drag", "_K", "_stiffness", "_C", "_damping", "_nodes",
                       "_error_estimate"))

    def __init__(self, start, T0, TL, total_drag, residual, iterations, method, prob, nodes, stiffness_fn,
                 flipped=False, damping_fn=None, error_fn=None, profile_fn=None):
        # start (3 floats) [m]: where the integration began (the top, or the vehicle end if
        # flipped); T0, TL (3 floats each): tension at the start and at the far end of the
        # integration; nodes: the step nodes (s, T, r) of that integration, or a function
        # computing them (None with a profile_fn); profile_fn (s -> (r - start, T) as (n, 3) arrays), where given,
        # replaces their integration.
        # Attributes are set through object.__setattr__: __setattr__ refuses them.
        init = object.__setattr__
        if flipped:   # integrated from the vehicle end: T_phys(s) = -T(L - s)
            top, end = _scale(-1.0, TL), T0
        else:
            top, end = T0, _scale(-1.0, TL)
        init(self, "_start", start)
        init(self, "_flipped", bool(flipped))
        init(self, "_top", tuple(map(float, top)))
        init(self, "_end", tuple(map(float, end)))
        init(self, "_drag", tuple(map(float, total_drag)))
        init(self, "_top_force", None)
        init(self, "_end_force", None)
        init(self, "_total_drag", None)
        init(self, "top_tension", math.hypot(*top))   # hypot: no overflow of the squares (a 1e230 N tension)
        init(self, "end_tension", math.hypot(*end))
        init(self, "residual", float(residual))
        init(self, "iterations", int(iterations))
        init(self, "method", method)
        init(self, "_prob", prob)
        init(self, "_nodes", nodes)
        init(self, "_K", None)
        init(self, "_stiffness", None)
        init(self, "_stiffness_fn", stiffness_fn)
        init(self, "_C", None)
        init(self, "_damping", None)
        init(self, "_damping_fn", damping_fn)
        init(self, "_error_estimate", None)
        init(self, "_error_fn", error_fn)
        init(self, "_profile_fn", profile_fn)

    def __setattr__(self, name, value):
        # immutable once built; only the lazily computed stiffness and nodes may be filled in
        if name not in self._LAZY:
            raise AttributeError(f"CableSolution is immutable (tried to set {name!r})")
        object.__setattr__(self, name, value)

    @property
    def end_force(self):
        if self._end_force is None:
            self._end_force = _read_only_array(self._end)
        return self._end_force

    @property
    def top_force(self):
        if self._top_force is None:
            self._top_force = _read_only_array(self._top)
        return self._top_force

    @property
    def total_drag(self):
        if self._total_drag is None:
            self._total_drag = _read_only_array(self._drag)
        return self._total_drag

    def forces(self):
        """(end_force x, y, z, top_force x, y, z, end_tension, top_tension) as floats [N]."""
        return (*self._end, *self._top, self.end_tension, self.top_tension)

    def _stiffness_rows(self):
        if self._K is None:
            self._K = _float_rows(self._stiffness_fn())
        return self._K

    def _damping_rows(self):
        if self._C is None:
            self._C = _ZERO_ROWS if self._damping_fn is None else _float_rows(self._damping_fn())
        return self._C

    def stiffness_and_damping(self):
        """stiffness [N/m] then damping [N s/m], each row by row, as 18 floats: the numbers of the two properties."""
        K, C = self._stiffness_rows(), self._damping_rows()
        return (*K[0], *K[1], *K[2], *C[0], *C[1], *C[2])

    @property
    def stiffness(self):
        if self._stiffness is None:
            self._stiffness = _read_only_array(self._stiffness_rows())
        return self._stiffness

    @property
    def error_estimate(self):
        """[N] Estimated discretisation error of the forces (the larger at the two ends), computed on first
        access: the same equations solved once more with every step halved (chord-Newton steps from this
        solution, two or more integrations at twice the steps), the difference scaled by Richardson's 64/63 for
        the sixth-order integrator. 0.0 for the closed form (exact to round-off)."""
        if self._error_estimate is None:
            self._error_estimate = 0.0 if self._error_fn is None else float(self._error_fn())
        return self._error_estimate

    @property
    def damping(self):
        if self._damping is None:
            self._damping = _read_only_array(self._damping_rows())
        return self._damping

    def _profile(self, n_points):
        n_points = int(n_points)
        if n_points < 2:
            raise CableParameterError(f"n_points = {n_points} must be >= 2")
        L = self._prob.L
        if self._profile_fn is not None:
            r, T = self._profile_fn(np.linspace(0.0, L, n_points))
            return r + np.array(self._start), T
        if callable(self._nodes):
            self._nodes = self._nodes()
        node_array = self._nodes   # (n, 7): s, T x y z, r x y z
        sx, sy, sz = self._start
        out_r = np.empty((n_points, 3))
        out_T = np.empty((n_points, 3))
        prob = self._prob
        points = np.linspace(0.0, L, n_points)
        if _kernel_profile is not None and prob.max_steps <= KERNEL_MAX_STEPS:
            # the same loop in the kernel (tethersim_cable_profile), same bits: a Python loop of 20 kernel calls
            # cost 150 us, most of a warm solve
            nodes = np.ascontiguousarray(node_array, dtype=float)
            values = np.empty((n_points, 6))
            if _kernel_profile(prob.kernel_problem(), prob.max_steps, nodes.ctypes.data_as(_DOUBLE_POINTER), len(nodes),
                               np.ascontiguousarray(points).ctypes.data_as(_DOUBLE_POINTER),
                               n_points, values.ctypes.data_as(_DOUBLE_POINTER)) < 0:
                raise CableConvergenceError("a piece of the shape exceeded max_steps")
            out_T, out_r = values[:, 0:3], values[:, 3:6] + np.array([sx, sy, sz])
        else:
            Vx0, Vy0, Vz0 = prob.V
            Gx, Gy, Gz = prob.G
            node_list = [tuple(node) for node in node_array.tolist()]
            s_nodes = [node[0] for node in node_list]
            j = 0
            for i, s in enumerate(points):
                while j + 1 < len(s_nodes) - 1 and s_nodes[j + 1] <= s:
                    j += 1
                s0, Tx, Ty, Tz, rx, ry, rz = node_list[j]
                ds = float(s - s0)
                if i == n_points - 1:
                    Tx, Ty, Tz, rx, ry, rz = node_list[-1][1:]
                elif ds > 0.0:
                    # the water velocity from this node on (V at s0; the graded step rules keep the whole
                    # cable's scale)
                    sub = prob.replaced(L=ds, h_max=ds, V=(Vx0 + s0 * Gx, Vy0 + s0 * Gy, Vz0 + s0 * Gz), Ls=prob.Ls)
                    Tx, Ty, Tz, dx, dy, dz, _ = _integrate(sub, Tx, Ty, Tz)
                    rx, ry, rz = rx + dx, ry + dy, rz + dz
                out_r[i] = (sx + rx, sy + ry, sz + rz)
                out_T[i] = (Tx, Ty, Tz)
        if self._flipped:  # back to top -> end order and the tension direction of that order
            return out_r[::-1].copy(), -out_T[::-1]
        return out_r, out_T

    def profile(self, n_points=50):
        """(shape, tension_profile) of n_points, in one pass (see those two)."""
        return self._profile(n_points)

    def shape(self, n_points=50):
        """(n_points, 3) [m, NED] cable positions from the top to the vehicle end."""
        return self._profile(n_points)[0]

    def tension_profile(self, n_points=50):
        """(n_points, 3) [N, NED] tension vectors T(s) at the points of :meth:`shape`."""
        return self._profile(n_points)[1]


# ---------------------------------------------------------------------------------------------
# Solver
# ---------------------------------------------------------------------------------------------
def _reason(exc, reproducer):
    """An inner failure's message without its "; reproduce with: ..." (a message that quotes several failures names
    the reproducer once, at its end)."""
    return str(exc).replace(f"; reproduce with: {reproducer}", "")


def _vec3(name, value):
    """The input ``value`` as 3 finite floats, else CableParameterError naming ``name``.
    A flat tuple, list or (3,) array takes the short path; anything else numpy's conversion."""
    if isinstance(value, np.ndarray) and value.shape == (3,):
        value = value.tolist()
    if type(value) in (tuple, list) and len(value) == 3:
        try:
            v = (float(value[0]), float(value[1]), float(value[2]))
        except (TypeError, ValueError):
            v = None  # e.g. nested sequences: let numpy decide below
    else:
        v = None
    if v is None:
        try:
            a = np.array(value, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise CableParameterError(f"{name} must be a 3-vector of real numbers, got {value!r}") from None
        if a.shape != (3,):
            raise CableParameterError(f"{name} must have 3 components, got {value!r}")
        v = tuple(a.tolist())
    if not (math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(v[2])):
        raise CableParameterError(f"{name} must be finite, got {list(v)!r}")
    return v


class _Reproducer:
    """The call that reproduces a solve, as text (for error messages); formatted only when an
    error is raised, since the repr of the parameter dataclasses costs more than a warm solve's
    arithmetic."""

    __slots__ = ("params", "settings", "top", "end", "current", "length", "top_velocity", "end_velocity")

    def __init__(self, params, settings, top, end, current, length, top_velocity, end_velocity):
        self.params, self.settings = params, settings
        self.top, self.end, self.current, self.length = top, end, current, length
        self.top_velocity, self.end_velocity = top_velocity, end_velocity

    def __str__(self):
        return (f"CableSolver({self.params!r}, {self.settings!r}).solve(top={list(self.top)!r}, "
                f"end={list(self.end)!r}, current={list(self.current)!r}, length={self.length!r}, "
                f"top_velocity={list(self.top_velocity)!r}, end_velocity={list(self.end_velocity)!r})")


class CableSolver:
    """Quasi-static cable solver with warm start.

    solve(top, end, current=(0, 0, 0), length=None, top_velocity=(0, 0, 0), end_velocity=(0, 0, 0))
            -> CableSolution
        top     (3,) [m, NED] top end position (ship/winch)
        end     (3,) [m, NED] vehicle end position
        current (3,) [m/s, NED] uniform current velocity
        length  [m] unstretched length, > 0; None -> params.length
        top_velocity, end_velocity (3,) [m/s, NED] velocities of the two ends: with
                params.relative_drag = 1 the drag at s takes the water velocity relative to the
                cable, V(s) = current - v_top - (s/L)(v_end - v_top); ignored with 0
    The solver keeps the last converged T(0) and the inverse shooting Jacobian; a solve of the
    same cable after a small move starts from a first-order prediction and uses Broyden updates.
    """

    def __init__(self, params: CableParams = CableParams(), settings: SolverSettings = SolverSettings()):
        if not isinstance(params, CableParams):
            raise CableParameterError(f"params must be a CableParams, got {type(params).__name__}")
        if not isinstance(settings, SolverSettings):
            raise CableParameterError(f"settings must be a SolverSettings, got {type(settings).__name__}")
        self.params = params
        self.settings = settings
        self._warm = None
        self._budget = None  # integrations left in the current solve (None: unlimited)
        self._seeds_kept = {}  # _linearisation_seeds' (seeds, kernel array) by (length, orientation, relative drag)
        # whether the last solution's stiffness or damping was read: the next warm solve then verifies its last
        # correction by a tangent integration (the same bits, and the linearisation besides, _kernel_newton)
        self._linearisation_read = False
        self._fused = None  # (problem, T0, rows) of that tangent integration, for _finish

    # -- warm-start state -------------------------------------------------------------------
    def get_state(self):
        """Picklable deep copy of everything that affects later results (the warm start)."""
        return copy.deepcopy({"params": self.params, "settings": self.settings, "warm": self._warm})

    def set_state(self, state):
        """Restore a state from :meth:`get_state`."""
        state = copy.deepcopy(state)
        self.params, self.settings, self._warm = state["params"], state["settings"], state["warm"]

    def reset(self):
        """Forget the warm start."""
        self._warm = None

    # -- main entry -------------------------------------------------------------------------
    def solve(self, top, end, current=(0.0, 0.0, 0.0), length=None, top_velocity=(0.0, 0.0, 0.0),
              end_velocity=(0.0, 0.0, 0.0)) -> CableSolution:
        top_v = _vec3("top", top)
        end_v = _vec3("end", end)
        cur_v = _vec3("current", current)
        top_u = _vec3("top_velocity", top_velocity)
        end_u = _vec3("end_velocity", end_velocity)
        L = self.params.length if length is None else _check_finite_range("length", length, 0.0, low_open=True)
        L = float(L)
        D = _sub(end_v, top_v)
        reproducer = _Reproducer(self.params, self.settings, top_v, end_v, cur_v, L, top_u, end_u)
        if self.params.EA == 0.0:
            span = _norm(D)
            if L <= span * (1.0 + INEXTENSIBLE_TAUT_MARGIN):
                raise InfeasibleCableError(
                    f"no static solution: inextensible cable (EA = 0) of length {L!r} m is not longer than "
                    f"its span {span!r} m by the margin INEXTENSIBLE_TAUT_MARGIN = {INEXTENSIBLE_TAUT_MARGIN}; "
                    f"reproduce with: {reproducer}")
        if self.params.relative_drag:
            # V(s) = current - v_top + s G, G = -(v_end - v_top)/L
            V0 = _sub(cur_v, top_u)
            G = _scale(-1.0 / L, _sub(end_u, top_u))
        else:
            V0, G = cur_v, (0.0, 0.0, 0.0)
        prob = _Problem(self.params, self.settings, D, L, V0, G)
        if not any(V0) and not any(G) and not self.settings.force_shooting:
            return self._solve_catenary(prob, top_v, reproducer)
        self._budget = int(self.settings.max_integrations)
        try:
            return self._solve_shooting(prob, top_v, end_v, reproducer)
        finally:
            self._budget = None

    # -- closed form ------------------------------------------------------------------------
    def _solve_catenary(self, prob, top_v, reproducer):
        F = np.array([0.0, 0.0, prob.w])
        T0 = _catenary_T0(np.array(prob.D), F, prob.L, prob.iEA, reproducer)
        TL = T0 - F * prob.L
        r = np.array(_constant_load_position(*T0.tolist(), *F.tolist(), prob.L, prob.iEA))
        residual = float(np.linalg.norm(r - prob.D))
        nodes = np.array([(0.0, *T0.tolist(), 0.0, 0.0, 0.0), (prob.L, *TL.tolist(), *r.tolist())])

        def stiffness():
            return -np.linalg.inv(_constant_load_jacobian(T0, F, prob.L, prob.iEA))

        self._warm = None  # the closed form needs no warm start; a later shooting solve starts cold
        return CableSolution(top_v, tuple(T0.tolist()), tuple(TL.tolist()), (0.0, 0.0, 0.0), residual, 0,
                             "catenary", prob, nodes, stiffness)

    # -- shooting ---------------------------------------------------------------------------
    def _evaluate(self, prob, T0, reproducer):
        """Shooting map: T(0) -> (T(L), miss of the vehicle end), 3 floats each. Nothing is
        recorded (the kernel can run); the solution re-integrates its T(0) with recording when a
        shape is asked for."""
        self._charge(1, reproducer)
        try:
            Tx, Ty, Tz, rx, ry, rz, _ = _integrate(prob, T0[0], T0[1], T0[2])
        except _StepLimit as exc:
            raise self._step_limit_error(prob, exc.s, T0, reproducer) from None
        Dx, Dy, Dz = prob.D
        return (Tx, Ty, Tz), (rx - Dx, ry - Dy, rz - Dz)

    def _evaluate_linearised(self, prob, T0, reproducer, flip):
        """_evaluate (the same bits, the same budget) by the tangent integration of _linearisation in orientation
        flip: (T(L), miss, the rows of its derivatives)."""
        self._charge(1, reproducer)
        (Tx, Ty, Tz), (rx, ry, rz), rows = self._tangent_at(prob, T0, flip, reproducer)
        Dx, Dy, Dz = prob.D
        return (Tx, Ty, Tz), (rx - Dx, ry - Dy, rz - Dz), rows

    def _tangent_at(self, prob, T0, flip, reproducer):
        """The tangent integration of _linearisation at T0 in orientation flip (_tangent along
        _linearisation_seeds): (T(L), r(L), the rows of their derivatives); max_steps exceeded is
        CableConvergenceError, as for _evaluate. Nothing is charged to the budget."""
        seeds, packed = self._linearisation_seeds(prob.L, flip)
        try:
            TL, r, rows, _ = _tangent(prob, T0[0], T0[1], T0[2], seeds, packed)
        except _StepLimit as exc:
            raise self._step_limit_error(prob, exc.s, T0, reproducer) from None
        return TL, r, rows

    def _charge(self, n, reproducer):
        """Count n shooting integrations against the solve's budget; CableConvergenceError when it is used up."""
        if self._budget is not None:
            self._budget -= n
            if self._budget < 0:
                raise self._budget_error(reproducer)

    # The errors of a shooting solve, for _evaluate, _newton and the kernel's loop (_kernel_newton) alike.
    def _budget_error(self, reproducer):
        return CableConvergenceError(f"shooting used its budget of max_integrations = {self.settings.max_integrations} "
                                     f"integrations without converging; reproduce with: {reproducer}")

    @staticmethod
    def _step_limit_error(prob, s, T0, reproducer):
        return CableConvergenceError(f"shooting integration exceeded max_steps = {prob.max_steps} at s = {s!r} m of "
                                     f"{prob.L!r} m with T(0) = {list(T0)!r} N; reproduce with: {reproducer}")

    def _approach_error(self, approach_iterations, rnorm, T0, reproducer):
        return CableConvergenceError(
            f"shooting did not bring the miss within position_tolerance {self.settings.position_tolerance!r} m in "
            f"{approach_iterations} iterations: residual {rnorm!r} m at T(0) = {list(T0)!r} N; "
            f"reproduce with: {reproducer}")

    def _iterations_error(self, rnorm, T0, reproducer):
        st = self.settings
        return CableConvergenceError(
            f"shooting did not converge in {int(st.max_iterations)} iterations: residual {rnorm!r} m "
            f"(position_tolerance {st.position_tolerance!r} m) at T(0) = {list(T0)!r} N; "
            f"reproduce with: {reproducer}")

    def _fd_jacobian(self, prob, T0, TL, R, reproducer, central=False, relative_step=None):
        """Finite-difference Jacobians d r(L)/d T(0) and d T(L)/d T(0) (3x3, rows).

        Forward differences (3 integrations) drive the Newton iteration. The stiffness uses
        central differences (6 integrations): the discrete map is only piecewise smooth (the
        turning-based step lengths switch rules near s = L), and a one-sided difference can pick
        up a one-sided derivative that differs by ~1e-4 relative.
        """
        step = FD_RELATIVE_STEP if relative_step is None else relative_step
        delta = step * max(_norm(T0), abs(prob.w) * prob.L)
        columns_r, columns_T = [], []
        for j in range(3):
            Tp = list(T0)
            Tp[j] += delta
            TLp, Rp = self._evaluate(prob, tuple(Tp), reproducer)
            if central:
                Tm = list(T0)
                Tm[j] -= delta
                TL0, R0 = self._evaluate(prob, tuple(Tm), reproducer)
                width = 2.0 * delta
            else:
                TL0, R0, width = TL, R, delta
            columns_r.append(tuple((a - b) / width for a, b in zip(Rp, R0)))
            columns_T.append(tuple((a - b) / width for a, b in zip(TLp, TL0)))
        return _from_columns(*columns_r), _from_columns(*columns_T)

    def _initial_guess(self, prob, reproducer):
        """T(0) of the catenary under the load the current would exert on the straight chord."""
        D = np.array(prob.D)
        chord = float(np.linalg.norm(D))
        t = D / chord if chord > 0.0 else np.array([0.0, 0.0, 1.0])
        F = np.array(prob.load(t.tolist(), 0.5 * prob.L))
        if np.linalg.norm(F) < GUESS_MIN_LOAD_FRACTION * abs(prob.w):
            F = np.array([0.0, 0.0, prob.w])  # drag cancels weight on the chord: use the weight
        try:
            T0 = _catenary_T0(D, F, prob.L, prob.iEA, reproducer)
        except (CableConvergenceError, InfeasibleCableError):
            T0 = prob.L * F
        return tuple(T0.tolist())

    def _key(self, prob):
        """Length, water velocity, parameters and settings of a solve (the secant update needs all
        equal; the warm start needs the last two, KEY_MODEL, equal)."""
        return (prob.L, prob.V, prob.G, self.params, self.settings)

    def _warm_guess(self, prob):
        """First-order prediction (T0 + J^-1 dD, J^-1) from the last shooting solve of the same
        cable in the same orientation. A changed length or current (a winch, a varying current)
        still starts from there; the Broyden iteration absorbs the change, and a failure falls
        back to a cold solve. With relative drag, once the last solve's damping (or stiffness) was read,
        a change of the end velocity is predicted too, through dT(0)/dv."""
        warm = self._warm
        # (a warm start handed back by multiple shooting has neither the water nor a history)
        (V, G), (V_last, G_last) = prob.top_water, warm.get("top_water", (None, None))
        T_ref, D_ref, G_ref = warm["T0"], warm["D"], G_last
        history = warm.get("history", ())
        if len(history) >= 3 and prob.L == warm["key"][0] and V == V_last:
            # the last four (or three) solves of this cable (the same length and water velocity at the top)
            # extrapolated cubically (quadratically), as a sequence, to this one: on a smooth path the prediction is
            # then off by fourth (third) differences instead of second ones, and the Jacobian only corrects for where
            # this span and gradient lie off the extrapolated ones (19 moves of 1.1 cm of a 60 m cable: 23 / 39 / 56
            # Newton iterations cubic / quadratic / first order on a straight path, 41 / 49 / 57 on a circle of 0.5 m
            # radius, tests/test_cable_coupling.py). Used where the extrapolation comes at least as close to this
            # solve's span and gradient as the last solve
            (D1, T1, G1), (D2, T2, G2), (D3, T3, G3) = history[:3]
            if len(history) == 4:
                D4, T4, G4 = history[3]
                Dx, Gx = _extrapolated_cubic(D1, D2, D3, D4), _extrapolated_cubic(G1, G2, G3, G4)
                Tx = _extrapolated_cubic(T1, T2, T3, T4)
            else:
                Dx, Gx, Tx = _extrapolated(D1, D2, D3), _extrapolated(G1, G2, G3), _extrapolated(T1, T2, T3)
            if _norm(_sub(prob.D, Dx)) <= _norm(_sub(prob.D, D1)) and _norm(_sub(G, Gx)) <= _norm(_sub(G, G1)):
                T_ref, D_ref, G_ref = Tx, Dx, Gx
        T0 = _add(T_ref, _matvec(warm["Jinv"], _sub(prob.D, D_ref)))
        dT0_dv = warm.get("dT0_dv")
        if dT0_dv is not None and prob.L == warm["key"][0]:
            # the derivative in the end velocity is known (the damping was read): a change of the end velocity
            # alone, at the same current and top velocity (the same water velocity V at the top; its gradient
            # G = -(v_end - v_top) / L), is predicted too; any other change of the water velocity is left to the
            # iteration
            if V == V_last and G != G_ref:
                T0 = _add(T0, _matvec(dT0_dv, _scale(-prob.L, _sub(G, G_ref))))
        return T0, warm["Jinv"]

    def _solve_shooting(self, prob, top_v, end_v, reproducer):
        """Shooting in the better-conditioned orientation.

        The problem is normalised once: either integrate from the top (flip False) or, the same
        solver on the reversed span, from the vehicle end (flip True). In strong currents the
        tension equation is unstable in one direction of s (perturbations of T(0) grow by 10^3
        and more along the cable), so the orientation is chosen by the size of the shooting
        Jacobian at the initial guesses. Warm: Newton/Broyden from the first-order prediction in
        the last solve's orientation; if that fails, continuation from the last solution to this
        problem; then multiple shooting from the last solution's profile (a warm start that was itself
        multiple shooting continues on its segments first). Cold: Newton from the catenary guess in
        each orientation (best first), then multiple shooting (_multiple_shooting). Each stage has its
        own budget of max_integrations (a multiple-shooting sweep over all segments counts as one).
        """
        warm = last = self._warm
        failure = None
        if warm is not None and "together" in warm:
            # the last solve was the limit of ends together: while the ends stay together, so is this one (multiple
            # shooting found no hairpin there, each failed attempt costs about a second, and a docked vehicle would
            # pay it every step, its force jumping between the two answers; see ENDS_TOGETHER_HOLD_FRACTION)
            together = self._ends_together(prob, top_v, None)
            if together is not None:
                return together
            warm = None
        if warm is not None and warm["key"][KEY_MODEL] == self._key(prob)[KEY_MODEL]:
            if "ms" in warm:
                try:
                    return self._warm_multiple_shooting(prob, top_v, end_v, reproducer)
                except CableConvergenceError:
                    pass
            else:
                oriented = self._oriented(prob, warm["flip"])
                try:
                    result = self._newton(oriented, *self._warm_guess(oriented), reproducer,
                                          approach_iterations=WARM_DIRECT_ITERATIONS,
                                          linearise=warm["flip"] if self._linearisation_read else None)
                    return self._finish(oriented, warm["flip"], top_v, end_v, *result, reproducer, cold=False)
                except CableConvergenceError:
                    pass
                try:
                    result = self._warm_continuation(oriented, warm["flip"], reproducer)
                    return self._finish(oriented, warm["flip"], top_v, end_v, *result, reproducer, cold=False)
                except CableConvergenceError:
                    pass
            self._budget = int(self.settings.max_integrations)
            try:
                return self._multiple_shooting(prob, top_v, end_v, reproducer, profiles=[self._warm_profile(warm)])
            except CableConvergenceError as exc:
                failure = exc
            self._budget = int(self.settings.max_integrations)
        candidates = sorted((self._sensitivity(self._oriented(prob, flip), reproducer), flip)
                            for flip in (False, True))
        for rank, (_, flip) in enumerate(candidates):
            oriented = self._oriented(prob, flip)
            try:
                result = self._newton(oriented, self._initial_guess(oriented, reproducer), None, reproducer,
                                      approach_iterations=COLD_DIRECT_ITERATIONS)
            except CableConvergenceError:
                continue
            if rank == 1:
                # the preferred orientation did not converge from the catenary guess but may from this solution (its
                # discrete solution is within the discretisation error of it; in the other orientation it starts
                # from the far end's tension reversed, T'(0) = -T(L)): a cold solve then answers in the orientation
                # it prefers whichever way its Newton went, as a warm solve that came from there does (the two
                # orientations' forces differ at the discretisation level, 3e-9 on a slack cable)
                preferred = candidates[0][1]
                oriented_preferred = self._oriented(prob, preferred)
                try:
                    T0, TL, R, iterations, Jinv = self._newton(oriented_preferred, _scale(-1.0, result[1]), None,
                                                               reproducer, approach_iterations=COLD_DIRECT_ITERATIONS)
                    oriented, flip, result = oriented_preferred, preferred, (T0, TL, R, result[3] + iterations, Jinv)
                except CableConvergenceError:
                    pass   # the solution found stands
            try:
                return self._finish(oriented, flip, top_v, end_v, *result, reproducer, cold=True)
            except CableConvergenceError:
                continue
        self._budget = int(self.settings.max_integrations)
        try:
            return self._multiple_shooting(prob, top_v, end_v, reproducer)
        except CableConvergenceError as exc:
            together = self._ends_together(prob, top_v, _norm(prob.D))
            if together is not None:
                return together
            tip = None
            if last is not None and "key" in last and last["key"][KEY_MODEL] == self._key(prob)[KEY_MODEL]:
                tip = self._tip_tension(last)
            if tip is not None and tip[0] <= BRANCH_END_TENSION_FRACTION * tip[1]:
                raise CableBranchEndError(
                    f"no equilibrium found next to the last one, whose hairpin's tip carried only {tip[0]:.3g} N "
                    f"({tip[0] / tip[1]:.2g} of its largest tension {tip[1]:.3g} N): likely the end of the hairpin's "
                    f"branch of quasi-static equilibria, where the tip's tension reaches zero; past it the cable moves "
                    f"(a dynamic cable, LumpedMassCable.fmu, models that); "
                    f"{_reason(exc, reproducer)}; reproduce with: {reproducer}") from None
            if failure is None:
                raise CableConvergenceError(f"{_reason(exc, reproducer)}; {NO_EQUILIBRIUM_HINT}; "
                                            f"reproduce with: {reproducer}") from None
            raise CableConvergenceError(f"{_reason(exc, reproducer)} (after the warm start failed: "
                                        f"{_reason(failure, reproducer)}); {NO_EQUILIBRIUM_HINT}; "
                                        f"reproduce with: {reproducer}") from None

    def _warm_problem(self, warm):
        """The problem of the solve that left the warm start ``warm`` (in its orientation: its span, length and water)."""
        L, V, G = warm["key"][0:3]
        return _Problem(self.params, self.settings, warm["D"], L, V, G)

    def _tip_tension(self, warm):
        """(smallest, largest) |T| [N] along the last solution (warm: its warm start), at the step nodes of its
        integration; None where it cannot be integrated again."""
        last = self._warm_problem(warm)
        try:
            if "ms" in warm:
                X = warm["ms"]
                tensions = [np.linalg.norm(_recorded_nodes(seg, *X[k])[:, 1:4], axis=1)
                            for k, seg in enumerate(self._segments(last, X.shape[0]))]
            else:
                tensions = [np.linalg.norm(_recorded_nodes(last, *warm["T0"])[:, 1:4], axis=1)]
        except _StepLimit:
            return None
        tensions = np.concatenate(tensions)
        return float(tensions.min()), float(tensions.max())

    @staticmethod
    def _free_hanging(prob, near=None):
        """(t, lam): the unit tangent t along which the load lies, f(t) = lam t with lam > 0 [N/m] (the direction of
        a leg hanging free in the uniform water velocity prob.V, its tension falling to 0 at its tip; the towing
        cable's critical angle), or None. f(-t) = f(t), so the roots of the load's normal part come in pairs t, -t
        of which one has lam > 0; they lie in the plane of V and the vertical. Of them the one with the largest lam,
        found by a scan of FREE_HANGING_SCAN angles; or, given ``near`` (the last direction, for a water velocity
        changed a little), the root next to it (see FREE_HANGING_TRACK), the scan only where that finds none."""
        V = np.array(prob.V, dtype=float)
        speed = float(np.linalg.norm(V))
        z = np.array([0.0, 0.0, 1.0])
        if speed == 0.0:
            return None
        u1 = V / speed
        u2 = z - float(z @ u1) * u1
        if np.linalg.norm(u2) <= 1.0e-12:   # a vertical current: the legs hang vertically
            candidates = [z, -z]
        else:
            u2 = u2 / np.linalg.norm(u2)

            def tangent(theta):
                return math.cos(theta) * u1 + math.sin(theta) * u2

            def normal(theta):
                n = -math.sin(theta) * u1 + math.cos(theta) * u2
                return float(np.array(prob.load(tuple(tangent(theta)))) @ n)

            def bisect(a, b, ga):
                for _ in range(60):   # bisection to the last bits of the angle
                    m = 0.5 * (a + b)
                    gm = normal(m)
                    if gm == 0.0:
                        return m
                    if (gm < 0.0) == (ga < 0.0):
                        a, ga = m, gm
                    else:
                        b = m
                return 0.5 * (a + b)

            candidates = []
            if near is not None:
                t_near = np.asarray(near, dtype=float)
                theta0, width = math.atan2(float(t_near @ u2), float(t_near @ u1)), FREE_HANGING_TRACK
                for _ in range(FREE_HANGING_TRACK_DOUBLINGS + 1):
                    a, b = theta0 - width, theta0 + width
                    ga, gb = normal(a), normal(b)
                    if ga * gb <= 0.0:
                        t = tangent(a if ga == 0.0 else bisect(a, b, ga))
                        lam = float(np.array(prob.load(tuple(t))) @ t)
                        if lam > 0.0:
                            return t, lam
                        break
                    width *= 2.0
            thetas = np.linspace(0.0, 2.0 * math.pi, FREE_HANGING_SCAN + 1)
            values = [normal(theta) for theta in thetas]
            for a, b, ga, gb in zip(thetas[:-1], thetas[1:], values[:-1], values[1:]):
                if ga == 0.0:
                    theta = a
                elif ga * gb < 0.0:
                    theta = bisect(a, b, ga)
                else:
                    continue
                candidates.append(tangent(theta))
        best = None
        for t in candidates:
            lam = float(np.array(prob.load(tuple(t))) @ t)
            if lam > 0.0 and (best is None or lam > best[1]):
                best = (t, lam)
        return best

    def _ends_together(self, prob, top_v, failed_span):
        """The limit of a vanishing span (_folded_limit) in the water velocity at mid-length, where it varies along the
        cable by at most ENDS_TOGETHER_GRADIENT_FRACTION of itself; None where it does not apply. ``failed_span``: the
        span [m] at which multiple shooting failed (the fallback: the ends within ENDS_TOGETHER_FRACTION L), or None
        for the solve after the limit (_solve_shooting: the ends within ENDS_TOGETHER_HOLD_FRACTION L, or within
        ENDS_TOGETHER_HOLD_GROWTH times the span at which the search failed, and within the fallback's reach). The warm
        state keeps that span and the free-hanging direction, found again only when the water velocity changes, then
        from the last one (its scan costs about 8 ms, a docked vehicle would pay it every step)."""
        last = self._warm.get("together") if self._warm is not None else None
        span = _norm(prob.D)
        if failed_span is None:
            held = last[2]
            if span > min(ENDS_TOGETHER_FRACTION * prob.L,
                          max(ENDS_TOGETHER_HOLD_FRACTION * prob.L, ENDS_TOGETHER_HOLD_GROWTH * held)):
                return None
        else:
            held = failed_span
            if span > ENDS_TOGETHER_FRACTION * prob.L:
                return None
        V = _add_scaled(prob.V, 0.5 * prob.L, prob.G)   # at the tip
        speed = _norm(V)
        if not speed > 0.0:
            return None
        spread = _norm(prob.G) * prob.L / speed
        if spread > ENDS_TOGETHER_GRADIENT_FRACTION:
            return None
        if last is not None and last[0] == V:
            hanging = last[1]
        else:
            hanging = self._free_hanging(prob.replaced(V=V, G=(0.0, 0.0, 0.0)),
                                         near=last[1][0] if last is not None else None)
        if hanging is None:
            return None
        self._warm = {"together": (V, hanging, held)}
        return self._folded_limit(prob, top_v, hanging)

    def _folded_limit(self, prob, top_v, hanging):
        """The limit of a vanishing span for the free-hanging direction ``hanging`` = (t, lam) (_free_hanging) of
        the water velocity at the tip, V(L/2), as a solution of ``prob`` from ``top_v``; method "ends together".

        With the ends together in a uniform water velocity the cable hangs folded in half: both legs straight along
        t (the load is along the leg, f(t) = lam t, so T(s) = T(0) - lam t s is the exact solution of dT/ds = -f
        through the tip at s = L/2, where the tension passes through 0 and the tangent reverses), with
        T(0) = lam L/2 t: both ends are pulled towards the tip by lam L/2. Its forces do not depend on the span, so
        its stiffness is 0; with relative drag they depend on the ends' velocities through V(L/2), its damping. Its
        error estimate is ENDS_TOGETHER_ERROR_FACTOR span/L + ENDS_TOGETHER_GRADIENT_ERROR_FACTOR spread of the force
        scale, the spread |G| L / |V(L/2)| being how much the water velocity varies along the cable. Its shape is
        analytic (no integration nodes; the legs' shape plus the share s/L of the span, so that it ends at the
        vehicle end)."""
        t, lam = hanging
        L, iEA, span = prob.L, prob.iEA, _norm(prob.D)
        V = _add_scaled(prob.V, 0.5 * L, prob.G)   # at the tip
        spread = _norm(prob.G) * L / _norm(V)
        T0 = tuple((0.5 * lam * L * t).tolist())
        TL = tuple((-0.5 * lam * L * t).tolist())
        total_drag = tuple((lam * L * t - np.array([0.0, 0.0, prob.w * L])).tolist())
        scale = max(_norm(T0), abs(prob.w) * L)
        error = (ENDS_TOGETHER_ERROR_FACTOR * span / L + ENDS_TOGETHER_GRADIENT_ERROR_FACTOR * spread) * scale

        def profile(s):
            # T(s) = T(0) - lam t s; position along t: the leg out (stretched by 1 + |T|/EA) and back, and the share
            # s/L of the span (so that the shape ends at the vehicle end)
            s = np.asarray(s, dtype=float)
            a = np.minimum(s, 0.5 * L)
            b = np.maximum(s - 0.5 * L, 0.0)
            out = a + iEA * lam * (0.5 * L * a - 0.5 * a * a)
            back = b + iEA * lam * 0.5 * b * b
            return np.outer(out - back, t) + np.outer(s / L, prob.D), np.array(T0) - np.outer(s, lam * t)

        def damping():
            # with relative drag the end force (L/2) h(V(L/2)), h = lam t, depends on the end velocity through the tip's
            # water velocity V(L/2) = current - (v_top + v_end)/2: d(end force)/d(v_end) = -(L/4) dh/dV, dh/dV by
            # central differences of the free-hanging direction, followed from t (ENDS_TOGETHER_VELOCITY_STEP)
            tip = np.array(V)
            delta = ENDS_TOGETHER_VELOCITY_STEP * float(np.linalg.norm(tip))
            dh = np.empty((3, 3))
            for j in range(3):
                sides = []
                for sign in (1.0, -1.0):
                    moved = tip.copy()
                    moved[j] += sign * delta
                    found = self._free_hanging(prob.replaced(V=tuple(moved.tolist()), G=(0.0, 0.0, 0.0)), near=t)
                    if found is None:
                        return np.zeros((3, 3))
                    sides.append(found[1] * found[0])
                dh[:, j] = (sides[0] - sides[1]) / (2.0 * delta)
            return -0.25 * L * dh

        return CableSolution(top_v, T0, TL, total_drag, span, 0, "ends together", prob, None, lambda: np.zeros((3, 3)),
                             damping_fn=damping if self.params.relative_drag else None,
                             error_fn=lambda: error, profile_fn=profile)

    def _warm_profile(self, warm):
        """M -> the start tensions of M segments along the last solution (from the top), for multiple shooting."""
        if "ms" in warm:
            X = warm["ms"]
            return lambda M: np.array(X) if X.shape[0] == M else None
        last = self._warm_problem(warm)
        try:
            nodes = _recorded_nodes(last, *warm["T0"])   # the kernel where loaded: the same bits
        except _StepLimit:
            return lambda M: None
        s, T = nodes[:, 0] / last.L, nodes[:, 1:4]
        if warm["flip"]:   # integrated from the vehicle end: T_phys(s) = -T(L - s)
            s, T = 1.0 - s[::-1], -T[::-1]
        return lambda M: np.array([np.interp(np.arange(M) / M, s, T[:, k]) for k in range(3)]).T

    # -- multiple shooting ------------------------------------------------------------------
    @staticmethod
    def _segments(prob, M):
        """The problem cut into M equal segments in s, each a problem integrated from its own start
        (its water velocity V + s_k G, the whole cable's step-rule scale)."""
        length = prob.L / M
        return [prob.replaced(L=length, V=_add_scaled(prob.V, k * length, prob.G), Ls=prob.Ls, D=None)
                for k in range(M)]

    def _ms_sweep(self, segments, X, reproducer):
        """Integrate every segment k from its start tension X[k] (M x 3 array): (M, 6) array of the
        tension at its end and its displacement. One sweep counts as one integration of the budget."""
        self._charge_sweeps(1, reproducer)
        out = np.empty((len(segments), 6))
        steps = 0
        for k, seg in enumerate(segments):
            try:
                *out[k], n = _integrate(seg, X[k, 0], X[k, 1], X[k, 2])
            except _StepLimit as exc:
                n = exc.steps
            steps += n
            if steps >= seg.max_steps:   # max_steps bounds a sweep over all segments as it bounds one pass
                raise self._ms_step_limit_error(seg, k, len(segments), reproducer)
        return out

    def _charge_sweeps(self, n, reproducer):
        """Count n sweeps against the budget of a multiple-shooting stage; CableConvergenceError when it is
        used up."""
        if self._budget is not None:
            self._budget -= n
            if self._budget < 0:
                raise CableConvergenceError(
                    f"multiple shooting used its budget of max_integrations = {self.settings.max_integrations} "
                    f"sweeps without converging; reproduce with: {reproducer}")

    @staticmethod
    def _ms_step_limit_error(seg, k, M, reproducer):
        return CableConvergenceError(f"multiple shooting exceeded max_steps = {seg.max_steps} in segment {k} of {M}; "
                                     f"reproduce with: {reproducer}")

    @staticmethod
    def _ms_residual(prob, X, out):
        """Continuity of the tension at the M - 1 joints [N], then the miss of the far end [m]."""
        return np.concatenate(((out[:-1, 0:3] - X[1:]).ravel(), out[:, 3:6].sum(axis=0) - np.array(prob.D)))

    def _ms_jacobian(self, segments, X, reproducer, velocity_seeds=None):
        """(J, A_last, extra): J the (3M, 3M) Jacobian of the residual in the start tensions, A_last =
        d(tension at the far end)/d X[M-1], from the forward sensitivities of each segment's integration
        (_tangent: exact derivatives of the discrete map, one tangent sweep). Finite differences were
        used before; near a fold, where the Jacobian's condition reaches 1e7, their error (1e-7 of an
        entry) turned the Newton step into no descent at all (tests/test_cable_domain.py, ends together).
        velocity_seeds: optionally, for each segment k, 3 seeds (9 floats: see _tangent_python) of its water
        velocity; then extra = (dR (3M, 3), dT_far (3, 3)), the residual's and the far-end tension's
        derivatives along them at fixed start tensions, else None. One tangent sweep counts as
        TANGENT_SWEEP_COST sweeps of the budget."""
        self._charge_sweeps(TANGENT_SWEEP_COST, reproducer)
        M = len(segments)
        J = np.zeros((3 * M, 3 * M))
        A_last = np.empty((3, 3))
        extra = None if velocity_seeds is None else (np.zeros((3 * M, 3)), np.empty((3, 3)))
        for k in range(M - 1):
            J[3 * k:3 * k + 3, 3 * k + 3:3 * k + 6] = -np.eye(3)
        steps = 0
        for k, seg in enumerate(segments):
            seeds = _TENSION_SEEDS if velocity_seeds is None else _TENSION_SEEDS + tuple(velocity_seeds[k])
            try:
                _, _, rows, n = _tangent(seg, X[k, 0], X[k, 1], X[k, 2], seeds)
            except _StepLimit as exc:
                n = exc.steps
                rows = None
            steps += n
            if rows is None or steps >= seg.max_steps:
                raise self._ms_step_limit_error(seg, k, M, reproducer)
            D = np.array(rows)
            if k < M - 1:
                J[3 * k:3 * k + 3, 3 * k:3 * k + 3] = D[0:3, 0:3]
            else:
                A_last[:] = D[0:3, 0:3]
            J[3 * M - 3:, 3 * k:3 * k + 3] = D[3:6, 0:3]
            if extra is not None:
                dR, dT_far = extra
                if k < M - 1:
                    dR[3 * k:3 * k + 3] = D[0:3, 3:6]
                else:
                    dT_far[:] = D[0:3, 3:6]
                dR[3 * M - 3:] += D[3:6, 3:6]
        return J, A_last, extra

    @staticmethod
    def _ms_weights(prob, M, scale):
        """Weights of the multiple-shooting residual: a tension misfit at a joint [N] counts as the miss it
        causes over a segment [m], so that one norm measures both."""
        weights = np.ones(3 * M)
        weights[:3 * (M - 1)] = (prob.L / M) / scale
        return weights

    def _ms_converge(self, prob, segments, X, reproducer, J=None):
        """Newton on the multiple-shooting equations from X (a close start), each step from a fresh
        Jacobian unless J is given and keeps contracting, with a backtracking line search on the miss
        weighted to metres. Converged as the single shooting: miss within position_tolerance and the
        correction below force_tolerance of the force scale (or at the round-off floor), the last
        correction applied and verified. Returns (X, out, J, iterations); CableConvergenceError if not."""
        st = self.settings
        M = len(segments)
        scale = max(float(np.abs(X).max()), abs(prob.w) * prob.L, TENSION_FLOOR)
        weights = self._ms_weights(prob, M, scale)
        out = self._ms_sweep(segments, X, reproducer)
        R = self._ms_residual(prob, X, out)
        merit = float(np.linalg.norm(R * weights))
        fresh = J is None
        for it in range(1, int(st.max_iterations) + 1):
            if J is None:
                J = self._ms_jacobian(segments, X, reproducer)[0]
                fresh = True
            try:
                step = -np.linalg.solve(J, R).reshape(M, 3)
            except np.linalg.LinAlgError:
                raise CableConvergenceError(f"singular multiple-shooting Jacobian; reproduce with: {reproducer}") \
                    from None
            size = float(np.abs(step).max())
            miss = float(np.linalg.norm(R[3 * M - 3:]))
            if miss <= st.position_tolerance and size <= st.force_tolerance * scale:
                Xc = X + step
                outc = self._ms_sweep(segments, Xc, reproducer)
                Rc = self._ms_residual(prob, Xc, outc)
                if np.linalg.norm(Rc * weights) <= merit:
                    return Xc, outc, J, it
                return X, out, J, it - 1
            alpha = 1.0
            for _ in range(SHOOTING_LINE_SEARCH_HALVINGS):
                Xn = X + alpha * step
                try:
                    outn = self._ms_sweep(segments, Xn, reproducer)
                except CableConvergenceError:
                    if self._budget is not None and self._budget < 0:
                        raise
                    alpha *= 0.5
                    continue
                Rn = self._ms_residual(prob, Xn, outn)
                mn = float(np.linalg.norm(Rn * weights))
                if mn <= (1.0 - LINE_SEARCH_ARMIJO * alpha) * merit:
                    break
                alpha *= 0.5
            else:
                if not fresh:
                    # a stale Jacobian: take a fresh one and try again
                    J = None
                    continue
                if miss <= st.position_tolerance and size <= STALL_FORCE_FRACTION * scale:
                    return X, out, J, it - 1  # the noise floor of the discrete map
                raise CableConvergenceError(
                    f"multiple shooting found no descent: miss {miss!r} m; reproduce with: {reproducer}")
            if mn > BROYDEN_MIN_REDUCTION * merit:
                J = None
            else:
                fresh = False
            X, out, R, merit = Xn, outn, Rn, mn
        raise CableConvergenceError(
            f"multiple shooting did not converge in {st.max_iterations} iterations; reproduce with: {reproducer}")

    def _ms_global(self, prob, segments, X0, reproducer):
        """The multiple-shooting equations solved from a rough start X0 by MINPACK's hybrid Powell
        method (scipy.optimize.root, method "hybr": a dogleg trust region, which leaves the local minima
        of the miss where a line search stalls) with the exact Jacobian (_ms_jacobian); None if it fails."""
        from scipy.optimize import root

        M = len(segments)
        scale = max(float(np.abs(X0).max()), abs(prob.w) * prob.L, TENSION_FLOOR)
        weights = self._ms_weights(prob, M, scale)
        penalty = np.full(3 * M, MULTIPLE_SHOOTING_PENALTY * prob.L)

        def fun(x):
            X = x.reshape(M, 3)
            try:
                return self._ms_residual(prob, X, self._ms_sweep(segments, X, reproducer)) * weights
            except CableConvergenceError:
                if self._budget is not None and self._budget < 0:
                    raise
                return penalty  # a segment beyond max_steps: a point the trust region steps back from

        jacobians = [0]

        def jac(x):
            jacobians[0] += 1   # a Jacobian per iteration of the hybrid method
            if jacobians[0] > limit:
                raise _HybridLimit
            X = x.reshape(M, 3)
            try:
                return self._ms_jacobian(segments, X, reproducer)[0] * weights[:, None]
            except CableConvergenceError:
                if self._budget is not None and self._budget < 0:
                    raise
                return np.eye(3 * M)

        # each start gets MULTIPLE_SHOOTING_ITERATIONS iterations (a converging one takes 5-20), and none more
        # than max_iterations
        limit = min(MULTIPLE_SHOOTING_ITERATIONS, int(self.settings.max_iterations))
        try:
            with np.errstate(all="ignore"):
                sol = root(fun, X0.ravel(), jac=jac, method="hybr",
                           options={"xtol": MULTIPLE_SHOOTING_XTOL, "maxfev": MULTIPLE_SHOOTING_MAX_EVALUATIONS})
        except _HybridLimit:
            return None
        X = sol.x.reshape(M, 3)
        if not np.all(np.isfinite(X)):
            return None
        R = fun(sol.x)
        if float(np.linalg.norm(R)) > MULTIPLE_SHOOTING_ACCEPT * prob.L:
            return None
        return X, jacobians[0]

    @staticmethod
    def _ms_start(prob, M, F):
        """Start tensions of M segments from the catenary under the constant load F [N/m] (3 floats),
        T(s) = T(0) - F s, or None when that catenary has no solution."""
        F = np.asarray(F, float)
        if not np.linalg.norm(F) > 0.0:
            return None
        try:
            T0 = _catenary_T0(np.array(prob.D), F, prob.L, prob.iEA, "the multiple-shooting start")
        except (CableConvergenceError, InfeasibleCableError):
            return None
        return T0[None, :] - np.outer(np.arange(M) * (prob.L / M), F)

    def _multiple_shooting(self, prob, top_v, end_v, reproducer, profiles=()):
        """Multiple shooting (from the top) on MULTIPLE_SHOOTING_SEGMENTS segments: the fallback where single
        shooting is too ill-conditioned (folded and slack cables in strong currents, ends nearly together).

        Each segment is integrated from its own start tension by the same integrator (the kernel when
        loaded), the unknowns are the M start tensions, the equations the continuity of the tension at the
        joints and the far end's position. Breaking the integration into segments bounds the growth of
        perturbations along the cable (the factor 1e4-1e5 of single shooting through a fold), so the
        Jacobian stays well conditioned. Starts, in order: ``profiles`` (M -> (M, 3) array or None), the
        catenary under the load on a cable across the current (w e_z + c_n |V| V, V at mid-length: the
        shape a current streams a slack cable into), the catenary under the weight. Each is solved by the
        hybrid Powell method, then polished by Newton to the tolerances of single shooting."""
        V_mid = _add_scaled(prob.V, 0.5 * prob.L, prob.G)
        speed = _norm(V_mid)
        loads = [_add((0.0, 0.0, prob.w), _scale(prob.cn * speed, V_mid)), (0.0, 0.0, prob.w)]
        starts = list(profiles) + [lambda M, F=F: self._ms_start(prob, M, F) for F in loads]
        failure = "no start profile"
        for M in MULTIPLE_SHOOTING_SEGMENTS:   # each segment count, and the continuation, has its own budget
            self._budget = int(self.settings.max_integrations)
            segments = self._segments(prob, M)
            for start in starts:
                X0 = start(M)
                if X0 is None:
                    continue
                try:
                    found = self._ms_global(prob, segments, X0, reproducer)
                except CableConvergenceError as exc:
                    if self._budget is not None and self._budget < 0:
                        raise
                    failure = _reason(exc, reproducer)
                    continue
                if found is None:
                    failure = f"the hybrid method did not converge on {M} segments"
                    continue
                X, hybrid_iterations = found
                try:
                    X, out, J, it = self._ms_converge(prob, segments, X, reproducer)
                except CableConvergenceError as exc:
                    if self._budget is not None and self._budget < 0:
                        raise
                    failure = _reason(exc, reproducer)
                    continue
                return self._finish_ms(prob, segments, X, out, hybrid_iterations + it, top_v, end_v, reproducer)
        counts = MULTIPLE_SHOOTING_CONTINUATION_SEGMENTS
        if _norm(prob.D) <= ENDS_TOGETHER_FRACTION * prob.L:
            counts = counts[:1]   # the limit of ends together answers there, and the docked path stays as fast
        for M in counts:
            for widening in MULTIPLE_SHOOTING_WIDENINGS:   # each with its own budget
                self._budget = int(self.settings.max_integrations)
                try:
                    X, out, it = self._ms_span_continuation(prob, loads[0], reproducer, widening, M)
                except CableConvergenceError as exc:
                    failure = (f"{failure}; then continuation from a span widened {widening} on {M} segments: "
                               f"{_reason(exc, reproducer)}")
                    continue
                return self._finish_ms(prob, self._segments(prob, M), X, out, it, top_v, end_v, reproducer)
        raise CableConvergenceError(f"multiple shooting failed ({failure}); reproduce with: {reproducer}")

    def _ms_span_continuation(self, prob, load, reproducer, widening, M):
        """Multiple shooting with the ends first moved apart, then brought back.

        Ends (nearly) together in a current make a hairpin whose plane only the small span and the weight
        fix: no start profile is close enough for the hybrid method. With the ends MULTIPLE_SHOOTING_WIDENING
        L apart the hairpin is well defined; the span then follows the straight path to the true one
        (Newton from the last stage's solution moved by its first-order prediction, the step halved on
        failure). ``widening`` (one of MULTIPLE_SHOOTING_WIDENINGS) is the line the far end is moved along,
        away from the start: "across" the current (horizontally), "across and down" (45 degrees below that),
        or "along" the current.
        Returns (X, out, iterations) on M segments (one of MULTIPLE_SHOOTING_CONTINUATION_SEGMENTS)."""
        D = np.array(prob.D)
        V = np.array(_add_scaled(prob.V, 0.5 * prob.L, prob.G))
        across = np.cross(V, (0.0, 0.0, 1.0)) if np.linalg.norm(V[:2]) > 0.0 else np.array([1.0, 0.0, 0.0])
        across /= np.linalg.norm(across)
        if widening == "across and down":
            across = across + np.array([0.0, 0.0, 1.0])
        elif widening == "along" and np.linalg.norm(V) > 0.0:
            across = V
        across = across / np.linalg.norm(across)
        if float(D @ across) < 0.0:   # the far end moves away from the start
            across = -across
        wide = D + MULTIPLE_SHOOTING_WIDENING * prob.L * across

        first = prob.replaced(D=tuple(wide.tolist()))
        segments = self._segments(first, M)
        X0 = self._ms_start(first, M, load)   # the catenary across the current (see _multiple_shooting)
        if X0 is None:
            raise CableConvergenceError("no start profile for the widened span")
        found = self._ms_global(first, segments, X0, reproducer)
        if found is None:
            raise CableConvergenceError("the hybrid method did not converge on the widened span")
        X, out, J, total = self._ms_converge(first, segments, found[0], reproducer)
        X, out, _, it = self._ms_follow(prob, wide, X, J, reproducer)
        return X, out, total + it

    def _ms_follow(self, prob, start, X, J, reproducer):
        """Continuation of multiple shooting in the span: from a solution (X, its Jacobian J) with the far
        end at ``start`` [m] along the straight path to prob.D, Newton at each stage from the last one moved
        by its first-order prediction, the stage doubled after a success and halved after a failure (down
        to WARM_CONTINUATION_MIN_STEP). Returns (X, out, J, iterations) on X's segments."""
        M = X.shape[0]
        D, start = np.array(prob.D), np.asarray(start, dtype=float)
        E = np.zeros((3 * M, 3))
        E[3 * M - 3:] = np.eye(3)
        mu, dmu, total, out = 0.0, CONTINUATION_FIRST_STEP, 0, None
        while mu < 1.0:
            trial = min(1.0, mu + dmu)
            target = prob.replaced(D=tuple((start + trial * (D - start)).tolist()))
            predicted = X + (np.linalg.solve(J, E) @ ((trial - mu) * (D - start))).reshape(M, 3)
            try:
                Xn, outn, Jn, it = self._ms_converge(target, self._segments(target, M), predicted, reproducer)
            except CableConvergenceError:
                if self._budget is not None and self._budget < 0:
                    raise
                dmu *= 0.5
                if dmu < WARM_CONTINUATION_MIN_STEP:
                    raise
                continue
            X, out, J, mu, total = Xn, outn, Jn, trial, total + it
            dmu = min(2.0 * dmu, 1.0)
        return X, out, J, total

    def _warm_multiple_shooting(self, prob, top_v, end_v, reproducer):
        """Newton on the last solve's segments from its start tensions moved by the first-order prediction;
        if it fails, continuation in the span from the last solution (_ms_follow)."""
        warm = self._warm
        X_last, S, J = warm["ms"], warm["S"], warm["J"]
        M = X_last.shape[0]
        X0 = X_last + (S @ np.subtract(prob.D, warm["D"])).reshape(M, 3)
        segments = self._segments(prob, M)
        try:
            X, out, J, it = self._ms_converge(prob, segments, X0, reproducer, J=J)
        except CableConvergenceError:
            if self._budget is not None and self._budget < 0:
                raise
            # follow the last solution to this span (a move across a fold's fast change)
            X, out, J, it = self._ms_follow(prob, warm["D"], X_last, J, reproducer)
        return self._finish_ms(prob, segments, X, out, it, top_v, end_v, reproducer, J=J)

    def _finish_ms(self, prob, segments, X, out, iterations, top_v, end_v, reproducer, J=None):
        """The solution of multiple shooting, and the warm start: the segments' start tensions with the
        Jacobian and the sensitivity of the start tensions to the far end, S = dX/dD. After a cold solve
        the Jacobian is taken at the solution (the stiffness and the damping come from it, see exact());
        a warm solve keeps the one it converged with and takes the one at the solution on demand. When
        single shooting from the top is well conditioned there (the sensitivity of its miss, assembled from
        the segments' Jacobians, below MULTIPLE_SHOOTING_HANDBACK), the next solve starts single shooting."""
        M = X.shape[0]
        scale = max(float(np.abs(X).max()), abs(prob.w) * prob.L, TENSION_FLOOR)
        E = np.zeros((3 * M, 3))
        E[3 * M - 3:] = np.eye(3)   # the residual's derivative in the far end D is -E
        cache = {}

        def exact():
            # the Jacobian at the solution and, with relative drag, the derivatives in the end velocity: from
            # the top, v_end moves the gradient G by -dv/L, so segment k's water velocity V + s_k G by -s_k dv/L
            if "J" not in cache:
                seeds = None
                if self.params.relative_drag:
                    seeds = [tuple((0.0, 0.0, 0.0) + tuple(-k * seg.L / prob.L * e for e in unit)
                                   + tuple(-e / prob.L for e in unit) for unit in _UNIT_VECTORS)
                             for k, seg in enumerate(segments)]
                cache["J"] = self._ms_jacobian(segments, X, reproducer, velocity_seeds=seeds)
            return cache["J"]

        def stiffness():
            Jc, A_last, _ = exact()
            S = np.linalg.solve(Jc, E)
            return -A_last @ S[3 * M - 3:]

        def damping():
            Jc, A_last, (dR, dTL) = exact()
            dX = -np.linalg.solve(Jc, dR)
            return -(A_last @ dX[3 * M - 3:] + dTL)

        def nodes():
            # every segment's step nodes, shifted to its start along s and in space
            parts, s0, r0 = [], 0.0, np.zeros(3)
            for k, seg in enumerate(segments):
                part = _recorded_nodes(seg, X[k, 0], X[k, 1], X[k, 2])
                shifted = part[:-1].copy()
                shifted[:, 0] += s0
                shifted[:, 4:7] += r0
                parts.append(shifted)
                s0 += seg.L
                r0 = r0 + part[-1, 4:7]
            last = part[-1]
            parts.append([[prob.L, last[1], last[2], last[3], r0[0], r0[1], r0[2]]])
            return np.vstack(parts)

        if J is None:
            J = exact()[0]
            K = stiffness()
            stiffness_fn = lambda: K  # noqa: E731
        else:
            stiffness_fn = stiffness
        S = np.linalg.solve(J, E)
        T0 = tuple(X[0].tolist())
        TL = tuple(out[-1, 0:3].tolist())
        # single shooting's Jacobian d r(L)/d T(0), from the segments' blocks
        P, Jr = np.eye(3), np.zeros((3, 3))
        for k in range(M):
            Jr += J[3 * M - 3:, 3 * k:3 * k + 3] @ P
            if k < M - 1:
                P = J[3 * k:3 * k + 3, 3 * k:3 * k + 3] @ P
        sensitivity = float(np.linalg.norm(Jr)) * scale / prob.L
        X_frozen = X.copy()
        X_frozen.setflags(write=False)
        self._warm = {"key": self._key(prob), "flip": False, "D": prob.D, "T0": T0, "TL": TL, "ms": X_frozen,
                      "J": J, "S": S}
        if sensitivity <= MULTIPLE_SHOOTING_HANDBACK:
            try:
                self._warm = {"key": self._key(prob), "flip": False, "D": prob.D, "T0": T0, "TL": TL,
                              "Jinv": self._invert(Jr, T0, reproducer)}
            except CableConvergenceError:
                pass
        def refined_solution(fine, X_start):
            # the refined equations converged from X_start (a fold's segment can be far from linear there: one Newton
            # step overshot a case 1000-fold): Newton with the refined map's own Jacobian and a backtracking line
            # search, to its noise floor or until its step is ESTIMATE_CONTRACTION of the first
            weights = self._ms_weights(prob, M, scale)
            Xf = X_start
            outf = self._ms_sweep(fine, Xf, reproducer)
            R = self._ms_residual(prob, Xf, outf)
            merit, first = float(np.linalg.norm(R * weights)), None
            for _ in range(2 * ESTIMATE_ITERATIONS):
                Jf = self._ms_jacobian(fine, Xf, reproducer)[0]
                step = -np.linalg.solve(Jf, R).reshape(M, 3)
                for halving in range(SHOOTING_LINE_SEARCH_HALVINGS):
                    trial = Xf + 0.5 ** halving * step
                    out_t = self._ms_sweep(fine, trial, reproducer)
                    R_t = self._ms_residual(prob, trial, out_t)
                    merit_t = float(np.linalg.norm(R_t * weights))
                    if merit_t < merit:
                        break
                else:
                    break   # the noise floor of the refined map
                Xf, outf, R, merit = trial, out_t, R_t, merit_t
                size = float(np.abs(step).max())
                first = size if first is None else first
                if size <= ESTIMATE_CONTRACTION * first:
                    break
            return Xf, outf

        def error_estimate():
            # Richardson from the solution at half the steps. Until 2026-12-24 evening also the distance to the one at a
            # quarter: before the tension rule a fold's tip carried a discrete solution that halving removed only slowly
            # (ends 1.3e-3 L apart in 0.83 m/s: the default steps' and the half steps' solutions 9e-5 N apart, the
            # quarter steps' 7.6e-3 N away, the collocation reference 5.6e-3 N). With the tension and sensitivity rules
            # the quarter steps' distance is 1.012 times the half steps' (median; at most 2.02, on a 4e-9 N estimate)
            # over 130 multiple-shooting hairpins at span/L 1e-4 - 3e-2, as sixth order gives (1.015); it cost the
            # most expensive of the estimate's solves
            half = [_refined(seg) for seg in segments]
            X_half, out_half = refined_solution(half, X)
            return RICHARDSON_SIXTH_ORDER * max(float(np.linalg.norm(X_half[0] - X[0])),
                                                float(np.linalg.norm(out_half[-1, 0:3] - out[-1, 0:3])))

        R = self._ms_residual(prob, X, out)
        total_drag = (T0[0] - TL[0], T0[1] - TL[1], T0[2] - TL[2] - prob.w * prob.L)
        return CableSolution(top_v, T0, TL, total_drag, float(np.linalg.norm(R[3 * M - 3:])), iterations,
                             "multiple shooting", prob, nodes, stiffness_fn,
                             damping_fn=damping if self.params.relative_drag else None, error_fn=error_estimate)

    @staticmethod
    def _oriented(prob, flip):
        """The problem integrated from the top (flip False) or from the vehicle end (True): the
        reversed span, and the water velocity taken from the vehicle end, V + L G, with -G."""
        if not flip:
            return prob
        return prob.replaced(D=_scale(-1.0, prob.D), V=_add_scaled(prob.V, prob.L, prob.G), G=_scale(-1.0, prob.G))

    def _sensitivity(self, prob, reproducer):
        """Dimensionless size of the shooting Jacobian |d r(L)/d T(0)| |T(0)| / L at the guess."""
        T0 = self._initial_guess(prob, reproducer)
        try:
            TL, R = self._evaluate(prob, T0, reproducer)
            Jr, _ = self._fd_jacobian(prob, T0, TL, R, reproducer)
        except CableConvergenceError:   # the guess's integration exceeds max_steps: try this orientation last
            return math.inf
        scale = max(_norm(T0), abs(prob.w) * prob.L)
        value = _frobenius(Jr) * scale / prob.L
        return value if math.isfinite(value) else math.inf

    def _warm_continuation(self, prob, flip, reproducer):
        """Solve ``prob`` (in orientation ``flip``) by following the last solution along the straight
        path from its problem to this one: span, length and water velocity moved together by
        mu = 0 -> 1. A run moves its inputs continuously, so this finds the branch the cable is on
        where a direct warm solve fails (e.g. a slack cable that the relative drag streams into a
        hairpin). In the other orientation than the last solve's, it starts from the tension at
        that solve's far end, reversed (T'(s) = -T(L - s)), with a fresh Jacobian."""
        warm = self._warm
        L0, V0, G0 = warm["key"][0:3]
        start = prob.replaced(D=warm["D"], L=L0, V=V0, G=G0)
        T_start, Jinv = warm["T0"], warm["Jinv"]
        if flip != warm["flip"]:
            start = self._oriented(start, True)  # the reversal is its own inverse
            T_start, Jinv = _scale(-1.0, warm["TL"]), None
        D0, L0, V0, G0 = start.D, start.L, start.V, start.G

        def stage(mu):
            return prob.replaced(D=_add_scaled(D0, mu, _sub(prob.D, D0)), L=L0 + mu * (prob.L - L0),
                                 V=_add_scaled(V0, mu, _sub(prob.V, V0)), G=_add_scaled(G0, mu, _sub(prob.G, G0)))

        return self._follow(stage, T_start, Jinv, WARM_CONTINUATION_MIN_STEP, reproducer)

    def _follow(self, stage, T0, Jinv, min_step, reproducer):
        """Newton along the problems stage(mu), mu = 0 -> 1 (stage(1) the problem to solve), each from the
        solution of the last; the step in mu is halved on failure (CableConvergenceError below
        min_step) and doubled on success. Returns the _newton tuple of stage(1)."""
        mu, dmu, total_it = 0.0, CONTINUATION_FIRST_STEP, 0
        while True:
            trial = min(1.0, mu + dmu)
            try:
                T0n, TL, R, it, Jinv_n = self._newton(stage(trial), T0, Jinv, reproducer,
                                                      approach_iterations=STAGE_ITERATIONS)
            except CableConvergenceError:
                dmu *= 0.5
                if dmu < min_step:
                    raise
                continue
            T0, Jinv, mu, total_it = T0n, Jinv_n, trial, total_it + it
            if mu >= 1.0:
                return T0, TL, R, total_it, Jinv
            dmu = min(2.0 * dmu, 1.0)

    def _newton(self, prob, T0, Jinv, reproducer, approach_iterations=None, linearise=None):
        """Newton on T(0): finite-difference Jacobian when Jinv is None or progress is slow,
        Broyden updates otherwise. Returns (T0, T(L), R, iterations, Jinv).

        Converged when the miss is within position_tolerance and the next correction is below
        force_tolerance |T(0)| plus its round-off floor; that correction is then applied (see
        :meth:`_final_correction`). CableConvergenceError after max_iterations iterations, or
        after ``approach_iterations`` (if given) while the miss is still above position_tolerance.
        With the kernel loaded, the iterations with a Broyden inverse run in it (_kernel_newton: the same
        operations, so the same bits); the loop below then continues where they need a fresh Jacobian.
        Any change here, in _evaluate, _line_search, _broyden or _final_correction must be mirrored in
        cable_kernel.c (tethersim_cable_broyden). linearise: the orientation of ``prob`` when the solution's
        linearisation will likely be read: the kernel then verifies the last correction by the tangent
        integration _linearisation would make (see _kernel_newton).
        """
        st = self.settings
        max_iterations = int(st.max_iterations)
        first = 1
        rows = None   # the derivatives at T0, where its integration was the tangent one (linearise)
        if Jinv is not None and _kernel_broyden is not None and prob.max_steps <= KERNEL_MAX_STEPS:
            done, state = self._kernel_newton(prob, T0, Jinv, reproducer, approach_iterations, linearise)
            if done:
                return state
            T0, TL, R, rnorm, first, rows = state   # where the loop below takes a fresh Jacobian
            Jinv = None
        else:
            TL, R = self._evaluate(prob, T0, reproducer)
            rnorm = _norm(R)
        for it in range(first, max_iterations + 1):
            if approach_iterations is not None and it > approach_iterations and rnorm > st.position_tolerance:
                raise self._approach_error(approach_iterations, rnorm, T0, reproducer)
            fresh = Jinv is None
            if fresh:
                Jinv = self._invert(self._fd_jacobian(prob, T0, TL, R, reproducer)[0], T0, reproducer)
            step = _scale(-1.0, _matvec(Jinv, R))
            step_norm = _norm(step)
            final_trial = None
            if rnorm <= st.position_tolerance:
                floor = ROUNDOFF_MISS_FRACTION * prob.L * _frobenius(Jinv)
                threshold = st.force_tolerance * _norm(T0) + floor
                if step_norm <= threshold:
                    return self._final_correction(prob, T0, TL, R, rnorm, step, step_norm > floor, it, Jinv,
                                                  reproducer, linearise, rows)
                if linearise is not None and step_norm <= FINAL_TRIAL_FACTOR * threshold:
                    final_trial = linearise
            trial = self._line_search(prob, T0, step, rnorm, reproducer, full=fresh, linearise=final_trial)
            if trial is None:  # a stale (Broyden) Jacobian gave no decrease: refresh it
                Jinv = None
                continue
            T0n, TLn, Rn, rn, alpha, rows_n = trial
            if fresh and rn > rnorm and rnorm <= st.position_tolerance and \
                    step_norm <= STALL_FORCE_FRACTION * _norm(T0):
                # A fresh Jacobian cannot reduce an already small miss: the noise floor of the
                # discrete map (round-off, kinks of the drag law near a straight cable in line
                # with the current). Accept; the force is within |step| of the discrete solution.
                self._keep_rows(prob, T0, rows)
                return T0, TL, R, it - 1, Jinv
            Jinv = self._broyden(Jinv, _scale(alpha, step), _sub(Rn, R))
            if rn > BROYDEN_MIN_REDUCTION * rnorm:
                Jinv = None  # slow progress: fresh Jacobian next iteration (full Newton)
            T0, TL, R, rnorm, rows = T0n, TLn, Rn, rn, rows_n
        raise self._iterations_error(rnorm, T0, reproducer)

    def _kernel_newton(self, prob, T0, Jinv, reproducer, approach_iterations, linearise=None):
        """The iterations of _newton with a Broyden inverse, in the kernel (tethersim_cable_broyden, the same
        operations): (True, _newton's result), or (False, (T0, T(L), R, |R|, iteration)) where the loop
        continues with a fresh Jacobian. Raises what _newton (and _evaluate) would, with the same messages,
        and leaves the integration budget where they would.

        linearise (an orientation, or None): the integration that verifies the last correction, and a Newton step
        within FINAL_TRIAL_FACTOR of convergence, are then the tangent integration along _linearisation_seeds(L,
        linearise) (the same T(L) and r(L) to the bit, and their derivatives besides); where the result is such an
        integration's, self._fused = (prob, T0, rows) hands the derivatives to _finish, which then needs no
        integration of its own for the stiffness: one plain integration less (29 us) per warm solve whose
        linearisation is read. Which way it went changes no result. Where a fresh Jacobian is needed, the rows of
        the state handed back come with it (or None)."""
        st = self.settings
        max_iterations = int(st.max_iterations)
        state = _NewtonState(*T0, *_ZEROS7, *Jinv[0], *Jinv[1], *Jinv[2], 0.0, 0.0)
        settings = _NewtonSettings(st.position_tolerance, st.force_tolerance, prob.L, ROUNDOFF_MISS_FRACTION,
                                   LINE_SEARCH_ARMIJO, BROYDEN_MIN_REDUCTION, FINAL_TRIAL_FACTOR)
        budget = ctypes.c_longlong(0 if self._budget is None else self._budget)
        nt, packed, out = 0, None, None
        if linearise is not None:   # (3 or 6 seeds: one pass of at most TANGENTS_MAX)
            seeds, packed = self._linearisation_seeds(prob.L, linearise)
            nt = len(seeds)
            out = (ctypes.c_double * (7 + 6 * nt))()
        status = _kernel_broyden(prob.kernel_problem(), prob.max_steps, _Vector3(*prob.D), settings,
                                 max_iterations, -1 if approach_iterations is None else int(approach_iterations),
                                 ctypes.byref(budget), self._budget is not None, state, nt, packed, out)
        if self._budget is not None:
            self._budget = budget.value
        v = state[:]
        T0, TL, R = tuple(v[0:3]), tuple(v[3:6]), tuple(v[6:9])
        rnorm, it = v[9], int(v[19])
        rows = tuple(tuple(out[6 + nt * i:6 + nt * (i + 1)]) for i in range(6)) if v[_S_TANGENT] else None
        if status == _NEWTON_CONVERGED:
            self._keep_rows(prob, T0, rows)
            return True, (T0, TL, R, it, (tuple(v[10:13]), tuple(v[13:16]), tuple(v[16:19])))
        if status == _NEWTON_FRESH:
            return False, (T0, TL, R, rnorm, it, rows)
        if status == _NEWTON_APPROACH:
            raise self._approach_error(approach_iterations, rnorm, T0, reproducer)
        if status == _NEWTON_MAX_ITERATIONS:
            raise self._iterations_error(rnorm, T0, reproducer)
        if status == _NEWTON_BUDGET:
            raise self._budget_error(reproducer)
        raise self._step_limit_error(prob, v[20], T0, reproducer)

    def _keep_rows(self, prob, T0, rows):
        """Hand the tangent integration's derivatives at the result T0 (if any) to _finish."""
        if rows is not None:
            self._fused = (prob, T0, rows)

    def _final_correction(self, prob, T0, TL, R, rnorm, step, apply, it, Jinv, reproducer, linearise=None,
                          rows=None):
        """The converged result (T0, T(L), R, iterations, Jinv) at iteration ``it``.

        Stopping before the last correction would leave T(0) up to that correction away from the
        discrete solution, on the side the iteration came from, i.e. dependent on the warm-start
        history. So it is applied (``apply``: it is above the round-off floor) and verified by one
        more integration; the remaining error is the iteration's contraction (~1e-2) times the
        correction. The corrected point is kept unless its miss is larger (a correction that makes
        things worse is not trusted); either way the forces are those of an integration. linearise: as for
        _newton, that integration is then the tangent one (the same bits, see _kernel_newton); rows: the
        derivatives at T0 where its integration was the tangent one.
        """
        if apply:
            T0c = _add(T0, step)
            if linearise is None:
                (TLc, Rc), rows_c = self._evaluate(prob, T0c, reproducer), None
            else:
                TLc, Rc, rows_c = self._evaluate_linearised(prob, T0c, reproducer, linearise)
            if _norm(Rc) <= rnorm:
                self._keep_rows(prob, T0c, rows_c)
                return T0c, TLc, Rc, it, Jinv
        self._keep_rows(prob, T0, rows)
        return T0, TL, R, it - 1, Jinv

    @staticmethod
    def _invert(J, T0, reproducer):
        """Inverse of the 3x3 matrix J (row tuples or an array), or CableConvergenceError when it has none."""
        if isinstance(J, np.ndarray):
            J = J.tolist()
        Jinv = _inverse3(J)
        if Jinv is None:
            raise CableConvergenceError(
                f"singular shooting Jacobian at T(0) = {list(T0)!r} N; reproduce with: {reproducer}")
        if not _all_finite(Jinv):
            raise CableConvergenceError(
                f"non-finite shooting Jacobian at T(0) = {list(T0)!r} N; reproduce with: {reproducer}")
        return Jinv

    @staticmethod
    def _broyden(Jinv, dx, dR):
        """'Good' Broyden update of the inverse Jacobian (Sherman-Morrison form),
        Jinv + (dx - Jinv dR) (dx^T Jinv) / (dx^T Jinv dR), or None if it is not finite."""
        u = _matvec(Jinv, dR)
        denom = _dot(dx, u)
        if denom == 0.0 or not math.isfinite(denom):
            return None
        row = _vecmat(dx, Jinv)
        w = _sub(dx, u)
        updated = (_add_scaled(Jinv[0], w[0] / denom, row), _add_scaled(Jinv[1], w[1] / denom, row),
                   _add_scaled(Jinv[2], w[2] / denom, row))
        return updated if _all_finite(updated) else None

    def _line_search(self, prob, T0, step, rnorm, reproducer, full, linearise=None):
        """Backtracking along the Newton step: (T0, T(L), R, |R|, alpha, rows), or None when a
        stale Jacobian (full=False) gives no decrease in two tries. linearise (an orientation): the full step is
        integrated as _evaluate_linearised, whose derivatives are then rows (else None)."""
        alpha, rows = 1.0, None
        for _ in range(SHOOTING_LINE_SEARCH_HALVINGS if full else 2):
            T0n = _add_scaled(T0, alpha, step)
            if linearise is not None and alpha == 1.0:
                TLn, Rn, rows = self._evaluate_linearised(prob, T0n, reproducer, linearise)
            else:
                (TLn, Rn), rows = self._evaluate(prob, T0n, reproducer), None
            rn = _norm(Rn)
            if rn <= (1.0 - LINE_SEARCH_ARMIJO * alpha) * rnorm or rn == 0.0:
                return T0n, TLn, Rn, rn, alpha, rows
            alpha *= 0.5
        if full:
            return T0n, TLn, Rn, rn, alpha, rows  # accept the smallest step; max_iterations guards
        return None

    def _linearisation(self, prob, T0, flip, reproducer, rows=None):
        """(dT(L)/dT(0), dr(L)/dT(0), dT(L)/dv, dr(L)/dv) at T0, 3x3 (row tuples), from the forward sensitivities of
        the integration (_tangent: the exact derivatives of the discrete map, on the side of each of its
        branches the value takes), v the vehicle end's velocity at fixed T(0); the last two None without
        relative drag. The end velocity moves the water velocity V + s G: from the top, G by -dv/L; from
        the vehicle end, V by -dv and G by +dv/L. The central differences used before (12 integrations with
        relative drag, _central_linearisation) took twice as long and, where a kink of the step rule lies
        within their step, were up to 4.3 % off the differences of whole solves, which these match to
        3e-6 in 16 of such 17 cases (benchmarks/bench_cable_linearisation.py; tests/test_cable_coupling.py).
        One tangent integration counts as TANGENT_SWEEP_COST integrations of the budget. rows: that integration's
        derivatives where the solve made it already (_kernel_newton)."""
        self._charge(TANGENT_SWEEP_COST, reproducer)
        if rows is None:
            rows = self._tangent_at(prob, T0, flip, reproducer)[2]
        # rows: T(L) x y z, r(L) x y z; columns: the seeds (3x3 blocks as row tuples)
        JT, Jr = tuple(r[0:3] for r in rows[0:3]), tuple(r[0:3] for r in rows[3:6])
        if not self.params.relative_drag:
            return JT, Jr, None, None
        return JT, Jr, tuple(r[3:6] for r in rows[0:3]), tuple(r[3:6] for r in rows[3:6])

    def _linearisation_seeds(self, L, flip):
        """(seeds, their kernel array) of _linearisation for a cable of length L in orientation flip: dT(0) and,
        with relative drag, the end velocity (the seeds of the first solve of each length and orientation are
        kept)."""
        key = (L, flip, self.params.relative_drag)
        kept = self._seeds_kept.get(key)
        if kept is None:
            seeds = _TENSION_SEEDS
            if key[2]:
                if flip:
                    seeds += tuple((0.0, 0.0, 0.0) + _scale(-1.0, e) + _scale(1.0 / L, e) for e in _UNIT_VECTORS)
                else:
                    seeds += tuple((0.0,) * 6 + _scale(-1.0 / L, e) for e in _UNIT_VECTORS)
            kept = seeds, (_seed_array(seeds) if _kernel_tangent is not None else None)
            if len(self._seeds_kept) >= LINEARISATION_SEEDS_KEPT:   # a winch paying out: a length per solve
                self._seeds_kept.clear()
            self._seeds_kept[key] = kept
        return kept

    def _central_linearisation(self, prob, T0, flip, reproducer):
        """_linearisation by central differences (6 integrations, 12 with relative drag), for where the
        discrete map has no derivative at T0 (see _finish)."""
        TL, R = self._evaluate(prob, T0, reproducer)
        Jr, JT = self._fd_jacobian(prob, T0, TL, R, reproducer, central=True, relative_step=STIFFNESS_FD_RELATIVE_STEP)
        if not self.params.relative_drag:
            return JT, Jr, None, None
        dR, dTL = np.empty((3, 3)), np.empty((3, 3))
        delta = VELOCITY_FD_STEP
        for j in range(3):
            e = [0.0, 0.0, 0.0]
            e[j] = delta
            moved = []
            for sign in (1.0, -1.0):
                dv = _scale(sign, e)
                if flip:
                    varied = prob.replaced(V=_sub(prob.V, dv), G=_add_scaled(prob.G, 1.0 / prob.L, dv))
                else:
                    varied = prob.replaced(G=_add_scaled(prob.G, -1.0 / prob.L, dv))
                moved.append(self._evaluate(varied, T0, reproducer))
            (TLp, Rp), (TLm, Rm) = moved
            width = 2.0 * delta
            dTL[:, j] = [(a - b) / width for a, b in zip(TLp, TLm)]
            dR[:, j] = [(a - b) / width for a, b in zip(Rp, Rm)]
        return JT, Jr, tuple(map(tuple, dTL.tolist())), tuple(map(tuple, dR.tolist()))

    def _finish(self, prob, flip, top_v, end_v, T0, TL, R, iterations, Jinv, reproducer, cold):
        """Build the solution from the last evaluation and store the warm start.

        (T0 ... Jinv are the tuple returned by _newton, in the orientation ``flip``.) After a
        cold solve the Jacobians are recomputed at the converged T(0) (_linearisation: one tangent
        integration): they give the stiffness and an accurate predictor for the next, warm,
        solve. After a warm solve the Broyden-updated inverse is kept and the stiffness is
        computed on demand.
        """
        total_drag = (T0[0] - TL[0], T0[1] - TL[1], T0[2] - TL[2] - prob.w * prob.L)

        def nodes():
            # the step nodes of the last evaluation: the same integration again, now recorded
            return _recorded_nodes(prob, T0[0], T0[1], T0[2])

        cache = {}
        # the derivatives are taken at T(0) itself, so that the solve's own verifying integration can be their tangent
        # integration (_kernel_newton). (Until 2026-12-24 at T(0) rounded to a grid of 1e-9 |T(0)|, which made two
        # histories' stiffness the same to the bit where they differ in T(0)'s last bits; the exact derivatives of the
        # tangent integration differ there by round-off only: tests/test_cable_coupling.py, 1e-8.)
        fused, self._fused = self._fused, None
        if fused is not None and (fused[0] is not prob or fused[1] != T0):
            fused = None
        self._linearisation_read = False

        def linearisation():
            # (dT(L)/dT(0), the inverse of dr(L)/dT(0), and with relative drag the derivatives of T(L) and r(L) in
            # the end velocity at fixed T(0)) from one tangent integration at T0 (the solve's own, when it made it),
            # computed once for the stiffness, the damping and (after a cold solve) the warm start
            if "J" not in cache:
                JT, Jr, dTL, dR = self._linearisation(prob, T0, flip, reproducer,
                                                      None if fused is None else fused[2])
                try:
                    Jr_inv = self._invert(Jr, T0, reproducer)
                except CableConvergenceError:
                    # the map has no derivative here: a tension through exactly zero (a vertical cable folded
                    # on itself), where the position grows as |P| log |P| in the lateral tension P and the
                    # tangent's lateral columns are 0; central differences give its secants instead
                    JT, Jr, dTL, dR = self._central_linearisation(prob, T0, flip, reproducer)
                    Jr_inv = self._invert(Jr, T0, reproducer)
                cache["J"] = JT, Jr_inv, dTL, dR
                warm = cache.get("warm")
                if warm is not None and self._warm is warm:
                    # still this solve's warm start: the next solve predicts and iterates with the exact
                    # inverse Jacobian at this solution instead of the Broyden estimate (a warm solve after a
                    # 1 cm move then takes 2 integrations instead of 3; the answer is the same to round-off)
                    warm["Jinv"] = Jr_inv
                    predict_velocity(warm)
            return cache["J"]

        def end_velocity_derivative():
            # dT(0)/dv at fixed end position: T(0) follows through r(L) = D, -(dr(L)/dT(0))^-1 dR/dv|T(0) (computed
            # once: the warm start's prediction and the damping both read it)
            if "dT0_dv" not in cache:
                _, Jr_inv, _, dR = linearisation()
                cache["dT0_dv"] = _matmul(_negated(Jr_inv), dR)
            return cache["dT0_dv"]

        def predict_velocity(warm):
            # with relative drag the warm start also predicts the effect of a change of the end velocity alone
            # (_warm_guess; in the hover run 1.7 iterations per solve instead of 2.7, benchmarks/bench_master.py)
            if self.params.relative_drag:
                warm["dT0_dv"] = end_velocity_derivative()

        def stiffness_from(JT, Jr_inv, *_):
            # From the top: end_force = -T(L), T(0) follows the end through r(L) = D,
            #   K = -(dT(L)/dT(0)) (dr(L)/dT(0))^-1.
            # From the vehicle end: end_force = T(0) and D = top - end, so K = -(dr(L)/dT(0))^-1.
            return _negated(Jr_inv if flip else _matmul(JT, Jr_inv))

        def damping():
            # The end force is -T(L) (from the top: C = -(dT(L)/dT(0) dT(0)/dv + dT(L)/dv|T(0))) or T(0)
            # (C = dT(0)/dv).
            self._linearisation_read = True
            JT, _, dTL, _ = linearisation()
            dT0 = end_velocity_derivative()
            if flip:
                return dT0
            return _negated(tuple(_add(a, b) for a, b in zip(_matmul(JT, dT0), dTL)))

        previous, key = self._warm, self._key(prob)
        if cold:
            JT, Jinv, *_ = linearisation()
            K = stiffness_from(JT, Jinv)

            def stiffness():
                self._linearisation_read = True
                return K
        else:
            def stiffness():
                self._linearisation_read = True
                return stiffness_from(*linearisation())

            # Secant update along the actual move of the end: the next prediction T0 + Jinv dD
            # is then exact to second order for a smoothly moving vehicle.
            if previous is not None and previous["key"] == key and previous["flip"] == flip:
                updated = self._broyden(Jinv, _sub(T0, previous["T0"]), _sub(prob.D, previous["D"]))
                Jinv = Jinv if updated is None else updated
        def error_estimate():
            # chord-Newton steps of the refined map from this solution until the next step is below
            # ESTIMATE_CONTRACTION of the first (that step is not taken: it is within the estimate's two digits),
            # at most ESTIMATE_ITERATIONS; with the exact inverse Jacobian at this solution where the stiffness or
            # damping was read, else this solve's (a warm solve's Broyden estimate). Where the map is nearly linear
            # that is two refined integrations. Until 2026-12-24 the test was the miss falling 100-fold, which on
            # folded and slack cables stopped early: 0.91 - 2.86 times the converged refined solution's Richardson
            # estimate on the along-current regime, where this is within 0.994 - 1.019 on every regime
            # (benchmarks/bench_cable_domain.py --estimate 60 --seed 1); replaying the main job's hover, 2.21 refined
            # integrations per estimate became 2.00
            fine = _refined(prob)
            T0f = T0
            TLf, Rf = self._evaluate(fine, T0f, reproducer)
            chord = cache["J"][1] if "J" in cache else Jinv
            first = None
            for _ in range(ESTIMATE_ITERATIONS):
                step = _scale(-1.0, _matvec(chord, Rf))
                size = _norm(step)
                if first is None:
                    first = size
                elif size <= ESTIMATE_CONTRACTION * first:   # what is left is below 1 % of the first step: done
                    break
                T0f = _add(T0f, step)
                TLf, Rf = self._evaluate(fine, T0f, reproducer)
            return RICHARDSON_SIXTH_ORDER * max(_norm(_sub(T0f, T0)), _norm(_sub(TLf, TL)))

        # the last solves of this cable along its path (newest first, at most WARM_HISTORY), for _warm_guess's
        # extrapolation: a cold solve starts a new one, as does a change of length, orientation or water at the top
        entry = (prob.D, T0, prob.top_water[1])
        history = (entry,)
        # (only a single-shooting warm start has a history: the others, multiple shooting's and the limit's, lack it)
        if not cold and previous is not None and "history" in previous and previous["flip"] == flip \
                and previous["key"][0] == prob.L and previous["top_water"][0] == prob.top_water[0] \
                and previous["key"][KEY_MODEL] == key[KEY_MODEL]:
            history = (entry,) + previous["history"][:WARM_HISTORY - 1]
        # all immutable (tuples): the warm start is stored without copies
        self._warm = cache["warm"] = {"key": key, "flip": flip, "D": prob.D, "T0": T0, "TL": TL,
                                      "Jinv": Jinv, "top_water": prob.top_water, "history": history}
        if cold:
            predict_velocity(self._warm)
        return CableSolution(end_v if flip else top_v, T0, TL, total_drag, _norm(R), iterations,
                             "shooting", prob, nodes, stiffness, flipped=flip,
                             damping_fn=damping if self.params.relative_drag else None, error_fn=error_estimate)
