"""The tethersim CLI, in-process through main(argv): commands and every user mistake of issue 5."""
from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import pytest
from mock_fmus.build import build_mocks_once
from mock_fmus.systems import make_system

from tethersim import cli
from tethersim.studies import project


@pytest.fixture(scope="session")
def mocks(tmp_path_factory):
    return build_mocks_once(tmp_path_factory.mktemp("mock_fmus"))


@pytest.fixture
def system(mocks, tmp_path):
    return make_system(tmp_path / "MassSpring.ssd", {"mass": mocks["TsMockMass"], "spring": mocks["TsMockSpring"]},
                       [("mass.x", "spring.x"), ("spring.F", "mass.F")], {"mass.m": 2.0}, stop_time=1.0,
                       step_size=0.1)


def one_line_error(capsys, code, *argv):
    """Run main(argv); assert the exit code and exactly one line on stderr, no traceback."""
    assert cli.main(list(argv)) == code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_run_writes_results_metadata_and_plot(system, tmp_path, capsys):
    out = tmp_path / "res" / "run.csv"
    assert cli.main(["run", str(system), "--output", str(out), "--plot", "--set", "mass.m=4",
                     "--algorithm", "jacobi", "--stop-time", "0.5"]) == 0
    stdout = capsys.readouterr().out
    assert f"results: {out}" in stdout and f"metadata: {out.with_suffix('.json')}" in stdout
    assert f"plot: {out.with_suffix('.png')}" in stdout
    assert "jacobi, step 0.1 s, 0..0.5 s in 5 steps" in stdout
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["overrides"] == {"mass.m": 4.0} and meta["algorithm"] == "jacobi" and meta["stop_time"] == 0.5
    assert out.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"
    assert len(out.read_text().splitlines()) == 1 + 6


def test_run_without_arguments_builds_missing_fmus_then_runs_the_default(mocks, tmp_path, monkeypatch, capsys):
    models = tmp_path / "models"
    models.mkdir()
    make_system(models / cli.DEFAULT_SYSTEM, {"mass": models / "TsMockMass.fmu",
                                                 "spring": models / "TsMockSpring.fmu"},
                [("mass.x", "spring.x"), ("spring.F", "mass.F")], stop_time=0.3, step_size=0.1)
    built = []

    class FakeBuild:   # stands in for tethersim.fmus.build: copies the mocks instead of building
        @staticmethod
        def build_all(out_dir):
            built.append(Path(out_dir))
            return [Path(shutil.copy(mocks[n], Path(out_dir) / f"{n}.fmu")) for n in ("TsMockMass", "TsMockSpring")]

        @staticmethod
        def needs_build(out_dir):
            return False

    monkeypatch.setattr(project, "models_dir", lambda: models)
    monkeypatch.setattr(project, "fmubuild_module", lambda: FakeBuild)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run"]) == 0
    assert built == [models]                      # FMUs were missing: built first
    out = capsys.readouterr().out
    assert "Hovering: gauss-seidel, step 0.1 s, 0..0.3 s in 3 steps" in out
    assert (tmp_path / "results" / "Hovering.csv").is_file()
    assert cli.main(["run"]) == 0
    assert built == [models]                      # present and up to date: not built again


def test_the_main_job_is_the_hovering_system():
    assert cli.DEFAULT_SYSTEM == "Hovering.ssd" and (project.models_dir() / cli.DEFAULT_SYSTEM).is_file()


def test_build_calls_fmubuild_and_prints_the_paths(tmp_path, monkeypatch, capsys):
    calls = []

    class FakeBuild:
        @staticmethod
        def build_all(out_dir):
            calls.append(Path(out_dir))
            return [Path(out_dir) / "A.fmu", Path(out_dir) / "B.fmu"]

        @staticmethod
        def build_optional(out_dir):   # the optional FMUs: one built, one whose host package is missing
            calls.append(("optional", Path(out_dir)))
            return [Path(out_dir) / "C.fmu"], ["D: skipped, it needs the package 'd'"]

    monkeypatch.setattr(project, "fmubuild_module", lambda: FakeBuild)
    assert cli.main(["build", "--out", str(tmp_path)]) == 0
    assert calls == [tmp_path, ("optional", tmp_path)]
    assert capsys.readouterr().out.splitlines() == [str(tmp_path / "A.fmu"), str(tmp_path / "B.fmu"),
                                                    str(tmp_path / "C.fmu"), "D: skipped, it needs the package 'd'"]


