"""The cable core's optional C kernel (tethersim/cores/cable_kernel.c) against the pure-Python integrator.

The kernel is a port of cable._integrate (record=None) meant to give the same BITS, so every comparison
here is exact: floats by their IEEE bit pattern (struct), which also tells -0.0 from 0.0. The kernel is
compiled into a temporary folder and found there by a copy of cable.py loaded under a unique module
name, beside a second copy loaded with TETHERSIM_CABLE_KERNEL=0 (pure Python): the two are the
"kernel" and "reference" cores. No reference number is needed: the reference is the Python code.
"""

import logging
import math
import struct
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from core_loading import load_core_copy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tethersim.cores import cable
from tethersim.fmus import build as fmubuild, kernelbuild

#: Tests that compile the kernel; the fallback tests below run without a compiler too.
needs_compiler = pytest.mark.skipif(
    kernelbuild.c_compiler() is None,
    reason="no C compiler (CC, sysconfig CC, cc, gcc): the cable kernel cannot be built")

CABLE_SOURCE = Path(cable.__file__).resolve()


def _load_core_copy(folder: Path, kernel_enabled: bool):
    """A copy of cable.py in `folder`, imported under a unique name (so it finds the kernel in `folder`),
    with the kernel switch TETHERSIM_CABLE_KERNEL set as asked while it loads."""
    return load_core_copy(CABLE_SOURCE, folder, cable.KERNEL_ENVIRONMENT_VARIABLE, kernel_enabled)


@pytest.fixture(scope="session")
def kernel_folder(tmp_path_factory):
    if kernelbuild.c_compiler() is None:
        pytest.skip("no C compiler (CC, sysconfig CC, cc, gcc): the cable kernel cannot be built")
    folder = tmp_path_factory.mktemp("cable_kernel")
    built = kernelbuild.build_cable_kernel(folder / cable.KERNEL_FILENAME)
    assert built == folder / cable.KERNEL_FILENAME, "a C compiler exists but the kernel did not compile (see log)"
    return folder


@pytest.fixture(scope="session")
def fast(kernel_folder):
    """cable.py with the kernel loaded from the temporary folder."""
    module = _load_core_copy(kernel_folder, kernel_enabled=True)
    assert module.KERNEL == (kernel_folder / cable.KERNEL_FILENAME).resolve(), module.KERNEL_STATUS
    return module


@pytest.fixture(scope="session")
def reference(kernel_folder):
    """The same copy with the kernel switched off: the pure-Python core."""
    module = _load_core_copy(kernel_folder, kernel_enabled=False)
    assert module.KERNEL is None
    return module


def _bits(value):
    if isinstance(value, (float, np.floating)):
        if math.isnan(value):
            # a NaN's sign and payload are not the contract's: IEEE 754 leaves them to the hardware and operand order
            # (a compiler may commute a * b), and on x86 the result of two NaN operands is the first's. Found on a
            # tension of 3.6e-119 N, whose derivatives overflow to NaN in both paths (with RK4 too).
            return "nan"
        return struct.pack("<d", float(value))
    if isinstance(value, (tuple, list, np.ndarray)):
        return tuple(_bits(v) for v in value)
    return value


def _run(integrate, module, prob, T0):
    try:
        return ("ok", _bits(integrate(prob, *T0)))
    except module._StepLimit as exc:
        return ("step limit", exc.steps, _bits(exc.s))


# ---------------------------------------------------------------------------------------------------
# The kernel switch and its fallback
# ---------------------------------------------------------------------------------------------------
def test_environment_variable_switches_the_kernel_off(reference):
    assert reference.KERNEL is None
    assert "TETHERSIM_CABLE_KERNEL=0" in reference.KERNEL_STATUS


def test_missing_kernel_falls_back_to_python(tmp_path):
    module = _load_core_copy(tmp_path, kernel_enabled=True)  # no library in tmp_path
    assert module.KERNEL is None and "not built" in module.KERNEL_STATUS
    assert module.CableSolver().solve((0, 0, 0), (20.0, 0.0, 40.0), (0.3, 0.0, 0.0)).iterations >= 1


