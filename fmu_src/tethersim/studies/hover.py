"""The hover study: station keeping on the umbilical against the current, and the operability envelope.

The paper's subject, flown as a BlueROV2 is: the autopilot (HoverController, station-keeping mode) holds the
vehicle at its start position and heading, 30 m below the cable's top, while the current pushes it and the
tether pulls. Every case is one run of models/Hovering.ssd (with the cable) or HoveringVehicleOnly.ssd
(without it) through the master with the real FMUs, over

    current speed  x  current direction relative to the heading (head: the water comes from ahead,
    beam: from port, following: from astern)  x  cable length (the cable case only)

Each run starts from the trimmed equilibrium (trim): the vehicle at rest at its station, level, with the
controller's integrators holding the wrench that balances the current's drag on the vehicle, its net
buoyancy and the tether's force at the tether point (the cable core's static solution there). Started
from rest instead, the first minute would be the integrators learning the load, which says nothing about
the station keeping. The metrics are taken after SETTLE_TIME.

Per case (cases.csv): position error from the station (RMS and max, 3-D), heading error, the thrusters'
mean total and peak thrust, the largest demand on a thruster against its limit (thrust_demand > 1: the
thrusters cannot give what the autopilot asks) and the share of time with a thruster at its limit, the
cable tension at both ends, and whether the tether rose above its top (with a buoyant tether in a weak
current the solution lies partly above the surface, where the model is not valid: flagged).

The runs go through tethersim.studies.sweep (run_cases): every line of the envelope advances together, a round
of the study runs the next speed of every line still open, in parallel (local processes, or a Dask
scheduler), a run that aborts or hangs costing that run alone. Each run's 3-D replay page (tethersim.analysis.animate) is
written beside its results CSV from the rows its metrics are read from (HoverSettings.animations;
--no-animations).

The operability envelope (envelope.csv): for each direction, cable length and case, the highest current in
which the vehicle still holds station (a completed run, the position error after SETTLE_TIME within the
tolerance and, over the run's last tenth, back within a tenth of it: not drifting off): the grid
speeds first, then bisection between the last speed held and the first one not held (assumes that a
current the vehicle cannot hold is not held at any higher speed either).

    from tethersim.studies.hover import HoverSettings, run_hover_study
    result = run_hover_study("results/hover", HoverSettings(lengths=(20.0, 60.0), speeds=(0.3, 0.6)))
"""
from __future__ import annotations

import csv
import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

SYSTEMS = {"with_cable": "Hovering.ssd", "without_cable": "HoveringVehicleOnly.ssd"}
#: The opt-in third case: the cable system with its `cable` from the dynamic cable FMU, run at the quasi-static
#: cable's envelope speed of each direction and length.
DYNAMIC_CASE = "with_dynamic_cable"
DYNAMIC_FMU = "LumpedMassCable.fmu"
CASE_LABELS = {"without_cable": "without cable", "with_cable": "with cable", DYNAMIC_CASE: "with dynamic cable"}
#: direction name -> angle [deg] of the water's velocity from the vehicle's heading (the vehicle heads north)
DIRECTIONS = {"head": 180.0, "beam": 90.0, "following": 0.0}
#: [s] the start of the window over which the metrics are taken
SETTLE_TIME = 20.0
#: the tolerance [m] of station keeping (max 3-D distance from the station after SETTLE_TIME)
TOLERANCE = 0.5
#: ... and at the end of the run (mean over its last FINAL_FRACTION) the vehicle must be back within this
#: fraction of it: a vehicle whose thrusters fall a little short drifts off slowly and would leave the
#: tolerance in a longer run (held, its integrators bring the error to ~0)
FINAL_FRACTION = 0.1
FINAL_TOLERANCE_FRACTION = 0.1
CASE_COLUMNS = ("case", "direction", "current", "length", "status", "held", "position_error_rms",
                "position_error_max", "position_error_final", "heading_error_max", "thrust_total_mean",
                "thrust_peak", "thrust_demand_max", "saturated_time_share", "end_tension_mean", "end_tension_max",
                "top_tension_mean", "top_tension_max", "tether_above_top", "wall_time", "message")
