"""Folded cables against an independent reference: tests/folded_reference.py (MoorDyn dynamic relaxation for
the branch, solve_bvp collocation split at the fold to tol 1e-10, multiple shooting with DOP853 at rtol 1e-12;
own accuracy better than 1e-13 on these cases, none of tethersim.cores.cable's code).

The reference takes 8-12 s a case (MoorDyn settling), so the default run compares with its forces as printed
by ``python tests/folded_reference.py`` (12 significant digits, FOLDED_REFERENCE below); the slow test
recomputes them and checks the table.
"""

from __future__ import annotations

import numpy as np
import pytest

from folded_reference import CASES, folded_reference
from tethersim.cores.cable import CableParams, CableSolver

TOP = (0.0, 0.0, 0.0)
#: (top force, end force) [N, NED] of folded_reference for CASES, default cable (buoyant, 60 m, EA 1e5 N),
#: uniform current, the cable at rest.
FOLDED_REFERENCE = {
    "A": ((1.74677475421, 0.0, -0.300132648102), (1.80968862083, 0.0, -0.310948909544)),
    "B": ((4.14990883776, 0.0, -0.443042849845), (4.21072287554, 0.0, -0.45022905422)),
    "C": ((2.46536307447, 0.481682887305, 0.281367922539), (2.45769650202, 0.480207189505, 0.280493429597)),
    "D": ((-1.58677429173, -5.3026584946, -1.82658401625), (-1.54042040765, -5.46470648485, -1.89681210756)),
    "E": ((-8.19271199414, 4.20474718374, -3.00592869428), (-8.022080171, 4.85059899006, -2.73003044846)),
    "F": ((0.349633352798, 9.67111128637, -0.118736707353), (-0.200031049265, 9.49769886954, -0.981547024556)),
}
#: At the default steps the folded cases are 1.8e-8 to 9.1e-8 off the reference (relative to max(|F|, |w| L);
#: with RK4 1.8e-6 to 4.3e-6, asserted at 1e-5 then; the sixth-order scheme without the step rule on the tension's
#: change, TENSION_TURN_FACTOR, 3.1e-8 to 1.9e-6). Asserted at issue 13's 1e-6 for folded cables, and the solution's
#: error estimate must give that error (within ESTIMATE_FACTOR; measured 1.00-1.02, with RK4 0.89-2.4).
DEFAULT_TOLERANCE = 1e-6
ESTIMATE_FACTOR = 3.0
#: With finer steps (turn_per_step 0.05, max_step_length 2.5 m, load_change_per_step 1e-2/16: a quarter of RK4's
#: defaults) the error was measured 4.6e-9 to 5.7e-8 with RK4, within the issue's 1e-7 accuracy target.
FINE_TOLERANCE = 1e-7
PARAMS = CableParams(relative_drag=0)


def _error(sol, reference):
    top, end = (np.array(v) for v in reference)
    scale = max(np.linalg.norm(top), np.linalg.norm(end), abs(PARAMS.wet_weight) * PARAMS.length)
    absolute = max(np.linalg.norm(sol.top_force - top), np.linalg.norm(sol.end_force - end))
    return absolute, absolute / scale


@pytest.mark.parametrize("name, end, current", CASES, ids=[c[0] for c in CASES])
def test_folded_cables_match_the_independent_reference(name, end, current):
    """Every folded case converges (single shooting cannot: multiple shooting does, F excepted) within
    DEFAULT_TOLERANCE of the reference, and its error estimate is the size of its true error."""
    sol = CableSolver(PARAMS).solve(TOP, end, current)
    absolute, relative = _error(sol, FOLDED_REFERENCE[name])
    assert relative <= DEFAULT_TOLERANCE, (name, sol.method, relative)
    assert absolute / ESTIMATE_FACTOR <= sol.error_estimate <= ESTIMATE_FACTOR * absolute, \
        (name, sol.method, sol.error_estimate, absolute)


@pytest.mark.parametrize("name, end, current", CASES, ids=[c[0] for c in CASES])
def test_folded_cables_with_finer_steps_meet_the_tolerance(name, end, current):
    """The same cases with every step a quarter as long: within FINE_TOLERANCE."""
    from tethersim.cores.cable import SolverSettings

    fine = SolverSettings(turn_per_step=0.05, max_step_length=2.5, load_change_per_step=1e-2 / 16)
    sol = CableSolver(PARAMS, fine).solve(TOP, end, current)
    assert _error(sol, FOLDED_REFERENCE[name])[1] <= FINE_TOLERANCE, (name, sol.method)


@pytest.mark.slow
@pytest.mark.parametrize("name, end, current", CASES, ids=[c[0] for c in CASES])
def test_folded_reference_table_is_what_the_reference_computes(name, end, current):
    end_force, top_force, info = folded_reference(PARAMS, TOP, end, current)
    top, ref_end = FOLDED_REFERENCE[name]
    assert np.allclose(top_force, top, rtol=0, atol=1e-10) and np.allclose(end_force, ref_end, rtol=0, atol=1e-10)
    assert info["accuracy"] <= 1e-12