def test_unloadable_kernel_falls_back_to_python(tmp_path):
    (tmp_path / cable.KERNEL_FILENAME).write_bytes(b"not a shared library")
    module = _load_core_copy(tmp_path, kernel_enabled=True)
    assert module.KERNEL is None and "unloadable" in module.KERNEL_STATUS


def test_kernel_records_the_same_nodes_as_python(fast, reference, monkeypatch):
    """The kernel runs with and without recording the step nodes (the shape), and records the same bits."""
    calls = []
    python = fast._integrate_python
    monkeypatch.setattr(fast, "_integrate_python", lambda *a: calls.append(a) or python(*a))
    records = []
    for module in (fast, reference):
        for G in ((0.0, 0.0, 0.0), (0.01, -0.002, 0.003)):   # uniform and graded water velocity
            prob = module._Problem(module.CableParams(), module.SolverSettings(), (20.0, 0.0, 40.0), 60.0,
                                   (0.3, 0.0, 0.0), G)
            record = []
            result = module._integrate(prob, 1.0, 0.0, 5.0, record)
            records.append((_bits(result), [_bits(node) for node in record]))
    assert calls == [] and len(records[0][1]) > 2
    assert records[:2] == records[2:]


# ---------------------------------------------------------------------------------------------------
# _integrate: kernel == Python, bit for bit
# ---------------------------------------------------------------------------------------------------
def _problem(module, EA, wet_weight, diameter, cd_normal, cd_tangential, current, length, max_step_length,
             turn, load_change, max_steps):
    params = module.CableParams(length=length, diameter=diameter, wet_weight=wet_weight, EA=EA,
                                cd_normal=cd_normal, cd_tangential=cd_tangential)
    settings = module.SolverSettings(max_step_length=max_step_length, turn_per_step=turn,
                                     load_change_per_step=load_change, max_steps=max_steps)
    return module._Problem(params, settings, (1.0, 2.0, 3.0), length, tuple(current))


def _current(speed, azimuth, elevation):
    """[m/s, NED] current of the given speed in any direction."""
    return (speed * math.cos(elevation) * math.cos(azimuth), speed * math.cos(elevation) * math.sin(azimuth),
            speed * math.sin(elevation))


tension = st.one_of(st.floats(-200.0, 200.0), st.sampled_from([0.0, -0.0, 1e-300, -1e-12, 5e3, -5e3]))


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(EA=st.sampled_from([0.0, 1.0e5, 3.0e3]), wet_weight=st.sampled_from([0.1, -0.05, 2.0, 1e-4]),
       diameter=st.sampled_from([0.0076, 0.0, 0.03]), speed=st.one_of(st.floats(0.0, 1.5), st.just(0.0)),
       azimuth=st.floats(0.0, 2.0 * math.pi), elevation=st.floats(-math.pi / 2, math.pi / 2),
       length=st.floats(0.5, 200.0), T0=st.tuples(tension, tension, tension),
       max_step_length=st.sampled_from([10.0, 1.0, 100.0]), turn=st.sampled_from([0.2, 1.0, 0.05]),
       load_change=st.sampled_from([1e-2, 1.0, 1e-4]), max_steps=st.sampled_from([2000, 40, 3, 1]))
def test_integrate_kernel_equals_python_bitwise(fast, EA, wet_weight, diameter, speed, azimuth, elevation, length,
                                                T0, max_step_length, turn, load_change, max_steps):
    prob = _problem(fast, EA, wet_weight, diameter, 1.2, 0.015, _current(speed, azimuth, elevation), length,
                    max_step_length, turn, load_change, max_steps)
    assert _run(fast._integrate, fast, prob, T0) == _run(fast._integrate_python, fast, prob, T0)


