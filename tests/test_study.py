"""The manoeuvre study (tethersim.studies.manoeuvres) on a short horizon with the real FMUs, built into a tmp folder."""
from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from test_master_system import models  # noqa: F401  (fixture: the systems with FMUs built into a tmp folder)

from tethersim import cli
from tethersim.studies import manoeuvres as study

pytestmark = pytest.mark.integration

STOP = 10.0   # [s] short horizon: thrust ramp (2 s) and 8 s of manoeuvre
FIGURES = ("trajectories_3d.png", "plan_view.png", "speeds.png", "euler_angles.png", "cable_tension.png",
           "cable_shapes.png")


@pytest.fixture(scope="module")
def result(models, tmp_path_factory):
    return study.run_study(tmp_path_factory.mktemp("study"), study.StudySettings(models=models, stop_time=STOP))


def table(result) -> dict:
    with open(result.table_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == study.TABLE_COLUMNS
    return {(r["manoeuvre"], r["quantity"]): r for r in rows}


def test_every_promised_file_is_written(result):
    out = result.out_dir
    for m in study.MANOEUVRES:
        for case in study.CASES:
            assert (out / "runs" / f"{m}_{case}.csv").is_file() and (out / "runs" / f"{m}_{case}.json").is_file()
            meta = json.loads((out / "runs" / f"{m}_{case}.json").read_text())
            assert meta["status"] == "completed" and meta["stop_time"] == STOP
            assert meta["inputs"][0].endswith(f"{m}_pilot.csv")    # the table as the pilot's command
            assert meta["overrides"]["controller.mode"] == 1        # stabilise
            assert (out / "runs" / f"{m}_{case}.html").is_file()    # its 3-D replay (tethersim.analysis.animate)
    assert sorted(p.name for p in result.figures) == sorted(FIGURES)
    assert result.table_csv.is_file() and result.table_md.is_file()
    summary = json.loads(result.summary.read_text())
    assert summary["stop_time"] == STOP and set(summary["runs"]) == {f"{m}_{c}" for m in study.MANOEUVRES
                                                                     for c in study.CASES}
    assert sorted(summary["animations"]) == sorted(str(p.relative_to(out)) for p in result.animations) == \
        sorted(str(Path(p).with_suffix(".html")) for p in summary["runs"].values())
    # the shapes' cable solves (from the recorded end positions) reproduce the recorded cable force;
    # 3.5e-8 N measured on the 60 s study (solver tolerance), so 1e-5 N leaves room
    assert summary["shape_force_mismatch"] < 1e-5
    md = result.table_md.read_text()
    assert md.count("\n| ") == 1 + len(result.rows)     # header + one line per row
    assert all(f"| {m} |" in md for m in study.MANOEUVRES)


def test_figures_are_non_empty_pngs(result):
    import matplotlib.image as mpimg

    for path in result.figures:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        image = mpimg.imread(path)
        assert image.shape[0] > 300 and image.shape[1] > 300
        assert float(np.std(image[..., :3])) > 0.05, path.name     # something drawn, not a blank canvas


def test_table_numbers_come_from_the_result_csvs(result):
    rows = table(result)
    with_ = study.load_run(result.out_dir / "runs" / "surge_with_cable.csv")
    without = study.load_run(result.out_dir / "runs" / "surge_without_cable.csv")
    # recomputed here from the CSV columns, independently of study.run_metrics
    path = np.column_stack([with_["vehicle.x"], with_["vehicle.y"], with_["vehicle.z"]])
    distance = np.sum(np.sqrt(np.sum(np.diff(path, axis=0) ** 2, axis=1)))
    assert float(rows["surge", "distance travelled"]["with_cable"]) == pytest.approx(distance, rel=1e-12)
    late = with_["time"] >= 2 * STOP / 3      # the last third of the run
    speeds = [np.mean(np.hypot(np.hypot(r["vehicle.u"], r["vehicle.v"]), r["vehicle.w"])[late])
              for r in (without, with_)]
    assert float(rows["surge", "speed loss over ground"]["difference"]) == \
        pytest.approx(100 * (1 - speeds[1] / speeds[0]), rel=1e-12)
    assert float(rows["surge", "max cable tension at the vehicle"]["with_cable"]) == \
        pytest.approx(with_["cable.end_tension"].max(), rel=1e-12)
    final = [np.array([r[f"vehicle.{a}"][-1] for a in "xyz"]) for r in (without, with_)]
    assert float(rows["surge", "final position difference"]["difference"]) == \
        pytest.approx(np.linalg.norm(final[1] - final[0]), rel=1e-12)
    assert rows["surge", "max cable tension at the vehicle"]["without_cable"] == ""   # no cable, no number
    for (m, q), r in rows.items():
        if r["without_cable"] and r["with_cable"]:
            assert float(r["difference"]) == pytest.approx(float(r["with_cable"]) - float(r["without_cable"]),
                                                           rel=1e-9, abs=1e-12), (m, q)


def test_speed_through_the_water_subtracts_the_current_in_the_body_frame():
    # one row by hand: no roll, pitched 30 deg, heading east (psi = 90 deg), current 0.3 m/s north. With
    # R = Rz(psi) Ry(theta) Rx(phi): Rz^T turns north into -y_b, and Ry leaves y_b alone, so the current
    # in {b} is (0, -0.3, 0) and nu_r,1 = (0.5, 0.1 + 0.3, 0)
    run = {"vehicle.u": np.array([0.5]), "vehicle.v": np.array([0.1]), "vehicle.w": np.array([0.0]),
           "vehicle.phi": np.array([0.0]), "vehicle.theta": np.array([np.pi / 6]), "vehicle.psi": np.array([np.pi / 2]),
           "vehicle.current_x": np.array([0.3]), "vehicle.current_y": np.array([0.0]),
           "vehicle.current_z": np.array([0.0])}
    assert study.water_speed(run)[0] == pytest.approx(np.hypot(0.5, 0.1 + 0.3), rel=1e-12)
    assert study.speed(run)[0] == pytest.approx(np.hypot(0.5, 0.1), rel=1e-12)


def test_the_current_streams_the_tether_and_it_pulls_the_surging_vehicle_along_at_first(result):
    """Surge along the 0.3 m/s current: at the start the tether streams downstream (north), so its force on
    the vehicle points north: the static cable core says so at the start geometry, independently of the
    run. Over the first 10 s the cable pulls the vehicle along: it is ahead of the vehicle without a cable
    (the tether runs out and holds it back later, in the 60 s study)."""
    from tethersim.cores.cable import CableParams, CableSolver

    with_ = study.load_run(result.out_dir / "runs" / "surge_with_cable.csv")
    without = study.load_run(result.out_dir / "runs" / "surge_without_cable.csv")
    assert with_["time"][-1] == without["time"][-1] == STOP
    start = [with_[f"vehicle.tether_{a}"][0] for a in "xyz"]
    force = CableSolver(CableParams(relative_drag=0)).solve((0.0, 0.0, 0.0), start, (0.3, 0.0, 0.0), 60.0).end_force
    assert force[0] > 0.0
    assert with_["cable.end_force_x"][0] == pytest.approx(force[0], rel=1e-6)
    assert with_["cable.end_force_x"].mean() > 0.0
    assert with_["vehicle.x"][-1] > without["vehicle.x"][-1]
    assert float(table(result)["surge", "distance travelled"]["difference"]) > 0.0
    # flown in stabilise mode: level and on its heading, with and without the cable
    for run in (with_, without):
        assert np.abs(run["vehicle.theta"]).max() < np.radians(5.0)
        assert np.abs(run["vehicle.psi"]).max() < np.radians(1.0)
    # the vehicle alone carries no cable: its cable force input stayed zero
    assert "cable.end_tension" not in without and with_["cable.end_tension"].min() > 0.0


def _parser():
    parser = cli._Parser(prog="tethersim")
    cli.add_study_parser(parser.add_subparsers(dest="command"))
    return parser


def test_command_line_handler_runs_a_short_study(models, tmp_path, capsys):
    out = tmp_path / "s"
    assert cli.main(["study", "--models", str(models), "--output-dir", str(out), "--stop-time", "1",
                     "--manoeuvres", "surge", "--shapes", "2"]) == cli.EXIT_OK
    stdout = capsys.readouterr().out
    assert "| surge | distance travelled | m |" in stdout and f"table: {out / 'differences.csv'}" in stdout
    assert json.loads((out / "study.json").read_text())["shape_instants"] == {"surge": [0.0, 1.0]}


def test_open_loop_option_runs_the_tables_straight_into_the_vehicle(models, tmp_path, capsys):
    out = tmp_path / "open"
    assert cli.main(["study", "--models", str(models), "--output-dir", str(out), "--stop-time", "1",
                     "--manoeuvres", "surge", "--shapes", "2", "--open-loop"]) == cli.EXIT_OK
    summary = json.loads((out / "study.json").read_text())
    assert summary["flown"] == "open loop" and summary["cases"] == study.CASES
    meta = json.loads((out / "runs" / "surge_with_cable.json").read_text())
    assert meta["inputs"][0].endswith("surge.csv") and "controller" not in meta["components"]
    assert "open loop" in capsys.readouterr().out


def test_a_run_that_fails_is_reported_and_the_study_goes_on(models, tmp_path, capsys):
    """Open loop, the product's buoyant tether and the Munk moment pitch the surging vehicle over at 27 s
    (README, "The manoeuvre study"): that run stops, its rows up to there make its numbers, the other run
    completes, the table says so, and the exit status is the FMU failure's."""
    out = tmp_path / "failing"
    code = cli.main(["study", "--models", str(models), "--output-dir", str(out), "--stop-time", "30",
                     "--manoeuvres", "surge", "--shapes", "2", "--open-loop"])
    assert code == cli.EXIT_FMU
    summary = json.loads((out / "study.json").read_text())
    assert list(summary["failures"]) == ["surge_with_cable"]
    assert "pitch theta" in summary["failures"]["surge_with_cable"]
    run = study.load_run(out / "runs" / "surge_with_cable.csv")
    assert 20.0 < run["time"][-1] < 30.0 and abs(np.degrees(run["vehicle.theta"][-1])) > 80.0
    assert study.load_run(out / "runs" / "surge_without_cable.csv")["time"][-1] == 30.0
    assert "FAILED" in (out / "differences.md").read_text()
    assert "run surge_with_cable failed" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--step", "0"], "--step must be > 0"),
    (["--stop-time", "-1"], "--stop-time must be > 0"),
    (["--shapes", "0"], "--shapes must be >= 1"),
])
def test_command_line_mistakes_give_one_line(argv, message, capsys):
    args = _parser().parse_args(["study", *argv])
    with pytest.raises(SystemExit) as exc:
        cli.cmd_study(args)
    assert exc.value.code == cli.EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_unknown_manoeuvre_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exc:
        _parser().parse_args(["study", "--manoeuvres", "loop"])
    assert exc.value.code == cli.EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "invalid choice: 'loop'" in err[0]


