"""Run an exported system (tethersim.interop.bundle.export_system) in the other masters.

Each runner returns a PeerRun: the sample times, one array per requested `component.variable`, the
wall time of the run (loading and initialisation included) and the peer's version. The peers record
at different moments; every runner states which rows it returns so that the callers (the interop
tests and benchmarks/bench_interop.py) compare like with like:

- libcosim (`run_libcosim`): its observer samples right after the FMUs stepped, before the exchange.
  Rows are t_1 .. t_N; states equal tethersim's rows 1..N, inputs and direct-feedthrough outputs
  appear one row later than in tethersim (which records after the exchange).
- libcosim's ECCO algorithm (`run_libcosim_ecco`, adaptive steps on power bonds): the same rows, at
  the times ECCO stepped to (`communication_steps` gives the steps).
- fmu-manipulation-toolbox's container run by fmpy (`run_container`): fmpy's rows t_0 .. t_N, as
  tethersim's.
- fmpy.ssp (`run_fmpy_ssp`): fmpy.ssp.simulate_ssp steps every component (Jacobi), then applies the
  connections and records; its row k is labelled t_k (the step's start) but holds the values at
  t_k+1, so its rows are tethersim's rows 1..N. It starts every connector at 0.0.

Every runner raises PeerUnavailable (with the reason) when the peer is not installed.
"""
from __future__ import annotations

import contextlib
import functools
import io
import json
import math
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np


class PeerUnavailable(RuntimeError):
    """The peer master is not installed (the message says what to install)."""


@dataclass(frozen=True)
class PeerRun:
    """times (n,) [s]; series: `component.variable` -> (n,) values at those times; wall_time [s]."""

    peer: str
    version: str
    times: np.ndarray
    series: dict[str, np.ndarray]
    wall_time: float


def _version(distribution: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(distribution)
    except PackageNotFoundError:
        return "not installed"


def _split(name: str) -> tuple[str, str]:
    component, dot, variable = name.partition(".")
    if not dot:
        raise ValueError(f"{name!r}: write component.variable")
    return component, variable


def _observe(execution, buffer_size: int, scenario: Path | None):
    """A time-series observer (buffer_size samples) added to a libcosim execution, the scenario file loaded
    into a scenario manager if given; returns (observer, simulator index by name, value references by
    simulator and variable name)."""
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    observer = CosimObserver.create_time_series(buffer_size=buffer_size)
    execution.add_observer(observer)
    if scenario is not None:
        manager = CosimManipulator.create_scenario_manager()
        execution.add_manipulator(manager)
        if not execution.load_scenario(manager, str(scenario)):
            raise _libcosim_error(f"libcosim refused the scenario {scenario}")
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for name, i in index.items()}
    return observer, index, refs


def run_libcosim(config: Path, names: Sequence[str], step_size: float, n_steps: int,
                 scenario: Path | None = None) -> PeerRun:
    """libcosim's fixed-step (Jacobi) run of an OspSystemStructure.xml, or of a flat .ssd/.ssp (then
    with `step_size`), for n_steps steps; `scenario`: a libcosim scenario file (manoeuvre) loaded into
    its scenario manager before the run. Rows t_1 .. t_N (see the module docstring)."""
    try:
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    except ImportError:
        raise PeerUnavailable("libcosimpy is not installed (pip install libcosimpy)") from None
    log_output_level(CosimLogLevel.WARNING)
    wall0 = time.perf_counter()
    config = Path(config)
    step_ns = round(step_size * 1e9)
    if config.suffix in (".ssd", ".ssp"):
        execution = CosimExecution.from_ssp_file(str(config), step_size=step_ns)
    else:
        execution = CosimExecution.from_osp_config_file(str(config))
    observer, index, refs = _observe(execution, 2 * n_steps, scenario)
    for name in names:
        component, variable = _split(name)
        observer.start_time_series(index[component], refs[component][variable], CosimVariableType.REAL)
    if not execution.step(n_steps):
        raise RuntimeError(f"libcosim stopped before step {n_steps} of {config.name}")
    wall = time.perf_counter() - wall0
    series, times = {}, None
    for name in names:
        component, variable = _split(name)
        # from sample 1: asked from step 0 for N+1 samples, libcosimpy 0.0.6 returns N (0..N-1)
        times, _, values = observer.time_series_real_samples(index[component], refs[component][variable], 1, n_steps)
        series[name] = np.array(values)
    return PeerRun("libcosim", _version("libcosimpy"), np.array(times) / 1e9, series, wall)


ECCO_ROUTES = ("auto", "xml", "api")


