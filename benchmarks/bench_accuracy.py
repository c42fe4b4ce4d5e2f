"""Accuracy of the co-simulation against the monolithic reference (issue 5, "Accuracy").

    python benchmarks/bench_accuracy.py                          surge with cable, 60 s, h = 0.2 .. 0.01 s
    python benchmarks/bench_accuracy.py --stop-time 20 --reference-step 0.05    quicker
    python benchmarks/bench_accuracy.py --algorithm jacobi        the same for Jacobi coupling
    python benchmarks/bench_accuracy.py --manoeuvre turning --split   another manoeuvre; error split

The co-simulation is models/TetheredVehicle.ssd through the tethersim master with the real FMUs (built
freshly into a temporary folder from the working tree), its default manoeuvre (surge) and algorithm
(Gauss-Seidel), at each communication step h. The reference is tests/monolithic_reference.py: the same
two cores as one ODE system, RK4 at --reference-step with the cable solved in every stage. Printed per h:
max and final position error |p - p_ref| over the common time points, the distance travelled by the
reference, max error / distance, the observed order log(e(h1)/e(h2)) / log(h1/h2), and the loop time.
--check-reference also integrates the reference at twice its step and prints the difference (the
reference's own error), which must be far below the smallest co-simulation error.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))          # the monolithic reference lives with the tests

import monolithic_reference as mono  # noqa: E402
from _support import prepare_models  # noqa: E402

STEPS = (0.2, 0.1, 0.05, 0.02, 0.01)
#: The criterion of issue 5: position error below this fraction of the distance travelled.
ERROR_BUDGET = 0.01



def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--stop-time", type=float, default=None, help="default: the system's (60 s)")
    parser.add_argument("--steps", type=float, nargs="+", default=list(STEPS), help="communication steps [s]")
    parser.add_argument("--reference-step", type=float, default=0.01,
                        help="RK4 step of the reference [s]; its grid must contain every co-simulation time")
    parser.add_argument("--check-reference", action="store_true", help="also run the reference at twice its step")
    parser.add_argument("--algorithm", default=None, help="master algorithm (default: the system's)")
    parser.add_argument("--manoeuvre", default=None, metavar="NAME",
                        help="a table of models/manoeuvres/ (default: the system's default input, surge)")
    parser.add_argument("--split", action="store_true",
                        help="also compare with a reference whose thrust is held over each communication step "
                             "as the master holds it: what is left is the coupling error alone (one more "
                             "reference run per h, RK4 step min(h, --reference-step))")
    args = parser.parse_args(argv)

    from tethersim.master import Simulation, read_system

    with tempfile.TemporaryDirectory() as tmp:
        models = prepare_models(Path(tmp))
        ssd = models / "TetheredVehicle.ssd"
        sim = Simulation(read_system(ssd))
        stop = sim.stop_time if args.stop_time is None else args.stop_time
        table = sim.tables[0].source if args.manoeuvre is None else models / "manoeuvres" / f"{args.manoeuvre}.csv"
        default_step = sim.step_size
        problem = mono.problem_from_system(ssd, Path(table), mono.OPEN_LOOP_OVERRIDES)
        t0 = time.perf_counter()
        ref = mono.simulate(problem, stop, args.reference_step)
        ref_time = time.perf_counter() - t0
        algorithm = sim.algorithm if args.algorithm is None else args.algorithm
        print(f"system {ssd.name}, manoeuvre {Path(table).name}, {algorithm}, 0..{stop:g} s; "
              f"default step in the system file: {default_step:g} s")
        print(f"reference: RK4 dt = {args.reference_step:g} s, cable solved in every stage "
              f"({ref.solves} solves, {ref_time:.1f} s)")
        if args.check_reference:
            coarse = mono.simulate(problem, stop, 2 * args.reference_step)
            check = mono.position_error(coarse.t, coarse.x[:, 0:3], ref)
            print(f"reference at dt = {2 * args.reference_step:g} s vs dt = {args.reference_step:g} s: "
                  f"max {check.max_error:.3g} m, final {check.final_error:.3g} m")
        rows, split = [], {}
        for h in args.steps:
            t, p, result = mono.cosim_positions(ssd, h, stop, models / f"h{h:g}.csv", args.algorithm, table,
                                                mono.OPEN_LOOP_OVERRIDES)
            rows.append((h, mono.position_error(t, p, ref), result.loop_time))
            if args.split:
                held = mono.simulate(dataclasses.replace(problem, thrust_hold=h), stop, min(h, args.reference_step))
                split[h] = (mono.position_error(t, p, held), mono.position_error(held.t, held.x[:, 0:3], ref))
        orders = mono.observed_orders([h for h, _, _ in rows], [e.max_error for _, e, _ in rows])
        print()
        print("| h [s] | max error [m] | final error [m] | distance [m] | max error / distance | order | "
              "loop time [s] |")
        print("|---:|---:|---:|---:|---:|---:|---:|")
        for i, (h, e, loop) in enumerate(rows):
            order = f"{orders[i - 1]:.2f}" if i else ""
            print(f"| {h:g} | {e.max_error:.3e} | {e.final_error:.3e} | {e.distance:.2f} | "
                  f"{100 * e.max_relative:.4f} % | {order} | {loop:.2f} |")
        if split:
            print()
            print("split of the max error: coupling = run vs reference with the thrust held like the master holds "
                  "it; input hold = that reference vs the continuous one")
            print("| h [s] | coupling, max [m] | coupling, final [m] | input hold, max [m] | input hold, final [m] |")
            print("|---:|---:|---:|---:|---:|")
            for h, (coupling, hold) in split.items():
                print(f"| {h:g} | {coupling.max_error:.3e} | {coupling.final_error:.3e} | {hold.max_error:.3e} | "
                      f"{hold.final_error:.3e} |")
        ok = [h for h, e, _ in rows if e.max_relative < ERROR_BUDGET]
        print()
        print(f"steps with max position error < {100 * ERROR_BUDGET:g} % of the distance: "
              f"{', '.join(f'{h:g}' for h in ok) or 'none'}; largest: {max(ok) if ok else 'none'} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
