"""The taut-cable snap: co-simulation against the monolithic reference, held force vs stiffness-aware coupling.

    python benchmarks/bench_snap.py                       steps 0.2, 0.1, 0.05 s; Gauss-Seidel and Jacobi
    python benchmarks/bench_snap.py --steps 0.1 --reference-step 0.02     quicker

The case (tests/monolithic_reference.py, snap_problem): models/TetheredVehicle.ssd with
models/manoeuvres/surge_step.csv (40 N surge from rest, no ramp), vehicle at rest at (0, 0, 30) m,
60 m cable, 0.3 m/s current north, relative_drag = 0 (the system's), 75 s, with the vehicle and tether it
was measured with (monolithic_reference.OPEN_LOOP_OVERRIDES: 13.5 kg, a sinking 0.10 N/m tether). The tether runs out near
57.6 s and the end tension peaks.

Reference: the same two cores as one ODE (RK4 at --reference-step, the cable solved in every stage,
the thrust a step from t = 0 so nothing is held); its own error is printed (against twice its step).
Co-simulation: the tethersim master with the real FMUs (built into a temporary folder), the standard
system (stiffness-aware coupling) and the same system without the coupling connections (the cable force
held over each step, as before), at each h, Gauss-Seidel and Jacobi.

Printed per run: peak end tension over the common time points (the reference sampled where the run has
rows, so sampling does not count as error) and its error against the reference's peak on that grid,
the max position error [cm] over the run, and the observed order of the peak error and of the position
error between consecutive h.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))          # the monolithic reference lives with the tests

import monolithic_reference as mono  # noqa: E402
from _support import prepare_models  # noqa: E402

STEPS = (0.2, 0.1, 0.05)
ALGORITHMS = ("gauss-seidel", "jacobi")



def cosim(ssd: Path, h: float, algorithm: str, out: Path):
    """(t, position (n, 3), end tension (n,), loop time) of one master run of the snap."""
    from tethersim.master import RunSettings, Simulation, read_system
    from tethersim.master.results import read_csv

    names = ("vehicle.x", "vehicle.y", "vehicle.z", "cable.end_tension")
    settings = RunSettings(stop_time=mono.SNAP_STOP, step_size=h, algorithm=algorithm, output=out,
                           inputs=(ssd.parent / "manoeuvres" / mono.SNAP_TABLE,), progress=False, record=names,
                           overrides=mono.OPEN_LOOP_OVERRIDES)
    try:
        result = Simulation(read_system(ssd), settings).run()
    except Exception as exc:  # noqa: BLE001 - a diverging run is a figure, not a crash of the benchmark
        return None, str(exc).splitlines()[0][:100]
    header, data = read_csv(result.csv_path)
    cols = [header.index(n) for n in names]
    return (data[:, 0], data[:, cols[:3]], data[:, cols[3]], result.loop_time), None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=float, nargs="+", default=list(STEPS))
    parser.add_argument("--reference-step", type=float, default=0.01)
    parser.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS))
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp:
        models = prepare_models(Path(tmp))
        ssd = models / "TetheredVehicle.ssd"
        held_ssd = mono.held_force_system(ssd, models)
        problem = mono.snap_problem(models)
        t0 = time.perf_counter()
        ref = mono.simulate(problem, mono.SNAP_STOP, args.reference_step)
        ref_time = time.perf_counter() - t0
        coarse = mono.simulate(problem, mono.SNAP_STOP, 2 * args.reference_step)
        tension = mono.end_tension(ref)
        k = int(np.argmax(tension))
        own_peak = abs(mono.end_tension(coarse).max() / tension.max() - 1.0)
        own_path = mono.position_error(coarse.t, coarse.x[:, 0:3], ref).max_error
        print(f"reference: RK4 dt = {args.reference_step:g} s, {ref.solves} cable solves, {ref_time:.1f} s; "
              f"peak end tension {tension[k]:.4f} N at t = {ref.t[k]:.2f} s; against dt = "
              f"{2 * args.reference_step:g} s: peak {100 * own_peak:.2g} %, path {100 * own_path:.2g} cm")
        print()
        print("| coupling | algorithm | h [s] | peak [N] | reference on the same grid [N] | peak error | "
              "order | max path error [cm] | order | loop [s] |")
        print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        for label, system in (("held force", held_ssd), ("stiffness-aware", ssd)):
            for algorithm in args.algorithms:
                peak_errors, path_errors, steps = [], [], []
                for h in args.steps:
                    run, failure = cosim(system, h, algorithm, models / f"{label[:4]}_{algorithm}_{h:g}.csv")
                    if run is None:
                        print(f"| {label} | {algorithm} | {h:g} | failed: {failure} | | | | | | |")
                        continue
                    t, p, T, loop = run
                    ref_T = tension[mono.on_grid(t, ref)]
                    peak_error = T.max() / ref_T.max() - 1.0
                    path = mono.position_error(t, p, ref).max_error
                    order_peak = order_path = ""
                    if steps:
                        order_peak = f"{mono.observed_orders([steps[-1], h], [abs(peak_errors[-1]), abs(peak_error)])[0]:.2f}"
                        order_path = f"{mono.observed_orders([steps[-1], h], [path_errors[-1], path])[0]:.2f}"
                    steps.append(h)
                    peak_errors.append(peak_error)
                    path_errors.append(path)
                    print(f"| {label} | {algorithm} | {h:g} | {T.max():.3f} | {ref_T.max():.3f} | "
                          f"{100 * peak_error:+.3f} % | {order_peak} | {100 * path:.3g} | {order_path} | {loop:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
