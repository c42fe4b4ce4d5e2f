"""Sweeps: one system run over the product of parameter lists, each failure costing its case alone.

    from tethersim.studies.sweep import parse_vary, run_sweep
    result = run_sweep("models/Hovering.ssd", [parse_vary("current_x=0.1,0.3"), parse_vary("cable.length=40:100:4")],
                       "results/sweep")

The cases are the product of the varied lists; a name is anything `tethersim run --set` takes
(`component.variable` or a system connector). Locally the cases run on `workers` worker processes
(`python -m tethersim.studies.sweep --worker`), one case at a time each; a worker keeps its FMU
instances from case to case and resets them (fmi2Reset, master.InstancePool) instead of
re-instantiating, which gives the same bits as a fresh process. A case whose FMU aborts its worker, or
that hangs past `timeout` (the worker is killed), costs that case alone: its row says failed with the
signal or the timeout, and the next case gets a new worker. A case that fails with an FMU error closes
its instances; the worker's next case instantiates new ones. On a Dask cluster the same: each thread
of a Dask worker keeps a worker process, with the sweep's files unpacked once. Written into the output folder:

    runs/case_<i>.csv, .json          the master's results and metadata of case i
    runs/case_<i>.result.json          what the case's process reported (status, message, wall time,
                                       final values); a case with one is finished (`resume` skips it)
    summary.csv                        one row per case: case, the varied names, status (ok / failed),
                                       message, wall_time, then the final value of every recorded output
                                       as component.variable, numbers written as the result CSVs write
                                       them (%.17g, so that a row round-trips)
    runs/worker_<n>.log                what worker n wrote to stderr (the FMUs' messages, warnings)
    sweep.json                         the system, the varied lists, the settings, the wall time
"""
from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
import select
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Vary", "parse_vary", "cases", "SweepSettings", "SweepResult", "run_sweep", "run_cases",
           "case_csv"]


@dataclass(frozen=True)
class Vary:
    """One varied name and its values."""

    name: str
    values: tuple


def parse_vary(text: str) -> Vary:
    """NAME=V1,V2,... or NAME=START:STOP:N (N values, both ends included); ValueError with the text."""
    name, eq, spec = text.partition("=")
    name = name.strip()
    if not eq or not name or not spec.strip():
        raise ValueError(f"--vary {text!r}: write NAME=V1,V2,... or NAME=START:STOP:N")
    try:
        if ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1 or (n == 1 and start != stop):
                raise ValueError
            values = tuple(start + (stop - start) * i / (n - 1) for i in range(n)) if n > 1 else (start,)
        else:
            values = tuple(float(v) for v in spec.split(","))
    except ValueError:
        raise ValueError(f"--vary {text!r}: write NAME=V1,V2,... or NAME=START:STOP:N (N >= 2 values)") from None
    bad = [v for v in values if not math.isfinite(v)]
    if bad:
        raise ValueError(f"--vary {text!r}: {bad[0]!r} is not a finite number")
    return Vary(name, values)


def cases(varies) -> list[dict]:
    """The product of the varied lists, in order (the last name varies fastest)."""
    names = [v.name for v in varies]
    if len(set(names)) != len(names):
        raise ValueError(f"a name is varied twice: {names}")
    return [dict(zip(names, combo)) for combo in itertools.product(*(v.values for v in varies))]


@dataclass(frozen=True)
class SweepSettings:
    """stop_time, step_size, inputs (time tables; () = none, None = the system's), overrides (fixed over
    every case); workers (default: the cores); timeout [s] per case (None: none); resume: skip the cases
    that already have a result; scheduler: the address of a Dask distributed scheduler to run the cases
    on instead of local processes (needs the optional dask extra); record: the variables each case records
    (None: every output, as `tethersim run`)."""

    stop_time: float | None = None
    step_size: float | None = None
    inputs: tuple | None = None
    overrides: dict = field(default_factory=dict)
    workers: int | None = None
    timeout: float | None = None
    resume: bool = False
    progress: bool | None = None
    scheduler: str | None = None
    record: tuple | None = None


@dataclass(frozen=True)
class SweepResult:
    out_dir: Path
    summary: Path
    rows: list            # one dict per case, as in summary.csv
    failed: int
    wall_time: float


