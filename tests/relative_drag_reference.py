"""Independent reference for the quasi-static cable with drag relative to the cable's motion.

Problem (same equations as tethersim.cores.cable with ``relative_drag = 1``, none of its code): NED
frame (z down), Lagrangian coordinate ``s`` in [0, L] = unstretched arc length from the top,
state ``y = (T, r)`` (tension vector [N], position relative to the top [m]),

    dT/ds = -f(s, t),      dr/ds = (1/|T| + 1/EA) T          (EA = 0: inextensible),   t = T/|T|
    f(s, t) = w e_z + c_n |V_n| V_n + c_t |V.t| (V.t) t,       V_n = V - (V.t) t
    c_n = 0.5 rho d Cd_n,   c_t = 0.5 rho (pi d) Cd_t
    V(s) = V_c - v(s),      v(s) = v_top + (s/L) (v_end - v_top)

(water velocity relative to the cable, the cable's velocity interpolated linearly in s between
the velocities of its two ends). Force ON the top = +T(0), ON the vehicle end = -T(L).

How it is solved (:func:`reference_relative`):

* shooting from the top on the 6-state ODE with scipy's adaptive Dormand-Prince 8(5,3)
  (``solve_ivp(method="DOP853")``, default rtol 1e-12, atol 1e-15 of the state's scale |T(0)|
  or L); the right-hand side is written with plain floats, its s-dependence is the V(s) above;
* the integration is restarted at every kink of the load, found as solve_ivp events: V.T = 0
  (|V.t| (V.t) is only C1 there), (V x T).n = 0 when the problem is planar with normal n
  (V_n passes through zero), and the point where V(s) itself vanishes (a fixed break point).
  The state at a kink is integrated up to it, not read off the dense output. Without this the
  end position was 2e-8 m off at rtol 1e-12 on surge_with_current and noisy in T(0) at that
  level; with it the integration converges like an 8th-order method (1e-12 m at rtol 1e-12);
* starting point: the BVP solved globally by scipy's ``solve_bvp`` (Lobatto IIIA collocation,
  no shooting, from this file's closed-form catenary, tol 1e-6: within ~1e-8 of the root);
  fallback: a constant-load catenary with the mean load along its tangents, then MINPACK's
  hybrid Powell (``scipy.optimize.root(method="hybr")``) at rtol 1e-8, and if that fails too,
  continuation in a factor on all three velocities from the catenary (drag ~ factor^2);
* polish: Jacobian d r(L) / d T(0) by central differences at the full rtol, chord-Newton steps
  until the correction left is below 1e-11 max(|T(0)|, w L), the last one applied and verified
  (``_root``). The returned forces are those of that last integration: T(0) and -T(L).
* the catenary (Irvine, Cable Structures 1981, ch. 1, closed form solved by hybr on
  (ln H, asinh(V0/H)) from the Peyrot-Goulois start of FAST v7 / MoorPy) is this file's own.
* ``orientation="end"`` solves the mirrored problem (shooting from the vehicle end: ends and
  their velocities swapped, forces swapped back): a differently conditioned way to the answer.

Own accuracy (``python tests/relative_drag_reference.py`` prints it; the 12 cases of
tests/test_cable_relative_reference.py; |dF| / max(|F|, w L), worst of both ends):
  rtol 1e-12 vs 1e-13: <= 5.1e-13;  vs rtol 1e-10: <= 2.9e-11;  from the vehicle end:
  <= 6.6e-13;  from the other starting point (mean load + hybr): <= 3.5e-13;  vs solve_bvp
  collocation at tol 1e-10 (no shooting at all): <= 7.6e-13;  end miss <= 1.4e-12 m.
  Without velocities: vs its closed-form catenary <= 6e-14, vs tests/cable_reference.py's
  uniform-current shooting <= 4.3e-11 (that one stops at a miss of 1e-10 L).
So the reference is good to about 1e-12, 1e6 times below the tests' 1e-6. Cost: about 9
DOP853 integrations (10-30 ms each) and one collocation solve, 0.1-0.3 s per case.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

#: Default relative tolerance of the DOP853 integration, and the absolute one relative to the
#: state's scale (|T(0)| for the tension, L for the position).
REFERENCE_RTOL = 1.0e-12
REFERENCE_ATOL_FRACTION = 1.0e-3
#: hybr's relative step tolerance (a tighter one just stalls at the integration noise).
REFERENCE_XTOL = 1.0e-12
#: Convergence: the Newton correction of T(0) still left at the returned solution (central-
#: difference Jacobian) below max(REFERENCE_CORRECTION_PER_RTOL * rtol, REFERENCE_MIN_CORRECTION)
#: times max(|T(0)|, |w| L) (1e-11 at the default rtol 1e-12). The miss of the vehicle end
#: alone is no criterion: shooting from the top can be ill-conditioned (|dr(L)/dT(0)| up to
#: 1e4 m/N in strong currents) so the integration noise leaves misses of 1e-10 m that mean no
#: force error, while a taut cable (K ~ EA/L) turns a 1e-8 m miss into a 1e-5 N error.
REFERENCE_CORRECTION_PER_RTOL = 10.0
REFERENCE_MIN_CORRECTION = 1.0e-12
#: Stages of the root finder (see _root): hybr at COARSE_RTOL with its difference step
#: sqrt(COARSE_EPSFCN) relative; the Jacobian by central differences at the full rtol with the
#: relative step JACOBIAN_FD_STEP (the map is strongly curved in its weak direction: on
#: towed_1mps a 1e-4 step gave J 5 % off there, 1e-5 and 1e-6 agree to 1e-6); at most
#: POLISH_ITERATIONS chord-Newton steps at the full rtol.
COARSE_RTOL = 1.0e-8
COARSE_EPSFCN = 1.0e-6
JACOBIAN_FD_STEP = 1.0e-6
POLISH_ITERATIONS = 6
#: Continuation in the velocity factor: first step, smallest step before giving up.
CONTINUATION_FIRST_STEP = 0.25
CONTINUATION_MIN_STEP = 1.0 / 256.0
#: Restarts of the integration at kinks of the load per shooting pass (then no more events), a
#: kink this close (relative to L) to the end of a piece ends it with one Euler step, and the relative size of the third singular
#: value of (span, e_z, velocities) below which the problem is planar.
MAX_RESTARTS = 50
KINK_END_FRACTION = 1.0e-13
PLANAR_FRACTION = 1.0e-12
#: |A x B| below this fraction of |A| |B|: V(s) = A + B s keeps one direction (and may vanish).
PARALLEL_FRACTION = 1.0e-12
#: Horizontal span below this fraction of L is given this floor in the catenary *guess* only.
GUESS_MIN_HORIZONTAL_FRACTION = 1.0e-3
#: Collocation guess: solve_bvp's residual tolerance, initial and largest number of nodes.
COLLOCATION_GUESS_TOL = 1.0e-6
COLLOCATION_NODES = 21
COLLOCATION_MAX_NODES = 100000
#: Mean-load guess (fallback when the collocation fails): fixed-point iterations, damping, nodes.
GUESS_ITERATIONS = 8
GUESS_DAMPING = 0.5
GUESS_NODES = 41


class ReferenceError(RuntimeError):
    """The reference did not converge (never a silently wrong force)."""


def cable_constants(params):
    """(w [N/m], c_n [N s^2/m^3], c_t [N s^2/m^3], 1/EA [1/N]) from a CableParams-like object."""
    w = float(params.wet_weight)
    cn = 0.5 * params.rho_water * params.diameter * params.cd_normal
    ct = 0.5 * params.rho_water * math.pi * params.diameter * params.cd_tangential
    iEA = 0.0 if params.EA == 0 else 1.0 / params.EA
    return w, cn, ct, iEA


def velocity_profile(s, length, current, top_velocity, end_velocity):
    """Water velocity relative to the cable at arc length ``s`` [m/s, NED]:
    V(s) = V_c - (v_top + (s/L) (v_end - v_top))."""
    a = s / length
    return np.asarray(current, float) - ((1.0 - a) * np.asarray(top_velocity, float)
                                         + a * np.asarray(end_velocity, float))


def load(T, V, w, cn, ct):
    """Load f per unit unstretched length [N/m] for tension T [N] and relative water velocity V."""
    T = np.asarray(T, float)
    V = np.asarray(V, float)
    t = T / np.linalg.norm(T)
    vt = float(V @ t)
    Vn = V - vt * t
    return w * np.array([0.0, 0.0, 1.0]) + cn * np.linalg.norm(Vn) * Vn + ct * abs(vt) * vt * t


# --------------------------------------------------------------------------------------------
# Elastic catenary (no velocity anywhere): closed form, own implementation
# --------------------------------------------------------------------------------------------
def _catenary_span(H, V0, w, L, iEA):
    """Horizontal and vertical (down) span of the elastic catenary with top tension (H, V0):
    T(s) = (H, V0 - w s), x(L) = (H/w)(asinh(V0/H) - asinh(V1/H)) + H L/EA,
    z(L) = (|T(0)| - |T(L)|)/w + (V0 L - w L^2/2)/EA,  V1 = V0 - w L."""
    V1 = V0 - w * L
    x = (H / w) * (math.asinh(V0 / H) - math.asinh(V1 / H)) + H * L * iEA
    z = (math.hypot(H, V0) - math.hypot(H, V1)) / w + (V0 * L - 0.5 * w * L * L) * iEA
    return x, z


def constant_load_top_tension(load_vector, span, L, iEA, min_perpendicular=0.0, xtol=1.0e-14):
    """T(0) [N] of the elastic cable under a constant load ``load_vector`` F [N/m] (any
    direction) with span ``span`` = end - top [m]: the catenary in the plane of F and the span.

    T(s) = T0 - F s; with e_f = F/|F|, Z = span.e_f (along the load), X = the span's part
    perpendicular to it, T0 = H e_h + V0 e_f. Unknowns u = ln H, a = asinh(V0/H), solved by hybr
    from the Peyrot-Goulois values lambda = sqrt(3((L^2 - Z^2)/X^2 - 1)) (0.2 if the span is
    taut), H = |F| X/(2 lambda), V0 = |F| (L + Z/tanh(lambda))/2 (FAST v7 / MoorPy).
    ``min_perpendicular`` [m]: floor on X (for guesses of spans parallel to the load).
    """
    F = np.asarray(load_vector, float)
    w = float(np.linalg.norm(F))
    ef = F / w
    D = np.asarray(span, float)
    Z = float(D @ ef)
    P = D - Z * ef
    X = float(np.linalg.norm(P))
    if X > 0.0:
        eh = P / X
    else:
        eh = np.cross(ef, [1.0, 0.0, 0.0] if abs(ef[0]) < 0.9 else [0.0, 1.0, 0.0])
        eh /= np.linalg.norm(eh)
    X = max(X, min_perpendicular)
    if X == 0.0:
        raise ValueError("span parallel to the load: the catenary needs a perpendicular span (min_perpendicular)")
    q = (L * L - Z * Z) / (X * X) - 1.0
    lam = math.sqrt(3.0 * q) if (L * L > X * X + Z * Z and q > 0.0) else 0.2
    lam = max(lam, 1.0e-3)
    H = w * X / (2.0 * lam)
    V0 = 0.5 * w * L + 0.5 * w * Z / math.tanh(lam)

    def miss(p):
        Hp = math.exp(p[0])
        x, z = _catenary_span(Hp, Hp * math.sinh(p[1]), w, L, iEA)
        return [(x - X) / L, (z - Z) / L]

    res = root(miss, [math.log(H), math.asinh(V0 / H)], method="hybr", options={"xtol": xtol})
    if float(np.max(np.abs(res.fun))) > 1e-13:
        raise ReferenceError(f"catenary root failed ({res.message}); miss/L {res.fun}")
    H = math.exp(res.x[0])
    return H * eh + H * math.sinh(res.x[1]) * ef


def catenary_top_tension(params, top, end, length=None, min_horizontal=0.0):
    """T(0) [N, NED] of the elastic catenary from ``top`` to ``end`` (no current, ends at rest):
    :func:`constant_load_top_tension` with the load w e_z."""
    w, _, _, iEA = cable_constants(params)
    L = float(params.length if length is None else length)
    D = np.asarray(end, float) - np.asarray(top, float)
    return constant_load_top_tension([0.0, 0.0, w], D, L, iEA, min_horizontal)


def mean_load_guess(params, top, end, current, top_velocity, end_velocity, length=None, iterations=GUESS_ITERATIONS,
                    nodes=GUESS_NODES):
    """Starting T(0) [N] for the shooting: the constant-load catenary whose load is the mean of
    the true load f(s, t(s)) along its own tangents (fixed point, damped by GUESS_DAMPING, from
    the plain catenary). V depends on s alone, so the mean needs no positions."""
    w, cn, ct, iEA = cable_constants(params)
    L = float(params.length if length is None else length)
    D = np.asarray(end, float) - np.asarray(top, float)
    s = np.linspace(0.0, L, nodes)
    V = [velocity_profile(q, L, current, top_velocity, end_velocity) for q in s]
    wts = np.full(nodes, 1.0 / (nodes - 1))
    wts[0] = wts[-1] = 0.5 / (nodes - 1)
    F = np.array([0.0, 0.0, w])
    T0 = constant_load_top_tension(F, D, L, iEA, GUESS_MIN_HORIZONTAL_FRACTION * L)
    for _ in range(iterations):
        Fm = sum(wk * load(T0 - F * q, Vk, w, cn, ct) for wk, q, Vk in zip(wts, s, V))
        F = (1.0 - GUESS_DAMPING) * F + GUESS_DAMPING * Fm
        T0 = constant_load_top_tension(F, D, L, iEA, GUESS_MIN_HORIZONTAL_FRACTION * L)
    return T0


def catenary_forces(params, top, end, length=None):
    """(end_force, top_force) [N, NED] of the closed-form elastic catenary (V(s) = 0)."""
    w = params.wet_weight
    L = float(params.length if length is None else length)
    T0 = catenary_top_tension(params, top, end, length)
    return -(T0 - np.array([0.0, 0.0, w * L])), T0


# --------------------------------------------------------------------------------------------
# Collocation (scipy solve_bvp): the starting point of the shooting, and a third way
# --------------------------------------------------------------------------------------------
def catenary_profile(params, top, end, s, length=None):
    """States (T, r - top) [N, m] of the closed-form elastic catenary at the arc lengths ``s``
    (array), shape (6, len(s)); a near-vertical span gets the horizontal floor of the guesses."""
    w, _, _, iEA = cable_constants(params)
    L = float(params.length if length is None else length)
    T0 = catenary_top_tension(params, top, end, L, min_horizontal=GUESS_MIN_HORIZONTAL_FRACTION * L)
    H = float(math.hypot(T0[0], T0[1]))
    eh = T0[:2] / H
    V0 = float(T0[2])
    s = np.asarray(s, float)
    Tz = V0 - w * s
    x = (H / w) * (np.arcsinh(V0 / H) - np.arcsinh(Tz / H)) + H * s * iEA
    z = (np.hypot(H, V0) - np.hypot(H, Tz)) / w + (V0 * s - 0.5 * w * s * s) * iEA
    return np.vstack([np.full_like(s, H * eh[0]), np.full_like(s, H * eh[1]), Tz, x * eh[0], x * eh[1], z])


def collocation_solution(params, top, end, current=(0.0, 0.0, 0.0), top_velocity=(0.0, 0.0, 0.0),
                         end_velocity=(0.0, 0.0, 0.0), length=None, tol=COLLOCATION_GUESS_TOL,
                         max_nodes=COLLOCATION_MAX_NODES, start=None):
    """The boundary value problem (r(0) = 0, r(L) = end - top) solved globally by scipy's
    ``solve_bvp`` (4th-order Lobatto IIIA collocation, Newton on all nodes, mesh refined until
    the relative residual is below ``tol``) from the closed-form catenary on COLLOCATION_NODES
    nodes, or from ``start`` = (s, y): a profile on the mesh s with the states y (6 x len(s): T, r).
    No shooting, so none of its instability: it converges from the catenary on all the
    test cases, to about 1e-8 of the shooting root at tol 1e-6. Returns solve_bvp's result
    (``.status`` 0 on success, ``.sol(s)`` the states)."""
    from scipy.integrate import solve_bvp

    w, cn, ct, iEA = cable_constants(params)
    L = float(params.length if length is None else length)
    D = np.asarray(end, float) - np.asarray(top, float)
    A = np.asarray(current, float) - np.asarray(top_velocity, float)
    B = -(np.asarray(end_velocity, float) - np.asarray(top_velocity, float)) / L

    def rhs(s, Y):
        T = Y[:3]
        n = np.sqrt((T * T).sum(axis=0))
        t = T / n
        V = A[:, None] + B[:, None] * s[None, :]
        vt = (V * t).sum(axis=0)
        Vn = V - vt * t
        f = cn * np.sqrt((Vn * Vn).sum(axis=0)) * Vn + ct * np.abs(vt) * vt * t
        f[2] += w
        return np.vstack([-f, (1.0 / n + iEA) * T])

    def bc(ya, yb):
        return np.concatenate([ya[3:], yb[3:] - D])

    if start is None:
        s = np.linspace(0.0, L, COLLOCATION_NODES)
        start = (s, catenary_profile(params, top, end, s, L))
    with np.errstate(all="ignore"):
        return solve_bvp(rhs, bc, *start, tol=tol, max_nodes=max_nodes)


# --------------------------------------------------------------------------------------------
# Shooting with the s-dependent relative velocity
# --------------------------------------------------------------------------------------------
class _Shooter:
    """Integrates the 6-state ODE from s = 0 with T(0) given; counts its integrations."""

    def __init__(self, params, D, L, current, top_velocity, end_velocity, rtol):
        self.w, self.cn, self.ct, self.iEA = cable_constants(params)
        self.D = np.asarray(D, float)
        self.L = float(L)
        self.Vc = np.asarray(current, float)
        self.v0 = np.asarray(top_velocity, float)
        self.v1 = np.asarray(end_velocity, float)
        self.rtol = rtol
        self.integrations = 0
        self.kinks = []
        # normal of the plane holding the span, gravity and all velocities (None: truly 3-D)
        M = np.column_stack((self.D, [0.0, 0.0, 1.0], self.Vc - self.v0, self.v1 - self.v0))
        U, sv, _ = np.linalg.svd(M)
        self.normal = U[:, 2] if sv[2] <= PLANAR_FRACTION * sv[0] else None
        self.set_factor(1.0)

    def set_factor(self, lam):
        """Scale all three velocities by lam (continuation)."""
        self.lam = lam
        # V(s) = A + B s
        self.A = lam * (self.Vc - self.v0)
        self.B = -lam * (self.v1 - self.v0) / self.L
        self._AB = tuple(self.A.tolist()) + tuple(self.B.tolist())   # plain floats for the rhs

    def rhs(self, s, y):
        Ax, Ay, Az, Bx, By, Bz = self._AB
        w, cn, ct, iEA = self.w, self.cn, self.ct, self.iEA
        Tx, Ty, Tz, _, _, _ = y.tolist()
        n = math.sqrt(Tx * Tx + Ty * Ty + Tz * Tz)
        tx, ty, tz = Tx / n, Ty / n, Tz / n
        Vx, Vy, Vz = Ax + Bx * s, Ay + By * s, Az + Bz * s
        vt = Vx * tx + Vy * ty + Vz * tz
        nx, ny, nz = Vx - vt * tx, Vy - vt * ty, Vz - vt * tz
        an = cn * math.sqrt(nx * nx + ny * ny + nz * nz)
        at = ct * abs(vt) * vt
        c = 1.0 / n + iEA
        return [-(an * nx + at * tx), -(an * ny + at * ty), -(w + an * nz + at * tz), c * Tx, c * Ty, c * Tz]

    def _kink_functions(self):
        """(event functions, fixed break points) at the kinks of the load, where it is only C1
        in s: the tangential term |V.t| (V.t) where V.T = 0, the normal term |V_n| V_n where V_n
        passes through zero, which is generic only when the whole problem lies in one plane with
        normal n: (V x T).n = 0. When V(s) = phi(s) u along one fixed direction u (A parallel to
        B), V itself vanishes at phi(s*) = 0, both functions with it, so they are written with u
        instead of V and s* becomes a fixed break point. Nothing when V is identically zero."""
        A, B = self.A, self.B
        nA, nB = float(np.linalg.norm(A)), float(np.linalg.norm(B))
        if nA == 0.0 and nB == 0.0:
            return [], []
        breaks = []
        if float(np.linalg.norm(np.cross(A, B))) <= PARALLEL_FRACTION * nA * nB:
            u = (A / nA) if nA >= nB else (B / nB)   # V(s) = phi(s) u
            if nB > 0.0:
                s_zero = -float(A @ B) / (nB * nB)
                if 0.0 < s_zero < self.L:
                    breaks.append(s_zero)
            Ax, Ay, Az = u.tolist()
            Bx = By = Bz = 0.0
        else:
            Ax, Ay, Az = A.tolist()
            Bx, By, Bz = B.tolist()

        def tangential(s, y):
            return (Ax + Bx * s) * y[0] + (Ay + By * s) * y[1] + (Az + Bz * s) * y[2]

        events = [tangential]
        if self.normal is not None:
            nx, ny, nz = self.normal.tolist()

            def normal(s, y):
                Vx, Vy, Vz = Ax + Bx * s, Ay + By * s, Az + Bz * s
                return (Vy * y[2] - Vz * y[1]) * nx + (Vz * y[0] - Vx * y[2]) * ny + (Vx * y[1] - Vy * y[0]) * nz

            events.append(normal)
        for g in events:
            g.terminal = True
        return events, breaks

    def shoot(self, T0, dense=False):
        """y(L) = (T(L), r(L)) for T(0) = T0; with dense=True also a function s -> y(s).

        DOP853, restarted at every kink of the load (see :meth:`_kink_functions`): an adaptive
        step across a jump of the second derivative of the right-hand side leaves an error that
        its estimator misses and that jumps with the step sequence (measured on the case
        surge_with_current: the end position 2e-8 m off at rtol 1e-12 without the restarts, and
        noisy at that level in T(0)). After a restart at an event the event's direction is set
        to the opposite of the crossing it stopped at, so the same root is not found again; after
        MAX_RESTARTS the rest is integrated without events.
        """
        self.integrations += 1
        T0 = np.asarray(T0, float)
        scale = max(float(np.linalg.norm(T0)), 1e-12)
        atol = self.rtol * REFERENCE_ATOL_FRACTION * np.array([scale] * 3 + [self.L] * 3)
        events, breaks = self._kink_functions()
        y = np.concatenate((T0, np.zeros(3)))
        pieces, self.kinks = [], []
        restarts = 0
        bounds = [0.0] + breaks + [self.L]
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            directions = [0.0] * len(events)
            s0 = lo
            while True:
                use = events if restarts < MAX_RESTARTS else []
                for g, d in zip(use, directions):
                    g.direction = d
                sol = solve_ivp(self.rhs, (s0, hi), y, method="DOP853", rtol=self.rtol, atol=atol,
                                dense_output=dense, events=use or None)
                if sol.status < 0:
                    raise ReferenceError(f"integration failed: {sol.message}")
                if dense:
                    pieces.append((s0, float(sol.t[-1]), sol.sol))
                y = sol.y[:, -1]
                if sol.status == 0:
                    break
                restarts += 1
                k = min((i for i, te in enumerate(sol.t_events) if te.size), key=lambda i: sol.t_events[i][0])
                se = float(sol.t_events[k][0])
                self.kinks.append(se)
                if directions[k] != 0.0:
                    directions[k] = -directions[k]
                else:
                    before = events[k](sol.t[-2], sol.y[:, -2]) if sol.t.size >= 2 else 0.0
                    directions[k] = math.copysign(1.0, before) if before != 0.0 else 0.0
                # the state at the kink: integrated up to it from the last accepted step, not
                # read off the dense output (its 7th-order interpolant is not error-controlled)
                if sol.t.size >= 2 and se > sol.t[-2]:
                    last = solve_ivp(self.rhs, (float(sol.t[-2]), se), sol.y[:, -2], method="DOP853",
                                     rtol=self.rtol, atol=atol)
                    y = last.y[:, -1]
                else:
                    y = np.asarray(sol.y_events[k][0], float)
                s0 = se
                if s0 >= hi - KINK_END_FRACTION * self.L:
                    # a kink within 1e-13 L of the piece's end: one Euler step over the sliver
                    y = y + (hi - s0) * np.asarray(self.rhs(s0, y), float)
                    break
            if breaks:
                self.kinks.append(hi)
        if not dense:
            return y

        def profile(s):
            s = float(s)
            for a, b, f in pieces:
                if s <= b:
                    return f(min(max(s, a), b))
            return pieces[-1][2](pieces[-1][1])

        return y, profile

    def miss(self, T0):
        return self.shoot(T0)[3:] - self.D


def _correction_tolerance(rtol):
    return max(REFERENCE_CORRECTION_PER_RTOL * rtol, REFERENCE_MIN_CORRECTION)


def _root(shooter, T0_guess, force_scale, coarse=True):
    """Root of the miss r(L) - (end - top) in T(0), from T0_guess, in up to three stages:

    1. (``coarse``) hybr at COARSE_RTOL, its forward-difference Jacobian with the relative step
       sqrt(COARSE_EPSFCN), above that integration's noise; skipped from the collocation guess,
       which is already within ~1e-8;
    2. the Jacobian d miss / d T(0) by central differences (relative step JACOBIAN_FD_STEP) at
       the full rtol: accurate to ~1e-6, so the chord iteration below contracts by ~1e-6;
    3. chord-Newton iterations with that Jacobian at the full ``shooter.rtol``, each correction
       applied only if the miss does not grow, until the correction is below the tolerance (that
       last one applied and verified too) or POLISH_ITERATIONS.

    Returns (T0 [N], y(L) of the integration at T0, |miss| [m], correction [N]): ``correction``
    = |J^-1 miss| at the point before the last applied step, an upper estimate of the distance of
    T0 from the root of the integrated map; inf when the root finder failed.
    """
    scale = max(float(np.linalg.norm(T0_guess)), 1e-6)
    L = shooter.L
    rtol = shooter.rtol
    failed = (np.asarray(T0_guess, float), None, math.inf, math.inf)

    def shoot(x, tol):
        shooter.rtol = tol
        try:
            return shooter.shoot(x * scale)
        finally:
            shooter.rtol = rtol

    def fun(x, tol):
        return (shoot(x, tol)[3:] - shooter.D) / L

    with np.errstate(all="ignore"):
        try:
            x = np.asarray(T0_guess, float) / scale
            if coarse:
                c = max(rtol, COARSE_RTOL)
                res = root(lambda x: fun(x, c), x, method="hybr",
                           options={"xtol": max(REFERENCE_XTOL, 10.0 * c), "eps": COARSE_EPSFCN})
                x = np.asarray(res.x, float)
                if not np.all(np.isfinite(res.fun)):
                    return failed
            J = np.empty((3, 3))
            hstep = JACOBIAN_FD_STEP * max(float(np.linalg.norm(x)), 1e-6)
            for j in range(3):
                e = np.zeros(3)
                e[j] = hstep
                J[:, j] = (fun(x + e, rtol) - fun(x - e, rtol)) / (2.0 * hstep)
            Jinv = np.linalg.inv(J)
            y = shoot(x, rtol)
        except (np.linalg.LinAlgError, ValueError, ZeroDivisionError, ReferenceError):
            return failed
        f = (y[3:] - shooter.D) / L
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(Jinv))):
            return failed
        err = float(np.linalg.norm(f))
        correction = math.inf
        for _ in range(POLISH_ITERATIONS):
            dx = -Jinv @ f
            correction = float(np.linalg.norm(dx)) * scale
            small = correction <= _correction_tolerance(rtol) * max(force_scale, float(np.linalg.norm(x)) * scale)
            try:
                yn = shoot(x + dx, rtol)
            except (ValueError, ZeroDivisionError, ReferenceError):
                break
            fn = (yn[3:] - shooter.D) / L
            en = float(np.linalg.norm(fn))
            grew = not en <= err
            if not grew:  # the correction is applied (the last one too: it is verified here)
                x, y, f, err = x + dx, yn, fn, en
            if small or grew:
                break
    return x * scale, y, err * L, correction


def reference_relative(params, top, end, current=(0.0, 0.0, 0.0), top_velocity=(0.0, 0.0, 0.0),
                       end_velocity=(0.0, 0.0, 0.0), length=None, rtol=REFERENCE_RTOL, orientation="top",
                       T0_guess=None, info=False, guess="collocation"):
    """Reference (end_force, top_force) [N, NED] with the relative-velocity drag.

    ``orientation``: "top" shoots from the top (s = 0), "end" from the vehicle end (mirrored
    problem: ends and their velocities swapped, forces swapped back). Starting point of the root
    finder: ``T0_guess`` [N] if given (not with orientation "end"), else ``guess``:
    "collocation" (:func:`collocation_solution` at tol 1e-6, then straight to the polish; if it
    fails, the next) or "mean load" (:func:`mean_load_guess`, then hybr at the coarse tolerance).
    If the root finder does not converge from there: continuation in the velocity factor from
    the catenary. Raises ReferenceError rather than return an unconverged force. With
    ``info=True`` a third item, a dict (miss [m], correction [N], integrations, continuation
    steps, guess, orientation, rtol), is returned.
    """
    if orientation == "end":
        out = reference_relative(params, end, top, current, end_velocity, top_velocity, length, rtol, "top",
                                 None, info=True, guess=guess)
        e, t, d = out
        d = dict(d, orientation="end")
        return (t, e, d) if info else (t, e)
    if orientation != "top":
        raise ValueError(f"orientation must be 'top' or 'end', not {orientation!r}")
    top = np.asarray(top, float)
    end = np.asarray(end, float)
    L = float(params.length if length is None else length)
    D = end - top
    shooter = _Shooter(params, D, L, current, top_velocity, end_velocity, rtol)
    force_scale = abs(params.wet_weight) * L
    if guess not in ("collocation", "mean load"):
        raise ValueError(f"guess must be 'collocation' or 'mean load', not {guess!r}")
    if T0_guess is not None:
        guess = "given"
    if guess == "collocation":
        bvp = collocation_solution(params, top, end, current, top_velocity, end_velocity, L)
        if bvp.status == 0 and np.all(np.isfinite(bvp.y)):
            T0_guess = bvp.y[:3, 0]
        else:
            guess = "mean load"
    if guess == "mean load":
        try:
            T0_guess = mean_load_guess(params, top, end, current, top_velocity, end_velocity, L)
        except ReferenceError:
            guess = "catenary"
            T0_guess = catenary_top_tension(params, top, end, L, min_horizontal=GUESS_MIN_HORIZONTAL_FRACTION * L)

    def converged(T0, corr):
        return corr <= _correction_tolerance(rtol) * max(force_scale, float(np.linalg.norm(T0)))

    T0, yL, miss, corr = _root(shooter, T0_guess, force_scale, coarse=guess != "collocation")
    if not converged(T0, corr) and guess == "collocation":
        T0, yL, miss, corr = _root(shooter, T0_guess, force_scale, coarse=True)
    steps = 0
    if not converged(T0, corr):
        # continuation in the velocity factor lam: 0 (catenary) -> 1
        lam, dlam = 0.0, CONTINUATION_FIRST_STEP
        shooter.set_factor(0.0)
        cat = catenary_top_tension(params, top, end, L, min_horizontal=GUESS_MIN_HORIZONTAL_FRACTION * L)
        T0, yL, miss, corr = _root(shooter, cat, force_scale)
        if not converged(T0, corr):
            raise ReferenceError(f"reference failed without velocities; miss {miss} m, correction {corr} N")
        while lam < 1.0:
            trial = min(1.0, lam + dlam)
            shooter.set_factor(trial)
            T1, y1, m1, c1 = _root(shooter, T0, force_scale)
            steps += 1
            if converged(T1, c1):
                lam, T0, yL, miss, corr = trial, T1, y1, m1, c1
                dlam *= 1.5
            else:
                dlam *= 0.5
                if dlam < CONTINUATION_MIN_STEP:
                    raise ReferenceError(f"continuation stalled at factor {lam} (miss {m1} m, correction "
                                         f"{c1} N at {trial})")
    end_force, top_force = -np.asarray(yL[:3], float), np.asarray(T0, float)
    if info:
        return end_force, top_force, {"miss": miss, "correction": corr, "integrations": shooter.integrations,
                                      "continuation_steps": steps, "guess": guess, "orientation": "top",
                                      "rtol": rtol}
    return end_force, top_force


def total_drag(params, top, end, current, top_velocity, end_velocity, T0, length=None, rtol=REFERENCE_RTOL,
               nodes=4001):
    """Drag resultant [N] by composite Simpson on the DOP853 dense output of the solved pass,
    using the load function above (not the ODE's own bookkeeping): an equilibrium check."""
    L = float(params.length if length is None else length)
    w, cn, ct, _ = cable_constants(params)
    sh = _Shooter(params, np.asarray(end, float) - np.asarray(top, float), L, current, top_velocity,
                  end_velocity, rtol)
    _, profile = sh.shoot(T0, dense=True)
    s = np.linspace(0.0, L, nodes)
    drag = np.array([load(profile(q)[:3], velocity_profile(q, L, current, top_velocity, end_velocity), 0.0, cn, ct)
                     for q in s])
    wts = np.ones(nodes)
    wts[1:-1:2], wts[2:-1:2] = 4.0, 2.0
    return (L / (nodes - 1) / 3.0) * (wts[:, None] * drag).sum(axis=0)


def scaled_error(a, b, params, length=None):
    """|a - b| / max(|b|, w L): the comparison measure of the tests."""
    L = float(params.length if length is None else length)
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(float(np.linalg.norm(b)),
                                                                     abs(params.wet_weight) * L))


