"""Synthetic result files in the master's format, for the replay's tests and benchmark.

A run that no FMU computed, so that tests/test_animate.py and benchmarks/bench_animate.py know what the
replay must show: the vehicle goes north from (5, 0, 30) m at SPEED while it sways, pitches and turns a
little; its cable hangs from the origin as a bulge downstream of the chord to the tether point, with
a tension rising from the top to the vehicle. Written with the master's own CsvRecorder and
write_metadata, so the files are what a run writes (the JSON says "completed").
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tethersim.analysis.animate import DEFAULT_SHAPE_POINTS, rotation
from tethersim.master.results import CsvRecorder, write_metadata

SPEED = 1.0                                # [m/s] north
START = np.array([5.0, 0.0, 30.0])         # [m] NED
TETHER_POINT = np.array([-0.2, 0.0, -0.1])  # [m] body: aft, above the centre
CURRENT = (0.3, 0.0, 0.0)                  # [m/s] NED
SAG = 4.0                                  # [m] the bulge's depth at mid-cable
TOP_TENSION, END_TENSION = 4.0, 20.0       # [N] the range along the cable


def pose_at(t: float) -> np.ndarray:
    """(6,) x y z phi theta psi at t [s]."""
    return np.array([START[0] + SPEED * t, START[1] + 0.5 * np.sin(0.3 * t), START[2] + 0.2 * np.sin(0.2 * t),
                     0.02 * np.sin(t), 0.03 * np.cos(0.5 * t), 0.05 * t])


def write_run(path: Path, duration: float = 20.0, step: float = 0.1, shape_points: int | None = DEFAULT_SHAPE_POINTS,
              cable: bool = True, top_columns: bool = False, vehicle: str = "vehicle", tension: bool = True,
              current_in: str = "parameters") -> Path:
    """Write path (CSV) and its JSON; shape_points None: the cable's force and tension without its shape
    (the runs before the shape outputs); cable False: a vehicle-only run; top_columns: record the cable's
    top_x/y/z; tension False: shape points without their tension; current_in: "parameters", "overrides"
    or None (no current in the JSON)."""
    path = Path(path)
    n = int(round(duration / step)) + 1
    times = np.linspace(0.0, duration, n)
    columns = [f"{vehicle}.{v}" for v in ("x", "y", "z", "phi", "theta", "psi", "tether_x", "tether_y", "tether_z")]
    if cable:
        columns += [f"cable.top_force_{a}" for a in "xyz"] + ["cable.end_tension", "cable.top_tension"]
        if top_columns:
            columns += [f"cable.top_{a}" for a in "xyz"]
        if shape_points:
            for i in range(1, shape_points + 1):
                columns += [f"cable.shape_x_{i}", f"cable.shape_y_{i}", f"cable.shape_z_{i}"]
            if tension:
                columns += [f"cable.shape_tension_{i}" for i in range(1, shape_points + 1)]
    recorder = CsvRecorder(path, columns)
    for t in times:
        pose = pose_at(t)
        tether = pose[:3] + rotation(*pose[3:]) @ TETHER_POINT
        row = [t, *pose, *tether]
        if cable:
            wave = 1.0 + 0.2 * np.sin(0.5 * t)
            row += [-3.0, 0.0, -1.0, END_TENSION * wave, TOP_TENSION * wave]
            if top_columns:
                row += [0.0, 0.0, 0.0]
            if shape_points:
                s = np.linspace(0.0, 1.0, shape_points)[:, None]
                bulge = SAG * np.sin(np.pi * s) * np.array([[0.6, 0.0, 0.8]])
                pts = s * tether + bulge
                row += list(pts.ravel())
                if tension:
                    row += list(wave * (TOP_TENSION + (END_TENSION - TOP_TENSION) * s[:, 0]))
        recorder.write(tuple(row))
    recorder.close()
    meta = {"system": "Synthetic", "parameters": {"cable.top_x": 0.0, "cable.top_y": 0.0, "cable.top_z": 0.0},
            "overrides": {}, "effective_parameters": {}, "step_size": step, "start_time": 0.0,
            "stop_time": duration, "status": "completed", "end_time": duration, "results": path.name}
    if current_in is not None:
        meta[current_in].update({f"current_{a}": v for a, v in zip("xyz", CURRENT)})
    write_metadata(path.with_suffix(".json"), meta)
    return path
