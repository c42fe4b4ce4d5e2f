"""Benchmark of the co-simulation master (issue 5, "Speed").

    python benchmarks/bench_master.py                 real-time factor and master overhead, default system
    python benchmarks/bench_master.py --step 0.05     the same at another communication step
    python benchmarks/bench_master.py --step 0.05 --record vehicle.x,vehicle.y,vehicle.z,cable.end_tension
                                                      the same recording only these (as a sweep's --record):
                                                      outputs nobody reads are not computed (the cable's shape
                                                      and error estimate)
    python benchmarks/bench_master.py --system mock   the same on the mock mass-spring pair (labelled)
    python benchmarks/bench_master.py --step 0.05 --record ... --against CHECKOUT
                                                      only the loop time per step of the default system, this
                                                      checkout's FMUs and those of another checkout (e.g. a git
                                                      worktree of an older commit, built there in a subprocess)
                                                      run alternately by this master in one process
    python benchmarks/bench_master.py --step 0.05 --record ... --floor
                                                      the default system beside its floor: the same three FMUs
                                                      with their model hooks emptied (no physics, no outputs
                                                      computed), run alternately: what the coupling's FMI calls
                                                      cost with nothing to compute, per call
    python benchmarks/bench_master.py --rss           also peak RSS for 1 h and 10 h simulated (subprocesses)
    python benchmarks/bench_master.py --rss --rss-system default   ... on the default system (slow: ~RTF x 11 h)

Figures:
- real-time factor: simulated seconds per wall second of the stepping loop (the JSON's loop_time)
  and of the whole run (FMU loading and initialisation included);
- master overhead per step (the figure): in one master run every FMU call of the stepping loop is
  timed; overhead = (loop time - time inside the calls) / time inside the calls. Everything else
  the loop does (time tables, status checks, transfers, CSV formatting and writing, progress
  polling, and the timing wrapper itself) counts as overhead;
- a bare replay: a loop making exactly the same FMU calls (same value-reference arrays, same
  inputs, precomputed) and nothing else, on fresh instances in the same process; it must end in
  the bit-identical state (a check that the master adds no hidden calls). Its timing against
  separate master runs is printed too, but on a shared machine it is noise-dominated;
- peak RSS (ru_maxrss) of a fresh process running 1 h and 10 h of simulated time;
- the cable's Newton iterations per step (the mean and the distribution of its solver_iterations output, when
  recorded; a warm solve takes one shooting integration more than its iterations);
- --against: per-step loop times of this version's FMUs and another checkout's, runs alternating (so the
  machine's drifts of speed, 1.5x within minutes on the development VM, fall on both), their ratio per pair
  of runs, and the largest difference of the recorded columns (relative to each column's largest magnitude,
  absolute where that is below 1).
- --floor: the FMI floor of this coupling. Each FMU is built from its own slave script with the model hooks
  (_advance, _refresh_outputs, _fill_lazy_outputs) replaced by ones that do nothing (but set every output to 0
  once), so the same variables go through the same calls (pythonfmu, the status shim, TethersimSlave's checks,
  fmpy's ctypes, this master) and no model runs. Printed: the loop time per step of both, run alternately, and
  the floor's time per call; the difference is what the models cost (their physics and the hooks' own Python).
The default system is the main job, models/Hovering.ssd (station keeping on the tether, vehicle, cable
and controller, step 0.1 s), with FMUs freshly built into a temporary folder (until 2026-12-17 it was the
open-loop surge of TetheredVehicle.ssd, which with the product's buoyant tether pitches over at 27 s); the mock pair is tests/mock_fmus (TsMockMass + TsMockSpring), whose FMU calls are
nearly free, so its overhead ratio is the worst case.
"""
from __future__ import annotations

import argparse
import collections
import csv
import json
import os
import resource
import statistics
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))          # the mock FMUs live with the tests

from tethersim.master import RunSettings, Simulation, read_system  # noqa: E402


#: --step: the communication step of every run (None: the system's default experiment)
STEP = None
#: --record: the variables every run records (None: all outputs, as tethersim run)
RECORD = None


