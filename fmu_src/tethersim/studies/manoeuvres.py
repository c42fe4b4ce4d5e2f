"""The paper's manoeuvre study: surge, heave, sway and turning with and without the umbilical cable.

Every manoeuvre table of models/manoeuvres/ is run twice through the master with the real FMUs: with
the cable and without it, same vehicle, current and thrust programme. The FMUs are built first when
missing or out of date, as `tethersim run` does.

Flown as a pilot flies a BlueROV2 (default, StudySettings.piloted): the table's thrust is the pilot's
command, given to the autopilot as feed-forward (controller.tau_ff_*) with the autopilot in stabilise
mode (roll and pitch held level, controller.mode = 1), in Hovering.ssd and HoveringVehicleOnly.ssd
(cable.relative_drag = 0 as in the open-loop systems, see Cable.ssv). The thrust the vehicle gets is
what the eight thrusters deliver. Open loop (`--open-loop`): the table drives the vehicle's tau_*
directly in TetheredVehicle.ssd and VehicleOnly.ssd, as the paper's manoeuvres were run; nothing then
holds the attitude, and the Munk moment and the tether's pull pitch and turn the vehicle (README).
Written into the output folder:

    runs/<manoeuvre>_{with,without}_cable.csv/.json   the master's results and metadata
    runs/<manoeuvre>_{with,without}_cable.html        each run's 3-D replay (tethersim.analysis.animate; off with
                                                       StudySettings.animations = False, --no-animations)
    trajectories_3d.png, plan_view.png, speeds.png, euler_angles.png, cable_tension.png,
    cable_shapes.png                                   the comparison figures
    differences.csv, differences.md                    the table of the differences (long form)
    study.json                                         settings, files, wall times

Opt-in third case (StudySettings.dynamic, `tethersim study --dynamic-cable [FMU]`): quasi-static vs
dynamic cable. TetheredVehicle.ssd runs once more with the `cable` component taken from another FMU with
the UmbilicalCable interface (default models/LumpedMassCable.fmu, MoorDyn's lumped-mass cable, built
when missing or out of date), through the same replacement as `tethersim run --replace` (interface
checked first). It adds runs/<manoeuvre>_with_dynamic_cable.csv/.json, its own line in every figure,
and the table columns with_dynamic_cable and dynamic_minus_quasi_static (DYNAMIC_COLUMNS) with rows for
the final position, the tension peaks and their overshoot (dynamic_rows). The cable shapes stay those of
the quasi-static runs: the replacement FMU reports no node positions.

Every number of the table is computed from the result CSVs (functions `run_metrics` and
`differences`). The cable shapes are the cable core's CableSolution.shape at the recorded end and top
positions, current and length, with the cable parameters the FMU reported (run JSON); the force of
that solve is compared with the recorded one (study.json: shape_force_mismatch).

    from tethersim.studies.manoeuvres import StudySettings, run_study
    result = run_study("results/study", StudySettings(stop_time=20))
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

from . import project
from ..interop.interface import replace_component

MANOEUVRES = ("surge", "heave", "sway", "turning")
#: case name -> system file (in the models folder), open loop
CASES = {"without_cable": "VehicleOnly.ssd", "with_cable": "TetheredVehicle.ssd"}
#: case name -> system file of the piloted runs (the default), and what the study sets in them
PILOTED_CASES = {"without_cable": "HoveringVehicleOnly.ssd", "with_cable": "Hovering.ssd"}
PILOTED_OVERRIDES = {"controller.mode": 1}
PILOTED_CABLE_OVERRIDES = {"cable.relative_drag": 0}
#: [s] the length of a manoeuvre run when the settings give none (the piloted systems' own default is the
#: 120 s hover; the open-loop systems' is this)
MANOEUVRE_STOP = 60.0
#: the thrust columns of a manoeuvre table and the autopilot's feed-forward inputs they become when piloted
FEEDFORWARD = {f"vehicle.tau_{a}": f"controller.tau_ff_{a}" for a in "XYZKMN"}
#: The opt-in third case: the system of "with_cable" with its `cable` component from DYNAMIC_FMU (or another FMU).
DYNAMIC_CASE = "with_dynamic_cable"
#: Default FMU of the dynamic case, in the models folder; built there by tethersim.fmus.build (OPTIONAL_SPECS).
DYNAMIC_FMU = "LumpedMassCable.fmu"
CASE_LABELS = {"without_cable": "without cable", "with_cable": "with cable", DYNAMIC_CASE: "with dynamic cable"}
#: Inputs of the cable recorded besides all outputs, to recompute the cable shape afterwards.
CABLE_INPUTS = ("end_x", "end_y", "end_z", "top_x", "top_y", "top_z", "current_x", "current_y", "current_z", "length")
#: Points along the cable in cable_shapes.png.
SHAPE_POINTS = 60
#: The "late" part of a run, over which speeds are averaged: t >= t0 + LATE_FRACTION (T - t0).
LATE_FRACTION = 2.0 / 3.0
TABLE_COLUMNS = ("manoeuvre", "quantity", "unit", "without_cable", "with_cable", "difference")
#: Columns added to TABLE_COLUMNS by the dynamic case: its value, and with_dynamic_cable - with_cable.
DYNAMIC_COLUMNS = ("with_dynamic_cable", "dynamic_minus_quasi_static")

_STYLE = {"without_cable": dict(color="0.45", ls="--", lw=1.4), "with_cable": dict(color="tab:blue", ls="-", lw=1.6),
          DYNAMIC_CASE: dict(color="tab:red", ls="-", lw=1.2)}


@dataclass(frozen=True)
class StudySettings:
    """What a study may change; None means the systems' default experiment (0.1 s, Gauss-Seidel) and
    MANOEUVRE_STOP (60 s).

    models: folder holding the systems (PILOTED_CASES or CASES), their .ssv and manoeuvres/<name>.csv
    (None: the project's models/); manoeuvres: names of tables in manoeuvres/; shape_instants: number of
    instants, evenly spaced over the run (ends included), at which cable shapes are drawn; build: build the
    FMUs into `models` first when missing or out of date; dynamic: also run the dynamic-cable case (module
    docstring) with the cable FMU dynamic_cable (None: `models`/DYNAMIC_FMU, built when missing or out of
    date if `build`); piloted: fly the tables through the autopilot in stabilise mode (module docstring),
    False: open loop; animations: write each run's 3-D replay page beside its results."""

    models: Path | None = None
    manoeuvres: tuple[str, ...] = MANOEUVRES
    stop_time: float | None = None
    step_size: float | None = None
    algorithm: str | None = None
    shape_instants: int = 4
    build: bool = True
    dynamic: bool = False
    dynamic_cable: Path | None = None
    piloted: bool = True
    animations: bool = True


@dataclass(frozen=True)
class StudyResult:
    """runs: {(manoeuvre, case): results CSV}; figures: PNG paths; table_csv, table_md: the differences;
    rows: the table as dicts (TABLE_COLUMNS, + DYNAMIC_COLUMNS with the dynamic case; None for an empty
    cell); wall_time [s] of the whole study; cases: the case names run; dynamic_cable: the cable FMU of the
    dynamic case (None without it); failures: the runs an FMU stopped (their numbers are up to the stop);
    animations: the replay pages written (tethersim.analysis.animate), one per run."""

    out_dir: Path
    runs: dict
    figures: list
    table_csv: Path
    table_md: Path
    summary: Path
    rows: list
    wall_time: float
    cases: tuple = tuple(CASES)
    dynamic_cable: Path | None = None
    failures: dict = dataclasses.field(default_factory=dict)   # run name -> the one line of why it stopped
    animations: tuple = ()


# -- runs ------------------------------------------------------------------------------------------------
def dynamic_cable_fmu(models: Path, settings: StudySettings) -> Path:
    """The cable FMU of the dynamic case, ready to run: settings.dynamic_cable, else models/DYNAMIC_FMU,
    which (when settings.build) is built there by tethersim.fmus.build when missing or built from other
    sources. Raises ConfigurationError (one line) when the Python package the model needs in the host is
    not installed (moordyn for LumpedMassCable) or the build fails, SystemFileError when the FMU is absent
    or unreadable."""
    import importlib.util

    from ..master import ConfigurationError, MasterError, SystemFileError
    from ..master.slave import read_fmu_description

    default = models / DYNAMIC_FMU
    fmu = Path(settings.dynamic_cable) if settings.dynamic_cable is not None else default
    ours = fmu.resolve() == default.resolve()
    try:
        fmubuild = project.fmubuild_module()
    except MasterError:
        fmubuild = None     # no builder here: run the FMU that is there
    if ours or fmu.is_file():
        cosim = None if ours else read_fmu_description(fmu).coSimulation   # None: model exchange only (refused later)
        identifier = Path(DYNAMIC_FMU).stem if ours else getattr(cosim, "modelIdentifier", None)
        spec = next((s for s in getattr(fmubuild, "OPTIONAL_SPECS", ()) if s.model_identifier == identifier), None)
        if spec is not None and spec.requires and importlib.util.find_spec(spec.requires) is None:
            raise ConfigurationError(f"the dynamic cable {fmu.name} needs the Python package {spec.requires!r}, "
                                     f"which is not installed (pip install {spec.requires})")
        if ours and settings.build and spec is not None and fmubuild.needs_build(models, (spec,)):
            print(f"building {fmu} ...", file=sys.stderr)
            try:
                fmubuild.build_fmu(spec, models)
            except fmubuild.FmuBuildError as e:
                lines = str(e).strip().splitlines() or [type(e).__name__]
                raise ConfigurationError(f"building {fmu.name} failed: {lines[0].strip()}") from None
    if not fmu.is_file():
        how = "run tethersim build, or leave out --no-build" if ours else "give the path of a built FMU"
        raise SystemFileError(f"dynamic cable FMU not found: {fmu} ({how})")
    return fmu


def piloted_table(table: Path, out: Path) -> Path:
    """The manoeuvre table with its thrust columns (vehicle.tau_*) renamed to the autopilot's feed-forward
    (controller.tau_ff_*), written to `out`: the pilot's stick becomes the thrust command the autopilot
    adds its attitude hold to. Comment lines and values are kept as they are."""
    lines = Path(table).read_text().splitlines(keepends=True)
    for i, line in enumerate(lines):
        if line.strip() and not line.lstrip().startswith("#"):
            cols = line.rstrip("\r\n").split(",")
            lines[i] = ",".join(FEEDFORWARD.get(c.strip(), c) for c in cols) + "\n"
            break
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("".join(lines))
    return out


def _run_one(system, table: Path, settings: StudySettings, csv_path: Path, overrides=None):
    from ..master import RunSettings, Simulation

    stop = settings.stop_time if settings.stop_time is not None else MANOEUVRE_STOP
    base = RunSettings(stop_time=stop, step_size=settings.step_size, algorithm=settings.algorithm,
                       inputs=(table,), output=csv_path, progress=False, overrides=dict(overrides or {}))
    record = [f"{c}.{v}" for c, v in Simulation(system, base).record]
    if "cable" in system.components:
        record += [f"cable.{n}" for n in CABLE_INPUTS]
    record += [f"vehicle.tau_{n}" for n in "XYZKMN"] + [f"vehicle.current_{a}" for a in "xyz"]
    return Simulation(system, dataclasses.replace(base, record=tuple(dict.fromkeys(record)))).run()


def replay_pages(csv_paths) -> tuple[tuple, float]:
    """(the replay pages written, one beside each results CSV, .html; wall time [s] it took). A run that
    cannot be replayed (a failure before its first row) gets a line on stderr and no page: the study goes
    on without it."""
    from ..analysis.animate import AnimateError, write_html

    wall0 = time.perf_counter()
    pages = []
    for csv_path in csv_paths:
        try:
            pages.append(write_html(csv_path))
        except AnimateError as exc:
            print(f"no replay of {csv_path}: {exc}", file=sys.stderr)
    return tuple(pages), time.perf_counter() - wall0


def load_run(csv_path: Path) -> dict:
    """{column: (n,) array} of a results CSV."""
    from ..master.results import read_csv

    header, data = read_csv(csv_path)
    return {name: data[:, i] for i, name in enumerate(header)}


# -- metrics ---------------------------------------------------------------------------------------------
def speed(run: dict):
    """(n,) [m/s] speed over ground |(u, v, w)| (nu is relative to the earth)."""
    return (run["vehicle.u"] ** 2 + run["vehicle.v"] ** 2 + run["vehicle.w"] ** 2) ** 0.5


def water_speed(run: dict):
    """(n,) [m/s] speed through the water |nu_r,1| = |(u, v, w) - R^T v_c| with the recorded current v_c
    (NED) and R = R(phi, theta, psi) (Fossen's nu_r = nu - nu_c)."""
    import numpy as np

    from ..cores.vehicle import rotation_matrix

    nu1 = np.column_stack([run["vehicle.u"], run["vehicle.v"], run["vehicle.w"]])
    vc = np.column_stack([run[f"vehicle.current_{a}"] for a in "xyz"])
    angles = zip(run["vehicle.phi"], run["vehicle.theta"], run["vehicle.psi"])
    nu_c = np.array([rotation_matrix(phi, theta, psi).T @ v for (phi, theta, psi), v in zip(angles, vc)])
    return np.linalg.norm(nu1 - nu_c, axis=1)


def run_metrics(run: dict) -> dict:
    """Figures of one run (arrays of load_run): distance [m] path length of the vehicle position;
    late_speed [m/s] mean speed over ground |(u, v, w)| (nu is relative to the earth) over the rows of the
    last third of the run (t >= t0 + 2/3 (T - t0)), which averages out the oscillation of a turn or of a
    cable-induced pitch; late_water_speed [m/s] the same for the speed through the water (water_speed);
    depth_change [m] z(T) - z(0); heading_change [deg] unwrapped psi(T) - psi(0); max_roll, max_pitch
    [deg] max |phi|, |theta|; max_end_tension, max_top_tension [N]; start_end_tension [N] the tension at
    the vehicle in the first row; late_end_tension, late_top_tension [N] mean tensions over the last third
    (the tensions None without cable)."""
    import numpy as np

    p = np.column_stack([run["vehicle.x"], run["vehicle.y"], run["vehicle.z"]])
    psi = np.unwrap(run["vehicle.psi"])
    cable = "cable.end_tension" in run
    late = late_rows(run["time"])
    return {
        "distance": float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))),
        "late_speed": float(np.mean(speed(run)[late_rows(run["time"])])),
        "late_water_speed": float(np.mean(water_speed(run)[late_rows(run["time"])])),
        "final_position": p[-1].tolist(),
        "depth_change": float(p[-1, 2] - p[0, 2]),
        "heading_change": math.degrees(psi[-1] - psi[0]),
        "max_roll": math.degrees(float(np.max(np.abs(run["vehicle.phi"])))),
        "max_pitch": math.degrees(float(np.max(np.abs(run["vehicle.theta"])))),
        "max_end_tension": float(np.max(run["cable.end_tension"])) if cable else None,
        "max_top_tension": float(np.max(run["cable.top_tension"])) if cable else None,
        "start_end_tension": float(run["cable.end_tension"][0]) if cable else None,
        "late_end_tension": float(np.mean(run["cable.end_tension"][late])) if cable else None,
        "late_top_tension": float(np.mean(run["cable.top_tension"][late])) if cable else None,
    }


