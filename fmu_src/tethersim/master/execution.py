"""The execution: owns time and the loop (libcosim's *execution*).

Call order for every FMU, guaranteed: instantiate -> setupExperiment -> parameters and start
values -> enterInitializationMode -> connected values propagated in dependency order ->
exitInitializationMode -> doStep at t_k = t0 + k*h, k = 0..n-1 (the last step ends exactly at the
stop time) -> terminate -> freeInstance (with an InstancePool, after a completed run: terminate -> reset,
and the next run starts at setupExperiment). After Discard the instance is terminated and freed, after
Error only freed, after Fatal never called again.
"""
from __future__ import annotations

import ctypes
import logging
import math
import os
import platform
import time as _time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .algorithm import (ALGORITHM_CLASSES, SETTABLE_CAUSALITIES, Plan, propagate_initial_values, resolve,
                        zero_connected_inputs)
from .errors import ConfigurationError, FMUStatusError, MasterError, UnitMismatchError
from .inputs import TimeTable
from .progress import Progress
from .results import CsvRecorder, write_metadata
from .slave import (REAL_TYPES, Slave, claim_fmu_logger, make_slave, read_fmu_description, real_array,
                    variable_unit, vr_array)
from .system import ALGORITHMS, CONNECTION_STARTS, INTERPOLATIONS, SystemDescription

LOG = logging.getLogger("tethersim.master")

DEFAULT_STEP = 0.05   # [s] when neither the settings nor the system give one


def time_grid(start: float, stop: float, step: float) -> tuple[int, float]:
    """(number of steps n, size of the last step) for t_k = start + k*step, t_n = stop.

    A span that is an integer multiple of step (within rounding, math.isclose) gives n equal
    steps; otherwise the last step is shorter and ends exactly at stop.
    """
    if not step > 0 or not math.isfinite(step):
        raise ConfigurationError(f"the step size must be a positive number, got {step}")
    if not stop > start:
        raise ConfigurationError(f"the stop time ({stop} s) must be after the start time ({start} s)")
    span = stop - start
    n = round(span / step)
    if n >= 1 and math.isclose(start + n * step, stop, rel_tol=1e-9, abs_tol=1e-12):
        return n, stop - (start + (n - 1) * step)
    n = math.floor(span / step) + 1
    return n, stop - (start + (n - 1) * step)


@dataclass(frozen=True)
class RunSettings:
    """What a run may change; None means the system's default experiment (or the master default).

    inputs: time tables (CSV) replacing the system's default table; overrides: hierarchical name
    -> value, applied over every parameter binding; record: variables to record (default: all
    outputs); progress: None = only when stderr is a terminal; connection_start: "propagate" (connected
    inputs get their sources' initial values, in dependency order) or "zero" (every connected input
    starts at 0.0, as fmpy.ssp does; to reproduce such a master's run).
    """

    start_time: float | None = None
    stop_time: float | None = None
    step_size: float | None = None
    algorithm: str | None = None
    inputs: tuple[Path, ...] | None = None
    interpolation: str | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    output: Path | None = None
    record: tuple[str, ...] | None = None
    progress: bool | None = None
    connection_start: str = "propagate"


@dataclass(frozen=True)
class RunResult:
    csv_path: Path
    json_path: Path
    status: str
    steps: int
    end_time: float
    wall_time: float       # [s] the whole run, FMU loading and initialisation included
    loop_time: float       # [s] the stepping loop alone
    final_values: dict[str, float]


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    result = {"python": platform.python_version()}
    for pkg in ("tethersim", "fmpy", "pythonfmu", "numpy"):
        try:
            result[pkg] = version(pkg)
        except PackageNotFoundError:
            result[pkg] = "not installed"
    return result


