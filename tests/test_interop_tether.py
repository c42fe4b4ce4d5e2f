"""The standard system (models/TetheredVehicle.ssd) exported to OSP-IS and run in libcosim, against
tethersim's own master in the same coupling scheme (Jacobi).

The FMUs are built into a temporary folder with the .ssd and its .ssv files copied beside them
(nothing is written into models/). No manoeuvre table: OSP systems have none (libcosim would take
a scenario file), so both masters run the scenario's initial state, current and zero thrust.

Where the two differ by design:
- recording: libcosim's observer samples every variable right after the FMUs stepped, before the
  exchange; tethersim records after the exchange. Inputs and direct-feedthrough outputs therefore
  appear one row later in libcosim (its row k+1 is tethersim's row k); states align row by row.
- time: libcosim counts integer nanoseconds and passes h = t_k+1 - t_k, which differs from 0.05
  in the last bits at some steps; tethersim passes the constant h.
"""
from __future__ import annotations

import csv
import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tethersim.interop import container, export, osp, peers, tether

pytestmark = pytest.mark.integration

MODELS = Path(__file__).resolve().parents[1] / "models"
STOP, STEP = 10.0, 0.05
N_STEPS = round(STOP / STEP)
STATES = [f"vehicle.{n}" for n in ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")]
CABLE_INPUTS = [f"cable.end_{a}" for a in ("x", "y", "z", "vx", "vy", "vz")]
FORCES = [f"vehicle.cable_force_{a}" for a in ("x", "y", "z")]
# Measured on this system (10 s, h 0.05): states agree to 6.8e-15 of their range (vehicle.q), the
# cable's inputs to 3.1e-15, the forces the vehicle receives to 1.4e-14 of the range of the z force.
# Before the cable solver converged to the round-off floor, its result depended on the warm-start
# history within its old force_tolerance (1e-9 of |T(0)|), and the two masters' call histories part
# at initialisation: the forces were 2.3e-9 N apart and vehicle.q 2e-9 of its range, above 1e-9.
STATE_TOLERANCE = 1e-9
# The peers run the system with a sinking 0.10 N/m tether (pin_sinking_tether). With the default, slightly
# buoyant tether the two masters' histories end some solves in different shooting orientations, whose
# discrete maps give forces about 1e-7 apart (README, "Umbilical cable"): the states then part by 1.6e-8
# of their range in 10 s, which says how well the cable is solved, not how the peers run the FMUs.
SINKING = 0.10


def pin_sinking_tether(ssv: Path) -> None:
    """Add wet_weight = SINKING to the copied parameter set Cable.ssv."""
    text = ssv.read_text()
    line = f'    <ssv:Parameter name="wet_weight"><ssv:Real value="{SINKING}" unit="N/m"/></ssv:Parameter>\n'
    ssv.write_text(text.replace("  </ssv:Parameters>", line + "  </ssv:Parameters>", 1))

#: The stiffness-aware coupling's plain connections in the standard system: K (9), C (9), p_ref, v_ref (6).
COUPLING_LINKS = 24


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple[Path, object]:
    """(OspSystemStructure.xml path, master SystemDescription) in one folder with the FMUs."""
    from tethersim.master import read_system
    from test_master_system import built_fmus

    folder = built_fmus(tmp_path_factory.mktemp("tether_osp"))
    for path in [MODELS / "TetheredVehicle.ssd", *MODELS.glob("*.ssv")]:
        shutil.copy(path, folder / path.name)
    pin_sinking_tether(folder / "Cable.ssv")
    shutil.copytree(MODELS / "manoeuvres", folder / "manoeuvres")
    system = read_system(folder / "TetheredVehicle.ssd")
    plain = export.system_from_ssp(system, folder, STEP)
    models = {}
    for simulator in plain.simulators:
        interface = osp.FmuInterface.from_fmu(folder / simulator.source)
        description = tether.tether_model_description(interface.model_name)
        osp.write_model_description(description, folder)
        models[simulator.name] = osp.Model(interface, description)
    grouped = export.use_group_connections(plain, tether.tether_connections(), models)
    return osp.write_system_structure(grouped, folder), system


def test_exported_system_passes_the_osp_checks(exported):
    assert osp.check_system_file(exported[0]) == []


def test_exported_system_connects_exactly_what_the_ssd_connects(exported):
    path, system = exported
    written = osp.read_system_structure(path)
    # the two tether group connections; the stiffness-aware coupling as plain connections
    assert [c.group for c in written.connections].count(True) == 2
    models = {}
    for simulator in written.simulators:
        interface = osp.FmuInterface.from_fmu(path.parent / simulator.source)
        md_path = osp.find_model_description(interface.model_name, path.parent / simulator.source, path.parent)
        models[simulator.name] = osp.Model(interface, osp.read_model_description(md_path))
    pairs = set()
    for connection in written.connections:
        if not connection.group:
            pairs.add(frozenset((str(connection.a), str(connection.b))))
            continue
        for a, b, _, _ in osp.expand_group_connection(connection, models, []):
            pairs.add(frozenset((str(a), str(b))))
    ssd = {frozenset((str(c.start), str(c.end))) for c in system.connections
           if c.start.element is not None and c.end.element is not None}
    assert pairs == ssd
    # the current, a system connector in the .ssd, becomes an initial value of both FMUs
    for simulator in written.simulators:
        values = dict(simulator.initial_values)
        assert values["current_x"] == system.parameters["current_x"]


def _run_master(system, out: Path, algorithm: str = "jacobi", manoeuvre: Path | None = None,
                connection_start: str = "propagate") -> dict[str, np.ndarray]:
    """Our master's run of `system` (no input table, or the `manoeuvre` table interpolated linearly)."""
    from tethersim.master import RunSettings, simulate

    record = tuple(STATES + CABLE_INPUTS + FORCES)
    simulate(system, RunSettings(stop_time=STOP, step_size=STEP, algorithm=algorithm,
                                 inputs=() if manoeuvre is None else (manoeuvre,), interpolation="linear",
                                 output=out, record=record, progress=False, connection_start=connection_start))
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    columns = np.array(rows[1:], dtype=float).T
    return dict(zip(rows[0], columns))


def _run_libcosim(path: Path, scenario: Path | None = None) -> tuple[list[int], dict[str, np.ndarray]]:
    """libcosim's rows t_1 .. t_N (integer ns times) of the states, cable inputs and forces."""
    try:
        run = peers.run_libcosim(path, STATES + CABLE_INPUTS + FORCES, STEP, N_STEPS, scenario)
    except peers.PeerUnavailable as exc:
        pytest.skip(str(exc))
    return [round(t * 1e9) for t in run.times], run.series


def test_libcosim_matches_the_tethersim_master_in_jacobi(exported, tmp_path):
    path, system = exported
    master = _run_master(system, tmp_path / "master.csv")
    times, cosim = _run_libcosim(path)
    step_ns = round(STEP * 1e9)
    assert times == [k * step_ns for k in range(1, N_STEPS + 1)]
    np.testing.assert_allclose(master["time"][1:], np.array(times) / 1e9, rtol=0, atol=1e-12)
    for name in STATES:  # row k = t_k in both
        scale = np.max(np.abs(master[name]))
        gap = np.max(np.abs(master[name][1:] - cosim[name]))
        assert gap <= STATE_TOLERANCE * max(scale, 1e-300), f"{name}: {gap:.3e} against range {scale:.3e}"
    for name, tolerance in [(n, STATE_TOLERANCE) for n in CABLE_INPUTS + FORCES]:
        # libcosim row k+1 (sampled after step k+1, before the exchange) is tethersim's row k
        scale = np.max(np.abs(master[name]))
        gap = np.max(np.abs(master[name][1:-1] - cosim[name][1:]))
        if scale == 0.0:
            assert gap == 0.0, name
        else:
            assert gap <= tolerance * scale, f"{name}: {gap:.3e} against range {scale:.3e}"
    # the shift is real: unshifted, the inputs differ by a step's worth of motion
    assert np.max(np.abs(master["cable.end_x"][1:] - cosim["cable.end_x"])) > 1e-4
    # what a user does with libcosim's output: `tethersim compare` pairs the rows by time
    from tethersim import cli

    libcosim_csv = tmp_path / "libcosim.csv"
    np.savetxt(libcosim_csv, np.column_stack([np.array(times) / 1e9] + [cosim[n] for n in STATES]), delimiter=",",
               header=",".join(["time"] + STATES), comments="", fmt="%.17g")
    assert cli.main(["compare", str(tmp_path / "master.csv"), str(libcosim_csv), "--variables", *STATES]) == 0


@pytest.mark.parametrize("sequential, algorithm", [(False, "jacobi"), (True, "gauss-seidel")])
def test_fmucontainer_of_the_exported_system_matches_the_tethersim_master(exported, tmp_path, sequential, algorithm):
    """fmu-manipulation-toolbox's container run by fmpy: its parallel mode against tethersim's
    jacobi, -sequential (vehicle first, the "fmu" order) against gauss-seidel. Measured: the vehicle
    states agree to 4.4e-16 m (parallel) and 1.6e-16 of their range (sequential, 60 s)."""
    from fmpy import simulate_fmu

    path, system = exported
    exe = Path(sys.executable).parent / "fmucontainer"
    if not exe.is_file():
        pytest.skip("fmu-manipulation-toolbox's fmucontainer is not installed")
    written = osp.read_system_structure(path)
    models = {}
    for simulator in written.simulators:
        interface = osp.FmuInterface.from_fmu(path.parent / simulator.source)
        models[simulator.name] = osp.Model(interface, tether.tether_model_description(interface.model_name))
    fmu_name = f"TetheredContainer{'Sequential' if sequential else ''}.fmu"
    description = container.container_description(written, STATES, fmu_name, models, sequential)
    assert len(description["link"]) == 9 + COUPLING_LINKS
    (tmp_path / "container.json").write_text(json.dumps(description))
    done = subprocess.run([str(exe), "-container", str(tmp_path / "container.json"), "-fmu-directory", str(path.parent)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    fmu = path.parent / fmu_name
    if sequential:
        assert description["sequential"] is True
    names = [container.output_name(osp.Endpoint(*n.split("."))) for n in STATES]
    result = simulate_fmu(str(fmu), stop_time=STOP, step_size=STEP, output_interval=STEP, output=names)
    master = _run_master(system, tmp_path / "master.csv", algorithm)
    np.testing.assert_allclose(result["time"], master["time"], rtol=0, atol=1e-12)
    for name, column in zip(STATES, names):
        scale = np.max(np.abs(master[name]))
        gap = np.max(np.abs(master[name] - result[column]))
        assert gap <= 1e-12 * max(scale, 1e-300), f"{name}: {gap:.3e} against range {scale:.3e}"


def _flat(exported):
    path, _ = exported
    written = osp.read_system_structure(path)
    models = {}
    for simulator in written.simulators:
        interface = osp.FmuInterface.from_fmu(path.parent / simulator.source)
        models[simulator.name] = osp.Model(interface, tether.tether_model_description(interface.model_name))
    return written, models


def test_libcosim_runs_the_flat_ssd_and_ssp_like_the_osp_system(exported, tmp_path):
    """libcosim's SSP loader on the flat description (models/TetheredVehicle.ssd itself is refused
    for its system connectors: "No such node (<xmlattr>.startElement)"). Final states against
    tethersim's jacobi."""
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
    except ImportError:
        pytest.skip("libcosimpy is not installed (pip install libcosimpy)")
    from tethersim.interop import ssd

    path, system = exported
    # the pin: libcosim still refuses our own file (a libcosim that reads system connectors shows here)
    log_output_level(CosimLogLevel.FATAL)
    with pytest.raises(AssertionError, match="Unable to create execution"):
        CosimExecution.from_ssp_file(str(path.parent / "TetheredVehicle.ssd"), step_size=round(STEP * 1e9))
    from libcosimpy._internal import get_last_error_message

    assert "startElement" in get_last_error_message()
    written, models = _flat(exported)
    flat_ssd = path.parent / "Flat.ssd"
    flat_ssd.write_bytes(ssd.flat_ssd_xml(written, models, "TetheredVehicle"))
    flat_ssp = ssd.write_ssp(written, models, path.parent, tmp_path / "TetheredVehicle.ssp", "TetheredVehicle")
    master = _run_master(system, tmp_path / "master.csv")
    log_output_level(CosimLogLevel.WARNING)
    for source in (flat_ssd, flat_ssp):
        execution = CosimExecution.from_ssp_file(str(source), step_size=round(STEP * 1e9))
        observer = CosimObserver.create_last_value()
        execution.add_observer(observer)
        index = {info.name.decode(): info.index for info in execution.slave_infos()}
        refs = {v.name.decode(): v.reference for v in execution.slave_variables(index["vehicle"])}
        assert execution.step(N_STEPS)
        names = [n.split(".")[1] for n in STATES]
        final = observer.last_real_values(index["vehicle"], [refs[n] for n in names])
        for name, value in zip(STATES, final):
            scale = np.max(np.abs(master[name]))
            assert abs(value - master[name][-1]) <= STATE_TOLERANCE * max(scale, 1e-300), (source.name, name)


def test_fmpy_simulate_ssp_starts_the_tether_system_with_the_ends_together(exported, tmp_path):
    """fmpy.ssp sets every connector to 0.0 before the first step: the cable then gets its vehicle
    end at (0, 0, 0), on its top end. Until 2026-12-24 it refused that step (fmi2Discard) and fmpy
    raised; now it answers with the limit of ends together (the cable folded in half in the current,
    exact for coincident ends, with a Warning), so the run goes through, and the vehicle receives that
    one force in the second step. Pinned here so that a change on either side shows."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    from tethersim.interop import ssd

    path, _ = exported
    written, models = _flat(exported)
    flat_ssp = ssd.write_ssp(written, models, path.parent, tmp_path / "TetheredVehicle.ssp", "TetheredVehicle")
    (tmp_path / "all.ssv").write_bytes(ssd.parameter_set_xml(written))
    result = simulate_ssp(str(flat_ssp), stop_time=1.0, step_size=STEP,
                          parameter_set=read_ssv(str(tmp_path / "all.ssv")))
    assert len(result) == round(1.0 / STEP)   # fmpy.ssp ends its rows one step before the stop time
    assert all(np.all(np.isfinite(result[name])) for name in result.dtype.names)


def test_fmpy_simulate_ssp_matches_the_master_with_zero_connection_start_in_the_tether_frame(exported, tmp_path):
    """fmpy.ssp runs the system once the earth frame is centred on the tether point's start (then
    "every connector starts at 0" is the true initial end position, peers.centred_on_tether_point).
    The only difference left is by design: in the first step the vehicle gets no cable force. Our
    master's Jacobi with connection_start="zero" does the same, and the two agree row by row (fmpy's
    row k, labelled t_k, holds t_k+1: peers.run_fmpy_ssp relabels it). With our default start
    (propagated initial values) the same comparison differs by far more than the tolerance."""
    from tethersim.interop.bundle import export_system

    _, system = exported
    centred, offset = peers.centred_on_tether_point(system)
    assert offset[2] > 29.0  # the vehicle starts 30 m deep: the standard frame puts its tether end far from 0
    files = export_system(dataclasses.replace(centred, experiment=dataclasses.replace(system.experiment, input=None)),
                          tmp_path / "export", STEP)
    fmpy_run = peers.run_fmpy_ssp(files.ssp, files.parameter_set, STATES, STOP, STEP)
    n = min(len(fmpy_run.times), N_STEPS)  # fmpy accumulates time: it may add a step at the end
    np.testing.assert_allclose(fmpy_run.times[:n], STEP * np.arange(1, n + 1), rtol=0, atol=1e-9)
    zero = _run_master(centred, tmp_path / "zero.csv", connection_start="zero")
    propagated = _run_master(centred, tmp_path / "propagated.csv")
    standard = _run_master(system, tmp_path / "standard.csv")
    for name in STATES:
        scale = np.max(np.abs(zero[name]))
        gap = np.max(np.abs(zero[name][1:n + 1] - fmpy_run.series[name][:n]))
        assert gap <= STATE_TOLERANCE * max(scale, 1e-300), f"{name}: {gap:.3e} against range {scale:.3e}"
    gap_x = np.max(np.abs(propagated["vehicle.x"][1:n + 1] - fmpy_run.series["vehicle.x"][:n]))
    assert gap_x > 1e-4 * np.max(np.abs(propagated["vehicle.x"]))
    # and the centred frame is the standard motion translated
    np.testing.assert_allclose(propagated["vehicle.z"], standard["vehicle.z"] - offset[2], rtol=0, atol=1e-9)


def test_fmpy_simulate_ssp_runs_the_manoeuvre_from_system_inputs_one_step_late(exported, tmp_path):
    """fmpy.ssp drives only system inputs: export_system writes <name>_fmpy.ssp with one system input
    per table column. fmpy.ssp moves a system input to the component in the exchange after the step,
    so the thrusters get the table's value of t_k-1 in step k. Our master with the table delayed by
    one step (peers.delayed_table) and connection_start="zero" gives the same run (measured 3e-13 of
    range over 60 s at 0.1 s, bench_interop); with the table on time it does not."""
    from tethersim.interop.bundle import export_system

    _, system = exported
    manoeuvre = MODELS / "manoeuvres" / "surge.csv"
    centred, _ = peers.centred_on_tether_point(
        dataclasses.replace(system, experiment=dataclasses.replace(system.experiment, input=manoeuvre)))
    files = export_system(centred, tmp_path / "export", STEP)
    assert files.fmpy_ssp.name == "TetheredVehicle_fmpy.ssp"
    fmpy_run = peers.run_fmpy_ssp(files.fmpy_ssp, files.parameter_set, STATES, STOP, STEP, manoeuvre)
    n = min(len(fmpy_run.times), N_STEPS)
    delayed = peers.delayed_table(manoeuvre, STEP, tmp_path / "delayed.csv")
    late = _run_master(centred, tmp_path / "late.csv", manoeuvre=delayed, connection_start="zero")
    on_time = _run_master(centred, tmp_path / "on_time.csv", manoeuvre=manoeuvre, connection_start="zero")
    for name in STATES:
        scale = np.max(np.abs(late[name]))
        gap = np.max(np.abs(late[name][1:n + 1] - fmpy_run.series[name][:n]))
        assert gap <= STATE_TOLERANCE * max(scale, 1e-300), f"{name}: {gap:.3e} against range {scale:.3e}"
    assert np.max(np.abs(on_time["vehicle.u"][1:n + 1] - fmpy_run.series["vehicle.u"][:n])) > 1e-4
    assert fmpy_run.series["vehicle.x"][n - 1] - fmpy_run.series["vehicle.x"][0] > 1.0  # the thrust did act


def test_export_in_the_tether_frame_from_the_command_line_runs_in_fmpy_ssp(exported, tmp_path, capsys):
    from tethersim import cli

    path, _ = exported
    out = tmp_path / "export"
    code = cli.main(["export", str(out), str(path.parent / "TetheredVehicle.ssd"), "--tether-frame", "--step",
                     str(STEP)])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert "minus the tether point's start [-0.2, 0.0, 29.9]" in printed.err
    run = peers.run_fmpy_ssp(out / "TetheredVehicle.ssp", out / "TetheredVehicle_parameters.ssv", ["vehicle.z"],
                             1.0, STEP)
    assert len(run.times) >= round(1.0 / STEP) and abs(run.series["vehicle.z"][0] - 0.1) < 1e-3


def test_export_system_writes_one_folder_that_the_peers_load(exported, tmp_path):
    from tethersim.interop.bundle import export_system

    _, system = exported
    manoeuvres = tmp_path / "system" / "manoeuvres"
    manoeuvres.mkdir(parents=True)
    shutil.copy(MODELS / "manoeuvres" / "surge.csv", manoeuvres / "surge.csv")
    assert system.experiment.input.name == "surge.csv"
    with_table = dataclasses.replace(system, experiment=dataclasses.replace(system.experiment,
                                                                            input=manoeuvres / "surge.csv"))
    files = export_system(with_table, tmp_path / "export", STEP)
    assert json.loads(files.scenario.read_text())["end"] == system.experiment.stop_time
    assert sorted(p.name for p in files.fmus) == ["UmbilicalCable.fmu", "UnderwaterVehicle.fmu"]
    assert sorted(p.name for p in files.osp_model_descriptions) == [
        "UmbilicalCable_OspModelDescription.xml", "UnderwaterVehicle_OspModelDescription.xml"]
    assert osp.check_system_file(files.osp_system) == []
    written = osp.read_system_structure(files.osp_system)
    assert [s.source for s in written.simulators] == ["UnderwaterVehicle.fmu", "UmbilicalCable.fmu"]
    assert sorted(c.group for c in written.connections) == [False] * COUPLING_LINKS + [True, True]
    description = json.loads(files.container.read_text())
    assert len(description["link"]) == 9 + COUPLING_LINKS
    assert ["UnderwaterVehicle.fmu", "x", "vehicle_x"] in description["output"]
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    except ImportError:
        return  # the files are checked above; loading them needs libcosimpy
    log_output_level(CosimLogLevel.WARNING)
    assert CosimExecution.from_osp_config_file(str(files.osp_system)).step(2)
    assert CosimExecution.from_ssp_file(str(files.ssp), step_size=round(STEP * 1e9)).step(2)


def test_exported_container_takes_the_manoeuvre_as_fmpy_input(exported, tmp_path):
    """export_system exposes the inputs of the default experiment's table as container inputs; fmpy
    drives them from the table (peers.container_input) and the parallel container then follows
    tethersim's jacobi with the table. Measured: 2.2e-16 of range over 5 s at 0.1 s (bench_interop)."""
    from tethersim.interop.bundle import export_system

    _, system = exported
    manoeuvre = MODELS / "manoeuvres" / "surge.csv"
    with_table = dataclasses.replace(system, experiment=dataclasses.replace(system.experiment, input=manoeuvre))
    files = export_system(with_table, tmp_path / "export", STEP)
    description = json.loads(files.container.read_text())
    assert [row[0] for row in description["input"]] == [f"vehicle_tau_{n}" for n in "XYZKMN"]
    try:
        fmu = peers.build_container(description, files.folder, tmp_path / "container")
    except peers.PeerUnavailable as exc:
        pytest.skip(str(exc))
    outputs = {name: container.output_name(osp.Endpoint(*name.split("."))) for name in STATES}
    run = peers.run_container(fmu, outputs, STOP, STEP, peers.container_input(manoeuvre, STOP))
    master = _run_master(system, tmp_path / "master.csv", manoeuvre=manoeuvre)
    np.testing.assert_allclose(run.times, master["time"], rtol=0, atol=1e-12)
    for name in STATES:
        scale = np.max(np.abs(master[name]))
        gap = np.max(np.abs(master[name] - run.series[name]))
        assert gap <= 1e-12 * max(scale, 1e-300), f"{name}: {gap:.3e} against range {scale:.3e}"
    unforced = _run_master(system, tmp_path / "unforced.csv")
    assert abs(master["vehicle.x"][-1] - unforced["vehicle.x"][-1]) > 0.1


def test_cross_check_layout_of_both_fmus_resimulates_within_the_band(exported, tmp_path):
    """Both FMUs in the FMI cross-check layout (references from the cores), accepted by fmpy's
    vendor-repository check, re-simulated by fmpy from their _in.csv and _ref.opt: inside the
    cross-check band, and equal to the core reference to 1e-9 of each signal's range (measured:
    5e-15 for the vehicle, 2e-15 for the cable)."""
    from fmpy import simulate_fmu
    from fmpy.cross_check import validate_result
    from fmpy.cross_check.validate_vendor_repo import read_csv, validate_test_fmu
    from fmpy.util import read_ref_opt_file

    from tethersim.interop.tether_crosscheck import write_tether_cross_check

    folder = exported[0].parent
    models = write_tether_cross_check(tmp_path, folder / "UnderwaterVehicle.fmu", folder / "UmbilicalCable.fmu",
                                      "0.1.0")
    assert [m.relative_to(tmp_path).as_posix() for m in models] == [
        "fmus/2.0/cs/linux64/tethersim/0.1.0/UnderwaterVehicle", "fmus/2.0/cs/linux64/tethersim/0.1.0/UmbilicalCable"]
    for model_dir in models:
        model = model_dir.name
        assert validate_test_fmu(str(model_dir)) == []
        options = read_ref_opt_file(str(model_dir / f"{model}_ref.opt"))
        reference = read_csv(str(model_dir / f"{model}_ref.csv"))
        result = simulate_fmu(str(model_dir / f"{model}.fmu"), start_time=options["StartTime"],
                              stop_time=options["StopTime"], step_size=options["StepSize"],
                              input=read_csv(str(model_dir / f"{model}_in.csv")),
                              output=list(reference.dtype.names[1:]))
        assert validate_result(result, reference, options["StartTime"], options["StopTime"]) is None
        np.testing.assert_allclose(result["time"], reference["time"], rtol=0, atol=1e-12)
        for name in reference.dtype.names[1:]:
            scale = np.max(np.abs(reference[name]))
            gap = np.max(np.abs(result[name] - reference[name]))
            assert gap <= 1e-9 * max(scale, 1e-300), f"{model}.{name}: {gap:.3e} against range {scale:.3e}"


def test_libcosim_with_the_surge_manoeuvre_through_an_override_manipulator(exported, tmp_path):
    """OSP systems carry no time table: here libcosim's override manipulator sets the thruster
    inputs from models/manoeuvres/surge.csv (tethersim's own TimeTable, linear) before each step,
    which is when tethersim's master sets them. Measured over 60 s: 1.2e-10 of range."""
    try:
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver
    except ImportError:
        pytest.skip("libcosimpy is not installed (pip install libcosimpy)")
    from tethersim.master.inputs import TimeTable

    path, system = exported
    manoeuvre = MODELS / "manoeuvres" / "surge.csv"
    master = _run_master(system, tmp_path / "master.csv", manoeuvre=manoeuvre)

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_osp_config_file(str(path))
    observer = CosimObserver.create_time_series(buffer_size=2 * N_STEPS)
    execution.add_observer(observer)
    override = CosimManipulator.create_override()
    execution.add_manipulator(override)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index["vehicle"])}
    for name in STATES:
        observer.start_time_series(index["vehicle"], refs[name.split(".")[1]], CosimVariableType.REAL)
    table = TimeTable.from_csv(manoeuvre, "linear")
    driven = [refs[column.split(".")[1]] for column in table.columns]
    values = np.zeros(len(driven))
    for k in range(N_STEPS):
        table.evaluate(k * STEP, values)
        override.slave_real_values(index["vehicle"], driven, values.tolist())
        assert execution.step(1)
    for name in STATES:
        series = np.array(observer.time_series_real_samples(index["vehicle"], refs[name.split(".")[1]], 1, N_STEPS)[2])
        scale = np.max(np.abs(master[name]))
        gap = np.max(np.abs(series - master[name][1:]))
        assert gap <= STATE_TOLERANCE * max(scale, 1e-300), f"{name}: {gap:.3e} against range {scale:.3e}"
    # the manoeuvre matters: without it the vehicle ends elsewhere
    unforced = _run_master(system, tmp_path / "unforced.csv")
    assert abs(master["vehicle.x"][-1] - unforced["vehicle.x"][-1]) > 0.1


