"""tethersim: co-simulation of a tethered underwater vehicle and its umbilical cable (FMI, SSP).

examples:
  tethersim run                                   the main job: models/Hovering.ssd, the autopilot holds
                                                  station on the tether in a 0.3 m/s current, 120 s
                                                  (builds the FMUs first if needed)
  tethersim run models/TetheredVehicle.ssd        the paper's open-loop surge manoeuvre, 60 s
  tethersim run models/VehicleOnly.ssd --input models/manoeuvres/turning.csv
  tethersim run --stop-time 120 --step 0.02 --algorithm jacobi --set cable.length=80 --plot
  tethersim run my_system.ssp --output results/my_run.csv
  tethersim build                                 build both FMUs into models/
  tethersim run --replace cable=models/LumpedMassCable.fmu     the same system, MoorDyn's dynamic cable
  tethersim check-interface models/UmbilicalCable.fmu other.fmu    can other.fmu stand in for the cable?
  tethersim export results/export --cross-check results/xc   the system for libcosim, fmpy.ssp, fmucontainer
  tethersim export results/fmpy --tether-frame               the frame in which fmpy.ssp can start it
  tethersim run --algorithm jacobi --connection-start zero    start connections at 0 as fmpy.ssp does
  tethersim validate results/export/OspSystemStructure.xml   the OSP interface-specification rules
  tethersim compare results/TetheredVehicle.csv their_run.csv   another tool's run against ours, per variable
  tethersim info models/UmbilicalCable.fmu        variables, units, dependencies
  tethersim validate models/TetheredVehicle.ssd   schema, FMUs, wiring, units, loops
  tethersim plot results/TetheredVehicle.csv --variables vehicle.x vehicle.u
  tethersim animate results/Hovering.csv          a 3-D replay of the run: results/Hovering.html, one page
                                                  that opens offline (--gif run.gif: also a GIF)
  tethersim study                                 surge, heave, sway, turning with and without the cable:
                                                  figures and a table of the differences in results/study/
  tethersim study --dynamic-cable                 the same, plus MoorDyn's lumped-mass cable (needs moordyn)
  tethersim hover-study                           station keeping over current x direction x cable length,
                                                  with and without the cable: the operability envelope
  tethersim hover-study --lengths 40 60 --speeds 0.3 0.6 --directions head    a smaller one
  tethersim sweep --vary current_x=0.1:0.5:5 --vary cable.length=40,60,80 -o results/sweep
                                                  15 cases on worker processes, a summary row each

Options left out mean the system's default experiment (SSP DefaultExperiment and its tethersim
annotation: stop time, step, algorithm, input table). Exit codes: 0 success, 1 a file or setting
is wrong, 2 bad command line, 3 an FMU failed during the run, 130 interrupted.
"""
from __future__ import annotations

import argparse
import logging
import math
import signal
import sys
from pathlib import Path

from .studies import hover, project, manoeuvres as study
from .studies.project import models_dir

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_FMU, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
DEFAULT_SYSTEM = "Hovering.ssd"
PROG = "tethersim"


def _assignment(text: str) -> tuple[str, float]:
    name, eq, value = text.partition("=")
    name = name.strip()
    if not eq or not name:
        raise argparse.ArgumentTypeError(f"{text!r}: write component.variable=value")
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: the value {value.strip()!r} is not a number") from None
    if not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{text!r}: the value must be finite")
    return name, number