def late_rows(t):
    """Boolean mask of the rows in the last third of the run (times t (n,) [s])."""
    return t >= t[0] + LATE_FRACTION * (t[-1] - t[0])


def differences(manoeuvre: str, without: dict, with_: dict, dynamic: dict | None = None) -> list:
    """Rows of the table (dicts over TABLE_COLUMNS) for one manoeuvre from the two runs' run_metrics.

    difference = with - without; speed loss [%] = 100 (1 - late speed with / without), over ground and
    through the water; final position
    difference [m] = |p_with(T) - p_without(T)|, split into its horizontal part (drift) and depth.
    With the dynamic case's run_metrics `dynamic`, the rows have the DYNAMIC_COLUMNS too
    (with_dynamic_cable for the quantities of one run, dynamic_minus_quasi_static = with_dynamic_cable -
    with_cable) and dynamic_rows follow."""
    def row(quantity, unit, key=None, diff=None):
        a, b = (without[key], with_[key]) if key else (None, None)
        if diff is None and a is not None and b is not None:
            diff = b - a
        values = dict(zip(TABLE_COLUMNS, (manoeuvre, quantity, unit, a, b, diff)))
        if dynamic is not None:
            c = dynamic[key] if key else None
            values.update(zip(DYNAMIC_COLUMNS, (c, c - b if c is not None and b is not None else None)))
        return values

    pa, pb = without["final_position"], with_["final_position"]
    horizontal = math.hypot(pb[0] - pa[0], pb[1] - pa[1])
    def loss(key):
        return 100.0 * (1.0 - with_[key] / without[key]) if without[key] > 0 else None

    rows = [
        row("distance travelled", "m", "distance"),
        row("speed over ground, last third", "m/s", "late_speed"),
        row("speed through the water, last third", "m/s", "late_water_speed"),
        row("speed loss over ground", "%", diff=loss("late_speed")),
        row("speed loss through the water", "%", diff=loss("late_water_speed")),
        row("final position difference", "m", diff=math.dist(pa, pb)),
        row("horizontal drift", "m", diff=horizontal),
        row("depth change", "m", "depth_change"),
        row("heading change", "deg", "heading_change"),
        row("max roll", "deg", "max_roll"),
        row("max pitch", "deg", "max_pitch"),
        row("max cable tension at the vehicle", "N", "max_end_tension"),
        row("max cable tension at the top", "N", "max_top_tension"),
    ]
    return rows if dynamic is None else rows + dynamic_rows(manoeuvre, without, with_, dynamic)


