"""The standard system in every master, in one run on one machine: does it run, how closely does it
match tethersim's master in the same coupling scheme, and how long does the default run take.

    python benchmarks/bench_interop.py [--stop-time 60] [--step 0.1]

The experiment is the default one of models/TetheredVehicle.ssd (surge manoeuvre, 60 s, step 0.1 s)
in every master: tethersim (time table), libcosim (the table exported as a scenario file), the
fmucontainer FMU run by fmpy (the table as fmpy's input), fmpy.ssp (the table on the system inputs of
the exported <name>_fmpy.ssp). fmpy.ssp runs in the frame centred on the tether point
(tethersim.interop.peers.centred_on_tether_point): in the standard frame it cannot start (fmi2Discard
at t = 0, every connector starts at 0).

"matches to" is the largest gap over the twelve vehicle states, each relative to the range of that
state in the reference run, rows paired by time (tethersim.analysis.compare, as `tethersim compare` does;
libcosim's and fmpy.ssp's first row is t_1, see tethersim.interop.peers). References: tethersim jacobi for the Jacobi masters (libcosim, the
parallel container), tethersim gauss-seidel for the sequential container, tethersim jacobi with
connection_start="zero" and the table one step late for fmpy.ssp (which hands a system input to the
component in the exchange after the step). Wall times include loading and initialising the FMUs (the
container's build by fmucontainer is printed separately). Peers that are not installed are listed
as such.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

MODELS = Path(__file__).resolve().parents[1] / "models"
STATES = [f"vehicle.{n}" for n in ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")]


def run_master(system, out: Path, stop: float, step: float, algorithm: str, table: Path | None,
               connection_start: str = "propagate"):
    """tethersim's run: ({state: (n+1,) rows t_0..t_N}, wall time [s])."""
    from tethersim.master import RunSettings, simulate
    from tethersim.master.results import read_csv

    result = simulate(system, RunSettings(stop_time=stop, step_size=step, algorithm=algorithm,
                                          inputs=() if table is None else (table,), interpolation="linear",
                                          output=out, record=tuple(STATES), progress=False,
                                          connection_start=connection_start))
    header, data = read_csv(result.csv_path)
    return {name: data[:, i] for i, name in enumerate(header)}, result.wall_time