def _replacement(text: str) -> tuple[str, Path]:
    name, eq, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if not eq or not name or not value:
        raise argparse.ArgumentTypeError(f"{text!r}: write component=path/to/model.fmu")
    return name, Path(value)


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error: what is wrong and where to look."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see: {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from .master.system import ALGORITHMS, CONNECTION_STARTS, INTERPOLATIONS

    parser = _Parser(prog=PROG, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output (FMU messages at info level with -v, debug with -vv)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("build", help="build the FMUs (and the OSP descriptions of the tether models) into models/")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default: the models folder, see run --models)")
    p.add_argument("--core", action="store_true",
                   help="only the three FMUs of the default systems, not the optional ones (LumpedMassCable "
                        "when moordyn is installed, the C FMUs when a C compiler is present)")
    p.add_argument("--no-validate", action="store_true", help="skip the fmpy / fmutool validation")

    p = sub.add_parser("run", help="run a system (.ssd or .ssp)")
    p.set_defaults(subparser=p)
    p.add_argument("--models", type=Path, default=None, metavar="DIR",
                   help="the models folder for the default system and our FMUs (filled with our systems, "
                        "parameter sets and tables when it lacks them; default: the checkout's models/ or, "
                        "installed, ~/.cache/tethersim/<version>/models)")
    p.add_argument("system", nargs="?", type=Path, default=None,
                   help=f"system file (default: models/{DEFAULT_SYSTEM}); for systems in models/ the FMUs are "
                        "built first if missing or out of date")
    p.add_argument("--start-time", type=_finite, default=None, help="start time [s]")
    p.add_argument("--stop-time", type=_finite, default=None, help="stop time [s]")
    p.add_argument("--step", type=_finite, default=None, help="communication step [s], > 0")
    p.add_argument("--algorithm", choices=ALGORITHMS, default=None, help="coupling algorithm")
    p.add_argument("--input", type=Path, action="append", default=None, metavar="TABLE",
                   help="CSV time table for unconnected inputs (replaces the system's default; repeatable)")
    p.add_argument("--no-input", action="store_true", help="run without any input table")
    p.add_argument("--interpolation", choices=INTERPOLATIONS, default=None,
                   help="time-table interpolation (default linear)")
    p.add_argument("--connection-start", choices=CONNECTION_STARTS, default="propagate",
                   help="initial value of every connected input: its source's initial value (propagate, default) "
                        "or 0.0 (zero, as fmpy.ssp starts; to reproduce such a master's run)")
    p.add_argument("--set", type=_assignment, action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                   help="parameter or start value, over every parameter file (repeatable)")
    p.add_argument("--replace", type=_replacement, action="append", default=[], metavar="COMPONENT=FMU",
                   help="run the component from another FMU with the same interface (checked first; repeatable)")
    p.add_argument("--record", nargs="+", default=None, metavar="COMPONENT.VARIABLE",
                   help="variables to record (default: all outputs)")
    p.add_argument("--output", "-o", type=Path, default=None,
                   help="results CSV (default: results/<system>.csv); the JSON goes beside it")
    p.add_argument("--plot", action="store_true", help="also plot the results to PNG beside the CSV")
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto: only on a terminal)")

    p = sub.add_parser("export", help="write a system for other tools: OSP (libcosim), flat SSP (fmpy.ssp), "
                                      "fmucontainer, libcosim scenario; optionally the FMI cross-check layout")
    p.set_defaults(subparser=p)
    p.add_argument("out", type=Path, help="output folder (created; the FMUs are copied there)")
    p.add_argument("system", nargs="?", type=Path, default=None,
                   help=f"system file (default: models/{DEFAULT_SYSTEM})")
    p.add_argument("--step", type=_finite, default=None, help="communication step [s] (default: the system's)")
    p.add_argument("--tether-frame", action="store_true",
                   help="translate the earth frame so that the tether point starts at the origin: fmpy.ssp starts "
                        "every connector at 0, and only in this frame is that the cable's true end position")
    p.add_argument("--cross-check", type=Path, default=None, metavar="DIR",
                   help="also write UnderwaterVehicle and UmbilicalCable in the FMI cross-check layout under DIR")

    p = sub.add_parser("check-interface", help="can an FMU stand in for another (names, causalities, units, "
                                               "dependencies)?")
    p.add_argument("reference", type=Path, help="the FMU a component uses now")
    p.add_argument("candidate", type=Path, help="the FMU meant to replace it")

    p = sub.add_parser("compare", help="how closely does another run (another tool's CSV) follow a reference run?")
    p.add_argument("reference", type=Path, help="results CSV of the reference run (e.g. tethersim's)")
    p.add_argument("other", type=Path, help="results CSV to check (time first, columns named as in the reference)")
    p.add_argument("--variables", nargs="+", default=None, metavar="COMPONENT.VARIABLE",
                   help="columns to compare (default: every column both files have)")
    p.add_argument("--tolerance", type=_finite, default=1e-9,
                   help="largest accepted gap relative to the variable's range in the reference (default 1e-9)")

    p = sub.add_parser("info", help="describe an FMU or a system")
    p.add_argument("path", type=Path)

    p = sub.add_parser("validate", help="check an FMU, a system (.ssd, .ssp) or an OspSystemStructure.xml without running it")
    p.add_argument("path", type=Path)

    p = sub.add_parser("plot", help="plot a results CSV to PNG")
    p.add_argument("csv", type=Path)
    p.add_argument("--output", "-o", type=Path, default=None, help="PNG file (default: beside the CSV)")
    p.add_argument("--variables", nargs="+", default=None, metavar="COMPONENT.VARIABLE",
                   help="columns to plot (default: all)")

    add_animate_parser(sub)
    add_study_parser(sub)
    add_hover_parser(sub)
    add_sweep_parser(sub)
    return parser