def accuracy_study(params, top, end, current, top_velocity, end_velocity, length=None):
    """Own accuracy of the reference on one case. Scaled force differences |dF| / max(|F|, w L)
    (worst of the two ends) of the default solve (rtol 1e-12, from the top, collocation guess)
    against: rtol 1e-13, rtol 1e-10, shooting from the vehicle end, the other starting point
    (mean-load guess, hybr, continuation if needed), and scipy's solve_bvp collocation at tol
    1e-10 (no shooting at all); plus the final miss [m], the correction left [N], the
    equilibrium residual with a Simpson quadrature of the drag (4001 nodes, across the kinks:
    ~1e-11), integrations and the time [s] of the default solve."""
    args = (params, top, end, current, top_velocity, end_velocity, length)
    t0 = time.perf_counter()
    e12, t12, d12 = reference_relative(*args, info=True)
    dt = time.perf_counter() - t0
    e13, t13 = reference_relative(*args, rtol=1e-13)
    e10, t10 = reference_relative(*args, rtol=1e-10)
    eo, to = reference_relative(*args, orientation="end")
    eg, tg, dg = reference_relative(*args, guess="mean load", info=True)
    bvp = collocation_solution(*args, tol=1e-10)
    L = float(params.length if length is None else length)
    eb, tb = -bvp.sol(L)[:3], bvp.y[:3, 0]

    def worst(ea, ta):
        return max(scaled_error(ea, e12, params, length), scaled_error(ta, t12, params, length))

    W = np.array([0.0, 0.0, params.wet_weight * L])
    Dr = total_drag(params, top, end, current, top_velocity, end_velocity, t12, length)
    eq = float(np.linalg.norm(-e12 - t12 + W + Dr)) / max(float(np.linalg.norm(t12)), abs(params.wet_weight) * L)
    return {"rtol_1e-13": worst(e13, t13), "rtol_1e-10": worst(e10, t10), "orientation": worst(eo, to),
            "other_guess": worst(eg, tg), "collocation": worst(eb, tb) if bvp.status == 0 else math.inf,
            "miss": d12["miss"], "correction": d12["correction"], "equilibrium": eq,
            "integrations": d12["integrations"], "other_guess_integrations": dg["integrations"],
            "continuation_steps": dg["continuation_steps"], "time": dt}


