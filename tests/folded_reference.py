"""Independent reference for the quasi-static cable in folded / slack configurations in strong current.

Problem (the equations of tethersim.cores.cable, none of its code): NED frame (z down), Lagrangian
coordinate ``s`` in [0, L] = unstretched arc length from the top, state ``y = (T, r)`` (tension
vector [N], position relative to the top [m]), uniform current ``V`` (the cable at rest),

    dT/ds = -f(t),      dr/ds = (1/|T| + 1/EA) T          (EA = 0: inextensible),   t = T/|T|
    f(t) = w e_z + c_n |V_n| V_n + c_t |V.t| (V.t) t,       V_n = V - (V.t) t
    c_n = 0.5 rho d Cd_n,   c_t = 0.5 rho (pi d) Cd_t
    r(0) = 0,  r(L) = end - top.      Force ON the top = +T(0), ON the vehicle end = -T(L).

Why a separate reference: a slack cable in a strong current streams downstream and folds back
into a hairpin (the vehicle close to the top, 58 m of slack tether). tests/relative_drag_reference.py
cannot start there (its catenary guess fails for the near-vertical spans of cases A, B, C:
"catenary root failed"), and single shooting is badly conditioned: |dr(L)/dT(0)| reaches
1.8e7 m/N from the top and 1.6e7 m/N from the vehicle end on case C, where DOP853 at rtol 1e-12
leaves a miss of 2.5e-7 m that no Newton step reduces. The fold is also sharp: its radius is
about T/f_n = 0.3 N / 1.2 N/m = 0.3 m on case A and 0.09 N / 2.2 N/m = 0.04 m on case C,
against 1.5 m segments of a 40-segment MoorDyn line.

How it is solved (:func:`folded_reference`):

1. branch: MoorDyn (PyPI ``moordyn`` 2.x, lumped mass, MOORDYN_SEGMENTS segments) holds the
   two ends as coupled points in the current and runs until every node is at rest (fastest
   node below MOORDYN_STEADY_SPEED and the end forces steady to MOORDYN_STEADY_REL_CHANGE per
   coupling step): dynamic relaxation ends on a dynamically stable equilibrium, the physical
   branch. Its node positions and segment tensions EA (l/l0 - 1) (averaged at the interior
   nodes; its end forces at the ends) are the initial profile (:func:`moordyn_equilibrium`).
2. continuum: scipy's ``solve_bvp`` (4th-order Lobatto IIIA collocation, Newton on all nodes,
   mesh refinement) from that profile (:func:`collocation`): the whole cable at tol 1e-6, then
   1e-8; then split at the fold (where V.T = 0, a kink of the load, its position an unknown
   parameter) into two pieces, each with its states measured from their values at the fold,
   at tol 1e-8, then 1e-10 (relative residual; boundary conditions to 1e-12). The split is
   what makes 1e-10 reachable (the kink, and the round-off floor of solve_bvp's Newton test
   on a fine mesh; see :func:`collocation`). No shooting: the instability does not matter.
3. polish: multiple shooting on SHOOTING_SEGMENTS = 12 segments of 5 m with the
   kink-restarting DOP853 integrator of tests/relative_drag_reference.py (``_Shooter``,
   rtol 1e-12; restarts where V.T = 0 and, for a planar problem, where V_n passes through
   zero) from the collocation's tensions, chord-Newton with a central-difference Jacobian
   until the correction is below 1e-11 max(|T|, |w| L) (:func:`multiple_shooting`). Its
   T(0) and -T(L) are the returned forces (the collocation's if it does not converge;
   ``info["source"]``).

Own accuracy (``info``; ``|dF| / max(|F|, |w| L)``, worst of the two ends, against the returned
forces; ``python tests/folded_reference.py`` prints them), on the six cases of the brief:

    collocation at tol 1e-10 (no shooting at all)                 <= 8.0e-14
    multiple shooting at rtol 1e-13                               <= 7.7e-14
    single shooting (``_root``) from the top for the top force and
    from the vehicle end for the end force, where it converges    <= 9.7e-14  (not on C)
    => info["accuracy"] (the worst of these)                      <= 9.7e-14
    collocation split at tol 1e-8 (for comparison)                <= 8.6e-12
    on C, single shooting's correction left / |T|: 4e-10 - 1.4e-9 (what it can confirm there)
    forces started from MoorDyn at 40, 80 or 160 segments: the same to 12 digits.

D, E, F also agree with tests/relative_drag_reference.reference_relative (catenary start, no
MoorDyn) to 1.3e-12 (the 12 printed digits). So the references are good to about 1e-13, well
below the 1e-9 aimed at.

Branch check (``info``): the MoorDyn forces, their scaled difference from the reference and
the largest distance of a MoorDyn node from the continuum shape at the same s (over L). The
lumped-mass line does not resolve the sharp fold, so its forces are far off at 40 segments,
but they converge to the continuum as the segments shrink (``--segments``; force difference
at 40 / 80 / 160 segments): A 0.31 / 0.082 / 0.016, B 0.40 / 0.12, C 0.80 / 0.36 / 0.14
(the 0.04 m fold), D 0.19 / 0.039, E 0.061 / 0.014, F 0.037 / 0.0088 (second order on A, D,
E, F), its shape within 0.024 L / 0.009 L (40 / 80). The tests' 1e-6 comparison therefore rests
on the own-accuracy figures; MoorDyn only picks the branch.

Cost: 8-13 s a case, 6-8 s of it MoorDyn (40 segments, 200-300 s simulated), 1-4 s
collocation, 0.2 s multiple shooting, 0.5-0.8 s checks.

``python tests/folded_reference.py [--segments N] [case ...]`` prints the cases of the brief
(CASES); ``--segments N`` runs MoorDyn at N segments (dtM scaled with the segment length).
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_bvp

from cable_reference import moordyn_input
from relative_drag_reference import PLANAR_FRACTION, _root, _Shooter, cable_constants, scaled_error

#: MoorDyn: segments, internal time step [s] for MOORDYN_SEGMENTS (explicit RK2; scaled with
#: the segment length for other counts, as its CFL condition asks), coupling step [s], longest
#: run [s]; steady when the fastest node moves slower than MOORDYN_STEADY_SPEED [m/s] and the
#: end forces change by less than MOORDYN_STEADY_REL_CHANGE over one coupling step.
MOORDYN_SEGMENTS = 40
MOORDYN_DTM = 0.0005
MOORDYN_COUPLING_STEP = 5.0
MOORDYN_TMAX = 3000.0
MOORDYN_STEADY_SPEED = 1.0e-5
MOORDYN_STEADY_REL_CHANGE = 1.0e-6
#: Depth [m, positive down] of the top end in the MoorDyn model: deep enough that the buoyant
#: tether never reaches MoorDyn's free surface (the continuum model has none).
MOORDYN_TOP_DEPTH = 200.0
#: MoorDyn needs EA > 0: an inextensible cable (EA = 0) is relaxed with this EA [N] (the
#: profile is only a starting point).
MOORDYN_EA_FOR_INEXTENSIBLE = 1.0e5
#: A MoorDyn node tension below this fraction of the largest one (a slack segment) is replaced
#: by that floor along the local chord in the initial profile (solve_bvp divides by |T|).
PROFILE_MIN_TENSION_FRACTION = 1.0e-3
#: solve_bvp: relative residual tolerances in turn, on the whole cable (stage 1 of
#: :func:`collocation`) and split at the kinks of the load (stage 2), boundary-condition
#: tolerance [m], most nodes.
COLLOCATION_TOLS = (1.0e-6, 1.0e-8)
COLLOCATION_SPLIT_TOLS = (1.0e-8, 1.0e-10)
#: Merging the pieces' meshes: nodes closer than this fraction of the local spacing are dropped.
MESH_MERGE_FRACTION = 0.3
#: Stage 2 splits at the kinks of the first SPLIT_KINKS kink functions (1: V.T = 0 only).
SPLIT_KINKS = 1
COLLOCATION_BC_TOL = 1.0e-12
COLLOCATION_MAX_NODES = 1_000_000
#: DOP853 shooting: rtol of the returned solution and of the check, segments of the multiple
#: shooting, relative difference step of its Jacobian, most chord-Newton steps.
SHOOTING_RTOL = 1.0e-12
CHECK_RTOL = 1.0e-13
SHOOTING_SEGMENTS = 12
JACOBIAN_FD_STEP = 1.0e-6
POLISH_ITERATIONS = 8

#: The cases of the brief (top at the origin): (name, end [m], current [m/s]), NED.
CASES = [
    ("A", (0.0, 0.0, 2.0), (0.5, 0.0, 0.0)),
    ("B", (0.0, 0.0, 2.0), (0.8, 0.0, 0.0)),
    ("C", (0.11136710551169453, -0.26009071283488977, -0.2566467969830412),
     (0.6547566494130506, 0.1279283138295128, 0.16028204095701962)),
    ("D", (-2.801189003543501, 0.6415683782487575, 2.845471438081302),
     (-0.23712139778880545, -0.8260750200366449, -0.19969178977704147)),
    ("E", (-1.4366482754805694, -7.178024829058015, -4.214870446064723),
     (-0.8442490259120387, 0.46374976554043496, -0.23047215092129)),
    ("F", (5.0, 3.0, 10.0), (0.0, 0.9, 0.0)),
]


class FoldedReferenceError(RuntimeError):
    """The reference did not converge (never a silently wrong force)."""


# --------------------------------------------------------------------------------------------
# 1. MoorDyn: dynamic relaxation onto the stable branch
# --------------------------------------------------------------------------------------------
def _ned_to_moordyn(v):
    """NED -> MoorDyn's earth frame (z up): a 180 degree rotation about x, (x, y, z) -> (x, -y, -z)
    (its own inverse)."""
    return [float(v[0]), -float(v[1]), -float(v[2])]


@contextlib.contextmanager
def _quiet():
    """Silence the C library's console output (MoorDyn prints its input echo and progress on
    the process's stdout/stderr) by pointing file descriptors 1 and 2 at /dev/null."""
    import sys

    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved + [null]:
            os.close(fd)