def ecco_params(config):
    """libcosimpy's EccoParams for an osp.EccoConfiguration (all ten values, none of libcosimpy's defaults)."""
    from libcosimpy.CosimAlgorithm import EccoParams

    return EccoParams(safety_factor=config.safety_factor, step_size=config.step_size,
                      min_step_size=config.min_step_size, max_step_size=config.max_step_size,
                      min_change_rate=config.min_change_rate, max_change_rate=config.max_change_rate,
                      abs_tolerance=config.abs_tolerance, rel_tolerance=config.rel_tolerance,
                      p_gain=config.p_gain, i_gain=config.i_gain)


def _libcosim_error(what: str) -> RuntimeError:
    from libcosimpy._internal import get_last_error_message

    return RuntimeError(f"{what}: {get_last_error_message() or 'libcosim gave no message'}")


def _ecco_execution_api(system, folder: Path, models):
    """An ECCO execution of `system` built through libcosim's C API: (execution, algorithm, slaves)
    (the caller keeps all three for the run)."""
    from libcosimpy.CosimAlgorithm import CosimAlgorithm
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    from tethersim.interop import osp

    if system.start_time != 0.0:
        raise ValueError(f"start_time={system.start_time!r}: libcosimpy 0.0.6 creates an execution from an algorithm "
                         f"at t = 0 only")
    try:
        algorithm = CosimAlgorithm.create_ecco_algorithm(ecco_params(system.ecco))
    except RuntimeError as exc:
        raise RuntimeError(f"libcosim refused the ECCO parameters {system.ecco}: {exc}") from None
    execution = CosimExecution.from_algorithm(algorithm)
    index, refs, slaves = {}, {}, []
    for simulator in system.simulators:
        fmu = (Path(folder) / simulator.source).resolve()
        slave = CosimLocalSlave(str(fmu), simulator.name)
        if not slave.ptr():
            raise _libcosim_error(f"libcosim cannot load {fmu}")
        slaves.append(slave)
        i = execution.add_local_slave(slave)
        if i < 0:
            raise _libcosim_error(f"libcosim refused the simulator {simulator.name!r}")
        index[simulator.name] = i
        refs[simulator.name] = {v.name.decode(): v.reference for v in execution.slave_variables(i)}

    def ref(end) -> int:
        return refs[end.simulator][end.name]

    def kind(end) -> str:
        return models[end.simulator].fmu.variables[end.name].type

    setters = {"Real": (execution.real_initial_value, float), "Integer": (execution.integer_initial_value, int),
               "Enumeration": (execution.integer_initial_value, int),
               "Boolean": (execution.boolean_initial_value, bool), "String": (execution.string_initial_value, str)}
    for simulator in system.simulators:
        for variable, value in simulator.initial_values:
            end = osp.Endpoint(simulator.name, variable)
            if variable not in refs[simulator.name]:
                raise ValueError(f"initial value of {end}: no such variable")
            setter, convert = setters[kind(end)]
            if not setter(index[simulator.name], ref(end), convert(value)):
                raise _libcosim_error(f"libcosim refused the initial value {end} = {value!r}")
    connect = {"Real": execution.connect_real_variables, "Integer": execution.connect_integer_variables,
               "Enumeration": execution.connect_integer_variables, "Boolean": execution.connect_boolean_variables,
               "String": execution.connect_string_variables}
    for output, input_ in osp.variable_connections(system, models):
        if connect[kind(output)](index[output.simulator], ref(output), index[input_.simulator], ref(input_)) != 0:
            raise _libcosim_error(f"libcosim refused the connection {output} -> {input_}")
    for bond in system.power_bonds():
        # side 1 = the first connection's output side: (v1, u1) = its output and the second connection's input
        v1, u1, v2, u2 = bond.first.a, bond.second.b, bond.second.a, bond.first.b
        if algorithm.add_power_bond(index[v1.simulator], ref(v1), ref(u1), index[v2.simulator], ref(v2), ref(u2)) != 0:
            raise _libcosim_error(f"libcosim refused the power bond {bond.name!r}")
    return execution, algorithm, slaves


