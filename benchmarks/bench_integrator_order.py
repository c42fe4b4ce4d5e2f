"""The lever behind issues 13 and 15, measured before it is built: accuracy per load evaluation of the
cable integrator's scheme against a sixth-order one in the same construction.

    python benchmarks/bench_integrator_order.py            uniform-current cases of tests/test_cable.py
    python benchmarks/bench_integrator_order.py --sinking  the same with the sinking 0.10 N/m tether

Why: the cable's cost is the number of load evaluations along it (the warm solve, the stiffness and
the damping are integrations), and its accuracy (1e-6 of the force at the default steps) is that of the
classical RK4 behind them. This script integrates the same equations (tethersim.cores.cable's module
docstring) with a prototype of the product's construction: the tension by an explicit Runge-Kutta
scheme, the position as the exact integral along the straight tension path with the step's mean load
(the closed-form elastic catenary, cable._constant_load_position) plus the scheme's quadrature of what
the stages add to it, which vanishes for a constant load; so any scheme of order p gives order p in both
and stays exact without current. The step rule is the product's (turning rate, load sensitivity,
max_step_length, at the default SolverSettings), its steps scaled by ``scale``. Schemes:

- ``rk4``: the classical RK4 of the product (4 load evaluations per step);
- ``b6 x2``: Butcher's 7-stage sixth-order scheme (J. C. Butcher, J. Austral. Math. Soc. 4, 1964,
  179-194; 7 evaluations per step) at twice the product's step lengths;
- ``+align``: the step rule with one more term, h <= ALIGN_FRACTION |V_n| / (|V| kappa): the normal drag
  |V_n| V_n is not smooth where the tangent passes close to the current's direction (|V_n| -> 0), and the
  product's rule takes long steps there because its load sensitivity falls with |V_n|;
- ``+kink``: a step that would carry V.t through zero (the tangential drag |V.t| V.t has a kink in its
  second derivative there) is shortened once to end at the secant estimate of that point.

Each scheme's forces come from its own shooting solve (Newton, central-difference Jacobian, to 1e-13);
the error is max over both ends of |F - F_ref| / max(|F_ref|, |w| L) against the independent DOP853
reference of the tests (tests/cable_reference.py, rtol 1e-12). The last column is the sixth-order scheme
at a sixteenth of the steps against that reference: the floor of the comparison.

The prototype is pure Python and unoptimised (about a minute); its load-evaluation counts are what
carries over to the kernel. Measured 2026-12-24 on the default tether (seven cases, integrated from the
top): rk4 is 6.6e-7 - 3.5e-6 off; "b6 x2 +align +kink" 8.2e-9 - 1.6e-7 at 1.08x the evaluations (the
worst on the slack cable with a sharp bottom, where the turning-rate rule would rather not be doubled);
the comparison's floor is 4.3e-11. Without the alignment term the sixth-order scheme is *worse* than rk4
on the case whose tangent passes within 0.4 degrees of the current (4.6e-6 against 3.5e-6).

Since 2026-12-24 the product integrates with this scheme (cable.py B6_*, in the four copies of the
integrator under the bitwise contract), its step rule the prototype's "+align +kink" with the water's
gradient in the alignment term, at the new defaults turn_per_step 0.4, load_change_per_step 0.04 (the
prototype's x2) but max_step_length 6 m (the prototype's x2 is 20 m: the solves the product makes from the
vehicle end, the better-conditioned orientation on two of these cases, were 7.1e-7 and 5.8e-6 off at 20 m,
2e-8 at 6 m). So the rk4 columns here are the product before that change, and the product's own forces are
measured by benchmarks/bench_cable_domain.py and tests/test_cable.py (3.4e-8 worst on these cases).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "fmu_src"))

from cable_reference import reference_shooting  # noqa: E402
from test_cable import CURRENT_CASES  # noqa: E402
from tethersim.cores import cable as core  # noqa: E402

TOP = (0.0, 0.0, 0.0)
#: The cases: the uniform-current cases of tests/test_cable.py and the one shooting from the top finds
#: ill-conditioned (its tangent passes close to the current's direction).
CASES = [c for c in CURRENT_CASES if c[0] not in ((0.0, 0.0, 30.0), (0.0, 0.0, 50.0), (30.0, 0.0, 0.0))] + [
    ((35.0, 9.0, 25.0), (0.4, 0.1, 0.05))]
#: The alignment term of the step rule (see the module docstring).
ALIGN_FRACTION = 0.5
#: ... with |V_n| floored at this fraction of |V| (a straight cable exactly in line with the current).
ALIGN_FLOOR = 1.0e-3

RK4 = ((0.0, 0.5, 0.5, 1.0), ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)), (1 / 6, 1 / 3, 1 / 3, 1 / 6))
BUTCHER6 = ((0.0, 1 / 3, 2 / 3, 1 / 3, 1 / 2, 1 / 2, 1.0),
            ((), (1 / 3,), (0.0, 2 / 3), (1 / 12, 1 / 3, -1 / 12), (-1 / 16, 9 / 8, -3 / 16, -3 / 8),
             (0.0, 9 / 8, -3 / 8, -3 / 4, 1 / 2), (9 / 44, -9 / 11, 63 / 44, 18 / 11, 0.0, -16 / 11)),
            (11 / 120, 0.0, 27 / 40, 27 / 40, -4 / 15, -4 / 15, 11 / 120))
#: (label, tableau, step scale, alignment term, kink splitting)
SCHEMES = [("rk4", RK4, 1.0, False, False), ("rk4 +align", RK4, 1.0, True, False),
           ("b6 x2", BUTCHER6, 2.0, False, False), ("b6 x2 +align", BUTCHER6, 2.0, True, False),
           ("b6 x2 +align +kink", BUTCHER6, 2.0, True, True)]
FLOOR_SCHEME = ("b6 /16", BUTCHER6, 1.0 / 16.0, True, True)


def check_order(tableau, order):
    """The tableau's order on y' = -f(y), f(y) = y^2 (a nonlinear scalar test, in the sign convention of
    dT/ds = -f): the error ratio at halved steps."""
    c, A, b = tableau

    def run(n):
        y, h = 1.0, 1.0 / n
        for _ in range(n):
            k = []
            for i in range(len(c)):
                k.append((y - h * sum(a * kj for a, kj in zip(A[i], k))) ** 2)
            y = y - h * sum(bi * ki for bi, ki in zip(b, k))
        return abs(y - 0.5)   # y(1) = 1 / (1 + 1) for y(0) = 1

    ratio = run(8) / run(16)
    assert abs(math.log2(ratio) - order) < 0.3, (order, math.log2(ratio))


class Prototype:
    """The shooting map of one problem (uniform current) under one scheme."""

    def __init__(self, prob, tableau, scale, align, kink):
        self.prob, self.tableau, self.scale, self.align, self.kink = prob, tableau, scale, align, kink
        self.V = np.array(prob.V)
        self.speed = float(np.linalg.norm(self.V))
        self.evaluations = 0

    def load(self, T):
        p = self.prob
        n = float(np.linalg.norm(T))
        t = T / n
        vt = float(self.V @ t)
        vn = self.V - vt * t
        self.evaluations += 1
        return p.cn * float(np.linalg.norm(vn)) * vn + p.ct * abs(vt) * vt * t + np.array([0.0, 0.0, p.w]), n

    def step_length(self, T, k1, n):
        p = self.prob
        kappa = float(np.linalg.norm(k1 - (k1 @ T) / (n * n) * T)) / n
        vt = float(self.V @ T) / n
        vn = math.sqrt(max(self.speed ** 2 - vt * vt, 0.0))
        dfdt = self.speed * (2.0 * p.cn * vn + 3.0 * p.ct * abs(vt))
        inverse = 1.0 / p.h_max + kappa / p.turn + math.sqrt(dfdt / p.load_change * kappa / n)
        if self.align and self.speed > 0.0:
            inverse += kappa * self.speed / (ALIGN_FRACTION * max(vn, ALIGN_FLOOR * self.speed))
        return self.scale / inverse

    def step(self, T, k1, h):
        c, A, b = self.tableau
        ks, Ys, ns = [k1], [T], [None]
        for i in range(1, len(c)):
            Y = T - h * sum(a * k for a, k in zip(A[i], ks))
            k, n = self.load(Y)
            ks.append(k)
            Ys.append(Y)
            ns.append(n)
        F = sum(bi * k for bi, k in zip(b, ks))
        return F, Ys, ns

    def integrate(self, T0):
        p, (c, _, b) = self.prob, self.tableau
        T, r, s, steps = np.array(T0, float), np.zeros(3), 0.0, 0
        k1, n = self.load(T)
        while True:
            h = self.step_length(T, k1, n)
            last = h >= p.L - s
            if last:
                h = p.L - s
            F, Ys, ns = self.step(T, k1, h)
            if self.kink:
                va, vb = float(self.V @ T) / n, float(self.V @ (T - h * F)) / float(np.linalg.norm(T - h * F))
                if va * vb < 0.0 and va / (va - vb) > 1.0e-6:
                    h, last = h * va / (va - vb), False
                    F, Ys, ns = self.step(T, k1, h)
            Tb = T - h * F
            correction = np.zeros(3)
            for i in range(1, len(c)):
                if b[i] != 0.0:
                    straight = T - c[i] * h * F
                    correction += b[i] * ((1.0 / ns[i] + p.iEA) * Ys[i]
                                          - (1.0 / float(np.linalg.norm(straight)) + p.iEA) * straight)
            r = r + np.array(core._constant_load_position(*T, *F, h, p.iEA)) + h * correction
            T, s, steps = Tb, s + h, steps + 1
            k1, n = self.load(T)
            if last:
                return T, r, steps

    def solve(self, T0):
        """(T(0), T(L), steps, load evaluations of one integration) at the solution, from T0 near it."""
        T0, D = np.array(T0, float), np.array(self.prob.D)
        for _ in range(30):
            _, r, _ = self.integrate(T0)
            J, delta = np.empty((3, 3)), 1.0e-7 * float(np.linalg.norm(T0))
            for j in range(3):
                e = np.zeros(3)
                e[j] = delta
                J[:, j] = (self.integrate(T0 + e)[1] - self.integrate(T0 - e)[1]) / (2.0 * delta)
            correction = -np.linalg.solve(J, r - D)
            T0 = T0 + correction
            if np.linalg.norm(correction) < 1.0e-13 * np.linalg.norm(T0):
                break
        self.evaluations = 0
        TL, _, steps = self.integrate(T0)
        return T0, TL, steps, self.evaluations


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sinking", action="store_true", help="the sinking 0.10 N/m tether")
    args = parser.parse_args()
    check_order(RK4, 4)
    check_order(BUTCHER6, 6)
    params = core.CableParams(wet_weight=0.1) if args.sinking else core.CableParams()
    print(f"tether w = {params.wet_weight} N/m, L = {params.length} m; per scheme: load evaluations of one "
          f"integration / force error vs DOP853")
    print(f"{'end [m]':>20} {'current [m/s]':>17} | " + " | ".join(f"{s[0]:>20}" for s in SCHEMES)
          + f" | {FLOOR_SCHEME[0]:>9}")
    worst = {s[0]: 0.0 for s in SCHEMES + [FLOOR_SCHEME]}
    cost = {s[0]: 0 for s in SCHEMES}
    for end, current in CASES:
        solver = core.CableSolver(params)
        sol = solver.solve(TOP, end, current)
        ref_end, ref_top = reference_shooting(params, TOP, end, current, sol.top_force)
        prob = core._Problem(params, core.SolverSettings(), tuple(map(float, end)), float(params.length),
                             tuple(map(float, current)))
        scale = max(np.linalg.norm(ref_end), np.linalg.norm(ref_top), abs(params.wet_weight) * params.length)
        cells = []
        for label, tableau, step_scale, align, kink in SCHEMES + [FLOOR_SCHEME]:
            proto = Prototype(prob, tableau, step_scale, align, kink)
            T0, TL, _, evaluations = proto.solve(sol.top_force)
            error = max(np.linalg.norm(T0 - ref_top), np.linalg.norm(-TL - ref_end)) / scale
            worst[label] = max(worst[label], error)
            if label in cost:
                cost[label] += evaluations
                cells.append(f"{evaluations:5d} ev {error:9.1e}")
            else:
                cells.append(f"{error:9.1e}")
        print(f"{str(end):>20} {str(current):>17} | " + " | ".join(f"{c:>20}" for c in cells))
    print("worst error:        " + " | ".join(f"{label} {worst[label]:.1e}" for label in worst))
    print("evaluations vs rk4: " + " | ".join(f"{label} {cost[label] / cost['rk4']:.2f}x" for label in cost))


if __name__ == "__main__":
    main()