CASE_UNITS = {"current": "m/s", "length": "m", "position_error_rms": "m", "position_error_max": "m",
              "position_error_final": "m",
              "heading_error_max": "deg", "thrust_total_mean": "N", "thrust_peak": "N", "end_tension_mean": "N",
              "end_tension_max": "N", "top_tension_mean": "N", "top_tension_max": "N", "wall_time": "s"}
ENVELOPE_COLUMNS = ("case", "direction", "length", "highest_current_held", "first_current_not_held", "runs")


@dataclass(frozen=True)
class HoverSettings:
    """What the study varies and how; None means the system's default.

    models: folder with the hovering systems and their .ssv (None: the project's models/); depth [m]: the
    station's depth below the cable's top (vehicle.z0 and controller.z_ref; 30 m as in the systems);
    speeds [m/s]: the
    grid of current speeds, > 0, ascending; directions: names of DIRECTIONS; lengths [m]: cable lengths;
    stop_time [s] of each run (default 120); tolerance [m]: station held if the max position error after
    SETTLE_TIME stays below it; refine: bisection steps of the envelope after the grid (0: the grid alone);
    without_cable: also the vehicle alone; dynamic: also the dynamic cable at each envelope speed;
    build: build the FMUs first when missing or out of date; workers, scheduler: how the runs are spread
    (tethersim.studies.sweep: local processes, default the cores, or a Dask scheduler's address); animations: write
    each run's 3-D replay page beside its results (tethersim.analysis.animate)."""

    models: Path | None = None
    depth: float = 30.0
    speeds: tuple = (0.25, 0.5, 0.75, 1.0)
    directions: tuple = tuple(DIRECTIONS)
    lengths: tuple = (40.0, 60.0, 80.0, 100.0)
    stop_time: float | None = 120.0
    step_size: float | None = None
    tolerance: float = TOLERANCE
    refine: int = 3
    without_cable: bool = True
    dynamic: bool = False
    dynamic_cable: Path | None = None
    build: bool = True
    workers: int | None = None
    scheduler: str | None = None
    animations: bool = True


@dataclass(frozen=True)
class HoverResult:
    out_dir: Path
    cases: list          # one dict per run (CASE_COLUMNS, plus "csv")
    envelope: list       # one dict per (case, direction, length) (ENVELOPE_COLUMNS)
    figures: list
    cases_csv: Path
    envelope_csv: Path
    envelope_md: Path
    summary: Path
    wall_time: float
    animations: tuple = ()   # the replay pages, one beside each run's results CSV


# -- the trimmed equilibrium ---------------------------------------------------------------------------------
def current_vector(speed: float, direction: str, heading: float = 0.0) -> tuple[float, float, float]:
    """NED current [m/s] of `speed` flowing at DIRECTIONS[direction] from the heading [rad]."""
    angle = heading + math.radians(DIRECTIONS[direction])
    return (speed * math.cos(angle), speed * math.sin(angle), 0.0)


def _bound(values: dict, component: str, names) -> dict:
    return {n: float(values[f"{component}.{n}"]) for n in names if f"{component}.{n}" in values}


