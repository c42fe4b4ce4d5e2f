"""Equilibrium of a solved cable, computed from its shape alone (independent of the solver's forces).

The solver reports the two end forces and, as ``total_drag``, T(0) - T(L) - W: the balance
``-end_force - top_force + W + total_drag = 0`` is an identity. Here the load is integrated again
along the returned shape, with the model of tethersim/cores/cable.py's module docstring written out anew:

    f(t) = w e_z + c_n |V_n| V_n + c_t |V.t| (V.t) t,   V_n = V - (V.t) t        per unit UNSTRETCHED length
    c_n = 0.5 rho d Cd_n,   c_t = 0.5 rho (pi d) Cd_t,   V the uniform current,
    dr/ds = (1 + |T|/EA) t   (s unstretched arc length; EA = 0: inextensible).

From the shape r_i (``sol.shape(n)``, top -> end) only:

* the tangent t_i = r'_i / |r'_i|, r'_i the derivative in the point index by 4th-order finite
  differences (central inside, one-sided 4th order at the ends of each smooth piece);
* the unstretched length element ds = |r'_i| di / (1 + |T_i|/EA), with |T_i| the tension magnitude
  of ``sol.tension_profile(n)`` (only the small stretch factor takes anything from the solver);
* composite Simpson in the index (Simpson 3/8 on the last three intervals of a piece with an odd
  number of intervals), error O(h^4) like the differences.

A fold (the tension vanishes and the tangent reverses, e.g. a slack vertical span with the current
along it) is a kink of r(s) that no difference stencil may straddle: where consecutive chords turn
by more than 90 degrees the points are split into pieces, each differentiated on its own, and each
interval of the gap around the kink (two intervals) by the trapezoid rule on its nominal length
L/(n - 1), with the load at a piece's end point taken from the piece and elsewhere from the
interval's chord direction. The drag law is even in t (f(-t) = f(t)), so the integrand stays
continuous across the fold. Runs of fewer than 5 points between kinks (a bend the solver's steps do
not resolve) join the gap; there the check is only as good as that (its Richardson estimate says so).

Checked (:func:`equilibrium_residuals`), all three exact for the continuous model:

* force balance of the cable:  -end_force - top_force + int f ds = 0  (int w e_z ds, = w L e_z by the
  length check below, plus the drag);
* moment balance about the top: r_L x (-end_force) + int r x f ds = 0 (the top force acts at r_0);
* unstretched length of the shape: int ds = L.

The quadrature's own error is measured by Richardson's estimate: the same sums with the n points and
with the (n + 1)/2 of them at every second index (same shape, twice the spacing), whose difference is
15x the error of the fine sum for an O(h^4) rule.
"""

from __future__ import annotations

import math

import numpy as np

#: Consecutive chords turning by more than this [rad] mark a fold (kink) of the shape.
KINK_ANGLE = 0.5 * math.pi
#: Fewest points of a smooth piece (the 4th-order differences need 5); shorter runs between kinks
#: (several kinks close together, as at a sharp bottom the solver's steps do not resolve) are
#: integrated with the gap around them.
MIN_PIECE_POINTS = 5


def _derivative(r):
    """dr/di (4th-order finite differences in the index) of one smooth piece, >= 5 points."""
    if len(r) < 5:
        raise ValueError(f"a smooth piece of the shape has {len(r)} points, 4th-order differences need 5")
    d = np.empty_like(r)
    d[2:-2] = (r[:-4] - 8.0 * r[1:-3] + 8.0 * r[3:-1] - r[4:]) / 12.0
    d[0] = (-25.0 * r[0] + 48.0 * r[1] - 36.0 * r[2] + 16.0 * r[3] - 3.0 * r[4]) / 12.0
    d[1] = (-3.0 * r[0] - 10.0 * r[1] + 18.0 * r[2] - 6.0 * r[3] + r[4]) / 12.0
    d[-1] = (25.0 * r[-1] - 48.0 * r[-2] + 36.0 * r[-3] - 16.0 * r[-4] + 3.0 * r[-5]) / 12.0
    d[-2] = (3.0 * r[-1] + 10.0 * r[-2] - 18.0 * r[-3] + 6.0 * r[-4] - r[-5]) / 12.0
    return d


