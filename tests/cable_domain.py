"""Random configurations of the quasi-static cable by regime, for the domain benchmark and its test.

Shared by benchmarks/bench_cable_domain.py (1,000 configurations) and tests/test_cable_domain.py (a
sample of each regime). Top at the origin, NED; every configuration is (params, end [m], current [m/s]).

Regimes (the situations a diving ROV meets; span = |end - top|, L the cable length):
  ordinary     span/L 0.3-0.95, any span direction, current 0-0.5 m/s;
  short        span/L 0-0.25 in a strong current, 0.6-1.0 m/s: the start and end of every dive, a
               vehicle hovering at its cage (a slack cable streamed into a hairpin);
  along        span/L 0.05-0.6 with the current within 30 degrees of the span line (either sense);
  vertical     span within 5 degrees of the vertical (up or down), span/L 0.1-0.98, current 0-1 m/s;
  taut         span/L 0.97-1.0005 (an inextensible cable: below 1 - 1e-5), current 0-1 m/s.
Currents are horizontal up to CURRENT_ELEVATION (ocean currents are; a vertical component as large as
the horizontal one with a buoyant tether is another problem, not sampled). Cables, half each: the
default buoyant Fathom tether (w = -0.034 N/m, EA = 1e5 N, 60 m) and a sinking 0.10 N/m one, with
lengths 20-150 m; one in ten of the sinking ones inextensible (EA = 0).
"""

from __future__ import annotations

import math

import numpy as np

from tethersim.cores.cable import CableParams, CableSolver, SolverSettings

REGIMES = ("ordinary", "short", "along", "vertical", "taut")
#: Largest elevation of the current above or below the horizontal [rad] (5 degrees).
CURRENT_ELEVATION = math.radians(5.0)


def _unit(v):
    return v / np.linalg.norm(v)


def _current(rng, low, high):
    az = rng.uniform(0.0, 2.0 * math.pi)
    el = rng.uniform(-CURRENT_ELEVATION, CURRENT_ELEVATION)
    return rng.uniform(low, high) * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az),
                                              math.sin(el)])


def _params(rng, index):
    if index % 2 == 0:
        return CableParams(relative_drag=0)
    EA = 0.0 if index % 20 == 1 else 1.0e5
    return CableParams(length=float(rng.uniform(20.0, 150.0)), wet_weight=0.10, EA=EA, relative_drag=0)


def sample(regime, rng, index):
    """(params, end, current) of configuration ``index`` of ``regime`` (rng: numpy Generator)."""
    params = _params(rng, index)
    L = params.length
    if regime == "ordinary":
        frac, direction, current = rng.uniform(0.3, 0.95), _unit(rng.normal(size=3)), _current(rng, 0.0, 0.5)
    elif regime == "short":
        frac, direction, current = rng.uniform(0.0, 0.25), _unit(rng.normal(size=3)), _current(rng, 0.6, 1.0)
    elif regime == "along":
        frac, current = rng.uniform(0.05, 0.6), _current(rng, 0.2, 1.0)
        axis = _unit(current)
        tilt = math.radians(rng.uniform(0.0, 30.0))
        side = _unit(np.cross(axis, rng.normal(size=3)))
        direction = (math.cos(tilt) * axis + math.sin(tilt) * side) * rng.choice([-1.0, 1.0])
    elif regime == "vertical":
        frac, current = rng.uniform(0.1, 0.98), _current(rng, 0.0, 1.0)
        tilt, az = math.radians(rng.uniform(0.0, 5.0)), rng.uniform(0.0, 2.0 * math.pi)
        direction = np.array([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az),
                              math.cos(tilt) * rng.choice([-1.0, 1.0])])
    elif regime == "taut":
        high = 1.0 - 1.0e-5 if params.EA == 0.0 else 1.0005
        frac, direction, current = rng.uniform(0.97, high), _unit(rng.normal(size=3)), _current(rng, 0.0, 1.0)
    else:
        raise ValueError(f"unknown regime {regime!r} (one of {', '.join(REGIMES)})")
    return params, tuple((frac * L * direction).tolist()), tuple(current.tolist())


def solved_force_derivatives(params, at, current, end_velocity, start=None, step=1.0e-4):
    """(K, C): d(end force)/d(end position) [N/m] and d(end force)/d(end velocity) [N s/m] at the vehicle end
    ``at`` moving at ``end_velocity`` (top at the origin, at rest), by central differences of whole solves
    (``step`` m and m/s). Each is a warm solve from a cold one at ``start`` (default ``at``) with
    ``end_velocity``, so every answer comes by the same short path: the derivatives of the solver's answer, not
    of its internals (the reference of the stiffness and damping outputs)."""
    start = at if start is None else start

    def solved(end, velocity):
        solver = CableSolver(params)
        solver.solve((0.0, 0.0, 0.0), tuple(start), tuple(current), None, end_velocity=tuple(end_velocity))
        return solver.solve((0.0, 0.0, 0.0), tuple(end), tuple(current), None, end_velocity=tuple(velocity)).end_force

    K, C = np.empty((3, 3)), np.empty((3, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = step
        K[:, j] = (solved(np.add(at, d), end_velocity) - solved(np.subtract(at, d), end_velocity)) / (2.0 * step)
        C[:, j] = (solved(at, np.add(end_velocity, d)) - solved(at, np.subtract(end_velocity, d))) / (2.0 * step)
    return K, C


def refined_richardson(params, end, current, sol):
    """What a solution's error estimate stands for: Richardson's 16/15 |F(h/2) - F(h)|, F(h/2) from a fresh solve of
    the same ends (top at the origin, at rest) at the refined settings (every step of the default SolverSettings,
    sol's, halved; the force converged to 1e-14), F(h) = ``sol``'s forces. None where that solve is not single
    shooting (another discrete map than a single-shooting ``sol``'s)."""
    st = SolverSettings()
    refined = CableSolver(params, SolverSettings(
        max_step_length=st.max_step_length / 2, turn_per_step=st.turn_per_step / 2,
        load_change_per_step=st.load_change_per_step / 4, max_steps=2 * st.max_steps,
        force_tolerance=1e-14)).solve((0.0, 0.0, 0.0), tuple(end), tuple(current))
    if refined.method != "shooting":
        return None
    # 64/63: the solver integrates at sixth order (the factor written here, not read from the code under test)
    return 64.0 / 63.0 * max(np.linalg.norm(refined.top_force - sol.top_force),
                             np.linalg.norm(refined.end_force - sol.end_force))


def multiple_shooting_from(params, end, current, start_tensions, segments=48):
    """T(0) [N] of the solver's multiple-shooting equations on ``segments`` segments solved from the start
    ``start_tensions`` (M -> (M, 3)) alone (its hybrid method, then its Newton polish; none of its other starts or
    fallbacks), or None where the hybrid method does not converge: whether the solver holds an equilibrium once
    started next to it."""
    from tethersim.cores import cable
    solver = CableSolver(params)
    prob = cable._Problem(params, solver.settings, tuple(float(v) for v in end), float(params.length),
                          tuple(float(v) for v in current))
    solver._budget = int(solver.settings.max_integrations)
    parts = solver._segments(prob, segments)
    found = solver._ms_global(prob, parts, start_tensions(segments), "multiple_shooting_from")
    if found is None:
        return None
    X = solver._ms_converge(prob, parts, found[0], "multiple_shooting_from")[0]
    return X[0]
