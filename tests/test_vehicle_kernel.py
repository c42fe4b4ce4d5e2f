"""The vehicle core's optional C kernel (tethersim/cores/vehicle_kernel.c) against the pure-Python RK4 step.

The kernel ports _xdot and rk4_integrate to give the same BITS, so every comparison here is exact (IEEE
bit patterns, -0.0 told from 0.0). It is compiled into a temporary folder and found there by a copy of
vehicle.py loaded under a unique module name, beside a second copy loaded with TETHERSIM_VEHICLE_KERNEL=0:
the "kernel" and the "reference" cores. The reference is the Python code itself.
"""
from __future__ import annotations

import math
import os
import random
import struct
import sys
import zipfile
from pathlib import Path

import pytest
from core_loading import load_core_copy

from tethersim.cores import vehicle
from tethersim.fmus import build as fmubuild, kernelbuild


def _bits(values) -> list[int]:
    return [struct.unpack("<q", struct.pack("<d", float(v)))[0] for v in values]


def _load_core_copy(folder: Path, kernel_enabled: bool):
    return load_core_copy(Path(vehicle.__file__), folder, vehicle.KERNEL_ENVIRONMENT_VARIABLE, kernel_enabled)


@pytest.fixture(scope="module")
def cores(tmp_path_factory):
    """(kernel core, pure-Python core), copies of vehicle.py beside a freshly compiled kernel."""
    if kernelbuild.c_compiler() is None:
        pytest.skip("no C compiler (CC, sysconfig CC, cc, gcc): the vehicle kernel cannot be built")
    folder = tmp_path_factory.mktemp("vehicle_kernel")
    built = kernelbuild.build_kernel(folder / vehicle.KERNEL_FILENAME, kernelbuild.VEHICLE_KERNEL_SOURCE)
    assert built is not None, "a C compiler exists but the vehicle kernel did not compile (see log)"
    fast, reference = _load_core_copy(folder, True), _load_core_copy(folder, False)
    assert fast.KERNEL == built.resolve(), fast.KERNEL_STATUS
    assert reference.KERNEL is None and "disabled" in reference.KERNEL_STATUS
    return fast, reference


def _random_step(rng: random.Random, core):
    """Random state, inputs, step and sub-step, and a linearisation (none, plain, with a secant, with its
    curvature)."""
    x = ([rng.uniform(-80, 80) for _ in range(3)] + [rng.uniform(-1.0, 1.0), rng.uniform(-1.5, 1.5),
                                                       rng.uniform(-10, 10)]
         + [rng.uniform(-2, 2) for _ in range(3)] + [rng.uniform(-1.5, 1.5) for _ in range(3)])
    tau = [rng.uniform(-80, 80) for _ in range(6)]
    fn = [rng.uniform(-200, 200) for _ in range(3)]
    vc = [rng.uniform(-1.5, 1.5) for _ in range(3)]
    kind = rng.randrange(4)
    lin = None
    if kind:
        secant = None if kind == 1 else (tuple(rng.uniform(-500, 500) for _ in range(9)),
                                         tuple(rng.uniform(-1, 1) for _ in range(3)))
        if kind == 3:   # with the curvature
            secant = (*secant, tuple(rng.uniform(-2000, 2000) for _ in range(9)))
        lin = core.CableLinearisation(tuple(rng.uniform(-3000, 3000) for _ in range(9)),
                                      tuple(rng.uniform(-80, 80) for _ in range(9)),
                                      tuple(rng.uniform(-80, 80) for _ in range(3)),
                                      tuple(rng.uniform(-2, 2) for _ in range(3)), secant)
    return x, tau, fn, vc, lin, rng.choice([0.05, 0.1, 0.2, 0.037, 0.3, 1.0]), \
        rng.choice([0.05, 0.01, 0.028, 0.1, 0.0131])


def test_the_kernel_step_is_the_python_step_bit_for_bit(cores):
    """3,000 random steps, 1 to 100 sub-steps, all four kinds of coupling, pitches beyond the limit too."""
    fast, reference = cores
    rng = random.Random(20261217)
    params = fast.VehicleParams()
    md = fast._model(params)
    compared = raised = 0
    for _ in range(3000):
        x, tau, fn, vc, lin, h, sub = _random_step(rng, fast)
        got = fast._kernel_step(md, x, h, sub, tau, fn, vc, lin)
        try:
            want = reference.rk4_integrate(lambda _t, s: reference._xdot(md, s, tau, fn, vc, lin), 0.0, x, h, sub)
        except reference.AttitudeSingularityError:
            assert got is None          # the kernel hands a pitch beyond the limit back to Python
            raised += 1
            continue
        assert got is not None and _bits(got) == _bits(want)
        compared += 1
    assert compared > 600 and raised > 50, (compared, raised)


