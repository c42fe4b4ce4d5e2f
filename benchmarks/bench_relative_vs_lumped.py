"""Where the linear velocity profile of the quasi-static cable's relative drag is right, and where it is wrong,
measured against the lumped-mass (MoorDyn) cable.

    .venv/bin/python benchmarks/bench_relative_vs_lumped.py                   all three parts (some 10 minutes)
    .venv/bin/python benchmarks/bench_relative_vs_lumped.py --only tow        1a: steady tows
    .venv/bin/python benchmarks/bench_relative_vs_lumped.py --only moving     1b: vehicle end moving, top fixed
    .venv/bin/python benchmarks/bench_relative_vs_lumped.py --only system     2: the four manoeuvres, real FMUs
    .venv/bin/python benchmarks/bench_relative_vs_lumped.py --only tow --segments 50   (skip the 100-segment check)

The quasi-static cable (tethersim/cores/cable.py) with relative_drag = 1 takes the drag from the water velocity
relative to a cable whose velocity varies linearly between its ends, v(s) = v_top + (s/L)(v_end - v_top);
relative_drag = 0 is the paper's model (the current alone, the cable as if at rest). The dynamic reference is
tethersim/cores/lumped.py's LumpedCable (MoorDyn, default parameters: 50 segments, end_node_loads = 1). All runs use
the default cable (60 m, 7.6 mm, 0.1 N/m; quasi_static_speed u* = sqrt(|w| / c_n) = 0.146 m/s) in the
standard scenario's current, 0.3 m/s north. Forces are those of the cable ON the vehicle end (end) and ON the
top (top), NED; relative differences |F - F_lumped| / |F_lumped|.

1a  steady tow (tests/test_relative_vs_lumped.py:steady_tow): the top and the vehicle end (30 m below it and
    10 m behind it) both move at the same constant velocity; the line starts at rest in the relative current
    V_c - v from the quasi-static shape there and is towed TOW_TIME s. The whole cable then moves uniformly, the
    linear profile is exact. Columns: the settled lumped |F|, the change of the lumped forces over the last
    10 % of the tow (settled?), the same line at rest in V_c - v (before the tow) against the towed line
    (Galilean invariance makes the tow the same problem: the lumped model's own consistency) and against the
    quasi-static cable (its discretisation error), the relative differences of rd = 0 and rd = 1 to the towed
    line at both ends, and of rd = 1 to a towed line of 100 segments (convergence: what is left is the
    lumped line's discretisation).
1b  the vehicle end moves at a constant velocity from the static start (end 30 m below the top, at rest in the
    current; the lumped line starts from the quasi-static shape, settled 10 s) with the top fixed, for
    min(MOVING_LONGEST, MOVING_DISTANCE / v) s at step MOVING_STEP. The linear profile is an assumption here.
    Columns: mean and max of the relative end-force difference over the run after the first second, its value
    at the end of the run, the mean of the top one, for rd = 0 and rd = 1, and when the quasi-static solve
    failed (CableConvergenceError): the statistics then cover the run up to the failure. The row v = 0 (end
    held) is the control: the lumped line's own floor over the same time.
2   the study's four manoeuvres (models/manoeuvres/{surge,heave,sway,turning}.csv, 60 s, the system's step
    0.1 s) of models/TetheredVehicle.ssd through the tethersim master, the FMUs built freshly into a
    temporary folder (models/ is not touched): UmbilicalCable with rd = 0 (the system's value) and rd = 1
    (overridden), and LumpedMassCable in place of the cable. Columns: how far the run got (and why it stopped),
    peak end tension, mean end tension over the last third, the peak speed of the tether point (the top is
    fixed: relative to the top), the final position and its distance to the lumped run's, the largest position
    difference to the lumped run over the common time span.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from test_relative_vs_lumped import CURRENT, relative_difference, steady_tow  # noqa: E402

from tethersim.cores.cable import CableConvergenceError, CableError, CableParams, CableSolver  # noqa: E402
from _support import prepare_models  # noqa: E402

U_STAR = CableParams().quasi_static_speed

#: 1a: tow velocities [m/s, NED] and the duration of each tow [s]
TOWS = ((0.25, 0.0, 0.0), (0.3, 0.0, 0.0), (0.5, 0.0, 0.0), (1.0, 0.0, 0.0), (-0.5, 0.0, 0.0), (0.0, 0.5, 0.0))
TOW_TIME = 200.0
#: 1b: directions of the vehicle end's motion, speeds [m/s], longest run [s], largest distance [m], step [s]
DIRECTIONS = {"north (with the current)": (1.0, 0.0, 0.0), "south (against)": (-1.0, 0.0, 0.0),
              "east (across)": (0.0, 1.0, 0.0), "down": (0.0, 0.0, 1.0)}
SPEEDS = (0.05, 0.1, U_STAR, 0.3, 0.5, 0.8)
MOVING_LONGEST = 60.0
MOVING_DISTANCE = 20.0
MOVING_STEP = 0.1
MOVING_SKIP = 1.0
MOVING_TOP = (0.0, 0.0, 0.0)
MOVING_END = (0.0, 0.0, 30.0)
#: 2: the study's manoeuvres and what is recorded
MANOEUVRES = ("surge", "heave", "sway", "turning")
RECORD = ("vehicle.x", "vehicle.y", "vehicle.z", "cable.end_tension", "vehicle.tether_vx", "vehicle.tether_vy",
          "vehicle.tether_vz")


def fmt(x, spec=".2e"):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def table(header, rows):
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for r in rows:
        print("| " + " | ".join(str(c) for c in r) + " |")
    print()


# ---------------------------------------------------------------------------------------------------------------
# 1a
# ---------------------------------------------------------------------------------------------------------------
def part_tow(segments):
    print(f"## 1a. Steady tow: top and vehicle end at the same velocity v, current {CURRENT} m/s, end 30 m below "
          f"and 10 m behind the top, {TOW_TIME:g} s tow, lumped line {segments[0]} segments\n")
    rows = []
    for v in TOWS:
        t0 = time.perf_counter()
        tow = steady_tow(v, duration=TOW_TIME, n_segments=segments[0])
        fine = None
        if len(segments) > 1:
            fine = steady_tow(v, duration=TOW_TIME, n_segments=segments[1])
        wall = time.perf_counter() - t0
        relative = np.asarray(CURRENT) - np.asarray(v)
        row = [f"({v[0]:g}, {v[1]:g}, {v[2]:g})", f"{np.linalg.norm(relative):.3f}",
               f"{np.linalg.norm(tow.lumped_end):.3f}", f"{np.linalg.norm(tow.lumped_top):.3f}",
               fmt(tow.settle_change, ".1e"),
               f"{tow.error('rest', 'end'):.1e} / {tow.error('rest', 'top'):.1e}",
               f"{relative_difference(tow.rest_end, tow.rd1_end):.1e} / "
               f"{relative_difference(tow.rest_top, tow.rd1_top):.1e}",
               f"{tow.error('rd0', 'end'):.3f} / {tow.error('rd0', 'top'):.3f}",
               f"{tow.error('rd1', 'end'):.1e} / {tow.error('rd1', 'top'):.1e}"]
        if fine is not None:
            row.append(f"{fine.error('rd1', 'end'):.1e} / {fine.error('rd1', 'top'):.1e} "
                       f"(settle {fine.settle_change:.0e})")
        row.append(f"{wall:.0f}")
        rows.append(row)
    header = ["v [m/s]", "|V_c - v|", "lumped |F_end| [N]", "lumped |F_top| [N]", "change last 10 %",
              "lumped at rest in V_c-v vs towed, end / top", "lumped at rest in V_c-v vs qs, end / top",
              "rd=0 error end / top", "rd=1 error end / top"]
    if len(segments) > 1:
        header.append(f"rd=1 error vs {segments[1]} segments, end / top")
    header.append("wall [s]")
    table(header, rows)


# ---------------------------------------------------------------------------------------------------------------
# 1b
# ---------------------------------------------------------------------------------------------------------------
def moving_end(direction, speed, n_segments=50):
    """Top fixed, vehicle end from MOVING_END at speed along direction. Returns a dict of the statistics."""
    from tethersim.cores.lumped import LumpedCable, LumpedParams

    d = np.asarray(direction, float)
    vel = speed * d
    top, end0 = np.asarray(MOVING_TOP, float), np.asarray(MOVING_END, float)
    duration = MOVING_LONGEST if speed == 0.0 else min(MOVING_LONGEST, MOVING_DISTANCE / speed)
    n = int(round(duration / MOVING_STEP))
    start = CableSolver(CableParams(relative_drag=0)).solve(top, end0, CURRENT)
    line = LumpedCable(LumpedParams(n_segments=n_segments), top, end0, CURRENT,
                       initial_shape=start.shape(n_segments + 1))
    solvers = {rd: CableSolver(CableParams(relative_drag=rd)) for rd in (0, 1)}
    failed = {0: None, 1: None}
    errors = {rd: ([], []) for rd in (0, 1)}
    lumped_start = np.linalg.norm(line.end_force)
    floor = relative_difference(start.end_force, line.end_force)
    try:
        for k in range(1, n + 1):
            t = k * MOVING_STEP
            end = end0 + vel * t
            line.step(MOVING_STEP, top, end, vel)
            for rd, solver in solvers.items():
                if failed[rd] is not None:
                    continue
                try:
                    sol = solver.solve(top, end, CURRENT, top_velocity=(0.0, 0.0, 0.0), end_velocity=vel)
                except CableConvergenceError:
                    failed[rd] = t
                    continue
                if t >= MOVING_SKIP - 1e-9:
                    errors[rd][0].append(relative_difference(sol.end_force, line.end_force))
                    errors[rd][1].append(relative_difference(sol.top_force, line.top_force))
        lumped_final = np.linalg.norm(line.end_force)
    finally:
        line.close()
    out = {"duration": n * MOVING_STEP, "lumped_start": lumped_start, "lumped_final": lumped_final, "floor": floor}
    for rd in (0, 1):
        e_end, e_top = (np.array(x) for x in errors[rd])
        out[rd] = {"mean": e_end.mean() if e_end.size else math.nan, "max": e_end.max() if e_end.size else math.nan,
                   "last": e_end[-1] if e_end.size else math.nan, "top": e_top.mean() if e_top.size else math.nan,
                   "failed": failed[rd]}
    return out


def part_moving():
    print(f"## 1b. Vehicle end moving at constant velocity, top fixed: start at rest {MOVING_END} m below the top "
          f"{MOVING_TOP} in {CURRENT} m/s, 60 m cable; u* = {U_STAR:.3f} m/s; errors after the first "
          f"{MOVING_SKIP:g} s, step {MOVING_STEP:g} s\n")
    rows, floor = [], None
    cases = [("held (control)", (0.0, 0.0, 0.0), 0.0)] + [(n, d, v) for n, d in DIRECTIONS.items() for v in SPEEDS]
    for name, d, speed in cases:
        r = moving_end(d, speed)
        floor = r["floor"]
        cells = [name, f"{speed:.3f}", f"{speed / U_STAR:.2f}", f"{r['duration']:g}",
                 f"{r['lumped_start']:.2f} -> {r['lumped_final']:.2f}"]
        for rd in (0, 1):
            s = r[rd]
            cells += [f"{fmt(s['mean'])} / {fmt(s['max'])} / {fmt(s['last'])}", fmt(s["top"]),
                      "-" if s["failed"] is None else f"t = {s['failed']:.1f} s"]
        rows.append(cells)
    table(["end moves", "v [m/s]", "v / u*", "run [s]", "lumped |F_end| start -> end [N]",
           "rd=0 end error mean / max / last", "rd=0 top mean", "rd=0 failed", "rd=1 end error mean / max / last",
           "rd=1 top mean", "rd=1 failed"], rows)
    print(f"(At rest, t = 0: lumped vs quasi-static end force {floor:.1e}, the lumped line's floor here.)\n")


# ---------------------------------------------------------------------------------------------------------------
# 2
# ---------------------------------------------------------------------------------------------------------------
def _vector(text, name):
    m = re.search(rf"\b{name}=\[([^\]]*)\]", text)
    return None if m is None else np.array([float(x) for x in m.group(1).split(",")])


def run(system, out: Path, table_path: Path, overrides):
    """(columns dict, stop note) of one run; a run that stops early gives the rows it completed."""
    from tethersim.master import FMUStatusError, RunSettings, Simulation
    from tethersim.master.results import read_csv

    settings = RunSettings(stop_time=60.0, inputs=(table_path,), output=out, record=RECORD, progress=False,
                           overrides=overrides)
    note = None
    try:
        result = Simulation(system, settings).run()
        csv = result.csv_path
    except FMUStatusError as e:
        csv = e.csv_path
        message = str(e)
        when = re.search(r"at t=([0-9.eE+-]+) s", message)
        top, end, cur = (_vector(message, n) for n in ("top", "end", "current"))
        tv, ev = _vector(message, "top_velocity"), _vector(message, "end_velocity")
        reason = message.split(": ", 2)[-1][:60]
        if end is not None and ev is not None:
            # the reproducer the FMU gave, solved cold here: the solver's own exception class
            try:
                CableSolver(CableParams(relative_drag=1)).solve(top, end, cur, top_velocity=tv, end_velocity=ev)
                reason = "the cold solve here succeeds"
            except CableError as err:
                reason = type(err).__name__
            reason += (f"; end ({end[0]:.2f}, {end[1]:.2f}, {end[2]:.2f}) m moving at "
                       f"{np.linalg.norm(ev - tv):.2f} m/s")
        note = f"stops at t = {float(when.group(1)) if when else math.nan:.1f} s ({reason})"
    header, data = read_csv(csv)
    return {n: data[:, i] for i, n in enumerate(header)}, note


def part_system():
    from tethersim.interop.interface import replace_component
    from tethersim.master import read_system

    print("## 2. System level: models/TetheredVehicle.ssd, the study's manoeuvres, 60 s, step 0.1 s, current "
          "0.3 m/s north, vehicle at rest 30 m below the top\n")
    with tempfile.TemporaryDirectory(prefix="tethersim_bench_rvl_") as tmp:
        models = prepare_models(Path(tmp) / "models", lumped=True)
        cwd = os.getcwd()
        os.chdir(tmp)   # nothing may come from the source folder
        try:
            system = read_system(models / "TetheredVehicle.ssd")
            lumped = replace_component(system, "cable", models / "LumpedMassCable.fmu")
            cases = (("quasi-static rd=0", system, {"cable.relative_drag": 0}),
                     ("quasi-static rd=1", system, {"cable.relative_drag": 1}),
                     ("lumped mass (50 seg.)", lumped, {}))
            rows = []
            for name in MANOEUVRES:
                runs = {}
                for label, sysd, overrides in cases:
                    t0 = time.perf_counter()
                    cols, note = run(sysd, Path(tmp) / f"{name}_{len(runs)}.csv",
                                     models / "manoeuvres" / f"{name}.csv", overrides)
                    runs[label] = (cols, note, time.perf_counter() - t0)
                ref = runs["lumped mass (50 seg.)"][0]
                ref_p = np.stack([ref[f"vehicle.{c}"] for c in "xyz"], axis=1)
                for label, (cols, note, wall) in runs.items():
                    t = cols["time"]
                    p = np.stack([cols[f"vehicle.{c}"] for c in "xyz"], axis=1)
                    tension = cols["cable.end_tension"]
                    speed = np.linalg.norm(np.stack([cols[f"vehicle.tether_v{c}"] for c in "xyz"], axis=1), axis=1)
                    complete = note is None
                    last_third = tension[t >= 40.0 - 1e-9].mean() if complete else math.nan
                    m = min(len(t), len(ref_p))
                    max_diff = float(np.linalg.norm(p[:m] - ref_p[:m], axis=1).max())
                    final = p[-1]
                    to_lumped = float(np.linalg.norm(final - ref_p[-1])) if complete else math.nan
                    rows.append([name, label, "60 s" if complete else note, f"{tension.max():.2f}",
                                 fmt(last_third, ".3f"), f"{speed.max():.3f}",
                                 f"({final[0]:.2f}, {final[1]:.2f}, {final[2]:.2f})" + ("" if complete else
                                                                                       f" at {t[-1]:.1f} s"),
                                 fmt(to_lumped, ".3f") if label != "lumped mass (50 seg.)" else "",
                                 f"{max_diff:.3f} (to {t[m - 1]:.1f} s)" if label != "lumped mass (50 seg.)" else "",
                                 f"{wall:.1f}"])
            table(["manoeuvre", "cable", "run", "peak end tension [N]", "mean end tension t >= 40 s [N]",
                   "peak tether speed [m/s]", "final position (x, y, z) [m]", "final distance to lumped [m]",
                   "max |p - p_lumped| [m]", "wall [s]"], rows)
        finally:
            os.chdir(cwd)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", choices=("tow", "moving", "system"), default=None)
    parser.add_argument("--segments", default="50,100",
                        help="1a: segment counts of the lumped line, the first the reference, the second (optional) "
                             "the convergence check (default 50,100)")
    args = parser.parse_args(argv)
    segments = [int(s) for s in args.segments.split(",") if s.strip()]
    print(f"tethersim: relative drag (linear velocity profile) against the lumped-mass cable; "
          f"u* = quasi_static_speed = {U_STAR:.4f} m/s\n")
    if args.only in (None, "tow"):
        part_tow(segments)
    if args.only in (None, "moving"):
        part_moving()
    if args.only in (None, "system"):
        part_system()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
