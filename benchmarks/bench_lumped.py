"""Quasi-static against lumped-mass cable in the co-simulation: the figures no physical bound holds.

    .venv/bin/python benchmarks/bench_lumped.py                  surge (5 s, h = 0.05 s) and heave (60 s)
    .venv/bin/python benchmarks/bench_lumped.py --only surge

The system is models/TetheredVehicle.ssd through the tethersim master with the FMUs built freshly into a
temporary folder from the working tree (models/ is not touched), once with its UmbilicalCable (quasi-static)
and once with LumpedMassCable (MoorDyn, 50 segments) in its place, no current:

  surge  the system's default manoeuvre (manoeuvres/surge.csv, 40 N forward), 5 s at h = 0.05 s: the run of
         tests/test_lumped_fmu.py::test_lumped_cable_stands_in_for_the_quasi_static_cable_in_the_master;
  heave  manoeuvres/heave.csv (30 N down), 60 s at the system's step: the slow test of the same file.

Printed per manoeuvre: the largest differences of the vehicle's position (x, z) between the two runs, the
peak end and top tensions of each, and the energy balance the tests assert (work W done by the vehicle on
the cable against the rise dE_min of its least potential energy; W - dE_min is what the lumped cable
dissipated or still holds as kinetic energy). These figures were printed by the tests before; they are
results of the two models, not checks (the tests assert the bounds: static agreement and passivity).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))          # the energy balance lives with the tests

from cable_equilibrium import end_work_and_potential  # noqa: E402
from _support import prepare_models  # noqa: E402

RECORD = ("vehicle.x", "vehicle.z", "cable.end_tension", "cable.top_tension",
          "vehicle.tether_x", "vehicle.tether_y", "vehicle.tether_z", "vehicle.tether_vx", "vehicle.tether_vy",
          "vehicle.tether_vz", "cable.end_force_x", "cable.end_force_y", "cable.end_force_z")
#: name: (input table or None for the system's default, stop time [s], step [s] or None for the system's)
MANOEUVRES = {"surge": (None, 5.0, 0.05), "heave": ("heave.csv", 60.0, None)}


def run(system, out: Path, table, stop, step):
    from tethersim.master import RunSettings, Simulation
    from tethersim.master.results import read_csv

    kwargs = {} if table is None else {"inputs": (table,)}
    if step is not None:
        kwargs["step_size"] = step
    result = Simulation(system, RunSettings(stop_time=stop, output=out, record=RECORD,
                                            overrides={"current_x": 0.0}, **kwargs)).run()
    if result.status != "completed":
        raise RuntimeError(f"{out.name}: {result.status}")
    header, data = read_csv(result.csv_path)
    return {n: data[:, i] for i, n in enumerate(header)}


def energy(r):
    vec = lambda name: np.stack([r[f"{name}{c}"] for c in "xyz"], axis=1)  # noqa: E731
    W, dE, _, _ = end_work_and_potential(r["time"], vec("vehicle.tether_"), vec("vehicle.tether_v"),
                                         vec("cable.end_force_"))
    return W[-1], dE[-1]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", choices=sorted(MANOEUVRES), default=None)
    args = parser.parse_args(argv)

    from tethersim.interop.interface import replace_component
    from tethersim.master import read_system

    with tempfile.TemporaryDirectory(prefix="tethersim_bench_lumped_") as tmp:
        models = prepare_models(Path(tmp) / "models", lumped=True)
        os.chdir(tmp)   # nothing may come from the source folder
        system = read_system(models / "TetheredVehicle.ssd")
        lumped = replace_component(system, "cable", models / "LumpedMassCable.fmu")
        for name, (table, stop, step) in MANOEUVRES.items():
            if args.only not in (None, name):
                continue
            table = None if table is None else models / "manoeuvres" / table
            qs = run(system, Path(tmp) / f"{name}_qs.csv", table, stop, step)
            lm = run(lumped, Path(tmp) / f"{name}_lumped.csv", table, stop, step)
            print(f"{name}, {stop:g} s, no current (quasi-static | lumped mass, 50 segments):")
            print(f"  max |x_lumped - x_qs| = {np.abs(lm['vehicle.x'] - qs['vehicle.x']).max():.4f} m, "
                  f"max |z_lumped - z_qs| = {np.abs(lm['vehicle.z'] - qs['vehicle.z']).max():.4f} m, "
                  f"vehicle z at the end {qs['vehicle.z'][-1]:.3f} | {lm['vehicle.z'][-1]:.3f} m")
            print(f"  peak end tension {qs['cable.end_tension'].max():.3f} | {lm['cable.end_tension'].max():.3f} N, "
                  f"peak top tension {qs['cable.top_tension'].max():.3f} | {lm['cable.top_tension'].max():.3f} N")
            (wq, eq), (wl, el) = energy(qs), energy(lm)
            print(f"  work on the cable W = {wq:.3f} | {wl:.3f} J, least potential energy rise dE_min = "
                  f"{eq:.3f} | {el:.3f} J, W - dE_min = {wq - eq:.2e} | {wl - el:.3f} J")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