def trim(system, overrides: dict | None = None):
    """(wrench (6,) [N, N m], cable solution or None): the thrust that holds the vehicle of `system` at rest
    at its start position, level, on its start heading, in the system's current (overrides over its
    bindings): tau = C(nu_r) nu_r + D(nu_r) nu_r + g(eta) - tau_cable with nu_r = -[R^T v_c; 0], the vehicle
    core's equation of relative motion at rest (nu_dot = 0), and tau_cable the cable core's static force at
    the tether point (drag of the current alone: both ends at rest)."""
    import numpy as np

    from ..cores import cable as cable_core
    from ..cores import vehicle as vehicle_core

    values = {**system.parameters, **(overrides or {})}
    params = vehicle_core.VehicleParams.from_flat(_bound(values, "vehicle", vehicle_core.VehicleParams().flat()))
    start = [float(values.get(f"vehicle.{n}0", 0.0)) for n in ("x", "y", "z", "phi", "theta", "psi")]
    eta = np.array([start[0], start[1], start[2], 0.0, 0.0, start[5]])
    current = np.array([float(values.get(f"current_{a}", values.get(f"vehicle.current_{a}", 0.0))) for a in "xyz"])
    r = vehicle_core.rotation_matrix(*eta[3:6])
    nu_r = np.concatenate([-(r.T @ current), np.zeros(3)])
    wrench = (vehicle_core.coriolis_rigid_body(nu_r, params) @ nu_r
              + vehicle_core.coriolis_added_mass(nu_r, params) @ nu_r
              + vehicle_core.damping_matrix(nu_r, params) @ nu_r + vehicle_core.restoring_forces(eta, params))
    solution = None
    if "cable" in system.components:
        fields = [f.name for f in dataclasses.fields(cable_core.CableParams)]
        cparams = cable_core.CableParams(**{k: (int(v) if k == "relative_drag" else v)
                                           for k, v in _bound(values, "cable", fields).items()})
        top = tuple(float(values.get(f"cable.top_{a}", 0.0)) for a in "xyz")
        tether = eta[:3] + r @ params.r_t
        solution = cable_core.CableSolver(cparams).solve(top, tuple(tether), tuple(current), cparams.length)
        wrench = wrench - vehicle_core.cable_wrench(eta, solution.end_force, params.r_t)
    return wrench, solution


# -- runs ----------------------------------------------------------------------------------------------------
def case_overrides(system, speed: float, direction: str, length: float | None, depth: float | None = None) -> dict:
    """The overrides of one case: the current, the cable length, the station's depth (None: the system's),
    and the trim as the controller's start."""
    heading = float(system.parameters.get("vehicle.psi0", 0.0))
    current = current_vector(speed, direction, heading)
    overrides = {f"current_{a}": v for a, v in zip("xyz", current)}
    if depth is not None:
        overrides.update({"vehicle.z0": float(depth), "controller.z_ref": float(depth)})
    if length is not None:
        overrides["cable.length"] = float(length)
    wrench, _ = trim(system, overrides)
    overrides.update({f"controller.trim_{a}": float(v) for a, v in zip("XYZKMN", wrench)})
    return overrides


def no_metrics() -> dict:
    """The numbers of a case without rows after SETTLE_TIME (or without a run): NaN, not held."""
    out = {k: float("nan") for k in CASE_COLUMNS[CASE_COLUMNS.index("position_error_rms"):
                                                  CASE_COLUMNS.index("tether_above_top")]}
    return out | {"tether_above_top": False, "held": False}


def metrics(csv_path: Path, system, overrides: dict, tolerance: float, status: str, table=None) -> dict:
    """The case's numbers from its result CSV (see the module docstring), or from `table`, (header, data)
    already read from it; no_metrics() where the run has no rows after SETTLE_TIME."""
    import numpy as np

    from ..master.results import read_csv_rows

    out = no_metrics()
    if table is not None:
        header, data = table
    else:
        try:
            header, data, _ = read_csv_rows(Path(csv_path))
        except (OSError, ValueError):
            return out
    col = {n: i for i, n in enumerate(header)}
    late = data[:, 0] >= data[0, 0] + SETTLE_TIME if len(data) else np.zeros(0, bool)
    if not late.any():
        return out
    d = data[late]
    values = {**system.parameters, **overrides}
    ref = [float(values.get(f"controller.{n}_ref", 0.0)) for n in ("x", "y", "z", "psi")]
    err = np.sqrt(sum((d[:, col[f"vehicle.{a}"]] - ref[i]) ** 2 for i, a in enumerate("xyz")))
    psi_err = np.degrees(np.abs(np.remainder(d[:, col["vehicle.psi"]] - ref[3] + np.pi, 2 * np.pi) - np.pi))
    thrusts = np.abs(d[:, [col[f"controller.thrust_{i}"] for i in range(1, 9)]])
    final = d[:, 0] >= d[-1, 0] - FINAL_FRACTION * (d[-1, 0] - data[0, 0])
    out.update(position_error_rms=float(np.sqrt(np.mean(err ** 2))), position_error_max=float(err.max()),
               position_error_final=float(err[final].mean()),
               heading_error_max=float(psi_err.max()), thrust_total_mean=float(thrusts.sum(axis=1).mean()),
               thrust_peak=float(thrusts.max()), thrust_demand_max=float(d[:, col["controller.thrust_demand"]].max()),
               saturated_time_share=float(np.mean(d[:, col["controller.saturated_thrusters"]] > 0)))
    if "cable.end_tension" in col:
        end, top = d[:, col["cable.end_tension"]], d[:, col["cable.top_tension"]]
        out.update(end_tension_mean=float(end.mean()), end_tension_max=float(end.max()),
                   top_tension_mean=float(top.mean()), top_tension_max=float(top.max()))
        if "cable.top_force_z" in col:
            out["tether_above_top"] = bool((data[:, col["cable.top_force_z"]] < 0.0).any())
    out["held"] = (status == "completed" and out["position_error_max"] <= tolerance
                   and out["position_error_final"] <= FINAL_TOLERANCE_FRACTION * tolerance)
    return out


