"""The cable solver over the configurations a diving ROV meets: convergence, cost and accuracy by regime.

    python benchmarks/bench_cable_domain.py [--per-regime N] [--reference K] [--seed S]

For each regime of tests/cable_domain.py (ordinary, short span in a strong current, slack along the
current, near-vertical, near-taut; half the default buoyant tether, half a sinking one, some
inextensible) it solves N random configurations cold (default 200, so 1,000 in all), then each converged
one warm after a 1 cm move of the vehicle end, and prints:

  - the convergence rate and the failures (the end, the current and the error's first words);
  - how many solutions needed multiple shooting (the fallback for folded cables);
  - the median and worst cold and warm solve times [ms] (C kernel when built, see KERNEL);
  - on K configurations per regime (default 8): the force error against the independent reference
    tests/relative_drag_reference.py (DOP853 at rtol 1e-12 + root finding, started from the solver's
    force; own accuracy about 1e-12), relative to max(|T|, |w| L), and the ratio of the solver's
    error_estimate to that error. A reference that does not converge is counted, not hidden.

Then the ends together (``--together N``, default 200; a vehicle docked at its cage or TMS): N configurations of
the short-span regime with the span shrunk to span/L log-uniform in 1e-5 - ENDS_TOGETHER_FRACTION (2e-3), solved
cold: how many each method solved (the last fallback, "ends together", is the limit of a vanishing span) and the
failures; and N more at span/L 1e-3 - 3e-2, where the solver converges accurately, for that limit's error against
its solutions (where their own error estimate is below 5 % of the difference), as a multiple of span/L: what
ENDS_TOGETHER_ERROR_FACTOR (8) must bound; and a launch from the cage (the vehicle end leaving the top, 2 cm
down per solve, on both tethers in three strong currents): the solves by method, failures and the worst.
``--near N``: N configurations of the property test's distribution (tests/test_cable.py) with span/L below 0.02 in a
current, the part it excluded until the limit of ends together reached 3e-2 L: solved, by method, failures.
``--vertical N``: the default buoyant tether in currents with a vertical component, N configurations for each of
three ratios of vertical to horizontal speed (up to 0.2, 1 and 2; downwards in 4 of 5): solved, failures, worst;
each failure also followed from the horizontal current (warm solves with its vertical part raised in 40 steps):
how far that got, and the top tension there; ``--settle K`` lets the first K failures of each ratio settle as a
MoorDyn lumped-mass line (tests/folded_reference.py), an independent check whether a static equilibrium is there;
``--settle-segments N`` (default 40) its segments: a hairpin's tip finer than them can rest in a coarse line only
(the 53.4 m case of seed 2 rests on 40 and 80 segments, not on 160).
``--estimate N``: per regime, N warm single-shooting solves (the stiffness read first, as a host does), their error
estimate against the Richardson estimate of the converged refined solution (16/15 |F_fine - F|, from a fresh solve at
halved steps) and the refined integrations each estimate took.
With relative drag (the default cable) and the vehicle end moving, the water velocity varies along the cable: N
configurations at span/L 1e-4 - 3e-2 with the end at 1e-3 - 0.1 m/s (solved, by method, failures); N at span/L
1e-3 - 3e-2 with the end at 3e-4 - 0.1 m/s, for the limit's error beyond 8 span/L per unit of the velocity's spread
|G| L / |V(L/2)| (what ENDS_TOGETHER_GRADIENT_ERROR_FACTOR, 2, must bound); and the vehicle docked at its cage, 200
solves with its velocity a random walk of 2 mm/s per solve.

The default test run asserts on a sample of the same regimes (tests/test_cable_domain.py).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))          # the regimes and the reference live with the tests

from cable_domain import REGIMES, multiple_shooting_from, refined_richardson, sample  # noqa: E402
from relative_drag_reference import reference_relative  # noqa: E402
from tethersim.cores import cable  # noqa: E402
from tethersim.cores.cable import KERNEL_STATUS, CableError, CableSolver  # noqa: E402

TOP = (0.0, 0.0, 0.0)
MOVE = np.array([0.01, 0.0, 0.0])    # [m] the warm solve's move of the vehicle end


def run_regime(regime, n, n_reference, seed):
    rng = np.random.default_rng([REGIMES.index(regime), seed])
    cold, warm, failures, fallback, errors, ratios, reference_failures = [], [], [], 0, [], [], 0
    for index in range(n):
        params, end, current = sample(regime, rng, index)
        solver = CableSolver(params)
        t = time.perf_counter()
        try:
            sol = solver.solve(TOP, end, current)
        except CableError as exc:
            failures.append((end, current, str(exc)[:70]))
            continue
        cold.append(time.perf_counter() - t)
        fallback += sol.method == "multiple shooting"
        t = time.perf_counter()
        try:
            solver.solve(TOP, np.array(end) + MOVE, current)
            warm.append(time.perf_counter() - t)
        except CableError as exc:
            failures.append((tuple(np.array(end) + MOVE), current, "warm: " + str(exc)[:64]))
        if index < n_reference:
            try:
                ref_end, ref_top = reference_relative(params, TOP, end, current, T0_guess=np.array(sol.top_force))
            except Exception:   # noqa: BLE001 - the reference's own failure is a figure of this benchmark
                reference_failures += 1
                continue
            scale = max(sol.top_tension, sol.end_tension, abs(params.wet_weight) * params.length)
            error = max(np.linalg.norm(sol.end_force - ref_end), np.linalg.norm(sol.top_force - ref_top))
            errors.append(error / scale)
            if error > 0.0:
                ratios.append(sol.error_estimate / error)
    return {"n": n, "cold": cold, "warm": warm, "failures": failures, "fallback": fallback, "errors": errors,
            "ratios": ratios, "reference_failures": reference_failures}


def shrunk(rng, index, low, high):
    """A short-span configuration with span/L log-uniform in [low, high]."""
    params, end, current = sample("short", rng, index)
    fraction = 10.0 ** rng.uniform(np.log10(low), np.log10(high))
    return params, tuple((np.asarray(end) / np.linalg.norm(end) * fraction * params.length).tolist()), current


def run_together(n, seed):
    rng = np.random.default_rng([len(REGIMES), seed])
    methods, failures, times = {}, [], []
    for index in range(n):
        params, end, current = shrunk(rng, index, 1.0e-5, cable.ENDS_TOGETHER_FRACTION)
        t = time.perf_counter()
        try:
            sol = CableSolver(params).solve(TOP, end, current)
        except CableError as exc:
            failures.append((end, current, str(exc)[:70]))
            continue
        times.append(time.perf_counter() - t)
        methods[sol.method] = methods.get(sol.method, 0) + 1
    ratios, wider_failures = [], 0
    for index in range(n):
        params, end, current = shrunk(rng, n + index, 1.0e-3, 3.0e-2)
        solver = CableSolver(params)
        try:
            sol = solver.solve(TOP, end, current)
        except CableError:
            wider_failures += 1
            continue
        # the limit itself, also beyond ENDS_TOGETHER_FRACTION, where the solver's fallback would not use it
        prob = cable._Problem(params, solver.settings, end, float(params.length), current)
        limit = solver._folded_limit(prob, TOP, CableSolver._free_hanging(prob))
        scale = max(sol.top_tension, sol.end_tension, abs(params.wet_weight) * params.length)
        difference = max(np.linalg.norm(sol.top_force - limit.top_force),
                         np.linalg.norm(sol.end_force - limit.end_force))
        if sol.error_estimate < 0.05 * difference:
            ratios.append(difference / scale / (np.linalg.norm(end) / params.length))
    return methods, failures, times, ratios, wider_failures


def moving(rng, index, low, high, speeds):
    """A short-span configuration (span/L log-uniform in [low, high]) with relative drag and the vehicle end moving
    in a random direction at a speed log-uniform in ``speeds`` [m/s]: (params, end, current, end velocity)."""
    params, end, current = shrunk(rng, index, low, high)
    direction = rng.normal(size=3)
    velocity = direction / np.linalg.norm(direction) * 10.0 ** rng.uniform(*np.log10(speeds))
    return dataclasses.replace(params, relative_drag=1), end, current, tuple(velocity.tolist())


def run_together_moving(n, seed):
    """The ends together with relative drag while the vehicle end moves (a vehicle jittering in its cage): N solves at
    span/L 1e-4 - 3e-2, the end at 1e-3 - 0.1 m/s ({method: solves}, failures, times); and N at span/L 1e-3 - 3e-2,
    the end at 3e-4 - 0.1 m/s, where the solver converges accurately: the limit (in the water velocity at mid-length)
    against those solutions, what 8 span/L leaves of its error per unit of the velocity's spread |G| L / |V(L/2)|."""
    rng = np.random.default_rng([len(REGIMES) + 1, seed])
    methods, failures, times = {}, [], []
    for index in range(n):
        params, end, current, velocity = moving(rng, index, 1.0e-4, 3.0e-2, (1.0e-3, 0.1))
        t = time.perf_counter()
        try:
            sol = CableSolver(params).solve(TOP, end, current, end_velocity=velocity)
            methods[sol.method] = methods.get(sol.method, 0) + 1
        except CableError as exc:
            failures.append((end, current, velocity, str(exc)[:70]))
        times.append(time.perf_counter() - t)
    coefficients, wider_failures = [], 0
    for index in range(n):
        params, end, current, velocity = moving(rng, n + index, 1.0e-3, 3.0e-2, (3.0e-4, 0.1))
        solver = CableSolver(params)
        try:
            sol = solver.solve(TOP, end, current, end_velocity=velocity)
        except CableError:
            wider_failures += 1
            continue
        L = float(params.length)
        tip = tuple((np.asarray(current) - 0.5 * np.asarray(velocity)).tolist())   # V(L/2) = current - v_end / 2
        prob = cable._Problem(params, solver.settings, end, L, tip)
        limit = solver._folded_limit(prob, TOP, CableSolver._free_hanging(prob))
        scale = max(sol.top_tension, sol.end_tension, abs(params.wet_weight) * L)
        difference = max(np.linalg.norm(sol.top_force - limit.top_force),
                         np.linalg.norm(sol.end_force - limit.end_force))
        if sol.error_estimate < 0.05 * difference:
            spread = float(np.linalg.norm(velocity) / np.linalg.norm(tip))
            coefficients.append((difference / scale - cable.ENDS_TOGETHER_ERROR_FACTOR * np.linalg.norm(end) / L)
                                / spread)
    return methods, failures, times, coefficients, wider_failures