def _moordyn_input(params, A, B, segments, dtm):
    """MoorDyn v2 input file text (tests/cable_reference.py's), the inextensible cable as a stiff one."""
    EA = float(params.EA) if params.EA > 0 else MOORDYN_EA_FOR_INEXTENSIBLE
    return moordyn_input(params, A, B, segments, dtm, EA, source="tests/folded_reference.py")


def moordyn_equilibrium(params, top, end, current, segments=MOORDYN_SEGMENTS, workdir=None):
    """Settled MoorDyn line between ``top`` and ``end`` in the uniform ``current`` (NED).

    Returns a dict: ``s`` (unstretched arc length of the nodes from the top [m]), ``r`` (node
    positions relative to the top, NED, shape (segments + 1, 3)), ``T`` (tension at the nodes
    [N]: MoorDyn's top force and minus its end force at the ends, the mean of the two adjacent
    segment tensions EA (l/l0 - 1) e_seg inside), ``top_force`` / ``end_force`` [N, NED],
    ``t_sim`` [s] of simulated time, ``max_speed`` [m/s] of the fastest node at the end.
    Raises FoldedReferenceError if the line is not at rest within MOORDYN_TMAX, or MoorDyn's integration fails.
    """
    import moordyn

    top = np.asarray(top, float)
    end = np.asarray(end, float)
    L = float(params.length)
    A = _ned_to_moordyn(top)
    B = _ned_to_moordyn(end)
    A[2] -= MOORDYN_TOP_DEPTH
    B[2] -= MOORDYN_TOP_DEPTH
    c = _ned_to_moordyn(current)
    dtm = MOORDYN_DTM * MOORDYN_SEGMENTS / segments
    with contextlib.ExitStack() as stack:
        wd = Path(workdir) if workdir is not None else Path(stack.enter_context(tempfile.TemporaryDirectory()))
        (wd / "current_profile.txt").write_text(
            "--- MoorDyn steady currents (uniform) ---\ngenerated by tests/folded_reference.py\n"
            "z (m), ux (m/s), uy (m/s), uz (m/s)\n"
            f"-6000.0 {c[0]!r} {c[1]!r} {c[2]!r}\n0.0 {c[0]!r} {c[1]!r} {c[2]!r}\n")
        path = wd / "line.txt"
        path.write_text(_moordyn_input(params, A, B, segments, dtm))
        x, v = A + B, [0.0] * 6
        with _quiet():
            system = moordyn.Create(str(path))
            try:
                moordyn.Init(system, x, v)
                line = moordyn.GetLine(system, 1)
                n = moordyn.GetLineNumberNodes(line)
                t, f_old, steady = 0.0, None, False
                while t < MOORDYN_TMAX:
                    try:
                        f = np.array(moordyn.Step(system, x, v, t, MOORDYN_COUPLING_STEP), float)
                    except RuntimeError as exc:   # its integrator gave up (e.g. a node flung off): no rest state
                        raise FoldedReferenceError(f"MoorDyn failed at t = {t:g} s: {exc}") from None
                    t += MOORDYN_COUPLING_STEP
                    speed = max(float(np.max(np.abs(moordyn.GetLineNodeVel(line, i)))) for i in range(n))
                    if (f_old is not None and speed < MOORDYN_STEADY_SPEED
                            and np.linalg.norm(f - f_old) <= MOORDYN_STEADY_REL_CHANGE * np.linalg.norm(f)):
                        steady = True
                        break
                    f_old = f
                P = np.array([_ned_to_moordyn(moordyn.GetLineNodePos(line, i)) for i in range(n)])
            finally:
                moordyn.Close(system)
    if not steady:
        raise FoldedReferenceError(f"MoorDyn not at rest after {t} s (fastest node {speed} m/s)")
    P[:, 2] -= MOORDYN_TOP_DEPTH   # back to the NED frame of the case (the depth was added in z up)
    r = P - top
    top_force = np.array(_ned_to_moordyn(f[:3]))
    end_force = np.array(_ned_to_moordyn(f[3:]))
    EA = float(params.EA) if params.EA > 0 else MOORDYN_EA_FOR_INEXTENSIBLE
    chord = np.diff(r, axis=0)
    ell = np.linalg.norm(chord, axis=1)
    seg = (EA * (ell / (L / segments) - 1.0) / ell)[:, None] * chord
    T = np.vstack([top_force, 0.5 * (seg[1:] + seg[:-1]), -end_force])
    # a slack (compressed, tensionless) stretch: the floor tension along the local chord
    mag = np.linalg.norm(T, axis=1)
    floor = PROFILE_MIN_TENSION_FRACTION * float(mag.max())
    tangent = np.gradient(r, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1)[:, None]
    low = mag < floor
    T[low] = floor * tangent[low]
    return {"s": np.linspace(0.0, L, n), "r": r, "T": T, "top_force": top_force, "end_force": end_force,
            "t_sim": t, "max_speed": speed, "segments": segments}


