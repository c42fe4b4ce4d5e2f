"""Master tests with small mock FMUs (tests/mock_fmus), built once per session.

Expected values are derived by hand from each mock's discrete update (written out in the tests):
the master must reproduce them to rounding, as it only moves values between FMUs.
"""
from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from mock_fmus.build import build_mocks_once
from mock_fmus.systems import make_system

from tethersim.master import (AlgebraicLoopError, ConfigurationError, FMUStatusError, RunSettings, Simulation,
                              UnitMismatchError, read_system, time_grid)
from tethersim.master.results import read_csv
from tethersim.master.slave import Slave
from tethersim.master.ssp import write_ssp

# The master does the same floating-point operations as the hand recurrences below, except that
# values pass through the FMU as C doubles: agreement to a few ulp.
RTOL = 1e-13


@pytest.fixture(scope="session")
def mocks(tmp_path_factory):
    return build_mocks_once(tmp_path_factory.mktemp("mock_fmus"))


def run(path, tmp_path, **settings):
    settings.setdefault("output", tmp_path / "out" / "result.csv")
    sim = Simulation(read_system(path), RunSettings(**settings))
    result = sim.run()
    header, data = read_csv(result.csv_path)
    return sim, result, {name: data[:, i] for i, name in enumerate(header)}


def step_sizes(t0, stop, h):
    n, last = time_grid(t0, stop, h)
    return [h] * (n - 1) + [last]


# -- time grid -------------------------------------------------------------------------------------
def test_time_grid_integer_multiple_and_clamped_last_step():
    assert time_grid(0.0, 1.0, 0.1)[0] == 10
    assert time_grid(0.0, 0.3, 0.1)[0] == 3          # 3 * 0.1 = 0.30000000000000004, isclose
    n, last = time_grid(0.0, 1.0, 0.3)
    assert n == 4 and last == pytest.approx(0.1, rel=1e-12)
    with pytest.raises(ConfigurationError, match="positive"):
        time_grid(0.0, 1.0, 0.0)
    with pytest.raises(ConfigurationError, match="after the start"):
        time_grid(1.0, 1.0, 0.1)


def test_exact_time_grid_in_results(mocks, tmp_path):
    ssd = make_system(tmp_path / "clock.ssd", {"clock": mocks["TsMockClock"]}, start_time=0.2,
                      stop_time=1.3, step_size=0.3)
    _, result, cols = run(ssd, tmp_path)
    # t_k = t0 + k*h from the integer counter (never accumulated), last point clamped to the stop time
    expected = [0.2 + k * 0.3 for k in range(4)] + [1.3]
    assert cols["time"].tolist() == expected
    assert result.steps == 4 and result.end_time == 1.3
    # the clock FMU saw the same communication points: its t is t_k + h_k
    np.testing.assert_allclose(cols["clock.t"], expected, rtol=1e-15)


# -- coupling algorithms ------------------------------------------------------------------------------
M, K, X0, H, STOP = 2.0, 4.0, 1.0, 0.1, 1.0


def mass_spring(mocks, tmp_path, spring_first=False, **kw):
    comps = {"mass": mocks["TsMockMass"], "spring": mocks["TsMockSpring"]}
    if spring_first:
        comps = dict(reversed(list(comps.items())))
    return make_system(tmp_path / "ms.ssd", comps, [("mass.x", "spring.x"), ("spring.F", "mass.F")],
                       {"mass.m": M, "spring.k": K, "mass.x0": X0}, stop_time=STOP, step_size=H, **kw)


