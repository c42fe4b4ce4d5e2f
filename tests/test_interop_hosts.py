"""pythonfmu FMUs in other hosts: libcosim (in this process, in a Python subprocess, in a C process)
and a plain C FMI 2.0 host, on the probe mass-spring of tests/interop_fmus.

What is measured (the recipe is tethersim.interop.hostenv):
- a Python host (this process, any `python` subprocess) needs nothing: the interpreter provides
  the Python C API symbols the FMU binary leaves undefined;
- a C host fails at dlopen (`undefined symbol: _Py...`) unless libpython is preloaded, and then
  takes numpy from PYTHONPATH, not from the virtual environment it was started from;
- libcosim's fixedStep is the sample-all-then-set Jacobi scheme; with its nanosecond clock
  reproduced the trajectory matches a plain-Python recomputation bit for bit.

C hosts are compiled here with the system C compiler against fmpy's FMI 2.0 headers and the
libcosimc.so of the libcosimpy wheel; each test skips with the reason when a piece is missing.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from interop_fmus.probes import (MASS_DESCRIPTION, PYTHONFMU_EXIT_ABORT, SPRING_DESCRIPTION, CHostUnavailable,
                                 MassSpring, build_c_host, build_probes)
from tethersim.interop import hostenv, osp

pytestmark = pytest.mark.integration

N_STEPS = 25
SYSTEM = MassSpring()
LIBCOSIMPY_MISSING = "libcosimpy is not installed (pip install libcosimpy)"


def _libcosimpy():
    try:
        import libcosimpy  # noqa: F401
    except ImportError:
        pytest.skip(LIBCOSIMPY_MISSING)
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)  # the default level logs every FMI call
    return libcosimpy


@pytest.fixture(scope="module")
def probe_system(tmp_path_factory) -> Path:
    """Probe FMUs with their OSP model descriptions and an OspSystemStructure.xml, in one folder."""
    folder = tmp_path_factory.mktemp("interop_probes")
    fmus = build_probes(folder)
    osp.write_model_description(MASS_DESCRIPTION, folder)
    osp.write_model_description(SPRING_DESCRIPTION, folder)
    system = SYSTEM.system(fmus["InteropProbeMass"].name, fmus["InteropProbeSpring"].name)
    return osp.write_system_structure(system, folder)


def _value_references(fmu: Path) -> dict[str, int]:
    from fmpy import read_model_description

    return {v.name: v.valueReference for v in read_model_description(str(fmu)).modelVariables}


def _env_without_preload() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}


def test_probe_system_passes_the_osp_checks(probe_system):
    assert osp.check_system_file(probe_system) == []


def test_probe_system_with_a_broken_description_fails_the_osp_checks(probe_system, tmp_path):
    """Same files, but the spring's quasi-port declares its displacement in mm."""
    for path in probe_system.parent.iterdir():
        shutil.copy(path, tmp_path / path.name)
    spring = osp.read_model_description(tmp_path / SPRING_DESCRIPTION.file_name)
    port = spring.groups[0]
    mm_position = osp.VariableGroup("LinearDisplacement", port.groups[1].name,
                                    (osp.GroupVariable("x", "mm", "x"),))
    spring = osp.OspModelDescription(spring.model_name, (osp.VariableGroup(port.kind, port.name, groups=(
        port.groups[0], mm_position)),), spring.units + (osp.Unit.si("mm", factor=1e-3, m=1),))
    osp.write_model_description(spring, tmp_path)
    problems = osp.check_system_file(tmp_path / "OspSystemStructure.xml")
    assert [(p.rule, p.where) for p in problems] == [("connection-unit", "mass.x <-> spring.x")]


# --------------------------------------------------------------------------------------------------
# libcosim through libcosimpy: a Python host
# --------------------------------------------------------------------------------------------------
def test_libcosim_runs_the_osp_system_in_this_process(probe_system):
    _libcosimpy()
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    execution = CosimExecution.from_osp_config_file(str(probe_system))
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for name, i in index.items()}
    signals = [("mass", "x"), ("mass", "v"), ("spring", "F")]
    for simulator, variable in signals:
        observer.start_time_series(index[simulator], refs[simulator][variable], CosimVariableType.REAL)
    assert execution.step(N_STEPS)
    series = {s: observer.time_series_real_samples(index[s[0]], refs[s[0]][s[1]], 1, N_STEPS) for s in signals}

    step_ns = round(SYSTEM.step * 1e9)
    times, steps, _ = series[("mass", "x")]
    assert steps == list(range(1, N_STEPS + 1))
    assert times == [k * step_ns for k in steps]  # integer nanoseconds, never accumulated in floating point
    actual = np.array([series[s][2] for s in signals]).T
    # bit for bit against the recomputation with libcosim's step sizes
    np.testing.assert_array_equal(actual, np.array(SYSTEM.jacobi(N_STEPS, nanosecond_clock=True)))
    # against the constant step size our master uses: the few-ulp steps of the nanosecond clock
    # accumulate to a few 1e-16 relative over 25 steps
    np.testing.assert_allclose(actual, np.array(SYSTEM.jacobi(N_STEPS)), rtol=1e-13, atol=1e-15)
    assert not np.array_equal(actual, np.array(SYSTEM.jacobi(N_STEPS)))