# --------------------------------------------------------------------------------------------
# 2. The continuum boundary value problem by collocation
# --------------------------------------------------------------------------------------------
def _collocation_rhs(params, current):
    """Vectorised right-hand side (s, Y) -> dY/ds of the 6-state ODE for solve_bvp."""
    w, cn, ct, iEA = cable_constants(params)
    V = np.asarray(current, float)[:, None]

    def rhs(_s, Y):
        T = Y[:3]
        n = np.sqrt((T * T).sum(axis=0))
        t = T / n
        vt = (V * t).sum(axis=0)
        Vn = V - vt * t
        f = cn * np.sqrt((Vn * Vn).sum(axis=0)) * Vn + ct * np.abs(vt) * vt * t
        f[2] += w
        return np.vstack([-f, (1.0 / n + iEA) * T])

    return rhs


def _plane_normal(D, current):
    """Unit normal of the plane holding the span, gravity and the current, or None when the
    problem is truly 3-D (third singular value above PLANAR_FRACTION of the first)."""
    U, sv, _ = np.linalg.svd(np.column_stack((D, [0.0, 0.0, 1.0], current)))
    return U[:, 2] if sv[2] <= PLANAR_FRACTION * sv[0] else None


def kink_functions(D, current):
    """Functions T -> g (vectorised over the columns of T, shape (3, n)) that change sign where
    the load is only C1 along the cable: g = V.T / (|V| |T|) (the tangential term |V.t| (V.t)),
    and, for a planar problem with normal n, g = (V x T).n / (|V| |T|) (V_n through zero).
    An empty list without current."""
    V = np.asarray(current, float)
    nV = float(np.linalg.norm(V))
    if nV == 0.0:
        return []
    u = V / nV
    funcs = [lambda T: (u @ T) / np.linalg.norm(T, axis=0)]
    n = _plane_normal(np.asarray(D, float), V)
    if n is not None:
        m = np.cross(n, u)   # (u x T).n = T.(n x u)
        funcs.append(lambda T: (m @ T) / np.linalg.norm(T, axis=0))
    return funcs