def run_near(n, seed):
    """The property test's distribution (tests/test_cable.py: length 5-200 m, w 0.01-5 N/m, half inextensible, any
    direction of the span, currents to 2 m/s within 29 degrees of the horizontal) in the part it excluded until
    2026-12-24: span/L below 0.02 in a current. Cold solves: ({method: solves}, failures, worst time [s])."""
    import math
    rng = np.random.default_rng([len(REGIMES) + 4, seed])
    methods, failures, worst = {}, [], 0.0
    for _ in range(n):
        length, frac = rng.uniform(5.0, 200.0), rng.uniform(0.0, 0.02)
        az, el = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(-math.pi / 2, math.pi / 2)
        w, inextensible, EA = rng.uniform(0.01, 5.0), rng.random() < 0.5, 10.0 ** rng.uniform(3.0, 8.0)
        speed, caz, cel = rng.uniform(0.0, 2.0), rng.uniform(0.0, 2.0 * math.pi), rng.uniform(-0.5, 0.5)
        params = cable.CableParams(length=length, wet_weight=w, EA=0.0 if inextensible else EA)
        end = frac * length * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        current = speed * np.array([math.cos(cel) * math.cos(caz), math.cos(cel) * math.sin(caz), math.sin(cel)])
        t = time.perf_counter()
        try:
            sol = CableSolver(params).solve(TOP, end, current)
            methods[sol.method] = methods.get(sol.method, 0) + 1
        except CableError as exc:
            failures.append((frac, speed, w, str(exc)[:70]))
        worst = max(worst, time.perf_counter() - t)
    return methods, failures, worst


