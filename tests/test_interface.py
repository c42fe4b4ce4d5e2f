"""tethersim.interop.interface: can a candidate FMU stand in for a component? Good and deliberately bad candidates.

The bad candidates are copies of the built UmbilicalCable.fmu with one thing changed in their
modelDescription.xml (the check reads nothing else), so every expected line is known exactly.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

from tethersim.interop.interface import check_interface, main
from test_master_system import built_fmus

fmubuild = pytest.importorskip("tethersim.fmus.build")
pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return built_fmus(tmp_path_factory.mktemp("fmus"))


def mutated(source: Path, target: Path, change) -> Path:
    """A copy of source whose modelDescription.xml root went through change(root)."""
    with zipfile.ZipFile(source) as zin:
        members = {i.filename: zin.read(i) for i in zin.infolist()}
    root = ET.fromstring(members["modelDescription.xml"])
    change(root)
    members["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    with zipfile.ZipFile(target, "w") as zout:
        for name, data in members.items():
            zout.writestr(name, data)
    return target


def variable(root, name):
    return next(v for v in root.iter("ScalarVariable") if v.get("name") == name)


def index_of(root, name) -> str:
    return str([v.get("name") for v in root.iter("ScalarVariable")].index(name) + 1)


def test_a_model_stands_in_for_itself(built):
    report = check_interface(built / "UmbilicalCable.fmu", built / "UmbilicalCable.fmu")
    assert report.ok and report.problems == [] and report.notes == []


def test_vehicle_cannot_stand_in_for_the_cable(built):
    report = check_interface(built / "UmbilicalCable.fmu", built / "UnderwaterVehicle.fmu")
    assert not report.ok
    assert "end_x: missing; the reference has input Real [m] (vehicle end position, NED north)" in report.problems
    assert not [p for p in report.problems if p.startswith("current_x")]   # both have it, as an input in m/s


def rename(name, new):
    return lambda root: variable(root, name).set("name", new)


def set_unit(name, unit):
    def change(root):
        variable(root, name).find("Real").set("unit", unit)
        units = root.find("UnitDefinitions")
        ET.SubElement(ET.SubElement(units, "Unit", name=unit), "BaseUnit", m="1", factor="0.001")
    return change


def drop_unit(name):
    return lambda root: variable(root, name).find("Real").attrib.pop("unit")


def drop_dependency(output, dropped):
    def change(root):
        index = index_of(root, output)
        gone = index_of(root, dropped)
        for unknown in root.find("ModelStructure/Outputs"):
            if unknown.get("index") == index:
                unknown.set("dependencies", " ".join(d for d in unknown.get("dependencies").split() if d != gone))
    return change


def output_to_local(name):
    def change(root):
        variable(root, name).set("causality", "local")
        index = index_of(root, name)
        for section in ("Outputs", "InitialUnknowns"):
            parent = root.find(f"ModelStructure/{section}")
            for unknown in list(parent):
                if unknown.get("index") == index:
                    parent.remove(unknown)
    return change


@pytest.mark.parametrize("change,expected", [
    (rename("end_vx", "end_velocity_x"),
     "end_vx: missing; the reference has input Real [m/s] (vehicle end velocity, NED north "
     "(drag relative to the cable, relative_drag = 1))"),
    (set_unit("end_x", "mm"), "end_x: unit 'mm', the reference has 'm' (no conversion on connections)"),
    (drop_unit("end_force_z"), "end_force_z: no unit, the reference has 'N'"),
    (drop_dependency("end_force_x", "end_x"),
     "end_force_x: does not declare its direct dependency on end_x (the master orders the steps by it)"),
    (output_to_local("top_tension"), "top_tension: causality local, the reference has output"),
], ids=["missing", "unit", "no-unit", "dependency", "causality"])
def test_a_bad_candidate_gets_exactly_one_precise_line(built, tmp_path, change, expected):
    candidate = mutated(built / "UmbilicalCable.fmu", tmp_path / "Bad.fmu", change)
    report = check_interface(built / "UmbilicalCable.fmu", candidate)
    assert report.problems == [expected]


def test_feedthrough_added_to_an_output_without_any_is_a_problem(built, tmp_path):
    def add(root):
        index, tau = index_of(root, "x"), index_of(root, "cable_force_x")
        for unknown in root.find("ModelStructure/Outputs"):
            if unknown.get("index") == index:
                unknown.set("dependencies", tau)
    candidate = mutated(built / "UnderwaterVehicle.fmu", tmp_path / "Feedthrough.fmu", add)
    report = check_interface(built / "UnderwaterVehicle.fmu", candidate)
    assert report.problems == ["x: depends directly on cable_force_x; the reference has no direct feedthrough "
                               "(this can close an algebraic loop)"]


def test_command_line_exit_codes_and_lines(built, tmp_path, capsys):
    assert main([str(built / "UmbilicalCable.fmu"), str(built / "UmbilicalCable.fmu")]) == 0
    assert capsys.readouterr().out.startswith("UmbilicalCable.fmu can stand in for UmbilicalCable.fmu")
    bad = mutated(built / "UmbilicalCable.fmu", tmp_path / "Bad.fmu", set_unit("end_x", "mm"))
    assert main([str(built / "UmbilicalCable.fmu"), str(bad)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out == ["Bad.fmu cannot stand in for UmbilicalCable.fmu: 1 problem(s)",
                   "  problem: end_x: unit 'mm', the reference has 'm' (no conversion on connections)"]
    assert main([str(built / "UmbilicalCable.fmu"), str(tmp_path / "none.fmu")]) == 1
    assert "FMU not found" in capsys.readouterr().err


def test_lumped_mass_cable_stands_in_for_the_cable(built):
    pytest.importorskip("moordyn")
    spec = fmubuild.FmuSpec("LumpedMassCable", fmubuild.SRC / "LumpedMassCable.py",
                            fmubuild.SRC / "tethersim" / "cores" / "lumped.py", "tethersim_lumpedmasscable")
    lumped = fmubuild.build_fmu(spec, built)
    report = check_interface(built / "UmbilicalCable.fmu", lumped)
    assert report.ok, report.problems
    # its own solver settings differ: the quasi-static cable's are reported as unbound notes
    assert any("position_tolerance" in note for note in report.notes)
    # and it has no stiffness-aware coupling: optional, so its connections are dropped
    assert "end_stiffness_xx" in report.missing_optional and "end_ref_vz" in report.missing_optional