class Collocation:
    """A solution of :func:`collocation`: P pieces [b_j, b_j+1] of the cable, each mapped onto
    x in [0, xspan], forwards (``sign`` +1: s = b_j + (x / xspan) l_j) or backwards (-1:
    s = b_j+1 - (x / xspan) l_j). solve_bvp's states of a piece are (T - theta_j, rho): the
    tension less ``theta`` [N] (stage 2: its value at x = xspan, an unknown parameter) and the
    position from the piece's point at x = xspan (stage 1, one piece: theta = 0, position
    from the top).

    ``bounds`` b_0 = 0 < ... < b_P = L [m], ``kinks`` [s], ``top_tension`` T(0) and
    ``end_tension`` T(L) [N], ``nodes`` (mesh nodes times pieces), ``residual`` (solve_bvp's
    largest relative residual), ``min_tension`` [N] on the nodes, ``tol``, ``bvp`` (solve_bvp's
    result), ``state(s)`` -> (T, r - top) at the arc lengths s, shape (6, len(s))."""

    def __init__(self, bvp, bounds, xspan, kinks, sign, tol, theta=None):
        self.bvp = bvp
        self.bounds = np.asarray(bounds, float)
        self.xspan = float(xspan)
        self.kinks = [float(k) for k in kinks]
        self.sign = np.asarray(sign, int)
        self.tol = tol
        self.pieces = P = self.bounds.size - 1
        self.theta = np.zeros((P, 3)) if theta is None else np.asarray(theta, float).reshape(P, 3)
        Y = bvp.y.reshape(P, 6, -1).copy()
        Y[:, :3] += self.theta[:, :, None]
        lo = np.where(self.sign[:, None] > 0, Y[:, :, 0], Y[:, :, -1])    # states at s = b_j
        hi = np.where(self.sign[:, None] > 0, Y[:, :, -1], Y[:, :, 0])    # at s = b_j+1
        self.top_tension = np.array(lo[0, :3], float)
        self.end_tension = np.array(hi[-1, :3], float)
        # r(b_j) - top, and the shift from the piece's own position variable to r - top
        start = np.concatenate(([np.zeros(3)], np.cumsum(hi[:, 3:] - lo[:, 3:], axis=0)))[:P]
        self.shift = start - lo[:, 3:]
        self.nodes = int(bvp.x.size) * P
        self.residual = float(np.max(bvp.rms_residuals))
        self.min_tension = float(np.min(np.linalg.norm(Y[:, :3], axis=1)))

    def segment_start_tensions(self, M):
        """T at the starts s = k L / M (k < M) of M equal segments, shape (M, 3): a start for multiple shooting."""
        return self.state(np.arange(M) * self.bounds[-1] / M)[:3].T

    def state(self, s):
        s = np.atleast_1d(np.asarray(s, float))
        j = np.clip(np.searchsorted(self.bounds, s, side="right") - 1, 0, self.pieces - 1)
        a, b = self.bounds[j], self.bounds[j + 1]
        u = np.clip((s - a) / (b - a), 0.0, 1.0)
        u = np.where(self.sign[j] > 0, u, 1.0 - u)
        Y = self.bvp.sol(self.xspan * u).reshape(self.pieces, 6, -1)
        out = Y[j, :, np.arange(s.size)].T
        out[:3] += self.theta[j].T
        out[3:] += self.shift[j].T
        return out


def _solve(rhs, bc, x, y, tol, p=None, max_nodes=COLLOCATION_MAX_NODES):
    with np.errstate(all="ignore"):
        sol = solve_bvp(rhs, bc, x, y, p=p, tol=tol, max_nodes=max_nodes, bc_tol=COLLOCATION_BC_TOL)
    if sol.status != 0 or not np.all(np.isfinite(sol.y)):
        raise FoldedReferenceError(f"solve_bvp failed at tol {tol}: {sol.message} ({sol.x.size} nodes, "
                                   f"residual {float(np.max(sol.rms_residuals)):.1e})")
    return sol