def test_integrate_seeded_grid_covers_both_outcomes(fast):
    """A seeded grid over slack and taut spans, both EA, currents 0..1.5 m/s in any direction and
    tensions of both signs; it must reach both the normal end and the max_steps limit."""
    rng = np.random.default_rng(20261214)
    outcomes = {"ok": 0, "step limit": 0}
    for EA in (0.0, 1.0e5):
        for speed in (0.0, 0.3, 0.8, 1.5):
            for _ in range(40):
                current = _current(speed, rng.uniform(0, 2 * math.pi), rng.uniform(-math.pi / 2, math.pi / 2))
                # slack (T0 of a few N, mostly weight-dominated) and taut (hundreds of N along the span)
                scale = rng.choice([2.0, 50.0, 800.0])
                T0 = tuple(float(v) for v in rng.uniform(-scale, scale, 3))
                prob = _problem(fast, EA, 0.1, 0.0076, 1.2, 0.015, current, float(rng.uniform(5.0, 120.0)),
                                10.0, 0.2, 1e-2, int(rng.choice([2000, 25])))
                got = _run(fast._integrate, fast, prob, T0)
                assert got == _run(fast._integrate_python, fast, prob, T0), (EA, current, T0)
                outcomes[got[0]] += 1
    assert outcomes["ok"] > 100 and outcomes["step limit"] > 10, outcomes



# ---------------------------------------------------------------------------------------------------
# _tangent (forward sensitivities): kernel == Python, bit for bit, in passes of TANGENTS_MAX seeds
# ---------------------------------------------------------------------------------------------------
seed_entry = st.one_of(st.sampled_from([0.0, 1.0, -1.0]), st.floats(-3.0, 3.0))
gradient = st.one_of(st.just((0.0, 0.0, 0.0)), st.tuples(*[st.floats(-0.02, 0.02)] * 3))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(EA=st.sampled_from([0.0, 1.0e5, 3.0e3]), wet_weight=st.sampled_from([0.1, -0.05, 2.0]),
       speed=st.one_of(st.floats(0.0, 1.5), st.just(0.0)), azimuth=st.floats(0.0, 2.0 * math.pi),
       elevation=st.floats(-math.pi / 2, math.pi / 2), G=gradient, length=st.floats(0.5, 200.0),
       T0=st.tuples(tension, tension, tension), max_steps=st.sampled_from([2000, 40, 3]),
       seeds=st.lists(st.tuples(*[seed_entry] * 9), min_size=1, max_size=11))
def test_tangent_kernel_equals_python_bitwise(fast, EA, wet_weight, speed, azimuth, elevation, G, length, T0,
                                              max_steps, seeds):
    """Values and derivatives, uniform and graded water velocity, 1-11 seeds (one or two kernel passes, of 4, 6 or
    8 lanes), with each instruction set of the passes this processor runs (baseline, and AVX2 where it has it)."""
    params = fast.CableParams(length=length, wet_weight=wet_weight, EA=EA)
    prob = fast._Problem(params, fast.SolverSettings(max_steps=max_steps), (1.0, 2.0, 3.0), length,
                         _current(speed, azimuth, elevation), G)
    expected = _run(lambda *a: fast._tangent_python(*a, seeds), fast, prob, T0)
    chosen = fast.kernel_tangent_instructions()
    try:
        for instructions in _tangent_instruction_sets(fast):
            assert fast.kernel_tangent_instructions(instructions) == instructions
            assert _run(lambda *a: fast._tangent(*a, seeds), fast, prob, T0) == expected, instructions
    finally:
        fast.kernel_tangent_instructions(chosen)


def _tangent_instruction_sets(module):
    """The instruction sets of the kernel's tangent passes this processor runs."""
    return ["baseline"] + (["avx2"] if module.kernel_tangent_instructions("avx2") == "avx2" else [])


def _processor_has_avx2():
    """From the kernel's own view of the processor, independently: /proc/cpuinfo's flags (None off Linux x86-64)."""
    import platform
    if sys.platform != "linux" or platform.machine() != "x86_64":
        return None
    flags = next((line for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("flags")), "")
    return "avx2" in flags.split()