def _setup_logging(verbose: int) -> None:
    root = logging.getLogger()
    if not root.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(name)s: %(levelname)s: %(message)s"))
        root.addHandler(handler)
    level = logging.WARNING if verbose == 0 else logging.INFO if verbose == 1 else logging.DEBUG
    logging.getLogger("tethersim").setLevel(level)


def _error(message: str, code: int = EXIT_ERROR) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return code


# -- build --------------------------------------------------------------------------------------
def _terminate_as_interrupt():
    """Let SIGTERM end a run like Ctrl-C (CSV flushed, JSON says interrupted); returns the old
    handler, or None when not in the main thread (signals cannot be set there)."""
    def interrupt(signum, frame):
        raise KeyboardInterrupt

    try:
        return signal.signal(signal.SIGTERM, interrupt)
    except ValueError:
        return None


def cmd_build(args) -> int:
    """Build the FMUs; one line per FMU (path, size, whether it carries its core's kernel), then the skipped."""
    out = args.out if args.out is not None else models_dir()
    paths = project.build("build_all", out, validate=not args.no_validate)
    optional, skipped = ([], []) if args.core else project.build("build_optional", out,
                                                                   validate=not args.no_validate)
    from .fmus.build import bundles_kernel   # the build ran: its module is there

    for p in paths + optional:
        note = ""
        if p.suffix == ".fmu" and p.is_file():
            bundled = bundles_kernel(p)
            note = "" if bundled is None else \
                "  with the compiled kernel" if bundled else "  without the compiled kernel (pure Python)"
        size = f"  {p.stat().st_size / 1024:.0f} KiB" if p.is_file() else ""
        print(f"{p}{size}{note}")
    for line in skipped:
        print(line)
    return EXIT_OK


def _replace_components(system, replacements, parser):
    """The system with components run from other FMUs, each checked by the interface check first."""
    from .interop.interface import replace_component

    for name, fmu in replacements:
        if name not in system.components:
            parser.error(f"--replace {name}=...: no component {name!r} in {system.name} "
                         f"(components: {', '.join(system.components)})")
        system = replace_component(system, name, fmu, where=f"--replace {name}={fmu}")
    return system


def cmd_export(args) -> int:
    from . import __version__
    from .interop.bundle import export_system
    from .interop.tether_crosscheck import write_tether_cross_check

    if args.step is not None and args.step <= 0:
        args.subparser.error(f"--step must be > 0, got {args.step:g}")
    _, system = project.read_system_building_ours(args.system, DEFAULT_SYSTEM)
    if args.tether_frame:
        from .interop.peers import centred_on_tether_point

        system, offset = centred_on_tether_point(system)
        print(f"positions are NED minus the tether point's start {offset.tolist()} m", file=sys.stderr)
    files = export_system(system, args.out, args.step)
    for path in (files.osp_system, *files.osp_model_descriptions, files.ssd, files.ssp, files.parameter_set,
                 files.container, files.scenario, files.fmpy_ssp):
        if path is not None:
            print(path)
    if args.cross_check is not None:
        project.read_system_building_ours(None, DEFAULT_SYSTEM)   # our two FMUs, built when missing or stale
        folders = write_tether_cross_check(args.cross_check, models_dir() / "UnderwaterVehicle.fmu",
                                           models_dir() / "UmbilicalCable.fmu", __version__)
        for folder in folders:
            print(folder)
    return EXIT_OK


def cmd_check_interface(args) -> int:
    from .interop.interface import check_interface

    report = check_interface(args.reference, args.candidate)
    print("\n".join(report.lines()))
    return EXIT_OK if report.ok else EXIT_ERROR


