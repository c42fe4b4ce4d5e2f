"""The cable's stiffness and damping against differences of whole solves: forward sensitivities and central
differences of the shooting map, over the domain's regimes, and what each costs.

    python benchmarks/bench_cable_linearisation.py [--per-regime N] [--seed S]

For N random configurations per regime of tests/cable_domain.py (default 60), each with relative drag and a
random end velocity (up to 0.3 m/s per axis), the solver solves cold and then warm after a 1 cm move. On
the warm solution (single shooting only) it computes the stiffness K = d(end force)/d(end position) and
the damping C = d(end force)/d(end velocity) in two ways:

  - forward sensitivities of the integration (CableSolver._linearisation, what the solver uses);
  - central differences of the shooting map (CableSolver._central_linearisation, its fallback where the
    map has no derivative, and what it used everywhere before 2026-12-23).

Where the two differ by more than 1e-5 (relative to the largest entry), both are compared with the
reference: central differences of the solved end force, each solve a warm solve from a cold one at the
configuration (1e-4 m, 1e-4 m/s): the derivative of the solver's answer, not of its internals. Prints per
regime the median, 90th percentile and largest difference of the two, then the disagreeing cases with the
error of each against the reference, and the median time of each way (C kernel when built).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))          # the regimes live with the tests

from cable_domain import REGIMES, sample, solved_force_derivatives  # noqa: E402
from tethersim.cores.cable import KERNEL_STATUS, CableError, CableSolver  # noqa: E402

TOP = (0.0, 0.0, 0.0)
MOVE = 0.01            # [m] along each axis: the warm solve's move
REFERENCE_STEP = 1e-4  # [m], [m/s]: the differences of whole solves
DISAGREEMENT = 1e-5    # relative: where the reference is computed


def relative(a, b):
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-regime", type=int, default=60)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    print(f"cable kernel: {KERNEL_STATUS}")
    rng = np.random.default_rng(args.seed)
    times = {"sensitivities": [], "central differences": []}
    disagreeing = []
    print(f"{'regime':10s} {'n':>4s} {'median':>9s} {'p90':>9s} {'max':>9s}   (|K, C sensitivities - central| / max)")
    for regime in REGIMES:
        differences = []
        for index in range(args.per_regime):
            params, end, current = sample(regime, rng, index)
            params = dataclasses.replace(params, relative_drag=1)
            v_end = tuple(rng.uniform(-0.3, 0.3, 3))
            moved = tuple(np.add(end, MOVE))
            results = {}
            for way in times:
                solver = CableSolver(params)
                if way == "central differences":
                    solver._linearisation = solver._central_linearisation
                try:
                    solver.solve(TOP, tuple(end), tuple(current), None, end_velocity=v_end)
                    sol = solver.solve(TOP, moved, tuple(current), None, end_velocity=v_end)
                except CableError:
                    break
                if sol.method != "shooting":
                    break
                t = time.perf_counter()
                results[way] = (sol.stiffness, sol.damping)
                times[way].append(time.perf_counter() - t)
            if len(results) < 2:
                continue
            (K, C), (Kc, Cc) = results["sensitivities"], results["central differences"]
            difference = max(relative(K, Kc), relative(C, Cc))
            differences.append(difference)
            if difference > DISAGREEMENT:
                try:
                    Kr, Cr = solved_force_derivatives(params, moved, current, v_end, step=REFERENCE_STEP)
                except CableError:
                    continue
                disagreeing.append((regime, index, difference, max(relative(K, Kr), relative(C, Cr)),
                                    max(relative(Kc, Kr), relative(Cc, Cr))))
        d = np.array(differences)
        print(f"{regime:10s} {len(d):4d} {np.median(d):9.2e} {np.quantile(d, 0.9):9.2e} {d.max():9.2e}")
    print(f"where they differ by more than {DISAGREEMENT:g}: error against differences of whole solves")
    for regime, index, difference, e_sens, e_central in disagreeing:
        print(f"  {regime:10s} #{index:<3d} difference {difference:8.2e}   sensitivities {e_sens:8.2e}   "
              f"central differences {e_central:8.2e}")
    if disagreeing:
        print(f"  worst: sensitivities {max(r[3] for r in disagreeing):.2e}, "
              f"central differences {max(r[4] for r in disagreeing):.2e}")
    for way, t in times.items():
        print(f"median time of K and C, {way}: {1e6 * statistics.median(t):.0f} us")


if __name__ == "__main__":
    main()