def test_the_tangent_passes_use_avx2_exactly_where_the_processor_has_it(fast):
    """Chosen on first use: AVX2 where /proc/cpuinfo lists it (a dispatch that never took it would leave that
    variant untested by the bitwise test above, and the main job 30 % slower in its tangent), else the baseline;
    asking for AVX2 where it is missing gives the baseline. The choice is named in KERNEL_STATUS."""
    has = _processor_has_avx2()
    if has is None:
        pytest.skip("the instruction-set check reads /proc/cpuinfo (Linux x86-64)")
    chosen = fast.kernel_tangent_instructions()
    try:
        assert f"(tangent passes: {'avx2' if has else 'baseline'})" in fast.KERNEL_STATUS
        assert fast.kernel_tangent_instructions("avx2") == ("avx2" if has else "baseline")
        assert fast.kernel_tangent_instructions("baseline") == "baseline"
        with pytest.raises(ValueError, match="sse"):
            fast.kernel_tangent_instructions("sse")
    finally:
        fast.kernel_tangent_instructions(chosen)


def test_tangent_values_are_the_integration_and_its_derivatives_the_differences():
    """The tangent pass's values are _integrate's bits; its derivatives in T(0) and in the water velocity
    (value and gradient: the damping's directions) agree with central differences of _integrate_python
    to 1e-8 of the largest entry (measured: at most 4e-9). Graded problems only for the gradient: at
    G = 0 a difference in G switches the step rule to the graded one, another discrete map."""
    rng = np.random.default_rng(20261217)
    unit = np.eye(9)
    checked = 0
    for _ in range(12):
        current = _current(float(rng.uniform(0.2, 1.0)), rng.uniform(0, 2 * math.pi), rng.uniform(-0.1, 0.1))
        G = tuple(float(v) for v in rng.uniform(-0.005, 0.005, 3))
        prob = cable._Problem(cable.CableParams(), cable.SolverSettings(), (20.0, 0.0, 30.0), 60.0, current, G)
        T0 = tuple(float(v) for v in rng.uniform(-5.0, 5.0, 3))
        seeds = [tuple(row) for row in unit]
        TL, r, rows, steps = cable._tangent(prob, *T0, seeds)
        assert _bits(TL + r) == _bits(cable._integrate_python(prob, *T0)[:6])
        J = np.array(rows)
        assert J.shape == (6, 9)
        for j in range(9):
            # steps: 1e-6 of |T(0)| and 1e-6 m/s; 1e-7 1/s of the gradient (at 1e-6 its differences pick up
            # the graded step rule's switches: 6e-8 off, 5e-10 at 1e-7)
            d = 1e-6 * max(np.linalg.norm(T0), 1.0) if j < 3 else (1e-6 if j < 6 else 1e-7)

            def moved(sign):
                e = sign * d * unit[j]
                varied = prob.replaced(V=tuple(np.add(prob.V, e[3:6])), G=tuple(np.add(prob.G, e[6:9])))
                return np.array(cable._integrate_python(varied, *np.add(T0, e[0:3]))[:6])

            fd = (moved(1.0) - moved(-1.0)) / (2.0 * d)
            assert np.abs(J[:, j] - fd).max() <= 1e-8 * max(np.abs(fd).max(), 1.0), (j, J[:, j], fd)
            checked += 1
    assert checked == 108


def test_integrate_graded_kernel_equals_python_bitwise_down_to_an_underflowing_gradient(fast):
    """The water velocity's gradient (relative drag) from ordinary down to 1e-160 1/s, whose square
    underflows: counted as no gradient by both (the Python path divided by zero there before)."""
    for G in ((0.004, -0.001, 0.002), (1e-9, 0.0, 0.0), (1e-160, 0.0, -1e-160), (5e-324, 0.0, 0.0)):
        prob = fast._Problem(fast.CableParams(), fast.SolverSettings(), (20.0, 0.0, 40.0), 60.0, (0.3, 0.1, 0.0), G)
        for T0 in ((1.0, 0.0, 5.0), (-3.0, 2.0, 0.5)):
            got = _run(fast._integrate, fast, prob, T0)
            assert got[0] == "ok" and got == _run(fast._integrate_python, fast, prob, T0), (G, T0)