def run_vertical(n, seed, ratios=(0.2, 1.0, 2.0)):
    """The default buoyant tether (relative drag off) in currents with a vertical component: for each ratio, n
    configurations (length 20-150 m, span/L 0.05-0.95 in any direction, horizontal speed 0.05-1 m/s, the vertical
    component up to that ratio of it, downwards in 4 of 5), solved cold: {ratio: (solved, failures, worst time [s])}.
    Downward water against a rising tether is where the README's known gap lies (the current pushes the cable down
    against its buoyancy); a vehicle ascending faster than the current with relative drag sees it near its end."""
    import math
    results = {}
    for k, ratio in enumerate(ratios):
        rng = np.random.default_rng([len(REGIMES) + 5, seed, k])
        solved, failures, worst = 0, [], 0.0
        for _ in range(n):
            length = rng.uniform(20.0, 150.0)
            direction = rng.normal(size=3)
            end = rng.uniform(0.05, 0.95) * length * direction / np.linalg.norm(direction)
            horizontal, azimuth = rng.uniform(0.05, 1.0), rng.uniform(0.0, 2.0 * math.pi)
            down = 1.0 if rng.random() < 0.8 else -1.0
            current = (horizontal * math.cos(azimuth), horizontal * math.sin(azimuth),
                       down * rng.uniform(0.0, ratio) * horizontal)
            t = time.perf_counter()
            try:
                CableSolver(cable.CableParams(length=length, relative_drag=0)).solve(TOP, end, current)
                solved += 1
            except CableError as exc:
                failures.append((length, end, current, str(exc)[:70]) + _followed_down(length, end, current))
            worst = max(worst, time.perf_counter() - t)
        results[ratio] = (solved, failures, worst)
    return results


