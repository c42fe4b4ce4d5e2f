"""The project's systems (models/*.ssd) with the real FMUs, built into a temporary folder."""
from __future__ import annotations

import atexit
import json
import logging
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from tethersim.master import RunSettings, Simulation, read_system
from tethersim.master.results import read_csv

MODELS = Path(__file__).resolve().parents[1] / "models"
pytestmark = pytest.mark.integration


#: The folder systems_with_built_fmus copies from: built once per test process (None until then).
_BUILT: Path | None = None


def _built_systems() -> Path:
    """The project's system files, parameter sets and manoeuvre tables with our FMUs built beside them, once per
    test process, in a temporary folder removed at exit. Until 2026-12-24 each test module built its own: about
    28 s each, 20 modules, 60 % of the default run."""
    global _BUILT
    if _BUILT is None:
        fmubuild = pytest.importorskip("tethersim.fmus.build")
        folder = Path(tempfile.mkdtemp(prefix="tethersim_test_models_"))
        atexit.register(shutil.rmtree, folder, True)
        for f in list(MODELS.glob("*.ssd")) + list(MODELS.glob("*.ssv")):
            shutil.copy(f, folder)
        shutil.copytree(MODELS / "manoeuvres", folder / "manoeuvres")
        fmubuild.build_all(folder)
        _BUILT = folder
    return _BUILT


def systems_with_built_fmus(folder: Path) -> Path:
    """The project's system files, parameter sets and manoeuvre tables copied into folder, with our two
    FMUs (never built into models/): a fresh copy of _built_systems() for each caller, so what one test
    module writes there no other sees."""
    built = _built_systems()
    for item in built.iterdir():
        if item.is_dir():
            shutil.copytree(item, folder / item.name)
        else:
            shutil.copy2(item, folder)
    return folder


def built_fmus(folder: Path) -> Path:
    """Our FMUs alone (as build_all makes them) copied into folder from _built_systems()."""
    for fmu in _built_systems().glob("*.fmu"):
        shutil.copy2(fmu, folder)
    return folder


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return systems_with_built_fmus(tmp_path_factory.mktemp("models"))


def test_step_order_comes_from_the_declared_dependencies(models):
    sim = Simulation(read_system(models / "TetheredVehicle.ssd"))
    assert sim.plan.step_order == ["vehicle", "cable"]


@pytest.mark.parametrize("name", ["TetheredVehicle.ssd", "VehicleOnly.ssd"])
def test_every_bound_parameter_is_a_settable_fmu_variable(models, name, caplog):
    sim = Simulation(read_system(models / name))
    with caplog.at_level(logging.WARNING, logger="tethersim.master"):
        starts = sim._start_values()
    assert not caplog.records, [r.getMessage() for r in caplog.records]
    assert starts["vehicle"]["z0"] == 30.0 and starts["vehicle"]["current_x"] == 0.3
    if "cable" in starts:
        assert starts["cable"]["current_x"] == 0.3 and starts["cable"]["length"] == 60.0


def test_gauss_seidel_exchange_on_the_real_fmus(models, tmp_path):
    record = ("vehicle.tether_x", "vehicle.tether_z", "vehicle.cable_force_x", "vehicle.cable_force_z",
              "vehicle.current_x", "vehicle.tau_X", "cable.end_x", "cable.end_z", "cable.end_force_x",
              "cable.end_force_z", "cable.current_x")
    sim = Simulation(read_system(models / "TetheredVehicle.ssd"),
                     RunSettings(stop_time=3.0, output=tmp_path / "r.csv", record=record))
    h = sim.step_size  # the system's default step
    n = round(3.0 / h)
    result = sim.run()
    assert result.status == "completed" and result.steps == n
    header, data = read_csv(result.csv_path)
    col = {n: data[:, i] for i, n in enumerate(header)}
    # the cable solves at the position the vehicle just reached ...
    assert col["cable.end_x"].tolist() == col["vehicle.tether_x"].tolist()
    assert col["cable.end_z"].tolist() == col["vehicle.tether_z"].tolist()
    # ... and the vehicle's step k uses the cable force of t_k (recorded inputs: value of the last step)
    assert col["vehicle.cable_force_x"][1:].tolist() == col["cable.end_force_x"][:-1].tolist()
    assert col["vehicle.cable_force_z"][1:].tolist() == col["cable.end_force_z"][:-1].tolist()
    # one current for both FMUs; the surge table (ramp to 40 N over 2 s) reaches the vehicle
    assert set(col["vehicle.current_x"]) == {0.3} and set(col["cable.current_x"]) == {0.3}
    np.testing.assert_allclose(col["vehicle.tau_X"][1:], np.minimum(20.0 * h * np.arange(n), 40.0),
                               rtol=1e-12, atol=1e-12)


def test_fmpy_reads_our_system_as_ssp(models, tmp_path):
    # another SSP reader (fmpy's) finds the same components, connectors and connections in our
    # archive (fmpy.ssp.ssd.get_connections itself fails on any unconnected input connector, such
    # as the table-driven tau_X, so the raw connection list is compared)
    from fmpy.ssp.ssd import read_ssd

    from tethersim.master.ssp import write_ssp
    ours = read_system(models / "TetheredVehicle.ssd")
    ssd = read_ssd(str(write_ssp(ours, tmp_path / "TetheredVehicle.ssp")))   # schema-validated by fmpy
    assert [c.name for c in ssd.system.elements] == ["vehicle", "cable"]
    pairs = [(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections]
    assert pairs == [(c.start.element, c.start.connector, c.end.element, c.end.connector) for c in ours.connections]
    vehicle = ssd.system.elements[0]
    assert [(c.name, c.kind) for c in vehicle.connectors] == \
        [(c.name, c.kind) for c in ours.components["vehicle"].connectors]


def test_vehicle_only_runs_the_same_manoeuvre(models, tmp_path):
    sim = Simulation(read_system(models / "VehicleOnly.ssd"), RunSettings(stop_time=2.0, output=tmp_path / "v.csv"))
    result = sim.run()
    assert result.status == "completed" and result.final_values["vehicle.u"] > 0.0


def test_a_cable_parameter_out_of_range_stops_the_run_at_initialisation_naming_the_cable(models, tmp_path):
    """The cable checks its parameters when it first needs them: here the master's initial propagation
    reads its force (fmi2GetReal in initialisation mode). pythonfmu alone would answer OK with NaN; the
    status shim in front of its library returns fmi2Error, and the run stops there, before any step."""
    from tethersim.master import FMUStatusError

    sim = Simulation(read_system(models / "TetheredVehicle.ssd"),
                     RunSettings(stop_time=1.0, output=tmp_path / "r.csv", overrides={"cable.diameter": -1.0}))
    with pytest.raises(FMUStatusError) as info:
        sim.run()
    e = info.value
    assert (e.component, e.function, e.status_name, e.time) == ("cable", "fmi2GetReal", "Error", 0.0)
    assert "diameter = -1.0" in e.message
    assert not e.logged   # returned by the FMU itself, not inferred by the master from its log
    assert json.loads(e.json_path.read_text())["steps_completed"] == 0