def test_step_limit_reports_the_same_steps_and_s(fast):
    prob = _problem(fast, 1.0e5, 0.1, 0.0076, 1.2, 0.015, (0.5, 0.2, 0.0), 60.0, 10.0, 0.2, 1e-2, 7)
    with pytest.raises(fast._StepLimit) as c_error:
        fast._integrate(prob, 3.0, 1.0, 2.0)
    with pytest.raises(fast._StepLimit) as py_error:
        fast._integrate_python(prob, 3.0, 1.0, 2.0)
    assert c_error.value.steps == py_error.value.steps == 7
    assert _bits(c_error.value.s) == _bits(py_error.value.s) and 0.0 < c_error.value.s < 60.0


def test_in_tree_kernel_if_built_equals_python():
    """The kernel the in-process core loaded (fmu_src/tethersim, built by build_fmu.py) is not stale."""
    if cable.KERNEL is None:
        pytest.skip(f"in-tree cable kernel not in use: {cable.KERNEL_STATUS}")
    rng = np.random.default_rng(7)
    for _ in range(200):
        current = _current(rng.uniform(0, 1.5), rng.uniform(0, 2 * math.pi), rng.uniform(-1.5, 1.5))
        prob = _problem(cable, float(rng.choice([0.0, 1e5])), 0.1, 0.0076, 1.2, 0.015, current,
                        float(rng.uniform(5, 100)), 10.0, 0.2, 1e-2, 2000)
        T0 = tuple(float(v) for v in rng.uniform(-100, 100, 3))
        assert _run(cable._integrate, cable, prob, T0) == _run(cable._integrate_python, cable, prob, T0)


# ---------------------------------------------------------------------------------------------------
# Full solves: kernel core == pure-Python core, bit for bit
# ---------------------------------------------------------------------------------------------------
#: (end [m, NED], current [m/s, NED], EA [N]): the benchmark's current cases, an inextensible cable,
#: a slack and a nearly taut span, a current with a vertical part.
SOLVE_CASES = [
    ((20.0, 0.0, 40.0), (0.3, 0.0, 0.0), 1.0e5),
    ((40.0, 30.0, 10.0), (1.0, 0.5, 0.2), 1.0e5),
    ((5.0, 3.0, 20.0), (0.3, 0.0, 0.0), 1.0e5),
    ((0.0, 10.0, 50.0), (0.0, 0.3, 0.3), 1.0e5),
    ((30.0, 0.0, 40.0), (0.2, -0.1, 0.0), 0.0),
    ((47.0, 0.0, 36.0), (0.5, 0.5, 0.0), 1.0e5),
    ((10.0, -5.0, 30.0), (-0.4, 0.2, -0.1), 0.0),
    ((0.0, 0.0, 2.0), (0.8, 0.0, 0.0), 1.0e5),   # folded: multiple shooting, cold and warm
]


def _solution_bits(sol, with_derived):
    out = [_bits(sol.end_force), _bits(sol.top_force), _bits(sol.end_tension), _bits(sol.top_tension),
           _bits(sol.residual), sol.iterations, sol.method, _bits(sol.total_drag)]
    if with_derived:
        out += [_bits(sol.stiffness), _bits(sol.shape(17)), _bits(sol.tension_profile(9)), _bits(sol.error_estimate)]
    return out


@pytest.mark.parametrize("end, current, EA", SOLVE_CASES)
def test_cold_and_warm_solves_equal_bitwise(fast, reference, end, current, EA):
    results = []
    for module in (fast, reference):
        solver = module.CableSolver(module.CableParams(EA=EA))
        seq = [_solution_bits(solver.solve((0.0, 0.0, 0.0), end, current), with_derived=True)]
        for k in range(1, 6):  # warm solves along a small path, one also reading stiffness and shape
            p = np.asarray(end) + 0.05 * k * np.array([1.0, -0.5, 0.3])
            seq.append(_solution_bits(solver.solve((0.0, 0.0, 0.0), p, current), with_derived=k == 3))
        results.append(seq)
    assert results[0] == results[1]
    assert all(row[5] >= 1 for row in results[0])  # shooting happened in every solve


