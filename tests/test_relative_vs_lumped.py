"""Drag relative to the moving cable (CableParams.relative_drag = 1) against the lumped-mass cable in a steady tow.

When the top and the vehicle end move at the same constant velocity v, the whole cable moves uniformly, the
linear velocity profile of relative_drag = 1 is exact (v(s) = v for every s), and the quasi-static cable must
give the settled force of the dynamic (MoorDyn) cable: the water velocity relative to the cable is V_c - v
everywhere. The paper's model (relative_drag = 0, the current alone) is wrong by a computable amount.

The tow (see steady_tow): the lumped-mass line is created at rest in the relative current V_c - v, from the
quasi-static shape there (the steady tow seen from the cable, to shorten the transient), and then towed for
``duration`` s in the real current V_c with both ends moving at v; its forces at the end are compared with the
quasi-static solve at the final positions. benchmarks/bench_relative_vs_lumped.py prints the same comparison
for more tow velocities, at 50 and 100 segments.

Tolerance (TOLERANCE): what is left between the two models is the lumped line's discretisation plus what
has not settled. Measured (benchmarks/bench_relative_vs_lumped.py, part 1a) for the 0.5 m/s tow of the test,
50 segments: relative force differences 6.5e-4 (end) and 1.8e-3 (top) after 120 s, 8.7e-4 and 1.7e-3 after
200 s; towed 200 s with 100 segments 1.3e-4 and 4.4e-4 (the difference shrinks with the segment count: it is
the lumped line's discretisation, not the model). Over all the benchmark's tows (relative currents 0 to
0.8 m/s) the 50-segment difference is at most 2.6e-3 (6.4e-4 at 100 segments); the same line at rest in the
relative current agrees with the towed one to 2e-4 (Galilean invariance of the lumped model). The force
changes by 1e-4 over the last 10 % of a 120 s tow (3.7e-5 of a 200 s one). TOLERANCE = 5e-3 is about twice
the largest 50-segment discretisation difference measured; relative_drag = 0 is off by 3.3 (end) and 1.9
(top) here, some 400 times the tolerance.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tethersim.cores.cable import CableParams, CableSolver

pytest.importorskip("moordyn")

from tethersim.cores.lumped import LumpedCable, LumpedParams  # noqa: E402

#: [m/s, NED] the standard scenario's current (models/Current.ssv)
CURRENT = (0.3, 0.0, 0.0)
#: relative force difference allowed between the quasi-static cable with relative drag and the settled
#: 50-segment lumped-mass cable in a steady tow (see the module docstring for the measured figures)
TOLERANCE = 5.0e-3
#: largest relative change of the lumped forces over the last 10 % of the tow accepted as settled
SETTLED = 1.0e-3


def relative_difference(a, b) -> float:
    """|a - b| / |b|."""
    return float(np.linalg.norm(np.asarray(a, float) - np.asarray(b, float)) / np.linalg.norm(b))


@dataclasses.dataclass(frozen=True)
class Tow:
    """One steady tow. Forces [N, NED] of the cable ON the vehicle end (end) and ON the top (top): of the lumped
    line at the end of the tow (lumped_*), of the same line at rest in V_c - v before the tow (rest_*), of the
    quasi-static cable at the final positions with relative_drag = 1 (rd1_*) and 0 (rd0_*). settle_change:
    largest relative change of the lumped end or top force over the last 10 % of the tow."""

    velocity: tuple
    top: tuple
    end: tuple
    duration: float
    n_segments: int
    lumped_end: np.ndarray
    lumped_top: np.ndarray
    rest_end: np.ndarray
    rest_top: np.ndarray
    rd1_end: np.ndarray
    rd1_top: np.ndarray
    rd0_end: np.ndarray
    rd0_top: np.ndarray
    settle_change: float

    def error(self, model: str, where: str) -> float:
        """Relative difference of model ("rd0", "rd1", "rest") to the towed lumped line at where ("end", "top")."""
        return relative_difference(getattr(self, f"{model}_{where}"), getattr(self, f"lumped_{where}"))


def steady_tow(velocity, behind=10.0, depth=30.0, current=CURRENT, duration=120.0, n_segments=50,
               step=0.1) -> Tow:
    """Tow the top (from the origin) and the vehicle end (``depth`` m below the top and ``behind`` m behind it,
    against the horizontal tow direction) both at ``velocity`` [m/s, NED] for ``duration`` s in ``current``."""
    v = np.asarray(velocity, float)
    horizontal = np.array([v[0], v[1], 0.0])
    direction = horizontal / np.linalg.norm(horizontal) if np.linalg.norm(horizontal) > 0 else np.zeros(3)
    top0 = np.zeros(3)
    end0 = top0 - behind * direction + np.array([0.0, 0.0, depth])
    relative = np.asarray(current, float) - v
    start = CableSolver(CableParams(relative_drag=0)).solve(top0, end0, relative)
    line = LumpedCable(LumpedParams(n_segments=n_segments), top0, end0, relative,
                       initial_shape=start.shape(n_segments + 1))
    try:
        rest_end, rest_top = line.end_force, line.top_force
        n = int(round(duration / step))
        history = []
        for k in range(1, n + 1):
            t = k * step
            line.step(step, top0 + v * t, end0 + v * t, v, current=current)
            history.append((line.end_force, line.top_force))
        lumped_end, lumped_top = history[-1]
        earlier = history[int(round(0.9 * n)) - 1]
        settle = max(relative_difference(lumped_end, earlier[0]), relative_difference(lumped_top, earlier[1]))
    finally:
        line.close()
    top1, end1 = top0 + v * n * step, end0 + v * n * step
    rd1 = CableSolver(CableParams(relative_drag=1)).solve(top1, end1, current, top_velocity=v, end_velocity=v)
    rd0 = CableSolver(CableParams(relative_drag=0)).solve(top1, end1, current)
    return Tow(tuple(v), tuple(top0), tuple(end0), n * step, n_segments, lumped_end, lumped_top, rest_end,
               rest_top, rd1.end_force, rd1.top_force, rd0.end_force, rd0.top_force, settle)


def test_relative_drag_gives_the_settled_lumped_force_in_a_steady_tow():
    """0.5 m/s north in the 0.3 m/s current north (the water passes the cable at 0.2 m/s towards south): the
    quasi-static cable with relative drag is within TOLERANCE of the towed lumped line at both ends, the
    paper's model (drag of the current alone, which streams the cable the other way) far outside it."""
    tow = steady_tow((0.5, 0.0, 0.0), duration=120.0)
    errors = {(m, w): tow.error(m, w) for m in ("rd1", "rd0") for w in ("end", "top")}
    print(f"\nsteady tow 0.5 m/s north, 50 segments, {tow.duration:g} s: change over the last 10 % "
          f"{tow.settle_change:.1e}; relative force difference to the lumped line: "
          + ", ".join(f"{m} {w} {e:.2e}" for (m, w), e in errors.items()))
    assert tow.settle_change <= SETTLED
    assert errors["rd1", "end"] <= TOLERANCE and errors["rd1", "top"] <= TOLERANCE
    assert errors["rd0", "end"] > 100 * TOLERANCE and errors["rd0", "top"] > 100 * TOLERANCE
