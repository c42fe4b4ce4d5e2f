"""Accuracy and speed of the cable core's drag relative to the cable's motion, against the reference.

    python benchmarks/bench_relative_drag.py

For each case of tests/test_cable_relative_reference.py (CableParams.relative_drag = 1, moving
vehicle end and/or top, default SolverSettings) prints: the relative force errors of our solve
against the independent scipy reference (tests/relative_drag_reference.py: DOP853 at rtol 1e-12,
kink-aware restarts, collocation start, chord-Newton polish), measured as
|F - F_ref| / max(|F_ref|, w L) on the vehicle end and on the top; our cold solve time (median of
COLD_REPEATS solves, the warm start forgotten before each) with the pure-Python integrator and, when
it is built, with the compiled kernel (tethersim/cores/cable_kernel.c, bit-identical results); and the
reference's solve time (median of REFERENCE_REPEATS). Then the worst error over all cases and the
tests' tolerance (1e-6).

The cores are the in-tree fmu_src/tethersim/cores/cable.py loaded under their own module names with the
kernel switch set (as benchmarks/bench_cable.py does); the kernel is the library built beside it by
`python build_fmu.py`.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

from _support import load_cable_core  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "fmu_src"))

from relative_drag_reference import reference_relative, scaled_error  # noqa: E402
from test_cable_relative_reference import CASES, TOLERANCE  # noqa: E402

COLD_REPEATS = 10
REFERENCE_REPEATS = 3


def load_core(kernel):
    return load_cable_core(kernel, "bench_relative_drag_core")


def median_s(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def ours(core, case):
    """(solution or the exception, median cold time [s]) of one core on one case."""
    solver = core.CableSolver(core.CableParams(EA=case.EA, wet_weight=case.wet_weight, relative_drag=1))

    def cold():
        solver.reset()
        return solver.solve(case.top, case.end, case.current, top_velocity=case.top_velocity,
                            end_velocity=case.end_velocity)

    try:
        sol = cold()
    except Exception as exc:  # noqa: BLE001  (reported in the table, not raised)
        return exc, float("nan")
    return sol, median_s(cold, COLD_REPEATS)


def main():
    paths = [("pure Python", load_core(kernel=False))]
    kernel_core = load_core(kernel=True)
    if kernel_core.KERNEL is not None:
        paths.append(("C kernel", kernel_core))
    print(f"cable kernel: {kernel_core.KERNEL_STATUS}")
    if kernel_core.KERNEL is None:
        print("  only the pure-Python path is measured; run `python build_fmu.py` first to build the kernel")
    head = f"{'case':<28} {'err end':>9} {'err top':>9}"
    for label, _ in paths:
        head += f" {label + ' [ms]':>17}"
    head += f" {'reference [ms]':>15}"
    print(head)
    worst, worst_case, failures = 0.0, None, []
    for case in CASES:
        args = (case.params, case.top, case.end, case.current, case.top_velocity, case.end_velocity)
        ref_end, ref_top = reference_relative(*args)
        t_ref = median_s(lambda: reference_relative(*args), REFERENCE_REPEATS)
        cells, errors = [], None
        for label, core in paths:
            sol, t = ours(core, case)
            if isinstance(sol, Exception):
                failures.append((case.name, label, sol))
                cells.append(f"{'FAILED':>17}")
                continue
            e = (scaled_error(sol.end_force, ref_end, case.params), scaled_error(sol.top_force, ref_top, case.params))
            errors = e if errors is None else (max(errors[0], e[0]), max(errors[1], e[1]))
            cells.append(f"{1e3 * t:17.2f}")
        if errors is None:
            line = f"{case.name:<28} {'-':>9} {'-':>9}"
        else:
            line = f"{case.name:<28} {errors[0]:9.1e} {errors[1]:9.1e}"
            if max(errors) > worst:
                worst, worst_case = max(errors), case.name
        print(line + " " + " ".join(cells) + f" {1e3 * t_ref:15.1f}", flush=True)
    verdict = "within" if worst <= TOLERANCE else "ABOVE"
    print(f"worst relative force error: {worst:.2e} ({worst_case}), {verdict} the tests' tolerance {TOLERANCE:.0e}")
    for name, label, exc in failures:
        print(f"  {name} ({label}) raised {type(exc).__name__}: {str(exc)[:200]}")


if __name__ == "__main__":
    main()