def test_gauss_seidel_mass_spring_matches_hand_recurrence(mocks, tmp_path):
    # SSD lists the spring first: the order must come from the dependencies (spring feeds through)
    sim, _, cols = run(mass_spring(mocks, tmp_path, spring_first=True), tmp_path)
    assert sim.plan.step_order == ["mass", "spring"]
    # Gauss-Seidel, mass first: the spring force of step k uses the position x_k
    #   F_k = -K x_k ;  v_k+1 = v_k + h F_k / M ;  x_k+1 = x_k + h v_k+1
    x, v, xs = X0, 0.0, [X0]
    for h in step_sizes(0.0, STOP, H):
        force = -K * x
        v = v + h * force / M
        x = x + h * v
        xs.append(x)
    np.testing.assert_allclose(cols["mass.x"], xs, rtol=RTOL)
    np.testing.assert_allclose(cols["spring.F"], -K * np.array(xs), rtol=RTOL)
    # first two steps by hand: x1 = 1 + 0.1 * (0.1 * -4 / 2) = 0.98, x2 = 0.98 + 0.1 * (-0.2 - 0.196) = 0.9404
    assert cols["mass.x"][1] == pytest.approx(0.98, rel=1e-15)
    assert cols["mass.x"][2] == pytest.approx(0.9404, rel=1e-15)


def test_jacobi_mass_spring_matches_hand_recurrence(mocks, tmp_path):
    _, _, cols = run(mass_spring(mocks, tmp_path), tmp_path, algorithm="jacobi")
    # Jacobi: all step on the inputs of t_k, then all outputs are sampled before any input is set,
    # so the spring's output (direct feedthrough) lags its input by one exchange:
    #   step k uses F = -K x_(k-1), with x_(-1) = x_0 (initialisation)
    x, v, xs, previous = X0, 0.0, [X0], X0
    for h in step_sizes(0.0, STOP, H):
        force = -K * previous
        previous = x
        v = v + h * force / M
        x = x + h * v
        xs.append(x)
    np.testing.assert_allclose(cols["mass.x"], xs, rtol=RTOL)
    # second step by hand, on the force of x_0 again: x2 = 0.98 + 0.1 * (-0.2 + 0.1 * -4 / 2) = 0.94
    assert cols["mass.x"][2] == pytest.approx(0.94, rel=1e-15)


def test_zero_connection_start_reproduces_a_master_that_starts_every_connector_at_zero(mocks, tmp_path):
    """connection_start="zero" (fmpy.ssp's start): in the first step the mass gets F = 0 and the spring
    x = 0 (its start value 0 would not show a missing set, so the mass starts at x0 = 1)."""
    _, _, cols = run(mass_spring(mocks, tmp_path), tmp_path, algorithm="jacobi", connection_start="zero")
    # Jacobi as above, but step 0 runs on F = 0 and step 1 on the force the spring computed from its
    # x = 0 in step 0; from step 2 on, F = -K x_(k-1) as with propagation
    x, v, xs = X0, 0.0, [X0]
    for k, h in enumerate(step_sizes(0.0, STOP, H)):
        force = 0.0 if k < 2 else -K * xs[k - 1]
        v = v + h * force / M
        x = x + h * v
        xs.append(x)
    np.testing.assert_allclose(cols["mass.x"], xs, rtol=RTOL)
    assert cols["mass.x"][1] == X0 and cols["mass.x"][2] == X0  # no force in the first two steps
    _, _, propagated = run(mass_spring(mocks, tmp_path), tmp_path, algorithm="jacobi")
    assert propagated["mass.x"][1] < X0


def test_unknown_connection_start_is_refused(mocks, tmp_path):
    with pytest.raises(ConfigurationError, match="unknown connection start 'ones'"):
        Simulation(read_system(mass_spring(mocks, tmp_path)), RunSettings(connection_start="ones"))


def test_linear_transformation_on_a_connection(mocks, tmp_path):
    ssd = make_system(tmp_path / "lt.ssd", {"mass": mocks["TsMockMass"], "spring": mocks["TsMockSpring"]},
                      [("mass.x", "spring.x", 2.0, 0.5)], {"spring.k": K, "mass.x0": X0}, stop_time=0.2)
    _, _, cols = run(ssd, tmp_path)
    assert cols["spring.F"][0] == -K * (2.0 * X0 + 0.5)


