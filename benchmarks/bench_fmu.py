"""Benchmark of the two FMUs through fmpy, beside a trivial pythonfmu FMU (the FMI floor).

    .venv/bin/python benchmarks/bench_fmu.py [--repeat N]

Prints the size and build time of each FMU, the instantiate time (first instance in the process, which
loads the bundled Python modules, and a further one), and the median cost of one fmi2DoStep:
  - UnderwaterVehicle: h = 0.05 s with the default sub-step (one RK4 step), constant inputs;
  - UmbilicalCable: after a small move of the vehicle end (1 mm, alternating), warm-started shooting
    in a 0.1 m/s current, and the closed form without current;
  - Trivial: a pythonfmu FMU whose do_step copies one input to one output.
and the median cost of a setReal of one input and a getReal of one output on the trivial FMU.
Everything is built into a temporary folder (models/ is not touched).
"""

import argparse
import statistics
import tempfile
import textwrap
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from pythonfmu import FmuBuilder

from tethersim.cores import cable as cable_core
from tethersim.fmus import build as fmubuild
from tethersim.cores import vehicle as vehicle_core

TRIVIAL = textwrap.dedent('''
    from pythonfmu import Fmi2Causality, Fmi2Slave, Real

    class Trivial(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.u = 0.0
            self.y = 0.0
            self.register_variable(Real("u", causality=Fmi2Causality.input))
            self.register_variable(Real("y", causality=Fmi2Causality.output))

        def do_step(self, current_time, step_size):
            self.y = self.u
            return True
''')


def _instance(path: Path, root: Path, name: str):
    md = read_model_description(str(path))
    unzipdir = extract(str(path), str(root / name))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    start = time.perf_counter()
    fmu.instantiate()
    elapsed = time.perf_counter() - start
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}, elapsed


def _median_us(samples_ns):
    return statistics.median(samples_ns) / 1000.0


