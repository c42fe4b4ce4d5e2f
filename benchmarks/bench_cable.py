"""Speed of the cable core against MoorPy's catenary() on the same machine, in one run.

    python benchmarks/bench_cable.py
    python benchmarks/bench_cable.py --against CHECKOUT   warm solves whose stiffness and damping are read, this
                                                          core and another checkout's (e.g. a git worktree of an
                                                          older commit; its kernel is built there first), alternately

Prints median times [us] of: MoorPy catenary() on the no-current cases (its default Tol 1e-6 m,
no seabed), our no-current (closed-form) solve, our cold 3-D current solve, our warm 3-D current
solve after a 1 cm move of the vehicle end (with and without reading the stiffness), and the
ratios against the targets of issue 2 (both <= 1.0x MoorPy's no-current time). Then the Newton
iterations of the warm solves (the applied final correction included) and the shooting
integrations per warm solve (the prediction's own integration included), counted in a separate,
untimed pass; and the fastest of 1,500 tangent integrations in the kernel (3 and 6 seeds, uniform and
graded water velocity: bench_cable.tangent_times).

Our solves converge to the round-off floor (SolverSettings.force_tolerance 1e-12 and the last
correction applied), so the same inputs give the same forces whatever the warm-start history;
a warm solve takes 3 or 4 iterations for that. MoorPy's catenary() stops at its Tol instead.

Our solves are timed twice in the same run: with the pure-Python integrator and with the optional
compiled kernel (tethersim/cores/cable_kernel.c, bit-identical results). The kernel is the in-tree
library fmu_src/tethersim/cores/tethersim_cable_kernel.so built by `python build_fmu.py`; without it
only the pure-Python figures are printed, with a note.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from _support import load_cable_core  # noqa: E402


TOP = (0.0, 0.0, 0.0)
#: No-current cases (vehicle end [m, NED], top at the origin, default 60 m cable): slack,
#: moderate 3-D, shallow, vehicle above the top, nearly taut.
NO_CURRENT_ENDS = [(5.0, 0.0, 20.0), (20.0, 10.0, 40.0), (40.0, -30.0, 10.0), (30.0, 0.0, -20.0), (47.9, 0.0, 36.0)]
#: Current cases (vehicle end [m], current [m/s], NED).
CURRENT_CASES = [((20.0, 0.0, 40.0), (0.3, 0.0, 0.0)), ((40.0, 30.0, 10.0), (1.0, 0.5, 0.2)),
                 ((5.0, 3.0, 20.0), (0.3, 0.0, 0.0)), ((0.0, 10.0, 50.0), (0.0, 0.3, 0.3))]
REPEATS = 60
MOVE_LENGTH = 0.01   # [m] move of the vehicle end between warm solves (horizontal part)
PATH_RADIUS = 0.5    # [m] radius of the circular path of the warm solves


def path_point(end, k):
    """The k-th point [m] of the warm solves' path from ``end``: MOVE_LENGTH apart along a PATH_RADIUS circle with a
    vertical wobble; and the angle travelled [rad]."""
    ang = MOVE_LENGTH * k / PATH_RADIUS
    return np.asarray(end) + PATH_RADIUS * np.array([math.cos(ang) - 1.0, math.sin(ang), 0.3 * math.sin(2 * ang)]), ang


def median_us(fn, repeats=REPEATS):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e6 * statistics.median(times)


def moorpy_time(params):
    from moorpy.Catenary import catenary

    per_case = []
    for end in NO_CURRENT_ENDS:
        dxy = np.hypot(end[0], end[1])
        per_case.append(median_us(lambda: catenary(dxy, end[2], params.length, params.EA, params.wet_weight,
                                                   CB=-1.0e6)))
    return statistics.median(per_case)


def load_core(kernel):
    return load_cable_core(kernel, "bench_cable_core")


def ours_no_current(core, params):
    solver = core.CableSolver(params)
    return statistics.median(median_us(lambda: solver.solve(TOP, end)) for end in NO_CURRENT_ENDS)


def ours_cold(core, params):
    solver = core.CableSolver(params)

    def cold(end, cur):
        solver.reset()
        solver.solve(TOP, end, cur)

    return statistics.median(median_us(lambda: cold(end, cur), repeats=10) for end, cur in CURRENT_CASES)


def ours_warm(core, params, read_stiffness):
    """Warm solves along a smooth path of 1 cm steps (a 0.5 m radius circle with a vertical
    wobble, never revisiting a point, so no solve can reuse an earlier exact answer)."""
    per_case, iterations = [], []
    for end, cur in CURRENT_CASES:
        solver = core.CableSolver(params)
        solver.solve(TOP, end, cur)
        k = [0]

        def warm():
            k[0] += 1
            sol = solver.solve(TOP, path_point(end, k[0])[0], cur)
            iterations.append(sol.iterations)
            if read_stiffness:
                sol.stiffness  # noqa: B018  (computed on first access)

        per_case.append(median_us(warm))
    return statistics.median(per_case), iterations


def integrations_per_warm_solve(core, params, n_moves=60):
    """Mean shooting integrations per warm solve along the path of ours_warm (untimed: the
    integrator is wrapped by a counter for this pass only, and the kernel's Broyden loop, which
    integrates in C, is switched off for it: it takes the very same steps as the Python loop)."""
    count = [0]
    integrate, broyden = core._integrate, getattr(core, "_kernel_broyden", None)
    core._kernel_broyden = None

    def counting(*args):
        count[0] += 1
        return integrate(*args)

    per_case = []
    core._integrate = counting
    try:
        for end, cur in CURRENT_CASES:
            solver = core.CableSolver(params)
            solver.solve(TOP, end, cur)
            count[0] = 0
            for k in range(1, n_moves + 1):
                solver.solve(TOP, path_point(end, k)[0], cur)
            per_case.append(count[0] / n_moves)
    finally:
        core._integrate, core._kernel_broyden = integrate, broyden
    return statistics.mean(per_case)


def measure(core, params):
    """Median times [us] of one core: no current, cold, warm, warm with stiffness; warm iterations."""
    t_closed = ours_no_current(core, params)
    t_cold = ours_cold(core, params)
    t_warm, it_warm = ours_warm(core, params, read_stiffness=False)
    t_warm_k, it_warm_k = ours_warm(core, params, read_stiffness=True)
    return {"closed": t_closed, "cold": t_cold, "warm": t_warm, "warm_k": t_warm_k}, (it_warm, it_warm_k)


def tangent_times(core, repeats=1500):
    """[(water velocity, seeds, steps, us)]: one tangent integration (the forward sensitivities behind the
    stiffness, the damping and multiple shooting's Jacobians) of the default cable from (20, 0, 30) m in 0.3 m/s,
    with a uniform water velocity and with a graded one (relative drag, the vehicle end moving), 3 seeds (the
    stiffness alone) and 6 (stiffness and damping); the fastest of ``repeats`` calls (timeit's rule)."""
    rows = []
    for label, G in (("uniform", (0.0, 0.0, 0.0)), ("graded", (0.001, 0.0, -0.0005))):
        prob = core._Problem(core.CableParams(), core.SolverSettings(), (20.0, 0.0, 30.0), 60.0, (0.3, 0.0, 0.0), G)
        for n in (3, 6):
            seeds = [tuple(1.0 if j == i else 0.0 for j in range(9)) for i in range(n)]
            best = min(_timed(lambda: core._tangent(prob, 2.0, 0.0, 1.5, seeds)) for _ in range(repeats))
            rows.append((label, n, core._tangent(prob, 2.0, 0.0, 1.5, seeds)[3], 1e6 * best))
    return rows


def _timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def read_along(core, relative_drag, n=150):
    """Mean time [us] of a warm solve and the reading of its stiffness and damping (as a host of the FMU does each
    step) along the 1 cm circle of ours_warm from each current case, the end moving at 2 cm/s with relative drag."""
    total = 0.0
    for end, cur in CURRENT_CASES:
        solver = core.CableSolver(core.CableParams(relative_drag=relative_drag))
        solver.solve(TOP, end, cur).stiffness_and_damping()
        t = time.perf_counter()
        for k in range(1, n + 1):
            p, ang = path_point(end, k)
            velocity = (0.02 * math.cos(ang), 0.02 * math.sin(ang), 0.0)
            solver.solve(TOP, p, cur, end_velocity=velocity).stiffness_and_damping()
        total += time.perf_counter() - t
    return 1e6 * total / (n * len(CURRENT_CASES))


def against(checkout: Path, rounds=6):
    """read_along of this core and of the checkout's, alternately (the machine's drifts fall on both)."""
    other_py = checkout / "fmu_src" / "tethersim" / "cores" / "cable.py"
    if not other_py.is_file():
        sys.exit(f"bench_cable: no cable core at {other_py}")
    env = {**os.environ, "PYTHONPATH": str(checkout / "fmu_src")}
    subprocess.run([sys.executable, "-c", "from tethersim.fmus import kernelbuild; kernelbuild.build_in_tree_kernels()"],
                   check=True, env=env, cwd=checkout, stdout=subprocess.DEVNULL)
    this, other = load_core(kernel=True), load_cable_core(True, "bench_cable_other", other_py)
    for core, where in ((this, "this checkout"), (other, str(checkout))):
        print(f"cable kernel of {where}: {core.KERNEL_STATUS}")
    for relative_drag in (0, 1):
        times = {"this": [], "other": []}
        for _ in range(rounds):
            times["other"].append(read_along(other, relative_drag))
            times["this"].append(read_along(this, relative_drag))
        ratios = [a / b for a, b in zip(times["this"], times["other"])]
        print(f"warm solve + reading stiffness and damping, relative_drag = {relative_drag}, {rounds} rounds alternating: "
              f"this {statistics.median(times['this']):.1f} us, {checkout} {statistics.median(times['other']):.1f} us "
              f"(medians); this / other per round: median {statistics.median(ratios):.3f}, "
              f"{min(ratios):.3f} - {max(ratios):.3f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--against", type=Path, metavar="CHECKOUT")
    args = parser.parse_args()
    if args.against is not None:
        against(args.against)
        return
    python_core = load_core(kernel=False)
    kernel_core = load_core(kernel=True)
    params = python_core.CableParams()
    t_moorpy = moorpy_time(params)
    paths = [("pure Python", python_core)]
    if kernel_core.KERNEL is not None:
        paths.append(("C kernel", kernel_core))
    times, iterations = {}, {}
    for label, core in paths:
        times[label], iterations[label] = measure(core, core.CableParams())

    def row(title, key, target):
        cells = []
        for label, _ in paths:
            t = times[label][key]
            verdict = (" MET" if t <= t_moorpy else " NOT MET") if target else ""
            cells.append(f"{label}: {t:8.1f} us {t / t_moorpy:5.2f}x{verdict}")
        suffix = "  (target <= 1.0x)" if target else ""
        print(f"  {title:<52} " + "   ".join(cells) + suffix)

    print(f"cable kernel: {kernel_core.KERNEL_STATUS}")
    if kernel_core.KERNEL is None:
        print("  only the pure-Python path is measured; run `python build_fmu.py` first to build the kernel")
    print(f"MoorPy catenary(), no current, median of {len(NO_CURRENT_ENDS)} cases: {t_moorpy:9.1f} us")
    print("tethersim, median time and ratio to MoorPy:")
    row("no-current solve (closed form)", "closed", True)
    row("cold 3-D current solve", "cold", False)
    row("warm 3-D current solve after 1 cm move", "warm", True)
    row("same, reading the stiffness (one tangent integration)", "warm_k", False)
    for label, _ in paths:
        for it, how in zip(iterations[label], ("", ", reading the stiffness: its exact Jacobian warm-starts the next")):
            print(f"  warm Newton iterations ({label}{how}): median {statistics.median(it):.0f}, "
                  f"mean {statistics.mean(it):.2f}, max {max(it)}")
    per_solve = integrations_per_warm_solve(kernel_core, kernel_core.CableParams())
    print(f"  shooting integrations per warm solve: {per_solve:.2f}")
    if len(paths) == 2:
        speedup = times["pure Python"]["warm"] / times["C kernel"]["warm"]
        print(f"  kernel speed-up of the warm solve: {speedup:.1f}x")
        print("  one tangent integration, C kernel (fastest of 1500): " + "; ".join(
            f"{label} water velocity, {n} seeds, {steps} steps: {us:.1f} us" for label, n, steps, us in
            tangent_times(kernel_core)))


if __name__ == "__main__":
    main()