def test_libcosim_runs_the_surge_manoeuvre_from_an_exported_scenario_file(exported, tmp_path):
    """The manoeuvre CSV written as a libcosim scenario (tethersim.interop.scenario) and loaded by
    libcosim's scenario manager: the same trajectory as tethersim's jacobi with the table."""
    from tethersim.interop.scenario import write_scenario

    path, system = exported
    manoeuvre = MODELS / "manoeuvres" / "surge.csv"
    scenario = write_scenario(manoeuvre, tmp_path / "surge_scenario.json", STEP, STOP)
    events = json.loads(scenario.read_text())["events"]
    # the 2 s ramp of tau_X is one event per step, the other columns one event each (their 0 at t0)
    assert sum(e["variable"] == "tau_X" for e in events) == round(2.0 / STEP) + 1
    assert sum(e["variable"] != "tau_X" for e in events) == 5

    master = _run_master(system, tmp_path / "master.csv", manoeuvre=manoeuvre)
    _, cosim = _run_libcosim(path, scenario)
    for name in STATES:
        scale = np.max(np.abs(master[name]))
        gap = np.max(np.abs(cosim[name] - master[name][1:]))
        assert gap <= STATE_TOLERANCE * max(scale, 1e-300), f"{name}: {gap:.3e} against range {scale:.3e}"


