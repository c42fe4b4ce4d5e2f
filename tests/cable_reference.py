"""Independent reference solutions for the cable tests and the benchmark.

* :func:`moorpy_forces` maps a tethersim case onto MoorPy's ``catenary()`` (an independent
  implementation of the elastic catenary after Jonkman's FAST v7, PyPI ``moorpy``).
* :func:`reference_shooting` solves the same boundary value problem with scipy only: adaptive
  Dormand-Prince 8(5,3) integration (``solve_ivp(method="DOP853")``, rtol 1e-12) and MINPACK's
  hybrid Powell root finder (``scipy.optimize.root(method="hybr")``). It shares the equations
  with tethersim.cores.cable but none of its code (no fixed steps, no closed-form segments).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

#: Distance [m] from MoorPy's end A down to its seabed, negative = "no contact". Far below any
#: cable in the tests (at most a few hundred metres long), so MoorPy never lays line on it.
MOORPY_NO_SEABED_CB = -1.0e6
#: MoorPy's Tol is an absolute displacement error [m]; 1e-10 m makes its error negligible
#: against the 1e-6 relative comparison (its default 1e-6 m is used in the benchmark).
MOORPY_TIGHT_TOL = 1.0e-10
#: Relative step tolerance of the reference root finder (the adaptive integration is smooth only
#: to about its rtol, so a tighter value just stalls), and the largest accepted miss / L.
REFERENCE_XTOL = 1.0e-11
REFERENCE_MAX_MISS = 1.0e-10


def moorpy_forces(top, end, params, length=None, tol=MOORPY_TIGHT_TOL):
    """Forces of MoorPy's ``catenary()`` for a no-current tethersim case, mapped to NED.

    Mapping (MoorPy works in the vertical plane of the line, z up, end A to end B):
        end A = vehicle end, end B = top end,
        XF [m] = horizontal distance |(top - end)_xy|,  e_h = (top - end)_xy / XF (NED),
        ZF [m] = rise from A to B, positive up = end_z - top_z (NED z is down),
        W  [N/m] = wet_weight (positive sinks, as in tethersim), EA [N] = EA (MoorPy needs > 0),
        CB = MOORPY_NO_SEABED_CB: no seabed contact.
    MoorPy returns (FxA, FzA, FxB, FzB): forces ON the ends, horizontal positive from A to B,
    vertical positive up. Hence force on the vehicle (NED) = FxA e_h - FzA e_z and force on the
    top = FxB e_h - FzB e_z. A vertical span (XF = 0) gives no e_h; its horizontal force is zero.
    Returns (end_force, top_force) [N, NED].
    """
    from moorpy.Catenary import catenary

    top = np.asarray(top, float)
    end = np.asarray(end, float)
    L = params.length if length is None else length
    dxy = (top - end)[:2]
    XF = float(np.hypot(*dxy))
    ZF = float(end[2] - top[2])
    eh = np.array([dxy[0] / XF, dxy[1] / XF, 0.0]) if XF > 0.0 else np.zeros(3)
    ez = np.array([0.0, 0.0, 1.0])
    FxA, FzA, FxB, FzB, _ = catenary(XF, ZF, L, params.EA, params.wet_weight, CB=MOORPY_NO_SEABED_CB, Tol=tol)
    return float(FxA) * eh - float(FzA) * ez, float(FxB) * eh - float(FzB) * ez


def _load(T, V, w, cn, ct):
    t = T / np.linalg.norm(T)
    vt = float(V @ t)
    Vn = V - vt * t
    return w * np.array([0.0, 0.0, 1.0]) + cn * np.linalg.norm(Vn) * Vn + ct * abs(vt) * vt * t


def reference_shooting(params, top, end, current, T0_guess, length=None, rtol=1.0e-12):
    """Reference (end_force, top_force) [N, NED] with scipy's DOP853 and hybrid Powell root.

    Same equations as tethersim.cores.cable (dT/ds = -f(T/|T|), dr/ds = (1 + |T|/EA) T/|T|, s from the
    top). ``T0_guess`` [N] is the starting point of the root finder.
    """
    top = np.asarray(top, float)
    end = np.asarray(end, float)
    V = np.asarray(current, float)
    L = params.length if length is None else length
    w = params.wet_weight
    cn = 0.5 * params.rho_water * params.diameter * params.cd_normal
    ct = 0.5 * params.rho_water * math.pi * params.diameter * params.cd_tangential
    iEA = 0.0 if params.EA == 0 else 1.0 / params.EA

    def rhs(_s, y):
        T = y[:3]
        n = np.linalg.norm(T)
        return np.concatenate((-_load(T, V, w, cn, ct), (1.0 / n + iEA) * T))

    def shoot(T0):
        sol = solve_ivp(rhs, (0.0, L), np.concatenate((T0, np.zeros(3))), method="DOP853",
                        rtol=rtol, atol=rtol * 1e-3)
        return sol.y[:, -1]

    scale = max(float(np.linalg.norm(T0_guess)), 1e-3)
    res = root(lambda x: shoot(x * scale)[3:] - (end - top), np.asarray(T0_guess, float) / scale,
               method="hybr", options={"xtol": REFERENCE_XTOL})
    miss = float(np.linalg.norm(res.fun))
    if miss > REFERENCE_MAX_MISS * L:
        raise RuntimeError(f"reference root finder failed ({res.message}); miss {miss} m")
    y = shoot(res.x * scale)
    return -y[:3], res.x * scale


#: MoorDyn run settings for the steady-state comparison: internal time step [s] (explicit RK2;
#: 1 ms already diverges for the default EA = 1e5 N on 1.5 m segments), coupling step [s],
#: number of segments, longest run [s], and the convergence test: relative change of the end
#: forces over STEADY_WINDOW [s] below STEADY_REL_CHANGE.
MOORDYN_DTM = 0.0005
MOORDYN_COUPLING_STEP = 1.0
MOORDYN_SEGMENTS = 40
MOORDYN_TMAX = 1500.0
MOORDYN_STEADY_WINDOW = 50.0
MOORDYN_STEADY_REL_CHANGE = 1.0e-4
#: Depth [m, positive down] of the top end in the MoorDyn model (MoorDyn's z = 0 is the free
#: surface; the uniform-current problem does not depend on where the cable sits).
MOORDYN_TOP_DEPTH = 5.0


def _ned_to_moordyn(v):
    """NED -> MoorDyn's earth frame (z up): a 180 degree rotation about x, (x, y, z) -> (x, -y, -z)."""
    return [float(v[0]), -float(v[1]), -float(v[2])]


