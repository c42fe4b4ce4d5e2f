"""Lumped-mass cable core (tethersim.cores.lumped, MoorDyn) against the quasi-static cable core.

Reference: tethersim.cores.cable.CableSolver, the elastic catenary / shooting solution of the same
parameters (itself checked against MoorPy and a scipy shooting reference in test_cable*.py). At rest
and under very slow motion the lumped-mass line must reproduce it (issue 7: <= 1 % at 50 segments);
under fast motion it must differ (the point of a dynamic cable).
"""

import gc
import math
import pickle
import sys

import numpy as np
import pytest

from tethersim.cores.cable import CableParams, CableSolver
from tethersim.cores.lumped import SEABED_DEPTH, LumpedCable, LumpedParameterError, LumpedParams, hermite

pytest.importorskip("moordyn")

TOP = (0.0, 0.0, 0.0)
END = (30.0, 0.0, 40.0)       # the UmbilicalCable FMU's default geometry: span 50 m, length 60 m
#: issue 7: agreement with the quasi-static cable at rest and under slow motion, at 50 segments
TOLERANCE_50 = 0.01


def _rel(a, b):
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


@pytest.fixture(scope="module")
def at_rest():
    """Relative end/top force error at rest per segment count (the convergence table)."""
    ref = CableSolver().solve(TOP, END)
    table = {}
    for n in (10, 20, 50):
        cable = LumpedCable(LumpedParams(n_segments=n), TOP, END)
        try:
            table[n] = (_rel(cable.end_force, ref.end_force), _rel(cable.top_force, ref.top_force))
        finally:
            cable.close()
    return table


def test_defaults_are_those_of_the_quasi_static_cable():
    lumped = LumpedParams()
    for name, value in vars(CableParams()).items():
        if name == "relative_drag":
            continue   # a quasi-static model choice: the lumped-mass cable's drag is relative by nature
        assert getattr(lumped, name) == value, name


def test_at_rest_agrees_with_quasi_static_cable_and_converges_with_segments(at_rest):
    print("\nsegments  |end force error|  |top force error|  (relative to tethersim.cores.cable)")
    for n, (end_err, top_err) in at_rest.items():
        print(f"{n:8d}  {end_err:17.2e}  {top_err:17.2e}")
    assert at_rest[50][0] <= TOLERANCE_50
    assert at_rest[50][1] <= TOLERANCE_50
    assert at_rest[50][0] < at_rest[20][0] < at_rest[10][0]   # the discretisation error shrinks


def test_at_rest_stays_at_rest():
    """Holding the ends, the dynamic line stays at the static solution (the initial state is an
    equilibrium of MoorDyn's own dynamics, not only of its initial-condition solver)."""
    ref = CableSolver().solve(TOP, END)
    cable = LumpedCable(LumpedParams(n_segments=20), TOP, END)
    try:
        for _ in range(40):
            cable.step(0.05, TOP, END, (0.0, 0.0, 0.0))
        assert _rel(cable.end_force, ref.end_force) <= TOLERANCE_50
    finally:
        cable.close()


@pytest.mark.slow
def test_three_dimensional_geometry_in_a_current_after_settling():
    """In a current MoorDyn's initial state is its no-current equilibrium (its IC generation runs
    without water kinematics: "No Waves or Currents" in its log); held ends then drift to the steady
    state over hundreds of seconds (measured: still 47 % off after 120 s). Settled like
    tests/cable_reference.moordyn_forces (force change < 1e-4 over 50 s), it matches."""
    current = (0.1, 0.15, 0.0)
    end = (20.0, 15.0, 42.0)
    ref = CableSolver().solve(TOP, end, current)
    cable = LumpedCable(LumpedParams(n_segments=50), TOP, end, current)
    history = []
    try:
        while cable.time < 1500.0:
            cable.step(1.0, TOP, end, (0.0, 0.0, 0.0))
            history.append(cable.end_force)
            if len(history) > 50 and _rel(history[-1], history[-51]) < 1e-4:
                break
        err = _rel(cable.end_force, ref.end_force), _rel(cable.top_force, ref.top_force)
    finally:
        cable.close()
    print(f"\n3-D in current, 50 segments, settled {cable.time:.0f} s: end {err[0]:.2e}, top {err[1]:.2e}")
    assert max(err) <= TOLERANCE_50