# -- initialisation ----------------------------------------------------------------------------------
def chain(mocks, tmp_path, loop=False):
    # listed against the flow: a master propagating in file order would get it wrong
    comps = {"adder3": mocks["TsMockAdder"], "adder2": mocks["TsMockAdder"], "adder1": mocks["TsMockAdder"],
             "clock": mocks["TsMockClock"]}
    conns = [("clock.t", "adder1.a"), ("adder1.y", "adder2.a"), ("adder2.y", "adder3.a")]
    if loop:
        conns.append(("adder2.y", "adder1.b"))
    params = {"adder1.offset": 1.0, "adder2.offset": 10.0, "adder3.offset": 100.0}
    return make_system(tmp_path / "chain.ssd", comps, conns, params, start_time=5.0, stop_time=5.5, step_size=0.1)


def test_initial_values_propagate_in_dependency_order(mocks, tmp_path):
    sim, _, cols = run(chain(mocks, tmp_path), tmp_path)
    assert [(cp.source, cp.target) for cp in sim.plan.couplings] == [
        (("clock", "t"), ("adder1", "a")), (("adder1", "y"), ("adder2", "a")), (("adder2", "y"), ("adder3", "a"))]
    assert sim.plan.step_order == ["clock", "adder1", "adder2", "adder3"]
    # at t0 = 5: adder1 = 5 + 1, adder2 = 6 + 10, adder3 = 16 + 100
    assert (cols["adder1.y"][0], cols["adder2.y"][0], cols["adder3.y"][0]) == (6.0, 16.0, 116.0)
    # Gauss-Seidel in that order: every adder sees the clock of the same communication point
    np.testing.assert_allclose(cols["adder3.y"], cols["time"] + 111.0, rtol=1e-15)


def test_algebraic_loop_is_refused_with_the_loop_named(mocks, tmp_path):
    loop = r"adder2\.a -> adder2\.y -> adder1\.b -> adder1\.y -> adder2\.a"
    with pytest.raises(AlgebraicLoopError, match=f"algebraic loop through direct dependencies: {loop}$"):
        Simulation(read_system(chain(mocks, tmp_path, loop=True)))


def test_unit_mismatch_is_refused(mocks, tmp_path):
    ssd = make_system(tmp_path / "mm.ssd", {"mass": mocks["TsMockMass"], "spring": mocks["TsMockSpringMM"]},
                      [("mass.x", "spring.x"), ("spring.F", "mass.F")])
    with pytest.raises(UnitMismatchError, match=r"unit 'm' of mass\.x does not match unit 'mm' of spring\.x"):
        Simulation(read_system(ssd))


def test_connection_errors(mocks, tmp_path):
    comps = {"mass": mocks["TsMockMass"], "spring": mocks["TsMockSpring"]}
    cases = [([("mass.nope", "spring.x")], "has no variable 'nope'"),
             ([("spring.x", "mass.F")], "is an input, not an output"),
             ([("mass.x", "spring.x"), ("mass.v", "spring.x")], "fed by two connections"),
             ([("ghost.x", "spring.x")], "unknown component 'ghost'")]
    for i, (conns, message) in enumerate(cases):
        ssd = make_system(tmp_path / f"bad{i}.ssd", comps, conns)
        with pytest.raises(ConfigurationError, match=message):
            Simulation(read_system(ssd))


def test_declared_connectors_must_match_the_fmu(mocks, tmp_path):
    from dataclasses import replace

    from tethersim.master.system import Connector
    ssd = mass_spring(mocks, tmp_path)
    system = read_system(ssd)

    def with_mass_connectors(*connectors):
        comps = dict(system.components, mass=replace(system.components["mass"], connectors=connectors))
        return replace(system, components=comps)

    good = (Connector("x", "output", "Real", "m"), Connector("F", "input", "Real", "N"))
    Simulation(with_mass_connectors(*good))
    with pytest.raises(ConfigurationError, match=r"connector mass\.x is declared 'input' but is an output"):
        Simulation(with_mass_connectors(Connector("x", "input", "Real", "m"), good[1]))
    with pytest.raises(UnitMismatchError, match=r"connector mass\.F is declared in 'kN'"):
        Simulation(with_mass_connectors(good[0], Connector("F", "input", "Real", "kN")))
    with pytest.raises(ConfigurationError, match="'F' is not among the connectors component 'mass' declares"):
        Simulation(with_mass_connectors(good[0]))