def _case_name(index: int) -> str:
    return f"case_{index:04d}"


def case_csv(out_dir, index: int) -> Path:
    """The results CSV of case `index` of a sweep written into out_dir."""
    return Path(out_dir) / "runs" / f"{_case_name(index)}.csv"


def _result_path(out: Path, index: int) -> Path:
    return Path(out) / "runs" / f"{_case_name(index)}.result.json"


def _failed(message: str, wall: float | None) -> dict:
    """The result record of a case that failed without a run to report it."""
    return {"status": "failed", "message": message, "wall_time": wall, "final": {}}


def _timed_out(timeout: float) -> str:
    return f"timeout: still running after {timeout:g} s, killed"


def _no_result(code: int, stderr: str | None) -> str:
    """Why a case's process that ended (exit status `code`) left no result: the signal or the status, and
    the last line it wrote to stderr."""
    why = f"the case's process died: {_signal_name(-code)}" if code < 0 else \
        f"the case's process exited with status {code} without a result"
    tail = (stderr or "").strip().splitlines()
    return why + (f" ({tail[-1][:200]})" if tail else "")


def _worker_failure(ended, timeout: float | None, worker) -> str:
    """Why a case handed to `worker` left no result: `ended` as _Worker.run gives it ("timeout", the exit
    status of the process that ended, or None when the worker answered all the same)."""
    if ended == "timeout":
        return _timed_out(timeout)
    if ended is None:
        return "the worker answered without writing the case's result"
    return _no_result(ended, worker.log_tail())


def _signal_name(code: int) -> str:
    try:
        return signal.Signals(code).name
    except ValueError:
        return f"signal {code}"


def run_sweep(system, varies, out_dir, settings: SweepSettings = SweepSettings()) -> SweepResult:
    """Run every case of the product of `varies` (module docstring); raises MasterError for a bad system
    file or name (checked in this process before any case starts), ValueError for bad varied lists."""
    return run_cases(system, cases(varies), out_dir, settings, {v.name: list(v.values) for v in varies})


def run_cases(system, case_list, out_dir, settings: SweepSettings = SweepSettings(), vary=None) -> SweepResult:
    """Run the given cases ({name: value} each, the same names in every case) as run_sweep does; `vary`
    is only recorded in sweep.json. The studies run their runs through it (tethersim.studies.hover)."""
    from ..master import ConfigurationError, RunSettings, Simulation, read_system

    wall0 = time.perf_counter()
    system_path = Path(system)
    out = Path(out_dir)
    all_cases = [dict(c) for c in case_list]
    if not all_cases:
        raise ConfigurationError("the sweep has no case")
    names = list(all_cases[0])
    workers = settings.workers or os.cpu_count() or 1
    if workers < 1:
        raise ConfigurationError(f"workers must be >= 1, got {workers}")
    if settings.timeout is not None and not settings.timeout > 0:
        raise ConfigurationError(f"timeout must be > 0, got {settings.timeout}")
    # every name must exist and be settable: the master checks the overrides when it sets a run up
    Simulation(read_system(system_path), RunSettings(overrides={**settings.overrides, **all_cases[0]},
                                                     inputs=settings.inputs, record=settings.record))
    (out / "runs").mkdir(parents=True, exist_ok=True)
    spec = {"system": str(system_path.resolve()), "stop_time": settings.stop_time, "step_size": settings.step_size,
            "inputs": None if settings.inputs is None else [str(Path(p).resolve()) for p in settings.inputs],
            "overrides": settings.overrides, "record": None if settings.record is None else list(settings.record)}
    todo = [i for i in range(len(all_cases))
            if not (settings.resume and _result_path(out, i).is_file())]
    progress = sys.stderr.isatty() if settings.progress is None else settings.progress
    if settings.scheduler is not None:
        _run_on_dask(settings, spec, all_cases, todo, out, progress, wall0)
    else:
        _run_locally(settings, spec, all_cases, todo, out, progress, wall0, workers)
    rows = _summary_rows(out, all_cases, names)
    summary = out / "summary.csv"
    _write_summary(summary, rows, names)
    wall = time.perf_counter() - wall0
    failed = sum(1 for r in rows if r["status"] != "ok")
    (out / "sweep.json").write_text(json.dumps({
        "system": str(system_path), "vary": vary, "cases": len(all_cases),
        "ran": len(todo), "failed": failed, "workers": workers, "timeout": settings.timeout,
        "scheduler": settings.scheduler, **spec, "wall_time": wall}, indent=2) + "\n")
    return SweepResult(out, summary, rows, failed, wall)