def copy_models(checkout: Path, folder: Path) -> None:
    """A checkout's system and parameter files (models/*.ssd, *.ssv and the manoeuvres) into folder."""
    for f in list((checkout / "models").glob("*.ssd")) + list((checkout / "models").glob("*.ssv")):
        shutil.copy(f, folder)
    shutil.copytree(checkout / "models" / "manoeuvres", folder / "manoeuvres")


def prepare(kind: str, folder: Path) -> tuple[Path, str]:
    """(system file, label) in folder, FMUs built there."""
    folder.mkdir(parents=True, exist_ok=True)
    if kind == "default":
        from tethersim.fmus import build as fmubuild

        copy_models(REPO, folder)
        fmubuild.build_all(folder)
        return folder / "Hovering.ssd", "default system (Hovering.ssd, station keeping, real FMUs)"
    from mock_fmus.build import build_mocks
    from mock_fmus.systems import make_system

    mocks = build_mocks(folder / "fmus")
    ssd = make_system(folder / "MockPair.ssd", {"mass": mocks["TsMockMass"], "spring": mocks["TsMockSpring"]},
                      [("mass.x", "spring.x"), ("spring.F", "mass.F")], {"mass.m": 2.0, "spring.k": 4.0},
                      stop_time=60.0, step_size=0.05)
    return ssd, "MOCK pair (TsMockMass + TsMockSpring, no table), not the real FMUs"


def bare_loop(sim: Simulation, slaves: dict, drive_rows: dict) -> float:
    """The master's FMU calls for every step and nothing else; returns the loop's wall time [s]."""
    algorithm, record, _ = sim.start(slaves)
    sequence = []
    for slave, transfers, drive in algorithm._sequence:
        moves = tuple((tr.source.c_get_real, tr.source.component, tr.src_vrs, tr.n, tr.buf,
                       tr.target.c_set_real, tr.target.component, tr.dst_vrs) for tr in transfers)
        driven = None if drive is None else (slave.c_set_real, slave.component, drive.vrs, drive.n,
                                             drive_rows[slave.name])
        sequence.append((slave.c_do_step, slave.component, moves, driven))
    reads = tuple((get, comp, vrs, n, view) for get, comp, vrs, n, view, _ in record[0])
    t0, h, n = sim.start_time, sim.step_size, sim.n_steps
    sizes = [h] * (n - 1) + [sim.last_step]
    start = time.perf_counter()
    for k in range(n):
        t = t0 + k * h
        for do_step, comp, moves, driven in sequence:
            for get, src, svrs, cnt, buf, put, dst, dvrs in moves:
                get(src, svrs, cnt, buf)
                put(dst, dvrs, cnt, buf)
            if driven is not None:
                put_in, dcomp, vrs, cnt, rows = driven
                put_in(dcomp, vrs, cnt, rows[k])
            do_step(comp, t, sizes[k], 1)
        for get, comp, vrs, cnt, buf in reads:
            get(comp, vrs, cnt, buf)
    elapsed = time.perf_counter() - start
    return elapsed


def do_step_costs(sim: Simulation, drive_rows: dict) -> dict[str, float]:
    """Median wall time [us] of each FMU's doStep in the coupled run (fresh instances, timed calls)."""
    slaves: dict = {}
    try:
        algorithm, record, _ = sim.start(slaves)
        times = {name: [] for name in slaves}
        t0, h = sim.start_time, sim.step_size
        clock = time.perf_counter
        for k in range(sim.n_steps - 1):
            t = t0 + k * h
            for slave, transfers, drive in algorithm._sequence:
                for tr in transfers:
                    tr.transfer(t)
                if drive is not None:
                    slave.c_set_real(slave.component, drive.vrs, drive.n, drive_rows[slave.name][k])
                start = clock()
                slave.c_do_step(slave.component, t, h, 1)
                times[slave.name].append(clock() - start)
        return {name: 1e6 * float(np.median(v)) for name, v in times.items()}
    finally:
        for s in slaves.values():
            s.close(sim.stop_time)