def dynamic_rows(manoeuvre: str, without: dict, with_: dict, dynamic: dict) -> list:
    """The rows only the dynamic case has (dicts over TABLE_COLUMNS + DYNAMIC_COLUMNS), from run_metrics:
    final north, east, depth [m] of each run; final position, dynamic vs quasi-static [m] = |p_dyn(T) -
    p_with(T)|; the tension at the vehicle in the first row [N] (both cables start from the same
    quasi-static shape); mean tensions over the last third [N]; peak tension overshoot [%] = 100 (max
    tension dynamic / quasi-static - 1), at the vehicle and at the top (the max of each run is in the rows
    of `differences`)."""
    def row(quantity, unit, a=None, b=None, c=None, dyn_diff=None):
        diff = b - a if a is not None and b is not None else None
        if dyn_diff is None and b is not None and c is not None:
            dyn_diff = c - b
        return dict(zip(TABLE_COLUMNS + DYNAMIC_COLUMNS, (manoeuvre, quantity, unit, a, b, diff, c, dyn_diff)))

    def overshoot(key):
        return 100.0 * (dynamic[key] / with_[key] - 1.0) if with_[key] > 0 else None

    p0, p1, p2 = without["final_position"], with_["final_position"], dynamic["final_position"]
    return [
        *(row(f"final {axis}", "m", p0[i], p1[i], p2[i]) for i, axis in enumerate(("north x", "east y", "depth z"))),
        row("final position, dynamic vs quasi-static cable", "m", dyn_diff=math.dist(p1, p2)),
        row("cable tension at the vehicle at the start", "N", None, with_["start_end_tension"],
            dynamic["start_end_tension"]),
        row("mean cable tension at the vehicle, last third", "N", None, with_["late_end_tension"],
            dynamic["late_end_tension"]),
        row("mean cable tension at the top, last third", "N", None, with_["late_top_tension"],
            dynamic["late_top_tension"]),
        row("peak tension overshoot at the vehicle, dynamic over quasi-static", "%",
            dyn_diff=overshoot("max_end_tension")),
        row("peak tension overshoot at the top, dynamic over quasi-static", "%",
            dyn_diff=overshoot("max_top_tension")),
    ]