def _settled(length, end, current, segments=40):
    """The configuration as a MoorDyn lumped-mass line let settle (tests/folded_reference.py, ``segments``, up to
    3000 s), or that it is still moving. Where it rests, solve_bvp's collocation of the continuum problem started
    from its shape (the independent reference), and the solver's multiple-shooting equations solved from the
    collocation's shape alone: whether the solver can hold that equilibrium once near it (its failure is then one of
    finding it)."""
    from folded_reference import FoldedReferenceError, collocation, moordyn_equilibrium
    params = cable.CableParams(length=length, relative_drag=0)
    try:
        md = moordyn_equilibrium(params, TOP, end, current, segments=segments)
    except FoldedReferenceError as exc:
        return str(exc)
    text = f"at rest after {md['t_sim']:g} s, end force {np.round(md['end_force'], 4).tolist()} N"
    try:
        fine = collocation(params, TOP, end, current, md["s"], np.vstack([md["T"].T, md["r"].T]))[-1]
    except FoldedReferenceError as exc:
        return f"{text}; collocation from its shape failed: {exc}"
    top_force, end_force = tuple(float(v) for v in fine.top_tension), tuple(float(v) for v in -fine.end_tension)
    text += (f"; collocation from its shape (tol {fine.tol:g}, {fine.nodes} nodes): top force {top_force!r}, end "
             f"force {end_force!r} N, smallest tension {fine.min_tension:.3g} N")
    try:
        T0 = multiple_shooting_from(params, end, current, fine.segment_start_tensions)
    except CableError as exc:
        T0, text = None, f"{text} ({str(exc)[:70]})"
    if T0 is None:
        return f"{text}; multiple shooting from the collocation's shape alone failed"
    scale = max(float(np.linalg.norm(fine.top_tension)), abs(params.wet_weight) * length)
    error = float(np.linalg.norm(np.asarray(T0) - fine.top_tension)) / scale
    return f"{text}; multiple shooting from the collocation's shape alone converges {error:.1e} of the force off it"


def _followed_down(length, end, current, steps=40):
    """The failed configuration approached from the horizontal current, its vertical part raised in `steps` warm
    solves: (the last fraction of it solved, that solution's top tension [N]) (0 and nan if none)."""
    solver = CableSolver(cable.CableParams(length=length, relative_drag=0))
    reached, tension = 0.0, float("nan")
    for mu in np.linspace(0.0, 1.0, steps + 1):
        try:
            sol = solver.solve(TOP, end, (current[0], current[1], float(mu) * current[2]))
        except CableError:
            break
        reached, tension = float(mu), sol.top_tension
    return reached, tension