def drive_inputs(sim: Simulation) -> dict:
    """Per driven slave, the ctypes input buffers the master sets at each step (precomputed)."""
    from tethersim.master.slave import real_array

    rows = [np.zeros(len(t.columns)) for t in sim.tables]
    result: dict[str, list] = {}
    for table in sim.tables:
        table.reset()
    per_step = []
    for k in range(sim.n_steps):
        t = sim.start_time + k * sim.step_size
        for table, row in zip(sim.tables, rows):
            table.evaluate(t, row)
        per_step.append([row.copy() for row in rows])
    for comp, items in sim._drives.items():
        result[comp] = [real_array(len(items), [step[ti][ci] for ti, ci, _ in items]) for step in per_step]
    return result


def instrumented_run(system, out: Path) -> tuple[float, float, int, int, dict]:
    """One master run with every FMU call of the stepping loop timed.

    Returns (loop time, time inside the FMU calls, FMU calls, steps, {(component, call): seconds}). The
    timing wrapper's own cost lands partly in each side; the number of calls lets the reader weigh it
    (see wrapper_cost_us). The getReal time includes the outputs an FMU computes only when read (the
    cable's stiffness and damping, shape and error estimate)."""
    from tethersim.master import slave as slave_module

    clock = time.perf_counter
    acc = [0.0, 0, False]   # seconds in calls, calls, stepping started
    by_call: dict = {}

    def timed(f, key, starts_stepping=False):
        def wrapper(*args):
            if starts_stepping:
                acc[2] = True
            start = clock()
            status = f(*args)
            if acc[2]:
                spent = clock() - start
                acc[0] += spent
                acc[1] += 1
                by_call[key] = by_call.get(key, 0.0) + spent
            return status
        return wrapper

    original = slave_module.Slave.instantiate

    def instantiate(self):
        original(self)
        self.c_get_real = timed(self.c_get_real, (self.name, "getReal"))
        self.c_set_real = timed(self.c_set_real, (self.name, "setReal"))
        self.c_do_step = timed(self.c_do_step, (self.name, "doStep"), starts_stepping=True)

    slave_module.Slave.instantiate = instantiate
    try:
        sim = Simulation(system, RunSettings(step_size=STEP, record=RECORD, output=out / "instrumented.csv",
                                             progress=False))
        result = sim.run()
    finally:
        slave_module.Slave.instantiate = original
    return result.loop_time, acc[0], acc[1], sim.n_steps, by_call


def wrapper_cost_us(n: int = 200000) -> float:
    """Added wall time [us] of the timing wrapper around a trivial C call (libc labs)."""
    import ctypes

    labs = ctypes.CDLL(None).labs
    clock = time.perf_counter
    acc = [0.0]

    def wrapper(x):
        start = clock()
        r = labs(x)
        acc[0] += clock() - start
        return r

    t0 = clock()
    for _ in range(n):
        labs(1)
    plain = clock() - t0
    t0 = clock()
    for _ in range(n):
        wrapper(1)
    return 1e6 * (clock() - t0 - plain) / n