def _write_table(rows: list, csv_path: Path, md_path: Path, settings_line: str, dynamic_fmu: str | None = None) -> None:
    """The table as CSV (full precision) and Markdown; dynamic_fmu: name of the dynamic case's cable FMU
    (None: no dynamic case, the columns are TABLE_COLUMNS only)."""
    columns = TABLE_COLUMNS if dynamic_fmu is None else TABLE_COLUMNS + DYNAMIC_COLUMNS
    with open(csv_path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for r in rows:
            # full precision (shortest round-trip repr): the CSV is data, the Markdown is for reading
            writer.writerow(["" if r[c] is None else (repr(r[c]) if isinstance(r[c], float) else r[c])
                             for c in columns])

    def cell(v):
        return "–" if v is None else f"{v:.3g}" if abs(v) < 1e3 else f"{v:.0f}"

    title = f"Differences caused by the cable ({settings_line}); difference = with - without."
    header = "| manoeuvre | quantity | unit | without cable | with cable | difference |"
    if dynamic_fmu is not None:
        title += (f" Dynamic cable: {dynamic_fmu}; dynamic - quasi-static = with dynamic cable - with cable "
                  "(the quasi-static one).")
        header += " with dynamic cable | dynamic - quasi-static |"
    lines = [title, "", header, "|---|---|---|" + "---:|" * (len(columns) - 3)]
    for r in rows:
        lines.append("| " + " | ".join([r["manoeuvre"], r["quantity"], r["unit"]]
                                       + [cell(r[c]) for c in columns[3:]]) + " |")
    md_path.write_text("\n".join(lines) + "\n")


# -- cable shapes ----------------------------------------------------------------------------------------
def cable_shapes(run: dict, metadata: dict, times) -> list:
    """[(t, shape (SHAPE_POINTS, 3), force mismatch [N])] at the recorded rows nearest to `times`: the
    cable core solved at the recorded top and end positions, current and length, with the Real cable
    parameters the FMU reported; mismatch = |recomputed end force - recorded end force|."""
    import numpy as np

    from ..cores import cable

    effective = metadata["effective_parameters"]
    names = [f.name for f in dataclasses.fields(cable.CableParams)]
    params = cable.CableParams(**{n: effective[f"cable.{n}"] for n in names if f"cable.{n}" in effective})
    settings = cable.SolverSettings(**{f.name: effective[f"cable.{f.name}"]
                                       for f in dataclasses.fields(cable.SolverSettings)
                                       if f"cable.{f.name}" in effective})
    solver = cable.CableSolver(params, settings)
    out = []
    for t in times:
        i = int(np.argmin(np.abs(run["time"] - t)))
        vec = lambda prefix: [run[f"cable.{prefix}{a}"][i] for a in "xyz"]  # noqa: E731
        sol = solver.solve(vec("top_"), vec("end_"), vec("current_"), run["cable.length"][i])
        mismatch = float(np.linalg.norm(sol.end_force - np.array(vec("end_force_"))))
        out.append((float(run["time"][i]), sol.shape(SHAPE_POINTS), mismatch))
    return out


# -- figures ---------------------------------------------------------------------------------------------
def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _cases(runs: dict) -> list:
    """The cases present in runs ({(manoeuvre, case): run}), in the order without, with, dynamic."""
    present = {case for _, case in runs}
    return [case for case in (*CASES, DYNAMIC_CASE) if case in present]


def _label(case: str, runs: dict) -> str:
    """Legend label; "with cable" says quasi-static when a dynamic cable is drawn beside it."""
    if case == "with_cable" and DYNAMIC_CASE in _cases(runs):
        return "with quasi-static cable"
    return CASE_LABELS[case]


def _legend(fig, axes):
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), frameon=False, fontsize=10)