def _tick(progress: bool, done: int, total: int, wall0: float) -> None:
    if progress:
        eta = (time.perf_counter() - wall0) / done * (total - done)
        print(f"\rsweep: {done}/{total} cases, ETA {eta:.0f} s ", end="" if done < total else "\n",
              file=sys.stderr, flush=True)


def _run_locally(settings, spec, all_cases, todo, out, progress, wall0, workers) -> None:
    """The cases on `workers` worker processes, one case at a time each (see the module docstring)."""
    queue = list(todo)
    lock = threading.Lock()
    done = [0]

    def next_case():
        with lock:
            return queue.pop(0) if queue else None

    def slot(number: int) -> None:
        worker = None
        try:
            while (i := next_case()) is not None:
                if worker is None:
                    worker = _Worker(out / "runs" / f"worker_{number}.log")
                case_spec = {**spec, "index": i, "values": all_cases[i], "out": str(out.resolve())}
                ended, elapsed = worker.run(case_spec, settings.timeout)
                if ended is not None:           # the process died or was killed: the next case gets a new one
                    if not _result_path(out, i).is_file():
                        _write_result(out, i, _failed(_worker_failure(ended, settings.timeout, worker), elapsed))
                    worker = None
                with lock:
                    done[0] += 1
                    _tick(progress, done[0], len(todo), wall0)
        finally:
            if worker is not None:
                worker.stop()

    threads = [threading.Thread(target=slot, args=(n,), daemon=True) for n in range(min(workers, len(todo)))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()


class _Worker:
    """A worker process (`python -m tethersim.studies.sweep --worker`): it reads one case per line on its
    stdin, runs it with the FMU instances of its earlier cases (master.InstancePool: reset, not
    re-instantiated), writes the case's result file and answers one line. Its stderr goes to a log file,
    so that FMU messages never fill a pipe."""

    def __init__(self, log: Path):
        self.log = log
        self._log_file = open(log, "ab")
        self.proc = subprocess.Popen([sys.executable, "-m", "tethersim.studies.sweep", "--worker"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._log_file)

    def run(self, case_spec: dict, timeout: float | None):
        """Run one case: (None, wall time) when the worker answered, else (the exit status, or "timeout"
        after killing it, and the wall time)."""
        start = time.perf_counter()
        try:
            self.proc.stdin.write((json.dumps(case_spec) + "\n").encode())
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            return self._ended(start)
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        if not ready:
            self.proc.kill()
            return "timeout", self._ended(start)[1]
        if not self.proc.stdout.readline():   # end of file: the process died during the case
            return self._ended(start)
        return None, time.perf_counter() - start

    def _ended(self, start: float):
        code = self.proc.wait()
        self._close_files()
        return code, time.perf_counter() - start

    def log_tail(self) -> str:
        try:
            return self.log.read_text(errors="replace")[-4000:]
        except OSError:
            return ""

    def _close_files(self) -> None:
        for f in (self.proc.stdin, self.proc.stdout):
            try:
                f.close()
            except OSError:
                pass
        self._log_file.close()

    def stop(self) -> None:
        """End the worker: end of input, then it frees its instances and exits."""
        try:
            self.proc.stdin.close()
            self.proc.wait(timeout=60)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()
            self.proc.wait()
        self._close_files()


def _bundle(spec: dict) -> dict:
    """The files a case needs: the system, the parameter sets, FMUs and tables in its folder (and below),
    the FMUs its components name wherever they are, and the input tables given; stored by path relative
    to their common folder, so that the system's relative references hold where they are unpacked."""
    from ..master import read_system

    system = Path(spec["system"]).resolve()
    folder = system.parent
    paths = {system}
    for pattern in ("*.ssd", "*.ssp", "*.ssv", "*.fmu", "**/*.csv"):
        paths |= {p.resolve() for p in folder.glob(pattern)
                  if p.is_file() and "runs" not in p.relative_to(folder).parts[:-1]}
    paths |= {Path(c.source).resolve() for c in read_system(system).components.values()}
    inputs = [Path(t).resolve() for t in spec["inputs"] or ()]
    paths |= set(inputs)
    common = Path(os.path.commonpath([str(p.parent) for p in paths]))
    files = {str(p.relative_to(common)): p.read_bytes() for p in sorted(paths) if p.is_file()}
    digest = hashlib.sha256()
    for name, data in sorted(files.items()):
        digest.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return {"files": files, "key": digest.hexdigest(),
            "system": str(system.relative_to(common)),
            "inputs": None if spec["inputs"] is None else [str(p.relative_to(common)) for p in inputs]}


#: On a Dask worker, per task thread (by thread id): (the bundle's key, the folder it is unpacked in, the
#: _Worker running its cases or None), so that a worker thread unpacks a sweep's files once and keeps one
#: worker process, with its FMU instances, from case to case; _dask_release ends them with the sweep.
_ON_DASK: dict[int, tuple] = {}
_ON_DASK_LOCK = threading.Lock()


def _dask_state(bundle: dict):
    import atexit
    import shutil
    import tempfile

    with _ON_DASK_LOCK:
        state = _ON_DASK.get(threading.get_ident())
    if state is not None and state[0] == bundle["key"]:
        return state
    if state is not None:       # another sweep's files: end its worker, drop its folder
        _end_dask_state(state)
    folder = Path(tempfile.mkdtemp(prefix="tethersim_sweep_"))
    atexit.register(shutil.rmtree, folder, True)
    for name, data in bundle["files"].items():
        (folder / "files" / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / "files" / name).write_bytes(data)
    (folder / "out" / "runs").mkdir(parents=True)
    state = (bundle["key"], folder, None)
    with _ON_DASK_LOCK:
        _ON_DASK[threading.get_ident()] = state
    return state


def _end_dask_state(state: tuple) -> None:
    """Stop a Dask thread's worker process (its FMU instances are freed) and remove its folder."""
    import shutil

    _, folder, worker = state
    if worker is not None:
        worker.stop()
    shutil.rmtree(folder, ignore_errors=True)


def _dask_release(key: str) -> int:
    """On a Dask worker, when the sweep of bundle `key` has ended: end its threads' states
    (_end_dask_state). Returns how many were released."""
    with _ON_DASK_LOCK:
        mine = {ident: state for ident, state in _ON_DASK.items() if state[0] == key}
        for ident in mine:
            del _ON_DASK[ident]
    for state in mine.values():
        _end_dask_state(state)
    return len(mine)


def _dask_case(bundle: dict, spec: dict, timeout: float | None) -> dict:
    """On a Dask worker: run the case on this thread's worker process (as locally: its FMU instances reset
    between cases; an abort or a hang costs the case and the next gets a new process), with the sweep's
    files unpacked once; return its record, CSV and JSON as data."""
    key, folder, worker = _dask_state(bundle)
    root, root_out = folder / "files", folder / "out"
    local = dict(spec, system=str(root / bundle["system"]), out=str(root_out),
                 inputs=None if bundle["inputs"] is None else [str(root / t) for t in bundle["inputs"]])
    result_path = _result_path(root_out, spec["index"])
    if worker is None:
        worker = _Worker(root_out / "runs" / "worker.log")
    ended, elapsed = worker.run(local, timeout)
    if ended is None and result_path.is_file():
        record = json.loads(result_path.read_text())
    else:
        record = _failed(_worker_failure(ended, timeout, worker), elapsed)
        if ended is not None:
            worker = None
    with _ON_DASK_LOCK:
        _ON_DASK[threading.get_ident()] = (key, folder, worker)
    files = {}
    for path in result_path.parent.glob(f"{_case_name(spec['index'])}.*"):
        if path != result_path:
            files[path.name] = path.read_bytes()
        path.unlink()
    return {"record": record, "files": files}


def _run_on_dask(settings, spec, all_cases, todo, out, progress, wall0) -> None:
    """The cases as tasks on a Dask distributed scheduler: the system's files go to the workers once, each
    case's results come back as data (the workers need the package installed, no shared disk)."""
    from ..master import ConfigurationError

    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ConfigurationError("--scheduler needs Dask: pip install 'tethersim[dask]' (dask[distributed])") from None
    try:
        client = Client(settings.scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise ConfigurationError(f"cannot reach the Dask scheduler {settings.scheduler}: {exc}") from None
    packed = _bundle(spec)
    try:
        bundle = client.scatter(packed, broadcast=True)
        futures = {client.submit(_dask_case, bundle, {**spec, "index": i, "values": all_cases[i],
                                                      "out": str(out.resolve())},
                                 settings.timeout, pure=False, key=f"tethersim-case-{i}-{time.time_ns()}"): i
                   for i in todo}
        done = 0
        for future in as_completed(futures):
            i = futures[future]
            answer = future.result()
            for name, data in answer["files"].items():
                (out / "runs" / name).write_bytes(data)
            _write_result(out, i, answer["record"])
            done += 1
            _tick(progress, done, len(todo), wall0)
    finally:
        try:   # the workers' processes and folders of this sweep end with it
            client.run(_dask_release, packed["key"])
        except Exception:   # noqa: BLE001 - a lost worker takes its own with it; atexit removes the rest
            pass
        client.close()


def _write_result(out: Path, index: int, record: dict) -> None:
    _result_path(out, index).write_text(json.dumps(record) + "\n")


def _summary_rows(out: Path, all_cases: list, names: list) -> list:
    rows = []
    for i, values in enumerate(all_cases):
        path = _result_path(out, i)
        result = json.loads(path.read_text()) if path.is_file() else _failed("not run", None)
        rows.append({"case": i, **values, "status": result["status"], "message": result["message"],
                     "wall_time": result["wall_time"], **result["final"]})
    return rows


def _number(value) -> str:
    return "" if value is None else ("%.17g" % value if isinstance(value, float) else str(value))


def _write_summary(path: Path, rows: list, names: list) -> None:
    fixed = ["case", *names, "status", "message", "wall_time"]
    outputs = sorted({k for r in rows for k in r} - set(fixed))
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(fixed + outputs)
        for r in rows:
            writer.writerow([_number(r.get(c)) for c in fixed + outputs])


def _run_case(spec: dict, pool=None) -> int:
    """One case through the master (with the FMU instances of `pool`, an InstancePool, where given); writes
    its result JSON (also for a failed run)."""
    from ..master import MasterError, RunSettings, Simulation, read_system

    out, index = Path(spec["out"]), spec["index"]
    csv_path = case_csv(out, index)
    start = time.perf_counter()
    settings = RunSettings(stop_time=spec["stop_time"], step_size=spec["step_size"], output=csv_path,
                           inputs=None if spec["inputs"] is None else tuple(Path(p) for p in spec["inputs"]),
                           overrides={**spec["overrides"], **spec["values"]}, progress=False,
                           record=None if spec.get("record") is None else tuple(spec["record"]))
    try:
        reused = pool.taken if pool is not None else 0
        result = Simulation(read_system(Path(spec["system"])), settings, pool=pool).run()
        record = {"status": "ok", "message": "", "wall_time": result.wall_time,
                  "final": {k: float(v) for k, v in result.final_values.items()},
                  "instances_reused": (pool.taken - reused) if pool is not None else 0}
    except MasterError as exc:
        record = _failed(str(exc).splitlines()[0], time.perf_counter() - start)
    _write_result(out, index, record)
    return 0


def _serve() -> int:
    """The worker process: one case per line of stdin, one line on stdout when its result is written; the
    FMU instances stay from case to case (InstancePool). Ends at the end of its input."""
    from ..master import InstancePool

    answers = os.fdopen(os.dup(1), "w")   # the protocol's own channel; whatever an FMU prints goes to stderr
    os.dup2(2, 1)
    with InstancePool() as pool:
        for line in sys.stdin:
            if line.strip():
                _run_case(json.loads(line), pool)
                answers.write("done\n")
                answers.flush()
    return 0


if __name__ == "__main__":   # a worker (run_sweep starts it) or one case's process (a Dask task)
    if len(sys.argv) == 2 and sys.argv[1] == "--worker":
        raise SystemExit(_serve())
    if len(sys.argv) == 3 and sys.argv[1] == "--case":
        raise SystemExit(_run_case(json.loads(sys.argv[2])))
    raise SystemExit("usage: python -m tethersim.studies.sweep --worker | --case SPEC (started by tethersim sweep)")