def _quadrature_weights(m):
    """Weights of the composite Simpson rule over m points (unit spacing), Simpson 3/8 on the last
    three intervals if m - 1 is odd; m >= 5."""
    wts = np.zeros(m)
    k = m - 1 if (m - 1) % 2 == 0 else m - 4      # last point of the Simpson part (k even)
    wts[1:k:2] = 4.0 / 3.0
    wts[2:k:2] = 2.0 / 3.0
    wts[0] = wts[k] = 1.0 / 3.0
    if k != m - 1:
        wts[k:] += np.array([3.0, 9.0, 9.0, 3.0]) / 8.0
    return wts


def _pieces(r):
    """Index ranges [a, b) of the smooth pieces of the shape (at least MIN_PIECE_POINTS points), split
    at kinks (see the module docstring): a kink at point k leaves points k - 1 and k + 1 as the ends
    of the neighbouring pieces. Returns (pieces, unit chords)."""
    chords = np.diff(r, axis=0)
    norms = np.linalg.norm(chords, axis=1)
    unit = chords / np.where(norms > 0.0, norms, 1.0)[:, None]
    turn = np.einsum("ij,ij->i", unit[:-1], unit[1:])        # at points 1 .. n-2
    kinks = [k + 1 for k in np.nonzero((turn < math.cos(KINK_ANGLE)) | (norms[:-1] == 0.0))[0]] + [len(r) + 1]
    pieces, start = [], 0
    for k in kinks:
        end = min(k, len(r))
        if end - start >= MIN_PIECE_POINTS:      # shorter runs between kinks are left to the gaps
            pieces.append((start, end))
        start = k + 1
    return pieces, unit


def load_integrals(r, T, params, current):
    """(int f ds, int r x f ds, int ds) along the points r (n, 3) [m] of a shape equally spaced in
    s, with the tension magnitudes T (n,) [N] for the stretch factor only."""
    r = np.asarray(r, float)
    n = len(r)
    h_nominal = params.length / (n - 1)
    iEA = 0.0 if params.EA == 0.0 else 1.0 / params.EA
    cn = 0.5 * params.rho_water * params.diameter * params.cd_normal
    ct = 0.5 * params.rho_water * math.pi * params.diameter * params.cd_tangential
    V = np.asarray(current, float)
    ez = np.array([0.0, 0.0, 1.0])

    def load(t):
        vt = t @ V
        Vn = V - vt[:, None] * t
        return params.wet_weight * ez + cn * np.linalg.norm(Vn, axis=1)[:, None] * Vn + \
            ct * (np.abs(vt) * vt)[:, None] * t

    pieces, chords = _pieces(r)
    force, moment, length = np.zeros(3), np.zeros(3), 0.0
    covered = np.zeros(n - 1, bool)          # intervals [i, i + 1] inside a smooth piece
    ends = {}                                # load f at the end points of the pieces
    for a, b in pieces:
        dr = _derivative(r[a:b])
        speed = np.linalg.norm(dr, axis=1)
        t = dr / speed[:, None]
        ds = speed / (1.0 + np.abs(T[a:b]) * iEA)
        f = load(t)
        wts = _quadrature_weights(b - a) * ds
        force += wts @ f
        moment += wts @ np.cross(r[a:b], f)
        length += wts.sum()
        covered[a:b - 1] = True
        ends[a], ends[b - 1] = f[0], f[-1]
    # The gaps (intervals no piece covers: around kinks): trapezoid on the nominal length, the load
    # at a piece's end taken from the piece, elsewhere from the chord direction of the interval.
    gap = np.nonzero(~covered)[0]
    if len(gap):
        f_chord = load(chords[gap])
        for j, i in enumerate(gap):
            fa = ends.get(i, f_chord[j])
            fb = ends.get(i + 1, f_chord[j])
            force += 0.5 * h_nominal * (fa + fb)
            moment += 0.5 * h_nominal * (np.cross(r[i], fa) + np.cross(r[i + 1], fb))
            length += h_nominal
    return force, moment, length