def moordyn_input(params, A, B, segments=MOORDYN_SEGMENTS, dtm=MOORDYN_DTM, EA=None, source="tests/cable_reference.py"):
    """MoorDyn v2 input file text: one line between two coupled points, A (the top) and B, uniform current
    from current_profile.txt (``Currents 1``); ``EA`` [N] overrides params.EA (MoorDyn has no inextensible
    line); ``source`` names the file that generated it (in its title line)."""
    g = 9.81
    # MoorDyn takes the mass per length in air and subtracts buoyancy rho g pi d^2/4 itself.
    mass = params.wet_weight / g + params.rho_water * math.pi * params.diameter ** 2 / 4.0
    EA = params.EA if EA is None else EA
    return f"""--------------------- MoorDyn Input File ------------------------------------
tethersim reference case (generated by {source})
---------------------- LINE TYPES -----------------------------------------------------
TypeName  Diam  Mass/m  EA  BA/-zeta  EI  Cd  Ca  CdAx  CaAx
(name)  (m)  (kg/m)  (N)  (N-s/-)  (N-m^2)  (-)  (-)  (-)  (-)
tether  {params.diameter!r}  {mass!r}  {EA!r}  -0.8  0.0  {params.cd_normal!r}  1.0  {params.cd_tangential!r}  0.0
---------------------- POINTS ---------------------------------------------------------
ID  Attachment  X  Y  Z  Mass  Volume  CdA  Ca
(#)  (word/ID)  (m)  (m)  (m)  (kg)  (m^3)  (m^2)  (-)
1  Coupled  {A[0]!r}  {A[1]!r}  {A[2]!r}  0  0  0  0
2  Coupled  {B[0]!r}  {B[1]!r}  {B[2]!r}  0  0  0  0
---------------------- LINES ----------------------------------------------------------
ID  LineType  AttachA  AttachB  UnstrLen  NumSegs  LineOutputs
(#)  (name)  (ID)  (ID)  (m)  (-)  (-)
1  tether  1  2  {params.length!r}  {segments}  -
---------------------- OPTIONS --------------------------------------------------------
0  writeLog
{dtm!r}  dtM
{g!r}  g
{params.rho_water!r}  rho
5000.0  WtrDpth
1  Currents
1  disableOutput
1  disableOutTime
------------------------- need this line ----------------------------------------------
"""


def moordyn_forces(params, top, end, current, workdir):
    """Steady-state (top_force, end_force) [N, NED] of MoorDyn (PyPI ``moordyn``, lumped mass).

    Both ends are MoorDyn "Coupled" points held at the given positions; ``MoorDyn_Step``
    returns the forces of the line on them. The uniform current goes through MoorDyn's steady
    current profile (``Currents 1``, ``current_profile.txt`` next to the input file). The run
    continues until the forces change by less than MOORDYN_STEADY_REL_CHANGE over
    MOORDYN_STEADY_WINDOW seconds. ``workdir`` (a pathlib.Path) receives the input files.
    """
    import moordyn

    A = _ned_to_moordyn(top)
    B = _ned_to_moordyn(end)
    A[2] -= MOORDYN_TOP_DEPTH
    B[2] -= MOORDYN_TOP_DEPTH
    c = _ned_to_moordyn(current)
    (workdir / "current_profile.txt").write_text(
        "--- MoorDyn steady currents (uniform) ---\ngenerated by tests/cable_reference.py\n"
        "z (m), ux (m/s), uy (m/s), uz (m/s)\n"
        f"-6000.0 {c[0]!r} {c[1]!r} {c[2]!r}\n0.0 {c[0]!r} {c[1]!r} {c[2]!r}\n")
    path = workdir / "line.txt"
    path.write_text(moordyn_input(params, A, B))
    system = moordyn.Create(str(path))
    x, v = A + B, [0.0] * 6
    moordyn.Init(system, x, v)
    t, history = 0.0, []
    window = int(round(MOORDYN_STEADY_WINDOW / MOORDYN_COUPLING_STEP))
    try:
        while t < MOORDYN_TMAX:
            f = np.array(moordyn.Step(system, x, v, t, MOORDYN_COUPLING_STEP), float)
            t += MOORDYN_COUPLING_STEP
            history.append(f)
            if len(history) > window:
                old = history[-1 - window]
                if np.linalg.norm(f - old) <= MOORDYN_STEADY_REL_CHANGE * np.linalg.norm(f):
                    break
        else:
            raise RuntimeError(f"MoorDyn did not reach a steady state in {MOORDYN_TMAX} s")
    finally:
        moordyn.Close(system)
    f = history[-1]
    return np.array(_ned_to_moordyn(f[:3])), np.array(_ned_to_moordyn(f[3:]))