def test_in_a_current_starting_from_the_quasi_static_shape_agrees_at_once():
    """MoorDyn's own initial state ignores the current (see the slow test below); started from the
    quasi-static cable's shape (and settled SHAPE_SETTLE_TIME with the ends held) the 50-segment line
    agrees within 1 % from t0 on (measured 4.7e-3 at t0, 3.7e-3 after 20 s more)."""
    current, end = (0.1, 0.15, 0.0), (20.0, 15.0, 42.0)
    ref = CableSolver().solve(TOP, end, current)
    cable = LumpedCable(LumpedParams(n_segments=50), TOP, end, current, initial_shape=ref.shape(51))
    try:
        at_start = _rel(cable.end_force, ref.end_force), _rel(cable.top_force, ref.top_force)
        for _ in range(50):
            cable.step(0.2, TOP, end, (0.0, 0.0, 0.0))
        later = _rel(cable.end_force, ref.end_force), _rel(cable.top_force, ref.top_force)
    finally:
        cable.close()
    print(f"\nin current from the quasi-static shape, 50 segments: t0 {max(at_start):.2e}, 10 s {max(later):.2e}")
    assert max(at_start) <= TOLERANCE_50 and max(later) <= TOLERANCE_50


@pytest.mark.parametrize("shape,match", [(np.zeros((5, 3)), "node positions"),
                                         (np.linspace(TOP, (30.0, 0.0, 41.0), 11), "end node")])
def test_a_wrong_initial_shape_is_refused(shape, match):
    with pytest.raises(LumpedParameterError, match=match):
        LumpedCable(LumpedParams(n_segments=10), TOP, END, initial_shape=shape)


def test_very_slow_motion_tracks_the_quasi_static_cable():
    """The vehicle end creeps north at 0.005 m/s (smooth start over 4 s) for 20 s; at every step the
    end force stays within 1 % of the static solution at the current position (50 segments).
    Measured: at 0.02 m/s the cable's own drag (0.5 rho d Cd v^2 ~ 2e-3 N/m over 60 m against a
    1.25 N end force) already moves the force by 1.2 %, so "very slow" means a few mm/s here."""
    solver = CableSolver()
    cable = LumpedCable(LumpedParams(n_segments=50), TOP, END)
    h, speed, ramp, worst = 0.1, 0.005, 4.0, 0.0
    try:
        for k in range(1, 201):
            t = k * h
            if t < ramp:
                x = speed * (t / 2 - ramp / (2 * math.pi) * math.sin(math.pi * t / ramp))
                u = speed * (1 - math.cos(math.pi * t / ramp)) / 2
            else:
                x, u = speed * (t - ramp / 2), speed
            end = (END[0] + x, 0.0, END[2])
            cable.step(h, TOP, end, (u, 0.0, 0.0))
            worst = max(worst, _rel(cable.end_force, solver.solve(TOP, end).end_force))
    finally:
        cable.close()
    print(f"\nslow motion (0.005 m/s, 50 segments): worst end-force error {worst:.2e}")
    assert worst <= TOLERANCE_50


def test_a_slow_winch_tracks_the_quasi_static_cable():
    """Reeling in at 0.01 m/s (smooth start over 4 s) for 20 s, 20 segments: the end force follows the
    static solution for the current length within 1 % (measured 2e-3). MoorDyn is given the length
    rate over each step; jumping the length instead (1 mm in one step) dropped the force by 84 %."""
    solver = CableSolver()
    cable = LumpedCable(LumpedParams(n_segments=20), TOP, END)
    h, rate, ramp, worst = 0.1, 0.01, 4.0, 0.0
    try:
        for k in range(1, 201):
            t = k * h
            reeled = rate * (t / 2 - ramp / (2 * math.pi) * math.sin(math.pi * t / ramp)) if t < ramp \
                else rate * (t - ramp / 2)
            length = 60.0 - reeled
            cable.step(h, TOP, END, (0.0, 0.0, 0.0), length=length)
            worst = max(worst, _rel(cable.end_force, solver.solve(TOP, END, length=length).end_force))
        assert cable.length == length
    finally:
        cable.close()
    print(f"\nslow winch (0.01 m/s, 20 segments): worst end-force error {worst:.2e}")
    assert worst <= TOLERANCE_50


