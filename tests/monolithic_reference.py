"""Monolithic reference of the tethered vehicle, for the co-simulation accuracy test and benchmark.

The same two physics cores as the FMUs (tethersim.cores.vehicle, tethersim.cores.cable), integrated as ONE
system of ODEs: classical RK4 on the vehicle state x = [eta, nu], and the quasi-static cable solved
inside every RK4 stage at the tether position of that stage,

    x_dot = f(t, x) = state_derivative(t, x, tau(t), F_cable(r_t(x)), v_c, vehicle params)
    r_t(x) = p + R(phi, theta, psi) r_t^b         (tether point, NED)
    F_cable(r) = CableSolver.solve(top, r, v_c, L).end_force

with the thrust tau(t) interpolated from the manoeuvre table at the stage time (no hold). Nothing is
held over a step, so the only errors are RK4's (4th order in dt) and the cable solver's tolerance;
the co-simulation instead holds the cable force (and the thrust) over each communication step, a
first-order error in h. No FMI, no master: the problem is read from the SSP system file with the
cores' defaults for everything the system does not bind.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from tethersim.cores import cable, vehicle
from tethersim.master import read_system
from tethersim.master.inputs import TimeTable

#: Names of the vehicle's initial-state parameters in the FMU / the system file, in state order.
INITIAL_STATE_NAMES = ("x0", "y0", "z0", "phi0", "theta0", "psi0", "u0", "v0", "w0", "p0", "q0", "r0")
#: Thrust columns of a manoeuvre table, in the order of tau (6,).
THRUST_COLUMNS = tuple(f"vehicle.tau_{n}" for n in "XYZKMN")


@dataclass(frozen=True)
class TetheredProblem:
    """One tethered-vehicle problem. x0 (12,) [m, rad, m/s, rad/s]; top (3,) [m, NED] top end;
    current (3,) [m/s, NED] for both the vehicle and the cable; length [m] unstretched cable length;
    thrust(t) -> (6,) [N, N m] body-frame thrust; with_cable False: the vehicle alone; thrust_hold [s]:
    None = thrust at every stage time (the continuous programme), else sampled at t0 + k thrust_hold and
    held, as a master holds a table input over a communication step (to separate that error from the
    coupling error; the RK4 step must then divide thrust_hold)."""

    vehicle: vehicle.VehicleParams
    cable: cable.CableParams
    solver: cable.SolverSettings
    x0: tuple
    top: tuple
    current: tuple
    length: float
    thrust: Callable[[float], np.ndarray]
    with_cable: bool = True
    thrust_hold: float | None = None


def thrust_from_table(path: Path) -> Callable[[float], np.ndarray]:
    """tau(t) (6,) interpolated linearly from a manoeuvre table (columns vehicle.tau_X .. tau_N; a
    missing column is 0). Stateless (np.interp), so it can be called at any stage time."""
    table = TimeTable.from_csv(path, "linear")
    times = table.times
    if np.any(np.diff(times) <= 0.0):
        raise ValueError(f"{path}: jumps (repeated times) are not supported by the reference")
    columns = [table.values[:, table.columns.index(c)] if c in table.columns else np.zeros(len(times))
               for c in THRUST_COLUMNS]

    def thrust(t: float) -> np.ndarray:
        return np.array([np.interp(t, times, col) for col in columns])

    return thrust


def problem_from_system(ssd: Path, table: Path, overrides=None) -> TetheredProblem:
    """The problem a system file describes: its bound parameter values over the cores' defaults, and
    over those the `overrides` {"component.name": value} (what RunSettings.overrides gives a run).

    Vehicle parameters are bound as `vehicle.<flat name>`, the initial state as `vehicle.x0` ..
    `vehicle.r0`, the cable as `cable.<CableParams field>` / `cable.length` / `cable.top_*`, the
    current as the system connectors `current_*` (or `vehicle.current_*`). A system without a
    `cable` component gives with_cable=False."""
    system = read_system(Path(ssd))
    values = {**system.parameters, **(overrides or {})}

    def bound(comp: str, names) -> dict:
        return {n: float(values[f"{comp}.{n}"]) for n in names if f"{comp}.{n}" in values}

    vparams = vehicle.VehicleParams.from_flat(bound("vehicle", vehicle.VehicleParams().flat()))
    x0 = tuple(float(values.get(f"vehicle.{n}", 0.0)) for n in INITIAL_STATE_NAMES)
    cable_fields = [f.name for f in dataclasses.fields(cable.CableParams)]
    setting_fields = [f.name for f in dataclasses.fields(cable.SolverSettings)]
    cparams = cable.CableParams(**bound("cable", cable_fields))
    settings = cable.SolverSettings(**bound("cable", setting_fields))
    current = tuple(float(values.get(f"current_{a}", values.get(f"vehicle.current_{a}", 0.0))) for a in "xyz")
    top = tuple(float(values.get(f"cable.top_{a}", 0.0)) for a in "xyz")
    return TetheredProblem(vparams, cparams, settings, x0, top, current, cparams.length,
                           thrust_from_table(table), with_cable="cable" in system.components)


#: Connections of the stiffness-aware coupling in the standard system (cable derivatives -> vehicle).
COUPLING_CONNECTORS = ("end_stiffness_", "end_damping_", "end_ref_")


def held_force_system(ssd: Path, folder: Path) -> Path:
    """A copy of the system file ``ssd`` in ``folder`` (beside the same FMUs and parameter files: the
    folder must be ssd's own) without the stiffness-aware coupling connections, i.e. with the cable
    force held over each communication step, as before that coupling existed."""
    from lxml import etree

    tree = etree.parse(str(ssd))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    for c in tree.findall(".//ssd:Connection", ns):
        if c.get("startElement") == "cable" and c.get("startConnector", "").startswith(COUPLING_CONNECTORS):
            c.getparent().remove(c)
    out = Path(folder) / f"{Path(ssd).stem}_held_force.ssd"
    tree.write(str(out), xml_declaration=True, encoding="UTF-8")
    return out


def tether_position(x, params: vehicle.VehicleParams) -> np.ndarray:
    """(3,) tether point [m, NED] of state x: p + R(phi, theta, psi) r_t."""
    return np.asarray(x[0:3], float) + vehicle.rotation_matrix(x[3], x[4], x[5]) @ params.r_t


@dataclass(frozen=True)
class ReferenceRun:
    """t (n+1,) [s]; x (n+1, 12) state; tether (n+1, 3) [m]; cable_force (n+1, 3) [N] on the vehicle, NED,
    the cable solved at the recorded state; solves: number of cable solves."""

    t: np.ndarray
    x: np.ndarray
    tether: np.ndarray
    cable_force: np.ndarray
    solves: int


def simulate(problem: TetheredProblem, stop_time: float, dt: float, start_time: float = 0.0) -> ReferenceRun:
    """Integrate the problem from start_time to stop_time with RK4 steps dt (t_k = t0 + k dt; the
    last step shortened to end on stop_time), solving the cable in each of the four stages."""
    span = stop_time - start_time
    n = round(span / dt)
    if n < 1 or not math.isclose(start_time + n * dt, stop_time, rel_tol=1e-9, abs_tol=1e-12):
        n = math.floor(span / dt) + 1
    solver = cable.CableSolver(problem.cable, problem.solver)
    params = problem.vehicle
    current = np.asarray(problem.current, float)
    zero = np.zeros(3)
    solves = 0

    def force(x) -> np.ndarray:
        nonlocal solves
        if not problem.with_cable:
            return zero
        solves += 1
        return solver.solve(problem.top, tether_position(x, params), current, problem.length).end_force

    hold = problem.thrust_hold
    if hold is not None and not math.isclose(hold / dt, round(hold / dt), rel_tol=1e-9):
        raise ValueError(f"the RK4 step {dt} s must divide thrust_hold = {hold} s")

    def f(t, x, held):
        tau = problem.thrust(t) if held is None else held
        return vehicle.state_derivative(t, x, tau, force(x), current, params)

    x = np.array(problem.x0, float)
    ts, xs, rs, fs = [start_time], [x], [tether_position(x, params)], [force(x)]
    for k in range(n):
        t = start_time + k * dt
        h = min(dt, stop_time - t) if k == n - 1 else dt
        held = None if hold is None else problem.thrust(start_time + math.floor((t - start_time) / hold + 1e-9) * hold)
        k1 = f(t, x, held)
        k2 = f(t + 0.5 * h, x + 0.5 * h * k1, held)
        k3 = f(t + 0.5 * h, x + 0.5 * h * k2, held)
        k4 = f(t + h, x + h * k3, held)
        x = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        t_next = stop_time if k == n - 1 else start_time + (k + 1) * dt
        ts.append(t_next)
        xs.append(x)
        rs.append(tether_position(x, params))
        fs.append(force(x))
    return ReferenceRun(np.array(ts), np.array(xs), np.array(rs), np.array(fs), solves)


# ---------------------------------------------------------------------------------------------
# Comparison of a co-simulation run with the reference
# ---------------------------------------------------------------------------------------------
#: Times closer than this [s] are the same grid point (t0 + k h computed for different h).
TIME_MATCH = 1e-9


@dataclass(frozen=True)
class PositionError:
    """Position error of a run against the reference at their common time points.

    max_error, final_error [m]: max over the common times and at the last one of |p - p_ref|;
    distance [m]: path length travelled by the reference vehicle (sum of |delta p| over its steps);
    points: number of common time points compared."""

    max_error: float
    final_error: float
    distance: float
    points: int

    @property
    def max_relative(self) -> float:
        """max_error / distance."""
        return self.max_error / self.distance


def path_length(p: np.ndarray) -> float:
    """Length [m] of the polyline p (n, 3)."""
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def position_error(t: np.ndarray, p: np.ndarray, ref: ReferenceRun) -> PositionError:
    """Compare positions p (n, 3) [m] at times t (n,) [s] with the reference at the times both
    have (no interpolation: the reference's own grid t0 + k dt must contain them)."""
    key = lambda times: np.round(np.asarray(times) / TIME_MATCH).astype(np.int64)  # noqa: E731
    common, i, j = np.intersect1d(key(t), key(ref.t), return_indices=True)
    if len(common) < 2 or key([t[-1]])[0] != common[-1]:
        raise ValueError("the run and the reference share fewer than 2 time points or not the last one")
    e = np.linalg.norm(np.asarray(p)[i] - ref.x[j, 0:3], axis=1)
    return PositionError(float(e.max()), float(e[-1]), path_length(ref.x[:, 0:3]), len(common))


def observed_orders(steps, errors) -> list:
    """log(e_i / e_{i+1}) / log(h_i / h_{i+1}) between consecutive step sizes (1 = first order)."""
    return [math.log(errors[i] / errors[i + 1]) / math.log(steps[i] / steps[i + 1])
            for i in range(len(steps) - 1)]


def cosim_positions(ssd: Path, step: float, stop_time: float, output: Path, algorithm: str | None = None,
                    table: Path | None = None, overrides=None):
    """Run the system through the tethersim master (its default input table and algorithm unless
    given, `overrides` over its bindings) and return (t (n,), p (n, 3), RunResult) of the vehicle
    position."""
    from tethersim.master import RunSettings, Simulation
    from tethersim.master.results import read_csv

    settings = RunSettings(stop_time=stop_time, step_size=step, algorithm=algorithm, output=Path(output),
                           inputs=None if table is None else (Path(table),), progress=False,
                           record=("vehicle.x", "vehicle.y", "vehicle.z"), overrides=dict(overrides or {}))
    sim = Simulation(read_system(Path(ssd)), settings)
    result = sim.run()
    header, data = read_csv(result.csv_path)
    columns = [header.index(c) for c in ("vehicle.x", "vehicle.y", "vehicle.z")]
    return data[:, 0], data[:, columns], result


# ---------------------------------------------------------------------------------------------
# The taut-cable snap (issue: coupling that stays right when the cable goes taut)
# ---------------------------------------------------------------------------------------------
#: The snap case: the standard system with a 40 N surge from rest (no ramp), 75 s; the 60 m tether
#: runs out near 57.6 s and the end tension peaks.
SNAP_TABLE = "surge_step.csv"
SNAP_STOP = 75.0
#: The open-loop verification cases (the snap, the accuracy study) keep the vehicle and tether they were
#: measured with: Table A1's 13.5 kg without trim ballast and a sinking 0.10 N/m tether. Flown open loop
#: with the product defaults (the slightly buoyant Fathom tether, the trimmed vehicle) the surging vehicle
#: pitches over at 27 s, before the tether is taut: a piloted vehicle is the answer to that (tethersim
#: study), these cases are about the coupling.
OPEN_LOOP_OVERRIDES = {"cable.wet_weight": 0.10, "vehicle.mass": 13.5}


def snap_problem(models: Path) -> TetheredProblem:
    """The snap as a monolithic problem, read from models/TetheredVehicle.ssd and the snap table."""
    models = Path(models)
    return problem_from_system(models / "TetheredVehicle.ssd", models / "manoeuvres" / SNAP_TABLE, OPEN_LOOP_OVERRIDES)


def end_tension(run: ReferenceRun) -> np.ndarray:
    """(n+1,) [N] |cable force on the vehicle| at the recorded states."""
    return np.linalg.norm(run.cable_force, axis=1)


def on_grid(t: np.ndarray, ref: ReferenceRun) -> np.ndarray:
    """Indices into ref.t of the times t (the reference's grid must contain them)."""
    key = lambda times: np.round(np.asarray(times) / TIME_MATCH).astype(np.int64)  # noqa: E731
    index = {k: i for i, k in enumerate(key(ref.t))}
    return np.array([index[k] for k in key(t)])


def snap_reference(models: Path | None = None, dt: float = 0.01) -> float:
    """The snap's peak end tension [N] in the reference at RK4 step dt (60.0696 N at dt = 0.01 s, 57.61 s)."""
    models = Path(__file__).resolve().parents[1] / "models" if models is None else Path(models)
    return float(end_tension(simulate(snap_problem(models), SNAP_STOP, dt)).max())