# -- the opt-in third case: quasi-static vs dynamic cable (StudySettings.dynamic, --dynamic-cable) ---------
needs_moordyn = pytest.mark.skipif(importlib.util.find_spec("moordyn") is None,
                                   reason="the dynamic cable (LumpedMassCable.fmu) needs the package moordyn")
DYNAMIC_STOP = 6.0   # [s] thrust ramp (2 s) and 4 s of heave: the last third is 4..6 s
TAB_RED = (214, 39, 40)   # matplotlib's tab:red, the dynamic case's colour in the figures


def _pixels_of(path, rgb) -> int:
    import matplotlib.image as mpimg

    image = np.round(mpimg.imread(path)[..., :3] * 255).astype(int)
    return int(np.sum(np.all(image == np.array(rgb), axis=-1)))


@pytest.fixture(scope="module")
def dynamic_result(models, tmp_path_factory):
    # LumpedMassCable.fmu is not in `models` yet: the study builds it there, as it does for the default
    return study.run_study(tmp_path_factory.mktemp("dynamic"), study.StudySettings(
        models=models, manoeuvres=("heave",), stop_time=DYNAMIC_STOP, shape_instants=2, dynamic=True))


@needs_moordyn
def test_dynamic_case_writes_its_runs_and_records_its_fmu(dynamic_result, models):
    out = dynamic_result.out_dir
    assert dynamic_result.cases == ("without_cable", "with_cable", study.DYNAMIC_CASE)
    assert dynamic_result.dynamic_cable == (models / study.DYNAMIC_FMU).resolve()
    for case in dynamic_result.cases:
        meta = json.loads((out / "runs" / f"heave_{case}.json").read_text())
        assert meta["status"] == "completed" and meta["stop_time"] == DYNAMIC_STOP
    meta = json.loads((out / "runs" / f"heave_{study.DYNAMIC_CASE}.json").read_text())
    assert meta["components"]["cable"]["source"].endswith(study.DYNAMIC_FMU)
    assert meta["components"]["vehicle"]["source"].endswith("UnderwaterVehicle.fmu")
    summary = json.loads(dynamic_result.summary.read_text())
    assert set(summary["runs"]) == {f"heave_{c}" for c in dynamic_result.cases}
    assert study.DYNAMIC_CASE in summary["cases"]
    assert summary["dynamic_cable"]["fmu"] == str(dynamic_result.dynamic_cable)
    assert summary["dynamic_cable"]["guid"] == meta["components"]["cable"]["guid"]
    assert summary["shape_force_mismatch"] < 1e-5     # the shapes are still those of the quasi-static runs
    assert sorted(p.name for p in dynamic_result.figures) == sorted(FIGURES)
    md = dynamic_result.table_md.read_text()
    assert "| with dynamic cable | dynamic - quasi-static |" in md
    assert md.count("\n| ") == 1 + len(dynamic_result.rows)
    assert all(line.count("|") == 9 for line in md.splitlines() if line.startswith("| "))   # 8 columns