class Simulation:
    """A system plus run settings, checked and ready to run.

    The constructor reads the FMUs' model descriptions and checks everything that can be checked
    without instantiating (variables, units, loops, tables, settings), raising MasterError.
    """

    def __init__(self, system: SystemDescription, settings: RunSettings = RunSettings(), pool=None):
        """pool: an InstancePool (master.pool) to take the FMU instances from and give them back to after a
        completed run, for many runs in one process; None: instantiate and free them (the default)."""
        self.system = system
        self.settings = settings
        self.pool = pool
        exp = system.experiment
        self.start_time = exp.start_time if settings.start_time is None else float(settings.start_time)
        stop = settings.stop_time if settings.stop_time is not None else exp.stop_time
        if stop is None:
            raise ConfigurationError(f"{system.path}: no stop time: give one (--stop-time) or add a "
                                     "DefaultExperiment stopTime to the system")
        self.stop_time = float(stop)
        step = settings.step_size if settings.step_size is not None else exp.step_size
        self.step_size = DEFAULT_STEP if step is None else float(step)
        self.n_steps, self.last_step = time_grid(self.start_time, self.stop_time, self.step_size)
        self.algorithm = settings.algorithm or exp.algorithm or "gauss-seidel"
        if self.algorithm not in ALGORITHMS:
            raise ConfigurationError(f"unknown algorithm {self.algorithm!r}; choose one of {', '.join(ALGORITHMS)}")
        if settings.connection_start not in CONNECTION_STARTS:
            raise ConfigurationError(f"unknown connection start {settings.connection_start!r}; choose one of "
                                     f"{', '.join(CONNECTION_STARTS)}")
        self.interpolation = settings.interpolation or exp.interpolation or "linear"
        if self.interpolation not in INTERPOLATIONS:
            raise ConfigurationError(f"unknown interpolation {self.interpolation!r}; choose one of "
                                     f"{', '.join(INTERPOLATIONS)}")

        self.descriptions = {name: read_fmu_description(c.source) for name, c in system.components.items()}
        self.plan: Plan = resolve(system, self.descriptions)
        self.parameters = self._parameters()
        self._check_parameter_units()
        tables = settings.inputs if settings.inputs is not None else (
            () if exp.input is None else (exp.input,))
        self.tables = [TimeTable.from_csv(p, self.interpolation) for p in tables]
        self._drives = self._resolve_tables()
        self.record = self._resolve_record()
        name = system.name or Path(system.path).stem
        self.csv_path = Path(settings.output) if settings.output is not None else Path("results") / f"{name}.csv"
        self.json_path = self.csv_path.with_suffix(".json")

    # -- checks --------------------------------------------------------------------------------
    def _variable(self, name: str, what: str):
        comp, dot, var = name.partition(".")
        if not dot or comp not in self.descriptions:
            raise ConfigurationError(f"{what} {name!r}: unknown component {comp!r} (components: "
                                     f"{', '.join(self.descriptions)}); write component.variable")
        for v in self.descriptions[comp].modelVariables:
            if v.name == var:
                return comp, v
        raise ConfigurationError(f"{what} {name!r}: component {comp!r} has no variable {var!r}")

    def _parameters(self) -> dict[str, Any]:
        """Effective start values: name -> value, with the overrides applied last."""
        merged = dict(self.system.parameters)
        for name, value in self.settings.overrides.items():
            if name in self.system.connectors:
                merged[name] = value
                continue
            comp, var = self._variable(name, "--set")
            if var.causality not in SETTABLE_CAUSALITIES or var.variability == "constant" \
                    or var.initial == "calculated":
                raise ConfigurationError(f"--set {name}: a {var.causality} {var.variability or ''} variable "
                                         "cannot be set; only parameters and inputs")
            if var.type in ("Integer", "Enumeration", "Int32") and float(value) != int(float(value)):
                raise ConfigurationError(f"--set {name}: {value} is not an integer")
            merged[name] = value
        return merged

    def _check_parameter_units(self) -> None:
        """A unit written with a parameter value must be the unit of what it sets (no conversion)."""
        for name, unit in self.system.parameter_units.items():
            if name in self.settings.overrides:
                continue    # --set values are in the variable's own unit
            if name in self.system.connectors:
                declared = self.system.connectors[name].unit
                targets = [(f"{c}.{v}", variable_unit(self.descriptions[c].modelVariables[
                    [x.name for x in self.descriptions[c].modelVariables].index(v)])) for c, v in
                    self.plan.fanout.get(name, ())]
                if declared:
                    targets.append((f"system connector {name}", declared))
            else:
                comp, _, var = name.partition(".")
                md = self.descriptions.get(comp)
                found = [v for v in md.modelVariables if v.name == var] if md is not None else []
                targets = [(name, variable_unit(found[0]))] if found else []
            for target, target_unit in targets:
                if target_unit and target_unit != unit:
                    raise UnitMismatchError(f"{self.system.path}: parameter {name} is given in {unit!r} but "
                                            f"{target} is in {target_unit!r} (no unit conversion)")

    def _start_values(self) -> dict[str, dict[str, Any]]:
        """Component -> {variable: value}, with system connectors fanned out to what they feed."""
        per: dict[str, dict[str, Any]] = {c: {} for c in self.system.components}
        for name, value in self.parameters.items():
            if name in self.system.connectors:
                for comp, var in self.plan.fanout.get(name, ()):
                    per[comp][var] = value
                continue
            comp, _, var = name.partition(".")
            variables = self.descriptions.get(comp)
            if variables is None or var not in {v.name for v in variables.modelVariables}:
                LOG.warning("parameter %s matches no variable of the system; ignored (SSP rule)", name)
                continue
            per[comp][var] = value
        return per

    def _resolve_tables(self) -> dict[str, list[tuple[int, int, str]]]:
        """Component -> [(table index, column index, variable)] driven from the tables."""
        drives: dict[str, list[tuple[int, int, str]]] = {}
        seen: dict[str, str] = {}
        for ti, table in enumerate(self.tables):
            for ci, column in enumerate(table.columns):
                if column in seen:
                    raise ConfigurationError(f"{table.source}: column {column!r} is also in {seen[column]}")
                seen[column] = table.source
                if column in self.system.connectors:
                    targets = self.plan.fanout.get(column, [])
                    if not targets:
                        raise ConfigurationError(f"{table.source}: column {column!r}: that system connector "
                                                 "is connected to no input")
                    for comp, var in targets:
                        causality = self.descriptions[comp].modelVariables[
                            [v.name for v in self.descriptions[comp].modelVariables].index(var)].causality
                        if causality != "input":
                            raise ConfigurationError(f"{table.source}: column {column!r} feeds {comp}.{var}, a "
                                                     f"{causality}: only inputs can follow a time table")
                        drives.setdefault(comp, []).append((ti, ci, var))
                    continue
                comp, var = self._variable(column, f"{table.source}: column")
                if var.causality != "input" or var.type not in REAL_TYPES:
                    raise ConfigurationError(f"{table.source}: column {column!r} is not a Real input")
                if (comp, var.name) in self.plan.connected_inputs:
                    raise ConfigurationError(f"{table.source}: column {column!r} is an input already fed "
                                             "by a connection")
                drives.setdefault(comp, []).append((ti, ci, var.name))
        return drives

    def _resolve_record(self) -> list[tuple[str, str]]:
        if self.settings.record is None:
            return [(c, v.name) for c in self.plan.components
                    for v in self.descriptions[c].modelVariables
                    if v.causality == "output" and v.type in REAL_TYPES]
        result = []
        for name in self.settings.record:
            comp, var = self._variable(name, "record")
            if var.type not in REAL_TYPES:
                raise ConfigurationError(f"record {name!r}: only Real variables can be recorded")
            result.append((comp, var.name))
        # keep the columns of one component together (one batched getReal each), first-seen order
        first = {}
        for comp, _ in result:
            first.setdefault(comp, len(first))
        return sorted(dict.fromkeys(result), key=lambda cv: first[cv[0]])

    # -- the run -------------------------------------------------------------------------------
    def metadata(self) -> dict[str, Any]:
        return {
            "system": self.system.name,
            "system_file": str(self.system.path),
            "components": {c: {"source": str(comp.source), "guid": self.descriptions[c].guid,
                               "generationTool": self.descriptions[c].generationTool}
                           for c, comp in self.system.components.items()},
            "parameter_sources": self.system.parameter_sources,
            "parameters": self.parameters,
            "overrides": dict(self.settings.overrides),
            "algorithm": self.algorithm,
            "connection_start": self.settings.connection_start,
            "step_order": self.plan.step_order if self.algorithm == "gauss-seidel" else None,
            "start_time": self.start_time,
            "stop_time": self.stop_time,
            "step_size": self.step_size,
            "n_steps": self.n_steps,
            "inputs": [t.source for t in self.tables],
            "interpolation": self.interpolation if self.tables else None,
            "results": self.csv_path.name,
            "versions": _versions(),
        }

    def run(self) -> RunResult:
        """Run; on FMUStatusError or KeyboardInterrupt the CSV keeps the rows computed so far and
        the JSON says what happened (the exception gets `csv_path` and `json_path`)."""
        meta = self.metadata()
        meta.update(status="running", started=datetime.now(timezone.utc).isoformat(timespec="seconds"),
                    pid=os.getpid(), host=os.uname().nodename, last_flushed_time=None)
        self.csv_path.parent.mkdir(parents=True, exist_ok=True)
        write_metadata(self.json_path, meta)
        slaves: dict[str, Slave] = {}
        recorder = None
        wall0 = _time.perf_counter()
        t = self.start_time
        k = 0
        status, error = "failed", None
        final: dict[str, float] = {}
        loop_time = None
        progress = None
        try:
            algorithm, record, evaluate_tables = self.start(slaves)
            claim_fmu_logger()
            meta["effective_parameters"] = self._effective_parameters(slaves)
            write_metadata(self.json_path, meta)
            def heartbeat(t_row, rows):   # after each flush: the JSON knows how far the CSV on disk goes
                meta.update(last_flushed_time=t_row, rows_flushed=rows)
                write_metadata(self.json_path, meta)

            recorder = CsvRecorder(self.csv_path, [f"{c}.{v}" for c, v in self.record], on_flush=heartbeat)
            progress = Progress(self.start_time, self.stop_time, self.settings.progress)
            self._record(recorder, record, t)

            t0, h, n = self.start_time, self.step_size, self.n_steps
            loop0 = _time.perf_counter()
            step = algorithm.step
            evaluate = evaluate_tables if self.tables else None
            write_row = self._record
            for k in range(n - 1):
                t = t0 + k * h
                if evaluate is not None:
                    evaluate(t)
                step(t, h)
                write_row(recorder, record, t0 + (k + 1) * h)
                if not k & 63:
                    progress.update(t)
            k = n - 1
            t = t0 + k * h
            if evaluate is not None:
                evaluate(t)
            if not math.isclose(self.last_step, h) and not all(s.can_vary_step for s in slaves.values()):
                LOG.warning("the last step (%.6g s) is shorter than the others; an FMU declares it cannot "
                            "handle variable steps", self.last_step)
            step(t, self.last_step)
            t = self.stop_time
            write_row(recorder, record, t)
            k = n
            loop_time = _time.perf_counter() - loop0
            progress.finish(t)
            final = {f"{c}.{v}": value for (c, v), value in zip(self.record, record[1])}
            status = "completed"
        except FMUStatusError as e:
            error = str(e)
            e.csv_path, e.json_path = self.csv_path, self.json_path
            raise
        except KeyboardInterrupt:
            status, error = "interrupted", "interrupted by the user"
            raise
        except MasterError as e:
            error = str(e)
            raise
        except Exception as e:
            error = f"{type(e).__name__}: {e}"
            raise
        finally:
            if progress is not None:
                progress.close()
            if recorder is not None:
                recorder.close()
            for slave in slaves.values():
                if self.pool is not None and status == "completed":
                    self.pool.give_back(slave, t)
                else:
                    slave.close(t)
            wall = _time.perf_counter() - wall0
            meta.update(status=status, error=error, steps_completed=k, end_time=t if k else self.start_time,
                        wall_time=wall, loop_time=loop_time, rows=recorder.rows if recorder else 0,
                        real_time_factor=((t - self.start_time) / wall) if wall > 0 else None)
            write_metadata(self.json_path, meta)
        return RunResult(self.csv_path, self.json_path, status, k, t, wall, loop_time, final)

    def _effective_parameters(self, slaves: dict[str, Slave]) -> dict[str, float]:
        """Every Real parameter of every FMU as read back after initialisation (FMU defaults
        included), so that the JSON alone says what was run."""
        values: dict[str, float] = {}
        for name, slave in slaves.items():
            names = [v.name for v in self.descriptions[name].modelVariables
                     if v.causality == "parameter" and v.type in REAL_TYPES]
            if names:
                values.update({f"{name}.{n}": x for n, x in zip(names, slave.real_values(names, self.start_time))})
        return values

    def start(self, slaves: dict[str, "Slave"]):
        """Instantiate and initialise every FMU into `slaves` (filled as they are created, so the
        caller can close them whatever happens); returns (algorithm, record groups, evaluate(t))."""
        for name, comp in self.system.components.items():
            slave = None if self.pool is None else self.pool.take(name, comp.source, self.descriptions[name])
            if slave is not None:
                slaves[name] = slave        # reset at the end of the pool's last run
                continue
            slave = make_slave(name, comp.source, self.descriptions[name])
            slaves[name] = slave
            slave.instantiate()
        starts = self._start_values()
        for name, slave in slaves.items():
            slave.setup_experiment(self.start_time, self.stop_time)
            if starts[name]:
                slave.set_start_values(starts[name], self.start_time)
        for slave in slaves.values():
            slave.enter_initialization_mode(self.start_time)
        drive_fns, evaluate_tables = self._drivers(slaves)
        evaluate_tables(self.start_time)
        for fn in drive_fns.values():
            fn(self.start_time)
        if self.settings.connection_start == "zero":
            zero_connected_inputs(self.plan, slaves, self.start_time)
        else:
            propagate_initial_values(self.plan, slaves, self.start_time)
        for slave in slaves.values():
            slave.exit_initialization_mode(self.start_time)
        algorithm = ALGORITHM_CLASSES[self.algorithm](self.plan, slaves, drive_fns.get)
        return algorithm, self._recorders(slaves), evaluate_tables

    # -- hot-loop helpers, prepared once --------------------------------------------------------
    def _drivers(self, slaves: dict[str, Slave]):
        """(component -> drive(t) setting its table inputs, evaluate(t) filling the table rows)."""
        rows = [np.zeros(len(t.columns)) for t in self.tables]
        tables = list(zip(self.tables, rows))

        def evaluate(t: float) -> None:
            for table, row in tables:
                table.evaluate(t, row)

        for table in self.tables:
            table.reset()
        fns = {}
        for comp, items in self._drives.items():
            slave = slaves[comp]
            vrs = [slave.variables[var].valueReference for _, _, var in items]
            gathers = []
            for ti in sorted({ti for ti, _, _ in items}):
                positions = np.array([i for i, (tj, _, _) in enumerate(items) if tj == ti])
                columns = np.array([ci for tj, ci, _ in items if tj == ti])
                gathers.append((rows[ti], columns, positions))
            fns[comp] = _Drive(slave, vrs, gathers)
        return fns, evaluate

    def _recorders(self, slaves: dict[str, Slave]):
        """(groups, values): one group (get_real, component, vrs, n, view, slave) per component with
        recorded variables, each reading into its slice `view` of the one array `values`, which
        is in self.record order."""
        values = real_array(len(self.record))
        groups = []
        i = 0
        while i < len(self.record):
            comp = self.record[i][0]
            names = []
            while i + len(names) < len(self.record) and self.record[i + len(names)][0] == comp:
                names.append(self.record[i + len(names)][1])
            slave = slaves[comp]
            n = len(names)
            view = (ctypes.c_double * n).from_buffer(values, i * ctypes.sizeof(ctypes.c_double))
            groups.append((slave.c_get_real, slave.component, vr_array([slave.variables[v].valueReference
                                                                         for v in names]), n, view, slave))
            i += n
        return tuple(groups), values

    @staticmethod
    def _record(recorder: CsvRecorder, record, t: float) -> None:
        groups, values = record
        for get, component, vrs, n, view, slave in groups:
            status = get(component, vrs, n, view)
            if status:
                slave.check(status, "fmi2GetReal", t)
        recorder.write((t, *values))


class _Drive:
    """Sets one slave's table-driven inputs from the evaluated table rows (one fmi2SetReal)."""

    __slots__ = ("slave", "vrs", "n", "buf", "view", "gathers", "single")

    def __init__(self, slave: Slave, vrs: list[int], gathers: list):
        self.slave = slave
        self.n = len(vrs)
        self.vrs = vr_array(vrs)
        self.buf = real_array(self.n)
        self.view = np.ctypeslib.as_array(self.buf)
        self.gathers = tuple(gathers)
        self.single = len(gathers) == 1 and np.array_equal(gathers[0][2], np.arange(self.n))

    def __call__(self, t: float) -> None:
        if self.single:
            row, columns, _ = self.gathers[0]
            np.take(row, columns, out=self.view)
        else:
            for row, columns, positions in self.gathers:
                self.view[positions] = row[columns]
        slave = self.slave
        status = slave.c_set_real(slave.component, self.vrs, self.n, self.buf)
        if status:
            slave.check(status, "fmi2SetReal", t)


def simulate(system: SystemDescription, settings: RunSettings = RunSettings()) -> RunResult:
    """Check and run `system`; see Simulation."""
    return Simulation(system, settings).run()