def test_build_core_no_validate_builds_the_three_and_writes_the_tether_descriptions(tmp_path, monkeypatch, capsys):
    """--core leaves out the optional FMUs, --no-validate reaches the build, and the OSP descriptions of the
    two tether models are written beside them by the project layer (not by the FMU build)."""
    calls = []

    class FakeBuild:
        @staticmethod
        def build_all(out_dir, validate=True):
            calls.append(("all", validate))
            paths = [Path(out_dir) / f"{m}.fmu" for m in ("UnderwaterVehicle", "UmbilicalCable", "HoverController")]
            for path in paths:
                zipfile.ZipFile(path, "w").close()     # an empty archive: no kernel in it
            return paths

        @staticmethod
        def build_optional(out_dir, validate=True):
            calls.append(("optional", validate))
            return [], []

    monkeypatch.setattr(project, "fmubuild_module", lambda: FakeBuild)
    assert cli.main(["build", "--out", str(tmp_path), "--core", "--no-validate"]) == 0
    assert calls == [("all", False)]
    assert sorted(p.name for p in tmp_path.glob("*_OspModelDescription.xml")) == [
        "UmbilicalCable_OspModelDescription.xml", "UnderwaterVehicle_OspModelDescription.xml"]
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3 and "without the compiled kernel" in lines[0] and "kernel" not in lines[2]


def test_sigterm_ends_a_run_like_ctrl_c(mocks, tmp_path, capsys):
    import os
    import signal

    from tethersim.master import execution

    ssd = make_system(tmp_path / "long.ssd", {"clock": mocks["TsMockClock"]}, stop_time=1e4, step_size=0.1)
    original = execution.Progress.update
    sent = []

    def update(self, t):   # the run signals itself once it is under way
        if t > 10 and not sent:
            sent.append(t)
            os.kill(os.getpid(), signal.SIGTERM)
        original(self, t)

    execution.Progress.update = update
    try:
        code = cli.main(["run", str(ssd), "-o", str(tmp_path / "l.csv")])
    finally:
        execution.Progress.update = original
    assert code == 130
    meta = json.loads((tmp_path / "l.json").read_text())
    assert meta["status"] == "interrupted" and meta["rows"] > 100
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_info_and_validate(system, mocks, capsys):
    assert cli.main(["info", str(mocks["TsMockSpring"])]) == 0
    out = capsys.readouterr().out
    assert "F <- x" in out and "N/m" in out
    assert cli.main(["info", str(system)]) == 0
    out = capsys.readouterr().out
    assert "connection mass.x -> spring.x" in out and "Gauss-Seidel order: mass -> spring" in out
    assert cli.main(["validate", str(system)]) == 0
    assert "valid (2 components, 2 connections" in capsys.readouterr().out
    assert cli.main(["validate", str(mocks["TsMockMass"])]) == 0


