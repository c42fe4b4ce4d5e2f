"""Slow comparison of the cable core with MoorDyn (PyPI moordyn 2.x, lumped-mass dynamics run to
steady state in a uniform current). Run with: pytest -m slow tests/test_cable_moordyn.py

Tolerance 1 % (issue 2): MoorDyn's 40-segment lumped-mass discretisation, its drag on the
stretched segment length and its finite steady-state threshold (1e-4 over 50 s) each differ
from the continuous quasi-static model by a fraction of that.
"""

import numpy as np
import pytest

from cable_reference import moordyn_forces
from tethersim.cores.cable import CableParams, CableSolver

TOP = np.zeros(3)


@pytest.mark.slow
@pytest.mark.parametrize("end,current", [
    ((20.0, 0.0, 40.0), (0.3, 0.0, 0.0)),     # cross current in the plane of the span
    ((0.0, 10.0, 50.0), (0.0, 0.3, 0.3)),     # current with a vertical component
    ((30.0, 20.0, 30.0), (-0.2, 0.4, 0.0)),   # 3-D: current oblique to the span
])
def test_matches_moordyn_steady_state(end, current, tmp_path):
    params = CableParams()
    sol = CableSolver(params).solve(TOP, end, current)
    md_top, md_end = moordyn_forces(params, TOP, end, current, tmp_path)
    assert np.linalg.norm(sol.top_force - md_top) <= 0.01 * np.linalg.norm(md_top)
    assert np.linalg.norm(sol.end_force - md_end) <= 0.01 * np.linalg.norm(md_end)