def test_a_run_of_vehicle_steps_is_the_same_with_and_without_the_kernel(cores):
    """The public Vehicle.step, 60 s of a turning surge with a linearised cable stiffening along the way (the
    secant and its curvature taken from step to step), a current, and the sub-step shortened by the
    stiffness: the same states to the last bit."""
    fast, reference = cores
    runs = []
    for core in cores:
        v = core.Vehicle(core.VehicleParams(), eta0=(1.0, -2.0, 30.0, 0.0, 0.0, 0.3))
        states = []
        for k in range(600):
            t = 0.1 * k
            p, vel = v.tether_position(), v.tether_velocity()
            lin = core.CableLinearisation((-40.0, 0.0, 1.0, 0.0, -40.0, 0.0, 2.0, 0.0, -900.0 - 50.0 * k * k / 3600.0),
                                          (-3.0, 0.0, 0.0, 0.0, -3.0, 0.0, 0.0, 0.0, -6.0), tuple(p), tuple(vel))
            v.step(t, 0.1, (30.0, 0.0, 5.0, 0.0, 0.0, 2.0 * math.sin(0.2 * t)), (-5.0, 1.0, -20.0), (0.3, 0.1, 0.0), lin)
            states.append(v.x.tolist())
        runs.append(states)
    assert [_bits(s) for s in runs[0]] == [_bits(s) for s in runs[1]]
    assert abs(runs[0][-1][0] - 1.0) > 1.0       # the vehicle went somewhere


def test_a_pitch_beyond_the_limit_raises_as_in_python(cores):
    fast, _ = cores
    v = fast.Vehicle(fast.VehicleParams(), eta0=(0, 0, 10, 0, math.radians(88.9), 0), nu0=(0, 0, 0, 0, 2.0, 0))
    with pytest.raises(fast.AttitudeSingularityError):
        v.step(0.0, 0.1, (0,) * 6, (0, 0, 0), (0, 0, 0))
    assert v.eta[4] == pytest.approx(math.radians(88.9))   # state unchanged


def test_a_kernel_of_another_abi_is_refused_and_python_runs(tmp_path):
    if kernelbuild.c_compiler() is None:
        pytest.skip("no C compiler")
    source = tmp_path / "vehicle_kernel.c"
    text = kernelbuild.VEHICLE_KERNEL_SOURCE.read_text()
    source.write_text(text.replace("#define VEHICLE_KERNEL_ABI", "#define VEHICLE_KERNEL_ABI 99 //"))
    assert kernelbuild.build_kernel(tmp_path / vehicle.KERNEL_FILENAME, source) is not None
    module = _load_core_copy(tmp_path, True)
    assert module.KERNEL is None and "ABI 99" in module.KERNEL_STATUS
    v = module.Vehicle(module.VehicleParams())
    v.step(0.0, 0.1, (10.0, 0, 0, 0, 0, 0), (0, 0, 0), (0, 0, 0))
    assert v.nu[0] > 0


_FMU_RUN = """
import json, sys
from fmpy import simulate_fmu
fmu, prefix = sys.argv[1], sys.argv[2]
result = simulate_fmu(fmu, stop_time=3.0, output_interval=0.1, output=["x", "z", "u", "q"],
                      start_values={"tau_X": 20.0, "tau_Y": 3.0, "tau_Z": 4.0, "tau_K": 0.5, "tau_M": 0.7,
                                    "tau_N": 2.0, "current_x": 0.3, "current_y": -0.2})
core = next(m for n, m in sys.modules.items() if n.startswith(prefix) and n.endswith("_core"))
print(json.dumps({"status": core.KERNEL_STATUS, "kernel": core.KERNEL is not None,
                  "values": [float(result[n][-1]) for n in ("x", "z", "u", "q")]}), flush=True)
import os
os._exit(0)   # no interpreter finalisation: pythonfmu 0.7 can abort at exit (see test_fmu_integration's host)
"""


@pytest.mark.integration
def test_the_vehicle_fmu_bundles_the_kernel_and_gives_the_bits_of_its_python_core(cores, tmp_path):
    """The FMU run twice in fresh processes, its bundled kernel loaded and then switched off
    (TETHERSIM_VEHICLE_KERNEL=0): the same outputs to the last bit."""
    import json
    import subprocess

    spec = next(s for s in fmubuild.SPECS if s.model_identifier == "UnderwaterVehicle")
    fmu = fmubuild.build_fmu(spec, tmp_path, validate=False)
    with zipfile.ZipFile(fmu) as zf:
        assert f"resources/{vehicle.KERNEL_FILENAME}" in zf.namelist()
    runs = []
    for switch in ("1", "0"):
        env = {**os.environ, vehicle.KERNEL_ENVIRONMENT_VARIABLE: switch}
        done = subprocess.run([sys.executable, "-c", _FMU_RUN, str(fmu), spec.prefix], env=env,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    assert runs[0]["kernel"] and "resources" in runs[0]["status"], runs[0]["status"]
    assert not runs[1]["kernel"] and "disabled" in runs[1]["status"]
    assert _bits(runs[0]["values"]) == _bits(runs[1]["values"])
    assert runs[0]["values"][0] > 0.5       # it surged


def test_the_in_tree_kernel_if_built_equals_python():
    """The kernel the in-process core loaded (fmu_src/tethersim/cores, built by build_fmu.py) is not stale:
    the tests and benchmarks that run the vehicle core in this process get the Python path's bits."""
    if vehicle.KERNEL is None:
        pytest.skip(f"in-tree vehicle kernel not in use: {vehicle.KERNEL_STATUS}")
    rng = random.Random(7)
    md = vehicle._model(vehicle.VehicleParams())
    for _ in range(300):
        x, tau, fn, vc, lin, h, sub = _random_step(rng, vehicle)
        got = vehicle._kernel_step(md, x, h, sub, tau, fn, vc, lin)
        if got is not None:
            want = vehicle.rk4_integrate(lambda _t, s: vehicle._xdot(md, s, tau, fn, vc, lin), 0.0, x, h, sub)
            assert _bits(got) == _bits(want)