@needs_moordyn
def test_dynamic_case_is_its_own_line_in_the_figures(dynamic_result, result):
    for path in dynamic_result.figures:
        if path.name != "cable_shapes.png":    # the shapes are the quasi-static ones
            assert _pixels_of(path, TAB_RED) > 0, path.name   # measured 33 (plan view) to thousands
    for path in result.figures:               # the default study draws nothing in that colour
        assert _pixels_of(path, TAB_RED) == 0, path.name


@needs_moordyn
def test_dynamic_table_numbers_come_from_the_result_csvs(dynamic_result):
    with open(dynamic_result.table_csv, newline="") as f:
        listed = list(csv.DictReader(f))
    assert tuple(listed[0]) == study.TABLE_COLUMNS + study.DYNAMIC_COLUMNS
    rows = {(r["manoeuvre"], r["quantity"]): r for r in listed}
    runs = {c: study.load_run(dynamic_result.out_dir / "runs" / f"heave_{c}.csv") for c in dynamic_result.cases}
    qs, dyn = runs["with_cable"], runs[study.DYNAMIC_CASE]

    def value(quantity, column):
        return float(rows["heave", quantity][column])

    # recomputed here from the CSV columns, independently of study.run_metrics
    for name, quantity in (("end", "at the vehicle"), ("top", "at the top")):
        peak_qs, peak_dyn = qs[f"cable.{name}_tension"].max(), dyn[f"cable.{name}_tension"].max()
        assert value(f"max cable tension {quantity}", "with_dynamic_cable") == pytest.approx(peak_dyn, rel=1e-12)
        assert value(f"max cable tension {quantity}", "dynamic_minus_quasi_static") == \
            pytest.approx(peak_dyn - peak_qs, rel=1e-9, abs=1e-12)
        assert value(f"peak tension overshoot {quantity}, dynamic over quasi-static", "dynamic_minus_quasi_static") \
            == pytest.approx(100 * (peak_dyn / peak_qs - 1), rel=1e-9, abs=1e-12)
        late = dyn["time"] >= 2 * DYNAMIC_STOP / 3
        assert value(f"mean cable tension {quantity}, last third", "with_dynamic_cable") == \
            pytest.approx(np.mean(dyn[f"cable.{name}_tension"][late]), rel=1e-12)
    for axis, quantity in zip("xyz", ("final north x", "final east y", "final depth z")):
        assert value(quantity, "with_dynamic_cable") == dyn[f"vehicle.{axis}"][-1]
        assert value(quantity, "dynamic_minus_quasi_static") == \
            pytest.approx(dyn[f"vehicle.{axis}"][-1] - qs[f"vehicle.{axis}"][-1], rel=1e-9, abs=1e-12)
    final = [np.array([r[f"vehicle.{a}"][-1] for a in "xyz"]) for r in (qs, dyn)]
    assert value("final position, dynamic vs quasi-static cable", "dynamic_minus_quasi_static") == \
        pytest.approx(np.linalg.norm(final[1] - final[0]), rel=1e-12)
    late = dyn["time"] >= 2 * DYNAMIC_STOP / 3
    speed = np.mean(np.hypot(np.hypot(dyn["vehicle.u"], dyn["vehicle.v"]), dyn["vehicle.w"])[late])
    assert value("speed over ground, last third", "with_dynamic_cable") == pytest.approx(speed, rel=1e-12)
    for (m, q), r in rows.items():
        if r["with_cable"] and r["with_dynamic_cable"]:
            assert float(r["dynamic_minus_quasi_static"]) == pytest.approx(
                float(r["with_dynamic_cable"]) - float(r["with_cable"]), rel=1e-9, abs=1e-12), (m, q)
    # the without/with part of the table is the default study's
    assert rows["heave", "max cable tension at the vehicle"]["without_cable"] == ""
    assert value("distance travelled", "difference") == pytest.approx(
        value("distance travelled", "with_cable") - value("distance travelled", "without_cable"), rel=1e-9)


