"""Run an exported system (tethersim.interop.bundle.export_system) in the other masters.

Each runner returns a PeerRun: the sample times, one array per requested `component.variable`, the
wall time of the run (loading and initialisation included) and the peer's version. The peers record
at different moments; every runner states which rows it returns so that the callers (the interop
tests and benchmarks/bench_interop.py) compare like with like:

- libcosim (`run_libcosim`): its observer samples right after the FMUs stepped, before the exchange.
  Rows are t_1 .. t_N; states equal tethersim's rows 1..N, inputs and direct-feedthrough outputs
  appear one row later than in tethersim (which records after the exchange).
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


def run_libcosim(config: Path, names: Sequence[str], step_size: float, n_steps: int,
                 scenario: Path | None = None) -> PeerRun:
    """libcosim's fixed-step (Jacobi) run of an OspSystemStructure.xml, or of a flat .ssd/.ssp (then
    with `step_size`), for n_steps steps; `scenario`: a libcosim scenario file (manoeuvre) loaded into
    its scenario manager before the run. Rows t_1 .. t_N (see the module docstring)."""
    try:
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver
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
    observer = CosimObserver.create_time_series(buffer_size=2 * n_steps)
    execution.add_observer(observer)
    if scenario is not None:
        manager = CosimManipulator.create_scenario_manager()
        execution.add_manipulator(manager)
        if not execution.load_scenario(manager, str(scenario)):
            raise RuntimeError(f"libcosim refused the scenario {scenario}")
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for name, i in index.items()}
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
    from tethersim.vehicle import rotation_matrix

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
    (0, 0, 0); in the standard frame that is the cable's own top and the step fails. In this frame it is
    the true initial end position (and a vehicle starting at rest has zero end velocity too): only the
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