# -- parameters, system connectors, tables ------------------------------------------------------------
def constant_force_positions(force, m, steps, x0=X0):
    x, v, xs = x0, 0.0, [x0]
    for h, f in zip(steps, force):
        v = v + h * f / m
        x = x + h * v
        xs.append(x)
    return np.array(xs)


def test_system_connector_feeds_every_connected_input(mocks, tmp_path):
    table = tmp_path / "force.csv"
    table.write_text("# force programme\ntime,force\n0,0\n1,3\n")
    ssd = make_system(tmp_path / "two.ssd", {"m1": mocks["TsMockMass"], "m2": mocks["TsMockMass"]},
                      [("force", "m1.F"), ("force", "m2.F")], {"force": 2.0, "m2.m": 4.0},
                      connectors=[("force", "input", "N")], stop_time=1.0, step_size=0.1)
    steps = step_sizes(0.0, 1.0, 0.1)
    _, _, cols = run(ssd, tmp_path)   # the bound value 2 N reaches both masses
    np.testing.assert_allclose(cols["m1.x"], constant_force_positions([2.0] * 10, 1.0, steps), rtol=RTOL)
    np.testing.assert_allclose(cols["m2.x"], constant_force_positions([2.0] * 10, 4.0, steps), rtol=RTOL)
    _, _, cols = run(ssd, tmp_path, overrides={"force": 5.0})   # --set on the connector reaches both too
    np.testing.assert_allclose(cols["m1.x"], constant_force_positions([5.0] * 10, 1.0, steps), rtol=RTOL)
    np.testing.assert_allclose(cols["m2.x"], constant_force_positions([5.0] * 10, 4.0, steps), rtol=RTOL)
    _, _, cols = run(ssd, tmp_path, inputs=(table,))   # a table column named after the connector drives it
    ramp = [3.0 * k * 0.1 for k in range(10)]
    np.testing.assert_allclose(cols["m2.x"], constant_force_positions(ramp, 4.0, steps), rtol=1e-12)


def test_parameter_units_must_match(mocks, tmp_path):
    from dataclasses import replace

    system = read_system(mass_spring(mocks, tmp_path))
    Simulation(replace(system, parameter_units={"mass.x0": "m", "spring.k": "N/m"}))
    with pytest.raises(UnitMismatchError, match=r"parameter mass\.x0 is given in 'mm' but mass\.x0 is in 'm'"):
        Simulation(replace(system, parameter_units={"mass.x0": "mm"}))
    # a value from --set is in the variable's own unit
    Simulation(replace(system, parameter_units={"mass.x0": "mm"}), RunSettings(overrides={"mass.x0": 2.0}))


def test_overrides_take_precedence_and_are_checked(mocks, tmp_path):
    ssd = mass_spring(mocks, tmp_path)
    sim, _, cols = run(ssd, tmp_path, overrides={"mass.m": 8.0})
    assert sim.parameters["mass.m"] == 8.0
    assert cols["mass.x"][1] == pytest.approx(1.0 + 0.1 * (0.1 * -4.0 / 8.0), rel=1e-15)
    system = read_system(ssd)
    for name, message in [("nope.m", "unknown component 'nope'"), ("mass.q", "has no variable 'q'"),
                          ("mass.x", "cannot be set"), ("m", "unknown component")]:
        with pytest.raises(ConfigurationError, match=message):
            Simulation(system, RunSettings(overrides={name: 1.0}))


