"""The taut-cable snap in libcosim's ECCO (adaptive steps on the tether's power bonds), in libcosim's
fixed-step algorithm and in tethersim's master, side by side.

    python benchmarks/bench_ecco.py                                  75 s, ECCO at three tolerances
    python benchmarks/bench_ecco.py --tolerances 1e-3 --fixed-steps 0.1 --stop-time 60    quicker
    python benchmarks/bench_ecco.py --reference-peak 60.3            error column against that peak

The case: models/TetheredVehicle.ssd with models/manoeuvres/surge_step.csv (40 N surge from rest, no
ramp), the default system (vehicle at rest at (0, 0, 30) m, 60 m cable, 0.3 m/s current north),
75 s; the tether runs out near 57 s and the end tension peaks. FMUs are built freshly into a
temporary folder from the working tree (never into models/).

- libcosim fixed step: `tethersim export`'s OspSystemStructure.xml at each --fixed-steps h, the
  manoeuvre as its scenario file (tethersim.interop.peers.run_libcosim; Jacobi).
- libcosim ECCO: the same system with the tether's LinearMechanicalPorts (vehicle.tether_port <->
  cable.end_port) as one power bond per axis (tethersim.interop.osp.with_power_bonds: force and
  velocity connections x, y, z) and the positions as an ordinary group connection, at each of
  --tolerances (absolute = relative tolerance), steps in [--min-step, --max-step] from --initial-step.
  libcosim 0.11 loads at most one power bond from the XML file, so the three-bond file runs through
  libcosim's C API (peers.run_libcosim_ecco, route "api").
- tethersim: Simulation(read_system(ssd), RunSettings(...)) at each --fixed-steps h, Gauss-Seidel
  (the system's default) and Jacobi (libcosim's fixed-step scheme).

Printed per run: peak of cable.end_tension and its time, vehicle x, y, z at that row, number of
steps with the smallest and largest, wall time (FMU loading and initialisation included), and the
peak's error against the monolithic reference: --reference-peak, else
tests/monolithic_reference.py's snap_reference() (RK4 at 0.01 s, about 5 s).

Rows: libcosim samples right after the FMUs stepped, before the exchange (t_1 .. t_N), so its
end_tension at t_k is the cable's solution for the end position of t_(k-1), one step behind the
vehicle columns; tethersim records after the exchange (t_0 .. t_N), tension and position agree.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))          # the monolithic reference lives with the tests

import monolithic_reference as mono  # noqa: E402
from _support import prepare_models  # noqa: E402

NAMES = ("cable.end_tension", "vehicle.x", "vehicle.y", "vehicle.z")
MANOEUVRE = "surge_step.csv"
TOLERANCES = (1e-2, 1e-3, 1e-4)
FIXED_STEPS = (0.1, 0.2)



def snap_system(folder: Path, stop: float):
    """The standard system with the snap manoeuvre as its default experiment (stop time `stop`), with the
    vehicle and tether the snap is measured with (monolithic_reference.OPEN_LOOP_OVERRIDES; with the
    product's buoyant tether the open-loop vehicle pitches over at 27 s, before the tether is taut)."""
    from tethersim.master import read_system

    system = read_system(folder / "TetheredVehicle.ssd")
    experiment = dataclasses.replace(system.experiment, stop_time=stop, input=folder / "manoeuvres" / MANOEUVRE,
                                     interpolation="linear")
    return dataclasses.replace(system, experiment=experiment,
                               parameters={**system.parameters, **mono.OPEN_LOOP_OVERRIDES})


def reference_peak(given: float | None) -> tuple[float | None, str]:
    """(peak [N] or None, where it comes from)."""
    if given is not None:
        return given, "--reference-peak"
    t0 = time.perf_counter()
    peak = mono.snap_reference()
    return peak, f"monolithic_reference.snap_reference() ({time.perf_counter() - t0:.1f} s)"


@dataclasses.dataclass
class Row:
    master: str
    coupling: str
    times: np.ndarray | None     # row times [s]; None: the run failed (failure says why)
    series: dict | None          # NAMES -> values at those times
    steps: np.ndarray | None     # communication steps [s]
    wall: float | None
    failure: str = ""


def failed(master: str, coupling: str, exc: Exception, wall: float) -> Row:
    return Row(master, coupling, None, None, None, wall, f"{type(exc).__name__}: {exc}")


def run_master(system, out: Path, stop: float, step: float, algorithm: str) -> Row:
    from tethersim.master import RunSettings, Simulation
    from tethersim.master.results import read_csv

    settings = RunSettings(stop_time=stop, step_size=step, algorithm=algorithm, output=out,
                           inputs=(system.experiment.input,), interpolation="linear", record=NAMES, progress=False)
    result = Simulation(system, settings).run()
    header, data = read_csv(result.csv_path)
    times = data[:, header.index("time")]
    return Row("tethersim", f"{algorithm}, h = {step:g} s", times, {n: data[:, header.index(n)] for n in NAMES},
               np.diff(times), result.wall_time)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--stop-time", type=float, default=75.0)
    parser.add_argument("--tolerances", type=float, nargs="*", default=list(TOLERANCES),
                        help="ECCO absolute = relative tolerances (energy residual per step, J)")
    parser.add_argument("--fixed-steps", type=float, nargs="*", default=list(FIXED_STEPS),
                        help="libcosim fixed-step and tethersim steps [s]")
    parser.add_argument("--initial-step", type=float, default=0.05, help="ECCO's first step [s]")
    parser.add_argument("--min-step", type=float, default=1e-3, help="ECCO's smallest step [s]")
    parser.add_argument("--max-step", type=float, default=0.5, help="ECCO's largest step [s]")
    parser.add_argument("--reference-peak", type=float, default=None, help="reference peak end tension [N]")
    parser.add_argument("--no-master", action="store_true", help="skip tethersim's own runs")
    args = parser.parse_args(argv)
    stop = args.stop_time

    from tethersim.interop import osp, peers, tether
    from tethersim.interop.bundle import export_system

    reference, reference_source = reference_peak(args.reference_peak)
    rows: list[Row] = []
    with tempfile.TemporaryDirectory(prefix="bench_ecco_") as tmp:
        work = prepare_models(Path(tmp))
        system = snap_system(work, stop)
        exports = {h: export_system(system, work / f"export_{h:g}", h) for h in args.fixed_steps or [0.1]}

        for h in args.fixed_steps:
            files = exports[h]
            n_steps = round(stop / h)
            coupling = f"fixed step (Jacobi), h = {h:g} s"
            t0 = time.perf_counter()
            try:
                run = peers.run_libcosim(files.osp_system, NAMES, h, n_steps, files.scenario)
                rows.append(Row("libcosim", coupling, run.times, run.series, peers.communication_steps(run),
                                run.wall_time))
            except peers.PeerUnavailable as exc:
                print(f"libcosim fixed step {h:g} s: {exc}")
            except RuntimeError as exc:
                rows.append(failed("libcosim", coupling, exc, time.perf_counter() - t0))

        files = next(iter(exports.values()))
        fixed = osp.read_system_structure(files.osp_system)
        models = osp.system_models(fixed, files.folder)
        vehicle_port = tether.GROUP_NAMES[tether.VEHICLE_MODEL][0]
        cable_port = tether.GROUP_NAMES[tether.CABLE_MODEL][0]
        ports = [osp.Connection(osp.Endpoint(tether.VEHICLE, vehicle_port), osp.Endpoint(tether.CABLE, cable_port),
                                group=True)]
        for tolerance in args.tolerances:
            config = osp.EccoConfiguration(step_size=args.initial_step, min_step_size=args.min_step,
                                           max_step_size=args.max_step, abs_tolerance=tolerance,
                                           rel_tolerance=tolerance)
            ecco = osp.with_power_bonds(fixed, ports, models, config)
            problems = osp.check_system(ecco, models)
            if problems:
                raise SystemExit("the ECCO system has problems: " + "; ".join(map(str, problems)))
            path = osp.write_system_structure(ecco, files.folder / f"OspSystemStructure_ecco_{tolerance:g}.xml")
            route = "xml" if osp.libcosim_xml_refusal(ecco) is None else "api"
            coupling = f"ECCO ({route}), tol = {tolerance:g}"
            t0 = time.perf_counter()
            try:
                run = peers.run_libcosim_ecco(path, NAMES, stop, files.scenario, route=route)
            except peers.PeerUnavailable as exc:
                print(f"libcosim ECCO: {exc}")
                break
            except RuntimeError as exc:
                rows.append(failed("libcosim", coupling, exc, time.perf_counter() - t0))
                continue
            rows.append(Row("libcosim", coupling, run.times, run.series, peers.communication_steps(run),
                            run.wall_time))

        if not args.no_master:
            for h in args.fixed_steps:
                for algorithm in ("gauss-seidel", "jacobi"):
                    t0 = time.perf_counter()
                    try:
                        rows.append(run_master(system, work / f"master_{algorithm}_{h:g}.csv", stop, h, algorithm))
                    except Exception as exc:  # noqa: BLE001  (a failed run is a row of the table)
                        rows.append(failed("tethersim", f"{algorithm}, h = {h:g} s", exc, time.perf_counter() - t0))

    print(f"Taut-cable snap: {MANOEUVRE} (40 N surge from rest), standard system, {stop:g} s. ECCO: 3 power bonds "
          f"(tether force/velocity x, y, z), steps {args.min_step:g} .. {args.max_step:g} s from "
          f"{args.initial_step:g} s, absolute = relative tolerance.")
    print(f"Reference peak: {'n/a' if reference is None else f'{reference:.3f} N'} ({reference_source})")
    print()
    print("| master | coupling | peak end tension [N] | at t [s] | vehicle x, y, z at peak [m] | error vs reference "
          "| steps | smallest / largest step [s] | wall time |")
    print("|---|---|---:|---:|---|---:|---:|---|---:|")
    for row in rows:
        if row.series is None:
            print(f"| {row.master} | {row.coupling} | failed: {row.failure[:300]} | | | | | | {row.wall:.2f} s |")
            continue
        tension = row.series["cable.end_tension"]
        k = int(np.argmax(tension))
        peak = float(tension[k])
        position = ", ".join(f"{row.series[f'vehicle.{a}'][k]:.2f}" for a in "xyz")
        error = "n/a" if reference is None else f"{(peak - reference) / reference:+.2%}"
        print(f"| {row.master} | {row.coupling} | {peak:.3f} | {row.times[k]:.3f} | {position} | {error} "
              f"| {len(row.steps)} | {row.steps.min():.4g} / {row.steps.max():.4g} | {row.wall:.2f} s |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