def _main():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu_src"))
    from cable_reference import reference_shooting
    from tethersim.cores.cable import CableParams
    from test_cable_relative_reference import CASES  # (the test cases)

    print("Zero velocity everywhere (current 0, ends at rest): reference vs the closed-form elastic catenary")
    for p, end in [(CableParams(), (20.0, 10.0, 40.0)), (CableParams(), (5.0, 0.0, 20.0)),
                   (CableParams(), (47.9, 0.0, 36.0)), (CableParams(), (30.0, 0.0, -20.0)),
                   (CableParams(EA=0.0), (40.0, -30.0, 10.0)), (CableParams(wet_weight=2.0, EA=1.0e3), (20.0, 10.0, 40.0))]:
        ce, ct = catenary_forces(p, (0.0, 0.0, 0.0), end)
        re, rt = reference_relative(p, (0.0, 0.0, 0.0), end)
        err = max(scaled_error(re, ce, p), scaled_error(rt, ct, p))
        print(f"  end {str(end):<22} EA {p.EA:8.0f} w {p.wet_weight:4.2f}: {err:.1e}")
    print("Uniform current, ends at rest: reference vs tests/cable_reference.reference_shooting (rtol 1e-12)")
    for end, cur in [((20.0, 0.0, 40.0), (0.3, 0.0, 0.0)), ((40.0, 30.0, 10.0), (1.0, 0.5, 0.2)),
                     ((5.0, 3.0, 20.0), (0.3, 0.0, 0.0)), ((0.0, 10.0, 50.0), (0.0, 0.3, 0.3))]:
        p = CableParams()
        re, rt = reference_relative(p, (0.0, 0.0, 0.0), end, cur)
        oe, ot = reference_shooting(p, (0.0, 0.0, 0.0), end, cur, rt)
        err = max(scaled_error(re, oe, p), scaled_error(rt, ot, p))
        print(f"  end {str(end):<22} current {str(cur):<16}: {err:.1e}")
    print("Test cases (scaled force differences of the default solve against the variants):")
    print(f"{'case':<28} {'1e-13':>8} {'1e-10':>8} {'fromEnd':>8} {'guess2':>8} {'bvp1e-10':>8} {'miss[m]':>8} "
          f"{'corr[N]':>8} {'equil':>8} {'int':>4} {'int2':>4} {'cont':>4} {'time':>5}")
    for case in CASES:
        r = accuracy_study(case.params, case.top, case.end, case.current, case.top_velocity, case.end_velocity)
        print(f"{case.name:<28} {r['rtol_1e-13']:8.1e} {r['rtol_1e-10']:8.1e} {r['orientation']:8.1e} "
              f"{r['other_guess']:8.1e} {r['collocation']:8.1e} {r['miss']:8.1e} {r['correction']:8.1e} "
              f"{r['equilibrium']:8.1e} {r['integrations']:4d} {r['other_guess_integrations']:4d} "
              f"{r['continuation_steps']:4d} {r['time']:5.2f}", flush=True)


if __name__ == "__main__":
    _main()