# -- run ------------------------------------------------------------------------------------------
def cmd_run(args, parser) -> int:
    from .master import FMUStatusError, RunSettings, Simulation

    if args.step is not None and args.step <= 0:
        parser.error(f"--step must be > 0, got {args.step:g}")
    if args.stop_time is not None and args.start_time is not None and args.stop_time <= args.start_time:
        parser.error(f"--stop-time ({args.stop_time:g}) must be after --start-time ({args.start_time:g})")
    if args.input and args.no_input:
        parser.error("--input and --no-input exclude each other")
    system_path, system = project.read_system_building_ours(args.system, DEFAULT_SYSTEM, args.models)
    if args.replace:
        system = _replace_components(system, args.replace, parser)
    overrides = dict(args.set)
    settings = RunSettings(
        start_time=args.start_time, stop_time=args.stop_time, step_size=args.step, algorithm=args.algorithm,
        inputs=() if args.no_input else (None if args.input is None else tuple(args.input)),
        interpolation=args.interpolation, overrides=overrides, output=args.output,
        record=None if args.record is None else tuple(args.record),
        progress={"auto": None, "on": True, "off": False}[args.progress], connection_start=args.connection_start)
    sim = Simulation(system, settings)
    previous = _terminate_as_interrupt()
    try:
        result = sim.run()
    except FMUStatusError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        rows = (f"rows computed before the failure: {e.csv_path}" if e.csv_path is not None and Path(e.csv_path).is_file()
                else "no rows: the run failed before its first one")
        print(f"{rows}\nrun metadata: {e.json_path}", file=sys.stderr)
        return EXIT_FMU
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; rows so far in {sim.csv_path}", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    simulated = sim.stop_time - sim.start_time
    print(f"{system.name}: {sim.algorithm}, step {sim.step_size:g} s, {sim.start_time:g}..{sim.stop_time:g} s "
          f"in {result.steps} steps; wall time {result.wall_time:.2f} s, of which stepping {result.loop_time:.2f} s "
          f"(real-time factor {simulated / max(result.loop_time, 1e-9):.0f})")
    if sim.tables:
        print("inputs: " + ", ".join(t.source for t in sim.tables))
    shown = list(result.final_values.items())[:8]
    if shown:
        print("final: " + ", ".join(f"{k}={v:.4g}" for k, v in shown)
              + (" ..." if len(result.final_values) > len(shown) else ""))
    print(f"results: {result.csv_path}")
    print(f"metadata: {result.json_path}")
    if args.plot:
        from .master.plot import plot_results
        print(f"plot: {plot_results(result.csv_path)[0]}")
    return EXIT_OK


# -- info / validate --------------------------------------------------------------------------------
def _fmu_info(path: Path) -> None:
    from .master.algorithm import direct_dependencies
    from .master.slave import read_fmu_description, variable_unit

    md = read_fmu_description(path)
    cs = md.coSimulation
    print(f"{path}: {md.modelName}, FMI {md.fmiVersion}, generated by {md.generationTool or '?'}")
    if md.description:
        print(f"  {md.description}")
    print(f"  co-simulation: {'yes, model identifier ' + cs.modelIdentifier if cs else 'no'}")
    if md.defaultExperiment is not None:
        de = md.defaultExperiment
        print(f"  default experiment: start {de.startTime}, stop {de.stopTime}, step {de.stepSize}")
    print(f"  {'name':24} {'causality':11} {'type':8} {'unit':8} {'start':>12}  description")
    for v in md.modelVariables:
        print(f"  {v.name:24} {v.causality or '':11} {v.type:8} {variable_unit(v) or '-':8} "
              f"{v.start if v.start is not None else '':>12}  {v.description or ''}")
    deps = direct_dependencies(md)
    fed = {o: ins for o, ins in deps.items() if ins}
    print("  direct dependencies: " + ("; ".join(f"{o} <- {' '.join(i)}" for o, i in fed.items()) or "none"))


def _system_info(path: Path) -> None:
    from .master import RunSettings, Simulation, read_system

    system = read_system(path)
    sim = Simulation(system, RunSettings(inputs=None))
    exp = system.experiment
    print(f"{path}: system {system.name}")
    for name, comp in system.components.items():
        print(f"  component {name}: {comp.source}")
    for c in system.connections:
        print(f"  connection {c.start} -> {c.end}")
    for name, targets in sim.plan.fanout.items():
        print(f"  system connector {name} feeds " + ", ".join(f"{a}.{b}" for a, b in targets))
    print(f"  parameters: {len(system.parameters)} bound"
          + (f" (from {', '.join(system.parameter_sources)})" if system.parameter_sources else ""))
    print(f"  default experiment: {exp.start_time:g}..{exp.stop_time if exp.stop_time is not None else '?'} s, "
          f"step {sim.step_size:g} s{'' if exp.step_size is not None else ' (master default)'}, "
          f"{sim.algorithm}, input {exp.input or 'none'}")
    print(f"  Gauss-Seidel order: {' -> '.join(sim.plan.step_order)}")


def cmd_compare(args) -> int:
    """Exit 0 when every variable is within the tolerance, 1 when one is not (or a file is wrong)."""
    from .analysis.compare import CompareError, compare_files

    try:
        report = compare_files(args.reference, args.other, args.variables, args.tolerance)
    except CompareError as e:
        return _error(str(e))
    for note in report.notes:
        print(note, file=sys.stderr)
    print("\n".join(report.lines()))
    return EXIT_OK if report.ok else EXIT_ERROR


def cmd_info(args) -> int:
    if args.path.suffix.lower() == ".fmu":
        _fmu_info(args.path)
    else:
        _system_info(args.path)
    return EXIT_OK