def run_libcosim_ecco(config: Path, names: Sequence[str], stop_time: float, scenario: Path | None = None,
                      route: str = "auto", chunk: float = 5.0) -> PeerRun:
    """libcosim's ECCO run of an ECCO OspSystemStructure.xml (osp.with_power_bonds writes one) from its
    start time until stop_time; `scenario`: a libcosim scenario file loaded before the run.

    route "xml": libcosim loads the file itself (CosimExecution.from_osp_config_file); libcosim 0.11
    loads at most one power bond that way (osp.libcosim_xml_refusal). "api": the file is read here
    and the same system is built through libcosim's C API (CosimExecution.from_algorithm, slaves,
    initial values, connections, CosimAlgorithm.add_power_bond per bond), for any number of bonds.
    "auto": "xml" when libcosim can load the file, else "api".

    Every power-bond variable is observed as well: ECCO reads the bond inputs after each step, and
    libcosim exposes an input only for setting unless an observer asks for it ("Variable with
    reference .. not found in exposed variables", the run stops after its first step).
    Rows t_1 .. t_N at the times ECCO reached (see run_libcosim); ECCO does not shorten its last
    step, and libcosim ends a run once less than 1 % of a step is left, so t_N may lie past stop_time.
    The samples are fetched every `chunk` seconds of simulated time (the observer's buffer holds one
    chunk at the smallest step), which does not change the steps."""
    try:
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimAlgorithm import CosimAlgorithm  # noqa: F401  (libcosimpy >= 0.0.6: ECCO)
    except ImportError:
        raise PeerUnavailable("libcosimpy with ECCO is not installed (pip install 'libcosimpy>=0.0.6')") from None
    from tethersim.interop import osp

    if route not in ECCO_ROUTES:
        raise ValueError(f"route={route!r}, allowed {ECCO_ROUTES}")
    log_output_level(CosimLogLevel.WARNING)
    wall0 = time.perf_counter()
    config = Path(config)
    if config.is_dir():
        config = config / osp.SYSTEM_STRUCTURE_FILE
    system = osp.read_system_structure(config)
    if system.algorithm != "ecco":
        raise ValueError(f"{config}: algorithm {system.algorithm!r}; run_libcosim_ecco runs ECCO systems "
                         f"(osp.with_power_bonds), run_libcosim fixed-step ones")
    if not stop_time > system.start_time:
        raise ValueError(f"stop_time={stop_time!r} must be after the start time {system.start_time!r}")
    if route == "auto":
        route = "xml" if osp.libcosim_xml_refusal(system) is None else "api"
    keep = ()
    if route == "xml":
        try:
            execution = CosimExecution.from_osp_config_file(str(config))
        except AssertionError as exc:  # libcosimpy asserts on a NULL execution
            raise RuntimeError(f"libcosim refused {config.name}: {exc}") from None
    else:
        models = osp.system_models(system, config.parent)
        execution, *keep = _ecco_execution_api(system, config.parent, models)
    span = stop_time - system.start_time
    chunk = min(float(chunk), span)
    buffer = math.ceil(chunk / system.ecco.min_step_size) + 16
    observer, index, refs = _observe(execution, buffer, scenario)
    bond_ends = [str(end) for bond in system.power_bonds() for c in (bond.first, bond.second) for end in (c.a, c.b)]
    observed = list(dict.fromkeys(list(names) + bond_ends))
    for name in observed:
        component, variable = _split(name)
        if component not in refs or variable not in refs[component]:
            raise ValueError(f"{name}: no such variable in {config.name}")
        if not observer.start_time_series(index[component], refs[component][variable], CosimVariableType.REAL):
            raise _libcosim_error(f"libcosim cannot observe {name}")
    samples = {name: ([], []) for name in names}
    next_step, target = 1, system.start_time
    while True:
        target = min(target + chunk, stop_time)
        if not execution.simulate_until(round(target * 1e9)):
            raise _libcosim_error(f"libcosim's ECCO run of {config.name} stopped at "
                                  f"t = {execution.status().current_time / 1e9!r} s")
        last = None
        for name in names:
            component, variable = _split(name)
            times, steps, values = observer.time_series_real_samples(index[component], refs[component][variable],
                                                                     next_step, buffer)
            if steps and steps[0] != next_step:
                raise RuntimeError(f"libcosim's observer lost samples {next_step}..{steps[0] - 1}: its buffer "
                                   f"({buffer}) is smaller than the steps of one chunk; make `chunk` smaller")
            samples[name][0].extend(times)
            samples[name][1].extend(values)
            last = steps[-1] if steps else next_step - 1
        next_step = (last if last is not None else next_step - 1) + 1
        current = execution.status().current_time / 1e9
        if target >= stop_time or current >= stop_time:
            break
        target = max(target, current)
    wall = time.perf_counter() - wall0
    times = np.array(samples[names[0]][0]) / 1e9 if names else np.array([])
    series = {name: np.array(values) for name, (_, values) in samples.items()}
    return PeerRun(f"libcosim ECCO ({route})", _version("libcosimpy"), times, series, wall)


