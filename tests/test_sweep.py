"""Sweeps (tethersim.studies.sweep, `tethersim sweep`): the cases, the summary, resume, and isolation: a case
whose FMU aborts the process or hangs costs that case alone (mock FMU TsMockFail, modes 5 and 6)."""
from __future__ import annotations

import csv
import json
import time

import pytest
from mock_fmus.build import build_mocks_once
from mock_fmus.systems import make_system

from tethersim import cli
from tethersim.studies import sweep
from tethersim.master.results import read_csv

pytestmark = pytest.mark.integration


def test_vary_lists_and_their_product():
    assert sweep.parse_vary("cable.length=40,60").values == (40.0, 60.0)
    assert sweep.parse_vary("current_x=0:1:5").values == (0.0, 0.25, 0.5, 0.75, 1.0)
    combos = sweep.cases([sweep.parse_vary("a.x=1,2"), sweep.parse_vary("b.y=3:4:2")])
    assert combos == [{"a.x": 1.0, "b.y": 3.0}, {"a.x": 1.0, "b.y": 4.0}, {"a.x": 2.0, "b.y": 3.0},
                      {"a.x": 2.0, "b.y": 4.0}]
    for bad in ("a.x", "a.x=", "a.x=1:2", "a.x=1:2:0", "a.x=one", "a.x=1,nan"):
        with pytest.raises(ValueError, match="--vary"):
            sweep.parse_vary(bad)
    with pytest.raises(ValueError, match="twice"):
        sweep.cases([sweep.parse_vary("a.x=1"), sweep.parse_vary("a.x=2")])


@pytest.fixture(scope="module")
def fault_system(tmp_path_factory):
    mocks = build_mocks_once(tmp_path_factory.mktemp("mocks"))
    return make_system(tmp_path_factory.mktemp("sys") / "Fault.ssd", {"f": mocks["TsMockFail"]},
                       parameters={"f.fail_time": 0.5}, stop_time=1.0, step_size=0.1)