def _validate_fmu(path: Path) -> list[str]:
    """Problems found by fmpy's validator (schema, model structure, start values, units)."""
    from fmpy.validation import validate_fmu

    from .master import SystemFileError

    if not path.is_file():
        raise SystemFileError(f"FMU not found: {path}")
    try:
        return list(validate_fmu(str(path)))
    except Exception as e:  # fmpy raises for unreadable archives
        return [f"cannot read the FMU: {e}"]


def _validate_osp(path: Path) -> int:
    """An OspSystemStructure.xml (or a folder holding one) against the OSP-IS rules that matter here."""
    from .interop.osp import OspFormatError, check_system_file

    try:
        problems = check_system_file(path)
    except (OspFormatError, OSError) as e:
        return _error(f"{path}: {e}")
    if problems:
        for p in problems[1:]:
            print(f"  {p.where}: {p.message} [{p.rule}]")
        first = problems[0]
        return _error(f"{path} breaks {len(problems)} OSP rule(s), first: {first.where}: {first.message} [{first.rule}]")
    print(f"{path}: valid (OSP interface specification)")
    return EXIT_OK


def cmd_validate(args) -> int:
    from .master import RunSettings, Simulation, read_system
    from .master.slave import read_fmu_description, variable_unit

    path = args.path
    if path.suffix.lower() == ".xml" or path.is_dir():
        return _validate_osp(path)
    if path.suffix.lower() == ".fmu":
        problems = _validate_fmu(path)
        if problems:
            return _error(f"{path} fails validation: {problems[0]}"
                          + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""))
        md = read_fmu_description(path)
        no_unit = [v.name for v in md.modelVariables if v.type == "Real" and not variable_unit(v)]
        if no_unit:
            print(f"note: Real variables without a unit (the master cannot check their connections): "
                  f"{', '.join(no_unit)}")
        print(f"{path}: valid")
        return EXIT_OK
    system = read_system(path)
    for name, comp in system.components.items():
        problems = _validate_fmu(comp.source)
        if problems:
            return _error(f"component {name} ({comp.source}) fails validation: {problems[0]}")
    sim = Simulation(system, RunSettings())
    fanned = sum(len(targets) for targets in sim.plan.fanout.values())
    print(f"{path}: valid ({len(system.components)} components, {len(sim.plan.couplings)} connections between "
          f"FMUs, {fanned} from system connectors, Gauss-Seidel order {' -> '.join(sim.plan.step_order)})")
    return EXIT_OK


def cmd_plot(args) -> int:
    from .master.plot import plot_results

    png, note = plot_results(args.csv, args.output, args.variables)
    print(png)
    if note is not None:
        print(note, file=sys.stderr)
    return EXIT_OK


# -- animate ------------------------------------------------------------------------------------------
def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _positive(text: str) -> float:
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def add_animate_parser(subparsers):
    """Add the `animate` subcommand; returns its parser."""
    from .analysis.animate import VEHICLE_SIZE

    p = subparsers.add_parser(
        "animate", help="a 3-D replay of a run from its results CSV: one HTML page (offline), optionally a GIF",
        description="Replay a run in 3-D from its results CSV (and the JSON beside it): the vehicle as a box of "
                    "its size oriented by phi, theta, psi, its path, the cable's shape coloured by tension (a "
                    "dashed straight line when the shape was not recorded), the current, the NED axes; a time "
                    "slider, play/pause and speed. The page needs no network; open it at a time with "
                    "#t=SECONDS after its address.")
    p.set_defaults(subparser=p)
    p.add_argument("results", type=Path, help="results CSV of a run (tethersim run, study, hover-study, sweep)")
    p.add_argument("--output", "-o", type=Path, default=None, help="the page (default: beside the CSV, .html)")
    p.add_argument("--gif", type=Path, default=None, metavar="GIF",
                   help="also write this GIF (at most 150 frames unless --every)")
    p.add_argument("--every", type=_positive_int, default=None, metavar="K",
                   help="keep every K-th row and the last (default: every row in the page, at most 150 frames "
                        "in the GIF)")
    p.add_argument("--speed", type=_positive, default=None, metavar="X",
                   help="playback speed, a multiple of real time (default: 1 in the page; the GIF plays 10 frames "
                        "a second)")
    p.add_argument("--vehicle-size", type=_positive, nargs=3, default=list(VEHICLE_SIZE), metavar=("L", "W", "H"),
                   help="the vehicle's box [m]: length, width, height (default: the BlueROV2's "
                        f"{' '.join(f'{v:g}' for v in VEHICLE_SIZE)})")
    return p