def _save(fig, path: Path, top: float = 0.93) -> Path:
    fig.tight_layout(rect=(0, 0, 1, top))
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def _grid_2x2(plt, n, **kw):
    rows = 1 if n <= 2 else 2
    cols = min(n, 2)
    return plt.subplots(rows, cols, squeeze=False, **kw)


def plot_trajectories_3d(runs: dict, manoeuvres, path: Path) -> Path:
    plt = pyplot()
    rows = 1 if len(manoeuvres) <= 2 else 2
    cols = min(len(manoeuvres), 2)
    fig = plt.figure(figsize=(6.2 * cols, 5.2 * rows))
    for k, m in enumerate(manoeuvres):
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        for case in _cases(runs):
            r = runs[m, case]
            ax.plot(r["vehicle.y"], r["vehicle.x"], r["vehicle.z"], label=_label(case, runs), **_STYLE[case])
            ax.scatter([r["vehicle.y"][-1]], [r["vehicle.x"][-1]], [r["vehicle.z"][-1]], s=18,
                       color=_STYLE[case]["color"])
        r0 = runs[m, "without_cable"]
        ax.scatter([r0["vehicle.y"][0]], [r0["vehicle.x"][0]], [r0["vehicle.z"][0]], s=25, color="k", marker="o",
                   label="start")
        _equal_3d(ax, [runs[m, case] for case in _cases(runs)])
        ax.set_xlabel("east y [m]")
        ax.set_ylabel("north x [m]")
        ax.set_zlabel("depth z [m]")
        ax.set_title(m, fontsize=12)
    handles, labels = fig.axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), frameon=False, fontsize=10,
               bbox_to_anchor=(0.5, 0.965))
    fig.suptitle("Trajectories (NED, depth down; equal scales)", y=0.995, fontsize=12)
    return _save(fig, path, top=0.93)


