"""A vehicle docked at the cable's top: the main job's system holding station there, current by current.

    .venv/bin/python benchmarks/bench_docked.py                  60 s runs, currents 0.1 - 0.8 m/s (about 5 min)
    .venv/bin/python benchmarks/bench_docked.py --stop-time 20   shorter runs

Models/Hovering.ssd (the autopilot and the quasi-static cable) with the vehicle's origin 5 cm below the top and its
setpoint there: the tether point, 0.2 m aft of and 5 cm above the origin, starts 0.206 m (3.4e-3 L) from the top,
where the cable is a hairpin folded in half. For each current along +x, with the default relative drag and with
cable.relative_drag = 0, it prints how the run ended (its final time, or the time and first words of the error) and
the largest distance of the vehicle from its setpoint. Everything is built into a temporary folder.
"""

import argparse
import contextlib
import io
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _support import prepare_models  # noqa: E402

from tethersim import cli  # noqa: E402
from tethersim.master.results import read_csv  # noqa: E402

CURRENTS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8)


def run(models: Path, folder: Path, current: float, relative_drag: int, stop_time: float):
    """(exit code, last time [s], largest distance from the setpoint [m]) of one docked hover."""
    out = folder / f"docked_{relative_drag}_{current}.csv"
    with contextlib.redirect_stdout(io.StringIO()):   # the CLI's summary lines
        code = cli.main(["run", str(models / "Hovering.ssd"), "--set", "vehicle.z0=0.05", "--set",
                         "controller.z_ref=0.05",
                         "--set", f"current_x={current}", "--set", f"cable.relative_drag={relative_drag}",
                         "--stop-time", str(stop_time), "-o", str(out), "--progress", "off"])
    if not out.exists():
        return code, 0.0, float("nan")
    header, data = read_csv(out)
    if len(data) == 0:
        return code, 0.0, float("nan")
    col = {name: i for i, name in enumerate(header)}
    offset = np.hypot(np.hypot(data[:, col["vehicle.x"]], data[:, col["vehicle.y"]]), data[:, col["vehicle.z"]] - 0.05)
    return code, float(data[-1, 0]), float(offset.max())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=60.0)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        models = prepare_models(folder / "models")
        print(f"docked at the top, Hovering.ssd, {args.stop_time:g} s per run")
        for relative_drag in (1, 0):
            ran = 0
            for current in CURRENTS:
                code, last, offset = run(models, folder, current, relative_drag, args.stop_time)
                ran += code == 0
                ending = "ran through" if code == 0 else f"stopped at t = {last:.1f} s (exit {code})"
                print(f"  relative_drag {relative_drag}, current {current:.1f} m/s: {ending}; largest distance from "
                      f"the setpoint {offset:.3f} m")
            print(f"  relative_drag {relative_drag}: {ran}/{len(CURRENTS)} ran through")


if __name__ == "__main__":
    main()