def manoeuvre(cable, solver, axis, distance, duration, hold=4.0, h=0.05):
    """The vehicle end moves `distance` m along NED axis `axis` in `duration` s with a smooth velocity
    (1 - cos) profile (peak 2 distance / duration m/s), then holds. Returns rows
    (t, |dynamic end force|, quasi-static end tension, |dynamic top force|, quasi-static top tension)."""
    rows = []
    for k in range(1, int(round((duration + hold) / h)) + 1):
        t = k * h
        if t < duration:
            s = t / duration
            d = distance * (s - math.sin(2 * math.pi * s) / (2 * math.pi))
            v = distance / duration * (1 - math.cos(2 * math.pi * s))
        else:
            d, v = distance, 0.0
        end, velocity = np.array(END), np.zeros(3)
        end[axis] += d
        velocity[axis] = v
        cable.step(h, TOP, end, velocity)
        ref = solver.solve(TOP, end)
        rows.append((t, np.linalg.norm(cable.end_force), ref.end_tension, np.linalg.norm(cable.top_force),
                     ref.top_tension))
    return np.array(rows)


#: The fast manoeuvre: the vehicle end pulls 4 m away from the top (north) in 4 s, peak 2 m/s. The
#: quasi-static cable stays slack (span 50 -> 53.7 m, length 60 m); the real one cannot follow through
#: the water and its end part snaps taut.
PULL = dict(axis=0, distance=4.0, duration=4.0)
SINKING = 0.10  # N/m: the tether the pull was measured with


def test_fast_pull_shows_the_dynamic_snap_load():
    """Measured (segment-converged, see the slow test): peak end tension 145.1 N at 20 segments,
    143.7 N at 50, 143.5 N at 100, against a quasi-static peak of 1.46 N."""
    # measured on a sinking 0.10 N/m tether; the buoyant default settles more slowly after the pull
    cable = LumpedCable(LumpedParams(n_segments=20, wet_weight=SINKING), TOP, END)
    try:
        rows = manoeuvre(cable, CableSolver(CableParams(wet_weight=SINKING)), **PULL)
    finally:
        cable.close()
    dyn, qs = rows[:, 1].max(), rows[:, 2].max()
    t_peak = rows[np.argmax(rows[:, 1]), 0]
    print(f"\npull 4 m / 4 s, 20 segments: peak end tension {dyn:.3f} N at t = {t_peak:.2f} s, quasi-static "
          f"peak {qs:.3f} N (x {dyn / qs:.0f}); top {rows[:, 3].max():.3f} vs {rows[:, 4].max():.3f} N")
    assert dyn > 10.0 * qs
    assert rows[-1, 1] == pytest.approx(rows[-1, 2], rel=0.05)   # and it settles back towards the static value


def test_both_end_load_estimates_agree_at_rest_without_current():
    forces = []
    for loads in (0, 1):
        cable = LumpedCable(LumpedParams(n_segments=10, end_node_loads=loads), TOP, END)
        try:
            cable.step(0.05, TOP, END, (0.0, 0.0, 0.0))
            forces.append(np.r_[cable.end_force, cable.top_force])
        finally:
            cable.close()
    np.testing.assert_allclose(forces[0], forces[1], rtol=1e-6, atol=1e-9)


def test_state_restore_gives_identical_continuation():
    cable = LumpedCable(LumpedParams(n_segments=10), TOP, END)
    try:
        for k in range(5):
            cable.step(0.05, TOP, (END[0], 0.0, END[2] + 0.02 * k), (0.0, 0.0, 0.4))
        state = pickle.loads(pickle.dumps(cable.get_state()))

        def run():
            out = []
            for k in range(20):
                cable.step(0.05, TOP, (END[0] - 0.03 * k, 0.0, END[2] + 0.1), (-0.6, 0.0, 0.0))
                out.append(np.r_[cable.end_force, cable.top_force, cable.time])
            return np.array(out)

        first = run()
        cable.set_state(state)
        second = run()
    finally:
        cable.close()
    np.testing.assert_array_equal(first, second)