def test_a_c_process_runs_the_osp_system_through_libcosim_with_the_recipe(exported, tmp_path):
    """The real FMUs in a process without Python: libcosim's C API (tests/interop_fmus/
    interop_cosim_host.c) with tethersim.interop.hostenv's LD_PRELOAD/PYTHONHOME/PYTHONPATH. The
    final vehicle position equals the one libcosimpy computes in this process, bit for bit."""
    from interop_fmus.probes import PYTHONFMU_EXIT_ABORT, CHostUnavailable, build_c_host

    from tethersim.interop import hostenv

    try:
        host = build_c_host("cosim", tmp_path)
    except CHostUnavailable as exc:
        pytest.skip(str(exc))
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    path, _ = exported
    from fmpy import read_model_description

    variables = read_model_description(str(path.parent / "UnderwaterVehicle.fmu")).modelVariables
    refs = {v.name: v.valueReference for v in variables}
    done = subprocess.run([str(host), str(path), str(N_STEPS), "vehicle", str(refs["x"]), str(refs["z"])],
                          env=hostenv.host_environment(), capture_output=True, text=True, timeout=300)
    # 0, or pythonfmu 0.7's abort at exit after the results are out (PYTHONFMU_EXIT_ABORT): this host met it in
    # 5 of 1,300 runs on 2026-12-23 (glibc: "corrupted double-linked list", detected in the exit destructor of
    # numpy's libgfortran), a CI run among them; what it printed before is complete and checked below, bit for bit
    heap_check = "corrupted" in done.stderr or "free()" in done.stderr
    aborted_at_exit = done.returncode == PYTHONFMU_EXIT_ABORT and heap_check
    assert done.returncode == 0 or aborted_at_exit, done.stdout[-2000:] + done.stderr[-2000:]
    printed = dict(line.split("=", 1) for line in done.stdout.splitlines() if "=" in line and not line.startswith("["))
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_osp_config_file(str(path))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}["vehicle"]
    assert execution.step(N_STEPS)
    x, z = observer.last_real_values(index, [refs["x"], refs["z"]])
    assert float(printed[f"vehicle.{refs['x']}"]) == x
    assert float(printed[f"vehicle.{refs['z']}"]) == z