def replay_table(csv_path: Path):
    """The results of a run as read for its replay page (tethersim.analysis.animate.load_results), or None with a line
    on stderr when there are none to replay (a run that failed before its first row)."""
    from ..analysis.animate import AnimateError, load_results

    try:
        return load_results(csv_path)
    except AnimateError as exc:
        print(f"no replay of {csv_path}: {exc}", file=sys.stderr)
        return None


def run_hover_study(out_dir, settings: HoverSettings = HoverSettings()) -> HoverResult:
    """Run the hover study into out_dir (created); see the module docstring. Raises MasterError for a bad
    file or setting (a failing run is a case, not an error)."""
    from . import project
    from ..analysis.animate import AnimateError, write_html
    from ..cores.cable import CableError
    from ..interop.interface import replace_component
    from ..master import ConfigurationError, RunSettings, Simulation, read_system
    from .manoeuvres import StudySettings, dynamic_cable_fmu
    from .sweep import SweepSettings, case_csv, run_cases

    wall0 = time.perf_counter()
    out_dir = Path(out_dir)
    models = Path(settings.models) if settings.models is not None else project.models_dir()
    speeds = tuple(float(s) for s in settings.speeds)
    if not speeds or any(not (math.isfinite(s) and s > 0) for s in speeds) or list(speeds) != sorted(speeds):
        raise ConfigurationError(f"speeds must be > 0 and ascending, got {list(settings.speeds)}")
    bad = [d for d in settings.directions if d not in DIRECTIONS]
    if bad or not settings.directions:
        raise ConfigurationError(f"unknown direction {bad[0]!r} (known: {', '.join(DIRECTIONS)})" if bad else
                                 "the study needs at least one direction")
    if any(not (math.isfinite(float(L)) and L > 0) for L in settings.lengths) or not settings.lengths:
        raise ConfigurationError(f"cable lengths must be > 0, got {list(settings.lengths)}")
    if not (math.isfinite(settings.depth) and settings.depth > 0):
        raise ConfigurationError(f"depth must be > 0, got {settings.depth!r}")
    short = [L for L in settings.lengths if L <= settings.depth]
    if short:
        raise ConfigurationError(f"cable length {short[0]:g} m cannot reach the station {settings.depth:g} m below "
                                 f"the top: lengths must be longer than the depth")
    if not (math.isfinite(settings.tolerance) and settings.tolerance > 0):
        raise ConfigurationError(f"tolerance must be > 0, got {settings.tolerance!r}")
    systems = {case: read_system(models / name) for case, name in SYSTEMS.items()
               if case == "with_cable" or settings.without_cable}
    if settings.build:
        project.ensure_built(models, systems.values())
    dynamic_system = None
    if settings.dynamic:
        lookup = StudySettings(models=models, dynamic=True, dynamic_cable=settings.dynamic_cable, build=settings.build)
        fmu = dynamic_cable_fmu(models, lookup).resolve()
        dynamic_system = replace_component(systems["with_cable"], "cable", fmu, where=f"--dynamic-cable {fmu}")
        systems[DYNAMIC_CASE] = dynamic_system
    (out_dir / "runs").mkdir(parents=True, exist_ok=True)

    cases, envelope = [], []
    run_settings = SweepSettings(stop_time=settings.stop_time, step_size=settings.step_size, inputs=(),
                                 workers=settings.workers, scheduler=settings.scheduler, progress=False)
    round_number = [0]
    animations, animation_time = [], [0.0]

    def recorded(system):
        """Every output but the diagnostics the study neither reads nor draws: the cable's error estimate, and
        its shape when no replay is written (measured: they more than doubled the study's time, 100 s -> 238 s,
        and its 300 MB of results)."""
        names = [f"{c}.{v}" for c, v in Simulation(system, RunSettings()).record]
        return tuple(n for n in names if not n.endswith(".solver_error_estimate")
                     and (settings.animations or ".shape_" not in n))

    records = {case: recorded(system) for case, system in systems.items()}   # once, not in every round

    def run_round(pending):
        """Run the (case, direction, speed, length) of `pending` in parallel, a sweep per system; returns
        their rows, in order."""
        round_number[0] += 1
        rows = [None] * len(pending)
        by_case: dict[str, list] = {}
        for k, (case, direction, speed, length) in enumerate(pending):
            try:
                overrides = case_overrides(systems[case], speed, direction, length, settings.depth)
            except CableError as exc:   # no static cable solution to trim with: the run would fail the same way
                rows[k] = {"case": case, "direction": direction, "current": speed, "length": length,
                           "status": "failed", **no_metrics(), "wall_time": 0.0, "csv": "",
                           "message": f"trim: {type(exc).__name__}: {str(exc).split('; reproduce')[0]}"}
                continue
            by_case.setdefault(case, []).append((k, overrides))
        for case, items in by_case.items():
            system = systems[case]
            folder = out_dir / "runs" / f"round{round_number[0]}_{case}"
            result = run_cases(system.path, [o for _, o in items], folder,
                               dataclasses.replace(run_settings, record=records[case]))
            for j, ((k, overrides), row) in enumerate(zip(items, result.rows)):
                status = "completed" if row["status"] == "ok" else "failed"
                csv_path = case_csv(folder, j)
                table = replay_table(csv_path) if settings.animations else None
                m = metrics(csv_path, system, overrides, settings.tolerance, status,
                            None if table is None else (table.header, table.data))
                if table is not None:   # its replay page, from the rows read once for both
                    t0 = time.perf_counter()
                    try:
                        animations.append(write_html(table))
                    except AnimateError as exc:
                        print(f"no replay of {csv_path}: {exc}", file=sys.stderr)
                    animation_time[0] += time.perf_counter() - t0
                _, direction, speed, length = pending[k]
                rows[k] = {"case": case, "direction": direction, "current": speed, "length": length,
                           "status": status, **m, "wall_time": row["wall_time"], "message": row["message"],
                           "csv": str(csv_path.relative_to(out_dir))}
        for row in rows:
            cases.append(row)
            print(f"{CASE_LABELS[row['case']]}, {row['direction']} {row['current']:.3g} m/s"
                  + ("" if row["length"] is None else f", {row['length']:g} m")
                  + f": {'held' if row['held'] else 'not held'} (max error {row['position_error_max']:.3g} m, "
                  f"demand {row['thrust_demand_max']:.2f})", file=sys.stderr)
        return rows

    # every line of the envelope advances together: a round runs the next speed of every line still open
    lines = []
    for direction in settings.directions:
        for L in settings.lengths:
            lines.append({"case": "with_cable", "direction": direction, "length": float(L)})
        if settings.without_cable:
            lines.append({"case": "without_cable", "direction": direction, "length": None})
    for line in lines:
        line.update(held=0.0, not_held=None, grid=0, refined=0)

    def next_speed(line):
        if line["not_held"] is None:
            return speeds[line["grid"]] if line["grid"] < len(speeds) else None
        if line["refined"] < settings.refine:
            return 0.5 * (line["held"] + line["not_held"])
        return None

    while True:
        open_lines = [(line, next_speed(line)) for line in lines]
        open_lines = [(line, v) for line, v in open_lines if v is not None]
        if not open_lines:
            break
        rows = run_round([(line["case"], line["direction"], v, line["length"]) for line, v in open_lines])
        for (line, v), row in zip(open_lines, rows):
            if line["not_held"] is None:
                line["grid"] += 1
            else:
                line["refined"] += 1
            if row["held"]:
                line["held"] = v
            else:
                line["not_held"] = v
    for line in lines:
        envelope.append({"case": line["case"], "direction": line["direction"], "length": line["length"],
                         "highest_current_held": line["held"], "first_current_not_held": line["not_held"],
                         "runs": line["grid"] + line["refined"]})
    if dynamic_system is not None:
        pending = [(DYNAMIC_CASE, e["direction"], e["highest_current_held"], e["length"]) for e in envelope
                   if e["case"] == "with_cable" and e["highest_current_held"] > 0]
        if pending:
            run_round(pending)

    cases_csv, envelope_csv, envelope_md = out_dir / "cases.csv", out_dir / "envelope.csv", out_dir / "envelope.md"
    _write_csv(cases_csv, CASE_COLUMNS + ("csv",), cases)
    _write_csv(envelope_csv, ENVELOPE_COLUMNS, envelope)
    envelope_md.write_text(envelope_markdown(envelope, cases, settings))
    figures = plot_hover(cases, envelope, settings, out_dir)
    wall = time.perf_counter() - wall0
    summary = out_dir / "hover.json"
    summary.write_text(json.dumps({
        "models": str(models), "systems": {c: SYSTEMS[c] for c in systems if c in SYSTEMS}, "depth": settings.depth,
        "speeds": list(speeds),
        "directions": {d: DIRECTIONS[d] for d in settings.directions}, "lengths": list(settings.lengths),
        "stop_time": settings.stop_time, "step_size": settings.step_size, "tolerance": settings.tolerance,
        "settle_time": SETTLE_TIME, "refine": settings.refine, "runs": len(cases), "case_units": CASE_UNITS,
        "figures": [p.name for p in figures], "wall_time": wall,
        "animations": len(animations), "animation_wall_time": animation_time[0],
        "dynamic_cable": None if dynamic_system is None else str(dynamic_system.components["cable"].source),
    }, indent=2) + "\n")
    return HoverResult(out_dir, cases, envelope, figures, cases_csv, envelope_csv, envelope_md, summary, wall,
                       tuple(animations))