def run_estimate(n, seed):
    """The error estimate of warm single-shooting solves (after a 1 cm move, the stiffness read first, as a host
    does) against the Richardson estimate of the converged refined solution: 16/15 |F_fine - F|, F_fine from a fresh
    solve at the refined settings (every step halved; where it also is single shooting). Per regime: the ratios and
    the refined integrations per estimate."""
    rows = []
    for index_regime, regime in enumerate(REGIMES):
        rng = np.random.default_rng([len(REGIMES) + 3, index_regime, seed])
        ratios, integrations = [], []
        for index in range(n):
            params, end, current = sample(regime, rng, index)
            solver = CableSolver(params)
            moved = tuple(np.add(end, MOVE).tolist())
            try:
                solver.solve(TOP, end, current)
                sol = solver.solve(TOP, moved, current)
            except CableError:
                continue
            if sol.method != "shooting":
                continue
            sol.stiffness
            evaluations = [0]
            evaluate = solver._evaluate

            def counted(*args, **kwargs):
                evaluations[0] += 1
                return evaluate(*args, **kwargs)

            solver._evaluate = counted
            estimate = sol.error_estimate
            solver._evaluate = evaluate
            try:
                richardson = refined_richardson(params, moved, current, sol)
            except CableError:
                continue
            if richardson is not None and richardson > 0.0:
                ratios.append(estimate / richardson)
                integrations.append(evaluations[0])
        rows.append((regime, ratios, integrations))
    return rows


#: The vehicle docked at its cage (--together), with relative drag: DOCKED_SOLVES solves at 1-5 cm from the top, the
#: end's velocity a random walk of DOCKED_JITTER [m/s] per solve (clipped to 1 cm/s), on both tethers and the currents.
DOCKED_SOLVES = 200
DOCKED_JITTER = 2.0e-3


def run_docked(seed):
    """[(w, current, {method: solves}, failures, mean and worst solve [s])] of the vehicle jittering in its cage."""
    rng = np.random.default_rng([len(REGIMES) + 2, seed])
    rows = []
    for w in LAUNCH_TETHERS:
        for current in LAUNCH_CURRENTS:
            solver = CableSolver(cable.CableParams(wet_weight=w))
            methods, failures, times, velocity = {}, 0, [], np.zeros(3)
            for _ in range(DOCKED_SOLVES):
                velocity = np.clip(velocity + rng.normal(scale=DOCKED_JITTER, size=3), -0.01, 0.01)
                end = (0.0, 0.0, 0.03) + velocity   # 2-4 cm below the top, moving with its velocity
                t = time.perf_counter()
                try:
                    method = solver.solve(TOP, tuple(end.tolist()), current, end_velocity=tuple(velocity.tolist())).method
                    methods[method] = methods.get(method, 0) + 1
                except CableError:
                    failures += 1
                times.append(time.perf_counter() - t)
            rows.append((w, current, methods, failures, statistics.mean(times), max(times)))
    return rows


#: The launch from the cage (--together): tether wet weights [N/m] x currents [m/s]; 200 solves, 2 cm down each.
LAUNCH_TETHERS = (-0.034, 0.1)
LAUNCH_CURRENTS = ((0.8, 0.0, 0.0), (0.5, 0.3, 0.0), (0.0, -0.9, 0.05))
LAUNCH_SOLVES = 200