def cmd_animate(args) -> int:
    """Handler of `tethersim animate`: 0, or 1 (a bad file, as the other commands) with one line for a result
    file that cannot be replayed."""
    from .analysis.animate import AnimateError, load_results, write_gif, write_html
    from .master.results import cut_note

    try:
        table = load_results(args.results)
        html = write_html(table, args.output, every=args.every or 1, speed=args.speed or 1.0,
                          vehicle_size=args.vehicle_size)
        print(f"replay: {html} ({html.stat().st_size / 1e6:.2f} MB)")
        if args.gif is not None:
            gif = write_gif(table, args.gif, every=args.every, speed=args.speed,
                            vehicle_size=args.vehicle_size)
            print(f"gif: {gif} ({gif.stat().st_size / 1e6:.2f} MB)")
    except AnimateError as e:
        return _error(str(e), EXIT_ERROR)
    note = cut_note(table.path, table.data, table.cut)
    if note is not None:
        print(note, file=sys.stderr)
    return EXIT_OK


# -- the manoeuvre study's command line ----------------------------------------------------------------------
def add_study_parser(subparsers):
    """Add the `study` subcommand to an argparse subparsers object; returns its parser."""
    p = subparsers.add_parser(
        "study", help="the manoeuvre study: surge, heave, sway, turning with and without the cable",
        description="Run the four manoeuvres with the cable and without it, flown as a pilot flies a BlueROV2 "
                    "(the table's thrust as feed-forward to the autopilot in stabilise mode: Hovering.ssd, "
                    "HoveringVehicleOnly.ssd) or with --open-loop as the paper ran them (TetheredVehicle.ssd, "
                    "VehicleOnly.ssd); write the comparison figures and the table of the differences. "
                    "With --dynamic-cable also with a dynamic cable in place of the quasi-static one.")
    p.set_defaults(subparser=p)
    p.add_argument("--output-dir", "-o", type=Path, default=Path("results") / "study",
                   help="folder for the runs, figures and table (default: results/study)")
    p.add_argument("--models", type=Path, default=None,
                   help="folder with the systems and manoeuvres/ (default: the project's models/)")
    p.add_argument("--manoeuvres", nargs="+", choices=study.MANOEUVRES, default=list(study.MANOEUVRES),
                   help="which manoeuvres (default: all four)")
    p.add_argument("--stop-time", type=_finite, default=None, help="stop time [s] (default: the systems', 60 s)")
    p.add_argument("--step", type=_finite, default=None, help="communication step [s], > 0")
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), default=None, help="coupling algorithm")
    p.add_argument("--shapes", type=int, default=4, metavar="N",
                   help="cable shapes at N instants evenly spaced over the run (default 4)")
    p.add_argument("--dynamic-cable", nargs="?", type=Path, const=True, default=False, metavar="FMU",
                   help="also run every manoeuvre with the cable from a dynamic cable FMU with the UmbilicalCable "
                        f"interface (default: {study.DYNAMIC_FMU} in the models folder, MoorDyn's lumped-mass cable, "
                        "built when missing or out of date; needs the package moordyn) and compare")
    p.add_argument("--open-loop", action="store_true",
                   help="drive the vehicle's thrust straight from the tables, without the autopilot (the paper's "
                        "open-loop manoeuvres; the vehicle then pitches and turns freely)")
    p.add_argument("--no-build", action="store_true",
                   help="run the FMUs found in the models folder as they are (default: build them there first "
                        "when missing or out of date)")
    p.add_argument("--no-animations", action="store_true",
                   help="skip each run's 3-D replay page (runs/<run>.html, as tethersim animate writes)")
    return p


def cmd_study(args) -> int:
    """Handler of `tethersim study`: exit code as the CLI's (0, 1 via MasterError, 2 usage, 3 FMU failed)."""
    from .master import FMUStatusError

    parser = args.subparser
    if args.step is not None and args.step <= 0:
        parser.error(f"--step must be > 0, got {args.step:g}")
    if args.stop_time is not None and args.stop_time <= 0:
        parser.error(f"--stop-time must be > 0, got {args.stop_time:g}")
    if args.shapes < 1:
        parser.error(f"--shapes must be >= 1, got {args.shapes}")
    settings = study.StudySettings(models=args.models, manoeuvres=tuple(dict.fromkeys(args.manoeuvres)),
                             stop_time=args.stop_time, step_size=args.step, algorithm=args.algorithm,
                             shape_instants=args.shapes, build=not args.no_build,
                             dynamic=args.dynamic_cable is not False,
                             dynamic_cable=args.dynamic_cable if isinstance(args.dynamic_cable, Path) else None,
                             piloted=not args.open_loop, animations=not args.no_animations)
    try:
        result = study.run_study(args.output_dir, settings)
    except FMUStatusError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        print(f"rows computed before the failure: {e.csv_path}", file=sys.stderr)
        return EXIT_FMU
    print(result.table_md.read_text())
    print(f"study: {len(result.runs)} runs in {result.wall_time:.1f} s")
    for name, why in result.failures.items():
        print(f"{PROG}: run {name} failed (its numbers are up to the failure): {why}", file=sys.stderr)
    print(f"table: {result.table_csv}, {result.table_md}")
    print("figures: " + ", ".join(str(p) for p in result.figures))
    print(f"runs: {result.out_dir / 'runs'}")
    if result.animations:
        print(f"replays: {len(result.animations)} pages, e.g. {result.animations[0]}")
    return EXIT_FMU if result.failures else EXIT_OK