def _write_csv(path: Path, columns, rows) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for r in rows:
            writer.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r[c], float) else r[c])
                             for c in columns])


def envelope_markdown(envelope: list, cases: list, settings: HoverSettings) -> str:
    """The envelope as a table: one row per cable length (and 'no cable'), one column per direction."""
    directions = list(dict.fromkeys(e["direction"] for e in envelope))
    lengths = list(dict.fromkeys(e["length"] for e in envelope if e["case"] == "with_cable"))
    value = {(e["case"], e["direction"], e["length"]): e for e in envelope}
    lines = [f"Highest current [m/s] in which the vehicle holds station {settings.depth:g} m below the cable's top "
             f"within {settings.tolerance:g} m (after "
             f"{SETTLE_TIME:g} s of {settings.stop_time:g} s runs, started trimmed); in brackets the first current "
             "not held", "", "| cable | " + " | ".join(directions) + " |", "|---|" + "---:|" * len(directions)]

    def cell(e):
        if e is None:
            return "–"
        nxt = e["first_current_not_held"]
        return f"{e['highest_current_held']:.3g}" + ("" if nxt is None else f" ({nxt:.3g})")

    for L in lengths:
        lines.append(f"| {L:g} m | " + " | ".join(cell(value.get(("with_cable", d, L))) for d in directions) + " |")
    if any(e["case"] == "without_cable" for e in envelope):
        lines.append("| none | " + " | ".join(cell(value.get(("without_cable", d, None))) for d in directions) + " |")
    dynamic = [c for c in cases if c["case"] == DYNAMIC_CASE]
    if dynamic:
        lines += ["", "With the dynamic cable (the quasi-static cable swapped for it) at the quasi-static envelope "
                  "speed: " + "; ".join(f"{c['direction']} {c['length']:g} m {c['current']:.3g} m/s: "
                              f"{'held' if c['held'] else 'not held'} (max error {c['position_error_max']:.2g} m)"
                              for c in dynamic)]
    above = [c for c in cases if c["tether_above_top"]]
    if above:
        lines += ["", f"{len(above)} of {len(cases)} runs had the buoyant tether rise above its top end (model not "
                  "valid there: no water surface): " + ", ".join(
                      f"{c['direction']} {c['current']:.3g} m/s {c['length']:g} m" for c in above[:6])
                  + (" ..." if len(above) > 6 else "")]
    return "\n".join(lines) + "\n"