def _outcome(module, solver, *args, **kwargs):
    """A solve's result bits, or its error's class and message; with the integration budget it left."""
    try:
        result = _solution_bits(solver.solve(*args, **kwargs), with_derived=False)
    except module.CableError as exc:
        result = (type(exc).__name__, str(exc).replace(module.__name__, "<module>"))
    return result, solver._budget


def test_the_kernels_broyden_iterations_equal_pythons_along_warm_paths(fast, reference, monkeypatch):
    """Warm solves (the kernel runs their Broyden iterations, tethersim_cable_broyden) along paths of small
    and large moves, with and without relative drag, and with a tiny max_iterations: every result, error
    message and left budget equals the pure-Python core's; the kernel's loop both converges and hands a
    solve back to Python for a fresh Jacobian."""
    exits = []
    kernel_newton = fast.CableSolver._kernel_newton

    def counted(self, *args):
        done, state = kernel_newton(self, *args)
        exits.append("converged" if done else "fresh Jacobian")
        return done, state

    monkeypatch.setattr(fast.CableSolver, "_kernel_newton", counted)
    rng = np.random.default_rng(20261217)
    for case in range(8):
        end0 = np.array([rng.uniform(2, 45), rng.uniform(-10, 10), rng.uniform(2, 50)])
        current = _current(rng.uniform(0.1, 1.0), rng.uniform(0, 2 * math.pi), rng.uniform(-0.1, 0.1))
        relative = case % 3 == 0
        chosen = {"max_iterations": 3} if case % 4 == 1 else {}
        runs = []
        for module in (fast, reference):
            solver = module.CableSolver(module.CableParams(relative_drag=relative), module.SolverSettings(**chosen))
            run, local, end = [], np.random.default_rng(case), end0.copy()
            for _ in range(6):
                end = end + local.choice([0.01, 0.3, 3.0]) * local.normal(size=3)
                velocity = tuple(local.normal(size=3) * 0.1) if relative else (0.0, 0.0, 0.0)
                run.append(_outcome(module, solver, (0.0, 0.0, 0.0), tuple(end), current, end_velocity=velocity))
            runs.append(run)
        assert runs[0] == runs[1], (case, chosen)
    assert {"converged", "fresh Jacobian"} <= set(exits), exits


def _read_linearisation_along(module, relative, end0, current, monkeypatch, fuse=True):
    """Warm solves along a path whose host reads the stiffness and damping after each: per solve the bits of the
    forces, stiffness, damping, iterations and orientation; how many readings of the warm solutions needed a tangent
    integration of their own (those that did not found the one the solve made); and how many tangent integrations
    the warm solves made in Python (the pure-Python core's all; the kernel's own are not seen).
    fuse=False: the solver is told before each solve that nothing was read (so no solve verifies by a tangent)."""
    tangents = []
    tangent = module._tangent

    def counted(*args):
        tangents.append(1)
        return tangent(*args)

    monkeypatch.setattr(module, "_tangent", counted)
    solver = module.CableSolver(module.CableParams(relative_drag=relative))
    run, local, end, readings, in_solves = [], np.random.default_rng(3), np.asarray(end0, dtype=float), 0, 0
    for k in range(12):
        end = end + local.choice([0.01, 0.05]) * local.normal(size=3)
        velocity = tuple(local.normal(size=3) * 0.1) if relative else (0.0, 0.0, 0.0)
        if not fuse:
            solver._linearisation_read = False
        start = len(tangents)
        sol = solver.solve((0.0, 0.0, 0.0), tuple(end), current, end_velocity=velocity)
        before = len(tangents)
        run.append((_bits(sol.end_force), _bits(sol.top_force), _bits(sol.stiffness), _bits(sol.damping),
                    sol.iterations, sol.method, solver._warm["flip"]))
        if k:
            readings += len(tangents) > before
            in_solves += before - start
    monkeypatch.setattr(module, "_tangent", tangent)
    return run, readings, in_solves


