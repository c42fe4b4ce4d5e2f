"""Our FMUs in a third-party C++ co-simulation engine: the `ecos` command line of ecospy (PyPI), run under
`env -i` (no Python in the host process, no LD_PRELOAD, no PYTHONHOME/PYTHONPATH).

The vehicle and the cable are connected in an SSP folder (tether position -> cable end, end force ->
vehicle) and run 10 s at 0.1 s. ecos does not fail a run on fmi2Error or fmi2Discard (it logs them at
the debug level only), so the test reads its log for them itself. The reference is the same step
sequence driven through fmpy in this process (ecos 0.7's fixed-step order: two rounds of output
transfer in initialisation mode, then per step every FMU steps with the inputs of the step's start,
Jacobi). ecos writes its CSV with 6 decimals, which bounds the comparison.

ecos needs the TBB runtime (Debian: apt-get install -y libtbb12); without it the test is skipped.
"""
from __future__ import annotations

import csv
import importlib.util
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from test_master_system import models  # noqa: F401  (fixture: the systems with FMUs built into a tmp folder)

pytestmark = pytest.mark.integration

STOP, STEP = 10.0, 0.1
THRUST = 20.0   # tau_X [N]: the vehicle surges and drags its tether end
AXES = "xyz"


@pytest.fixture(scope="module")
def ecos(tmp_path_factory):
    """The ecos command line, copied with its libraries out of the wheel (which installs it without the
    execute bit) into a folder of the test's."""
    spec = importlib.util.find_spec("ecospy")
    if spec is None or spec.origin is None:
        pytest.skip("ecospy is not installed (pip install ecospy)")
    shipped = Path(spec.origin).parent / "binaries"
    if not (shipped / "ecos").is_file():
        pytest.skip(f"ecospy has no ecos command line in {shipped}")
    folder = tmp_path_factory.mktemp("ecos") / "binaries"
    shutil.copytree(shipped, folder)
    binary = folder / "ecos"
    binary.chmod(0o755)
    probe = subprocess.run([str(binary), "--version"], capture_output=True, text=True, timeout=60)
    if probe.returncode != 0:
        pytest.skip(f"ecos does not run here: {(probe.stderr or probe.stdout).strip()[:200]} "
                    "(Debian: apt-get install -y libtbb12)")
    return binary


def _connector(name, kind):
    return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:Real/></ssd:Connector>'