def _equal_3d(ax, runs) -> None:
    """Equal scales on the three axes (a cube around the paths), depth increasing downwards."""
    import numpy as np

    pts = np.concatenate([np.column_stack([r["vehicle.y"], r["vehicle.x"], r["vehicle.z"]]) for r in runs])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * max(float(np.max(hi - lo)), 1e-3) * 1.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] + half, centre[2] - half)


def plot_plan_view(runs: dict, manoeuvres, path: Path) -> Path:
    plt = pyplot()
    fig, axes = _grid_2x2(plt, len(manoeuvres), figsize=(11, 9.5 if len(manoeuvres) > 2 else 5))
    for ax, m in zip(axes.flat, manoeuvres):
        for case in _cases(runs):
            r = runs[m, case]
            ax.plot(r["vehicle.y"], r["vehicle.x"], label=_label(case, runs), **_STYLE[case])
            ax.plot(r["vehicle.y"][-1], r["vehicle.x"][-1], "o", ms=4, color=_STYLE[case]["color"])
        r0 = runs[m, "without_cable"]
        ax.plot(r0["vehicle.y"][0], r0["vehicle.x"][0], "ko", ms=5, label="start")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("east y [m]")
        ax.set_ylabel("north x [m]")
        ax.set_title(m)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(manoeuvres):]:
        ax.set_visible(False)
    _legend(fig, axes)
    return _save(fig, path)


def _time_grid(runs, manoeuvres, path, names, labels, scale, unit, title) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(len(manoeuvres), len(names), figsize=(4.2 * len(names), 2.3 * len(manoeuvres) + 0.6),
                             sharex=True, squeeze=False)
    for i, m in enumerate(manoeuvres):
        for j, (name, label) in enumerate(zip(names, labels)):
            ax = axes[i, j]
            for case in _cases(runs):
                r = runs[m, case]
                values = name(r) if callable(name) else r[name]
                ax.plot(r["time"], scale * values, label=_label(case, runs), **_STYLE[case])
            ax.grid(True, alpha=0.3)
            if i == 0:
                ax.set_title(f"{label} [{unit}]")
            if j == 0:
                ax.set_ylabel(m, fontsize=11, fontweight="bold")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    _legend(fig, axes)
    fig.suptitle(title, x=0.01, ha="left", y=0.995, fontsize=11)
    return _save(fig, path, top=0.965)



def plot_speeds(runs, manoeuvres, path) -> Path:
    r = runs[manoeuvres[0], "with_cable"]
    current = ", ".join(f"{r[f'vehicle.current_{a}'][0]:g}" for a in "xyz")
    return _time_grid(runs, manoeuvres, path, ["vehicle.u", "vehicle.v", "vehicle.w", speed, water_speed],
                      ["surge u", "sway v", "heave w", "speed over ground", "speed through the water"], 1.0, "m/s",
                      f"Velocities: u, v, w in the body frame relative to the earth; current ({current}) m/s NED")


def plot_euler_angles(runs, manoeuvres, path) -> Path:
    return _time_grid(runs, manoeuvres, path, ["vehicle.phi", "vehicle.theta", "vehicle.psi"],
                      ["roll phi", "pitch theta", "yaw psi"], 180.0 / math.pi, "deg", "Euler angles (zyx)")


def plot_tension(runs, manoeuvres, path) -> Path:
    plt = pyplot()
    fig, axes = _grid_2x2(plt, len(manoeuvres), figsize=(11, 7 if len(manoeuvres) > 2 else 3.8), sharex=True)
    dynamic = DYNAMIC_CASE in _cases(runs)
    for ax, m in zip(axes.flat, manoeuvres):
        r = runs[m, "with_cable"]
        which = " (quasi-static)" if dynamic else ""
        ax.plot(r["time"], r["cable.end_tension"], color="tab:blue", lw=1.6, label=f"at the vehicle{which}")
        ax.plot(r["time"], r["cable.top_tension"], color="tab:orange", lw=1.4, ls="-.",
                label=f"at the top end{which}")
        if dynamic:
            d = runs[m, DYNAMIC_CASE]
            ax.plot(d["time"], d["cable.end_tension"], color="tab:red", lw=1.1, label="at the vehicle (dynamic)")
            ax.plot(d["time"], d["cable.top_tension"], color="tab:purple", lw=1.0, ls="-.",
                    label="at the top end (dynamic)")
        ax.set_title(m)
        ax.set_ylabel("tension [N]")
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(manoeuvres):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    _legend(fig, axes)
    return _save(fig, path)


