"""Benchmark of `tethersim sweep`: the same 16-case sweep on 1 and 2 local workers (and more where the
machine has them) and on a local Dask cluster of two workers (started here), the speed-up as a ratio
measured in one run, and the cost per case beside its run.

    .venv/bin/python benchmarks/bench_sweep.py [--stop-time 30] [--workers 1 2]

Each worker process (locally, and one per thread of a Dask worker) resets its FMU instances between cases.
The cases: models/Hovering.ssd over current_x (4 values) x cable.length (4 values), each a 30 s hover
from rest. FMUs are built into a temporary folder (models/ is not touched).
"""
import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _support import prepare_models  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=30.0)
    parser.add_argument("--workers", type=int, nargs="+", default=sorted({1, 2, os.cpu_count() or 1}))
    parser.add_argument("--no-dask", action="store_true", help="skip the local Dask cluster")
    args = parser.parse_args(argv)
    from tethersim.studies.sweep import SweepSettings, parse_vary, run_sweep

    varies = [parse_vary("current_x=0.1:0.4:4"), parse_vary("cable.length=40:100:4")]
    with tempfile.TemporaryDirectory() as tmp:
        models = prepare_models(Path(tmp) / "models")
        walls = {}
        for n in args.workers:
            result = run_sweep(models / "Hovering.ssd", varies, Path(tmp) / f"w{n}",
                               SweepSettings(stop_time=args.stop_time, workers=n, progress=False))
            runs = [r["wall_time"] for r in result.rows]
            walls[n] = result.wall_time
            per_case = result.wall_time * n / len(runs)
            print(f"{n} worker(s): {len(runs)} cases ({result.failed} failed) in {result.wall_time:.1f} s; "
                  f"per case {per_case:.2f} s of a worker, of which the run itself {sum(runs) / len(runs):.2f} s "
                  f"(the rest: handing the case to a worker, reading the system, resetting the FMUs)")
        base = walls[min(walls)]
        for n, wall in sorted(walls.items()):
            print(f"speed-up with {n} worker(s): {base / wall:.2f}x")
        if not args.no_dask:
            from distributed import LocalCluster

            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
                result = run_sweep(models / "Hovering.ssd", varies, Path(tmp) / "dask",
                                   SweepSettings(stop_time=args.stop_time, scheduler=c.scheduler_address,
                                                 progress=False))
            runs = [r["wall_time"] for r in result.rows]
            walls["dask-2"] = result.wall_time
            print(f"local Dask cluster, 2 workers: {len(runs)} cases ({result.failed} failed) in "
                  f"{result.wall_time:.1f} s, speed-up {base / result.wall_time:.2f}x over 1 local worker; per "
                  f"case {result.wall_time * 2 / len(runs):.2f} s of a worker, the run itself "
                  f"{sum(runs) / len(runs):.2f} s")
        print(json.dumps({"walls": walls}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