def communication_steps(run: PeerRun, start_time: float = 0.0) -> np.ndarray:
    """The communication steps [s] of a run whose rows are t_1 .. t_N (libcosim's)."""
    return np.diff(np.concatenate([[start_time], run.times]))


def fmucontainer_executable() -> Path:
    """The `fmucontainer` script of the running environment, or PeerUnavailable."""
    exe = Path(sys.executable).parent / "fmucontainer"
    if not exe.is_file():
        raise PeerUnavailable("fmu-manipulation-toolbox is not installed (pip install fmu-manipulation-toolbox)")
    return exe


def build_container(description: Mapping, fmu_dir: Path, work_dir: Path) -> Path:
    """Build the container FMU of a container description (tethersim.interop.container) with
    `fmucontainer`; the FMU lands in fmu_dir under description["name"]."""
    exe = fmucontainer_executable()
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    spec = work_dir / (Path(description["name"]).stem + ".json")
    spec.write_text(json.dumps(description, indent=1) + "\n")
    done = subprocess.run([str(exe), "-container", str(spec), "-fmu-directory", str(fmu_dir)],
                          cwd=work_dir, capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        raise RuntimeError(f"fmucontainer failed ({done.returncode}): {(done.stdout + done.stderr)[-1000:]}")
    return Path(fmu_dir) / description["name"]


def container_input(table_path: Path, stop_time: float) -> np.ndarray:
    """A tethersim time table (linear) as fmpy's structured input array for a container FMU whose
    inputs expose the table's columns (names as tethersim.interop.container.output_name gives them):
    the table's rows plus one at stop_time, so fmpy interpolates exactly as the table does."""
    from tethersim.interop.container import output_name
    from tethersim.interop.osp import Endpoint
    from tethersim.master.inputs import TimeTable

    table = TimeTable.from_csv(table_path, "linear")
    times = np.unique(np.concatenate([table.times, [stop_time]]))
    values = np.zeros(len(table.columns))
    rows = []
    for t in times:
        table.evaluate(float(t), values)
        rows.append((float(t), *values.tolist()))
    names = [output_name(Endpoint(*_split(c))) for c in table.columns]
    return np.array(rows, dtype=[("time", np.float64)] + [(n, np.float64) for n in names])


def run_container(fmu: Path, outputs: Mapping[str, str], stop_time: float, step_size: float,
                  inputs: np.ndarray | None = None) -> PeerRun:
    """fmpy.simulate_fmu of a container FMU, output every step. outputs: `component.variable` ->
    the container's output name; inputs: fmpy's structured input array (time first), or None.
    Rows t_0 .. t_N."""
    from fmpy import simulate_fmu

    wall0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):  # fmpy prints a line per container input not in `inputs`
        result = simulate_fmu(str(fmu), stop_time=stop_time, step_size=step_size, output_interval=step_size,
                              output=list(outputs.values()), input=inputs)
    wall = time.perf_counter() - wall0
    series = {name: np.array(result[column]) for name, column in outputs.items()}
    return PeerRun("fmucontainer + fmpy", _version("fmu-manipulation-toolbox"), np.array(result["time"]), series, wall)


def _fmpy_inputs(table_path: Path) -> dict:
    """fmpy.ssp's `input`: system input connector name -> function of t, from a tethersim time table
    (linear) with `component.variable` columns (connectors named by ssd.system_input_name)."""
    from tethersim.interop.osp import Endpoint
    from tethersim.interop.ssd import system_input_name
    from tethersim.master.inputs import TimeTable

    read = TimeTable.from_csv(table_path, "linear")
    functions = {}
    for j, column in enumerate(read.columns):
        # one table per column: fmpy evaluates them in turn, and evaluate() wants non-decreasing t
        table = TimeTable(read.times, read.values, read.columns, "linear", read.source)
        values = np.zeros(len(table.columns))

        def value(t, table=table, values=values, j=j):
            table.evaluate(t, values)
            return float(values[j])

        functions[system_input_name(Endpoint(*_split(column)))] = value
    return functions