# -- the hover study's command line --------------------------------------------------------------------------
def add_hover_parser(subparsers):
    """Add the `hover-study` subcommand; returns its parser."""
    p = subparsers.add_parser(
        "hover-study", help="station keeping against the current with and without the cable; the envelope",
        description="Hold station with the autopilot over current speed x direction x cable length, with and "
                    "without the cable (Hovering.ssd, HoveringVehicleOnly.ssd), each run started from its "
                    "trimmed equilibrium; write the cases, the operability envelope and its figures.")
    p.set_defaults(subparser=p)
    p.add_argument("--output-dir", "-o", type=Path, default=Path("results") / "hover",
                   help="folder for the runs, tables and figures (default: results/hover)")
    p.add_argument("--models", type=Path, default=None, help="folder with the systems (default: the project's)")
    p.add_argument("--depth", type=_finite, default=hover.HoverSettings.depth,
                   help="station depth below the cable's top [m] (default %(default)s)")
    p.add_argument("--speeds", type=_finite, nargs="+", default=list(hover.HoverSettings.speeds), metavar="M/S",
                   help="grid of current speeds [m/s], ascending (default: %(default)s)")
    p.add_argument("--directions", nargs="+", choices=list(hover.DIRECTIONS), default=list(hover.DIRECTIONS),
                   help="current directions relative to the heading (default: all)")
    p.add_argument("--lengths", type=_finite, nargs="+", default=list(hover.HoverSettings.lengths), metavar="M",
                   help="cable lengths [m] (default: %(default)s)")
    p.add_argument("--stop-time", type=_finite, default=hover.HoverSettings.stop_time, help="run length [s] (default 120)")
    p.add_argument("--step", type=_finite, default=None, help="communication step [s], > 0")
    p.add_argument("--tolerance", type=_finite, default=hover.TOLERANCE, help="station held within [m] (default 0.5)")
    p.add_argument("--refine", type=int, default=hover.HoverSettings.refine,
                   help="bisection steps of the envelope after the grid (default 3)")
    p.add_argument("--no-vehicle-only", action="store_true", help="skip the runs without the cable")
    p.add_argument("--dynamic-cable", nargs="?", type=Path, const=True, default=False, metavar="FMU",
                   help=f"also run the dynamic cable (default {hover.DYNAMIC_FMU}) at each envelope speed")
    p.add_argument("--no-build", action="store_true", help="run the FMUs found in the models folder as they are")
    p.add_argument("--workers", type=int, default=None, help="runs at a time (default: the cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="run on this Dask distributed scheduler")
    p.add_argument("--no-animations", action="store_true",
                   help="skip each run's 3-D replay page (beside its results, as tethersim animate writes)")
    return p


def cmd_hover_study(args) -> int:
    parser = args.subparser
    if args.step is not None and args.step <= 0:
        parser.error(f"--step must be > 0, got {args.step:g}")
    if args.stop_time <= hover.SETTLE_TIME:
        parser.error(f"--stop-time must be longer than the settling time {hover.SETTLE_TIME:g} s, got {args.stop_time:g}")
    if args.refine < 0:
        parser.error(f"--refine must be >= 0, got {args.refine}")
    settings = hover.HoverSettings(models=args.models, depth=args.depth, speeds=tuple(args.speeds),
                             directions=tuple(args.directions),
                             lengths=tuple(args.lengths), stop_time=args.stop_time, step_size=args.step,
                             tolerance=args.tolerance, refine=args.refine, without_cable=not args.no_vehicle_only,
                             dynamic=args.dynamic_cable is not False,
                             dynamic_cable=args.dynamic_cable if isinstance(args.dynamic_cable, Path) else None,
                             build=not args.no_build, workers=args.workers, scheduler=args.scheduler,
                             animations=not args.no_animations)
    result = hover.run_hover_study(args.output_dir, settings)
    print(result.envelope_md.read_text())
    print(f"hover study: {len(result.cases)} runs in {result.wall_time:.1f} s")
    print(f"cases: {result.cases_csv}; envelope: {result.envelope_csv}, {result.envelope_md}")
    print("figures: " + ", ".join(str(p) for p in result.figures))
    if result.animations:
        print(f"replays: {len(result.animations)} pages beside the runs' results, e.g. {result.animations[0]}")
    return EXIT_OK


# -- sweep ----------------------------------------------------------------------------------------
def add_sweep_parser(subparsers):
    p = subparsers.add_parser(
        "sweep", help="one system over the product of parameter lists, on worker processes",
        description="Run a system once per case of the product of the --vary lists (NAME is anything --set "
                    "takes), on --workers worker processes that reset their FMU instances between "
                    "cases (a case that aborts or hangs costs that case alone); write DIR/summary.csv (a row per case: the varied values, "
                    "status, wall time, every output's final value) and each case's results in DIR/runs/.")
    p.set_defaults(subparser=p)
    p.add_argument("system", nargs="?", type=Path, default=None, help=f"system file (default: models/{DEFAULT_SYSTEM})")
    p.add_argument("--vary", action="append", default=[], metavar="NAME=V1,V2|START:STOP:N", required=True,
                   help="a varied name and its values (repeat for more: the cases are the product)")
    p.add_argument("--set", action="append", default=[], type=_assignment, metavar="NAME=VALUE",
                   help="a value fixed over every case")
    p.add_argument("--stop-time", type=_finite, default=None)
    p.add_argument("--step", type=_finite, default=None)
    p.add_argument("--input", type=Path, action="append", default=None, help="time table(s) for every case")
    p.add_argument("--no-input", action="store_true", help="no time table (not even the system's)")
    p.add_argument("--workers", type=int, default=None, help="cases at a time (default: the cores)")
    p.add_argument("--timeout", type=_finite, default=None, help="seconds a case may take before it is killed")
    p.add_argument("--resume", action="store_true", help="skip the cases that already have a result in DIR")
    p.add_argument("--record", nargs="+", default=None, metavar="COMPONENT.VARIABLE",
                   help="variables each case records (default: all outputs; a large sweep may leave out the cable's "
                        "shape_* and solver_error_estimate)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the cases on this Dask distributed scheduler (pip install 'tethersim[dask]')")
    p.add_argument("--output-dir", "-o", type=Path, default=Path("results") / "sweep")
    return p


def cmd_sweep(args) -> int:
    from .studies.sweep import SweepSettings, parse_vary, run_sweep

    parser = args.subparser
    if args.input and args.no_input:
        parser.error("--input and --no-input exclude each other")
    if args.workers is not None and args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if args.timeout is not None and args.timeout <= 0:
        parser.error(f"--timeout must be > 0, got {args.timeout:g}")
    try:
        varies = [parse_vary(text) for text in args.vary]
    except ValueError as exc:
        parser.error(str(exc))
    system_path, _ = project.read_system_building_ours(args.system, DEFAULT_SYSTEM)
    inputs = () if args.no_input else (tuple(args.input) if args.input else None)
    settings = SweepSettings(stop_time=args.stop_time, step_size=args.step, inputs=inputs,
                             overrides=dict(args.set), workers=args.workers, timeout=args.timeout,
                             resume=args.resume, scheduler=args.scheduler,
                             record=None if args.record is None else tuple(args.record))
    try:
        result = run_sweep(system_path, varies, args.output_dir, settings)
    except ValueError as exc:
        parser.error(str(exc))
    n = len(result.rows)
    print(f"sweep: {n} cases, {n - result.failed} ok, {result.failed} failed, in {result.wall_time:.1f} s")
    for row in result.rows:
        if row["status"] != "ok":
            print(f"  case {row['case']}: {row['message']}")
    print(f"summary: {result.summary}")
    return EXIT_FMU if result.failed else EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:   # argparse: usage error (2) or --help (0)
        return int(e.code or 0)
    _setup_logging(args.verbose)
    from .master import MasterError

    try:
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        if args.command == "build":
            return cmd_build(args)
        if args.command == "run":
            return cmd_run(args, args.subparser)
        if args.command == "export":
            return cmd_export(args)
        if args.command == "check-interface":
            return cmd_check_interface(args)
        if args.command == "compare":
            return cmd_compare(args)
        if args.command == "info":
            return cmd_info(args)
        if args.command == "validate":
            return cmd_validate(args)
        if args.command == "plot":
            return cmd_plot(args)
        if args.command == "animate":
            return cmd_animate(args)
        if args.command == "study":
            return cmd_study(args)
        if args.command == "hover-study":
            return cmd_hover_study(args)
        if args.command == "sweep":
            return cmd_sweep(args)
    except SystemExit as e:   # parser.error inside a command
        return int(e.code or 0)
    except MasterError as e:
        return _error(str(e))
    except KeyboardInterrupt:
        return _error("interrupted", EXIT_INTERRUPTED)
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
