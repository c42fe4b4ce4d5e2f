"""Station-keeping autopilot core of a hovering ROV: setpoint filter, nonlinear PID and thrust allocation.

Self-contained (standard library + numpy only; no FMI, no other tethersim module), so the FMU build can
bundle it as a single file under a project-unique module name, like the physics cores.

Frames and units as the vehicle core (design.md section 1): NED earth frame, body frame x forward /
y starboard / z down, Euler angles zyx, SI. The controller is a sampled-data controller: at each
communication point it reads the vehicle's state (eta, nu) and computes the body-frame wrench tau the
thrusters deliver over the next step; its setpoint filter and integrator advance in doStep.

Control law (Fossen 2021, Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed., ch. 15,
"DP control": MIMO nonlinear PID with a reference model; gains by pole placement):

    setpoint filter, per axis of (x, y, z, psi): critically damped second order, bandwidth w_ref,
        x_d'' = w_ref^2 (r - x_d) - 2 w_ref x_d',  |x_d'| <= speed limit
    errors:  e_p = p - p_d (NED),   e_a = [phi, theta, wrap(psi - psi_d)]   (roll and pitch held at 0)
    tau_pid = [ -Kp_lin R^T e_p - Kd_lin (nu1 - R^T p_d') + R^T F_I ;
                -Kp_ang e_a     - Kd_ang (nu2 - [0, 0, psi_d'])  + M_I ]
    F_I' = -R Ki_lin R^T e_p   (the integral force in NED: a current or a tether pull fixed in the earth
                                frame stays integrated when the vehicle turns),   M_I' = -Ki_ang e_a
    tau_cmd = tau_ff + tau_pid on the axes the mode controls

    pole placement per degree of freedom i (Fossen 2021 ch. 15, linear DP PID):
        Kp_i = m_i w_n^2,  Kd_i = max(2 zeta w_n m_i - d_i, 0),  Ki_i = (w_n / 10) Kp_i
    with m_i = M_RB,ii + A_ii and d_i the linear damping (pole_placement_gains).

Modes (parameter `mode`): 0 off (tau_ff goes straight to the allocation), 1 stabilise (roll and pitch
held level, the pilot flies x, y, z and yaw through tau_ff; as in ArduSub's STABILIZE the heading is held
where the pilot leaves it: while tau_ff_N is not 0 the pilot turns the vehicle and the heading setpoint
follows it, when it returns to 0 the rate term brakes the turn and the heading where the vehicle comes to
rest (|r| < HOLD_RATE) is held; psi_ref is not used), 2 depth and
heading hold (+ z and psi_ref), 3 station keeping (+ x and y: position and heading).

Anti-windup: conditional integration (Astrom and Hagglund, Advanced PID Control, 2006, section 3.5): while
the thrusters saturate, an integrator is frozen where its update would grow |integral|; and each
integral is bounded by what the thrusters can deliver on its axis.

Thrust allocation (Fossen 2021 ch. 11): tau = T f, T (6 x 8) with columns [e_i ; r_i x e_i] for the
thruster positions r_i and unit thrust axes e_i. Unconstrained: f = T_W^+ tau, the weighted
pseudo-inverse that minimises |f| (T_W^+ = W^-1 T^T (T W^-1 T^T)^-1 with W = I: the Moore-Penrose
inverse, since T has full row rank). When a thruster exceeds its limit (asymmetric: forward stronger
than reverse), the wrench is served by priority (PRIORITY): the thrusts of the roll and pitch moments
first, then of heave, yaw, and the horizontal force, each part scaled by the largest factor in [0, 1]
that keeps every thruster within its limits on top of the parts before it (a closed form per thruster).
So attitude is kept while there is thrust for it, and a horizontal force the thrusters cannot give is
delivered short but in its direction (the desaturation of ArduSub's and PX4's multirotor mixers,
where attitude has priority over thrust); what a part lacks is then given to the thrusters not yet at a
limit where they can deliver it exactly (the redistributed pseudo-inverse, Bodson 2002, J. Guidance
25(4)), so the forward thrusters make up for the weaker reverse ones. A thruster then rounds a command
inside its deadband to 0. The delivered wrench T f is what the vehicle gets.

Default thrusters: the BlueROV2 Heavy's eight Blue Robotics T200 (DEFAULT_THRUSTERS, sources there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

__all__ = [
    "ControllerError",
    "ControllerParameterError",
    "DEFAULT_THRUSTERS",
    "THRUSTER_SOURCES",
    "T200_FORWARD_MAX",
    "T200_REVERSE_MAX",
    "T200_DEADBAND",
    "SUPPLY_VOLTAGE",
    "MODES",
    "PRIORITY",
    "GAIN_AXES",
    "MOVING_SETPOINT",
    "HOLD_RATE",
    "pole_placement_gains",
    "DEFAULT_GAINS",
    "DEFAULT_TUNING",
    "ControllerParams",
    "Allocation",
    "AllocationResult",
    "configuration_matrix",
    "HoverController",
    "wrap_angle",
]


class ControllerError(Exception):
    """Base of all controller-core errors."""


class ControllerParameterError(ControllerError, ValueError):
    """A bad, non-physical or non-finite parameter or input (the message names it and its range)."""


# --------------------------------------------------------------------------------------------------------------
# Thrusters of the BlueROV2 Heavy
# --------------------------------------------------------------------------------------------------------------
#: Supply voltage [V] at which the default thrust limits hold: 16 V, a charged 4S lithium battery under load
#: (the BlueROV2's standard 14.8 V nominal battery spans 13-16.8 V) and a column of Blue Robotics' data.
SUPPLY_VOLTAGE = 16.0
#: Largest forward thrust of one T200 [N] at SUPPLY_VOLTAGE: 5.25 kgf (Blue Robotics, T200 thruster technical
#: details, "Maximum Forward Thrust @ 16 V").
T200_FORWARD_MAX = 5.25 * 9.80665
#: Largest reverse thrust of one T200 [N] at SUPPLY_VOLTAGE: 4.1 kgf ("Maximum Reverse Thrust @ 16 V"); the
#: propeller is shaped for forward thrust.
T200_REVERSE_MAX = 4.1 * 9.80665
#: Smallest thrust a T200 delivers [N]: commands below it give none. Blue Robotics' ESCs ignore pulse widths
#: within 1500 +- 25 us and the T200 performance data (16 V) first show thrust just outside that band, of the
#: order of 0.02 kgf; 0.2 N is that order, an estimate rather than a datasheet value.
T200_DEADBAND = 0.2

_C45 = math.sqrt(0.5)
#: (position [m] in {b} about the body origin, unit thrust axis in {b} for positive thrust) of thrusters 1..8.
#: Positions: C.-J. Wu, "6-DoF modelling and control of a remotely operated vehicle", MSc thesis, Flinders
#: University 2018, Table 4.2 (from Blue Robotics' Heavy retrofit drawings), as used in von Benzon et al.
#: 2022, J. Mar. Sci. Eng. 10, 1898, Table A1 and eq. (A5): four horizontal thrusters 45 deg off the
#: vehicle's axis at (+-0.156, +-0.111, 0.085) m, four vertical ones at (+-0.120, +-0.218, 0) m. Axes:
#: the 45 deg vectored layout of ArduSub's "Vectored 6DOF" frame (front pair pointing forward-inward,
#: rear pair backward-inward), vertical thrusters pushing up (-z) for positive (stronger) thrust.
DEFAULT_THRUSTERS: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.156, 0.111, 0.085), (_C45, -_C45, 0.0)),
    ((0.156, -0.111, 0.085), (_C45, _C45, 0.0)),
    ((-0.156, 0.111, 0.085), (-_C45, -_C45, 0.0)),
    ((-0.156, -0.111, 0.085), (-_C45, _C45, 0.0)),
    ((0.120, 0.218, 0.0), (0.0, 0.0, -1.0)),
    ((0.120, -0.218, 0.0), (0.0, 0.0, -1.0)),
    ((-0.120, 0.218, 0.0), (0.0, 0.0, -1.0)),
    ((-0.120, -0.218, 0.0), (0.0, 0.0, -1.0)),
)
THRUSTER_SOURCES = ("positions: Wu 2018, Table 4.2 (von Benzon et al. 2022, Table A1); axes: ArduSub "
                    "Vectored 6DOF frame, 45 deg horizontal thrusters, vertical thrusters pushing up")

#: The wrench components (indices of X Y Z K M N) in the order the saturated allocation serves them: what a
#: pilot keeps when the thrusters cannot give everything. Attitude first (a vehicle that rolls or pitches
#: away turns its thrust with it), then depth, heading, and the horizontal force last, scaled as one so
#: that its direction is kept.
PRIORITY = ((3, 4), (2,), (5,), (0, 1))

#: mode name -> number (the Integer parameter `mode`)
MODES = {"off": 0, "stabilise": 1, "depth_heading": 2, "station_keeping": 3}
# axes (X Y Z K M N) under feedback in each mode
_CONTROLLED = {
    0: (False, False, False, False, False, False),
    1: (False, False, False, True, True, True),
    2: (False, False, True, True, True, True),
    3: (True, True, True, True, True, True),
}
_STABILISE_TURNING = (False, False, False, True, True, False)

GAIN_AXES = ("X", "Y", "Z", "K", "M", "N")

#: Speed of the filtered setpoint [m/s or rad/s] above which the integrators of position (or heading) hold:
#: while the setpoint moves, the error is the loop's tracking lag (the vehicle's drag at the transit speed),
#: and integrating it would overshoot the new station (integral action for station keeping, as in DP).
MOVING_SETPOINT = 0.01
#: Yaw rate [rad/s] below which stabilise mode holds the heading after the pilot's turn (ArduSub likewise
#: sets its heading target once the pilot's yaw input has stopped and the turn has died down).
HOLD_RATE = 0.02


def wrap_angle(angle: float) -> float:
    """angle [rad] wrapped into (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def pole_placement_gains(masses: Sequence[float], linear_damping: Sequence[float],
                         bandwidths: Sequence[float], damping_ratio: float) -> dict[str, float]:
    """PID gains {Kp_X, Kd_X, Ki_X, ...} by pole placement per axis (Fossen 2021 ch. 15): for the mass (or
    inertia) m_i incl. added mass, linear damping d_i and natural frequency w_i,
    Kp = m w^2, Kd = max(2 zeta w m - d, 0), Ki = (w / 10) Kp."""
    gains = {}
    for axis, m, d, w in zip(GAIN_AXES, masses, linear_damping, bandwidths):
        gains[f"Kp_{axis}"] = m * w * w
        gains[f"Kd_{axis}"] = max(2.0 * damping_ratio * w * m - d, 0.0)
        gains[f"Ki_{axis}"] = w / 10.0 * m * w * w
    return gains


#: Default tuning for the default vehicle (BlueROV2 Heavy, von Benzon et al. 2022 Table A1, trimmed as in
#: models/parameters/bluerov2_heavy.json): natural frequencies [rad/s] of X Y Z K M N and the damping ratio.
#: Translation at 1 rad/s (held 0.3 m/s current without trim: 0.54 m off station at worst, back within
#: 2 mm after 60 s; a filtered 2 m setpoint step settles within 5 cm in 21 s, 6 % of the thrusters'
#: range). Heading at 5 rad/s (Kp_N = 14.8 N m/rad): a tether pulling forward on the aft tether point, as
#: in a following current, is a destabilising yaw stiffness of |F| |x_t| (1.8 N m/rad for 9 N at 0.2 m), which
#: at 1.5 rad/s (Kp_N = 1.3) set the vehicle swinging through +-90 deg in a 0.5 m/s following current, and
#: at 3 rad/s (5.3 N m/rad) still from 0.68 m/s on with the 60 m tether (a slow sway-yaw oscillation).
#: Roll and pitch at 8 rad/s: their stiffness Kp = (I + A) w^2 = 23-29
#: N m/rad must beat the Munk moment, whose destabilising stiffness in pitch is (A_w - A_u) u_r^2 = 12.3
#: N m/rad at 1 m/s through the water (it overturned the vehicle at 3 rad/s from 0.7 m/s on); w h = 0.8
#: at the 0.1 s communication step is still inside the sampled loop's stability region (tests).
DEFAULT_TUNING = {"bandwidths": (1.0, 1.0, 1.0, 8.0, 8.0, 5.0), "damping_ratio": 0.9,
                  # m + A (kg) and I + A (kg m2), linear damping, of the default vehicle
                  "masses": (13.68 + 6.36, 13.68 + 7.12, 13.68 + 18.68, 0.26 + 0.189, 0.23 + 0.135, 0.37 + 0.222),
                  "linear_damping": (13.7, 0.0, 33.0, 0.0, 0.8, 0.0)}
DEFAULT_GAINS = pole_placement_gains(DEFAULT_TUNING["masses"], DEFAULT_TUNING["linear_damping"],
                                     DEFAULT_TUNING["bandwidths"], DEFAULT_TUNING["damping_ratio"])


def _finite(name: str, value: float, low: float | None = None, high: float | None = None,
            low_open: bool = False) -> float:
    value = float(value)
    bad = not math.isfinite(value)
    if low is not None and (value < low or (low_open and value == low)):
        bad = True
    if high is not None and value > high:
        bad = True
    if bad:
        lo = "(-inf" if low is None else ("(" if low_open else "[") + f"{low:g}"
        hi = "inf)" if high is None else f"{high:g}]"
        raise ControllerParameterError(f"{name} = {value!r} is out of range {lo}, {hi}")
    return value


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of the autopilot (the field names are the FMU parameter names).

    mode                 0 off, 1 stabilise, 2 depth and heading hold, 3 station keeping (MODES)
    Kp_<a> Kd_<a> Ki_<a> PID gains per axis a of X Y Z (N/m, N s/m, N/(m s)) and K M N (N m/rad, N m s/rad,
                         N m/(rad s)), >= 0; default DEFAULT_GAINS (pole placement, DEFAULT_TUNING)
    setpoint_bandwidth   [rad/s] w_ref of the setpoint filter, > 0; 0.3: slower than the position loop
    setpoint_speed       [m/s] largest speed of the filtered setpoint, > 0; 0.25 m/s
    setpoint_yaw_rate    [rad/s] largest turn rate of the filtered heading setpoint, > 0; 0.3 rad/s
    thrust_forward_max   [N] largest forward thrust per thruster, > 0; T200 at SUPPLY_VOLTAGE
    thrust_reverse_max   [N] largest reverse thrust per thruster, > 0; T200 at SUPPLY_VOLTAGE
    thrust_deadband      [N] commands below it deliver no thrust, >= 0; T200_DEADBAND
    trim                 (X Y Z K M N) [N, N m] the integrators' start: the wrench the vehicle needs at rest
                         at the setpoint (the trimmed equilibrium), so a run need not start with a transient
    thrusters            ((position, axis), ...) of the 8 thrusters in {b}; DEFAULT_THRUSTERS
    """

    mode: int = 3
    gains: dict = field(default_factory=lambda: dict(DEFAULT_GAINS))
    setpoint_bandwidth: float = 0.3
    setpoint_speed: float = 0.25
    setpoint_yaw_rate: float = 0.3
    thrust_forward_max: float = T200_FORWARD_MAX
    thrust_reverse_max: float = T200_REVERSE_MAX
    thrust_deadband: float = T200_DEADBAND
    trim: tuple = (0.0,) * 6
    thrusters: tuple = DEFAULT_THRUSTERS

    def __post_init__(self):
        if self.mode not in MODES.values():
            raise ControllerParameterError(f"mode = {self.mode!r} is not allowed (0 off, 1 stabilise, "
                                           f"2 depth and heading hold, 3 station keeping)")
        for name in (f"{k}_{a}" for a in GAIN_AXES for k in ("Kp", "Kd", "Ki")):
            if name not in self.gains:
                raise ControllerParameterError(f"gain {name} is missing")
            _finite(name, self.gains[name], 0.0)
        _finite("setpoint_bandwidth", self.setpoint_bandwidth, 0.0, low_open=True)
        _finite("setpoint_speed", self.setpoint_speed, 0.0, low_open=True)
        _finite("setpoint_yaw_rate", self.setpoint_yaw_rate, 0.0, low_open=True)
        _finite("thrust_forward_max", self.thrust_forward_max, 0.0, low_open=True)
        _finite("thrust_reverse_max", self.thrust_reverse_max, 0.0, low_open=True)
        _finite("thrust_deadband", self.thrust_deadband, 0.0,
                min(self.thrust_forward_max, self.thrust_reverse_max))
        if len(self.trim) != 6:
            raise ControllerParameterError(f"trim has {len(self.trim)} components, not 6")
        for axis, value in zip(GAIN_AXES, self.trim):
            _finite(f"trim_{axis}", value)
        if len(self.thrusters) != 8:
            raise ControllerParameterError(f"{len(self.thrusters)} thrusters given, the layout has 8")
        for i, (position, axis) in enumerate(self.thrusters, start=1):
            for c, value in zip("xyz", position):
                _finite(f"thruster_{i}_{c}", value)
            norm = math.sqrt(sum(_finite(f"thruster_{i}_axis_{c}", a) ** 2 for c, a in zip("xyz", axis)))
            if abs(norm - 1.0) > 1e-6:
                raise ControllerParameterError(f"thruster_{i}'s axis {tuple(axis)} has length {norm:.6g}, not 1")
        if np.linalg.matrix_rank(configuration_matrix(self.thrusters)) < 6:
            raise ControllerParameterError("the thruster layout cannot produce every wrench (its configuration "
                                           "matrix has rank < 6)")


# --------------------------------------------------------------------------------------------------------------
# Thrust allocation
# --------------------------------------------------------------------------------------------------------------
def configuration_matrix(thrusters: Sequence) -> np.ndarray:
    """T (6, n): tau = T f for the thrusts f [N] of thrusters ((position, unit axis), ...) in {b}."""
    columns = []
    for position, axis in thrusters:
        e = np.asarray(axis, dtype=float)
        columns.append(np.concatenate([e, np.cross(np.asarray(position, dtype=float), e)]))
    return np.array(columns).T


_FULL = (1.0,) * 6


@dataclass(frozen=True)
class AllocationResult:
    thrusts: tuple            # (8,) delivered thrust per thruster [N], positive = forward
    wrench: tuple             # (6,) delivered wrench T f [N, N m]
    demand: float             # largest |commanded thrust| / its limit of the unconstrained allocation (> 1: short)
    saturated: int            # thrusters at a limit
    scale: tuple = (1.0,) * 6  # the factor each wrench component was delivered with (< 1: cut by saturation)


class Allocation:
    """Thrust allocation with asymmetric saturation and a deadband (see the module docstring)."""

    def __init__(self, thrusters: Sequence, forward_max: float, reverse_max: float, deadband: float):
        self.T = configuration_matrix(thrusters)
        self.n = self.T.shape[1]
        self.pinv = np.linalg.pinv(self.T)
        self.upper = float(forward_max)
        self.lower = -float(reverse_max)
        self.deadband = float(deadband)
        self.levels = [list(axes) for axes in PRIORITY]
        self._pinv_rows = [tuple(row) for row in self.pinv.tolist()]
        self._t_rows = [tuple(row) for row in self.T.tolist()]
        self._cache: dict[int, np.ndarray] = {}  # free-thruster mask -> pseudo-inverse of their columns
        # largest wrench component the thrusters deliver alone on each axis (bounds of the integrators)
        self.axis_capacity = np.array([self._axis_capacity(i) for i in range(6)])

    def _axis_capacity(self, i: int) -> float:
        unit = np.zeros(6)
        unit[i] = 1.0
        return self._fit(np.zeros(self.n), self.pinv @ unit)

    def _fit(self, base: np.ndarray, extra: np.ndarray) -> float:
        """The largest a in [0, inf) with base + a extra within the limits (base must be within them)."""
        a = math.inf
        for b, e in zip(base.tolist(), extra.tolist()):
            if e > 1e-12:
                a = min(a, (self.upper - b) / e)
            elif e < -1e-12:
                a = min(a, (self.lower - b) / e)
        return max(a, 0.0)

    def _redistribute(self, f: np.ndarray, axes: list, tau: np.ndarray, a: float) -> tuple[np.ndarray, float]:
        """Give the part (1 - a) of the components `axes` of tau that scaling left out to the thrusters not
        yet at a limit, as long as they can deliver it exactly (without changing the other components);
        returns the thrusts and the fraction of those components now delivered."""
        wanted = np.zeros(6)
        wanted[axes] = tau[axes]
        for _ in range(self.n):
            free = (f < self.upper * (1 - 1e-9)) & (f > self.lower * (1 - 1e-9))
            if not free.any() or a >= 1.0:
                break
            mask = int(np.dot(free, 1 << np.arange(self.n)))
            inverse = self._cache.get(mask)
            if inverse is None:
                inverse = self._cache[mask] = np.linalg.pinv(self.T[:, free])
            rest = (1.0 - a) * wanted
            d = inverse @ rest
            if float(np.abs(self.T[:, free] @ d - rest).max()) > 1e-9 * float(np.abs(rest).max()):
                break  # the free thrusters cannot give this without disturbing what is already served
            part = np.zeros(self.n)
            part[free] = d
            b = min(self._fit(f, part), 1.0)
            if b <= 1e-12:
                break
            f = f + b * part
            a = a + b * (1.0 - a)
        return f, a

    def allocate(self, tau) -> AllocationResult:
        """The delivered thrusts and wrench for the commanded wrench tau (6 floats)."""
        t0, t1, t2, t3, t4, t5 = tau
        f = [a * t0 + b * t1 + c * t2 + d * t3 + e * t4 + g * t5 for a, b, c, d, e, g in self._pinv_rows]
        upper, lower = self.upper, self.lower
        fmax, fmin = max(f), min(f)
        demand = max(fmax / upper if fmax > 0.0 else 0.0, fmin / lower if fmin < 0.0 else 0.0)
        if demand <= 1.0:   # the fast path: every thruster within its limits
            dead = self.deadband
            if dead > 0.0:
                f = [0.0 if -dead < x < dead else x for x in f]
            f0, f1, f2, f3, f4, f5, f6, f7 = f
            wrench = tuple([a * f0 + b * f1 + c * f2 + d * f3 + e * f4 + g * f5 + k * f6 + m * f7
                            for a, b, c, d, e, g, k, m in self._t_rows])
            return AllocationResult(tuple(f), wrench, demand, 0, _FULL)
        return self._allocate_saturated(np.asarray(tau, dtype=float), demand)

    def _allocate_saturated(self, tau: np.ndarray, demand: float) -> AllocationResult:
        """allocate() where the least-norm thrusts exceed a limit (demand > 1): served by priority."""
        upper, lower = self.upper, self.lower
        f = np.zeros(self.n)
        scale = [1.0] * 6
        for axes in self.levels:
            part = self.pinv[:, axes] @ tau[axes]
            a = min(self._fit(f, part), 1.0)
            f = f + a * part
            if a < 1.0:
                f, a = self._redistribute(f, axes, tau, a)
            for i in axes:
                scale[i] = a
        f = np.clip(f, lower, upper)  # round-off only
        saturated = int(np.count_nonzero((f >= upper * (1 - 1e-9)) | (f <= lower * (1 - 1e-9))))
        if self.deadband > 0.0:
            f = np.where(np.abs(f) < self.deadband, 0.0, f)
        return AllocationResult(tuple(f.tolist()), tuple((self.T @ f).tolist()), demand, saturated, tuple(scale))


# --------------------------------------------------------------------------------------------------------------
# The controller
# --------------------------------------------------------------------------------------------------------------
class HoverController:
    """The autopilot's state (setpoint filter, integrators) and law. Inputs per call: eta (6), nu (6),
    setpoint (x, y, z, psi), feed-forward wrench (6). output() gives the delivered AllocationResult for the
    current state; advance(h, ...) moves the filter and the integrators over h.

    Speed: both run once per communication step and are written in plain float arithmetic (the numpy
    forms above, configuration_matrix and Allocation's saturated path, are what the tests read); the
    allocation's fast path is used whenever no thruster is beyond its limit."""

    def __init__(self, params: ControllerParams):
        self.params = params
        g = params.gains
        self.kp = [float(g[f"Kp_{a}"]) for a in GAIN_AXES]
        self.kd = [float(g[f"Kd_{a}"]) for a in GAIN_AXES]
        self.ki = [float(g[f"Ki_{a}"]) for a in GAIN_AXES]
        self.controlled = tuple(_CONTROLLED[params.mode])
        self.pilot_heading = params.mode == MODES["stabilise"]   # the heading is held where the pilot leaves it
        self._all_held = all(self.controlled[a] for a in (0, 1, 2, 5))
        self.allocation = Allocation(params.thrusters, params.thrust_forward_max, params.thrust_reverse_max,
                                     params.thrust_deadband)
        cap = self.allocation.axis_capacity.tolist()
        self._force_cap, self._moment_cap = max(cap[:3]), cap[3:]
        # state: filtered setpoint (x, y, z, psi) and its rate, NED integral force, body integral moment
        self.ref = None            # None until latched at the first output or step
        self.ref_rate = [0.0] * 4
        self.force_integral = None  # NED [N]
        self.moment_integral = [float(v) for v in params.trim[3:]]
        self.coasting = False   # stabilise: the pilot turned and the vehicle is still turning
        self._phi_cache: dict[float, tuple[float, float, float, float]] = {}

    # -- state ---------------------------------------------------------------------------------------------
    def get_state(self) -> dict:
        return {"ref": None if self.ref is None else list(self.ref), "ref_rate": list(self.ref_rate),
                "force_integral": None if self.force_integral is None else list(self.force_integral),
                "moment_integral": list(self.moment_integral), "coasting": self.coasting}

    def set_state(self, state: dict) -> None:
        self.ref = None if state["ref"] is None else [float(v) for v in state["ref"]]
        self.ref_rate = [float(v) for v in state["ref_rate"]]
        self.force_integral = None if state["force_integral"] is None else [float(v) for v in state["force_integral"]]
        self.moment_integral = [float(v) for v in state["moment_integral"]]
        self.coasting = bool(state["coasting"])

    def _latch(self, eta, setpoint) -> None:
        """Start the filter at the vehicle's pose (so a setpoint away from it is approached smoothly) and
        the integral force at the trim, in NED at the start attitude (the first output or step)."""
        ref = [float(eta[0]), float(eta[1]), float(eta[2]), float(eta[5])]
        # axes the mode does not hold follow the setpoint as given (nothing to filter)
        for i, axis in enumerate((0, 1, 2, 5)):
            if not self.controlled[axis]:
                ref[i] = float(setpoint[i])
        self.ref, self.ref_rate = ref, [0.0] * 4
        r = np.array(self._rot(eta[3], eta[4], eta[5])).reshape(3, 3)
        self.force_integral = (r @ np.array(self.params.trim[:3], dtype=float)).tolist()

    # -- law -----------------------------------------------------------------------------------------------
    @staticmethod
    def _rot(phi, theta, psi):
        """R(Theta) from {b} to {n}, zyx (Fossen 2021 ch. 2, the vehicle core's convention), row by row as
        9 floats."""
        cphi, sphi = math.cos(phi), math.sin(phi)
        cth, sth = math.cos(theta), math.sin(theta)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        return (cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth,
                spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi,
                -sth, cth * sphi, cth * cphi)

    def _body_errors(self, eta):
        """(R, body position error R^T (p - p_d), attitude errors [phi, theta, wrap(psi - psi_d)])."""
        R = self._rot(eta[3], eta[4], eta[5])
        ref = self.ref
        ex, ey, ez = eta[0] - ref[0], eta[1] - ref[1], eta[2] - ref[2]
        eb = (R[0] * ex + R[3] * ey + R[6] * ez, R[1] * ex + R[4] * ey + R[7] * ez, R[2] * ex + R[5] * ey + R[8] * ez)
        return R, eb, (eta[3], eta[4], wrap_angle(eta[5] - ref[3]))

    def output(self, eta, nu, setpoint, feedforward) -> AllocationResult:
        """The delivered thrusts and wrench for the current state and inputs."""
        if self.ref is None:
            self._latch(eta, setpoint)
        R, eb, ea = self._body_errors(eta)
        kp, kd = self.kp, self.kd
        rr, fi, mi = self.ref_rate, self.force_integral, self.moment_integral
        # R^T of the filtered setpoint's velocity and of the integral force
        vd = (R[0] * rr[0] + R[3] * rr[1] + R[6] * rr[2], R[1] * rr[0] + R[4] * rr[1] + R[7] * rr[2],
              R[2] * rr[0] + R[5] * rr[1] + R[8] * rr[2])
        fb = (R[0] * fi[0] + R[3] * fi[1] + R[6] * fi[2], R[1] * fi[0] + R[4] * fi[1] + R[7] * fi[2],
              R[2] * fi[0] + R[5] * fi[1] + R[8] * fi[2])
        pid = (-kp[0] * eb[0] + fb[0] - kd[0] * (nu[0] - vd[0]),
               -kp[1] * eb[1] + fb[1] - kd[1] * (nu[1] - vd[1]),
               -kp[2] * eb[2] + fb[2] - kd[2] * (nu[2] - vd[2]),
               -kp[3] * ea[0] + mi[0] - kd[3] * nu[3],
               -kp[4] * ea[1] + mi[1] - kd[4] * nu[4],
               -kp[5] * ea[2] + mi[2] - kd[5] * (nu[5] - rr[3]))
        controlled = self.controlled
        if self.pilot_heading and feedforward[5] != 0.0:
            controlled = _STABILISE_TURNING   # the pilot is turning: no heading feedback
        tau = [(p if c else 0.0) + float(f) for p, c, f in zip(pid, controlled, feedforward)]
        return self.allocation.allocate(tau)

    def advance(self, h: float, eta, nu, setpoint, feedforward, scale: Sequence[float] | None = None) -> None:
        """Move the setpoint filter and the integrators over h with the inputs held (the integrators by
        forward Euler on the errors at the step's start, conditional on the thrusters' saturation).
        scale: AllocationResult.scale of output() for these inputs, if the caller has it."""
        if self.ref is None:
            self._latch(eta, setpoint)
        if scale is None:
            scale = self.output(eta, nu, setpoint, feedforward).scale
        R, eb, ea = self._body_errors(eta)
        c, ki = self.controlled, self.ki
        rr, ref = self.ref_rate, self.ref
        fi, mi = self.force_integral, self.moment_integral
        turning = self.pilot_heading and feedforward[5] != 0.0
        # integrators (conditional integration while saturated): dF = -R Ki R^T e_p h, dM = -Ki e_a h
        if rr[0] * rr[0] + rr[1] * rr[1] + rr[2] * rr[2] > MOVING_SETPOINT * MOVING_SETPOINT:
            df = [0.0, 0.0, 0.0]  # the setpoint is moving: the error is tracking lag, not a disturbance to learn
        else:
            kx = -ki[0] * eb[0] * h if c[0] else 0.0
            ky = -ki[1] * eb[1] * h if c[1] else 0.0
            kz = -ki[2] * eb[2] * h if c[2] else 0.0
            df = [R[0] * kx + R[1] * ky + R[2] * kz, R[3] * kx + R[4] * ky + R[5] * kz,
                  R[6] * kx + R[7] * ky + R[8] * kz]
        dm = [-ki[3] * ea[0] * h if c[3] else 0.0, -ki[4] * ea[1] * h if c[4] else 0.0,
              0.0 if (not c[5] or turning or abs(rr[3]) > MOVING_SETPOINT) else -ki[5] * ea[2] * h]
        if scale is not _FULL:
            # an axis delivered short: its integrator may only unwind (in the frame of the force integral,
            # the horizontal axes are cut together, so the whole force integral is held to unwinding)
            if scale[0] < 1.0 or scale[1] < 1.0 or scale[2] < 1.0:
                df = [0.0 if d * f > 0.0 else d for d, f in zip(df, fi)]
            dm = [0.0 if (a < 1.0 and d * m > 0.0) else d for a, d, m in zip(scale[3:], dm, mi)]
        fc = self._force_cap
        mc = self._moment_cap
        self.force_integral = [min(max(fi[0] + df[0], -fc), fc), min(max(fi[1] + df[1], -fc), fc),
                               min(max(fi[2] + df[2], -fc), fc)]
        self.moment_integral = [min(max(mi[0] + dm[0], -mc[0]), mc[0]), min(max(mi[1] + dm[1], -mc[1]), mc[1]),
                                min(max(mi[2] + dm[2], -mc[2]), mc[2])]
        # setpoint filter: exact discretisation of the critically damped pair, then the rate limits
        t0, t1, t2 = float(setpoint[0]), float(setpoint[1]), float(setpoint[2])
        # the heading target: psi_ref, or in stabilise the heading the pilot left; unwrapped next to ref[3]
        t3 = ref[3] if self.pilot_heading else ref[3] + wrap_angle(float(setpoint[3]) - ref[3])
        a11, a12, a21, a22 = self._transition(h)
        e0, e1, e2, e3 = ref[0] - t0, ref[1] - t1, ref[2] - t2, ref[3] - t3
        new_ref = [t0 + a11 * e0 + a12 * rr[0], t1 + a11 * e1 + a12 * rr[1], t2 + a11 * e2 + a12 * rr[2],
                   t3 + a11 * e3 + a12 * rr[3]]
        new_rate = [a21 * e0 + a22 * rr[0], a21 * e1 + a22 * rr[1], a21 * e2 + a22 * rr[2], a21 * e3 + a22 * rr[3]]
        limit = self.params.setpoint_speed
        speed2 = new_rate[0] ** 2 + new_rate[1] ** 2 + new_rate[2] ** 2
        if speed2 > limit * limit:
            shrink = limit / math.sqrt(speed2)
            for i in range(3):
                new_rate[i] *= shrink
                new_ref[i] = ref[i] + 0.5 * (rr[i] + new_rate[i]) * h
        yaw_limit = self.params.setpoint_yaw_rate
        if abs(new_rate[3]) > yaw_limit:
            new_rate[3] = math.copysign(yaw_limit, new_rate[3])
            new_ref[3] = ref[3] + 0.5 * (rr[3] + new_rate[3]) * h
        if not self._all_held:
            for i, axis in enumerate((0, 1, 2, 5)):
                if not c[axis]:
                    new_ref[i], new_rate[i] = float(setpoint[i]), 0.0
        # the heading setpoint follows the pilot's turn and the vehicle's coasting after it (the rate term
        # brakes it), and is held where the vehicle comes to rest in yaw
        self.coasting = turning or (self.coasting and abs(nu[5]) > HOLD_RATE)
        if self.coasting:
            new_ref[3], new_rate[3] = float(eta[5]), 0.0
        self.ref, self.ref_rate = new_ref, new_rate

    def _transition(self, h: float):
        """exp(A h) of x'' = -w^2 x - 2 w x' (critically damped), as (a11, a12, a21, a22)."""
        cached = self._phi_cache.get(h)
        if cached is None:
            w = self.params.setpoint_bandwidth
            e = math.exp(-w * h)
            cached = ((1.0 + w * h) * e, h * e, -w * w * h * e, (1.0 - w * h) * e)
            if len(self._phi_cache) < 16:
                self._phi_cache[h] = cached
        return cached
