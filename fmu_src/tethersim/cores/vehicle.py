"""6-DOF underwater vehicle core: Fossen's equations of relative motion, integrated with classical RK4.

Self-contained (standard library + numpy only; no FMI, no other tethersim module), so the FMU build can
bundle it as a single file under a project-unique module name.

Frames and units (design.md section 1): SI, angles in rad. Earth frame {n} NED (z down), body frame {b}
x forward / y starboard / z down, Euler angles zyx.

    eta = [x, y, z, phi, theta, psi]      position in {n} [m], Euler angles [rad]
    nu  = [u, v, w, p, q, r]              body-frame linear [m/s] and angular [rad/s] velocity

Model (Fossen 2021, Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed., Wiley; section
numbers refer to that edition):

    eta_dot = J(eta) nu                                                   (kinematics, ch. 2)
    M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau + tau_cable    (relative motion, ch. 10)
    nu_r = nu - nu_c,   nu_c = [R(Theta)^T v_c ; 0 0 0]                    (constant irrotational current)

    M = M_RB + M_A           M_RB about the body origin CO with the CG at r_g (ch. 3), M_A = diag(A) with the
                             added masses A >= 0 entered POSITIVE (A_u = -X_udot, ...; ch. 6)
    C = C_RB + C_A           C_RB in the parametrisation independent of the linear velocity (ch. 3), which is
                             the condition under which M_RB nu_dot + C_RB(nu) nu = M_RB nu_r_dot + C_RB(nu_r) nu_r
                             (ch. 10), so the rigid-body terms may be written in nu_r. C_A as in ch. 6.
    D(nu_r) = diag(D_l) + diag(D_q) |nu_r|                   linear + quadratic damping, coefficients >= 0
    g(eta)  = -[ (W - B) k ; (W r_g - B r_b) x k ],  k = R^T e_z = [-s(theta), c(theta)s(phi), c(theta)c(phi)]
              (W = m g, B = rho g V; equal to Fossen's eq. for g(eta) in ch. 4, written with vectors)
    tau_cable = [ R^T F^n ; r_t x (R^T F^n) ]                F^n = force of the cable ON the vehicle, NED

Stiffness-aware coupling (CableLinearisation): instead of a force held over the communication step, F^n may
be given with its derivatives, F^n(p_t, v_t) = F + K (p_t - p_ref) + C (v_t - v_ref), evaluated at every RK4
stage's tether point p_t = p + R r_t and velocity v_t = R (v + omega x r_t), plus the change of K along the
references' path, from the secant of this and the last step's K (SECANT_MIN_MOVE), and its curvature from
the last three steps' K on a nearly straight path (SECANT_STRAIGHT_COS); the sub-step is then shortened to
what K and C demand (COUPLING_RATE_DT).

State. The integrated state is x = [eta, nu] (absolute nu, as the contract and the FMU outputs need). Its
derivative follows from the relative equations because v_c is constant in {n}:

    d/dt nu_c = [ R_dot^T v_c ; 0 ] = [ (R S(omega))^T v_c ; 0 ] = [ -omega x nu_c1 ; 0 ]
    =>  nu_dot = nu_r_dot - [ omega x (R^T v_c) ; 0 ]

(R_dot = R S(omega), Fossen 2021 ch. 2; the same relation underlies the rigid-body property of the relative
equations above.) Integrating nu_r instead and forgetting this term is the usual mistake: nu_r_dot != nu_dot as
soon as the vehicle turns in a current.

Attitude. Euler angles zyx are integrated directly (not quaternions): the contract's state and FMU variables
are Euler angles, the paper and Fossen's ROV models use them, and a metacentrically stable hovering ROV stays
far from the pitch singularity. Near it the kinematics T(Theta) blow up (1/cos(theta)); instead of a NaN the
core raises AttitudeSingularityError once |theta| exceeds PITCH_LIMIT. phi and psi are not wrapped (continuous
outputs).

Speed. The public book-form functions (rotation_matrix, J, mass_matrix, coriolis_*, damping_matrix,
restoring_forces, cable_wrench) build numpy matrices and are what the tests check invariants on. The right-hand
side used for integration (_xdot) is the same model fused into pure-Python float arithmetic on the twelve state
components with M^-1 precomputed once per parameter set; a test checks that both agree to round-off.
The RK4 sub-steps of Vehicle.step can run in a C port of _xdot and rk4_integrate, ``vehicle_kernel.c``,
compiled beside this file as ``tethersim_vehicle_kernel.so`` (and into the FMU); its results are bitwise
those of the Python path, which stays the reference and the fallback (``KERNEL`` is the loaded library or
None, ``KERNEL_STATUS`` says why; TETHERSIM_VEHICLE_KERNEL=0 disables it).
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

__all__ = [
    "VehicleError",
    "VehicleParameterError",
    "AttitudeSingularityError",
    "VehicleParams",
    "PARAMETER_SOURCES",
    "ETA",
    "NU",
    "PITCH_LIMIT",
    "DEFAULT_SUB_STEP",
    "rotation_matrix",
    "euler_rate_matrix",
    "J",
    "skew",
    "rigid_body_mass_matrix",
    "added_mass_matrix",
    "mass_matrix",
    "coriolis_rigid_body",
    "coriolis_added_mass",
    "damping_matrix",
    "restoring_forces",
    "cable_wrench",
    "CableLinearisation",
    "COUPLING_RATE_DT",
    "state_derivative",
    "rk4_integrate",
    "sub_step_sizes",
    "Vehicle",
]


# --------------------------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------------------------
class VehicleError(Exception):
    """Base of all vehicle-core errors."""


class VehicleParameterError(VehicleError, ValueError):
    """A bad, non-physical or non-finite parameter, initial state or input (message names it and its range)."""


class AttitudeSingularityError(VehicleError):
    """|theta| came too close to 90 deg, where the zyx Euler-angle kinematics are singular."""


# --------------------------------------------------------------------------------------------------------------
# Constants
# --------------------------------------------------------------------------------------------------------------
ETA = slice(0, 6)  # x[ETA] = [x, y, z, phi, theta, psi]
NU = slice(6, 12)  # x[NU]  = [u, v, w, p, q, r]

#: Largest |theta| [rad] the Euler-angle kinematics accept. At 89 deg 1/cos(theta) = 57, still accurate in
#: double precision; beyond it T(Theta) grows without bound. A hovering ROV never comes near it.
PITCH_LIMIT = math.radians(89.0)

#: Default internal RK4 sub-step [s]: one sub-step per 0.05 s communication step. Step-size study
#: (benchmarks/bench_vehicle.py, README): after 60 s of a manoeuvre with every term active the position is within
#: 6e-7 m (moderate, u ~ 0.4 m/s) and 1.2e-5 m (aggressive, u ~ 0.9 m/s, r ~ 1.5 rad/s) of DOP853 at rtol 1e-12,
#: far below the error of holding the cable force over a communication step; one 0.05 s step costs ~0.035 ms.
DEFAULT_SUB_STEP = 0.05

# Relative tolerance for "the interval is an integer number of sub-steps" (h / sub_step = 5.000000000000001).
_SUB_STEP_COUNT_RTOL = 1e-9

#: With a linearised cable force (CableLinearisation) the RK4 sub-step is shortened so that
#: omega dt <= this and c dt <= this, where omega^2 = |C_p| |K| and c = |C_p| |C| bound the rates the
#: cable's stiffness K and damping C give the tether point (C_p its mobility, see _Model.mobility). RK4's
#: amplitude and phase errors per sub-step are then below 1e-4 (stability would allow 2.8): a taut 60 m
#: cable of EA = 1e5 N (K ~ 1.7e3 N/m) on the BlueROV2 shortens 0.05 s to about 0.028 s.
COUPLING_RATE_DT = 0.5

#: The secant term of the coupling (CableLinearisation.secant) is taken only when the reference moved by
#: more than this [m] since the last step: over shorter moves the difference of the two stiffnesses is
#: the finite differences' noise, not the stiffness's change. Why a secant: where the tether runs out the
#: stiffness rises tenfold within a few steps, and the linear model's error is the change of K over the
#: step; with the secant the snap's peak error is third order in h (benchmarks/bench_snap.py).
SECANT_MIN_MOVE = 1.0e-6
#: ... and its curvature from the last three references only where the path is nearly straight: the cosine of
#: the angle between the last two moves above this. Through a turn (a hovering vehicle's tether point going back
#: and forth) the three stiffnesses do not lie on one line of the path and the secant alone is taken. With the
#: curvature the snap's peak error falls further (h = 0.2 s, Jacobi: +3.4 % -> +1.1 %; benchmarks/bench_snap.py).
SECANT_STRAIGHT_COS = 0.9

#: Optional compiled RK4 step (see the module docstring): file name beside this module, the ABI version it
#: must report (bumped with every change of _xdot or rk4_integrate, in vehicle_kernel.c too), and the
#: environment variable that disables it when set to "0".
KERNEL_FILENAME = "tethersim_vehicle_kernel.so"
KERNEL_ABI = 2
KERNEL_ENVIRONMENT_VARIABLE = "TETHERSIM_VEHICLE_KERNEL"


# --------------------------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------------------------
# Sources of the defaults (BlueROV2 Heavy). von Benzon et al. 2022 = M. von Benzon, F. F. Sorensen, E. Uth,
# J. Jouffroy, J. Liniger, S. Pedersen, "An Open-Source Benchmark Simulator: Control of a BlueROV2 Underwater
# Robot", J. Mar. Sci. Eng. 2022, 10(12), 1898, doi:10.3390/jmse10121898. The numbers are those of its Table A1
# (BlueROV2 Heavy), read from public transcriptions because the paper's full text was not at hand: github
# ViktorNfa/bluerov2_dynamics, file BlueROV2.py ("from the paper's Table A1"), github AndreasKing-Goks/0_THESIS,
# file RESULTS/Util/BlueROV2_param.m (cites the paper as [9], gives more digits), and two MATLAB scripts found
# without their repository ("BlueROV2 Heavy Configuration Specifications"; BlueROV2ModelParameters.m, "Parameters
# from BlueROV2 paper Table A1"). They agree on every number used here except where noted below.
_T = "von Benzon et al. 2022, Table A1 (BlueROV2 Heavy)"
PARAMETER_SOURCES: dict[str, str] = {
    "mass": _T + ": m = 13.5 kg, plus 0.18 kg of trim ballast for sea water (below: rho_water), which leaves the "
    "vehicle 0.54 N (55 g) buoyant, the slightly positive trim Blue Robotics recommends so that a vehicle without "
    "power floats up",
    "Ixx": _T + ": Ix = 0.26 kg m2 (taken about the CG, which Table A1 puts at the origin)",
    "Iyy": _T + ": Iy = 0.23 kg m2",
    "Izz": _T + ": Iz = 0.37 kg m2",
    "Ixy": _T + " lists no products of inertia: 0",
    "Ixz": _T + " lists no products of inertia: 0",
    "Iyz": _T + " lists no products of inertia: 0",
    "xg": _T + ": r_g = (0, 0, 0) m",
    "yg": _T + ": r_g = (0, 0, 0) m",
    "zg": _T + ": r_g = (0, 0, 0) m",
    "xb": _T + ": r_b = (0, 0, -0.01) m (CB 1 cm above the CG)",
    "yb": _T + ": r_b = (0, 0, -0.01) m",
    "zb": _T + ": r_b = (0, 0, -0.01) m",
    "volume": _T + ": displaced volume V = 0.0134 m3",
    "rho_water": "NOT from the paper's table as transcribed (the transcriptions use 1000 kg/m3, fresh water, the "
    "test tank): 1025 kg/m3 sea water, the same value as the cable core's rho_water, so that vehicle and cable of "
    "one system see one ocean. The mass of Table A1 would make the vehicle 2.3 N buoyant in it (in the table's fresh "
    "water 1.0 N heavy); the trim ballast in mass brings that to B - W = +0.54 N",
    "gravity": _T + ": g = 9.82 m/s2",
    "added_mass_u": _T + ": X_udot = 6.36 kg (entered positive: M_A = diag(+A))",
    "added_mass_v": _T + ": Y_vdot = 7.12 kg",
    "added_mass_w": _T + ": Z_wdot = 18.68 kg",
    "added_mass_p": _T + ": K_pdot = 0.189 kg m2 (three transcriptions; the one with more digits has 0.1858)",
    "added_mass_q": _T + ": M_qdot = 0.135 kg m2",
    "added_mass_r": _T + ": N_rdot = 0.222 kg m2",
    "damping_linear_u": _T + ": X_u = 13.7 N s/m",
    "damping_linear_v": _T + ": Y_v = 0 N s/m",
    "damping_linear_w": _T + ": Z_w = 33.0 N s/m",
    "damping_linear_p": _T + ": K_p = 0 N m s/rad",
    "damping_linear_q": _T + ": M_q = 0.8 N m s/rad",
    "damping_linear_r": _T + ": N_r = 0 N m s/rad",
    "damping_quadratic_u": _T + ": X_u|u| = 141.0 N s2/m2",
    "damping_quadratic_v": _T + ": Y_v|v| = 217.0 N s2/m2",
    "damping_quadratic_w": _T + ": Z_w|w| = 190.0 N s2/m2",
    "damping_quadratic_p": _T + ": K_p|p| = 1.19 N m s2/rad2",
    "damping_quadratic_q": _T + ": M_q|q| = 0.47 N m s2/rad2",
    "damping_quadratic_r": _T + ": N_r|r| = 1.5 N m s2/rad2 (three transcriptions; one has 1.15)",
    "tether_point_x": "NOT from the paper: tether point on the frame, aft (x = -0.20 m of a 0.457 m long frame) on "
    "the centre line, where the BlueROV2's tether leaves the aft end cap and is tied to the frame; frame size "
    "from Blue Robotics' BlueROV2 Heavy specification table (457 x 575 x 254 mm)",
    "tether_point_y": "NOT from the paper: on the centre line (y = 0), so a pull straight aft gives no yaw moment",
    "tether_point_z": "NOT from the paper: near the top of the frame (z = -0.10 m of a 0.254 m high frame), above "
    "CG and CB, where the tether's strain relief sits",
}


def _is_real(value: object) -> bool:
    return isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, (bool, np.bool_))


@dataclass(frozen=True)
class VehicleParams:
    """Vehicle parameters (all scalars; the field names are the FMU parameter names). Defaults: BlueROV2 Heavy,
    von Benzon et al. 2022 Table A1, each with its source in PARAMETER_SOURCES.

    mass [kg]; Ixx Iyy Izz Ixy Ixz Iyz [kg m2] inertia about the CG, I_g = [[Ixx, -Ixy, -Ixz], [-Ixy, Iyy, -Iyz],
    [-Ixz, -Iyz, Izz]] (products of inertia Ixy = int x y dm, Fossen 2021 ch. 3); xg yg zg / xb yb zb [m] CG / CB
    in {b} relative to the body origin CO; volume [m3] displaced volume; rho_water [kg/m3]; gravity [m/s2];
    added_mass_u..r [kg, kg m2] POSITIVE diagonal of M_A (= -X_udot ...); damping_linear_u..r [N s/m, N m s/rad]
    and damping_quadratic_u..r [N s2/m2, N m s2/rad2] >= 0 (force -(D_l + D_q |nu_r|) nu_r); tether_point_x..z [m]
    tether point r_t in {b}.
    """

    mass: float = 13.68
    Ixx: float = 0.26
    Iyy: float = 0.23
    Izz: float = 0.37
    Ixy: float = 0.0
    Ixz: float = 0.0
    Iyz: float = 0.0
    xg: float = 0.0
    yg: float = 0.0
    zg: float = 0.0
    xb: float = 0.0
    yb: float = 0.0
    zb: float = -0.01
    volume: float = 0.0134
    rho_water: float = 1025.0
    gravity: float = 9.82
    added_mass_u: float = 6.36
    added_mass_v: float = 7.12
    added_mass_w: float = 18.68
    added_mass_p: float = 0.189
    added_mass_q: float = 0.135
    added_mass_r: float = 0.222
    damping_linear_u: float = 13.7
    damping_linear_v: float = 0.0
    damping_linear_w: float = 33.0
    damping_linear_p: float = 0.0
    damping_linear_q: float = 0.8
    damping_linear_r: float = 0.0
    damping_quadratic_u: float = 141.0
    damping_quadratic_v: float = 217.0
    damping_quadratic_w: float = 190.0
    damping_quadratic_p: float = 1.19
    damping_quadratic_q: float = 0.47
    damping_quadratic_r: float = 1.5
    tether_point_x: float = -0.20
    tether_point_y: float = 0.0
    tether_point_z: float = -0.10

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not _is_real(value) or not math.isfinite(value):
                raise VehicleParameterError(f"{f.name} = {value!r}: must be a finite real number")
            object.__setattr__(self, f.name, float(value))  # one type inside: 13 and 13.0 are the same set
        positive = {"mass": "kg", "Ixx": "kg m2", "Iyy": "kg m2", "Izz": "kg m2", "rho_water": "kg/m3",
                    "gravity": "m/s2"}
        for name, unit in positive.items():
            if not getattr(self, name) > 0.0:
                raise VehicleParameterError(f"{name} = {getattr(self, name)!r} {unit}: allowed range is > 0")
        if not self.volume >= 0.0:
            raise VehicleParameterError(f"volume = {self.volume!r} m3: allowed range is >= 0")
        for dof in "uvwpqr":
            name = "added_mass_" + dof
            if not getattr(self, name) >= 0.0:
                raise VehicleParameterError(
                    f"{name} = {getattr(self, name)!r}: allowed range is >= 0 (added mass is entered positive, "
                    f"A = -X_udot in Fossen's notation; a negative value would subtract it from the rigid-body mass)")
            for kind in ("linear", "quadratic"):
                name = f"damping_{kind}_{dof}"
                if not getattr(self, name) >= 0.0:
                    raise VehicleParameterError(
                        f"{name} = {getattr(self, name)!r}: allowed range is >= 0 (damping is entered positive; "
                        f"the force is -(D_l + D_q |nu_r|) nu_r)")
        # Inertia about the CG: symmetric positive definite AND the principal moments obey the triangle
        # inequality (I1 <= I2 + I3), else no mass distribution has this tensor.
        eig = np.linalg.eigvalsh(self.inertia_cg())
        if not eig[0] > 0.0:
            raise VehicleParameterError(
                f"inertia tensor (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) = {self._inertia_fields()}: must be positive "
                f"definite, principal moments are {eig.tolist()} kg m2")
        if eig[2] > (eig[0] + eig[1]) * (1.0 + 1e-12):
            raise VehicleParameterError(
                f"inertia tensor (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) = {self._inertia_fields()}: principal moments "
                f"{eig.tolist()} kg m2 violate the triangle inequality I_max <= I_1 + I_2 (not a physical body)")
        # M = M_RB + M_A is then symmetric positive definite; checked once more here because everything
        # downstream (M^-1, energy) relies on it.
        try:
            np.linalg.cholesky(mass_matrix(self))
        except np.linalg.LinAlgError:  # pragma: no cover - implied by the checks above
            raise VehicleParameterError("mass matrix M = M_RB + M_A is not positive definite") from None

    def _inertia_fields(self) -> tuple[float, ...]:
        return (self.Ixx, self.Iyy, self.Izz, self.Ixy, self.Ixz, self.Iyz)

    def inertia_cg(self) -> np.ndarray:
        """(3, 3) inertia tensor about the CG [kg m2]."""
        return np.array([[self.Ixx, -self.Ixy, -self.Ixz],
                         [-self.Ixy, self.Iyy, -self.Iyz],
                         [-self.Ixz, -self.Iyz, self.Izz]])

    @property
    def r_g(self) -> np.ndarray:
        """(3,) CG in {b} [m]."""
        return np.array([self.xg, self.yg, self.zg])

    @property
    def r_b(self) -> np.ndarray:
        """(3,) CB in {b} [m]."""
        return np.array([self.xb, self.yb, self.zb])

    @property
    def r_t(self) -> np.ndarray:
        """(3,) tether point in {b} [m]."""
        return np.array([self.tether_point_x, self.tether_point_y, self.tether_point_z])

    @property
    def weight(self) -> float:
        """W = m g [N]."""
        return self.mass * self.gravity

    @property
    def buoyancy(self) -> float:
        """B = rho g V [N]."""
        return self.rho_water * self.gravity * self.volume

    def flat(self) -> dict[str, float]:
        """{name: value} of all scalar parameters (the FMU parameter names)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_flat(cls, values: Mapping[str, float]) -> "VehicleParams":
        """Parameters from a {name: value} mapping; names not given keep their defaults. Keys starting with '_'
        are comments and ignored; any other unknown name raises VehicleParameterError."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(k for k in values if k not in names and not str(k).startswith("_"))
        if unknown:
            raise VehicleParameterError(f"unknown vehicle parameter(s) {unknown}; known: {sorted(names)}")
        return cls(**{k: v for k, v in values.items() if k in names})

    @classmethod
    def from_file(cls, path) -> "VehicleParams":
        """Parameters from a JSON object of flat names (as written by to_file)."""
        with open(path, encoding="utf-8") as fh:
            try:
                data = json.load(fh)
            except json.JSONDecodeError as exc:
                raise VehicleParameterError(f"{path}: not valid JSON ({exc})") from None
        if not isinstance(data, dict):
            raise VehicleParameterError(f"{path}: expected a JSON object of parameter names, got {type(data).__name__}")
        return cls.from_flat(data)

    def to_file(self, path, comments: Mapping[str, str] | None = None) -> None:
        """Write the flat parameters as a JSON object; `comments` (e.g. PARAMETER_SOURCES) go under '_sources'."""
        data: dict[str, object] = dict(self.flat())
        if comments:
            data["_sources"] = dict(comments)
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2)
            fh.write("\n")


# --------------------------------------------------------------------------------------------------------------
# Book-form model (numpy matrices; Fossen 2021). Used by the tests and as the readable statement of the model.
# --------------------------------------------------------------------------------------------------------------
def skew(a: Sequence[float]) -> np.ndarray:
    """S(a) (3, 3) with S(a) b = a x b (Fossen 2021 ch. 2)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """R(Theta) (3, 3) from {b} to {n}, zyx convention: R = Rz(psi) Ry(theta) Rx(phi) (Fossen 2021 ch. 2)."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return np.array([
        [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
        [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
        [-sth, cth * sphi, cth * cphi],
    ])


def _check_pitch(theta: float) -> None:
    if not abs(theta) <= PITCH_LIMIT:
        raise AttitudeSingularityError(
            f"pitch theta = {math.degrees(theta):.4f} deg: |theta| exceeds PITCH_LIMIT = "
            f"{math.degrees(PITCH_LIMIT):.1f} deg; the zyx Euler-angle kinematics are singular at +-90 deg")


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """T(Theta) (3, 3) with Theta_dot = T(Theta) omega (Fossen 2021 ch. 2). Raises AttitudeSingularityError
    for |theta| > PITCH_LIMIT."""
    _check_pitch(theta)
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, tth = math.cos(theta), math.tan(theta)
    return np.array([[1.0, sphi * tth, cphi * tth], [0.0, cphi, -sphi], [0.0, sphi / cth, cphi / cth]])


def J(eta: Sequence[float]) -> np.ndarray:
    """J(eta) (6, 6) = blockdiag(R(Theta), T(Theta)), eta_dot = J(eta) nu (Fossen 2021 ch. 2)."""
    out = np.zeros((6, 6))
    out[:3, :3] = rotation_matrix(eta[3], eta[4], eta[5])
    out[3:, 3:] = euler_rate_matrix(eta[3], eta[4])
    return out


def rigid_body_mass_matrix(params: VehicleParams) -> np.ndarray:
    """M_RB (6, 6) about CO (Fossen 2021 ch. 3):

        M_RB = [ m I3       -m S(r_g) ]        I_b = I_g - m S(r_g)^2  (parallel-axis theorem)
               [ m S(r_g)    I_b      ]
    """
    m = params.mass
    s_rg = skew(params.r_g)
    out = np.zeros((6, 6))
    out[:3, :3] = m * np.eye(3)
    out[:3, 3:] = -m * s_rg
    out[3:, :3] = m * s_rg
    out[3:, 3:] = _inertia_origin(params)
    return out


def _inertia_origin(params: VehicleParams) -> np.ndarray:
    """I_b = I_g - m S(r_g)^2 = I_g + m (|r_g|^2 I3 - r_g r_g^T), the latter form exactly symmetric in floats."""
    r_g = params.r_g
    return params.inertia_cg() + params.mass * (float(r_g @ r_g) * np.eye(3) - np.outer(r_g, r_g))


def added_mass_matrix(params: VehicleParams) -> np.ndarray:
    """M_A (6, 6) = diag(A_u, A_v, A_w, A_p, A_q, A_r), A = -X_udot ... >= 0 (Fossen 2021 ch. 6)."""
    return np.diag([params.added_mass_u, params.added_mass_v, params.added_mass_w,
                    params.added_mass_p, params.added_mass_q, params.added_mass_r])


def mass_matrix(params: VehicleParams) -> np.ndarray:
    """M = M_RB + M_A (6, 6), symmetric positive definite."""
    return rigid_body_mass_matrix(params) + added_mass_matrix(params)


def coriolis_rigid_body(nu: Sequence[float], params: VehicleParams) -> np.ndarray:
    """C_RB(nu) (6, 6) in the linear-velocity-independent parametrisation (Fossen 2021 ch. 3):

        C_RB = [ m S(nu2)            -m S(nu2) S(r_g) ]
               [ m S(r_g) S(nu2)     -S(I_b nu2)      ]       nu2 = omega

    It depends on omega only, hence C_RB(nu) nu_c = ... cancels against M_RB d(nu_c)/dt and the rigid-body terms
    may be written in nu_r (Fossen 2021 ch. 10). nu^T C_RB(nu) nu = 0.
    """
    m = params.mass
    w = np.asarray(nu[3:6], dtype=float)
    s_w = skew(w)
    s_rg = skew(params.r_g)
    i_b = _inertia_origin(params)
    out = np.zeros((6, 6))
    out[:3, :3] = m * s_w
    out[:3, 3:] = -m * s_w @ s_rg
    out[3:, :3] = m * s_rg @ s_w
    out[3:, 3:] = -skew(i_b @ w)
    return out


def coriolis_added_mass(nu_r: Sequence[float], params: VehicleParams) -> np.ndarray:
    """C_A(nu_r) (6, 6) for M_A = [A11 A12; A21 A22] (Fossen 2021 ch. 6), skew-symmetric:

        C_A = [ 0                          -S(A11 nu1 + A12 nu2) ]
              [ -S(A11 nu1 + A12 nu2)      -S(A21 nu1 + A22 nu2) ]
    """
    m_a = added_mass_matrix(params)
    nu_r = np.asarray(nu_r, dtype=float)
    a1 = m_a[:3, :3] @ nu_r[:3] + m_a[:3, 3:] @ nu_r[3:]
    a2 = m_a[3:, :3] @ nu_r[:3] + m_a[3:, 3:] @ nu_r[3:]
    out = np.zeros((6, 6))
    out[:3, 3:] = -skew(a1)
    out[3:, :3] = -skew(a1)
    out[3:, 3:] = -skew(a2)
    return out


def damping_matrix(nu_r: Sequence[float], params: VehicleParams) -> np.ndarray:
    """D(nu_r) (6, 6) = diag(D_l) + diag(D_q) diag(|nu_r|), coefficients >= 0."""
    d_l = np.array([getattr(params, "damping_linear_" + d) for d in "uvwpqr"])
    d_q = np.array([getattr(params, "damping_quadratic_" + d) for d in "uvwpqr"])
    return np.diag(d_l + d_q * np.abs(np.asarray(nu_r, dtype=float)))


def restoring_forces(eta: Sequence[float], params: VehicleParams) -> np.ndarray:
    """g(eta) (6,) [N, N m], the restoring forces on the left-hand side (Fossen 2021 ch. 4):

        f_g = R^T [0, 0, W],  f_b = -R^T [0, 0, B],  g = -[ f_g + f_b ; r_g x f_g + r_b x f_b ]
    """
    r = rotation_matrix(eta[3], eta[4], eta[5])
    f_g = r.T @ np.array([0.0, 0.0, params.weight])
    f_b = -r.T @ np.array([0.0, 0.0, params.buoyancy])
    return -np.concatenate([f_g + f_b, np.cross(params.r_g, f_g) + np.cross(params.r_b, f_b)])


def cable_wrench(eta: Sequence[float], cable_force_ned: Sequence[float], r_t: Sequence[float]) -> np.ndarray:
    """tau_cable (6,) = [F^b ; r_t x F^b], F^b = R^T F^n: the cable force F^n [N] (NED, force ON the vehicle)
    acting at the tether point r_t [m] in {b}."""
    f_b = rotation_matrix(eta[3], eta[4], eta[5]).T @ np.asarray(cable_force_ned, dtype=float)
    return np.concatenate([f_b, np.cross(np.asarray(r_t, dtype=float), f_b)])


# --------------------------------------------------------------------------------------------------------------
# Fused right-hand side (pure Python floats)
# --------------------------------------------------------------------------------------------------------------
class _Model:
    """Everything the right-hand side needs, precomputed once per parameter set (incl. M^-1)."""

    __slots__ = ("m", "xg", "yg", "zg", "ib", "a", "dl", "dq", "w_minus_b", "gx", "gy", "gz", "rt", "minv",
                 "mobility", "kernel_model")

    def __init__(self, params: VehicleParams):
        self.m = params.mass
        self.xg, self.yg, self.zg = params.xg, params.yg, params.zg
        m_rb = rigid_body_mass_matrix(params)
        self.ib = tuple(float(v) for v in m_rb[3:, 3:].ravel())  # I_b about CO, row major
        self.a = (params.added_mass_u, params.added_mass_v, params.added_mass_w,
                  params.added_mass_p, params.added_mass_q, params.added_mass_r)
        self.dl = tuple(getattr(params, "damping_linear_" + d) for d in "uvwpqr")
        self.dq = tuple(getattr(params, "damping_quadratic_" + d) for d in "uvwpqr")
        w, b = params.weight, params.buoyancy
        self.w_minus_b = w - b
        self.gx, self.gy, self.gz = (w * params.xg - b * params.xb, w * params.yg - b * params.yb,
                                     w * params.zg - b * params.zb)
        self.rt = (params.tether_point_x, params.tether_point_y, params.tether_point_z)
        minv = np.linalg.inv(mass_matrix(params))
        self.minv = tuple(tuple(float(v) for v in row) for row in minv)
        # Mobility of the tether point [1/kg]: its acceleration per unit force applied there,
        # C_p = B^T M^-1 B with tau = B F^b, B = [I; S(r_t)] (the largest eigenvalue, for the step rule).
        b = np.vstack((np.eye(3), skew(self.rt)))
        self.mobility = float(np.linalg.norm(b.T @ minv @ b, 2))
        # the same numbers in the layout of vehicle_kernel.c's model array (M_*)
        self.kernel_model = _KernelModel(self.m, self.xg, self.yg, self.zg, *self.ib, *self.a, *self.dl, *self.dq,
                                         self.w_minus_b, self.gx, self.gy, self.gz, *self.rt,
                                         *(v for row in self.minv for v in row), PITCH_LIMIT)


#: ctypes types of the kernel's arguments (layouts of vehicle_kernel.c): the model, the inputs, the state.
_KernelModel = ctypes.c_double * 75
_KernelInputs = ctypes.c_double * 60
_KernelState = ctypes.c_double * 12
_NO_LINEARISATION = (0.0,) * 48


def _load_kernel(path: Path):
    """(the rk4 function or None, status text) for the kernel library at ``path``."""
    if os.environ.get(KERNEL_ENVIRONMENT_VARIABLE) == "0":
        return None, f"disabled by {KERNEL_ENVIRONMENT_VARIABLE}=0"
    if not path.is_file():
        return None, f"not built ({path.name} absent beside {Path(__file__).name})"
    try:
        library = ctypes.CDLL(str(path))  # by path: a library elsewhere can never stand in for it
        abi, rk4 = library.tethersim_vehicle_kernel_abi, library.tethersim_vehicle_rk4
    except (OSError, AttributeError) as exc:
        return None, f"unloadable ({path}): {exc}"
    abi.argtypes, abi.restype = (), ctypes.c_int
    if abi() != KERNEL_ABI:
        return None, f"ABI {abi()} of {path} differs from this module's KERNEL_ABI {KERNEL_ABI}: rebuild it"
    rk4.argtypes = (_KernelModel, _KernelInputs, ctypes.c_longlong, ctypes.c_double, ctypes.c_double, _KernelState)
    rk4.restype = ctypes.c_int
    return rk4, f"loaded from {path}"


_kernel_rk4, KERNEL_STATUS = _load_kernel(Path(__file__).resolve().with_name(KERNEL_FILENAME))
#: Path of the loaded kernel library, or None when the pure-Python integrator runs (KERNEL_STATUS: why).
KERNEL = Path(__file__).resolve().with_name(KERNEL_FILENAME) if _kernel_rk4 is not None else None


def _kernel_step(md: _Model, x, h: float, sub_step: float, tau, fn, vc, lin) -> list | None:
    """rk4_integrate of _xdot in the kernel: the new state, or None where the kernel is absent or a stage's
    pitch left the range (the Python path then runs and raises as it always did)."""
    if _kernel_rk4 is None:
        return None
    sizes = sub_step_sizes(h, sub_step)
    if lin is None:
        extra = _NO_LINEARISATION
    else:
        secant = (0.0,) * 13 if lin.secant is None else (1.0, *lin.secant[0], *lin.secant[1])
        curvature = (1.0, *lin.secant[2]) if lin.secant is not None and len(lin.secant) == 3 else (0.0,) * 10
        extra = (1.0, *lin.K, *lin.C, *lin.p_ref, *lin.v_ref, *secant, *curvature)
    state = _KernelState(*x)
    if _kernel_rk4(md.kernel_model, _KernelInputs(*tau, *fn, *vc, *extra), len(sizes), sub_step, sizes[-1], state):
        return None
    return state[:]


@functools.lru_cache(maxsize=64)
def _model(params: VehicleParams) -> _Model:
    return _Model(params)


def _xdot(md: _Model, x, tau, fn, vc, lin=None) -> list:
    """x_dot (12 floats) for state x, thrust tau (6), cable force fn (3, NED), current vc (3, NED).

    lin: None (the force fn is held), or a CableLinearisation: the force at the tether point of this
    state is then fn + K (p_t - p_ref) + C (v_t - v_ref), p_t and v_t its position and velocity (NED)."""
    _, _, _, phi, theta, psi, u, v, w, p, q, r = x
    if not -PITCH_LIMIT <= theta <= PITCH_LIMIT:
        _check_pitch(theta)
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    # R(Theta), zyx
    r11 = cpsi * cth
    r12 = -spsi * cphi + cpsi * sth * sphi
    r13 = spsi * sphi + cpsi * cphi * sth
    r21 = spsi * cth
    r22 = cpsi * cphi + sphi * sth * spsi
    r23 = -cpsi * sphi + sth * spsi * cphi
    r31 = -sth
    r32 = cth * sphi
    r33 = cth * cphi
    # nu_c1 = R^T v_c and the relative linear velocity
    vcx, vcy, vcz = vc
    ucb = r11 * vcx + r21 * vcy + r31 * vcz
    vcb = r12 * vcx + r22 * vcy + r32 * vcz
    wcb = r13 * vcx + r23 * vcy + r33 * vcz
    ur = u - ucb
    vr = v - vcb
    wr = w - wcb
    # eta_dot = J(eta) nu (absolute nu)
    t1 = sphi * q + cphi * r
    xd = r11 * u + r12 * v + r13 * w
    yd = r21 * u + r22 * v + r23 * w
    zd = r31 * u + r32 * v + r33 * w
    phid = p + t1 * (sth / cth)
    thd = cphi * q - sphi * r
    psid = t1 / cth

    m = md.m
    xg, yg, zg = md.xg, md.yg, md.zg
    # C_RB(nu_r) nu_r: [ m w x (v_r + w x r_g) ; m r_g x (w x v_r) + w x (I_b w) ]
    s1 = ur + q * zg - r * yg
    s2 = vr + r * xg - p * zg
    s3 = wr + p * yg - q * xg
    f1 = m * (q * s3 - r * s2)
    f2 = m * (r * s1 - p * s3)
    f3 = m * (p * s2 - q * s1)
    o1 = q * wr - r * vr
    o2 = r * ur - p * wr
    o3 = p * vr - q * ur
    i11, i12, i13, i21, i22, i23, i31, i32, i33 = md.ib
    h1 = i11 * p + i12 * q + i13 * r
    h2 = i21 * p + i22 * q + i23 * r
    h3 = i31 * p + i32 * q + i33 * r
    k1 = m * (yg * o3 - zg * o2) + q * h3 - r * h2
    k2 = m * (zg * o1 - xg * o3) + r * h1 - p * h3
    k3 = m * (xg * o2 - yg * o1) + p * h2 - q * h1
    # C_A(nu_r) nu_r, M_A diagonal: a1 = A v_r, a2 = A w: [ w x a1 ; v_r x a1 + w x a2 ]
    au, av, aw, ap, aq, ar = md.a
    a1x, a1y, a1z = au * ur, av * vr, aw * wr
    a2x, a2y, a2z = ap * p, aq * q, ar * r
    f1 += q * a1z - r * a1y
    f2 += r * a1x - p * a1z
    f3 += p * a1y - q * a1x
    k1 += vr * a1z - wr * a1y + q * a2z - r * a2y
    k2 += wr * a1x - ur * a1z + r * a2x - p * a2z
    k3 += ur * a1y - vr * a1x + p * a2y - q * a2x
    # D(nu_r) nu_r
    dl, dq = md.dl, md.dq
    f1 += (dl[0] + dq[0] * abs(ur)) * ur
    f2 += (dl[1] + dq[1] * abs(vr)) * vr
    f3 += (dl[2] + dq[2] * abs(wr)) * wr
    k1 += (dl[3] + dq[3] * abs(p)) * p
    k2 += (dl[4] + dq[4] * abs(q)) * q
    k3 += (dl[5] + dq[5] * abs(r)) * r
    # g(eta) = -[ (W - B) k ; G x k ], k = R^T e_z = (r31, r32, r33), G = W r_g - B r_b
    wmb = md.w_minus_b
    gx, gy, gz = md.gx, md.gy, md.gz
    f1 -= wmb * r31
    f2 -= wmb * r32
    f3 -= wmb * r33
    k1 -= gy * r33 - gz * r32
    k2 -= gz * r31 - gx * r33
    k3 -= gx * r32 - gy * r31
    # tau + tau_cable, F^b = R^T F^n
    fx, fy, fz = fn
    if lin is not None:
        # tether point p + R r_t and its velocity R (v + omega x r_t), NED
        tx, ty, tz = md.rt
        bx, by, bz = u + q * tz - r * ty, v + r * tx - p * tz, w + p * ty - q * tx
        K, C, (px0, py0, pz0), (vx0, vy0, vz0) = lin.K, lin.C, lin.p_ref, lin.v_ref
        dpx = x[0] + r11 * tx + r12 * ty + r13 * tz - px0
        dpy = x[1] + r21 * tx + r22 * ty + r23 * tz - py0
        dpz = x[2] + r31 * tx + r32 * ty + r33 * tz - pz0
        dvx = r11 * bx + r12 * by + r13 * bz - vx0
        dvy = r21 * bx + r22 * by + r23 * bz - vy0
        dvz = r31 * bx + r32 * by + r33 * bz - vz0
        fx += K[0] * dpx + K[1] * dpy + K[2] * dpz + C[0] * dvx + C[1] * dvy + C[2] * dvz
        fy += K[3] * dpx + K[4] * dpy + K[5] * dpz + C[3] * dvx + C[4] * dvy + C[5] * dvz
        fz += K[6] * dpx + K[7] * dpy + K[8] * dpz + C[6] * dvx + C[7] * dvy + C[8] * dvz
        if lin.secant is not None:
            # 1/2 (u . dp) (dK/du) dp: the stiffness's change along the path the references took (and its
            # curvature, when the secant has one)
            Kd, (ux, uy, uz) = lin.secant[0], lin.secant[1]
            half = 0.5 * (ux * dpx + uy * dpy + uz * dpz)
            if len(lin.secant) == 3:
                # + 1/6 (u . dp)^2 K'' dp: K' taken at this stage's distance, K + 1/3 (u . dp) K''
                third = (2.0 / 3.0) * half
                Kdd = lin.secant[2]
                Kd = (Kd[0] + third * Kdd[0], Kd[1] + third * Kdd[1], Kd[2] + third * Kdd[2],
                      Kd[3] + third * Kdd[3], Kd[4] + third * Kdd[4], Kd[5] + third * Kdd[5],
                      Kd[6] + third * Kdd[6], Kd[7] + third * Kdd[7], Kd[8] + third * Kdd[8])
            fx += half * (Kd[0] * dpx + Kd[1] * dpy + Kd[2] * dpz)
            fy += half * (Kd[3] * dpx + Kd[4] * dpy + Kd[5] * dpz)
            fz += half * (Kd[6] * dpx + Kd[7] * dpy + Kd[8] * dpz)
    fbx = r11 * fx + r21 * fy + r31 * fz
    fby = r12 * fx + r22 * fy + r32 * fz
    fbz = r13 * fx + r23 * fy + r33 * fz
    tx, ty, tz = md.rt
    b0 = tau[0] + fbx - f1
    b1 = tau[1] + fby - f2
    b2 = tau[2] + fbz - f3
    b3 = tau[3] + ty * fbz - tz * fby - k1
    b4 = tau[4] + tz * fbx - tx * fbz - k2
    b5 = tau[5] + tx * fby - ty * fbx - k3
    # nu_r_dot = M^-1 (...), nu_dot = nu_r_dot - [ w x nu_c1 ; 0 ]
    m0, m1, m2, m3, m4, m5 = md.minv
    return [
        xd, yd, zd, phid, thd, psid,
        m0[0] * b0 + m0[1] * b1 + m0[2] * b2 + m0[3] * b3 + m0[4] * b4 + m0[5] * b5 - (q * wcb - r * vcb),
        m1[0] * b0 + m1[1] * b1 + m1[2] * b2 + m1[3] * b3 + m1[4] * b4 + m1[5] * b5 - (r * ucb - p * wcb),
        m2[0] * b0 + m2[1] * b1 + m2[2] * b2 + m2[3] * b3 + m2[4] * b4 + m2[5] * b5 - (p * vcb - q * ucb),
        m3[0] * b0 + m3[1] * b1 + m3[2] * b2 + m3[3] * b3 + m3[4] * b4 + m3[5] * b5,
        m4[0] * b0 + m4[1] * b1 + m4[2] * b2 + m4[3] * b3 + m4[4] * b4 + m4[5] * b5,
        m5[0] * b0 + m5[1] * b1 + m5[2] * b2 + m5[3] * b3 + m5[4] * b4 + m5[5] * b5,
    ]


def _floats(name: str, value, n: int) -> tuple:
    try:
        out = tuple(map(float, value))   # map, not a generator: about twice as fast, and this runs 7 times a step
    except (TypeError, ValueError):
        raise VehicleParameterError(f"{name} = {value!r}: expected {n} finite numbers") from None
    if len(out) != n or not all(map(math.isfinite, out)):
        raise VehicleParameterError(f"{name} = {value!r}: expected {n} finite numbers")
    return out


def state_derivative(t: float, x, tau, cable_force_ned, current_ned, params: VehicleParams,
                     cable_linearisation: "CableLinearisation | None" = None) -> np.ndarray:
    """x_dot (12,) for the state x = [eta, nu] (12,) at time t [s] (unused: the model is time-invariant with the
    inputs held). tau (6,) [N, N m] thrust in {b}; cable_force_ned (3,) [N] force of the cable ON the vehicle, NED;
    current_ned (3,) [m/s] uniform current, NED; cable_linearisation: None, or the cable force's derivatives
    (the force then follows the tether point, see CableLinearisation). Pure: returns a new array, never changes
    its arguments."""
    return np.array(_xdot(_model(params), _floats("x", x, 12), _floats("tau", tau, 6),
                          _floats("cable_force_ned", cable_force_ned, 3), _floats("current_ned", current_ned, 3),
                          cable_linearisation))


@dataclass(frozen=True)
class CableLinearisation:
    """The cable force's model for stiffness-aware coupling: at a tether point p_t [m] moving at v_t [m/s]
    (NED) the force on the vehicle is F + K dp + C (v_t - v_ref) + 1/2 (u . dp) K' dp (+ 1/6 (u . dp)^2 K'' dp),
    dp = p_t - p_ref,
    F the force given with it (the cable's end_force at p_ref, v_ref).

    K (9,) [N/m] row major, K_ij = dF_i / dp_j (the cable's end stiffness); C (9,) [N s/m] row major,
    C_ij = dF_i / dv_j (its damping from relative drag); p_ref (3,) [m], v_ref (3,) [m/s], NED;
    secant: None, or (K' (9,) [N/m2], u (3,)) or (K', u, K'' (9,) [N/m3]): the change of K per metre along the
    unit direction u in which the reference moved since the last step, and its curvature; the force then has
    + 1/6 (u . dp)^2 K'' dp too (Vehicle.step fills them in from the last steps' inputs)."""

    K: tuple
    C: tuple
    p_ref: tuple
    v_ref: tuple
    secant: tuple | None = None

    def __post_init__(self) -> None:
        for name, n in (("K", 9), ("C", 9), ("p_ref", 3), ("v_ref", 3)):
            object.__setattr__(self, name, _floats(f"cable linearisation {name}", getattr(self, name), n))

    @property
    def is_zero(self) -> bool:
        """True if K and C vanish: the force is then simply held."""
        return not (any(self.K) or any(self.C))

    def sub_step(self, md: _Model) -> float:
        """Longest RK4 sub-step [s] for the rates this linearisation gives the tether point (COUPLING_RATE_DT);
        inf when K and C vanish."""
        k = math.sqrt(sum(v * v for v in self.K))
        c = math.sqrt(sum(v * v for v in self.C))
        rate = max(math.sqrt(md.mobility * k), md.mobility * c)
        return math.inf if rate == 0.0 else COUPLING_RATE_DT / rate


_LINEARISATION_FIELDS = tuple(f.name for f in dataclasses.fields(CableLinearisation))


def _with_field_secant(lin: CableLinearisation, secant: tuple) -> CableLinearisation:
    """lin with its secant set, without validating K, C, p_ref and v_ref again (dataclasses.replace would: four
    of the eleven vector validations of a coupled step)."""
    out = object.__new__(CableLinearisation)
    for name in _LINEARISATION_FIELDS:
        object.__setattr__(out, name, secant if name == "secant" else getattr(lin, name))
    return out


def _with_secant(lin: CableLinearisation, previous: CableLinearisation | None,
                 before: CableLinearisation | None) -> CableLinearisation:
    """`lin` with the stiffness's change along the references' path (CableLinearisation.secant): from this
    and the last step's K, the secant (K' between them); with the step before too, on a nearly straight path
    (SECANT_STRAIGHT_COS), the slope at p_ref and the curvature of the parabola through the three K. Each
    move must exceed SECANT_MIN_MOVE."""
    if previous is None:
        return lin
    d = [a - b for a, b in zip(lin.p_ref, previous.p_ref)]
    n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if not n > SECANT_MIN_MOVE:
        return lin
    u = (d[0] / n, d[1] / n, d[2] / n)
    if before is not None:
        e = [a - b for a, b in zip(previous.p_ref, before.p_ref)]
        n2 = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
        if n2 > SECANT_MIN_MOVE and d[0] * e[0] + d[1] * e[1] + d[2] * e[2] > SECANT_STRAIGHT_COS * n * n2:
            # the parabola K(s) through (0, K), (-n, K_previous), (-n - n2, K_before), s along the path
            c0, c1, c2 = (2.0 * n + n2) / (n * (n + n2)), (n + n2) / (n * n2), n / (n2 * (n + n2))
            q0, q1, q2 = 2.0 / (n * (n + n2)), 2.0 / (n * n2), 2.0 / (n2 * (n + n2))
            slope = tuple(c0 * a - c1 * b + c2 * c for a, b, c in zip(lin.K, previous.K, before.K))
            curvature = tuple(q0 * a - q1 * b + q2 * c for a, b, c in zip(lin.K, previous.K, before.K))
            return _with_field_secant(lin, (slope, u, curvature))
    return _with_field_secant(lin, (tuple((a - b) / n for a, b in zip(lin.K, previous.K)), u))


# --------------------------------------------------------------------------------------------------------------
# Integrator
# --------------------------------------------------------------------------------------------------------------
def sub_step_sizes(h: float, sub_step: float) -> list:
    """Sub-step sizes [s] covering an interval h with fixed sub-steps: n - 1 steps of `sub_step` and a last one of
    h - (n - 1) sub_step (shortened when h is not a multiple), n from an integer count, never accumulated time."""
    if not (h > 0.0 and math.isfinite(h)):
        raise VehicleParameterError(f"step size h = {h!r} s: allowed range is finite and > 0")
    ratio = h / sub_step
    n = round(ratio)
    if n < 1 or not math.isclose(ratio, n, rel_tol=_SUB_STEP_COUNT_RTOL):
        n = math.ceil(ratio)
    return [sub_step] * (n - 1) + [h - (n - 1) * sub_step]


def rk4_integrate(f: Callable[[float, list], list], t: float, x: Sequence[float], h: float,
                  sub_step: float) -> list:
    """Integrate x_dot = f(t, x) from t over h with classical 4th-order Runge-Kutta sub-steps (sub_step_sizes).
    x is a sequence of floats; returns a new list (x is not changed)."""
    x = list(x)
    n = len(x)
    rng = range(n)
    tk = t
    for k, dt in enumerate(sub_step_sizes(h, sub_step)):
        tk = t + k * sub_step  # from the integer count, never accumulated
        half = 0.5 * dt
        k1 = f(tk, x)
        k2 = f(tk + half, [x[i] + half * k1[i] for i in rng])
        k3 = f(tk + half, [x[i] + half * k2[i] for i in rng])
        k4 = f(tk + dt, [x[i] + dt * k3[i] for i in rng])
        sixth = dt / 6.0
        x = [x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]) for i in rng]
    return x


# --------------------------------------------------------------------------------------------------------------
# Vehicle
# --------------------------------------------------------------------------------------------------------------
class Vehicle:
    """A vehicle that steps its state x = [eta, nu] over communication intervals with RK4 sub-steps, the inputs
    (thrust, cable force, current) held constant over each interval.

    params: VehicleParams; eta0 (6,) [m, rad] and nu0 (6,) [m/s, rad/s] initial state (None = zeros);
    sub_step [s] internal RK4 step (> 0; the last sub-step of an interval is shortened to hit its end exactly).
    """

    def __init__(self, params: VehicleParams = VehicleParams(), eta0=None, nu0=None,
                 sub_step: float = DEFAULT_SUB_STEP):
        if not isinstance(params, VehicleParams):
            raise VehicleParameterError(f"params = {params!r}: expected a VehicleParams")
        if not (isinstance(sub_step, (int, float)) and math.isfinite(sub_step) and sub_step > 0.0):
            raise VehicleParameterError(f"sub_step = {sub_step!r} s: allowed range is finite and > 0")
        self._params = params
        self._model = _model(params)
        self._sub_step = float(sub_step)
        # the tether point in {b} as floats (params.r_t builds an array at every call: twice a step)
        self._r_t = (float(params.tether_point_x), float(params.tether_point_y), float(params.tether_point_z))
        eta = (0.0,) * 6 if eta0 is None else _floats("eta0", eta0, 6)
        nu = (0.0,) * 6 if nu0 is None else _floats("nu0", nu0, 6)
        _check_pitch(eta[4])
        self._x = list(eta + nu)
        self._previous_lin = None  # the last step's CableLinearisation (for the secant), or None
        self._before_lin = None    # the one before it (for the secant's curvature), or None

    # -- state ---------------------------------------------------------------------------------------------
    @property
    def params(self) -> VehicleParams:
        return self._params

    @property
    def sub_step(self) -> float:
        return self._sub_step

    @property
    def x(self) -> np.ndarray:
        """(12,) copy of the state [eta, nu]."""
        return np.array(self._x)

    @property
    def eta(self) -> np.ndarray:
        """(6,) copy of eta = [x, y, z, phi, theta, psi] [m, rad]."""
        return np.array(self._x[ETA])

    @property
    def nu(self) -> np.ndarray:
        """(6,) copy of nu = [u, v, w, p, q, r] [m/s, rad/s]."""
        return np.array(self._x[NU])

    def _rotation(self) -> tuple:
        """R(Theta) (zyx, {b} to {n}) as 9 floats, row by row, in float arithmetic: this runs after every FMU
        step, where building R with numpy and multiplying costs as much as the RK4 step itself."""
        cphi, sphi = math.cos(self._x[3]), math.sin(self._x[3])
        cth, sth = math.cos(self._x[4]), math.sin(self._x[4])
        cpsi, spsi = math.cos(self._x[5]), math.sin(self._x[5])
        return (cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth,
                spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi,
                -sth, cth * sphi, cth * cphi)

    @staticmethod
    def _rotated(R, v) -> tuple:
        """R v for R from _rotation() and a 3-vector v (3 floats)."""
        a, b, c = v
        return (R[0] * a + R[1] * b + R[2] * c, R[3] * a + R[4] * b + R[5] * c, R[6] * a + R[7] * b + R[8] * c)

    def _body_tether_velocity(self) -> tuple:
        """nu1 + omega x r_t: the tether point's velocity in {b} (3 floats)."""
        u, v, w, p, q, r = self._x[NU]
        rx, ry, rz = self._r_t
        return (u + q * rz - r * ry, v + r * rx - p * rz, w + p * ry - q * rx)

    def tether_position(self) -> np.ndarray:
        """(3,) tether point in NED [m]: p + R r_t."""
        return np.array(self._rotated(self._rotation(), self._r_t)) + self._x[0:3]

    def tether_velocity(self) -> np.ndarray:
        """(3,) tether point velocity in NED [m/s]: R (nu1 + omega x r_t)."""
        return np.array(self._rotated(self._rotation(), self._body_tether_velocity()))

    def outputs(self) -> list:
        """x, tether_position() and tether_velocity() as 18 floats in one pass (R computed once), the same bits:
        the FMU's outputs after every step (27 us through the three numpy copies, 2026-12-24)."""
        R = self._rotation()
        x = self._x
        px, py, pz = self._rotated(R, self._r_t)
        return x + [px + x[0], py + x[1], pz + x[2]] + list(self._rotated(R, self._body_tether_velocity()))

    def get_state(self) -> dict:
        """Picklable deep copy of everything that affects later results (the state and the last two steps'
        cable linearisations, from which the next step takes its secant and the secant's curvature)."""
        return {"x": list(self._x), "params": self._params, "sub_step": self._sub_step,
                "previous_linearisation": self._previous_lin, "before_linearisation": self._before_lin}

    def set_state(self, state: Mapping) -> None:
        """Restore a state from get_state()."""
        try:
            x, params, sub_step = state["x"], state["params"], state["sub_step"]
        except (KeyError, TypeError):
            raise VehicleParameterError(f"state = {state!r}: expected a dict from Vehicle.get_state()") from None
        if not isinstance(params, VehicleParams):
            raise VehicleParameterError(f"state['params'] = {params!r}: expected a VehicleParams")
        x = _floats("state['x']", x, 12)
        _check_pitch(x[4])
        kept = {}
        for key in ("previous_linearisation", "before_linearisation"):   # absent in older states: None
            kept[key] = state.get(key)
            if kept[key] is not None and not isinstance(kept[key], CableLinearisation):
                raise VehicleParameterError(f"state[{key!r}] = {kept[key]!r}: expected a CableLinearisation or None")
        self.__init__(params, x[ETA], x[NU], sub_step)
        self._previous_lin = kept["previous_linearisation"]
        self._before_lin = kept["before_linearisation"] if self._previous_lin is not None else None

    # -- stepping ------------------------------------------------------------------------------------------
    def step(self, t: float, h: float, tau, cable_force_ned, current_ned,
             cable_linearisation: CableLinearisation | None = None) -> None:
        """Advance the state from t to t + h [s] with the inputs held: tau (6,) [N, N m] thrust in {b},
        cable_force_ned (3,) [N] force of the cable ON the vehicle (NED), current_ned (3,) [m/s] (NED).
        cable_linearisation: None (the force is held over the step), or the force's derivatives: every RK4
        stage then takes the force at its own tether point, and the sub-step is shortened to what the
        cable's stiffness needs (COUPLING_RATE_DT). Raises VehicleParameterError for non-finite inputs or
        h <= 0, AttitudeSingularityError near theta = +-90 deg (state unchanged then), VehicleError if the
        state became non-finite."""
        tau = _floats("tau", tau, 6)
        fn = _floats("cable_force_ned", cable_force_ned, 3)
        vc = _floats("current_ned", current_ned, 3)
        md = self._model
        given = None if cable_linearisation is None or cable_linearisation.is_zero else cable_linearisation
        lin = None if given is None else _with_secant(given, self._previous_lin, self._before_lin)
        sub_step = self._sub_step if lin is None else min(self._sub_step, lin.sub_step(md))

        def f(_t, x):
            return _xdot(md, x, tau, fn, vc, lin)

        x_new = _kernel_step(md, self._x, h, sub_step, tau, fn, vc, lin)
        if x_new is None:
            x_new = rk4_integrate(f, t, self._x, h, sub_step)
        if not all(math.isfinite(v) for v in x_new):
            raise VehicleError(f"state became non-finite in the step from t = {t!r} s over h = {h!r} s: {x_new}")
        _check_pitch(x_new[4])
        self._x = x_new
        # the next steps' secant uses only their K and p_ref
        self._before_lin = self._previous_lin if given is not None else None
        self._previous_lin = given