def find_kinks(s, T, D, current):
    """(s_k [m], index of the kink function) where a kink function (:func:`kink_functions`)
    changes sign between the nodes ``s`` (tensions ``T``, shape (3, len(s))), linearly
    interpolated; sorted by s."""
    found = []
    for k, g in enumerate(kink_functions(D, current)):
        v = g(T)
        for i in np.nonzero(np.sign(v[1:]) * np.sign(v[:-1]) < 0)[0]:
            found.append((float(s[i] + (s[i + 1] - s[i]) * v[i] / (v[i] - v[i + 1])), k))
    return sorted(found)


def _merge_meshes(meshes, fraction=MESH_MERGE_FRACTION):
    """Union of meshes on [0, 1] (each including 0 and 1) without slivers: a node is dropped
    when it lies closer than ``fraction`` times the finest of the meshes' local spacings to
    the last node kept (the end node 1 is always kept, its too close predecessor dropped).
    Two meshes with nodes 1e-11 apart made intervals whose residual estimate, eps |y| / h, is
    all round-off: solve_bvp refined them without end (case A, stage 2 at tol 1e-10)."""
    nodes = np.unique(np.concatenate(meshes))

    def local(m, q):
        i = np.clip(np.searchsorted(m, q) - 1, 0, m.size - 2)
        return m[i + 1] - m[i]

    gap = np.min([local(m, nodes) for m in meshes], axis=0)
    keep = [0.0]
    for q, g in zip(nodes[1:-1], gap[1:-1]):
        if q - keep[-1] >= fraction * g:
            keep.append(float(q))
    if 1.0 - keep[-1] < fraction * gap[-1] and len(keep) > 1:
        keep.pop()
    keep.append(1.0)
    return np.array(keep)


def collocation(params, top, end, current, s, y, tols=COLLOCATION_TOLS, split_tols=COLLOCATION_SPLIT_TOLS):
    """The boundary value problem r(0) = 0, r(L) = end - top by scipy's solve_bvp from the
    profile (s, y) (y: (T, r) at the arc lengths s, shape (6, len(s))), in two stages:

    1. the whole cable in s (x = s, one piece) with the tolerances ``tols`` in turn, each from
       the last mesh. This is not taken below 1e-8: at tol 1e-10 it fails on case B (1e5
       nodes, 1e-10 m apart at the kink s = 29.97, residual 4.5e-5; case A passed, 6291 nodes),
       for two reasons: (a) at a kink of the load (:func:`kink_functions`; the solution is only
       C2 there) the residual falls like h^2 only; (b) solve_bvp ends its Newton iteration when
       the collocation residual of every interval is below (2/3) h 0.05 tol (1 + |f|), which
       for a state of size |y| ~ 30 m (or 5 N with |y'| << 1) falls below its round-off
       eps |y| once h < ~1e-3 m at tol 1e-10, so a fine mesh at the fold cannot converge;
    2. split at the kinks (sign changes of the kink functions on the stage-1 mesh; their
       positions are unknown parameters fixed by g = 0 there): one piece per stretch between
       kinks / ends, each mapped onto x in [0, 1] and oriented so that x = 1 is its end with the
       finer stage-1 mesh (the fold side). Its states are measured from their values there:
       the position rho from its point at x = 1 (rho(1) = 0) and the tension as T - theta_j,
       with theta_j = T(x = 1) an unknown parameter ((T - theta_j)(1) = 0); T continuous
       across the kinks, and the pieces' spans add up to end - top. Each piece is smooth, so
       the refinement converges at 4th order, and where the mesh is fine the states are small,
       which removes the round-off floor of (b) (case F: T_z = 4.9 N with dT_z/ds = 0.03 N/m at
       the fold; stored as T it stalled the refinement at 1.6e-10 there, 1.2e-7 m apart). The
       tolerances ``split_tols`` in turn. Only the V.T = 0 kinks (SPLIT_KINKS) split: solve_bvp
       keeps dense blocks of all the pieces' states, so more pieces soon exhaust splu's memory,
       and a piece between two kinks has a fine mesh at both ends; the V_n = 0 kinks of a
       planar problem lie on the legs where the load is mild, and refine without harm.

    Returns the list of :class:`Collocation`, one per tolerance of both stages. Raises
    FoldedReferenceError when solve_bvp fails.
    """
    D = np.asarray(end, float) - np.asarray(top, float)
    L = float(params.length)
    F = _collocation_rhs(params, current)
    out = []

    def bc1(ya, yb):
        return np.concatenate([ya[3:], yb[3:] - D])

    x, Y = np.asarray(s, float), np.asarray(y, float)
    for tol in tols:
        sol = _solve(F, bc1, x, Y, tol)
        out.append(Collocation(sol, [0.0, L], L, [], [1], tol))
        x, Y = sol.x, sol.y
    if not split_tols:
        return out
    first = out[-1]
    funcs = kink_functions(D, current)[:SPLIT_KINKS]
    found = [(q, k) for q, k in find_kinks(first.bvp.x, first.bvp.y[:3], D, current) if k < SPLIT_KINKS]
    kinks = [q for q, _ in found]
    which = [funcs[k] for _, k in found]
    m = len(kinks)
    P = m + 1
    b0 = np.array([0.0] + kinks + [L])
    # orientation: +1 (x = 1 at b_j+1) if the stage-1 mesh is finer there than at b_j, else -1
    s1 = first.bvp.x
    h1 = np.diff(s1)

    def spacing(q):
        return float(h1[min(max(int(np.searchsorted(s1, q)) - 1, 0), h1.size - 1)])

    sign = np.array([1 if spacing(b0[j + 1]) <= spacing(b0[j]) else -1 for j in range(P)])

    def bounds(p):
        return np.concatenate(([0.0], p[:m], [L]))

    def s_of(j, x, b):
        return b[j] + x * (b[j + 1] - b[j]) if sign[j] > 0 else b[j + 1] - x * (b[j + 1] - b[j])

    # initial profile on a common x mesh: every piece's stage-1 nodes mapped onto [0, 1]
    meshes = []
    for j in range(P):
        q = np.concatenate(([b0[j]], s1[(s1 > b0[j]) & (s1 < b0[j + 1])], [b0[j + 1]]))
        u = (q - b0[j]) / (b0[j + 1] - b0[j])
        meshes.append(np.sort(u if sign[j] > 0 else 1.0 - u))
    x = _merge_meshes(meshes)
    theta = np.array([first.state([s_of(j, 1.0, b0)])[:, 0] for j in range(P)])   # (P, 6) at x = 1
    Y = np.vstack([first.state(s_of(j, x, b0)) - theta[j][:, None] for j in range(P)])

    def rhs(x, Y, p):
        ell = np.diff(bounds(p)) * sign
        n = x.size
        Z = Y.reshape(P, 6, n).copy()
        Z[:, :3] += p[m:].reshape(P, 3)[:, :, None]
        dY = F(None, Z.transpose(1, 0, 2).reshape(6, P * n))
        return (dY.reshape(6, P, n) * ell[None, :, None]).transpose(1, 0, 2).reshape(6 * P, n)

    def bc(ya, yb, p):
        res = [np.array(yb, float)]               # (T - theta, rho) = 0 at x = 1
        th = p[m:].reshape(P, 3)
        a, b = ya.reshape(P, 6).copy(), yb.reshape(P, 6).copy()
        a[:, :3] += th
        b[:, :3] += th
        lo = np.where(sign[:, None] > 0, a, b)   # states at s = b_j of each piece
        hi = np.where(sign[:, None] > 0, b, a)   # states at s = b_j+1
        res += [(lo[1:, :3] - hi[:-1, :3]).ravel(), (hi[:, 3:] - lo[:, 3:]).sum(axis=0) - D]
        res += [np.atleast_1d(g(hi[j, :3, None])) for j, g in enumerate(which)]
        return np.concatenate(res)

    p = np.concatenate((kinks, theta[:, :3].ravel()))
    for tol in split_tols:
        sol = _solve(rhs, bc, x, Y, tol, p)
        p = sol.p
        out.append(Collocation(sol, bounds(p), 1.0, list(p[:m]), sign, tol, p[m:]))
        x, Y = sol.x, sol.y
    return out