@needs_moordyn
def test_both_cables_start_alike_and_the_dynamic_one_pulls_less_once_the_vehicle_moves(dynamic_result):
    """Heave in the 0.3 m/s current, piloted: the lumped-mass cable starts from the quasi-static shape (its
    FMU settles it there), so at t0 both give the same tension at the vehicle (to 1 %). Once the vehicle
    drifts and dives, the lumped cable's lower part moves with it through the water while the quasi-static
    cable keeps the drag of a cable at rest (relative_drag = 0 in the study, as in the open-loop systems):
    over the last third the mean tension at the vehicle measured 2.34 N lumped against 4.02 N
    quasi-static with the default, slightly buoyant tether (6 s, step 0.1 s; with the earlier sinking
    0.10 N/m tether, open loop: 0.57 against 2.74 N), hence the factor 3/4."""
    qs = study.load_run(dynamic_result.out_dir / "runs" / "heave_with_cable.csv")
    dyn = study.load_run(dynamic_result.out_dir / "runs" / f"heave_{study.DYNAMIC_CASE}.csv")
    start = qs["cable.end_tension"][0], dyn["cable.end_tension"][0]
    assert start[1] == pytest.approx(start[0], rel=0.01)
    late = study.late_rows(qs["time"])
    means = qs["cable.end_tension"][late].mean(), dyn["cable.end_tension"][late].mean()
    assert means[1] < 0.75 * means[0], means