@pytest.mark.parametrize("interpolation", ["linear", "hold"])
def test_time_table_drives_an_unconnected_input(mocks, tmp_path, interpolation):
    table = tmp_path / "F.csv"
    table.write_text("time,mass.F\n0,0\n0.33,3\n0.33,6\n0.6,0\n")
    ssd = make_system(tmp_path / "m.ssd", {"mass": mocks["TsMockMass"]}, stop_time=0.9, step_size=0.03)
    _, _, cols = run(ssd, tmp_path, inputs=(table,), interpolation=interpolation, record=("mass.x", "mass.F"))

    def table_value(t):   # by hand, from the four rows above
        if t >= 0.33 - 1e-9:
            return 6.0 - 6.0 * (t - 0.33) / 0.27 if interpolation == "linear" and t < 0.6 else (
                6.0 if t < 0.6 else 0.0)
        return 3.0 * t / 0.33 if interpolation == "linear" else 0.0

    times = [k * 0.03 for k in range(30)]
    # the input set at t_k is held over the step [t_k, t_k+1] and recorded at t_k+1
    np.testing.assert_allclose(cols["mass.F"][1:], [table_value(t) for t in times], rtol=1e-12, atol=1e-12)
    # 11 * 0.03 = 0.32999999999999996 < 0.33 counts as reached: hold switches on the breakpoint
    assert cols["mass.F"][12] == 6.0
    xs = constant_force_positions([table_value(t) for t in times], 1.0, step_sizes(0.0, 0.9, 0.03))
    np.testing.assert_allclose(cols["mass.x"], xs, rtol=1e-12)


def test_time_table_columns_are_checked(mocks, tmp_path):
    ssd = mass_spring(mocks, tmp_path)
    system = read_system(ssd)
    for i, (header, message) in enumerate([("time,mass.F", "already fed by a connection"),
                                           ("time,mass.x", "not a Real input"),
                                           ("time,mass.nope", "has no variable 'nope'")]):
        table = tmp_path / f"t{i}.csv"
        table.write_text(f"{header}\n0,1\n")
        with pytest.raises(ConfigurationError, match=message):
            Simulation(system, RunSettings(inputs=(table,)))


# -- FMU status ----------------------------------------------------------------------------------------
def failing(mocks, tmp_path, mode, fail_time=0.5):
    return make_system(tmp_path / "fail.ssd",
                       {"mass": mocks["TsMockMass"], "spring": mocks["TsMockSpring"], "failer": mocks["TsMockFail"]},
                       [("mass.x", "spring.x"), ("spring.F", "mass.F")],
                       {"failer.mode": mode, "failer.fail_time": fail_time}, stop_time=1.0, step_size=0.1)


def test_discard_stops_the_run_and_keeps_the_rows_before(mocks, tmp_path):
    sim = Simulation(read_system(failing(mocks, tmp_path, mode=1)), RunSettings(output=tmp_path / "r.csv"))
    with pytest.raises(FMUStatusError) as info:
        sim.run()
    e = info.value
    assert (e.component, e.function, e.status_name, e.time) == ("failer", "fmi2DoStep", "Discard", 0.5)
    assert str(e) == "FMU 'failer' returned Discard from fmi2DoStep at t=0.5 s: mock discard at t=0.5"
    header, data = read_csv(e.csv_path)
    assert data[:, 0].tolist() == [k * 0.1 for k in range(6)]    # t0 and the five steps before t = 0.5
    meta = json.loads(e.json_path.read_text())
    assert meta["status"] == "failed" and meta["error"] == str(e) and meta["steps_completed"] == 5


def test_an_error_logged_while_leaving_initialisation_stops_the_run_before_the_first_step(mocks, tmp_path):
    """pythonfmu 0.7 answers exitInitializationMode with OK whatever happened; an FMU that logs an
    Error there (ours on a parameter out of range) is taken at its word: the run stops, naming it."""
    sim = Simulation(read_system(failing(mocks, tmp_path, mode=4)), RunSettings(output=tmp_path / "r.csv"))
    with pytest.raises(FMUStatusError) as info:
        sim.run()
    e = info.value
    assert (e.component, e.function, e.status_name, e.time, e.logged) == (
        "failer", "fmi2ExitInitializationMode", "Error", 0.0, True)
    assert str(e) == "FMU 'failer' logged Error during fmi2ExitInitializationMode at t=0 s: mock error in initialisation"
    assert json.loads(e.json_path.read_text())["steps_completed"] == 0