def test_state_restores_into_another_instance():
    a = LumpedCable(LumpedParams(n_segments=10), TOP, END)
    b = LumpedCable(LumpedParams(n_segments=10), TOP, END)
    try:
        for k in range(5):
            a.step(0.05, TOP, (END[0] + 0.05 * k, 0.0, END[2]), (1.0, 0.0, 0.0))
        b.set_state(a.get_state())
        c = LumpedCable.from_state(LumpedParams(n_segments=10), a.get_state())
        for k in range(10):
            for cable in (a, b, c):
                cable.step(0.05, TOP, (END[0] + 0.25 + 0.05 * k, 0.0, END[2]), (1.0, 0.0, 0.0))
            np.testing.assert_array_equal(a.end_force, b.end_force)
            np.testing.assert_array_equal(a.end_force, c.end_force)
    finally:
        a.close()
        b.close()
        c.close()


def test_a_failed_step_leaves_the_state_unchanged():
    cable = LumpedCable(LumpedParams(n_segments=10), TOP, END)
    try:
        before = cable.get_state()
        with pytest.raises(LumpedParameterError, match="end"):
            cable.step(0.05, TOP, (math.nan, 0.0, 40.0), (0.0, 0.0, 0.0))
        with pytest.raises(LumpedParameterError, match="current"):
            cable.step(0.05, TOP, END, (0.0, 0.0, 0.0), current=(math.inf, 0.0, 0.0))
        with pytest.raises(LumpedParameterError, match="length"):   # checked after a valid new current
            cable.step(0.05, TOP, END, (0.0, 0.0, 0.0), length=-1.0, current=(0.3, 0.0, 0.0))
        after = cable.get_state()
        assert after["moordyn"] == before["moordyn"] and after["time"] == before["time"]
        assert np.array_equal(after["current"], before["current"])
    finally:
        cable.close()


def test_moordyn_console_output_is_captured_not_printed(capfd):
    cable = LumpedCable(LumpedParams(n_segments=5), TOP, END)
    cable.step(0.05, TOP, END, (0.0, 0.0, 0.0))
    cable.close()
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert any("MoorDyn" in line for line in cable.messages)


@pytest.mark.parametrize("field,value,match", [
    ("EA", 0.0, "EA"), ("n_segments", 0, "n_segments"), ("n_segments", 2.5, "n_segments"),
    ("damping_ratio", 1.5, "damping_ratio"), ("diameter", math.inf, "diameter"),
    ("wet_weight", -1.0, "mass per length"), ("end_node_loads", 2, "end_node_loads"),
])
def test_bad_parameters_are_refused_by_name(field, value, match):
    with pytest.raises(LumpedParameterError, match=match):
        LumpedParams(**{field: value})


def test_hermite_path_meets_positions_and_velocities():
    p0, v0, p1, v1, h = np.array([0.0, 1, 2]), np.array([1.0, 0, 0]), np.array([1.0, 2, 2]), np.array([0, 1.0, 0]), 0.5
    np.testing.assert_allclose(hermite(p0, v0, p1, v1, h, 0.0), p0)
    np.testing.assert_allclose(hermite(p0, v0, p1, v1, h, 1.0), p1)
    eps = 1e-6
    np.testing.assert_allclose((hermite(p0, v0, p1, v1, h, eps) - p0) / (eps * h), v0, atol=1e-5)
    np.testing.assert_allclose((p1 - hermite(p0, v0, p1, v1, h, 1 - eps)) / (eps * h), v1, atol=1e-5)