@pytest.mark.parametrize("relative", [0, 1])
@pytest.mark.parametrize("end, current", [((20.0, 0.0, 40.0), (0.3, 0.0, 0.0)),
                                          ((35.0, 9.0, 25.0), (0.4, 0.1, 0.05))])   # from the vehicle end
def test_a_warm_solve_verified_by_the_tangent_integration_gives_the_same_bits(fast, reference, relative, end, current,
                                                                            monkeypatch):
    """Where the host read the last solution's linearisation, a warm solve integrates its last Newton step (within
    FINAL_TRIAL_FACTOR of convergence) and the verification of its last correction as the tangent integration
    (the kernel's tethersim_cable_broyden with seeds, and Python's loop alike), and the reading needs no integration
    of its own: the forces, stiffness and damping are the same bits with that and without it (the kernel core told
    that nothing was read) and in the pure-Python core, in both orientations. Measured: 0 - 2 of the 11 warm
    readings still integrate; the pure-Python core makes 0 - 2 tangent integrations that are not the solution's."""
    fused, fused_readings, _ = _read_linearisation_along(fast, relative, end, current, monkeypatch)
    plain, plain_readings, _ = _read_linearisation_along(fast, relative, end, current, monkeypatch, fuse=False)
    python, python_readings, python_tangents = _read_linearisation_along(reference, relative, end, current,
                                                                         monkeypatch)
    assert fused == plain == python
    assert all(row[5] == "shooting" for row in fused)
    warm = len(fused) - 1
    assert plain_readings == warm                      # each reading integrates when nothing was fused
    assert fused_readings <= 2 and python_readings <= 2, (fused_readings, python_readings)
    assert python_tangents - (warm - python_readings) <= 2, python_tangents   # wasted: not the solution's


@pytest.mark.parametrize("exit_kind", ["budget", "max_steps", "approach", "max_iterations"])
def test_the_kernels_broyden_iterations_fail_as_pythons(fast, reference, exit_kind):
    """Each way the kernel's Broyden loop fails gives _newton's error and message, and leaves the budget
    where the pure-Python loop leaves it: a budget used up, an integration beyond max_steps, the miss
    still above position_tolerance after approach_iterations, max_iterations."""
    outcomes = []
    for module in (fast, reference):
        solver = module.CableSolver(module.CableParams(relative_drag=0))
        solver.solve((0.0, 0.0, 0.0), (20.0, 0.0, 40.0), (0.3, 0.0, 0.0))   # the warm start
        settings = solver.settings = module.SolverSettings(max_iterations=1 if exit_kind == "max_iterations" else 50)
        prob = module._Problem(solver.params, settings, (23.0, 1.0, 38.0), 60.0, (0.3, 0.0, 0.0))
        if exit_kind == "max_steps":
            prob = prob.replaced(max_steps=30)
        T0, Jinv = solver._warm_guess(prob)
        solver._budget = 2 if exit_kind == "budget" else 1000
        try:
            solver._newton(prob, T0, Jinv, "<reproducer>", approach_iterations=1 if exit_kind == "approach" else None)
            outcome = "converged"
        except module.CableConvergenceError as exc:
            outcome = str(exc)
        outcomes.append((outcome, solver._budget))
    assert outcomes[0] == outcomes[1]
    expected = {"budget": "used its budget", "max_steps": "exceeded max_steps", "approach": "did not bring the miss",
                "max_iterations": "did not converge in 1 iterations"}[exit_kind]
    assert expected in outcomes[0][0], outcomes[0]


def test_convergence_errors_are_the_same(fast, reference):
    """A case that fails (max_steps too small) fails identically, message and all."""
    messages = []
    for module in (fast, reference):
        solver = module.CableSolver(settings=module.SolverSettings(max_steps=5))
        with pytest.raises(module.CableConvergenceError) as error:
            solver.solve((0.0, 0.0, 0.0), (20.0, 0.0, 40.0), (0.3, 0.0, 0.0))
        messages.append(str(error.value).replace(module.__name__, "<module>"))
    assert messages[0] == messages[1]