def summary(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_an_aborting_and_a_hanging_case_cost_only_themselves(fault_system, tmp_path, capsys):
    """Six cases, one aborting its process, one hanging: four ok rows, two failed rows with the cause, a
    non-zero exit, and the wall time bounded by the per-case timeout (the hang is the longest case)."""
    out = tmp_path / "sweep"
    start = time.perf_counter()
    code = cli.main(["sweep", str(fault_system), "--vary", "f.mode=0,5,6,0,3,0", "--timeout", "8",
                     "--workers", "2", "-o", str(out)])
    wall = time.perf_counter() - start
    assert code == cli.EXIT_FMU                                     # some failed
    assert wall < 8 + 20                                           # the timeout and the other five cases
    rows = summary(out / "summary.csv")
    assert [r["status"] for r in rows] == ["ok", "failed", "failed", "ok", "ok", "ok"]
    assert "SIGABRT" in rows[1]["message"] and "died" in rows[1]["message"]
    assert rows[2]["message"].startswith("timeout") and "8 s" in rows[2]["message"]
    # the cases after the failures ran in fresh processes and finished
    assert float(rows[3]["f.y"]) == pytest.approx(1.0)
    # the summary's numbers are the result files' last rows, to the last bit
    header, data = read_csv(out / "runs" / "case_0000.csv")
    assert float(rows[0]["f.y"]) == data[-1, header.index("f.y")]
    printed = capsys.readouterr().out
    assert "6 cases, 4 ok, 2 failed" in printed and "case 1:" in printed


def test_resume_runs_only_the_cases_without_a_result(fault_system, tmp_path):
    out = tmp_path / "sweep"
    varies = [sweep.parse_vary("f.fail_time=2,3,4")]
    first = sweep.run_sweep(fault_system, varies, out, sweep.SweepSettings(workers=2))
    assert first.failed == 0 and len(first.rows) == 3
    kept = (out / "runs" / "case_0000.result.json").stat().st_mtime_ns
    (out / "runs" / "case_0001.result.json").unlink()              # as if the sweep was killed there
    again = sweep.run_sweep(fault_system, varies, out, sweep.SweepSettings(workers=2, resume=True))
    assert json.loads((out / "sweep.json").read_text())["ran"] == 1
    assert (out / "runs" / "case_0000.result.json").stat().st_mtime_ns == kept
    assert [r["status"] for r in again.rows] == ["ok", "ok", "ok"]


def test_the_progress_line_counts_the_cases_and_gives_an_eta(fault_system, tmp_path, capsys):
    """On a terminal (progress=True) one line, rewritten in place: n/total cases and the ETA, ending at the
    total with a newline; off a terminal (the default when stderr is not a tty) nothing."""
    varies = [sweep.parse_vary("f.fail_time=2,3,4")]
    sweep.run_sweep(fault_system, varies, tmp_path / "on", sweep.SweepSettings(workers=1, progress=True))
    err = capsys.readouterr().err
    ticks = [t for t in err.split("\r") if t.startswith("sweep:")]
    assert [t.split()[1] for t in ticks] == ["1/3", "2/3", "3/3"]
    assert all("cases, ETA" in t and t.rstrip().endswith(" s") for t in ticks) and err.endswith("\n")
    assert ticks[-1].startswith("sweep: 3/3 cases, ETA 0 s")
    sweep.run_sweep(fault_system, varies, tmp_path / "off", sweep.SweepSettings(workers=1))
    assert "sweep:" not in capsys.readouterr().err


def test_a_failing_case_is_a_row_with_the_masters_one_line(fault_system, tmp_path):
    result = sweep.run_sweep(fault_system, [sweep.parse_vary("f.mode=1")], tmp_path / "s")
    (row,) = result.rows
    assert row["status"] == "failed" and "Discard" in row["message"] and "\n" not in row["message"]


@pytest.mark.parametrize("argv, message", [
    (["--vary", "f.mode"], "--vary"),
    (["--vary", "f.mode=1", "--workers", "0"], "--workers must be >= 1"),
])
def test_command_line_mistakes_give_one_line(fault_system, argv, message, capsys):
    assert cli.main(["sweep", str(fault_system), *argv]) == cli.EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_an_unknown_name_is_refused_before_any_case_runs(fault_system, tmp_path, capsys):
    assert cli.main(["sweep", str(fault_system), "--vary", "f.nothing=1,2", "-o", str(tmp_path / "s")]) == 1
    assert "f.nothing" in capsys.readouterr().err
    assert not (tmp_path / "s" / "runs").exists()


# -- the real system ---------------------------------------------------------------------------------
from test_master_system import models  # noqa: E402,F401  (fixture: the systems with FMUs built into a tmp folder)


def test_a_case_is_the_single_run_of_its_values_bit_for_bit_and_a_bad_case_is_a_row(models, tmp_path):
    out = tmp_path / "sweep"
    code = cli.main(["sweep", str(models / "Hovering.ssd"), "--vary", "cable.diameter=0.0076,-1", "--vary",
                     "current_x=0.2", "--stop-time", "3", "-o", str(out)])
    assert code == cli.EXIT_FMU
    rows = summary(out / "summary.csv")
    assert [r["status"] for r in rows] == ["ok", "failed"] and "diameter" in rows[1]["message"]
    single = tmp_path / "single.csv"
    assert cli.main(["run", str(models / "Hovering.ssd"), "--set", "cable.diameter=0.0076", "--set",
                     "current_x=0.2", "--stop-time", "3", "--progress", "off", "-o", str(single)]) == 0
    h1, d1 = read_csv(out / "runs" / "case_0000.csv")
    h2, d2 = read_csv(single)
    assert h1 == h2 and (d1 == d2).all()
    assert float(rows[0]["vehicle.x"]) == d2[-1, h2.index("vehicle.x")]


def test_record_chooses_what_every_case_records(models, tmp_path):
    out = tmp_path / "sweep"
    assert cli.main(["sweep", str(models / "Hovering.ssd"), "--vary", "cable.length=50,60", "--stop-time", "1",
                     "--record", "vehicle.x", "cable.end_tension", "-o", str(out)]) == cli.EXIT_OK
    for k in range(2):
        assert read_csv(out / "runs" / f"case_000{k}.csv")[0] == ["time", "vehicle.x", "cable.end_tension"]
    assert {"vehicle.x", "cable.end_tension"} <= set(summary(out / "summary.csv")[0])
    assert "cable.shape_x_1" not in summary(out / "summary.csv")[0]


# -- on a Dask cluster -------------------------------------------------------------------------------
needs_dask = pytest.mark.skipif(__import__("importlib").util.find_spec("distributed") is None,
                                reason="the Dask scheduler needs the package distributed")


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        yield c


@needs_dask
def test_on_a_dask_cluster_the_same_rows_and_the_faults_isolated(fault_system, cluster, tmp_path):
    varies = [sweep.parse_vary("f.mode=0,5,6,3")]
    local = sweep.run_sweep(fault_system, varies, tmp_path / "local", sweep.SweepSettings(timeout=8))
    remote = sweep.run_sweep(fault_system, varies, tmp_path / "dask",
                             sweep.SweepSettings(timeout=8, scheduler=cluster.scheduler_address))
    assert [r["status"] for r in remote.rows] == ["ok", "failed", "failed", "ok"]
    assert "SIGABRT" in remote.rows[1]["message"] and remote.rows[2]["message"].startswith("timeout")
    for a, b in zip(local.rows, remote.rows):
        if a["status"] == "ok":
            assert {k: v for k, v in a.items() if k != "wall_time"} == {k: v for k, v in b.items() if k != "wall_time"}
    assert (tmp_path / "dask" / "runs" / "case_0000.csv").is_file()     # the results came back as data


@needs_dask
def test_on_a_dask_cluster_the_real_system_is_bit_for_bit_the_local_run(models, cluster, tmp_path):
    """Four cases on two Dask workers: some run on FMU instances reset after an earlier case, and every
    case is the local run to the last bit."""
    varies = [sweep.parse_vary("current_x=0.1,0.3,0.2,0.4")]
    settings = dict(stop_time=2.0)
    local = sweep.run_sweep(models / "Hovering.ssd", varies, tmp_path / "local",
                            sweep.SweepSettings(**settings, workers=1))
    remote = sweep.run_sweep(models / "Hovering.ssd", varies, tmp_path / "dask",
                             sweep.SweepSettings(**settings, scheduler=cluster.scheduler_address))
    for i in range(4):
        h1, d1 = read_csv(tmp_path / "local" / "runs" / f"case_{i:04d}.csv")
        h2, d2 = read_csv(tmp_path / "dask" / "runs" / f"case_{i:04d}.csv")
        assert h1 == h2 and (d1 == d2).all()
    assert local.failed == remote.failed == 0
    reused = [json.loads((tmp_path / "dask" / "runs" / f"case_{i:04d}.result.json").read_text())["instances_reused"]
              for i in range(4)]
    assert sum(reused) >= 3, reused        # at least one case on a Dask worker ran on reset instances
    # the sweep's worker processes and folders on the Dask workers ended with it
    with __import__("distributed").Client(cluster.scheduler_address) as client:
        assert set(client.run(lambda: len(sweep._ON_DASK)).values()) == {0}


def test_an_unreachable_scheduler_is_one_line(fault_system, tmp_path, capsys):
    if __import__("importlib").util.find_spec("distributed") is None:
        pytest.skip("needs distributed")
    code = cli.main(["sweep", str(fault_system), "--vary", "f.mode=0", "--scheduler", "tcp://127.0.0.1:9",
                     "-o", str(tmp_path / "s")])
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert "cannot reach the Dask scheduler tcp://127.0.0.1:9" in err[-1]


def test_a_worker_reuses_its_fmu_instances_and_a_reused_case_is_the_single_run_bit_for_bit(models, tmp_path):
    """One worker runs four cases: new instances, a refused parameter (the run closes its instances), new
    instances again, then the same instances reset (fmi2Reset) for a case with another diameter. Every
    case equals its single run, the reset one included."""
    out = tmp_path / "sweep"
    code = cli.main(["sweep", str(models / "Hovering.ssd"), "--vary", "cable.diameter=0.0076,-1,0.0076,0.009",
                     "--stop-time", "2", "--workers", "1", "-o", str(out)])
    assert code == cli.EXIT_FMU
    rows = summary(out / "summary.csv")
    assert [r["status"] for r in rows] == ["ok", "failed", "ok", "ok"]
    reused = [json.loads((out / "runs" / f"case_{i:04d}.result.json").read_text()).get("instances_reused")
              for i in range(4)]
    assert reused[0] == 0 and reused[2] == 0 and reused[3] == 3      # vehicle, cable, controller reset
    single = tmp_path / "single.csv"
    assert cli.main(["run", str(models / "Hovering.ssd"), "--set", "cable.diameter=0.009", "--stop-time", "2",
                     "--progress", "off", "-o", str(single)]) == 0
    h1, d1 = read_csv(out / "runs" / "case_0003.csv")
    h2, d2 = read_csv(single)
    assert h1 == h2 and (d1 == d2).all()
    h0, d0 = read_csv(out / "runs" / "case_0000.csv")
    _, d2again = read_csv(out / "runs" / "case_0002.csv")
    assert (d0 == d2again).all()