def plot_hover(cases: list, envelope: list, settings: HoverSettings, out_dir: Path) -> list:
    """envelope.png (highest current held against cable length per direction, the vehicle alone as a
    dashed line) and thrust.png (mean total thrust and largest thruster demand against current)."""
    from .manoeuvres import pyplot

    plt = pyplot()
    colours = {"head": "tab:blue", "beam": "tab:orange", "following": "tab:green"}
    markers, sizes = {"head": "o", "beam": "^", "following": "s"}, {"head": 5, "beam": 8, "following": 10}
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for d in dict.fromkeys(e["direction"] for e in envelope):
        line = sorted((e["length"], e["highest_current_held"]) for e in envelope
                      if e["direction"] == d and e["case"] == "with_cable")
        if line:   # hollow, larger markers for the later directions: lines that coincide stay visible
            ax.plot([p[0] for p in line], [p[1] for p in line], "-", marker=markers[d], ms=sizes[d],
                    mfc="none" if d != "head" else colours[d], color=colours[d], label=f"{d}, with cable")
        alone = [e["highest_current_held"] for e in envelope if e["direction"] == d and e["case"] == "without_cable"]
        if alone:
            ax.axhline(alone[0], color=colours[d], ls=(0, (4, 2 + 2 * list(colours).index(d))), lw=1.2,
                       label=f"{d}, without cable")
    ax.set_xlabel("cable length [m]")
    ax.set_ylabel("highest current held [m/s]")
    ax.set_title(f"Operability envelope: station held within {settings.tolerance:g} m")
    ax.grid(alpha=0.3)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    envelope_png = out_dir / "envelope.png"
    fig.tight_layout()
    fig.savefig(envelope_png, dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for d in dict.fromkeys(c["direction"] for c in cases):
        for case, style in (("with_cable", "-"), ("without_cable", "--")):
            rows = [c for c in cases if c["direction"] == d and c["case"] == case]
            if case == "with_cable" and rows:   # one cable length: the middle one of the study
                lengths = sorted({c["length"] for c in rows})
                rows = [c for c in rows if c["length"] == lengths[len(lengths) // 2]]
            rows.sort(key=lambda c: c["current"])
            if not rows:
                continue
            label = f"{d}, {CASE_LABELS[case]}" + (f" {rows[0]['length']:g} m" if case == "with_cable" else "")
            xs = [c["current"] for c in rows]
            axes[0].plot(xs, [c["thrust_total_mean"] for c in rows], style, marker="o", color=colours[d], label=label)
            axes[1].plot(xs, [c["thrust_demand_max"] for c in rows], style, marker="o", color=colours[d])
    axes[0].set_ylabel("mean total thrust of the 8 thrusters [N]")
    axes[1].set_ylabel("largest thruster demand / limit [-]")
    axes[1].axhline(1.0, color="k", lw=0.8)
    for ax in axes:
        ax.set_xlabel("current [m/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    thrust_png = out_dir / "thrust.png"
    fig.tight_layout()
    fig.savefig(thrust_png, dpi=110)
    plt.close(fig)
    return [envelope_png, thrust_png]