def spy_on_fmu_calls(monkeypatch) -> list:
    """Record every FMI call made on instances created from now on: (instance, function, status
    reported before the call: 'ok', 'error' or 'fatal')."""
    calls = []
    original = Slave.instantiate

    class Spy:
        def __init__(self, slave, dll):
            self._slave, self._dll = slave, dll

        def __getattr__(self, name):
            real = getattr(self._dll, name)
            if not name.startswith("fmi2"):
                return real
            slave = self._slave

            def call(*args):
                calls.append((slave.name, name, "fatal" if slave.fatal else "error" if slave.errored else "ok"))
                return real(*args)
            return call

    def instantiate(self):
        original(self)
        spy = Spy(self, self.fmu.dll)
        self.fmu.dll = spy
        self.c_get_real, self.c_set_real, self.c_do_step = spy.fmi2GetReal, spy.fmi2SetReal, spy.fmi2DoStep

    monkeypatch.setattr(Slave, "instantiate", instantiate)
    return calls


def test_fatal_stops_the_run_and_no_call_reaches_the_instance_afterwards(mocks, tmp_path, monkeypatch):
    calls = spy_on_fmu_calls(monkeypatch)
    sim = Simulation(read_system(failing(mocks, tmp_path, mode=2, fail_time=0.3)),
                     RunSettings(output=tmp_path / "r.csv"))
    with pytest.raises(FMUStatusError) as info:
        sim.run()
    assert (info.value.component, info.value.status_name, info.value.time) == ("failer", "Fatal", 3 * 0.1)
    assert "mock fatal at t=0.3" in info.value.message
    failer = [(f, state) for c, f, state in calls if c == "failer"]
    assert ("fmi2DoStep", "ok") in failer                       # it was called while healthy
    assert [f for f, state in failer if state == "fatal"] == []  # and never after the Fatal
    assert ("mass", "fmi2Terminate", "ok") in calls and ("mass", "fmi2FreeInstance", "ok") in calls
    # the host survives: the same process runs on
    monkeypatch.undo()
    _, result, _ = run(mass_spring(mocks, tmp_path), tmp_path)
    assert result.status == "completed"


def test_error_stops_the_run_and_only_free_instance_follows(mocks, tmp_path, monkeypatch):
    if "TsMockErrorC" not in mocks:
        pytest.skip("TsMockErrorC needs a C compiler (pythonfmu cannot return fmi2Error)")
    calls = spy_on_fmu_calls(monkeypatch)
    ssd = make_system(tmp_path / "err.ssd", {"mass": mocks["TsMockMass"], "bad": mocks["TsMockErrorC"]}, (),
                      {"bad.fail_time": 0.25}, stop_time=1.0, step_size=0.05)
    sim = Simulation(read_system(ssd), RunSettings(output=tmp_path / "r.csv"))
    with pytest.raises(FMUStatusError) as info:
        sim.run()
    assert str(info.value) == "FMU 'bad' returned Error from fmi2DoStep at t=0.25 s: mock error at t=0.25"
    _, data = read_csv(info.value.csv_path)
    assert len(data) == 6                                  # t0 and the steps 0 .. 0.2
    # FMI 2.0 state machine: after fmi2Error only fmi2FreeInstance (or fmi2Reset) may follow
    assert [f for c, f, state in calls if c == "bad" and state == "error"] == ["fmi2FreeInstance"]


def test_failed_instantiation_is_reported_and_the_others_are_freed(mocks, tmp_path, monkeypatch):
    monkeypatch.setenv("TSMOCK_FAIL_INSTANTIATE", "1")
    calls = spy_on_fmu_calls(monkeypatch)
    sim = Simulation(read_system(failing(mocks, tmp_path, mode=0)), RunSettings(output=tmp_path / "r.csv"))
    with pytest.raises(FMUStatusError) as info:
        sim.run()
    assert (info.value.component, info.value.function) == ("failer", "fmi2Instantiate")
    assert str(info.value).startswith("FMU 'failer' could not be instantiated: ")
    assert "mock instantiation failure" in str(info.value) and "\n" not in str(info.value)
    assert ("mass", "fmi2FreeInstance", "ok") in calls and ("spring", "fmi2FreeInstance", "ok") in calls
    assert [c for c in calls if c[0] == "failer"] == []        # no call on an instance that does not exist
    assert json.loads((tmp_path / "r.json").read_text())["status"] == "failed"