def speed(ssd: Path, label: str, out: Path, repeat: int) -> dict:
    """Master and bare loops alternately, `repeat` times each; the minimum of each is reported
    (timeit's rule: noise from other processes only ever adds time)."""
    system = read_system(ssd)
    master_times, bare_times, whole, same = [], [], [], True
    for _ in range(repeat):
        sim = Simulation(system, RunSettings(step_size=STEP, record=RECORD, output=out / "master.csv", progress=False))
        result = sim.run()
        master_times.append(result.loop_time)
        whole.append(result.wall_time)
        bare_sim = Simulation(system, RunSettings(step_size=STEP, record=RECORD, output=out / "bare.csv",
                                                  progress=False))
        rows = drive_inputs(bare_sim)
        slaves: dict = {}
        try:
            bare_times.append(bare_loop(bare_sim, slaves, rows))
            final = {f"{c}.{v}": slaves[c].real_values([v], sim.stop_time)[0] for c, v in bare_sim.record}
        finally:
            for s in slaves.values():
                s.close(sim.stop_time)
        same = same and all(final[k] == v or (np.isnan(final[k]) and np.isnan(v))
                            for k, v in result.final_values.items())
    costs = do_step_costs(Simulation(system, RunSettings(step_size=STEP, record=RECORD, output=out / "costs.csv",
                                                         progress=False)), rows)
    runs = [instrumented_run(system, out) for _ in range(repeat)]
    loop, inside, calls, steps, by_call = min(runs, key=lambda r: r[0])
    steps = sim.n_steps
    master, bare = min(master_times) / steps, min(bare_times) / steps
    simulated = sim.stop_time - sim.start_time
    return {
        "system": label, "algorithm": sim.algorithm, "step": sim.step_size, "steps": steps, "repeat": repeat,
        "simulated_s": simulated, "recorded_columns": len(sim.record),
        "rtf_stepping": simulated / min(master_times), "rtf_whole_run": simulated / min(whole),
        "master_us_per_step": 1e6 * master, "bare_calls_us_per_step": 1e6 * bare,
        "overhead_us_per_step": 1e6 * (master - bare), "overhead_ratio": (master - bare) / bare,
        "bare_loop_reproduces_master_state": same,
        "median_do_step_us": costs,
        "instrumented_loop_us_per_step": 1e6 * loop / steps, "inside_fmu_calls_us_per_step": 1e6 * inside / steps,
        "fmu_calls_per_step": calls / steps, "instrumented_overhead_ratio": (loop - inside) / inside,
        "us_per_step_by_call": {f"{c}.{f}": 1e6 * s / steps for (c, f), s in sorted(by_call.items())},
        "wrapper_cost_us_per_call": wrapper_cost_us(),
        "cable_iterations": column_after_start(out / "master.csv", "cable.solver_iterations"),
    }


def column_after_start(csv_path: Path, name: str) -> list[float] | None:
    """One column of a result CSV over its rows after t = 0 (None if it was not recorded)."""
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or name not in rows[0]:
        return None
    return [float(r[name]) for r in rows[1:]]


def prepare_other(checkout: Path, folder: Path) -> Path:
    """The default system with the FMUs of another checkout (its models, built by its own package in a
    subprocess: its fmu_src first on the path) in folder; the system file."""
    checkout = checkout.resolve()
    if not (checkout / "fmu_src" / "tethersim").is_dir():
        raise SystemExit(f"bench_master: --against {checkout}: not a tethersim checkout (no fmu_src/tethersim)")
    folder.mkdir(parents=True, exist_ok=True)
    copy_models(checkout, folder)
    env = dict(os.environ, PYTHONPATH=str(checkout / "fmu_src"))
    subprocess.run([sys.executable, "-c", "import sys; from pathlib import Path; from tethersim.fmus import build; "
                    "build.build_all(Path(sys.argv[1]))", str(folder)], env=env, cwd=checkout, check=True,
                   stdout=subprocess.DEVNULL)
    return folder / "Hovering.ssd"


#: appended to each slave script for --floor: the model hooks emptied (see the module docstring)
FLOOR_PATCH = """

# bench_master.py --floor: the FMU's plumbing with its model hooks emptied (the coupling's FMI floor)
def _floor_refresh(self):
    if not getattr(self, "_floor_outputs_set", False):   # every output 0 once (their start values are NaN)
        self._v.update(dict.fromkeys(self.output_names, 0))
        self._floor_outputs_set = True


{cls}._advance = lambda self, t, h: None
{cls}._refresh_outputs = _floor_refresh
{cls}._fill_lazy_outputs = lambda self, group: None
"""


def prepare_floor(folder: Path) -> Path:
    """The default system with the floor FMUs (FLOOR_PATCH) in folder; the system file."""
    import dataclasses

    from tethersim.fmus import build as fmubuild

    folder.mkdir(parents=True, exist_ok=True)
    copy_models(REPO, folder)
    scripts = folder / "floor_scripts"
    scripts.mkdir()
    for spec in fmubuild.SPECS:
        script = scripts / spec.script.name
        script.write_text(spec.script.read_text() + FLOOR_PATCH.format(cls=spec.model_identifier))
        fmubuild.build_fmu(dataclasses.replace(spec, script=script), folder)
    return folder / "Hovering.ssd"


