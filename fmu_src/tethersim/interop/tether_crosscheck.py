"""FMI cross-check cases of UnderwaterVehicle and UmbilicalCable, with references from the cores.

Each FMU runs alone with default parameters and the inputs of its ``_in.csv``. The reference comes
from the physics core (tethersim.cores.vehicle, tethersim.cores.cable), not from an FMI run, stepped the way a
co-simulation importer such as fmpy drives the FMU: before each doStep at t_k every input is set to
its table value interpolated linearly at t_k and held over the step; outputs are read after the
step (row t_k+1) and once after initialisation (row t_0).

- UnderwaterVehicle: a 10 s manoeuvre (surge force ramp and reversal, a yaw moment, a constant
  downward cable force, a current of 0.2 m/s north) from rest at the origin.
- UmbilicalCable: the vehicle end moves linearly from (20, 0, 30) m to (35, 0, 38) m in 10 s under
  the top end at the origin. The cable solves in doStep with the inputs of t_k, so the force read at
  t_k+1 is that of the end position at t_k (row t_0: the position at t_0).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .crosscheck import Case, Options, Trajectory, write_case

STOP_TIME = 10.0
STEP_SIZE = 0.05
REL_TOL = 1e-4
HOW = ("Reference from the tethersim physics core, not from an FMI run: before each doStep at t_k "
       "every input is set to its _in.csv value interpolated linearly at t_k and held over the step; "
       "outputs are read after each step and once after initialisation. Default parameters.")

VEHICLE_TABLE_TIMES = (0.0, 2.0, 6.0, 10.0)
VEHICLE_TABLE = {
    "tau_X": (0.0, 30.0, 30.0, -10.0),        # [N] surge ramp, hold, reversal
    "tau_N": (0.0, 0.0, 2.0, 2.0),            # [N m] yaw moment from 2 s
    "cable_force_z": (0.0, 3.0, 3.0, 3.0),    # [N] downward pull at the tether point, NED
    "current_x": (0.2, 0.2, 0.2, 0.2),        # [m/s] current towards north
}
VEHICLE_OUTPUTS = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
                   "tether_x", "tether_y", "tether_z")

CABLE_TABLE_TIMES = (0.0, STOP_TIME)
CABLE_TABLE = {"end_x": (20.0, 35.0), "end_y": (0.0, 0.0), "end_z": (30.0, 38.0)}   # [m] NED
CABLE_OUTPUTS = ("end_force_x", "end_force_y", "end_force_z", "top_force_x", "top_force_y", "top_force_z",
                 "end_tension", "top_tension")


def _grid() -> np.ndarray:
    n = round((STOP_TIME - 0.0) / STEP_SIZE)
    return np.arange(n + 1) * STEP_SIZE


def _inputs(fmu: Path, times, table) -> Trajectory:
    """The table plus every other input of the FMU held at its start value (all inputs listed)."""
    from fmpy import read_model_description

    columns = {}
    for variable in read_model_description(str(fmu)).modelVariables:
        if variable.causality == "input":
            columns[variable.name] = table.get(variable.name, [float(variable.start)] * len(times))
    return Trajectory(np.array(times, dtype=float), columns)


def _at(inputs: Trajectory, name: str, t: float) -> float:
    return float(np.interp(t, inputs.time, inputs.signals[name]))


def vehicle_case(fmu: Path) -> Case:
    """The UnderwaterVehicle case; the reference from tethersim.cores.vehicle with the FMU defaults."""
    from tethersim.cores import vehicle

    inputs = _inputs(fmu, VEHICLE_TABLE_TIMES, VEHICLE_TABLE)
    core = vehicle.Vehicle(vehicle.VehicleParams(), np.zeros(6), np.zeros(6), vehicle.DEFAULT_SUB_STEP)
    grid = _grid()
    rows = [np.concatenate([core.x, core.tether_position()])]
    for k, t in enumerate(grid[:-1]):
        u = {n: _at(inputs, n, t) for n in inputs.signals}
        core.step(t, grid[k + 1] - t,
                  tuple(u[n] for n in ("tau_X", "tau_Y", "tau_Z", "tau_K", "tau_M", "tau_N")),
                  tuple(u[n] for n in ("cable_force_x", "cable_force_y", "cable_force_z")),
                  tuple(u[n] for n in ("current_x", "current_y", "current_z")))
        rows.append(np.concatenate([core.x, core.tether_position()]))
    values = np.array(rows)
    reference = Trajectory(grid, {name: values[:, j] for j, name in enumerate(VEHICLE_OUTPUTS)})
    return Case(Path(fmu), Options(0.0, STOP_TIME, STEP_SIZE, REL_TOL), reference, inputs,
                notes=HOW + "\n\nManoeuvre: from rest at the origin, a surge force ramp, hold and reversal, a yaw "
                      "moment from 2 s, a constant downward cable force of 3 N, a current of 0.2 m/s north.")


def cable_case(fmu: Path) -> Case:
    """The UmbilicalCable case; the reference from tethersim.cores.cable with the FMU defaults."""
    from tethersim.cores import cable

    inputs = _inputs(fmu, CABLE_TABLE_TIMES, CABLE_TABLE)
    solver = cable.CableSolver(cable.CableParams(), cable.SolverSettings())
    grid = _grid()

    def solve(t: float):
        u = {n: _at(inputs, n, t) for n in inputs.signals}
        return solver.solve((u["top_x"], u["top_y"], u["top_z"]), (u["end_x"], u["end_y"], u["end_z"]),
                            current=(u["current_x"], u["current_y"], u["current_z"]), length=u["length"])

    solutions = [solve(grid[0])] + [solve(t) for t in grid[:-1]]  # row k+1: the inputs of t_k
    reference = Trajectory(grid, {
        "end_force_x": [s.end_force[0] for s in solutions], "end_force_y": [s.end_force[1] for s in solutions],
        "end_force_z": [s.end_force[2] for s in solutions], "top_force_x": [s.top_force[0] for s in solutions],
        "top_force_y": [s.top_force[1] for s in solutions], "top_force_z": [s.top_force[2] for s in solutions],
        "end_tension": [s.end_tension for s in solutions], "top_tension": [s.top_tension for s in solutions]})
    return Case(Path(fmu), Options(0.0, STOP_TIME, STEP_SIZE, REL_TOL), reference, inputs,
                notes=HOW + "\n\nMotion: the vehicle end moves linearly from (20, 0, 30) m to (35, 0, 38) m "
                      "(NED) under the top end at the origin. The cable solves in doStep with the inputs of "
                      "t_k, so the force read at t_k+1 is that of the end position at t_k.")


def write_tether_cross_check(root: Path, vehicle_fmu: Path, cable_fmu: Path, tool_version: str) -> list[Path]:
    """Both FMUs in the cross-check layout under root; returns their model folders."""
    return [write_case(root, vehicle_case(vehicle_fmu), tool_version),
            write_case(root, cable_case(cable_fmu), tool_version)]