@pytest.mark.slow
def test_snap_load_converges_with_segments():
    """The dynamic peak of the fast pull per segment count (measured: 148.86, 145.06, 143.72 N at 10,
    20, 50 segments, 143.52 N at 100; with end_node_loads = 0: 146.95, 144.11, 143.33, 143.33 N)."""
    peaks = {}
    for n in (10, 20, 50):
        cable = LumpedCable(LumpedParams(n_segments=n, wet_weight=SINKING), TOP, END)
        try:
            peaks[n] = manoeuvre(cable, CableSolver(CableParams(wet_weight=SINKING)), **PULL)[:, 1].max()
        finally:
            cable.close()
        print(f"\n{n} segments: peak end tension of the fast pull {peaks[n]:.3f} N")
    assert abs(peaks[50] - peaks[20]) < abs(peaks[20] - peaks[10])
    assert peaks[50] == pytest.approx(peaks[20], rel=0.01)


def test_internal_steps_count_moordyn_time_steps():
    params = LumpedParams(n_segments=10)
    cable = LumpedCable(params, TOP, END)
    try:
        h = 0.05
        cable.step(h, TOP, END, (0.0, 0.0, 0.0))
        n = cable.internal_steps
        assert h <= n * params.time_step < h + params.coupling_substeps * params.time_step
    finally:
        cable.close()


def test_initial_shape_with_zero_components_is_taken_exactly():
    """A plane shape (y = 0 everywhere, -0.0 after the NED -> MoorDyn map) in the standard geometry:
    the vehicle right below the top in a 0.3 m/s current (models/Current.ssv, the default system)."""
    end, current = (-0.2, 0.0, 29.9), (0.3, 0.0, 0.0)
    ref = CableSolver().solve(TOP, end, current)
    cable = LumpedCable(LumpedParams(n_segments=50), TOP, end, current, initial_shape=ref.shape(51))
    try:
        assert _rel(cable.end_force, ref.end_force) <= TOLERANCE_50
        assert np.all(cable.node_positions()[:, 1] == 0.0)
    finally:
        cable.close()


# -- a current that changes during the run (MoorDyn's external water kinematics) -------------------------

class SteadyProfileCable(LumpedCable):
    """The route before the current could change: MoorDyn's steady current profile (Currents 1, a
    current_profile.txt of two equal rows spanning the water column), no external kinematics. Kept
    here as the reference for a constant current."""

    def _write_input(self):
        path = super()._write_input()
        c = (float(self.current[0]), -float(self.current[1]), -float(self.current[2]))   # NED -> z up
        (self._dir / "current_profile.txt").write_text(
            "--- MoorDyn steady currents (uniform) ---\nwritten by tests/test_lumped.py\n"
            "z (m), ux (m/s), uy (m/s), uz (m/s)\n"
            f"{-SEABED_DEPTH - 1.0!r} {c[0]!r} {c[1]!r} {c[2]!r}\n1.0 {c[0]!r} {c[1]!r} {c[2]!r}\n")
        text = path.read_text()
        assert "1  WaveKin\n0  Currents\n" in text
        path.write_text(text.replace("1  WaveKin\n0  Currents\n", "1  Currents\n" if any(c) else ""))
        return path

    def _init_water_kinematics(self):
        return 0

    def _set_water_kinematics(self, current):
        assert np.array_equal(current, self.current), "the steady profile cannot change"


def _run_moving(cls, end, current, shape):
    """End forces at t0 and over 40 steps of 0.05 s with the vehicle end moving (0.2, 0, 0.1) m/s."""
    ref = CableSolver().solve(TOP, end, current)
    cable = cls(LumpedParams(n_segments=50), TOP, end, current, initial_shape=ref.shape(51) if shape else None)
    try:
        rows = [np.r_[cable.end_force, cable.top_force]]
        for k in range(1, 41):
            cable.step(0.05, TOP, np.array(end) + [0.01 * k, 0.0, 0.005 * k], (0.2, 0.0, 0.1), current=current)
            rows.append(np.r_[cable.end_force, cable.top_force])
    finally:
        cable.close()
    return np.array(rows)


