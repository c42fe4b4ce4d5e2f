"""Benchmark of `tethersim animate`: the size of the replay page and the time to write it (and the GIF)
for a 600 s run at the master's default step, 0.05 s (12,001 rows), with a 20-point cable shape.

    .venv/bin/python benchmarks/bench_animate.py [--duration 600] [--step 0.05] [--every 1 4 20] [--no-gif]

The run is synthetic (tests/synthetic_runs.py: the vehicle going north at 1 m/s while it sways, pitches
and turns, its cable's 20 points and tensions, in the master's CSV format, about 100 columns), so that the
figures do not wait for the cable FMU's shape outputs; what the replay costs depends on the rows and
columns, not on who computed them. Printed: the CSV's size, the time to read it, the page's size and
writing time per --every, the same as rounded JSON would be (what the compact code saves), and the GIF's
frames, size and time.
"""
import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))          # the synthetic run lives with the tests
from synthetic_runs import write_run  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="[s] simulated time")
    parser.add_argument("--step", type=float, default=0.05, help="[s] the step (the master's default 0.05)")
    parser.add_argument("--points", type=int, default=20, help="cable shape points")
    parser.add_argument("--every", type=int, nargs="+", default=[1, 4, 20], help="decimations of the page")
    parser.add_argument("--no-gif", action="store_true")
    args = parser.parse_args(argv)
    from tethersim.analysis import animate

    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        csv_path = write_run(Path(tmp) / "run.csv", duration=args.duration, step=args.step, shape_points=args.points)
        made = time.perf_counter() - t0
        t0 = time.perf_counter()
        table = animate.load_results(csv_path)
        read = time.perf_counter() - t0
        rows, columns = table.data.shape
        print(f"synthetic run: {args.duration:g} s at {args.step:g} s, {rows} rows x {columns} columns, "
              f"CSV {csv_path.stat().st_size / 1e6:.1f} MB (written in {made:.1f} s); reading it: {read:.2f} s")
        figures.update(rows=rows, columns=columns, csv_mb=csv_path.stat().st_size / 1e6, read_s=read)
        for every in args.every:
            t0 = time.perf_counter()
            html = animate.write_html(table, Path(tmp) / f"every{every}.html", every=every)
            wall = time.perf_counter() - t0
            replay = animate.read_replay(table, every)
            rounded = len(json.dumps(_rounded(replay), separators=(",", ":")))
            size = html.stat().st_size
            print(f"page, every {every}: {replay.frames} frames, {size / 1e6:.2f} MB ({size / replay.frames:.0f} B a "
                  f"frame), written in {wall:.2f} s from the table read (+{read:.2f} s to read it); the same data "
                  f"as rounded JSON: {rounded / 1e6:.2f} MB")
            figures[f"html_every{every}"] = {"frames": replay.frames, "mb": size / 1e6, "write_s": wall,
                                             "rounded_json_mb": rounded / 1e6}
        t0 = time.perf_counter()
        animate.write_html(csv_path, Path(tmp) / "cold.html")
        cold = time.perf_counter() - t0
        print(f"page from the CSV file, every 1 (what `tethersim animate RUN.csv` costs): {cold:.2f} s")
        figures["html_from_file_s"] = cold
        if not args.no_gif:
            t0 = time.perf_counter()
            gif = animate.write_gif(table, Path(tmp) / "run.gif")
            wall = time.perf_counter() - t0
            from PIL import Image

            with Image.open(gif) as im:
                frames, size = im.n_frames, im.size
            print(f"GIF (defaults): {frames} frames of {size[0]} x {size[1]} px, "
                  f"{gif.stat().st_size / 1e6:.2f} MB, written in {wall:.1f} s ({1e3 * wall / frames:.0f} ms a frame)")
            figures["gif"] = {"frames": frames, "mb": gif.stat().st_size / 1e6, "write_s": wall}
    print(json.dumps(figures))
    return 0


def _rounded(replay):
    """The replay's numbers as a JSON page would hold them, rounded to the same quanta (for the comparison)."""
    import numpy as np

    q = __import__("tethersim.analysis.animate", fromlist=["QUANTA"]).QUANTA

    def r(a, quantum):
        digits = max(0, int(round(-np.log10(quantum))))
        return np.round(np.asarray(a, float), digits).tolist()

    out = {"t": r(replay.time, q["time"]), "p": r(replay.pose[:, :3], q["pose"]), "a": r(replay.pose[:, 3:], q["angle"])}
    for c in replay.cables:
        if c.points is not None:
            out[c.component] = r(c.points, q["shape"])
            if c.tension is not None:
                out[c.component + "_t"] = r(c.tension, q["tension"])
    return out


if __name__ == "__main__":
    sys.exit(main())