def write_pair(folder: Path, models: Path) -> Path:
    (folder / "resources").mkdir(parents=True)
    for model in ("UnderwaterVehicle", "UmbilicalCable"):
        shutil.copy(models / f"{model}.fmu", folder / "resources")
    vehicle = "".join([_connector(f"cable_force_{a}", "input") for a in AXES]
                      + [_connector(f"tether_{a}", "output") for a in AXES])
    cable = "".join([_connector(f"end_{a}", "input") for a in AXES]
                    + [_connector(f"end_force_{a}", "output") for a in AXES])
    links = "".join(f'<ssd:Connection startElement="vehicle" startConnector="tether_{a}" endElement="cable" '
                    f'endConnector="end_{a}"/><ssd:Connection startElement="cable" startConnector="end_force_{a}" '
                    f'endElement="vehicle" endConnector="cable_force_{a}"/>' for a in AXES)
    (folder / "SystemStructure.ssd").write_text(f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" name="pair" version="1.0">
<ssd:System name="pair"><ssd:Elements>
<ssd:Component name="vehicle" source="resources/UnderwaterVehicle.fmu"><ssd:Connectors>{vehicle}</ssd:Connectors>
<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
<ssv:ParameterSet version="1.0" name="start"><ssv:Parameters>
<ssv:Parameter name="tau_X"><ssv:Real value="{THRUST!r}"/></ssv:Parameter>
</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
</ssd:Component>
<ssd:Component name="cable" source="resources/UmbilicalCable.fmu"><ssd:Connectors>{cable}</ssd:Connectors></ssd:Component>
</ssd:Elements><ssd:Connections>{links}</ssd:Connections></ssd:System></ssd:SystemStructureDescription>
''')
    return folder


def fmpy_reference(models: Path) -> dict[str, float]:
    """The pair through fmpy in ecos's step sequence (module docstring)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    loaded = {}
    for name, model in (("vehicle", "UnderwaterVehicle"), ("cable", "UmbilicalCable")):
        md = read_model_description(str(models / f"{model}.fmu"))
        unzipped = extract(str(models / f"{model}.fmu"))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=name)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        loaded[name] = (fmu, {v.name: v.valueReference for v in md.modelVariables}, unzipped)
    (veh, vv, _), (cab, cv, _) = loaded["vehicle"], loaded["cable"]
    tether = [vv[f"tether_{a}"] for a in AXES]
    force_in = [vv[f"cable_force_{a}"] for a in AXES]
    end = [cv[f"end_{a}"] for a in AXES]
    force = [cv[f"end_force_{a}"] for a in AXES]
    try:
        veh.enterInitializationMode()
        cab.enterInitializationMode()
        veh.setReal([vv["tau_X"]], [THRUST])
        to_cable = to_vehicle = None

        def transfer():
            nonlocal to_cable, to_vehicle
            to_cable, to_vehicle = veh.getReal(tether), cab.getReal(force)

        def apply():
            if to_cable is not None:
                cab.setReal(end, to_cable)
                veh.setReal(force_in, to_vehicle)

        for _ in range(2):
            apply()
            transfer()
        veh.exitInitializationMode()
        cab.exitInitializationMode()
        transfer()
        apply()
        n = round(STOP / STEP)
        for k in range(n):
            apply()
            veh.doStep(k * STEP, STEP)
            cab.doStep(k * STEP, STEP)
            transfer()
            apply()
        values = dict(zip(("x", "z", "u"), veh.getReal([vv["x"], vv["z"], vv["u"]])))
        values.update(zip(("end_force_x", "end_force_z"), cab.getReal([cv["end_force_x"], cv["end_force_z"]])))
        return values
    finally:
        for fmu, _, unzipped in loaded.values():
            fmu.terminate()
            fmu.freeInstance()
            fmu.freeLibrary()
            shutil.rmtree(unzipped, ignore_errors=True)


def last_row(path: Path) -> dict[str, float]:
    rows = list(csv.reader(path.open(), skipinitialspace=True))
    names = [re.sub(r"\[.*\]$", "", h.strip()) for h in rows[0]]
    return {n: float(v) for n, v in zip(names, rows[-1])}


def test_the_vehicle_and_the_cable_run_in_ecos_with_a_clean_environment(ecos, models, tmp_path):
    system = write_pair(tmp_path / "pair", models)
    work = tmp_path / "run"
    work.mkdir()
    done = subprocess.run(["env", "-i", f"HOME={tmp_path}", "PATH=/usr/bin:/bin", str(ecos), "simulate",
                           "--path", str(system), "--stopTime", repr(STOP), "--stepSize", repr(STEP),
                           "--parameterSet", "start", "-l", "debug"],
                          cwd=work, capture_output=True, text=True, timeout=300)
    log = done.stdout + done.stderr
    assert done.returncode == 0, log[-3000:]
    bad = [line for line in log.splitlines() if re.search(r"fmi2(Error|Discard|Fatal)", line)]
    assert not bad, bad[:5]
    results = sorted(work.rglob("*.csv"))
    assert results, f"ecos wrote no CSV: {log[-1000:]}"
    row = last_row(results[0])
    assert row["time"] == pytest.approx(STOP)
    ours = fmpy_reference(models)
    assert ours["x"] > 1.0      # the vehicle moved: the comparison is not of two resting states
    for name, key in (("x", "vehicle::x"), ("z", "vehicle::z"), ("u", "vehicle::u"),
                      ("end_force_x", "cable::end_force_x"), ("end_force_z", "cable::end_force_z")):
        assert row[key] == pytest.approx(ours[name], abs=1e-6), name   # ecos prints 6 decimals