def against(ours: Path, theirs: Path, out: Path, repeat: int) -> dict:
    """Loop times per step [us] of the two systems run alternately (the order swapped every pair), their ratio
    per pair, and the largest difference of the recorded columns over the whole run relative to each column's
    largest magnitude (or absolute, where that is below 1: a column at round-off around 0 has no scale)."""
    systems = {"this": read_system(ours), "other": read_system(theirs)}
    times: dict = {"this": [], "other": []}
    for i in range(repeat):
        for key in (("other", "this") if i % 2 == 0 else ("this", "other")):
            sim = Simulation(systems[key], RunSettings(step_size=STEP, record=RECORD, output=out / f"{key}.csv",
                                                       progress=False))
            times[key].append(1e6 * sim.run().loop_time / sim.n_steps)
    names = (out / "this.csv").read_text().splitlines()[0].split(",")
    this = np.genfromtxt(out / "this.csv", delimiter=",", skip_header=1, ndmin=2)
    other = np.genfromtxt(out / "other.csv", delimiter=",", skip_header=1, ndmin=2)
    worst = max((float(np.max(np.abs(this[:, j] - other[:, j])) / max(float(np.max(np.abs(other[:, j]))), 1.0)), c)
                for j, c in enumerate(names))
    return {"times": times, "ratios": [a / b for a, b in zip(times["this"], times["other"])], "worst": worst}


def print_alternating(r: dict, this: str, other: str) -> None:
    """The loop times per step of against()'s two systems, named ``this`` and ``other``."""
    for key, name in (("this", this), ("other", other)):
        t = r["times"][key]
        print(f"{name}: loop per step, {len(t)} runs alternating: min {min(t):.0f} us, median "
              f"{statistics.median(t):.0f} us (all: {', '.join(f'{x:.0f}' for x in t)})")