def plot_cable_shapes(shapes: dict, runs: dict, manoeuvres, path: Path) -> Path:
    """Side elevation (north vs depth) and plan (east vs north) of the cable at the instants."""
    plt = pyplot()
    from matplotlib import colormaps

    n = len(manoeuvres)
    fig, axes = plt.subplots(2, n, figsize=(3.9 * n, 8.2), squeeze=False)
    for j, m in enumerate(manoeuvres):
        side, plan = axes[0, j], axes[1, j]
        r = runs[m, "with_cable"]
        side.plot(r["vehicle.x"], r["vehicle.z"], color="0.75", lw=1, label="vehicle path")
        plan.plot(r["vehicle.y"], r["vehicle.x"], color="0.75", lw=1)
        cmap = colormaps["viridis"]
        count = len(shapes[m])
        for k, (t, shape, _) in enumerate(shapes[m]):
            color = cmap(k / max(count - 1, 1) * 0.9)
            side.plot(shape[:, 0], shape[:, 2], color=color, lw=1.6, label=f"t = {t:.0f} s")
            side.plot(shape[-1, 0], shape[-1, 2], "o", color=color, ms=4)
            plan.plot(shape[:, 1], shape[:, 0], color=color, lw=1.6)
            plan.plot(shape[-1, 1], shape[-1, 0], "o", color=color, ms=4)
        side.plot(0, 0, "k^", ms=7)
        plan.plot(0, 0, "k^", ms=7)
        side.invert_yaxis()
        side.set_title(f"{m}: side (north-depth)", fontsize=10)
        side.set_xlabel("north x [m]")
        side.set_ylabel("depth z [m]")
        plan.set_title(f"{m}: plan (east-north)", fontsize=10)
        plan.set_xlabel("east y [m]")
        plan.set_ylabel("north x [m]")
        for ax in (side, plan):
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(True, alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), frameon=False, fontsize=10,
               bbox_to_anchor=(0.5, 0.965))
    fig.suptitle("Cable shapes from the recorded end positions (triangle: top end; dot: vehicle end)",
                 y=0.995, fontsize=11)
    return _save(fig, path, top=0.92)


