"""Drag relative to the cable's motion (CableParams.relative_drag = 1) against an independent reference.

The water velocity seen by the cable at arc length s (from the top) is
V(s) = V_c - (v_top + (s/L) (v_end - v_top)). The reference, tests/relative_drag_reference.py,
solves the same boundary value problem with scipy only and none of tethersim.cores.cable's code:
DOP853 at rtol 1e-12 shooting from the top, restarted at the kinks of the load, started from a
solve_bvp collocation solution and polished by chord-Newton on T(0). Its own accuracy on these
cases is about 1e-12 of the compared scale (rtol 1e-13, shooting from the vehicle end, another
starting point and solve_bvp at tol 1e-10 all agree with it to <= 7.6e-13;
``python tests/relative_drag_reference.py`` prints the table).

Tolerance: 1e-7 of max(|F_ref|, |w| L) on each end force (issue 13's target), default SolverSettings, for the
sinking 0.10 N/m tether the cases were designed with (measured with the sixth-order scheme at most 1.7e-8; with
RK4 4.9e-7, against the 1e-6 asserted then). The default, slightly buoyant tether (-0.034 N/m) is checked on the
same cases at 2e-7: the floor |w| L of the error scale is three times smaller there (with RK4 at most 3.2e-6 N,
surge_with_current's top force, read 1.44e-6).

Origin of the speeds: the system study of README.md ("System files and the master"): 0.3 m/s
current towards north, vehicle speed through the water 0.43-0.50 m/s in surge and turning,
0.29 m/s in heave, vehicle starting 30 m below the top of a 60 m cable; the towed cases are a
support vessel under way at 1-2 knots (0.5-1 m/s) with the vehicle holding station.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import pytest

from cable_reference import reference_shooting
from relative_drag_reference import catenary_forces, reference_relative, scaled_error
from tethersim.cores.cable import CableParams, CableSolver

TOLERANCE = 1.0e-7
#: the tolerance for the default buoyant tether (see the module docstring)
BUOYANT_TOLERANCE = 2.0e-7
SINKING = 0.10
ROUNDOFF = 1.0e-12
ORIGIN = (0.0, 0.0, 0.0)
REST = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Case:
    """One relative-drag case: positions [m], velocities [m/s], NED; default 60 m umbilical."""

    name: str
    end: tuple
    current: tuple
    end_velocity: tuple = REST
    top_velocity: tuple = REST
    top: tuple = ORIGIN
    EA: float = 1.0e5
    wet_weight: float = SINKING
    params: CableParams = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "params", CableParams(EA=self.EA, wet_weight=self.wet_weight))


CASES = [
    # surge with the current: 0.5 m/s through the water + 0.3 m/s current = 0.8 m/s over ground,
    # northwards; relative velocity at the vehicle end (-0.5, 0, 0), at the top (0.3, 0, 0)
    Case("surge_with_current", (20.0, 0.0, 40.0), (0.3, 0.0, 0.0), end_velocity=(0.8, 0.0, 0.0)),
    # surge against the current at 0.5 m/s over ground: relative 0.8 m/s at the vehicle end
    Case("surge_against_current", (20.0, 0.0, 40.0), (0.3, 0.0, 0.0), end_velocity=(-0.5, 0.0, 0.0)),
    # heave manoeuvre: diving at 0.3 m/s (vertical relative flow along most of the cable)
    Case("heave_down", (15.0, 0.0, 35.0), (0.3, 0.0, 0.0), end_velocity=(0.0, 0.0, 0.3)),
    # fast ascent 0.6 m/s, inextensible cable (EA = 0), end off the current's plane
    Case("ascent_inextensible", (15.0, 5.0, 35.0), (0.3, 0.0, 0.0), end_velocity=(0.0, 0.0, -0.6), EA=0.0),
    # sway across the current at 1.0 m/s (the sway manoeuvre's top speed over ground)
    Case("sway_across_current", (20.0, 10.0, 40.0), (0.3, 0.0, 0.0), end_velocity=(0.0, 1.0, 0.0)),
    # towed: top (ship) under way north at 1 m/s, vehicle holding station astern, no current
    Case("towed_1mps", (-30.0, 0.0, 35.0), REST, top_velocity=(1.0, 0.0, 0.0)),
    # towed at 0.5 m/s with a 0.2 m/s cross current, vehicle at rest
    Case("towed_0.5mps_cross_current", (-15.0, 10.0, 35.0), (0.0, 0.2, 0.0), top_velocity=(0.5, 0.0, 0.0)),
    # both ends moving: ship at 0.6 m/s north, vehicle following with a sideways and vertical part
    Case("both_moving", (25.0, 10.0, 30.0), (0.2, 0.1, 0.0), end_velocity=(0.4, 0.3, 0.1),
         top_velocity=(0.6, 0.0, 0.0)),
    # taut-ish: span 58.3 m of 60 m (0.97 L), vehicle climbing obliquely against the current
    Case("taut_climbing", (45.0, 0.0, 37.0), (0.3, 0.0, 0.0), end_velocity=(0.3, 0.0, -0.3)),
    # slack: span 23.7 m of 60 m (0.39 L), vehicle swaying at 0.3 m/s
    Case("slack_sway", (8.0, 4.0, 22.0), (0.3, 0.0, 0.0), end_velocity=(0.0, 0.3, 0.0)),
    # vehicle drifting with a 0.5 m/s current: V(L) = 0 exactly at the vehicle end
    Case("drifting_cancels_at_end", (25.0, 0.0, 35.0), (0.5, 0.0, 0.0), end_velocity=(0.5, 0.0, 0.0)),
    # vehicle slightly faster than the 0.4 m/s current: V(s) = 0 at s = (0.4/0.45) L = 53.3 m
    Case("cancels_near_end", (20.0, -5.0, 40.0), (0.4, 0.0, 0.0), end_velocity=(0.45, 0.0, 0.0)),
    # the standard surge at t = 2.1 s with relative drag (h = 0.1 s): the slack cable streamed into a hairpin
    # (minimum tension 0.1 N), where shooting from either end fails; the solver's collocation fallback
    # finds it (shooting alone ended in CableConvergenceError here)
    Case("surge_start_hairpin", (0.8781535353655556, 0.0, 29.823670245463013), (0.3, 0.0, 0.0),
         end_velocity=(0.7699623602674759, 0.0, -0.11764579057561858)),
]
IDS = [c.name for c in CASES]


@functools.lru_cache(maxsize=None)
def reference(case):
    return reference_relative(case.params, case.top, case.end, case.current, case.top_velocity, case.end_velocity)


def relative_params(case, relative_drag):
    return CableParams(EA=case.EA, wet_weight=case.wet_weight, relative_drag=relative_drag)


@pytest.mark.parametrize("wet_weight, tolerance", [(SINKING, TOLERANCE), (CableParams().wet_weight, BUOYANT_TOLERANCE)],
                         ids=["sinking", "default_buoyant"])
@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_relative_drag_matches_independent_reference(case, wet_weight, tolerance):
    """Cold solve with relative_drag = 1 vs the reference: both end forces within the tolerance."""
    case = dataclasses.replace(case, wet_weight=wet_weight)
    sol = CableSolver(relative_params(case, 1)).solve(case.top, case.end, case.current,
                                                      top_velocity=case.top_velocity,
                                                      end_velocity=case.end_velocity)
    ref_end, ref_top = reference(case)
    e_end = scaled_error(sol.end_force, ref_end, case.params)
    e_top = scaled_error(sol.top_force, ref_top, case.params)
    assert e_end <= tolerance, f"end force {sol.end_force} vs reference {ref_end}: {e_end:.2e}"
    assert e_top <= tolerance, f"top force {sol.top_force} vs reference {ref_top}: {e_top:.2e}"


@pytest.mark.parametrize("case", [CASES[1], CASES[5], CASES[7]], ids=[CASES[i].name for i in (1, 5, 7)])
def test_relative_drag_off_ignores_velocities(case):
    """relative_drag = 0: the end velocities are ignored, the forces are those of ends at rest
    (to round-off, 1e-12 relative)."""
    solver = CableSolver(relative_params(case, 0))
    moving = solver.solve(case.top, case.end, case.current, top_velocity=case.top_velocity,
                          end_velocity=case.end_velocity)
    still = CableSolver(relative_params(case, 0)).solve(case.top, case.end, case.current)
    for a, b in ((moving.end_force, still.end_force), (moving.top_force, still.top_force)):
        assert scaled_error(a, b, case.params) <= ROUNDOFF


# --- the reference itself (needs no relative-drag API) ---------------------------------------
@pytest.mark.parametrize("params,end", [
    (CableParams(wet_weight=SINKING), (20.0, 10.0, 40.0)),       # moderate 3-D span (GRID_GEOMETRY of test_cable.py)
    (CableParams(EA=0.0, wet_weight=SINKING), (47.9, 0.0, 36.0)),  # nearly taut, inextensible
    (CableParams(), (20.0, 10.0, 40.0)),                         # the default, buoyant tether
])
def test_reference_without_any_velocity_is_the_closed_form_catenary(params, end):
    """V(s) = 0 everywhere (no current, ends at rest): the reference's shooting equals its own
    closed-form elastic catenary to 1e-12 (both written in tests/relative_drag_reference.py)."""
    ref_end, ref_top = reference_relative(params, ORIGIN, end)
    cat_end, cat_top = catenary_forces(params, ORIGIN, end)
    assert scaled_error(ref_end, cat_end, params) <= ROUNDOFF
    assert scaled_error(ref_top, cat_top, params) <= ROUNDOFF


def test_reference_with_ends_at_rest_is_the_uniform_current_reference():
    """Ends at rest: the same problem as tests/cable_reference.reference_shooting (a separate
    scipy implementation, accepted there at a miss of 1e-10 L): agreement to 1e-9."""
    params = CableParams(wet_weight=SINKING)
    end, current = (40.0, 30.0, 10.0), (1.0, 0.5, 0.2)   # drag >> weight (CURRENT_CASES of test_cable.py)
    ref_end, ref_top = reference_relative(params, ORIGIN, end, current)
    old_end, old_top = reference_shooting(params, ORIGIN, end, current, ref_top)
    assert scaled_error(ref_end, old_end, params) <= 1e-9
    assert scaled_error(ref_top, old_top, params) <= 1e-9
