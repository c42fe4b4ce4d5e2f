"""libcosim's ECCO algorithm (energy-conservation-based co-simulation, adaptive steps on power bonds)
on the tether: how the bonds are written (tethersim.interop.osp) and run (tethersim.interop.peers).

The first part needs no FMU: the FMU side of each check is an FmuInterface written here from
design.md section 2. The second part (marked integration) builds the FMUs into a temporary folder,
exports the standard system and runs it in libcosim's ECCO for a few seconds (skipped, with the
reason, when libcosimpy lacks ECCO: libcosimpy < 0.0.6 has no CosimAlgorithm).

libcosim 0.11 (libcosimpy 0.0.6) as measured here: a power bond is a pair of VariableConnections
with powerBond and causality attributes; its XML loader accepts one bond only (it checks the bond
count inside its loop over bond names), so the tether's three bonds (x, y, z) go through the C API;
ECCO reads the bond inputs after every step, which libcosim only allows when something exposed
them for getting (run_libcosim_ecco observes them).
"""
from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from tethersim.interop import osp, tether
from tethersim.interop.osp import (Connection, EccoConfiguration, Endpoint, FmuInterface, FmuVariable, Model,
                                   OspFormatError, OspSystem)

AXES = ("x", "y", "z")
CONFIG = EccoConfiguration(step_size=0.05, min_step_size=1e-3, max_step_size=0.5, abs_tolerance=1e-3,
                           rel_tolerance=1e-3)
PORTS = (Connection(Endpoint("vehicle", "tether_port"), Endpoint("cable", "end_port"), group=True),)


def _models() -> dict[str, Model]:
    vehicle, cable = {}, {}
    for axis in AXES:
        vehicle[f"cable_force_{axis}"] = FmuVariable(f"cable_force_{axis}", "input", "Real", "N")
        vehicle[f"tether_{axis}"] = FmuVariable(f"tether_{axis}", "output", "Real", "m")
        vehicle[f"tether_v{axis}"] = FmuVariable(f"tether_v{axis}", "output", "Real", "m/s")
        cable[f"end_{axis}"] = FmuVariable(f"end_{axis}", "input", "Real", "m")
        cable[f"end_v{axis}"] = FmuVariable(f"end_v{axis}", "input", "Real", "m/s")
        cable[f"end_force_{axis}"] = FmuVariable(f"end_force_{axis}", "output", "Real", "N")
    units = {u.name: u for u in osp.SI_UNITS.values()}
    return {
        "vehicle": Model(FmuInterface("UnderwaterVehicle", vehicle, units),
                         tether.tether_model_description("UnderwaterVehicle")),
        "cable": Model(FmuInterface("UmbilicalCable", cable, units),
                       tether.tether_model_description("UmbilicalCable")),
    }


def _standard() -> OspSystem:
    return tether.tether_system("UnderwaterVehicle.fmu", "UmbilicalCable.fmu", 0.1)


def _ecco() -> OspSystem:
    return osp.with_power_bonds(_standard(), PORTS, _models(), CONFIG)


def _pairs(system: OspSystem) -> set[tuple[str, str]]:
    return {(str(a), str(b)) for a, b in osp.variable_connections(system, _models())}


def _bond(name: str, first: tuple[str, str], second: tuple[str, str]) -> tuple[Connection, Connection]:
    def connection(ends):
        a, b = (Endpoint(*e.split(".")) for e in ends)
        return Connection(a, b, power_bond=name)

    return connection(first), connection(second)


# --------------------------------------------------------------------------------------------------
# Writing the bonds
# --------------------------------------------------------------------------------------------------
def test_ports_become_one_bond_per_axis_from_output_to_input():
    system = _ecco()
    assert system.algorithm == "ecco" and system.ecco == CONFIG
    bonds = {b.name: b for b in system.power_bonds()}
    assert sorted(bonds) == [f"vehicle.tether_port.{a}" for a in AXES]
    for axis in AXES:
        bond = bonds[f"vehicle.tether_port.{axis}"]
        ends = {(str(c.a), str(c.b)) for c in (bond.first, bond.second)}
        assert ends == {(f"vehicle.tether_v{axis}", f"cable.end_v{axis}"),
                        (f"cable.end_force_{axis}", f"vehicle.cable_force_{axis}")}
    # the positions stay an ordinary group connection, the displacement groups inside the quasi-ports
    plain = [c for c in system.connections if c.power_bond is None]
    assert plain == [Connection(Endpoint("vehicle", "tether_position"), Endpoint("cable", "end_position"), group=True)]


def test_bonds_connect_exactly_what_the_standard_system_connects():
    assert _pairs(_ecco()) == _pairs(_standard())
    assert len(_pairs(_standard())) == 9
    assert osp.check_system(_ecco(), _models()) == []


