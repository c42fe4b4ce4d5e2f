"""What the cable FMUs' optional outputs cost per step, read or not (through fmpy, as a host reads them).

    .venv/bin/python benchmarks/bench_cable_outputs.py [--repeat N]

UmbilicalCable.fmu (and LumpedMassCable.fmu when moordyn is installed) built into a temporary folder
(models/ is not touched), stepped at h = 0.05 s with the vehicle end moving 1 cm per step on a circle in a
0.3 m/s current (relative drag on, the default), and timed per step [us, median] with the host reading:
  - the 10 interface outputs (forces, tensions, residual, iterations);
  - those and the stiffness and damping (the stiffness-aware coupling reads them);
  - those and solver_error_estimate;
  - those and the 80 shape outputs (shape_{x,y,z}_i, shape_tension_i);
  - everything (what `tethersim run` records by default).
Not reading an optional output costs nothing (it is computed when read); the differences are its cost.
"""

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from tethersim.fmus import build as fmubuild

BASE = ["end_force_x", "end_force_y", "end_force_z", "top_force_x", "top_force_y", "top_force_z", "end_tension",
        "top_tension", "solver_residual", "solver_iterations"]
COUPLING = [f"end_{kind}_{i}{j}" for kind in ("stiffness", "damping") for i in "xyz" for j in "xyz"]


def _shape(n=20):
    return [f"shape_{a}_{i}" for i in range(1, n + 1) for a in "xyz"] + [f"shape_tension_{i}" for i in range(1, n + 1)]


def _instance(path: Path, root: Path, name: str):
    md = read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), str(root / name)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    return fmu, vr, outputs


def time_reads(fmu, vr, names, repeat, start):
    """Median [us] of setReal(end) + doStep + getReal(names) along the circle, from step `start`."""
    ends = [vr["end_x"], vr["end_y"], vr["end_z"]]
    refs = [vr[n] for n in names]
    samples = []
    radius, h = 1.0, 0.05
    for k in range(start, start + repeat):
        angle = 0.01 * k / radius
        position = [20.0 + radius * math.cos(angle), radius * math.sin(angle), 30.0]
        t0 = time.perf_counter_ns()
        fmu.setReal(ends, position)
        fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
        fmu.getReal(refs)
        samples.append(time.perf_counter_ns() - t0)
    return statistics.median(samples) / 1000.0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=400, help="steps per timing (default 400)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="tethersim_bench_outputs_") as tmp:
        tmp = Path(tmp)
        specs = [s for s in fmubuild.SPECS if s.model_identifier == "UmbilicalCable"]
        try:
            import moordyn  # noqa: F401
            specs += [s for s in fmubuild.OPTIONAL_SPECS if s.model_identifier == "LumpedMassCable"]
        except ImportError:
            print("moordyn not installed: LumpedMassCable skipped")
        for spec in specs:
            path = fmubuild.build_fmu(spec, tmp / "models", validate=False)
            fmu, vr, outputs = _instance(path, tmp, spec.model_identifier)
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.setReal([vr["end_x"], vr["end_z"], vr["current_x"]], [21.0, 30.0, 0.3])
            fmu.exitInitializationMode()
            reads = [("interface outputs", BASE), ("+ stiffness and damping", BASE + COUPLING),
                     ("+ solver_error_estimate", BASE + ["solver_error_estimate"]),
                     ("+ shape (80 outputs)", BASE + _shape()), ("all outputs", outputs)]
            print(f"{spec.model_identifier}: doStep + getReal per step, median of {args.repeat} [us]")
            step = 0
            base = None
            for label, names in reads:
                names = [n for n in names if n in vr]
                time_reads(fmu, vr, names, 50, step)          # warm up on this read pattern
                step += 50
                us = time_reads(fmu, vr, names, args.repeat, step)
                step += args.repeat
                base = us if base is None else base
                print(f"  {label:28s} {us:9.1f}   (+{us - base:7.1f})")
            fmu.terminate()
            fmu.freeInstance()


if __name__ == "__main__":
    main()