SUBPROCESS_SCRIPT = """
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
log_output_level(CosimLogLevel.WARNING)
execution = CosimExecution.from_osp_config_file(sys.argv[1])
observer = CosimObserver.create_last_value()
execution.add_observer(observer)
index = {i.name.decode(): i.index for i in execution.slave_infos()}
refs = {v.name.decode(): v.reference for v in execution.slave_variables(index["mass"])}
ok = execution.step(int(sys.argv[2]))
print(json.dumps([ok] + observer.last_real_values(index["mass"], [refs["x"], refs["v"]])))
"""


def test_libcosim_in_a_python_subprocess_needs_no_preload(probe_system, tmp_path):
    _libcosimpy()
    done = subprocess.run([sys.executable, "-c", SUBPROCESS_SCRIPT, str(probe_system), str(N_STEPS)],
                          env=_env_without_preload(), cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode in (0, PYTHONFMU_EXIT_ABORT), done.stderr[-2000:]
    ok, x, v = json.loads(done.stdout.splitlines()[-1])   # the complete result, printed before exit
    assert ok is True
    assert (x, v) == SYSTEM.jacobi(N_STEPS, nanosecond_clock=True)[-1][:2]


# --------------------------------------------------------------------------------------------------
# C hosts: processes without Python
# --------------------------------------------------------------------------------------------------
def _c_host(kind: str, tmp_path_factory) -> Path:
    try:
        return build_c_host(kind, tmp_path_factory.mktemp("c_hosts"))
    except CHostUnavailable as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def fmi2_host(tmp_path_factory) -> Path:
    return _c_host("fmi2", tmp_path_factory)


@pytest.fixture(scope="module")
def cosim_host(tmp_path_factory) -> Path:
    _libcosimpy()
    return _c_host("cosim", tmp_path_factory)


@pytest.fixture(scope="module")
def spring_dir(probe_system, tmp_path_factory) -> tuple[Path, str]:
    """The spring FMU unzipped (a C host loads the binary from there) and its GUID."""
    from fmpy import read_model_description

    fmu = probe_system.parent / "InteropProbeSpring.fmu"
    folder = tmp_path_factory.mktemp("spring_unzipped")
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    return folder, read_model_description(str(fmu)).guid


def _run_fmi2_host(exe, spring_dir, env, extra) -> subprocess.CompletedProcess:
    folder, guid = spring_dir
    return subprocess.run([str(exe), str(folder), "InteropProbeSpring", guid, repr(SYSTEM.step), "3", *extra],
                          env=env, capture_output=True, text=True, timeout=120)


def _printed(done: subprocess.CompletedProcess) -> dict[str, str]:
    """The `name=value` lines of a host (libcosim's log lines start with '[')."""
    return dict(line.split("=", 1) for line in done.stdout.splitlines() if "=" in line and not line.startswith("["))


def test_c_host_without_libpython_fails_at_dlopen(fmi2_host, spring_dir):
    done = _run_fmi2_host(fmi2_host, spring_dir, _env_without_preload(), [])
    assert done.returncode == 1
    assert done.stdout.startswith("error: dlopen: ")
    assert "undefined symbol: _Py" in done.stdout or "undefined symbol: Py" in done.stdout


def test_c_host_with_the_recipe_runs_the_fmu_with_this_interpreters_numpy(fmi2_host, spring_dir):
    vrs = _value_references(spring_dir[0] / "modelDescription.xml")
    k, anchor, x = 2.5, 0.25, 0.75
    done = _run_fmi2_host(fmi2_host, spring_dir, hostenv.host_environment(), [
        f"set:{vrs['k']}={k!r}", f"set:{vrs['anchor']}={anchor!r}", f"set:{vrs['x']}={x!r}",
        f"real:{vrs['F']}", f"string:{vrs['numpy_file']}", f"string:{vrs['python_prefix']}"])
    assert done.returncode in (0, PYTHONFMU_EXIT_ABORT), done.stdout + done.stderr[-2000:]
    printed = _printed(done)
    assert float(printed[f"real:{vrs['F']}"]) == -k * (x - anchor)
    assert Path(printed[f"string:{vrs['numpy_file']}"]).resolve() == Path(np.__file__).resolve()
    assert printed[f"string:{vrs['python_prefix']}"] == sys.base_prefix


def test_c_host_with_libpython_only_does_not_see_the_virtual_environment(fmi2_host, spring_dir):
    if sys.prefix == sys.base_prefix:
        pytest.skip("the tests do not run in a virtual environment")
    vrs = _value_references(spring_dir[0] / "modelDescription.xml")
    env = dict(_env_without_preload(), LD_PRELOAD=str(hostenv.libpython_path()))
    done = _run_fmi2_host(fmi2_host, spring_dir, env, [f"string:{vrs['numpy_file']}"])
    printed = _printed(done)
    if f"string:{vrs['numpy_file']}" in printed:  # the base installation has a numpy of its own
        assert not Path(printed[f"string:{vrs['numpy_file']}"]).resolve().is_relative_to(Path(sys.prefix).resolve())
    else:  # no numpy outside the venv: the FMU cannot import its module
        assert done.returncode != 0 and "error: fmi2Instantiate" in done.stdout


def test_libcosim_c_host_without_libpython_cannot_load_the_fmu(cosim_host, probe_system):
    done = subprocess.run([str(cosim_host), str(probe_system), str(N_STEPS), "mass", "0"],
                          env=_env_without_preload(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 1
    # libcosim's log goes to stdout too, before the host's own error line
    lines = done.stdout.splitlines()
    assert lines[-1].startswith("error: cosim_osp_config_execution_create: ")
    assert any("Could not load the FMU binary" in line and "undefined symbol: _Py" in line for line in lines)


def test_libcosim_c_host_with_the_recipe_matches_the_recomputation(cosim_host, probe_system):
    vrs = _value_references(probe_system.parent / "InteropProbeMass.fmu")
    done = subprocess.run([str(cosim_host), str(probe_system), str(N_STEPS), "mass", str(vrs["x"]), str(vrs["v"])],
                          env=hostenv.host_environment(), capture_output=True, text=True, timeout=120)
    # libcosim unloads the FMU libraries itself before exit: no pythonfmu exit abort here
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    printed = _printed(done)
    x, v, _ = SYSTEM.jacobi(N_STEPS, nanosecond_clock=True)[-1]
    assert float(printed[f"mass.{vrs['x']}"]) == x
    assert float(printed[f"mass.{vrs['v']}"]) == v


def test_host_environment_recipe():
    env = hostenv.host_environment({"LD_PRELOAD": "/opt/other.so", "PYTHONPATH": "/opt/lib"})
    preload = env["LD_PRELOAD"].split(" ")
    assert preload[1:] == ["/opt/other.so"]
    assert Path(preload[0]).is_file() and "libpython" in Path(preload[0]).name
    assert env["PYTHONHOME"] == sys.base_prefix
    paths = env["PYTHONPATH"].split(os.pathsep)
    assert paths[-1] == "/opt/lib"
    assert any(Path(np.__file__).resolve().is_relative_to(Path(p).resolve()) for p in paths[:-1])
    assert env["OPENBLAS_NUM_THREADS"] == "1"                     # no BLAS thread pool beside the host's threads
    assert hostenv.host_environment({"OPENBLAS_NUM_THREADS": "4"})["OPENBLAS_NUM_THREADS"] == "4"   # a user's kept
    assert "export OPENBLAS_NUM_THREADS=1\n" in hostenv.shell_exports()


def test_shell_exports_run_the_c_host(fmi2_host, spring_dir, tmp_path):
    """`eval "$(python -m tethersim.interop.hostenv)"` in a shell, then the C host from that shell."""
    folder, guid = spring_dir
    vrs = _value_references(folder / "modelDescription.xml")
    script = (f'eval "$("{sys.executable}" -m tethersim.interop.hostenv)" && '
              f'"{fmi2_host}" "{folder}" InteropProbeSpring "{guid}" 0.1 1 set:{vrs["x"]}=2.0 real:{vrs["F"]}')
    env = dict(_env_without_preload(), PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    done = subprocess.run(["sh", "-c", script], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode in (0, PYTHONFMU_EXIT_ABORT), done.stdout + done.stderr[-2000:]
    assert float(_printed(done)[f"real:{vrs['F']}"]) == -4.0 * 2.0  # the probe's default k = 4, anchor = 0