def test_ecco_system_xml_is_what_libcosims_parser_reads():
    root = ET.fromstring(osp.system_structure_xml(_ecco()))
    ns = {"o": osp.SYSTEM_STRUCTURE_NAMESPACE}
    assert root.find("o:Algorithm", ns).text == "ecco"
    assert [osp._local(c.tag) for c in root][-2:] == ["Connections", "EccoConfiguration"]  # schema order
    ecco = root.find("o:EccoConfiguration", ns)
    assert {osp._local(c.tag) for c in ecco} == {tag for tag, _ in osp.ECCO_ELEMENTS}
    assert float(ecco.find("o:MinimumStepSize", ns).text) == CONFIG.min_step_size
    bonds = root.findall("o:Connections/o:VariableConnection[@powerBond]", ns)
    assert len(bonds) == 6
    for element in bonds:
        assert [v.get("causality") for v in element.findall("o:Variable", ns)] == ["output", "input"]
    assert root.findall("o:Connections/o:VariableGroupConnection[@powerBond]", ns) == []


def test_ecco_system_round_trips_and_input_first_is_normalised(tmp_path):
    path = osp.write_system_structure(_ecco(), tmp_path)
    assert osp.read_system_structure(path) == _ecco()
    text = path.read_text()
    # the same bond written input first: read back with a = the output
    swapped = text.replace('<Variable simulator="cable" name="end_force_x" causality="output" />\n'
                           '            <Variable simulator="vehicle" name="cable_force_x" causality="input" />',
                           '<Variable simulator="vehicle" name="cable_force_x" causality="input" />\n'
                           '            <Variable simulator="cable" name="end_force_x" causality="output" />')
    assert swapped != text
    path.write_text(swapped.replace("<Algorithm>ecco<", "<Algorithm>ECCO<"))
    assert osp.read_system_structure(path) == _ecco()


def test_a_bond_without_causality_attributes_is_refused_on_reading(tmp_path):
    path = osp.write_system_structure(_ecco(), tmp_path)
    path.write_text(path.read_text().replace(' causality="input"', "", 1))
    with pytest.raises(OspFormatError, match="need one 'output' and one 'input'"):
        osp.read_system_structure(path)


def test_incomplete_ecco_configuration_is_refused_on_reading(tmp_path):
    path = osp.write_system_structure(_ecco(), tmp_path)
    text = path.read_text()
    start = text.index("<SafetyFactor>")
    path.write_text(text[:start] + text[text.index("</SafetyFactor>") + len("</SafetyFactor>"):])
    with pytest.raises(OspFormatError, match="SafetyFactor"):
        osp.read_system_structure(path)


def test_libcosims_one_bond_xml_limit_is_reported():
    assert "3 power bonds" in osp.libcosim_xml_refusal(_ecco())
    one = [c if c.power_bond in (None, "vehicle.tether_port.x") else dataclasses.replace(c, power_bond=None)
           for c in _ecco().connections]
    assert osp.libcosim_xml_refusal(dataclasses.replace(_ecco(), connections=tuple(one))) is None


def test_declared_causality_against_the_fmu_is_checked():
    force, velocity = _bond("b", ("vehicle.cable_force_x", "cable.end_force_x"), ("cable.end_vx", "vehicle.tether_vx"))
    others = [c for c in _ecco().connections if c.power_bond is None]
    rest = [Connection(Endpoint("vehicle", f"cable_force_{a}"), Endpoint("cable", f"end_force_{a}")) for a in "yz"]
    rest += [Connection(Endpoint("vehicle", f"tether_v{a}"), Endpoint("cable", f"end_v{a}")) for a in "yz"]
    system = dataclasses.replace(_ecco(), connections=tuple(others + rest + [force, velocity]))
    problems = osp.check_system(system, _models())
    assert {p.rule for p in problems} == {"power-bond-causality"}
    assert len(problems) == 4  # both ends of both connections declared the wrong way round


@pytest.mark.parametrize("connections, match", [
    ((), "at least one power bond"),
    (_bond("b", ("vehicle.tether_vx", "cable.end_vx"), ("cable.end_force_x", "vehicle.cable_force_x"))[:1],
     "has 1 connections"),
    (_bond("b", ("vehicle.tether_vx", "cable.end_vx"), ("vehicle.tether_vy", "cable.end_vy")), "one connection each way"),
    ((Connection(Endpoint("vehicle", "tether_velocity"), Endpoint("cable", "end_velocity"), group=True, power_bond="b"),),
     "bad optional access"),
])
def test_malformed_bonds_are_refused(connections, match):
    with pytest.raises(OspFormatError, match=match):
        OspSystem(_standard().simulators, connections, 0.1, algorithm="ecco", ecco=CONFIG)


def test_ecco_without_parameters_is_refused():
    with pytest.raises(OspFormatError, match="algorithm='ecco' needs its parameters"):
        dataclasses.replace(_ecco(), ecco=None)


@pytest.mark.parametrize("change, match", [
    (dict(min_step_size=0.0), "0 < min_step_size"),
    (dict(step_size=1.0), "step_size=1.0 <= max_step_size"),
    (dict(min_step_size=1e-10, step_size=1e-10), "1 ns"),
    (dict(abs_tolerance=0.0), "abs_tolerance=0.0 > 0"),
    (dict(min_change_rate=2.0), "min_change_rate=2.0 <= max_change_rate"),
    (dict(safety_factor=float("nan")), "finite"),
])
def test_ecco_parameters_are_checked(change, match):
    with pytest.raises(OspFormatError, match=match):
        dataclasses.replace(CONFIG, **change)