def _time_calls(call, repeat):
    samples = []
    for k in range(repeat):
        start = time.perf_counter_ns()
        call(k)
        samples.append(time.perf_counter_ns() - start)
    return samples


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=2000, help="calls per timing (default 2000)")
    args = parser.parse_args(argv)
    n = args.repeat

    with tempfile.TemporaryDirectory(prefix="tethersim_bench_fmu_") as tmp:
        tmp = Path(tmp)
        rows = []
        paths = {}
        for spec in fmubuild.SPECS:
            start = time.perf_counter()
            path = fmubuild.build_fmu(spec, tmp / "models", validate=False)
            build = time.perf_counter() - start
            start = time.perf_counter()
            problems = fmubuild.validate_fmu(path)
            check = time.perf_counter() - start
            paths[spec.model_identifier] = path
            rows.append((spec.model_identifier, path.stat().st_size, build, check, len(problems)))
        (tmp / "trivial").mkdir()
        script = tmp / "trivial" / "tethersim_bench_trivial.py"
        script.write_text(TRIVIAL)
        start = time.perf_counter()
        paths["Trivial"] = Path(FmuBuilder.build_FMU(script, dest=tmp / "models"))
        rows.append(("Trivial", paths["Trivial"].stat().st_size, time.perf_counter() - start, float("nan"), 0))

        print("FMU                  size [KiB]  build [s]  validate [s]  problems")
        for name, size, build, check, problems in rows:
            print(f"{name:<20} {size / 1024:10.0f} {build:10.2f} {check:13.2f} {problems:9d}")

        print("\ninstantiate [ms]     first   second")
        instances = {}
        for name in ("UnderwaterVehicle", "UmbilicalCable", "Trivial"):
            first, vr, t_first = _instance(paths[name], tmp, f"{name}_1")
            second, _, t_second = _instance(paths[name], tmp, f"{name}_2")
            second.terminate()
            second.freeInstance()
            instances[name] = (first, vr)
            print(f"{name:<20} {1e3 * t_first:6.1f} {1e3 * t_second:8.1f}")

        results = []
        trivial, tvr = instances["Trivial"]
        results.append(("Trivial doStep (FMI floor)",
                        _median_us(_time_calls(lambda k: trivial.doStep(k * 0.05, 0.05), n))))
        results.append(("Trivial setReal (1 value)",
                        _median_us(_time_calls(lambda k: trivial.setReal([tvr["u"]], [float(k)]), n))))
        results.append(("Trivial getReal (1 value)",
                        _median_us(_time_calls(lambda k: trivial.getReal([tvr["y"]]), n))))

        vehicle, vvr = instances["UnderwaterVehicle"]
        vehicle.setReal([vvr["tau_X"], vvr["tau_N"], vvr["current_y"]], [10.0, 0.5, 0.1])
        results.append(("UnderwaterVehicle doStep (h 0.05 s)",
                        _median_us(_time_calls(lambda k: vehicle.doStep(k * 0.05, 0.05), n))))

        cable, cvr = instances["UmbilicalCable"]
        for label, current in (("warm shooting, 0.1 m/s", 0.1), ("closed form, no current", 0.0)):
            cable.setReal([cvr["current_x"]], [current])
            cable.doStep(0.0, 0.05)
            samples = []
            for k in range(n):
                cable.setReal([cvr["end_x"]], [30.0 + 1e-3 * (k % 2)])  # a small end move
                start = time.perf_counter_ns()
                cable.doStep(k * 0.05, 0.05)
                samples.append(time.perf_counter_ns() - start)
            iterations = cable.getReal([cvr["solver_iterations"]])[0]
            results.append((f"UmbilicalCable doStep ({label}; {iterations:.0f} it.)", _median_us(samples)))
        # The stiffness-aware coupling: the 18 derivative outputs read after each step (one-sided
        # differences, computed only when read), without and with relative drag of a moving end.
        coupling_vrs = [vr for name, vr in cvr.items() if name.startswith(("end_stiffness_", "end_damping_"))]
        for label, end_vx in (("+ reading K, C; 0.1 m/s, end at rest", 0.0),
                              ("relative drag, end at 0.3 m/s; + reading K, C", 0.3)):
            cable.setReal([cvr["current_x"], cvr["end_vx"]], [0.1, end_vx])
            cable.doStep(0.0, 0.05)
            samples = []
            for k in range(n):
                cable.setReal([cvr["end_x"]], [30.0 + 1e-3 * (k % 2)])
                start = time.perf_counter_ns()
                cable.doStep(k * 0.05, 0.05)
                cable.getReal(coupling_vrs)
                samples.append(time.perf_counter_ns() - start)
            results.append((f"UmbilicalCable doStep ({label})", _median_us(samples)))
        cable.setReal([cvr["end_vx"]], [0.0])
        # the vehicle with a taut cable's stiffness applied in its RK4 stages (sub-step 0.05 -> ~0.028 s)
        vehicle.setReal([vvr["cable_stiffness_xx"], vvr["cable_stiffness_zz"]], [-1.7e3, -1.0])
        results.append(("UnderwaterVehicle doStep (h 0.05 s, taut cable stiffness applied)",
                        _median_us(_time_calls(lambda k: vehicle.doStep(k * 0.05, 0.05), n))))

        # The same work on the cores alone: the difference is the cost of FMI + pythonfmu + the wrapper.
        core_vehicle = vehicle_core.Vehicle()
        results.append(("  core alone: Vehicle.step (h 0.05 s)", _median_us(_time_calls(
            lambda k: core_vehicle.step(k * 0.05, 0.05, [10.0, 0, 0, 0, 0, 0.5], [0, 0, 0], [0, 0.1, 0]), n))))
        for label, current in (("warm shooting", 0.1), ("closed form", 0.0)):
            solver = cable_core.CableSolver()
            solver.solve((0, 0, 0), (30.0, 0, 40.0), (current, 0, 0))
            results.append((f"  core alone: CableSolver.solve ({label})", _median_us(_time_calls(
                lambda k: solver.solve((0, 0, 0), (30.0 + 1e-3 * (k % 2), 0, 40.0), (current, 0, 0)), n))))

        print("\nmedian cost [us]")
        for label, value in results:
            print(f"{label:<56} {value:9.1f}")
        for fmu, _ in instances.values():
            fmu.terminate()
            fmu.freeInstance()


if __name__ == "__main__":
    main()