# --------------------------------------------------------------------------------------------
# 3. DOP853 polish: multiple shooting, and single shooting from either end as a check
# --------------------------------------------------------------------------------------------
def _converged(T0, corr, params, rtol):
    """The polishes' acceptance rule: correction left below max(10 rtol, 1e-12) max(|T|, |w| L)."""
    return corr <= max(10.0 * rtol, 1.0e-12) * max(abs(params.wet_weight) * params.length, float(np.linalg.norm(T0)))


def multiple_shooting(params, D, current, T_nodes, rtol=SHOOTING_RTOL, segments=SHOOTING_SEGMENTS):
    """Multiple shooting with tests/relative_drag_reference.py's kink-restarting DOP853
    integrator (``_Shooter``) on ``segments`` equal segments of the cable.

    Unknowns: the tension T_k [N] at the start of each segment (``T_nodes(s)`` -> (3, n) gives
    the starting values at the arc lengths s). Conditions: T continuous at the inner segment
    boundaries, and the segments' spans (integrated from r = 0 each) add up to ``D`` = end -
    top. Jacobian: each segment's d(T_end, span)/dT_k by central differences (relative step
    JACOBIAN_FD_STEP) at ``rtol``, assembled and solved densely; chord-Newton steps until the
    correction is below the tolerance of :func:`_converged` (that last one applied and
    verified), at most POLISH_ITERATIONS. Each segment is 1/``segments`` of the cable, so its
    sensitivities stay moderate where single shooting's reach 1e7 m/N (case C).

    Returns (T(0), T(L) [N], miss [N and m, the residual's norm], correction [N], integrations).
    """
    L = float(params.length)
    zero = np.zeros(3)
    bounds = np.linspace(0.0, L, segments + 1)
    shooters = [_Shooter(params, D, bounds[k + 1] - bounds[k], current, zero, zero, rtol) for k in range(segments)]
    X = np.asarray(T_nodes(bounds[:-1]), float).T.copy()          # (segments, 3)
    scale = max(abs(params.wet_weight) * L, float(np.max(np.linalg.norm(X, axis=1))))

    def passes(X):
        return [np.asarray(sh.shoot(T), float) for sh, T in zip(shooters, X)]

    def residual(ys, X):
        return np.concatenate([ys[k][:3] - X[k + 1] for k in range(segments - 1)]
                              + [sum(y[3:] for y in ys) - np.asarray(D, float)])

    n = 3 * segments
    J = np.zeros((n, n))
    for k in range(segments):
        h = JACOBIAN_FD_STEP * max(float(np.linalg.norm(X[k])), 1e-6)
        for i in range(3):
            e = np.zeros(3)
            e[i] = h
            dy = (shooters[k].shoot(X[k] + e) - shooters[k].shoot(X[k] - e)) / (2.0 * h)
            if k < segments - 1:
                J[3 * k:3 * k + 3, 3 * k + i] = dy[:3]
            J[n - 3:, 3 * k + i] = dy[3:]
        if k < segments - 1:
            J[3 * k:3 * k + 3, 3 * k + 3:3 * k + 6] = -np.eye(3)
    ys = passes(X)
    R = residual(ys, X)
    err = float(np.linalg.norm(R))
    correction = math.inf
    for _ in range(POLISH_ITERATIONS):
        dX = -np.linalg.solve(J, R).reshape(segments, 3)
        correction = float(np.max(np.linalg.norm(dX, axis=1)))
        yn = passes(X + dX)
        Rn = residual(yn, X + dX)
        en = float(np.linalg.norm(Rn))
        grew = not en <= err
        if not grew:
            X, ys, R, err = X + dX, yn, Rn, en
        if grew or correction <= max(10.0 * rtol, 1.0e-12) * scale:
            break
    return X[0].copy(), ys[-1][:3].copy(), err, correction, sum(sh.integrations for sh in shooters)