def gap(reference: dict, times, series: dict) -> float:
    """Largest state gap relative to the state's range in the reference run, rows paired by time
    (tethersim.analysis.compare; libcosim's and fmpy.ssp's rows start at t_1)."""
    from tethersim.analysis.compare import compare_tables

    header = ["time"] + STATES
    report = compare_tables(header, np.column_stack([reference["time"]] + [reference[n] for n in STATES]),
                            header, np.column_stack([times] + [series[n] for n in STATES]))
    return report.worst.relative


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stop-time", type=float, default=60.0)
    parser.add_argument("--step", type=float, default=0.1)
    args = parser.parse_args(argv)
    stop, step = args.stop_time, args.step
    n_steps = round(stop / step)

    from tethersim.fmus.build import build_all
    from tethersim.interop import container, peers
    from tethersim.interop.bundle import export_system
    from tethersim.interop.osp import Endpoint
    from tethersim.master import read_system

    rows = []   # (master, scheme, runs, matches, wall time)
    with tempfile.TemporaryDirectory(prefix="bench_interop_") as tmp:
        work = Path(tmp)
        build_all(work)
        for path in [MODELS / "TetheredVehicle.ssd", *MODELS.glob("*.ssv")]:
            shutil.copy(path, work / path.name)
        shutil.copytree(MODELS / "manoeuvres", work / "manoeuvres")
        system = read_system(work / "TetheredVehicle.ssd")
        table = system.experiment.input
        files = export_system(system, work / "export", step)

        gs, gs_wall = run_master(system, work / "gs.csv", stop, step, "gauss-seidel", table)
        rows.append(("tethersim (default run)", "gauss-seidel", "yes", "reference", gs_wall))
        jac, jac_wall = run_master(system, work / "jacobi.csv", stop, step, "jacobi", table)
        rows.append(("tethersim", "jacobi", "yes", "reference", jac_wall))

        # libcosim: the OSP system structure and the flat SSP, with the manoeuvre as a scenario
        from tethersim.interop.scenario import write_scenario

        scenario = write_scenario(table, work / "scenario.json", step, stop)
        for label, config in (("libcosim, OspSystemStructure.xml", files.osp_system),
                              ("libcosim, flat .ssp", files.ssp)):
            try:
                run = peers.run_libcosim(config, STATES, step, n_steps, scenario)
                rows.append((label, "jacobi (fixed step)", "yes", f"{gap(jac, run.times, run.series):.1e}", run.wall_time))
            except peers.PeerUnavailable as exc:
                rows.append((label, "jacobi (fixed step)", f"not installed: {exc}", "", None))

        # fmucontainer: parallel (Jacobi) and sequential (Gauss-Seidel), driven by fmpy's input
        description = json.loads(files.container.read_text())
        outputs = {name: container.output_name(Endpoint(*name.split("."))) for name in STATES}
        for sequential, reference, scheme in ((False, jac, "jacobi (parallel)"), (True, gs, "gauss-seidel (sequential)")):
            label = "fmucontainer FMU in fmpy"
            spec = dict(description, name=f"Bench{'Sequential' if sequential else 'Parallel'}.fmu",
                        sequential=sequential)
            try:
                t0 = time.perf_counter()
                fmu = peers.build_container(spec, files.folder, work / "container")
                build_time = time.perf_counter() - t0
                run = peers.run_container(fmu, outputs, stop, step, peers.container_input(table, stop))
                rows.append((f"{label} (built in {build_time:.1f} s)", scheme, "yes",
                             f"{gap(reference, run.times, run.series):.1e}", run.wall_time))
            except peers.PeerUnavailable as exc:
                rows.append((label, scheme, f"not installed: {exc}", "", None))

        # fmpy.ssp: the standard frame, then the tether-point frame against zero-start Jacobi
        from fmpy.fmi1 import FMICallException

        t0 = time.perf_counter()
        try:
            peers.run_fmpy_ssp(files.ssp, files.parameter_set, STATES, stop, step)
            rows.append(("fmpy.ssp, standard frame", "jacobi", "yes (unexpected)", "", time.perf_counter() - t0))
        except FMICallException as exc:
            rows.append(("fmpy.ssp, standard frame", "jacobi", f"no, every connector starts at 0: the cable's end on "
                         f"its top at t = 0 ({exc})", "", time.perf_counter() - t0))
        centred, _ = peers.centred_on_tether_point(system)
        centred_files = export_system(centred, work / "export_centred", step)
        delayed = peers.delayed_table(table, step, work / "delayed.csv")
        zero, _ = run_master(centred, work / "zero.csv", stop, step, "jacobi", delayed, connection_start="zero")
        run = peers.run_fmpy_ssp(centred_files.fmpy_ssp, centred_files.parameter_set, STATES, stop, step, table)
        rows.append(("fmpy.ssp, tether-point frame, table on system inputs", "jacobi, zero start, table one step late",
                     "yes", f"{gap(zero, run.times, run.series):.1e}", run.wall_time))

    print(f"The standard system, {stop:g} s at step {step:g} s ({n_steps} steps); matches = largest vehicle-state "
          f"gap relative to its range, against tethersim in the same scheme")
    print()
    print("| master | coupling | runs? | matches to | wall time |")
    print("|---|---|---|---|---:|")
    for master, scheme, runs, matches, wall in rows:
        wall_text = "" if wall is None else f"{wall:.2f} s"
        print(f"| {master} | {scheme} | {runs} | {matches} | {wall_text} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