def test_ports_must_be_connected_mechanical_ports():
    with pytest.raises(OspFormatError, match="no LinearMechanicalPort 'tether_quasi_port'"):
        osp.with_power_bonds(_standard(), (Connection(Endpoint("vehicle", "tether_quasi_port"),
                                                      Endpoint("cable", "end_port"), group=True),), _models(), CONFIG)
    unconnected = dataclasses.replace(_standard(), connections=_standard().connections[:1])  # no velocities
    with pytest.raises(OspFormatError, match="not connected in the system"):
        osp.with_power_bonds(unconnected, PORTS, _models(), CONFIG)


# --------------------------------------------------------------------------------------------------
# Running the standard system in libcosim's ECCO
# --------------------------------------------------------------------------------------------------
STOP = 5.0
NAMES = ["vehicle.x", "vehicle.u", "cable.end_tension"]


def _require_ecco():
    try:
        from libcosimpy.CosimAlgorithm import CosimAlgorithm  # noqa: F401
    except ImportError:
        pytest.skip("libcosimpy has no ECCO (libcosimpy.CosimAlgorithm, libcosimpy >= 0.0.6): pip install "
                    "'libcosimpy>=0.0.6'")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The standard system exported by `tethersim export` (fixed step 0.1 s, surge manoeuvre as a
    scenario), with freshly built FMUs, and its ECCO variant beside it: (files, ecco path)."""
    _require_ecco()
    from test_master_system import systems_with_built_fmus

    from tethersim.interop.bundle import export_system
    from tethersim.master import read_system

    folder = systems_with_built_fmus(tmp_path_factory.mktemp("ecco"))
    files = export_system(read_system(folder / "TetheredVehicle.ssd"), folder / "export", 0.1)
    fixed = osp.read_system_structure(files.osp_system)
    models = osp.system_models(fixed, files.folder)
    ecco = osp.with_power_bonds(fixed, PORTS, models, CONFIG)
    assert osp.check_system(ecco, models) == []
    return files, osp.write_system_structure(ecco, files.folder / "OspSystemStructure_ecco.xml")


@pytest.mark.integration
def test_ecco_runs_the_standard_system_with_varying_steps(exported):
    from tethersim.interop import peers

    files, path = exported
    run = peers.run_libcosim_ecco(path, NAMES, STOP, files.scenario)
    assert run.peer == "libcosim ECCO (api)"  # three bonds: libcosim's XML loader refuses them
    steps = peers.communication_steps(run)
    assert STOP - 0.01 * steps[-1] <= run.times[-1] < STOP + steps[-1]  # libcosim's end rule, no shortened step
    assert np.all(steps >= CONFIG.min_step_size - 1e-9) and np.all(steps <= CONFIG.max_step_size + 1e-9)
    # the steps vary: the first two are step_size, then the controller takes over
    assert steps[0] == steps[1] == pytest.approx(CONFIG.step_size)
    assert len(np.unique(np.round(steps, 9))) > 0.5 * len(steps)
    assert steps.max() > 3 * steps.min()
    # the FMUs took steps that are no multiple of the vehicle's 0.05 s RK4 sub-step, and gave finite values
    assert np.mean(np.abs(steps / 0.05 - np.round(steps / 0.05)) > 1e-6) > 0.9
    for name in NAMES:
        assert np.all(np.isfinite(run.series[name])), name
    assert run.series["vehicle.u"][-1] > 0.05  # the surge manoeuvre (scenario) moved the vehicle


@pytest.mark.integration
def test_api_route_builds_what_libcosims_own_loader_builds(exported, tmp_path):
    """With one bond (x) libcosim can load the file itself: both routes take the same steps to the
    same values, so the C-API construction of the three-bond system is the system the file means."""
    from tethersim.interop import peers

    files, path = exported
    system = osp.read_system_structure(path)
    one = [c if c.power_bond in (None, "vehicle.tether_port.x") else dataclasses.replace(c, power_bond=None)
           for c in system.connections]
    single = osp.write_system_structure(dataclasses.replace(system, connections=tuple(one)),
                                        files.folder / "OspSystemStructure_ecco_x.xml")
    xml = peers.run_libcosim_ecco(single, NAMES, 2.0, files.scenario, route="xml")
    api = peers.run_libcosim_ecco(single, NAMES, 2.0, files.scenario, route="api")
    np.testing.assert_array_equal(xml.times, api.times)
    for name in NAMES:
        np.testing.assert_array_equal(xml.series[name], api.series[name])
    assert len(np.unique(np.round(peers.communication_steps(xml), 9))) > 10
    with pytest.raises(RuntimeError, match="number of powerbonds"):
        peers.run_libcosim_ecco(path, NAMES, 2.0, files.scenario, route="xml")