def single_shooting(params, D, current, T0, rtol=SHOOTING_RTOL):
    """Single shooting over the span ``D`` (end - start) from T(0) ~ ``T0`` [N] with
    tests/relative_drag_reference.py's integrator and chord-Newton polish (``_Shooter``,
    ``_root``). Returns (T(0), T(L), miss [m], correction [N], integrations)."""
    L = float(params.length)
    zero = np.zeros(3)
    sh = _Shooter(params, D, L, current, zero, zero, rtol)
    T0s, yL, miss, corr = _root(sh, np.asarray(T0, float), abs(params.wet_weight) * L, coarse=False)
    if yL is None:
        return np.asarray(T0, float), np.full(3, np.nan), math.inf, math.inf, sh.integrations
    return np.asarray(T0s, float), np.asarray(yL[:3], float), miss, corr, sh.integrations


def folded_reference(params, top, end, current, segments=MOORDYN_SEGMENTS):
    """Reference (end_force, top_force, info) [N, NED] of the quasi-static cable in a uniform
    current, on the branch MoorDyn's dynamic relaxation settles on (see the module docstring):
    MoorDyn -> collocation at tol 1e-10 -> multiple shooting at rtol 1e-12 (the returned
    forces; the collocation's if that does not converge, ``info["source"]``).

    ``info`` (scaled differences |dF| / max(|F|, |w| L), worst end, against the returned
    forces): ``accuracy`` = the worst of ``collocation`` (tol 1e-10), ``rtol_1e-13`` (multiple
    shooting at rtol 1e-13) and ``single_top`` / ``single_end`` (single shooting from the top
    for the top force and from the vehicle end for the end force, where they converge); also
    ``collocation_1e-8``, ``single_correction`` (single shooting's correction left / |T|, worst
    end: how far it can confirm the forces where it does not converge), ``miss`` and
    ``correction`` [N] of the multiple shooting, ``integrations``, ``kinks`` [s],
    ``collocation_nodes``, ``collocation_residual``, ``min_tension`` [N], ``source``,
    ``moordyn_top_force``, ``moordyn_end_force``, ``moordyn_difference``, ``moordyn_shape``
    (largest node distance from the continuum shape / L), ``moordyn_t_sim`` [s],
    ``moordyn_segments``, and the times [s] ``time_moordyn``, ``time_collocation``,
    ``time_shooting``, ``time_checks``, ``time`` (all).
    """
    t_start = time.perf_counter()
    top = np.asarray(top, float)
    end = np.asarray(end, float)
    current = np.asarray(current, float)
    L = float(params.length)
    D = end - top

    md = moordyn_equilibrium(params, top, end, current, segments)
    t_md = time.perf_counter()

    sols = collocation(params, top, end, current, md["s"], np.vstack([md["T"].T, md["r"].T]))
    col = sols[-1]
    col_top, col_end = col.top_tension, -col.end_tension
    t_col = time.perf_counter()

    def tensions(s):
        return col.state(s)[:3]

    T0, TL, miss, corr, nint = multiple_shooting(params, D, current, tensions)
    ok = _converged(T0, corr, params, SHOOTING_RTOL)
    top_force, end_force = (T0, -TL) if ok else (col_top, col_end)
    t_sh = time.perf_counter()

    def worst(e, t):
        return max(scaled_error(e, end_force, params), scaled_error(t, top_force, params))

    # own accuracy: the other ways to the same forces
    figures = {}
    if ok:
        figures["collocation"] = worst(col_end, col_top)
    c0, cL, _, ccorr, _ = multiple_shooting(params, D, current, tensions, rtol=CHECK_RTOL)
    figures["rtol_1e-13"] = worst(-cL, c0) if _converged(c0, ccorr, params, CHECK_RTOL) else math.inf
    # single shooting: from the top (its start tension T(0) = top force) and on the mirrored
    # problem from the vehicle end (s' = L - s, T'(s') = -T(L - s'), span -D: T'(0) = end force)
    s_top = single_shooting(params, D, current, col_top)
    s_end = single_shooting(params, -D, current, col_end)
    single_correction = 0.0
    for key, sh, ref in (("single_top", s_top, top_force), ("single_end", s_end, end_force)):
        if _converged(sh[0], sh[3], params, SHOOTING_RTOL):
            figures[key] = scaled_error(sh[0], ref, params)
        single_correction = max(single_correction, sh[3] / max(float(np.linalg.norm(ref)), abs(params.wet_weight) * L))
    coarse = sols[-2]
    shape = col.state(md["s"])[3:].T
    info = dict(figures)
    info.update({
        "accuracy": max(figures.values()),
        "collocation_1e-8": worst(-coarse.end_tension, coarse.top_tension),
        "single_correction": single_correction,
        "miss": miss, "correction": corr, "integrations": nint, "kinks": col.kinks,
        "collocation_nodes": col.nodes, "collocation_residual": col.residual,
        "min_tension": col.min_tension, "source": "multiple shooting" if ok else "collocation",
        "moordyn_top_force": md["top_force"], "moordyn_end_force": md["end_force"],
        "moordyn_difference": worst(md["end_force"], md["top_force"]),
        "moordyn_shape": float(np.max(np.linalg.norm(md["r"] - shape, axis=1))) / L,
        "moordyn_t_sim": md["t_sim"], "moordyn_segments": md["segments"],
        "time_moordyn": t_md - t_start, "time_collocation": t_col - t_md, "time_shooting": t_sh - t_col,
        "time_checks": time.perf_counter() - t_sh,
    })
    info["time"] = time.perf_counter() - t_start
    return np.asarray(end_force, float) + 0.0, np.asarray(top_force, float) + 0.0, info   # (no -0.0)