# ---------------------------------------------------------------------------------------------------
# Building
# ---------------------------------------------------------------------------------------------------
@needs_compiler
def test_failed_compilation_is_a_warning_not_an_error(tmp_path, caplog):
    broken = tmp_path / "broken.c"
    broken.write_text("this is not C\n")
    with caplog.at_level(logging.WARNING, logger=kernelbuild.__name__):
        assert kernelbuild.build_cable_kernel(tmp_path / cable.KERNEL_FILENAME, broken) is None
    assert "compilation failed" in caplog.text
    assert list(tmp_path.iterdir()) == [broken]  # no partial library left behind


def test_no_compiler_is_a_warning_not_an_error(tmp_path, caplog, monkeypatch):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))  # nothing to run there
    with caplog.at_level(logging.WARNING, logger=kernelbuild.__name__):
        assert kernelbuild.build_cable_kernel(tmp_path / cable.KERNEL_FILENAME) is None
    assert "no C compiler" in caplog.text


def test_kernel_source_is_part_of_the_cable_fmu_digest(tmp_path):
    spec = next(s for s in fmubuild.SPECS if s.model_identifier == "UmbilicalCable")
    assert spec.kernel_source() == kernelbuild.KERNEL_SOURCE
    changed = tmp_path / "cable_kernel.c"
    changed.write_bytes(spec.kernel_source().read_bytes() + b"\n/* changed */\n")
    other = fmubuild.FmuSpec(spec.model_identifier, spec.script, spec.core, spec.prefix, changed)
    assert fmubuild.source_digest(other) != fmubuild.source_digest(spec)


@pytest.mark.integration
def test_cable_fmu_bundles_the_kernel_and_reproduces_the_python_core(reference, tmp_path):
    from fmpy import simulate_fmu

    spec = next(s for s in fmubuild.SPECS if s.model_identifier == "UmbilicalCable")
    fmu = fmubuild.build_fmu(spec, tmp_path, validate=False)
    with zipfile.ZipFile(fmu) as zf:
        names = zf.namelist()
    assert f"resources/{cable.KERNEL_FILENAME}" in names
    assert any(n.endswith("_core.py") and n.startswith("resources/") for n in names)

    n_steps, h = 15, 0.1
    t = np.arange(n_steps + 1) * h
    columns = {"end_x": 30.0 + 0.5 * np.cos(t), "end_y": 0.5 * np.sin(t), "end_z": 40.0 + 0.1 * t,
               "current_x": 0.3 + 0 * t, "current_y": 0.1 + 0 * t, "length": 60.0 + 0 * t}
    table = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in columns])
    table["time"] = t
    for name, values in columns.items():
        table[name] = values
    outputs = ["end_force_x", "end_force_y", "end_force_z", "top_force_x", "top_force_y", "top_force_z",
               "end_tension", "top_tension", "solver_residual", "solver_iterations"]
    result = simulate_fmu(str(fmu), stop_time=n_steps * h, output_interval=h, input=table, output=outputs)

    # the core the FMU ran is the bundled copy, and it loaded the bundled kernel
    digest = fmubuild.source_digest(spec)[:fmubuild.DIGEST_LENGTH]
    core = sys.modules[f"{spec.prefix}_{digest}_core"]
    assert core.KERNEL is not None and core.KERNEL.parent.name == "resources", core.KERNEL_STATUS

    solver = reference.CableSolver()

    def expected(k):
        row = table[k]
        sol = solver.solve((0.0, 0.0, 0.0), (row["end_x"], row["end_y"], row["end_z"]),
                           (row["current_x"], row["current_y"], 0.0), row["length"])
        return [*sol.end_force, *sol.top_force, sol.end_tension, sol.top_tension, sol.residual,
                float(sol.iterations)]

    first = expected(0)  # the initial outputs, then those of the inputs at the start of each step
    want = [first, first] + [expected(k) for k in range(1, n_steps)]
    got = [[float(row[n]) for n in outputs] for row in result]
    assert _bits(got) == _bits(want)