def equilibrium_residuals(sol, params, current, n_points=2001):
    """Residuals of the cable's equilibrium computed from its shape (module docstring), relative:

    force   |-end_force - top_force + int f ds| / max(|T(0)|, |T(L)|, w L)
    moment  |r_L x (-end_force) + int r x f ds| / (L max(|T(0)|, |T(L)|, w L))
    length  |int ds - L| / L
    and the Richardson estimates of the quadrature error of each (fine sum vs every second point),
    as two dicts (residuals, quadrature_errors) with those keys, and a third, {"min_tension": the
    smallest |T| [N] of the n_points}. n_points odd (>= 9).
    """
    if n_points % 2 == 0 or n_points < 9:
        raise ValueError(f"n_points = {n_points} must be odd and >= 9")
    r = sol.shape(n_points)
    T = np.linalg.norm(sol.tension_profile(n_points), axis=1)
    L = params.length
    scale = max(sol.top_tension, sol.end_tension, abs(params.wet_weight) * L)
    top_force, end_force = np.asarray(sol.top_force), np.asarray(sol.end_force)
    r = r - r[0]                 # moments about the top end

    def residual(points, tensions):
        F, M, length = load_integrals(points, tensions, params, current)
        return (-end_force - top_force + F, np.cross(points[-1], -end_force) + M, length - L)

    fine = residual(r, T)
    coarse = residual(r[::2], T[::2])
    norms = (scale, L * scale, L)
    keys = ("force", "moment", "length")
    residuals = {k: float(np.linalg.norm(v)) / s for k, v, s in zip(keys, fine, norms)}
    errors = {k: float(np.linalg.norm(np.asarray(c) - np.asarray(f))) / 15.0 / s
              for k, f, c, s in zip(keys, fine, coarse, norms)}
    return residuals, errors, {"min_tension": float(T.min())}


# ---------------------------------------------------------------------------------------------
# Energy: a cable between a fixed top and a moving end, in still water, is passive
# ---------------------------------------------------------------------------------------------
def end_work_and_potential(time, positions, velocities, end_forces, top=(0.0, 0.0, 0.0), params=None):
    """Work done by the vehicle on a cable and the least potential energy the cable can have.

    Without current and with the top end fixed, nothing but the vehicle puts energy into the cable
    (weight and elasticity are conservative, drag and internal damping dissipate, the fixed top does no
    work). Its potential energy with the end at r is at least E_min(r), that of the static equilibrium
    (a stable equilibrium of a tension-only cable minimises gravity + strain energy for fixed ends),
    which the quasi-static core gives through its end force: E_min(b) - E_min(a) = -int_a^b F_qs(r) . dr.
    A cable that starts at rest in its equilibrium therefore obeys, for every t,

        W(t) = -int_0^t F_end . v_end dt  >=  dE_min(t) = -int_{r(0)}^{r(t)} F_qs . dr

    (W - dE_min = kinetic energy + energy dissipated + strain/potential energy above the minimum), with
    equality for the quasi-static cable without drag. From samples (trapezoid on both sides) the two
    quadratures differ even for a conservative cable; that difference is bounded by the returned
    ``quadrature`` allowance sum_k |F_k+1/2| |dr_k - h_k v_k+1/2| + h_k |dF_k| |dv_k| / 4.

    time (n,) [s]; positions, velocities (n, 3) [m, m/s] of the vehicle end (NED); end_forces (n, 3) [N]
    force of the cable ON the vehicle; top [m]; params: CableParams of the quasi-static core (default
    CableParams()). Returns (W, dE_min, path, quadrature), each (n,): path(t) = int |F_qs| |dr| [J], the
    scale of an error of the static force (a discretised cable whose static force is off by a fraction
    e of F_qs has its E_min off by at most e path(t)).
    """
    from tethersim.cores.cable import CableParams, CableSolver

    t = np.asarray(time, float)
    r = np.asarray(positions, float)
    v = np.asarray(velocities, float)
    F = np.asarray(end_forces, float)
    solver = CableSolver(CableParams() if params is None else params)
    Fq = np.array([solver.solve(top, ri).end_force for ri in r])
    h = np.diff(t)
    dr = np.diff(r, axis=0)
    power = -np.einsum("ij,ij->i", F, v)
    Fq_mid = 0.5 * (Fq[1:] + Fq[:-1])
    F_mid = 0.5 * (F[1:] + F[:-1])
    v_mid = 0.5 * (v[1:] + v[:-1])

    def cumulative(x):
        return np.concatenate([[0.0], np.cumsum(x)])

    W = cumulative(0.5 * h * (power[1:] + power[:-1]))
    dE = cumulative(-np.einsum("ij,ij->i", Fq_mid, dr))
    path = cumulative(np.linalg.norm(Fq_mid, axis=1) * np.linalg.norm(dr, axis=1))
    quadrature = cumulative(np.linalg.norm(F_mid, axis=1) * np.linalg.norm(dr - h[:, None] * v_mid, axis=1)
                            + 0.25 * h * np.linalg.norm(np.diff(F, axis=0), axis=1)
                            * np.linalg.norm(np.diff(v, axis=0), axis=1))
    return W, dE, path, quadrature