def _main():
    import argparse
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu_src"))
    from tethersim.cores.cable import CableParams

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, default=MOORDYN_SEGMENTS, help="MoorDyn segments")
    parser.add_argument("cases", nargs="*", help="case names (default: all)")
    args = parser.parse_args()
    params = CableParams()

    def vec(v):
        return "(" + ", ".join(f"{x:.12g}" for x in v) + ")"

    print(f"Folded reference, CableParams() defaults, top at the origin, MoorDyn {args.segments} segments")
    rows = []
    for name, end, current in CASES:
        if args.cases and name not in args.cases:
            continue
        e, t, d = folded_reference(params, (0.0, 0.0, 0.0), end, current, args.segments)
        rows.append((name, d))
        print(f"{name}: end {vec(end)}  current {vec(current)}")
        print(f"   top force  {vec(t)} N")
        print(f"   end force  {vec(e)} N")
        print(f"   MoorDyn top {vec(d['moordyn_top_force'])} N  end {vec(d['moordyn_end_force'])} N  "
              f"(t_sim {d['moordyn_t_sim']:.0f} s)")
        print(f"   source {d['source']}, {d['collocation_nodes']} collocation nodes (residual "
              f"{d['collocation_residual']:.1e}), min tension {d['min_tension']:.4g} N, {d['integrations']} "
              f"integrations, split at s = {[round(k, 3) for k in d['kinks']]}", flush=True)
    print()
    print("Scaled differences |dF| / max(|F|, |w| L) from the returned forces, worst end (accuracy = the worst of")
    print("bvp1e-10, ms1e-13, ss_top, ss_end); bvp1e-8 for comparison; ss_corr: single shooting's correction left;")
    print("MD diff: MoorDyn's forces; MD shape: its nodes' largest distance from the continuum shape / L; times [s]")
    print(f"{'case':<4} {'accuracy':>8} {'bvp1e-10':>8} {'ms1e-13':>8} {'ss_top':>8} {'ss_end':>8} {'bvp1e-8':>8} "
          f"{'ss_corr':>8} {'MD diff':>8} {'MD shape':>8} {'t_MD':>5} {'t_bvp':>5} {'t_ms':>5} {'t_chk':>5} "
          f"{'total':>5}")
    for name, d in rows:
        print(f"{name:<4} {d['accuracy']:8.1e} {d.get('collocation', math.nan):8.1e} {d['rtol_1e-13']:8.1e} "
              f"{d.get('single_top', math.nan):8.1e} {d.get('single_end', math.nan):8.1e} "
              f"{d['collocation_1e-8']:8.1e} {d['single_correction']:8.1e} {d['moordyn_difference']:8.1e} "
              f"{d['moordyn_shape']:8.1e} {d['time_moordyn']:5.1f} {d['time_collocation']:5.1f} "
              f"{d['time_shooting']:5.1f} {d['time_checks']:5.1f} {d['time']:5.1f}")


if __name__ == "__main__":
    _main()