def test_warning_status_is_logged_and_the_run_goes_on(mocks, tmp_path, caplog):
    if "TsMockErrorC" not in mocks:
        pytest.skip("TsMockErrorC needs a C compiler (pythonfmu cannot return fmi2Warning)")
    ssd = make_system(tmp_path / "w.ssd", {"w": mocks["TsMockErrorC"]}, (),
                      {"w.fail_time": 0.25, "w.fail_status": 1}, stop_time=0.3, step_size=0.05)
    with caplog.at_level(logging.WARNING, logger="tethersim.fmu"):
        _, result, cols = run(ssd, tmp_path)
    assert result.status == "completed" and cols["time"][-1] == 0.3
    messages = [(r.name, r.getMessage()) for r in caplog.records]
    assert ("tethersim.fmu.w", "mock error at t=0.25") in messages           # the FMU's own message
    assert ("tethersim.fmu.w", "fmi2DoStep returned Warning at t=0.25 s") in messages


def test_warning_is_logged_under_the_instance_name(mocks, tmp_path, caplog):
    ssd = make_system(tmp_path / "warn.ssd", {"warner": mocks["TsMockFail"]}, {}, {"warner.mode": 3},
                      stop_time=0.2, step_size=0.1)
    with caplog.at_level(logging.WARNING, logger="tethersim.fmu"):
        _, result, _ = run(ssd, tmp_path)
    assert result.status == "completed"
    messages = [(r.name, r.getMessage()) for r in caplog.records]
    assert ("tethersim.fmu.warner", "mock warning at t=0") in messages
    assert ("tethersim.fmu.warner", "mock warning at t=0.1") in messages


def test_interrupted_run_keeps_rows_and_says_so(mocks, tmp_path, monkeypatch):
    from tethersim.master import execution

    updates = []

    def update(self, t):
        updates.append(t)
        if len(updates) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(execution.Progress, "update", update)
    ssd = make_system(tmp_path / "clock.ssd", {"clock": mocks["TsMockClock"]}, stop_time=100.0, step_size=0.1)
    sim = Simulation(read_system(ssd), RunSettings(output=tmp_path / "r.csv"))
    with pytest.raises(KeyboardInterrupt):
        sim.run()
    _, data = read_csv(tmp_path / "r.csv")
    assert len(data) == 66          # t0, then steps 0..64 (progress is polled every 64 steps)
    meta = json.loads((tmp_path / "r.json").read_text())
    assert meta["status"] == "interrupted" and meta["rows"] == 66


# -- results, archives ---------------------------------------------------------------------------------
def test_metadata_and_default_recording(mocks, tmp_path):
    sim, result, cols = run(mass_spring(mocks, tmp_path), tmp_path)
    assert list(cols) == ["time", "mass.x", "mass.v", "spring.F"]   # all outputs, time first
    meta = json.loads(result.json_path.read_text())
    assert meta["status"] == "completed"
    assert meta["algorithm"] == "gauss-seidel" and meta["step_size"] == H and meta["n_steps"] == 10
    assert meta["parameters"] == {"mass.m": M, "spring.k": K, "mass.x0": X0}
    # every Real parameter as the FMUs report it after initialisation, defaults included
    assert meta["effective_parameters"] == {"mass.m": M, "mass.x0": X0, "mass.v0": 0.0, "spring.k": K,
                                            "spring.anchor": 0.0}
    assert set(meta["versions"]) >= {"python", "fmpy", "pythonfmu", "tethersim"}
    assert meta["wall_time"] > 0 and meta["rows"] == 11
    assert result.final_values["mass.x"] == cols["mass.x"][-1]