def test_osp_check_against_what_libcosim_itself_refuses(exported, tmp_path):
    """Three broken systems: where libcosim refuses to load, the check names the same fault; a port
    connected to a quasi-port (tether velocity into the cable's end position) libcosim loads without
    a word, the check refuses it."""
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy._internal import get_last_error_message
    except ImportError:
        pytest.skip("libcosimpy is not installed (pip install libcosimpy)")
    path, _ = exported
    system = osp.read_system_structure(path)

    def group(a: str, b: str) -> osp.Connection:
        return osp.Connection(osp.Endpoint("vehicle", a), osp.Endpoint("cable", b), group=True)

    cases = [
        ("both_ports", system.connections + (group("tether_port", "end_port"),), "input-connected-twice",
         "Target variable is already connected"),
        ("unknown_group", (group("tether_port", "winch_port"),), "unknown-group", "has different size [2]"),
        ("port_to_quasi_port", (group("tether_port", "end_quasi_port"),), "connection-group-type", None),
    ]
    log_output_level(CosimLogLevel.FATAL)  # the refusals are expected
    for name, connections, rule, libcosim_message in cases:
        broken = osp.write_system_structure(dataclasses.replace(system, connections=connections),
                                            path.parent / f"broken_{name}.xml")
        assert rule in {p.rule for p in osp.check_system_file(broken)}, name
        if libcosim_message is None:
            assert CosimExecution.from_osp_config_file(str(broken)).num_slaves() == 2, name
        else:
            with pytest.raises(AssertionError):
                CosimExecution.from_osp_config_file(str(broken))
            assert libcosim_message in get_last_error_message(), name
    log_output_level(CosimLogLevel.WARNING)