def run_fmpy_ssp(ssp: Path, parameter_set: Path, names: Sequence[str], stop_time: float, step_size: float,
                 table: Path | None = None) -> PeerRun:
    """fmpy.ssp.simulate_ssp of a flat .ssp with the start values of `parameter_set` (.ssv with
    `component.` prefixes, as export_system writes). names: connectors to return, `component.variable`.
    table: a time table for the system inputs of an `<name>_fmpy.ssp` (export_system). fmpy.ssp sets a
    system input before the step and moves it to the component input in the exchange after the step,
    so the component sees the table's value of t_k-1 in step k (0.0 in step 0). Rows: fmpy's,
    relabelled with the time they hold, t_1 .. t_N (see the module docstring)."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    wall0 = time.perf_counter()
    result = simulate_ssp(str(ssp), stop_time=stop_time, step_size=step_size,
                          parameter_set=read_ssv(str(parameter_set)),
                          input={} if table is None else _fmpy_inputs(table))
    wall = time.perf_counter() - wall0
    missing = [n for n in names if n not in result.dtype.names]
    if missing:
        raise ValueError(f"fmpy.ssp has no connector {missing[0]!r} (it records the connectors of the .ssd)")
    series = {name: np.array(result[name]) for name in names}
    return PeerRun("fmpy.ssp", _version("fmpy"), np.array(result["time"]) + step_size, series, wall)


# -- fmpy.ssp: a frame in which "every connector starts at 0" is the truth for the positions ----------
@functools.lru_cache(maxsize=16)
def _start_values(fmu: str, modified_ns: int) -> dict[str, str | None]:
    """Variable name -> start value of an FMU's model description (read once per file version)."""
    from fmpy import read_model_description

    return {v.name: v.start for v in read_model_description(fmu, validate=False).modelVariables}


def _start_value(system, name: str) -> float:
    """The value the run gives `component.variable`: a parameter binding, else the FMU's start value."""
    if name in system.parameters:
        return float(system.parameters[name])
    component, variable = _split(name)
    source = Path(system.components[component].source)
    starts = _start_values(str(source), source.stat().st_mtime_ns)
    if variable not in starts:
        raise ValueError(f"{name}: no such variable in {source}")
    return float(starts[variable])


def initial_tether_point(system, vehicle: str = "vehicle") -> np.ndarray:
    """The tether point's initial position [m, NED]: eta0's position plus R(eta0) r_t."""
    from tethersim.cores.vehicle import rotation_matrix

    value = {n: _start_value(system, f"{vehicle}.{n}")
             for n in ("x0", "y0", "z0", "phi0", "theta0", "psi0", "tether_point_x", "tether_point_y", "tether_point_z")}
    R = rotation_matrix(value["phi0"], value["theta0"], value["psi0"])
    r_t = np.array([value["tether_point_x"], value["tether_point_y"], value["tether_point_z"]])
    return np.array([value["x0"], value["y0"], value["z0"]]) + R @ r_t


def delayed_table(table_path: Path, delay: float, out_path: Path) -> Path:
    """The time table shifted later by `delay` [s] (its first values hold before): what a component
    that receives the table one step late sees, for tethersim's master to reproduce fmpy.ssp's inputs."""
    from tethersim.master.inputs import TimeTable

    table = TimeTable.from_csv(table_path, "linear")
    lines = ["time," + ",".join(table.columns)]
    for t, row in zip(table.times, table.values):
        lines.append(",".join(repr(float(x)) for x in (t + delay, *row)))
    Path(out_path).write_text("\n".join(lines) + "\n")
    return Path(out_path)


def centred_on_tether_point(system, vehicle: str = "vehicle", cable: str = "cable"):
    """The same system with the earth frame translated so that the tether point starts at the origin.

    fmpy.ssp starts every connector at 0.0, so in its first step the cable receives the vehicle end at
    (0, 0, 0); in the standard frame that is the cable's own top (the cable answers with its limit of ends
    together, and the vehicle receives that force in the second step; until 2026-12-24 the step failed). In
    this frame it is the true initial end position (and a vehicle starting at rest has zero end velocity too): only the
    force the vehicle receives in the first step stays wrong (0 instead of the cable's force), which
    tethersim's master reproduces with RunSettings(connection_start="zero"). The vehicle's equations
    do not depend on its absolute position, so the motion is the standard one, translated.
    Returns (system, offset) with new positions = old positions - offset."""
    import dataclasses

    from tethersim.master import ConfigurationError

    missing = [name for name in (vehicle, cable) if name not in system.components]
    if missing:
        raise ConfigurationError(f"{system.path}: the tether-point frame needs the components {vehicle!r} and "
                                 f"{cable!r} of the standard system; there is no {missing[0]!r}")
    offset = initial_tether_point(system, vehicle)
    parameters = dict(system.parameters)
    for axis, value in zip("xyz", offset):
        parameters[f"{vehicle}.{axis}0"] = _start_value(system, f"{vehicle}.{axis}0") - float(value)
        parameters[f"{cable}.top_{axis}"] = _start_value(system, f"{cable}.top_{axis}") - float(value)
    return dataclasses.replace(system, parameters=parameters), offset