def test_ssp_archive_runs_like_the_ssd(mocks, tmp_path):
    ssd = mass_spring(mocks, tmp_path)
    ssp = write_ssp(read_system(ssd), tmp_path / "ms.ssp")
    _, _, from_ssd = run(ssd, tmp_path, output=tmp_path / "a.csv")
    _, _, from_ssp = run(ssp, tmp_path, output=tmp_path / "b.csv")
    for name in from_ssd:
        assert from_ssp[name].tolist() == from_ssd[name].tolist()


def test_fmu_messages_survive_a_freed_logger_of_another_fmpy_user(mocks, tmp_path):
    # fmpy keeps ONE process-wide logger behind its native proxy; another user installing a
    # callback that is then freed must not make the next FMU message of a run crash the host.
    # In a subprocess, since the failure mode is a segmentation fault.
    import subprocess
    import sys

    ssd = failing(mocks, tmp_path, mode=1)
    script = f"""
import gc, sys
from ctypes import byref
from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy
from tethersim.master import FMUStatusError, RunSettings, Simulation, read_system
sim = Simulation(read_system({str(ssd)!r}), RunSettings(output={str(tmp_path / 'r.csv')!r}))
other = fmi2CallbackFunctions()
other.logger = fmi2CallbackLoggerTYPE(lambda *args: None)
addLoggerProxy(byref(other))
del other
gc.collect()
try:
    sim.run()
except FMUStatusError as e:
    print(e)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().endswith("mock discard at t=0.5")


# -- FMI 3.0 ---------------------------------------------------------------------------------------------
def fmi3_system(mocks, tmp_path, **params):
    if "TsMockClock3" not in mocks:
        pytest.skip("TsMockClock3 (FMI 3.0) needs a C compiler")
    # listed against the flow: clock (FMI 2) -> clock3 (FMI 3, y = 2 u feeds through) -> adder (FMI 2)
    return make_system(tmp_path / "fmi3.ssd", {"adder": mocks["TsMockAdder"], "clock3": mocks["TsMockClock3"],
                                               "clock": mocks["TsMockClock"]},
                       [("clock.t", "clock3.u"), ("clock3.t", "adder.a"), ("clock3.y", "adder.b")],
                       {"adder.offset": 1.0, **{f"clock3.{k}": v for k, v in params.items()}},
                       stop_time=0.5, step_size=0.1)


def test_fmi3_and_fmi2_fmus_in_one_system(mocks, tmp_path):
    sim, result, cols = run(fmi3_system(mocks, tmp_path), tmp_path)
    assert sim.plan.step_order == ["clock", "clock3", "adder"]
    assert result.status == "completed" and cols["time"].tolist() == [0.1 * k for k in range(5)] + [0.5]
    np.testing.assert_allclose(cols["clock3.t"], cols["time"], rtol=1e-15)          # the FMI 3 clock
    np.testing.assert_allclose(cols["clock3.y"], 2.0 * cols["clock.t"], rtol=1e-15)  # FMI 2 -> FMI 3
    # adder = a + b + offset = t + 2 t + 1, every value of the same communication point (Gauss-Seidel)
    np.testing.assert_allclose(cols["adder.y"], 3.0 * cols["time"] + 1.0, rtol=1e-15)


def test_fmi3_error_and_warning(mocks, tmp_path, caplog):
    sim = Simulation(read_system(fmi3_system(mocks, tmp_path, fail_time=0.3, fail_status=3)),
                     RunSettings(output=tmp_path / "e.csv"))
    with pytest.raises(FMUStatusError) as info:
        sim.run()
    assert str(info.value) == "FMU 'clock3' returned Error from fmi3DoStep at t=0.3 s: mock3 failure at t=0.3"
    with caplog.at_level(logging.WARNING, logger="tethersim.fmu"):
        _, result, _ = run(fmi3_system(mocks, tmp_path, fail_time=0.3, fail_status=1), tmp_path)
    assert result.status == "completed"
    messages = [(r.name, r.getMessage()) for r in caplog.records]
    assert ("tethersim.fmu.clock3", "mock3 failure at t=0.4") in messages
    assert ("tethersim.fmu.clock3", "fmi3DoStep returned Warning at t=0.4 s") in messages