@needs_moordyn
def test_command_line_dynamic_cable_runs_a_short_study(models, dynamic_result, tmp_path, capsys):
    out = tmp_path / "s"
    assert cli.main(["study", "--models", str(models), "--output-dir", str(out), "--stop-time", "0.5",
                     "--manoeuvres", "heave", "--shapes", "1", "--dynamic-cable"]) == cli.EXIT_OK
    stdout = capsys.readouterr().out
    assert "| with dynamic cable | dynamic - quasi-static |" in stdout and "study: 3 runs in" in stdout
    summary = json.loads((out / "study.json").read_text())
    assert summary["dynamic_cable"]["fmu"] == str((models / study.DYNAMIC_FMU).resolve())


def test_dynamic_cable_option_takes_an_optional_fmu():
    assert _parser().parse_args(["study"]).dynamic_cable is False
    assert _parser().parse_args(["study", "--dynamic-cable"]).dynamic_cable is True
    args = _parser().parse_args(["study", "--dynamic-cable", "other.fmu", "--manoeuvres", "heave"])
    assert args.dynamic_cable == Path("other.fmu") and args.manoeuvres == ["heave"]


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_dynamic_cable_fmu_that_is_not_there_gives_one_line(models, tmp_path, capsys):
    code = cli.main(["study", "--models", str(models), "--output-dir", str(tmp_path / "s"),
                     "--dynamic-cable", str(tmp_path / "nothing.fmu")])
    assert code == cli.EXIT_ERROR
    assert "dynamic cable FMU not found" in _one_error_line(capsys)
    assert not (tmp_path / "s").exists()   # refused before anything ran


def test_dynamic_cable_fmu_with_another_interface_gives_one_line(models, tmp_path, capsys):
    code = cli.main(["study", "--models", str(models), "--output-dir", str(tmp_path / "s"),
                     "--dynamic-cable", str(models / "UnderwaterVehicle.fmu")])
    assert code == cli.EXIT_ERROR
    line = _one_error_line(capsys)
    assert "--dynamic-cable " in line and "cannot stand in for UmbilicalCable.fmu" in line


def test_dynamic_cable_without_moordyn_gives_one_line(models, tmp_path, capsys, monkeypatch):
    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a, **k: None if name == "moordyn" else real_find_spec(name, *a, **k))
    code = cli.main(["study", "--models", str(models), "--output-dir", str(tmp_path / "s"), "--dynamic-cable"])
    assert code == cli.EXIT_ERROR
    line = _one_error_line(capsys)
    assert "needs the Python package 'moordyn'" in line and "pip install moordyn" in line