# -- the study -------------------------------------------------------------------------------------------
def run_study(out_dir, settings: StudySettings = StudySettings()) -> StudyResult:
    """Run the study into out_dir (created); see the module docstring. Raises MasterError (bad file or
    setting, FMU failure) like the master does."""
    import numpy as np

    from ..master import ConfigurationError, FMUStatusError, read_system

    wall0 = time.perf_counter()
    out_dir = Path(out_dir)
    models = Path(settings.models) if settings.models is not None else project.models_dir()
    if not settings.manoeuvres:
        raise ConfigurationError("the study needs at least one manoeuvre")
    if settings.shape_instants < 1:
        raise ConfigurationError(f"shape_instants must be >= 1, got {settings.shape_instants}")
    tables = {m: models / "manoeuvres" / f"{m}.csv" for m in settings.manoeuvres}
    missing = [str(p) for p in tables.values() if not p.is_file()]
    if missing:
        from ..master import SystemFileError
        raise SystemFileError(f"manoeuvre table not found: {missing[0]}")
    files = PILOTED_CASES if settings.piloted else CASES
    systems = {case: read_system(models / name) for case, name in files.items()}
    if settings.build:
        project.ensure_built(models, systems.values())
    dynamic_fmu = None
    if settings.dynamic:
        quasi_static = systems["with_cable"]
        if "cable" not in quasi_static.components:
            raise ConfigurationError(f"{files['with_cable']} has no component 'cable' to run from a dynamic "
                                     f"cable FMU (components: {', '.join(quasi_static.components)})")
        dynamic_fmu = dynamic_cable_fmu(models, settings).resolve()
        # the mechanism of `tethersim run --replace` (interface checked first)
        systems[DYNAMIC_CASE] = replace_component(quasi_static, "cable", dynamic_fmu,
                                                  where=f"--dynamic-cable {dynamic_fmu}")

    (out_dir / "runs").mkdir(parents=True, exist_ok=True)
    csvs, runs, metas, run_times, failures = {}, {}, {}, {}, {}
    for m in settings.manoeuvres:
        table = tables[m]
        if settings.piloted:
            table = piloted_table(table, out_dir / "runs" / f"{m}_pilot.csv")
        for case, system in systems.items():
            csv_path = out_dir / "runs" / f"{m}_{case}.csv"
            overrides = {}
            if settings.piloted:
                # the quasi-static cable as in the open-loop systems (a replacement cable has its own model)
                quasi_static = "cable" in system.components and case != DYNAMIC_CASE
                overrides = {**PILOTED_OVERRIDES, **(PILOTED_CABLE_OVERRIDES if quasi_static else {})}
            try:
                result = _run_one(system, table, settings, csv_path, overrides)
            except FMUStatusError as exc:
                # the run stopped: its rows up to the failure are kept and the study goes on with them
                failures[f"{m}_{case}"] = str(exc).splitlines()[0]
                csvs[m, case] = exc.csv_path
                metas[m, case] = json.loads(exc.json_path.read_text())
                runs[m, case] = load_run(exc.csv_path)
                run_times[f"{m}_{case}"] = metas[m, case].get("wall_time")
                print(f"{m} {CASE_LABELS[case]}: FAILED at t = {exc.time:g} s: {failures[f'{m}_{case}']}",
                      file=sys.stderr)
                continue
            csvs[m, case] = result.csv_path
            runs[m, case] = load_run(result.csv_path)
            metas[m, case] = json.loads(result.json_path.read_text())
            run_times[f"{m}_{case}"] = result.wall_time
            print(f"{m} {CASE_LABELS[case]}: {result.steps} steps, {result.wall_time:.1f} s", file=sys.stderr)

    animations, animation_time = replay_pages(csvs.values()) if settings.animations else ((), 0.0)

    rows = []
    for m in settings.manoeuvres:
        dynamic = run_metrics(runs[m, DYNAMIC_CASE]) if dynamic_fmu is not None else None
        rows += differences(m, run_metrics(runs[m, "without_cable"]), run_metrics(runs[m, "with_cable"]), dynamic)
    meta0 = metas[settings.manoeuvres[0], "with_cable"]
    flown = "piloted: the table's thrust as feed-forward, autopilot in stabilise mode" if settings.piloted else \
        "open loop: the table's thrust straight to the vehicle, nothing holds the attitude"
    settings_line = (f"{flown}; {meta0['start_time']:g}..{meta0['stop_time']:g} s, step {meta0['step_size']:g} s, "
                     f"{meta0['algorithm']}")
    if failures:
        settings_line += "; FAILED, numbers up to the failure: " + "; ".join(f"{k}: {v}" for k, v in failures.items())
    table_csv, table_md = out_dir / "differences.csv", out_dir / "differences.md"
    _write_table(rows, table_csv, table_md, settings_line, None if dynamic_fmu is None else dynamic_fmu.name)

    shapes = {}
    for m in settings.manoeuvres:
        r = runs[m, "with_cable"]
        instants = np.linspace(r["time"][0], r["time"][-1], settings.shape_instants)
        shapes[m] = cable_shapes(r, metas[m, "with_cable"], instants)
    mismatch = max(x for m in shapes for _, _, x in shapes[m])

    ms = settings.manoeuvres
    figures = [
        plot_trajectories_3d(runs, ms, out_dir / "trajectories_3d.png"),
        plot_plan_view(runs, ms, out_dir / "plan_view.png"),
        plot_speeds(runs, ms, out_dir / "speeds.png"),
        plot_euler_angles(runs, ms, out_dir / "euler_angles.png"),
        plot_tension(runs, ms, out_dir / "cable_tension.png"),
        plot_cable_shapes(shapes, runs, ms, out_dir / "cable_shapes.png"),
    ]
    cases = dict(files)
    extra = {"flown": "piloted" if settings.piloted else "open loop"}
    if dynamic_fmu is not None:
        cases[DYNAMIC_CASE] = f"{files['with_cable']} with cable={dynamic_fmu}"
        component = metas[ms[0], DYNAMIC_CASE]["components"]["cable"]
        extra["dynamic_cable"] = {"fmu": str(dynamic_fmu), "guid": component.get("guid"),
                                  "generationTool": component.get("generationTool")}
    wall = time.perf_counter() - wall0
    summary = out_dir / "study.json"
    summary.write_text(json.dumps({
        "manoeuvres": list(ms), "cases": cases, **extra, "models": str(models),
        "start_time": meta0["start_time"], "stop_time": meta0["stop_time"], "step_size": meta0["step_size"],
        "algorithm": meta0["algorithm"],
        "runs": {f"{m}_{c}": str(p.relative_to(out_dir)) for (m, c), p in csvs.items()},
        "figures": [p.name for p in figures], "table": [table_csv.name, table_md.name],
        "shape_instants": {m: [t for t, _, _ in shapes[m]] for m in ms},
        "shape_force_mismatch": mismatch,
        "run_wall_times": run_times, "wall_time": wall, "failures": failures,
        "animations": [str(p.relative_to(out_dir)) for p in animations], "animation_wall_time": animation_time,
    }, indent=2) + "\n")
    return StudyResult(out_dir, csvs, figures, table_csv, table_md, summary, rows, wall, tuple(systems), dynamic_fmu,
                       failures, animations)