def rss_child(ssd: str, stop: float, out: str) -> None:
    sim = Simulation(read_system(ssd), RunSettings(stop_time=stop, step_size=STEP, output=Path(out), progress=False))
    result = sim.run()
    print(json.dumps({"stop": stop, "rows": result.steps + 1, "wall": result.wall_time,
                      "maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                      "csv_mb": os.path.getsize(out) / 1e6}))


def rss(ssd: Path, out: Path) -> list[dict]:
    results = []
    for hours in (1, 10):
        cmd = [sys.executable, __file__, "--rss-child", str(ssd), str(3600.0 * hours), str(out / f"rss{hours}.csv")]
        line = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1]
        results.append(dict(json.loads(line), hours=hours))
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--system", choices=("default", "mock"), default="default")
    parser.add_argument("--repeat", type=int, default=5, help="master/bare loop pairs (minimum reported)")
    parser.add_argument("--rss", action="store_true")
    parser.add_argument("--rss-system", choices=("default", "mock"), default="mock")
    parser.add_argument("--rss-child", nargs=3, help=argparse.SUPPRESS)
    parser.add_argument("--step", type=float, default=None, help="communication step [s] (default: the system's)")
    parser.add_argument("--record", default=None, help="comma-separated component.variable to record (default: all "
                        "outputs)")
    parser.add_argument("--against", type=Path, default=None, metavar="CHECKOUT",
                        help="another checkout: its FMUs and this one's, alternately (loop time only)")
    parser.add_argument("--floor", action="store_true",
                        help="the default system beside the same FMUs with their model hooks emptied, alternately")
    args = parser.parse_args()
    global STEP, RECORD
    STEP = args.step
    RECORD = None if args.record is None else tuple(n.strip() for n in args.record.split(",") if n.strip())
    if args.rss_child:
        rss_child(args.rss_child[0], float(args.rss_child[1]), args.rss_child[2])
        return
    with tempfile.TemporaryDirectory(prefix="bench_master_") as tmp:
        tmp = Path(tmp)
        ssd, label = prepare(args.system, tmp / "sys")
        if args.floor:
            floor = prepare_floor(tmp / "floor")
            r = against(ssd, floor, tmp, 2 * args.repeat)
            print_alternating(r, "the default system", "its floor (model hooks emptied)")
            print(f"  floor / system per pair of runs: median {1.0 / statistics.median(r['ratios']):.3f}")
            loop, inside, calls, steps, by_call = min((instrumented_run(read_system(floor), tmp)
                                                      for _ in range(args.repeat)), key=lambda x: x[0])
            print(f"  the floor, every FMU call timed: loop {1e6 * loop / steps:.1f} us/step, inside the "
                  f"{calls / steps:.0f} FMU calls {1e6 * inside / steps:.1f} us, master {1e6 * (loop - inside) / steps:.1f} us")
            print("  per step: " + ", ".join(f"{c}.{f} {1e6 * v / steps:.1f} us" for (c, f), v in sorted(by_call.items())))
            return
        if args.against is not None:
            other = prepare_other(args.against, tmp / "other")
            r = against(ssd, other, tmp, 2 * args.repeat)
            print_alternating(r, "this checkout", str(args.against))
            print(f"  this / other per pair of runs: median {statistics.median(r['ratios']):.3f}, "
                  f"{min(r['ratios']):.3f} - {max(r['ratios']):.3f}")
            print(f"  largest difference of a recorded column over the run: {r['worst'][0]:.2g} ({r['worst'][1]}; "
                  f"relative to the column's largest magnitude, absolute below 1)")
            return
        figures = speed(ssd, label, tmp, args.repeat)
        print(f"{figures['system']}: {figures['algorithm']}, step {figures['step']} s, {figures['steps']} steps, "
              f"{figures['recorded_columns']} recorded columns, best of {figures['repeat']}")
        print(f"  real-time factor: {figures['rtf_stepping']:.1f} (stepping loop), "
              f"{figures['rtf_whole_run']:.1f} (whole run incl. loading)")
        print(f"  bare replay, separate runs (a check that the calls are the same; its timing is only as good as the "
              f"machine is quiet): master {figures['master_us_per_step']:.1f} us/step, bare calls "
              f"{figures['bare_calls_us_per_step']:.1f} us/step")
        f = figures
        print(f"  same run, every FMU call timed: loop {f['instrumented_loop_us_per_step']:.1f} us/step, inside the "
              f"{f['fmu_calls_per_step']:.0f} FMU calls {f['inside_fmu_calls_us_per_step']:.1f} us -> master overhead "
              f"{f['instrumented_loop_us_per_step'] - f['inside_fmu_calls_us_per_step']:.1f} us = "
              f"{100 * f['instrumented_overhead_ratio']:.1f} % of the calls (target <= 20 %; timing wrapper "
              f"{f['wrapper_cost_us_per_call']:.2f} us per call, counted as overhead: conservative)")
        print("  per step, same run: " + ", ".join(f"{k} {v:.0f} us" for k, v in f["us_per_step_by_call"].items()))
        print("  median doStep per FMU: " + ", ".join(f"{k} {v:.1f} us" for k, v in figures["median_do_step_us"].items()))
        print(f"  bare loop reproduces the master's final state bit for bit: {figures['bare_loop_reproduces_master_state']}")
        iterations = figures["cable_iterations"]
        if iterations is not None:
            # a warm solve that converges in its kernel takes one shooting integration more than its iterations
            counts = sorted(collections.Counter(int(i) for i in iterations).items())
            print(f"  cable Newton iterations per step (solver_iterations): mean {statistics.fmean(iterations):.2f}; "
                  f"steps with 0, 1, ... iterations: " + ", ".join(f"{k}: {n}" for k, n in counts))
        if args.rss:
            rss_ssd, rss_label = (ssd, label) if args.rss_system == args.system else prepare(args.rss_system, tmp / "rss")
            rows = rss(rss_ssd, tmp)
            print(f"  peak RSS ({rss_label}):")
            for r in rows:
                print(f"    {r['hours']:>2} h simulated: {r['maxrss_kb'] / 1024:.1f} MB peak RSS, {r['rows']} rows, "
                      f"CSV {r['csv_mb']:.0f} MB, wall {r['wall']:.0f} s")
            print(f"    difference: {(rows[1]['maxrss_kb'] - rows[0]['maxrss_kb']) / 1024:.2f} MB")


if __name__ == "__main__":
    main()