def run_launch():
    """[(w, current, {method: solves}, failures, worst solve [s])] of the vehicle leaving the cage at the top."""
    rows = []
    for w in LAUNCH_TETHERS:
        for current in LAUNCH_CURRENTS:
            solver = CableSolver(cable.CableParams(wet_weight=w, relative_drag=0))
            methods, failures, worst = {}, 0, 0.0
            for k in range(LAUNCH_SOLVES):
                t = time.perf_counter()
                try:
                    method = solver.solve(TOP, (0.0, 0.0, 0.02 * k), current).method
                    methods[method] = methods.get(method, 0) + 1
                except CableError:
                    failures += 1
                worst = max(worst, time.perf_counter() - t)
            rows.append((w, current, methods, failures, worst))
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-regime", type=int, default=200)
    parser.add_argument("--reference", type=int, default=8, help="configurations per regime checked against the reference")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--together", type=int, default=200, help="configurations with the ends together (0: none)")
    parser.add_argument("--near", type=int, default=0,
                        help="configurations of the property test's distribution with span/L < 0.02 (0: none)")
    parser.add_argument("--vertical", type=int, default=0,
                        help="configurations per ratio of vertical to horizontal current, buoyant tether (0: none)")
    parser.add_argument("--settle", type=int, default=0,
                        help="with --vertical: the first K failures of each ratio let settle in MoorDyn (about 80 s "
                             "each; needs the moordyn package)")
    parser.add_argument("--settle-segments", type=int, default=40,
                        help="the MoorDyn line's segments for --settle (cost grows as their square)")
    parser.add_argument("--estimate", type=int, default=0,
                        help="configurations per regime for the error estimate against the refined solution (0: none)")
    args = parser.parse_args(argv)
    if args.settle_segments < 2:
        parser.error(f"--settle-segments must be at least 2, got {args.settle_segments}")
    print(f"cable kernel: {KERNEL_STATUS}")
    print(f"{args.per_regime} configurations per regime, seed {args.seed}; times in ms")
    header = (f"{'regime':10s} {'converged':>11s} {'multiple':>8s} {'cold med':>8s} {'cold max':>8s} "
              f"{'warm med':>8s} {'warm max':>8s} {'ref n':>5s} {'err max':>8s} {'est/err':>11s}")
    print(header)
    total, converged, all_failures = 0, 0, []
    for regime in REGIMES:
        r = run_regime(regime, args.per_regime, args.reference, args.seed)
        ok = r["n"] - sum(1 for f in r["failures"] if not f[2].startswith("warm"))
        total += r["n"]
        converged += ok
        all_failures += [(regime, *f) for f in r["failures"]]
        ms = lambda v, f: f"{1e3 * f(v):8.2f}" if v else f"{'-':>8s}"  # noqa: E731
        ratio = f"{min(r['ratios']):.2f}-{max(r['ratios']):.2f}" if r["ratios"] else "-"
        err = f"{max(r['errors']):8.1e}" if r["errors"] else f"{'-':>8s}"
        print(f"{regime:10s} {ok:5d}/{r['n']:<5d} {r['fallback']:8d} {ms(r['cold'], statistics.median)} "
              f"{ms(r['cold'], max)} {ms(r['warm'], statistics.median)} {ms(r['warm'], max)} "
              f"{len(r['errors']):5d} {err} {ratio:>11s}"
              + (f"  ({r['reference_failures']} reference failures)" if r["reference_failures"] else ""))
    if total:
        print(f"all: {converged}/{total} converged ({100.0 * converged / total:.1f} %)")
    for regime, end, current, text in all_failures:
        print(f"  failed [{regime}] end {np.round(end, 4).tolist()} current {np.round(current, 3).tolist()}: {text}")
    if args.near:
        methods, failures, worst = run_near(args.near, args.seed)
        print(f"the property test's distribution at span/L < 0.02 in a current: {sum(methods.values())}/{args.near} "
              f"solved (" + ", ".join(f"{m}: {k}" for m, k in sorted(methods.items())) + f"); worst {worst:.2f} s")
        for frac, speed, w, text in failures:
            print(f"  failed span/L {frac:.2e}, current {speed:.2f} m/s, w {w:.3g} N/m: {text}")
    if args.vertical:
        for ratio, (solved, failures, worst) in run_vertical(args.vertical, args.seed).items():
            print(f"buoyant tether, vertical current up to {ratio:g} of the horizontal (down in 4 of 5): "
                  f"{solved}/{args.vertical} solved; worst {worst:.2f} s")
            for length, end, current, text, reached, tension in failures:
                print(f"  failed L {length:.1f} m, end {np.round(end, 2).tolist()}, current "
                      f"{np.round(current, 3).tolist()}: {text}; followed from the horizontal current to "
                      f"{reached:.3f} of its vertical part, top tension there {tension:.3g} N")
            for length, end, current, *_ in failures[:args.settle]:
                print(f"  L {length:.1f} m in MoorDyn ({args.settle_segments} segments): "
                      f"{_settled(length, end, current, args.settle_segments)}")
    if args.estimate:
        print(f"error estimate of warm single-shooting solves / the converged refined solution's Richardson estimate "
              f"({args.estimate} configurations per regime):")
        for regime, ratios, integrations in run_estimate(args.estimate, args.seed):
            if ratios:
                print(f"  {regime:10s} {len(ratios):4d}: {min(ratios):.3f} - {max(ratios):.3f} (median "
                      f"{statistics.median(ratios):.3f}); refined integrations per estimate "
                      f"{statistics.mean(integrations):.2f}")
    if args.together:
        methods, failures, times, ratios, wider_failures = run_together(args.together, args.seed)
        solved = sum(methods.values())
        print(f"ends together, span/L 1e-5 - {cable.ENDS_TOGETHER_FRACTION:g}: {solved}/{args.together} solved ("
              + ", ".join(f"{m}: {k}" for m, k in sorted(methods.items())) + f"); cold median / worst "
              f"{1e3 * statistics.median(times):.1f} / {1e3 * max(times):.0f} ms" if times else "none solved")
        for end, current, text in failures:
            print(f"  failed end {np.round(end, 6).tolist()} current {np.round(current, 3).tolist()}: {text}")
        print(f"span/L 1e-3 - 3e-2: {args.together - wider_failures}/{args.together} solved")
        if ratios:
            print(f"the limit of a vanishing span against {len(ratios)} accurate solutions at span/L 1e-3 - 3e-2: "
                  f"error / (span/L) {min(ratios):.2f} - {max(ratios):.2f} (median {statistics.median(ratios):.2f}; "
                  f"the error estimate's factor ENDS_TOGETHER_ERROR_FACTOR = {cable.ENDS_TOGETHER_ERROR_FACTOR:g})")
        methods, failures, times, coefficients, wider_failures = run_together_moving(args.together, args.seed)
        print(f"ends together with relative drag, the vehicle end moving at 1e-3 - 0.1 m/s, span/L 1e-4 - 3e-2: "
              f"{sum(methods.values())}/{args.together} solved (" + ", ".join(f"{m}: {k}" for m, k in sorted(methods.items()))
              + f"); median / worst {1e3 * statistics.median(times):.1f} / {1e3 * max(times):.0f} ms")
        for end, current, velocity, text in failures:
            print(f"  failed end {np.round(end, 6).tolist()} current {np.round(current, 3).tolist()} end velocity "
                  f"{np.round(velocity, 4).tolist()}: {text}")
        print(f"span/L 1e-3 - 3e-2, moving at 3e-4 - 0.1 m/s: {args.together - wider_failures}/{args.together} solved")
        if coefficients:
            print(f"the limit in the water velocity at mid-length against {len(coefficients)} accurate solutions: "
                  f"(error - {cable.ENDS_TOGETHER_ERROR_FACTOR:g} span/L) / (|G| L / |V(L/2)|) at most "
                  f"{max(coefficients):.2f} (ENDS_TOGETHER_GRADIENT_ERROR_FACTOR = "
                  f"{cable.ENDS_TOGETHER_GRADIENT_ERROR_FACTOR:g})")
        print(f"docked at the cage with relative drag, {DOCKED_SOLVES} solves, the end jittering by "
              f"{DOCKED_JITTER:g} m/s per solve:")
        for w, current, methods, failures, mean, worst in run_docked(args.seed):
            print(f"  w {w:g} N/m, current {list(current)}: " + ", ".join(f"{m} {k}" for m, k in sorted(methods.items()))
                  + f"; {failures} failed; mean / worst solve {1e3 * mean:.1f} / {1e3 * worst:.0f} ms")
        print(f"launch from the cage at the top, {LAUNCH_SOLVES} solves of 2 cm down:")
        for w, current, methods, failures, worst in run_launch():
            print(f"  w {w:g} N/m, current {list(current)}: " + ", ".join(f"{m} {k}" for m, k in sorted(methods.items()))
                  + f"; {failures} failed; worst solve {1e3 * worst:.0f} ms")


if __name__ == "__main__":
    main()
