"""Benchmark of hovering: the controller's cost per step, one hover run, and the hover study.

    .venv/bin/python benchmarks/bench_hover.py              everything (the full study takes a few minutes)
    .venv/bin/python benchmarks/bench_hover.py --no-study   the controller and one run only

Printed:
  - HoverController.fmu through fmpy (target: < 20 us per fmi2DoStep, so it is never the bottleneck): the
    median of fmi2DoStep alone, and of the exchange a master does each step (setReal of the 12 state inputs,
    getReal of the 6 delivered wrench components, which computes the law and the allocation), the vehicle
    a millimetre off its station each step, alternately on either side, so that every output is recomputed;
    station keeping, and saturated (a pilot's command far beyond what the thrusters give);
  - one 120 s run of models/Hovering.ssd through the master (wall time, real-time factor) and of
    HoveringVehicleOnly.ssd;
  - the default hover study (tethersim hover-study): wall time and number of runs.
Everything is built into a temporary folder (models/ is not touched).
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _support import prepare_models  # noqa: E402

STATE = ["x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"]
WRENCH = [f"tau_{a}" for a in "XYZKMN"]


def controller_cost(fmu_path: Path, root: Path, repeat: int, saturated: bool) -> tuple[float, float]:
    """(median us of fmi2DoStep, median us of setReal(state) + getReal(wrench))."""
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_path), str(root / f"c{saturated}")),
                    modelIdentifier="HoverController", instanceName="ctl")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["z"], vr["z_ref"]], [30.0, 30.0])
    if saturated:   # the pilot asks for far more surge than the thrusters give
        fmu.setReal([vr["tau_ff_X"]], [500.0])
    fmu.exitInitializationMode()
    state_vrs, wrench_vrs = [vr[n] for n in STATE], [vr[n] for n in WRENCH]
    steps, exchanges = [], []
    t, h = 0.0, 0.1
    for k in range(repeat):
        sign = 1.0 if k % 2 else -1.0   # small errors about the station: the integrators stay bounded
        values = [0.001 * sign, 0.0, 30.0 + 0.001 * sign, 0.001 * sign, -0.002 * sign, 0.003 * sign,
                  0.01 * sign, 0.0, 0.0, 0.0, 0.0, 0.001 * sign]
        start = time.perf_counter()
        fmu.setReal(state_vrs, values)
        fmu.getReal(wrench_vrs)
        middle = time.perf_counter()
        fmu.doStep(t, h)
        end = time.perf_counter()
        exchanges.append(middle - start)
        steps.append(end - middle)
        t += h
    fmu.terminate()
    fmu.freeInstance()
    return statistics.median(steps) * 1e6, statistics.median(exchanges) * 1e6


def one_run(models: Path, name: str, out: Path) -> tuple[float, float, int]:
    from tethersim.master import RunSettings, Simulation, read_system

    result = Simulation(read_system(models / name), RunSettings(output=out, progress=False)).run()
    return result.wall_time, result.end_time, result.steps


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3000)
    parser.add_argument("--no-study", action="store_true", help="skip the full hover study")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        models = prepare_models(tmp / "models")
        print("HoverController.fmu through fmpy (median of %d steps):" % args.repeat)
        for saturated in (False, True):
            step, exchange = controller_cost(models / "HoverController.fmu", tmp, args.repeat, saturated)
            what = "saturated (tau_ff_X = 500 N)" if saturated else "station keeping"
            print(f"  {what:30s} fmi2DoStep {step:6.1f} us   setReal(12 state) + getReal(6 wrench) "
                  f"{exchange:6.1f} us")
        for name in ("Hovering.ssd", "HoveringVehicleOnly.ssd"):
            wall, end, steps = one_run(models, name, tmp / f"{name}.csv")
            print(f"{name}: {end:g} s in {steps} steps, wall {wall:.2f} s (real-time factor {end / wall:.0f})")
        if not args.no_study:
            from tethersim.studies.hover import HoverSettings, run_hover_study

            start = time.perf_counter()
            result = run_hover_study(tmp / "hover", HoverSettings(models=models, build=False))
            wall = time.perf_counter() - start
            print(f"hover study (defaults): {len(result.cases)} runs in {wall:.1f} s "
                  f"({wall / len(result.cases):.2f} s per run)")
            print(result.envelope_md.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