def test_plot_command(system, tmp_path, capsys):
    out = tmp_path / "r.csv"
    assert cli.main(["run", str(system), "-o", str(out)]) == 0
    png = tmp_path / "p.png"
    assert cli.main(["plot", str(out), "-o", str(png), "--variables", "mass.x"]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    line = one_line_error(capsys, 1, "plot", str(out), "--variables", "mass.nope")
    assert "no column 'mass.nope'" in line


def test_study_mistakes_give_one_line_through_main(capsys):
    assert "--step must be > 0" in one_line_error(capsys, 2, "study", "--step", "0")


def test_fmu_failure_during_run_exits_3_and_names_the_fmu(mocks, tmp_path, capsys):
    ssd = make_system(tmp_path / "f.ssd", {"failer": mocks["TsMockFail"]}, (),
                      {"failer.mode": 1, "failer.fail_time": 0.2}, stop_time=1.0, step_size=0.1)
    assert cli.main(["run", str(ssd), "-o", str(tmp_path / "f.csv")]) == 3
    err = capsys.readouterr().err
    assert err.splitlines()[0] == ("tethersim: error: FMU 'failer' returned Discard from fmi2DoStep at t=0.2 s: "
                                   "mock discard at t=0.2")
    assert "Traceback" not in err and len((tmp_path / "f.csv").read_text().splitlines()) == 1 + 3


# -- user mistakes: one line, non-zero, no traceback ------------------------------------------------------
def broken_fmu(mocks, tmp_path) -> Path:
    """The mass FMU with the guid removed from its modelDescription.xml (schema-invalid)."""
    path = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(mocks["TsMockMass"]) as src, zipfile.ZipFile(path, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                start = text.index(' guid="')
                data = (text[:start] + text[text.index('"', start + 7) + 1:]).encode()
            dst.writestr(info, data)
    return path


def test_mistake_missing_file(capsys, tmp_path):
    assert "system file not found" in one_line_error(capsys, 1, "run", str(tmp_path / "nope.ssd"))
    assert "FMU not found" in one_line_error(capsys, 1, "validate", str(tmp_path / "nope.fmu"))
    assert "results file not found" in one_line_error(capsys, 1, "plot", str(tmp_path / "nope.csv"))


def test_mistake_malformed_files(capsys, tmp_path, system):
    bad = tmp_path / "bad.ssd"
    bad.write_text("<ssd:nope")
    assert "not well-formed XML" in one_line_error(capsys, 1, "run", str(bad))
    invalid = tmp_path / "invalid.ssd"
    invalid.write_text('<?xml version="1.0"?><ssd:SystemStructureDescription '
                       'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" name="x"/>')
    assert "not valid SSP" in one_line_error(capsys, 1, "validate", str(invalid))
    table = tmp_path / "t.csv"
    table.write_text("time,mass.F\n0,zero\n")
    assert f"{table}:2: not a number" in one_line_error(capsys, 1, "run", str(system), "--input", str(table))
    assert "input table not found" in one_line_error(capsys, 1, "run", str(system), "--input", str(tmp_path / "x.csv"))
    notcsv = tmp_path / "n.csv"
    notcsv.write_text("a,b\n1,2\n")
    assert "not a results CSV" in one_line_error(capsys, 1, "plot", str(notcsv))


def test_mistake_unknown_component_or_variable_in_set(capsys, system):
    line = one_line_error(capsys, 1, "run", str(system), "--set", "boat.m=1")
    assert "--set 'boat.m': unknown component 'boat'" in line
    line = one_line_error(capsys, 1, "run", str(system), "--set", "mass.mass=1")
    assert "component 'mass' has no variable 'mass'" in line
    assert "write component.variable=value" in one_line_error(capsys, 2, "run", str(system), "--set", "mass.m")


def test_mistake_value_not_a_number(capsys, system):
    line = one_line_error(capsys, 2, "run", str(system), "--set", "mass.m=heavy")
    assert "the value 'heavy' is not a number" in line
    assert "'fast' is not a number" in one_line_error(capsys, 2, "run", str(system), "--step", "fast")


@pytest.mark.parametrize("step", ["0", "-0.1"])
def test_mistake_step_not_positive(capsys, system, step):
    assert "--step must be > 0" in one_line_error(capsys, 2, "run", str(system), "--step", step)


def test_mistake_stop_before_start(capsys, system):
    line = one_line_error(capsys, 2, "run", str(system), "--start-time", "2", "--stop-time", "1")
    assert "--stop-time (1) must be after --start-time (2)" in line
    # the system's default start (0) against a given stop
    line = one_line_error(capsys, 1, "run", str(system), "--stop-time", "-1")
    assert "the stop time (-1.0 s) must be after the start time (0.0 s)" in line


def test_mistake_fmu_that_fails_validation(capsys, mocks, tmp_path):
    fmu = broken_fmu(mocks, tmp_path)
    assert "fails validation" in one_line_error(capsys, 1, "validate", str(fmu))
    ssd = make_system(tmp_path / "b.ssd", {"mass": fmu})
    assert "not a valid FMU" in one_line_error(capsys, 1, "run", str(ssd))
    assert "fails validation" in one_line_error(capsys, 1, "validate", str(ssd))


def test_mistake_unknown_option_value(capsys, system):
    assert "invalid choice: 'newton'" in one_line_error(capsys, 2, "run", str(system), "--algorithm", "newton")


def test_check_interface_accepts_a_stand_in_and_lists_what_another_lacks(mocks, capsys):
    spring, mass = str(mocks["TsMockSpring"]), str(mocks["TsMockMass"])
    assert cli.main(["check-interface", spring, spring]) == 0
    assert "TsMockSpring.fmu can stand in for TsMockSpring.fmu" in capsys.readouterr().out
    assert cli.main(["check-interface", spring, mass]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("TsMockMass.fmu cannot stand in for TsMockSpring.fmu")
    assert any(line.startswith("  problem: ") for line in out[1:])


def test_run_replace_swaps_a_component_after_checking_its_interface(system, mocks, tmp_path, capsys):
    copy = tmp_path / "other" / "TsMockSpring.fmu"   # the same model from another place
    copy.parent.mkdir()
    shutil.copy(mocks["TsMockSpring"], copy)
    out = tmp_path / "swapped.csv"
    assert cli.main(["run", str(system), "--replace", f"spring={copy}", "--output", str(out)]) == 0
    capsys.readouterr()
    meta = json.loads(out.with_suffix(".json").read_text())
    assert str(copy) in json.dumps(meta)
    line = one_line_error(capsys, 1, "run", str(system), "--replace", f"spring={mocks['TsMockMass']}")
    assert "cannot stand in for TsMockSpring.fmu" in line
    line = one_line_error(capsys, 2, "run", str(system), "--replace", f"nope={copy}")
    assert "no component 'nope'" in line
    assert "write component=path" in one_line_error(capsys, 2, "run", str(system), "--replace", "spring")


def test_export_writes_the_system_for_other_tools_and_validate_checks_its_osp_rules(system, tmp_path, capsys):
    out = tmp_path / "export"
    assert cli.main(["export", str(out), str(system)]) == 0
    printed = capsys.readouterr().out.splitlines()
    osp_file = out / "OspSystemStructure.xml"
    assert str(osp_file) in printed and (out / "MassSpring.ssp").is_file() and (out / "TsMockMass.fmu").is_file()
    assert cli.main(["validate", str(osp_file)]) == 0
    assert "valid (OSP interface specification)" in capsys.readouterr().out
    # the same connection twice into one input breaks an OSP rule: named in one line, exit 1
    text = osp_file.read_text()
    start = text.index("<VariableConnection>")
    end = text.index("</VariableConnection>", start) + len("</VariableConnection>")
    osp_file.write_text(text[:end] + text[start:end] + text[end:])
    line = one_line_error(capsys, 1, "validate", str(osp_file))
    assert "breaks 1 OSP rule(s)" in line
    assert "--step must be > 0" in one_line_error(capsys, 2, "export", str(out), str(system), "--step", "0")
    line = one_line_error(capsys, 1, "export", str(out), str(system), "--tether-frame")
    assert "the tether-point frame needs the components 'vehicle' and 'cable'" in line and "no 'vehicle'" in line


def test_a_failed_build_is_one_line_not_a_traceback(tmp_path, monkeypatch, capsys):
    from tethersim.fmus import build as fmubuild

    class FailingBuild:
        FmuBuildError = fmubuild.FmuBuildError

        @staticmethod
        def build_all(out_dir):
            raise fmubuild.FmuBuildError("UmbilicalCable: validation found 2 problem(s):\n  a\n  b")

    monkeypatch.setattr(project, "fmubuild_module", lambda: FailingBuild)
    line = one_line_error(capsys, 1, "build", "--out", str(tmp_path))
    assert "building the FMUs failed: UmbilicalCable: validation found 2 problem(s): (and 2 more lines" in line


@pytest.mark.integration
def test_run_with_a_models_folder_fills_it_builds_there_and_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    folder = tmp_path / "my_models"
    assert cli.main(["run", "--models", str(folder), "--stop-time", "0.5", "--progress", "off"]) == cli.EXIT_OK
    err = capsys.readouterr().err
    assert f"building the FMUs into {folder}" in err
    assert (folder / "Hovering.ssd").is_file() and (folder / "HoverController.fmu").is_file()
    assert (tmp_path / "results" / "Hovering.csv").is_file()
    assert cli.main(["run", "--models", str(folder), "--stop-time", "0.5", "--progress", "off"]) == cli.EXIT_OK
    assert "building" not in capsys.readouterr().err                 # built once, up to date