@pytest.mark.parametrize("end,current,shape", [
    ((20.0, 15.0, 42.0), (0.1, 0.15, 0.0), True),     # 3-D, from the quasi-static shape
    ((20.0, 15.0, 42.0), (0.1, 0.15, 0.0), False),    # from MoorDyn's no-current equilibrium
    ((30.0, 0.0, 40.0), (0.0, 0.1, 0.05), False),     # a vertical component too
    ((30.0, 0.0, 40.0), (0.0, 0.0, 0.0), False),
])
def test_a_constant_current_gives_the_forces_of_the_steady_current_profile(end, current, shape):
    """The external kinematics give MoorDyn exactly the current its steady profile gave (measured:
    bitwise equal end and top forces, at t0 and over 2 s of motion; rtol 1e-12 leaves room for the
    rounding of the profile's interpolation between its two rows)."""
    new = _run_moving(LumpedCable, end, current, shape)
    before = _run_moving(SteadyProfileCable, end, current, shape)
    np.testing.assert_allclose(new, before, rtol=1e-12, atol=1e-14)
    assert np.any(new[0] != new[-1])   # it did move


def test_a_current_change_enters_in_the_step_it_is_given():
    """Set at doStep k, the new current acts over that step (held, see tethersim/cores/lumped.py): the forces
    are those of the unchanged run up to step k - 1 and differ from step k on, in the direction of the
    added drag (a current towards north pulls the vehicle end north)."""
    cables = [LumpedCable(LumpedParams(n_segments=10), TOP, END) for _ in range(2)]
    try:
        forces = [[], []]
        for k in range(1, 9):
            for i, cable in enumerate(cables):
                current = (0.3, 0.0, 0.0) if i == 1 and k >= 5 else None
                cable.step(0.05, TOP, END, (0.0, 0.0, 0.0), current=current)
                forces[i].append(cable.end_force)
        assert cables[1].current.tolist() == [0.3, 0.0, 0.0]
    finally:
        for cable in cables:
            cable.close()
    same, changed = np.array(forces[0]), np.array(forces[1])
    np.testing.assert_array_equal(changed[:4], same[:4])
    assert np.all(changed[4:, 0] > same[4:, 0])


def _settle(cable, current, h=1.0, window=50, change=1e-4, longest=1500.0):
    """Hold the ends at TOP, END with `current` until the end force changes less than `change`
    (relative) over `window` s or `longest` s have passed."""
    history = []
    while cable.time < longest:
        cable.step(h, TOP, END, (0.0, 0.0, 0.0), current=current)
        history.append(cable.end_force)
        if len(history) > window and _rel(history[-1], history[-1 - window]) < change:
            break


#: The current step of the tests below: 0.1 -> 0.3 m/s north, standard geometry (TOP, END). Measured
#: settling: error of the 50-segment line against the quasi-static cable in 0.3 m/s 100 % at 10 s, 82 %
#: at 100 s, 6.4 % at 200 s, 0.56 % at 300 s, 0.21 % from 400 s on (the pendulum mode of the slack line,
#: overdamped by drag, relaxes with a time constant of some 25 s once it has swung over).
C0, C1 = (0.1, 0.0, 0.0), (0.3, 0.0, 0.0)


def test_after_a_current_step_the_line_settles_where_one_started_in_that_current():
    """5 segments (cheap; the same dynamics of the slack line): stepped from C0 to C1, the line reaches the
    steady state of the same line started in C1 (measured relative end-force difference 4.5e-6 after
    600 s, 2.7e-1 after 200 s; 6.6e-1 between the two steady states before the step)."""
    solver = CableSolver()
    stepped = LumpedCable(LumpedParams(n_segments=5), TOP, END, C0, initial_shape=solver.solve(TOP, END, C0).shape(6))
    started = LumpedCable(LumpedParams(n_segments=5), TOP, END, C1, initial_shape=solver.solve(TOP, END, C1).shape(6))
    try:
        before = _rel(stepped.end_force, started.end_force)
        for _ in range(600):
            stepped.step(1.0, TOP, END, (0.0, 0.0, 0.0), current=C1)
            started.step(1.0, TOP, END, (0.0, 0.0, 0.0))
        after = _rel(stepped.end_force, started.end_force), _rel(stepped.top_force, started.top_force)
    finally:
        stepped.close()
        started.close()
    print(f"\ncurrent step {C0} -> {C1}, 5 segments: end-force difference to the line started in C1 "
          f"{before:.2e} before, {after[0]:.2e} (top {after[1]:.2e}) after 600 s")
    assert before > 0.3
    assert max(after) <= 1e-4


@pytest.mark.slow
def test_after_a_current_step_the_end_force_settles_at_the_quasi_static_one():
    """50 segments, the current steps from C0 to C1 at t = 1 s: settled (end force changing < 1e-4 over
    50 s), the end and top forces are within 1 % of the quasi-static cable in C1 (issue 7's figure).
    Measured 2.1e-3 (end) and 8.8e-4 (top) after 600 s; the same error as a line started in C1
    (segment trend of the settled end-force error: 28 %, 6.1 %, 1.4 %, 0.21 % at 5, 10, 20, 50
    segments)."""
    ref0, ref1 = CableSolver().solve(TOP, END, C0), CableSolver().solve(TOP, END, C1)
    cable = LumpedCable(LumpedParams(n_segments=50), TOP, END, C0, initial_shape=ref0.shape(51))
    try:
        cable.step(1.0, TOP, END, (0.0, 0.0, 0.0))
        before = _rel(cable.end_force, ref1.end_force)
        _settle(cable, C1)
        err = _rel(cable.end_force, ref1.end_force), _rel(cable.top_force, ref1.top_force)
    finally:
        cable.close()
    print(f"\ncurrent step {C0} -> {C1}, 50 segments, settled after {cable.time:.0f} s: end {err[0]:.2e}, "
          f"top {err[1]:.2e} (before the step {before:.2e})")
    assert before > 0.5
    assert max(err) <= TOLERANCE_50


def test_state_restore_gives_identical_continuation_with_a_changing_current():
    """MoorDyn's serialized state holds no water kinematics: set_state must give MoorDyn the saved
    current again. The continuation keeps the current (None) for its first steps, so a restore that left
    MoorDyn at the last current of the first run would show."""
    cable = LumpedCable(LumpedParams(n_segments=10), TOP, END, (0.1, 0.0, 0.0))
    other = None
    try:
        for k in range(5):
            cable.step(0.05, TOP, (END[0], 0.0, END[2] + 0.02 * k), (0.0, 0.0, 0.4))
        state = pickle.loads(pickle.dumps(cable.get_state()))

        def run(c):
            out = []
            for k in range(20):
                current = None if k < 5 else (0.1 + 0.02 * k, 0.05, 0.0)
                c.step(0.05, TOP, (END[0] - 0.03 * k, 0.0, END[2] + 0.1), (-0.6, 0.0, 0.0), current=current)
                out.append(np.r_[c.end_force, c.top_force, c.time, c.current])
            return np.array(out)

        first = run(cable)
        cable.set_state(state)
        second = run(cable)
        other = LumpedCable.from_state(LumpedParams(n_segments=10), state)
        third = run(other)
    finally:
        cable.close()
        if other is not None:
            other.close()
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(first, third)
    assert np.any(first[4, :6] != first[-1, :6])


def test_moordyn_calls_give_back_the_references_to_none_they_lose():
    """cmoordyn 2.7.2 returns None without a reference from SetLineUnstretchedLength(Vel) and
    Deserialize; uncorrected, the reference count of None fell by two per step and a long run aborted
    the process (measured: "Fatal Python error: none_dealloc" in the second 60 s run of 1200 steps, 50
    segments, in one plain Python 3.11 process)."""
    cable = LumpedCable(LumpedParams(n_segments=5), TOP, END)
    try:
        cable.step(0.05, TOP, END, (0.0, 0.0, 0.0), length=59.99)   # every call used once (first use probes)
        cable.set_state(cable.get_state())
        # the collector must not run inside the count: freeing unrelated garbage that holds None
        # lowers the count too (seen: 59 fewer after 200 steps with nothing lost by moordyn)
        gc.collect()
        gc.disable()
        try:
            before = sys.getrefcount(None)
            for k in range(200):
                cable.step(0.05, TOP, END, (0.0, 0.0, 0.0), length=59.99 - 0.001 * k)
                cable.set_state(cable.get_state())
            after = sys.getrefcount(None)
        finally:
            gc.enable()
    finally:
        cable.close()
    assert after >= before
