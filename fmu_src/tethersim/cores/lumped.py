"""Lumped-mass umbilical cable: MoorDyn (PyPI ``moordyn`` 2.x, MoorDyn-C) behind the cable contract.

The dynamic counterpart of the quasi-static cable core (tethersim/cores/cable.py): one MoorDyn line of
``n_segments`` segments between two MoorDyn "Coupled" points, the top end (ship/winch) and the
vehicle end. Each step moves both points along a path that is continuous in position (no jump of a
stiff end segment, which would kick the force), from where they were to the new input positions:

  - the vehicle end follows the cubic Hermite curve through (position, velocity) at the start and
    at the end of the step, split into ``coupling_substeps`` straight pieces (MoorDyn moves a coupled
    point on a straight line with constant velocity during one call of its Step);
  - the top end (no velocity input) moves on the straight line between its two positions.

Inputs are understood as the values at the END of the step (as the quasi-static core solves at the
inputs it is given): a Gauss-Seidel master stepping the vehicle first hands over x(t + h).

Parameter mapping onto MoorDyn's line type (MoorDyn v2 input file, section LINE TYPES):
    Diam  = diameter [m]
    Mass/m [kg/m] = wet_weight / gravity + rho_water pi diameter^2 / 4   (MoorDyn subtracts buoyancy
                    itself, so its weight in water is exactly wet_weight, whatever gravity is)
    EA    = EA [N] (> 0: MoorDyn has no inextensible line)
    BA/-zeta = -damping_ratio (MoorDyn's internal axial damping as a fraction of critical)
    Cd = cd_normal, CdAx = cd_tangential (on the perimeter pi d, as in tethersim.cores.cable), Ca = added_mass_normal
    UnstrLen = length, NumSegs = n_segments, rho = rho_water, g = gravity.
Frames: tethersim works in NED (z down); MoorDyn's earth frame is z up with z = 0 at the surface. The
map is the 180 degree rotation about x, (x, y, z) -> (x, -y, -z), plus a shift of DEPTH_OFFSET down
so that a cable hanging from the surface stays under MoorDyn's surface; the problem (uniform
current, no waves, no seabed within SEABED_DEPTH) does not depend on where it sits.

Current: a uniform current that may change at any step, through MoorDyn's externally driven water
kinematics (input option ``WaveKin 1`` = WAVES_EXTERNAL, ``Currents 0``; read in the MoorDyn v2.7.1
source, Waves/WaveOptions.hpp, and measured with moordyn 2.7.2: for a constant current the forces are
bitwise those of the steady profile ``Currents 1`` used before, tests/test_lumped.py). After Init, ExternalWaveKinInit counts the points MoorDyn wants kinematics at
(every line node, the two coupled points and the ground body) and ExternalWaveKinSet gives them all the
same velocity and zero acceleration. MoorDyn holds what it is given until the next call: its
ExternalWaveKinSet ignores the time argument (MoorDyn2.hpp: ``waves->setWaveKinematics(U, Ud)``, no
interpolation) and, with no current file and no waves of its own, ``Waves::updateWaves`` leaves the
values alone. Chosen timing: the current given to step() is set before the step and held over it (like
every other input, the value at the end of the step), with zero acceleration. So a change at a
communication point acts from that point on, as drag only, and the end force at t + h already feels it,
which is what the quasi-static cable (drag of a constant current, no fluid inertia) does with the same
input. A linear ramp over the step with its acceleration would add the Froude-Krylov and added-mass
push of an accelerating water mass, which neither the quasi-static cable nor the vehicle model has.
MoorDyn's serialized state does not contain the water kinematics (MoorDyn::Serialize stores the point
count npW, the integrator and the bodies, rods, points and lines), so get_state() keeps the current and
set_state() gives it to MoorDyn again.

End forces (end_node_loads = 1, the default): MoorDyn's forces on the two coupled points, i.e. the
tension of the end segment plus the weight, drag and inertia of the half segment lumped at the end
node. The drag and inertia terms belong to a half segment the model moves rigidly with the vehicle;
they are right in a steady current but converge slowly (O(1/n_segments)) when the vehicle end moves
fast. end_node_loads = 0 leaves them out (end-segment tension plus the half segment's weight in
water). Measured, both the same at rest without current; in a uniform current at rest, 50 segments,
relative end-force error 3.6e-3 (1) against 2.0e-2 (0); heave 2 m in 4 s, peak end tension /
quasi-static peak at 20, 50, 100 segments: 4.69, 2.19, 1.26 (1) against 1.24, 0.93, 0.96 (0).

Initial state: MoorDyn's dynamic-relaxation initial condition (ICgenDynamic 1, threshold IC_THRESHOLD,
at most IC_MAX_TIME) for the ends held at their initial positions: the static equilibrium WITHOUT the
current (MoorDyn 2.7.2 generates initial conditions without water kinematics, "No Waves or Currents"
in its log, and the external kinematics can only be given after Init; in a current, held ends then
drift to the steady state over some 1000 s). Or, given initial_shape (node positions, e.g. of the
quasi-static cable in the current), the nodes start there at rest, set through MoorDyn's serialized
state (layout checked, see _set_shape), and settle for SHAPE_SETTLE_TIME with the ends held (in the
current).

State: get_state()/set_state() use MoorDyn's own serialization (MoorDyn_Serialize/Deserialize: node
positions and velocities of every line and point) plus the little Python state held here (the current
among it, see above).

cmoordyn 2.7.2 returns None without a new reference from SetLineUnstretchedLength(Vel) and Deserialize
(measured: sys.getrefcount(None) falls by one per call; cmoordyn.cpp line_set_ulen/line_set_ulenv/
deserialize ``return Py_None;``). Two calls per step brought the reference count of None to zero after
a few thousand steps in Python 3.11 and aborted the process ("none_dealloc"); _call_none gives the
references back.

MoorDyn writes to the process's stdout/stderr while it reads its input file (before any verbosity
can be set); that output is captured at file-descriptor level and kept in ``messages`` (the FMU
forwards it to the FMI logger). Afterwards its console verbosity is set to none.

This module is one self-contained file (stdlib, numpy, moordyn): the FMU build bundles it under a
project-unique name, like the other cores.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import shutil
import struct
import sys
import tempfile
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

__all__ = ["LumpedCableError", "LumpedParameterError", "LumpedStepError", "LumpedParams", "LumpedCable",
           "STATE_FORMAT"]

#: [m] shift of the whole cable below MoorDyn's free surface (see the module docstring).
DEPTH_OFFSET = 100.0
#: [m] MoorDyn water depth (seabed), far below any tethered-vehicle case.
SEABED_DEPTH = 1.0e5
#: MoorDyn initial-condition generation: relative tension change threshold and longest relaxation [s]
#: (measured: 1e-5 gives the static end force to 0.02 % at 50 segments, MoorDyn's default 1e-3 to 70 %).
IC_THRESHOLD = 1.0e-5
IC_MAX_TIME = 200.0
#: [m] largest distance of a given initial shape's first/last node from the top/end position.
SHAPE_END_TOLERANCE = 1.0e-6
#: [s] MoorDyn time with the ends held after a given initial shape was set. Measured (3-D case in a
#: 0.18 m/s current, 50 segments, quasi-static shape): end-force error against the quasi-static cable
#: 97 % right after setting it (the chords of the curved shape leave the stiff segments short by
#: ~1e-5 m), 1.6 % after 1 s, 0.8 % after 2 s, 0.6 % after 5 s, 0.4 % after 20 s (settled from the
#: no-current state instead: 0.36 % after 1000 s).
SHAPE_SETTLE_TIME = 10.0
#: Layout version of get_state()'s dict (3: MoorDyn driven with external water kinematics).
STATE_FORMAT = 3

_ERR = 3  # MoorDyn console verbosity levels (moordyn.LEVEL_*), repeated to log without importing it
_NO_OUTPUT = 4096


class LumpedCableError(Exception):
    """Base of all errors of the lumped-mass cable."""


class LumpedParameterError(LumpedCableError, ValueError):
    """Bad, non-physical or non-finite parameter or input."""


class LumpedStepError(LumpedCableError):
    """MoorDyn failed (could not read its input, diverged, NaN); the message holds its output."""


@dataclass(frozen=True)
class LumpedParams:
    """Parameters. The first seven have the names and defaults of tethersim.cores.cable.CableParams.

    length [m] unstretched length, > 0;  diameter [m] > 0;  wet_weight [N/m] weight in water per
    unit length, positive sinks, and wet_weight / gravity + rho_water pi d^2 / 4 > 0 (MoorDyn needs a
    positive mass);  EA [N] axial stiffness, > 0;  cd_normal, cd_tangential [1] >= 0;  rho_water
    [kg/m3] > 0;  n_segments [1] >= 1;  added_mass_normal [1] >= 0 (MoorDyn Ca);  damping_ratio [1]
    internal axial damping as a fraction of critical, in [0, 1];  gravity [m/s2] > 0;
    time_step_fraction [1] MoorDyn's internal time step as a fraction of the natural period of one
    segment (mass of a node with added mass on the axial stiffness EA / segment length), in (0, 0.2];
    coupling_substeps [1] >= 1 straight pieces of the vehicle end's Hermite path per step;
    end_node_loads [1] 1: the end forces are MoorDyn's coupled-point forces, 0: without the end nodes'
    drag and inertia (see the module docstring).
    """

    length: float = 60.0
    diameter: float = 0.0076
    wet_weight: float = -0.034
    EA: float = 1.0e5
    cd_normal: float = 1.2
    cd_tangential: float = 0.015
    rho_water: float = 1025.0
    n_segments: int = 50
    added_mass_normal: float = 1.0
    damping_ratio: float = 0.8
    gravity: float = 9.80665
    time_step_fraction: float = 0.05
    coupling_substeps: int = 4
    end_node_loads: int = 1

    def __post_init__(self):
        positive = ("length", "diameter", "EA", "rho_water", "gravity")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise LumpedParameterError(f"{f.name} = {value!r}: must be a finite number")
            if f.name in positive and not value > 0:
                raise LumpedParameterError(f"{f.name} = {value!r}: must be > 0")
        for name in ("cd_normal", "cd_tangential", "added_mass_normal"):
            if getattr(self, name) < 0:
                raise LumpedParameterError(f"{name} = {getattr(self, name)!r}: must be >= 0")
        for name in ("n_segments", "coupling_substeps"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise LumpedParameterError(f"{name} = {value!r}: must be an integer >= 1")
        if self.end_node_loads not in (0, 1):
            raise LumpedParameterError(f"end_node_loads = {self.end_node_loads!r}: must be 0 or 1")
        if not 0.0 <= self.damping_ratio <= 1.0:
            raise LumpedParameterError(f"damping_ratio = {self.damping_ratio!r}: must be in [0, 1]")
        if not 0.0 < self.time_step_fraction <= 0.2:
            raise LumpedParameterError(f"time_step_fraction = {self.time_step_fraction!r}: must be in (0, 0.2]")
        if not self.mass_per_length > 0:
            raise LumpedParameterError(
                f"wet_weight = {self.wet_weight!r}: the mass per length wet_weight / gravity + rho_water pi "
                f"diameter^2 / 4 = {self.mass_per_length!r} kg/m must be > 0")

    @property
    def mass_per_length(self) -> float:
        """[kg/m] mass per unstretched length in air, as MoorDyn takes it."""
        return self.wet_weight / self.gravity + self.rho_water * math.pi * self.diameter ** 2 / 4.0

    @property
    def time_step(self) -> float:
        """[s] MoorDyn's internal time step dtM (explicit RK2; see time_step_fraction)."""
        segment = self.length / self.n_segments
        node_mass = (self.mass_per_length + self.added_mass_normal * self.rho_water * math.pi
                     * self.diameter ** 2 / 4.0) * segment
        return self.time_step_fraction * 2.0 * math.pi * math.sqrt(node_mass * segment / self.EA)


def _to_moordyn(p) -> list[float]:
    """NED [m] -> MoorDyn earth frame (z up), shifted DEPTH_OFFSET down."""
    return [float(p[0]), -float(p[1]), -float(p[2]) - DEPTH_OFFSET]


def _vel_to_moordyn(v) -> list[float]:
    return [float(v[0]), -float(v[1]), -float(v[2])]


def _force_to_ned(f) -> np.ndarray:
    return np.array([f[0], -f[1], -f[2]], float)


def _finite3(name: str, value) -> np.ndarray:
    a = np.asarray(value, float).reshape(3)
    if not np.all(np.isfinite(a)):
        raise LumpedParameterError(f"{name} = {a.tolist()!r}: must be finite")
    return a


@contextlib.contextmanager
def _captured_output(sink: list[str]):
    """Capture what C code writes to file descriptors 1 and 2 (MoorDyn's std::cout/cerr) into sink."""
    libc = ctypes.CDLL(None)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    libc.fflush(None)
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            libc.fflush(None)
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            text = tmp.read().decode("utf-8", "replace")
            sink.extend(line for line in text.replace("\r", "\n").splitlines() if line.strip())


def _offsets(data: bytes, pattern: bytes) -> list[int]:
    """Every (also overlapping) offset of pattern in data."""
    found, start = [], data.find(pattern)
    while start != -1:
        found.append(start)
        start = data.find(pattern, start + 1)
    return found


_LOST_NONE: dict = {}   # cmoordyn function name -> references to None it loses per call (see the docstring)


def _call_none(function, *args) -> None:
    """Call a moordyn function that returns None and give back the references to None it loses
    (measured on the first use of each function: the larger count of two calls, as giving back too
    many is harmless and too few is not; the three functions used here are idempotent for the same
    arguments; 0 for a fixed cmoordyn or an immortal None)."""
    name = function.__name__
    lost = _LOST_NONE.get(name)
    if lost is None:
        counts = []
        for _ in range(2):
            before = sys.getrefcount(None)
            function(*args)
            counts.append(before - sys.getrefcount(None))
        _LOST_NONE[name] = max(0, *counts)
        give_back = 2 * _LOST_NONE[name]
    else:
        function(*args)
        give_back = lost
    for _ in range(give_back):
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(None))


def _moordyn_substeps(dt: float, dtm: float) -> int:
    """Number of internal time steps MoorDyn takes for one Step call of dt [s]: full steps of dtM,
    then the remainder (the loop of moordyn::MoorDyn::Step, replayed in the same arithmetic)."""
    remaining, count = dt, 0
    while remaining > 0.0:
        remaining -= min(dtm, remaining)
        count += 1
    return count


def hermite(p0, v0, p1, v1, h: float, s: float) -> np.ndarray:
    """Cubic Hermite position at fraction s in [0, 1] of a step of h [s] from (p0, v0) to (p1, v1)."""
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0 + (-2 * s3 + 3 * s2) * p1
            + (s3 - s2) * h * v1)


class LumpedCable:
    """One MoorDyn lumped-mass line between the top end and the vehicle end.

    LumpedCable(params, top, end, current=(0, 0, 0), end_velocity=(0, 0, 0)): creates MoorDyn in a
    private temporary folder (its input file) and finds the static initial state with both ends held
    at top [m, NED] and end [m, NED]; current [m/s, NED] is the uniform current from then on.
    Call close() when done (also on garbage collection).

    step(h, top, end, end_velocity, length=None, current=None): advance h [s]; the inputs are the
    values at the end of the step (current None: unchanged; a new current is held over the step, see
    the module docstring). Afterwards end_force, top_force [N, NED] are the forces of the cable ON the
    vehicle end / ON the top end, internal_steps the number of MoorDyn time steps of that step.
    """

    def __init__(self, params: LumpedParams = LumpedParams(), top=(0.0, 0.0, 0.0), end=(30.0, 0.0, 40.0),
                 current=(0.0, 0.0, 0.0), end_velocity=(0.0, 0.0, 0.0), *, initial_shape=None,
                 _state: dict | None = None):
        import moordyn  # here, not at import: the FMU can then report a missing moordyn as an error

        self._md = moordyn
        self.params = params
        self._top = _finite3("top", top)
        self._end = _finite3("end", end)
        self._end_v = _finite3("end_velocity", end_velocity)
        self.current = _finite3("current", current)
        self.length = float(params.length)
        self.time = 0.0
        self.internal_steps = 0
        self.messages: list[str] = []
        self._system = None
        self._line = None
        self._dir = Path(tempfile.mkdtemp(prefix="tethersim_lumped_"))
        try:
            path = self._write_input()
            with _captured_output(self.messages):
                system = moordyn.Create(str(path))
            if system is None:
                raise LumpedStepError("MoorDyn could not read its input file: " + " | ".join(self.messages[-5:]))
            self._system = system
            moordyn.SetVerbosity(system, _NO_OUTPUT)
            shape = None if initial_shape is None else self._checked_shape(initial_shape)
            init = moordyn.Init if shape is None else moordyn.Init_NoIC   # no IC solve: the shape is given
            with _captured_output(self.messages):
                status = init(system, self._coupled(self._top, self._end), [0.0] * 6)
            if status != 0:
                raise LumpedStepError(f"MoorDyn initialisation failed (error {status}): "
                                      + " | ".join(self.messages[-5:]))
            self._line = moordyn.GetLine(system, 1)
            self._kinematics_points = self._init_water_kinematics()
            if _state is None:
                self._set_water_kinematics(self.current)
                if shape is not None:
                    self._set_shape(shape)
                    # the chords of a curved continuum shape are a little short for the stiff segments:
                    # let the line settle with the ends held (see SHAPE_SETTLE_TIME), then start at t = 0
                    self._forces = self._call_step(self._top, self._end, [0.0] * 6, SHAPE_SETTLE_TIME)
                else:
                    self._forces = self._call_step(self._top, self._end, [0.0] * 6, 0.0)
                self._read_end_loads()
            else:
                self.set_state(_state)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------------------------------------
    def _write_input(self) -> Path:
        p = self.params
        top, end = _to_moordyn(self._top), _to_moordyn(self._end)
        text = f"""--------------------- MoorDyn Input File ------------------------------------
tethersim lumped-mass umbilical cable (written by tethersim.cores.lumped)
---------------------- LINE TYPES -----------------------------------------------------
TypeName  Diam  Mass/m  EA  BA/-zeta  EI  Cd  Ca  CdAx  CaAx
(name)  (m)  (kg/m)  (N)  (N-s/-)  (N-m^2)  (-)  (-)  (-)  (-)
tether  {p.diameter!r}  {p.mass_per_length!r}  {p.EA!r}  {-p.damping_ratio!r}  0.0  {p.cd_normal!r}  {p.added_mass_normal!r}  {p.cd_tangential!r}  0.0
---------------------- POINTS ---------------------------------------------------------
ID  Attachment  X  Y  Z  Mass  Volume  CdA  Ca
(#)  (word/ID)  (m)  (m)  (m)  (kg)  (m^3)  (m^2)  (-)
1  Coupled  {top[0]!r}  {top[1]!r}  {top[2]!r}  0  0  0  0
2  Coupled  {end[0]!r}  {end[1]!r}  {end[2]!r}  0  0  0  0
---------------------- LINES ----------------------------------------------------------
ID  LineType  AttachA  AttachB  UnstrLen  NumSegs  LineOutputs
(#)  (name)  (ID)  (ID)  (m)  (-)  (-)
1  tether  1  2  {self.length!r}  {int(p.n_segments)}  -
---------------------- OPTIONS --------------------------------------------------------
0  writeLog
{p.time_step!r}  dtM
{p.gravity!r}  g
{p.rho_water!r}  rho
{SEABED_DEPTH!r}  WtrDpth
1  WaveKin
0  Currents
1  ICgenDynamic
{IC_THRESHOLD!r}  threshIC
{IC_MAX_TIME!r}  TmaxIC
1  disableOutput
1  disableOutTime
------------------------- need this line ----------------------------------------------
"""
        path = self._dir / "tether.txt"
        path.write_text(text)
        return path

    def _init_water_kinematics(self) -> int:
        """Ask MoorDyn for its external water-kinematics points (after Init); returns their number."""
        md = self._md
        try:
            md.ExternalWaveKinInit(self._system)
            # (moordyn 2.7.2's ExternalWaveKinGetN returns ExternalWaveKinInit's error code, not the count)
            n = len(md.ExternalWaveKinGetCoordinates(self._system))
        except RuntimeError as exc:
            raise LumpedStepError(f"MoorDyn refused external water kinematics: {exc}") from None
        if n < int(self.params.n_segments) + 1:
            raise LumpedStepError(f"MoorDyn asks for water kinematics at {n} points, fewer than the "
                                  f"{int(self.params.n_segments) + 1} line nodes (another MoorDyn version?)")
        return n

    def _set_water_kinematics(self, current: np.ndarray) -> None:
        """The uniform current [m/s, NED] at every MoorDyn kinematics point, zero acceleration; MoorDyn
        holds it until the next call (see the module docstring)."""
        u = _vel_to_moordyn(current)
        n = self._kinematics_points
        try:
            status = self._md.ExternalWaveKinSet(self._system, [u] * n, [[0.0, 0.0, 0.0]] * n, self.time)
        except (RuntimeError, ValueError) as exc:
            raise LumpedStepError(f"MoorDyn refused the current {current.tolist()!r}: {exc}") from None
        if status != 0:
            raise LumpedStepError(f"MoorDyn refused the current {current.tolist()!r} (error {status})")
        self.current = np.array(current, float)

    @staticmethod
    def _coupled(top, end) -> list[float]:
        return _to_moordyn(top) + _to_moordyn(end)

    def _call_step(self, top, end, velocities, dt) -> np.ndarray:
        try:
            f = self._md.Step(self._system, self._coupled(top, end), velocities, self.time, dt)
        except RuntimeError as exc:
            raise LumpedStepError(f"MoorDyn step from t = {self.time!r} s over {dt!r} s failed: {exc}") from None
        f = np.asarray(f, float)
        if not np.all(np.isfinite(f)):
            raise LumpedStepError(f"MoorDyn returned non-finite forces at t = {self.time!r} s")
        return f

    # ------------------------------------------------------------------------------------------------
    @property
    def top_force(self) -> np.ndarray:
        """[N, NED] force of the cable ON the top end (see end_node_loads in the module docstring)."""
        return self.top_node_force if self.params.end_node_loads else self._end_loads[0].copy()

    @property
    def end_force(self) -> np.ndarray:
        """[N, NED] force of the cable ON the vehicle end (see end_node_loads in the module docstring)."""
        return self.end_node_force if self.params.end_node_loads else self._end_loads[1].copy()

    @property
    def top_node_force(self) -> np.ndarray:
        """[N, NED] MoorDyn's force on the coupled top point (end node's drag and inertia included)."""
        return _force_to_ned(self._forces[0:3])

    @property
    def end_node_force(self) -> np.ndarray:
        """[N, NED] MoorDyn's force on the coupled vehicle-end point (end node's drag and inertia included)."""
        return _force_to_ned(self._forces[3:6])

    def _read_end_loads(self) -> None:
        md, line, n = self._md, self._line, int(self.params.n_segments)
        top = _force_to_ned(md.GetLineNodeTen(line, 0)) + _force_to_ned(md.GetLineNodeWeight(line, 0))
        end = -_force_to_ned(md.GetLineNodeTen(line, n)) + _force_to_ned(md.GetLineNodeWeight(line, n))
        if not (np.all(np.isfinite(top)) and np.all(np.isfinite(end))):
            raise LumpedStepError(f"MoorDyn returned non-finite tensions at t = {self.time!r} s")
        self._end_loads = (top, end)

    def node_positions(self) -> np.ndarray:
        """(n_segments + 1, 3) [m, NED] node positions from the top to the vehicle end."""
        n = int(self.params.n_segments)
        pts = [self._md.GetLineNodePos(self._line, i) for i in range(n + 1)]
        return np.array([[p[0], -p[1], -(p[2] + DEPTH_OFFSET)] for p in pts], float)

    def node_tensions(self) -> np.ndarray:
        """(n_segments + 1,) [N] tension magnitudes at the nodes from the top to the vehicle end (MoorDyn's
        GetLineNodeTen: the end segments' tensions at the end nodes, the mean of the two adjacent segments'
        inside)."""
        n = int(self.params.n_segments)
        return np.array([float(np.linalg.norm(self._md.GetLineNodeTen(self._line, i))) for i in range(n + 1)])

    def step(self, h: float, top, end, end_velocity, length: float | None = None,
             current=None) -> None:
        """Advance h [s] with the ends reaching top, end [m, NED] (end moving at end_velocity [m/s])
        at the end of the step; length [m] the unstretched length then (None: unchanged); current
        [m/s, NED] the uniform current over the step (None: unchanged).
        On LumpedCableError the state is unchanged."""
        if not (math.isfinite(h) and h > 0.0):
            raise LumpedParameterError(f"step size h = {h!r}: must be finite and > 0")
        top1, end1 = _finite3("top", top), _finite3("end", end)
        v1 = _finite3("end_velocity", end_velocity)
        new_current = self.current if current is None else _finite3("current", current)
        new_length = self.length if length is None else float(length)
        if not (math.isfinite(new_length) and new_length > 0.0):
            raise LumpedParameterError(f"length = {length!r}: must be finite and > 0")
        saved = self.get_state()
        try:
            if np.any(new_current != self.current):
                self._set_water_kinematics(new_current)
            self._advance(h, top1, end1, v1, new_length)
        except BaseException:
            self.set_state(saved)
            raise

    def _advance(self, h, top1, end1, v1, new_length):
        md = self._md
        # A winch: MoorDyn changes the length at a rate over the step; a jump of the segment lengths
        # would read as a strain rate in its internal damping (measured: 1 mm of 60 m in one jump drops
        # the end force from 1.25 N to 0.2 N for seconds).
        _call_none(md.SetLineUnstretchedLengthVel, self._line, (new_length - self.length) / h)
        n = int(self.params.coupling_substeps)
        top0, end0, v0 = self._top, self._end, self._end_v
        dt = h / n
        top_v = _vel_to_moordyn((top1 - top0) / h)
        steps = 0
        t0 = self.time
        a = end0
        for i in range(n):
            b = end1 if i == n - 1 else hermite(end0, v0, end1, v1, h, (i + 1) / n)
            top_a = top0 + (top1 - top0) * (i / n)
            velocities = top_v + _vel_to_moordyn((b - a) / dt)
            self.time = t0 + i * dt
            self._forces = self._call_step(top_a, a, velocities, dt)
            steps += _moordyn_substeps(dt, self.params.time_step)
            a = b
        self.time = t0 + h
        if new_length != self.length:
            _call_none(md.SetLineUnstretchedLength, self._line, new_length)   # exactly the input, no drift
        _call_none(md.SetLineUnstretchedLengthVel, self._line, 0.0)
        self._read_end_loads()
        self._top, self._end, self._end_v = top1, end1, v1
        self.length = new_length
        self.internal_steps = steps

    def _checked_shape(self, initial_shape) -> np.ndarray:
        n = int(self.params.n_segments)
        shape = np.asarray(initial_shape, float)
        if shape.shape != (n + 1, 3) or not np.all(np.isfinite(shape)):
            raise LumpedParameterError(f"initial_shape: must be finite, ({n + 1}, 3) [m, NED] node positions "
                                       f"from the top to the end, got shape {shape.shape}")
        for name, given, node in (("top", self._top, shape[0]), ("end", self._end, shape[-1])):
            if np.linalg.norm(node - given) > SHAPE_END_TOLERANCE:
                raise LumpedParameterError(f"initial_shape: its {name} node {node.tolist()!r} is not at the "
                                           f"{name} position {given.tolist()!r}")
        return shape

    def _set_shape(self, shape: np.ndarray) -> None:
        """Put the internal nodes at shape (NED) at rest, through MoorDyn's serialized state: each
        internal node appears there as its position followed by its velocity (6 little-endian doubles,
        as measured with moordyn 2.7.2) and once more as its position. The result is checked node by
        node, so another layout raises LumpedStepError instead of starting from a wrong state."""
        md, line, n = self._md, self._line, int(self.params.n_segments)
        original = bytes(md.Serialize(self._system))
        blob = bytearray(original)
        for i in range(1, n):
            old_r, old_v = md.GetLineNodePos(line, i), md.GetLineNodeVel(line, i)
            both, alone = struct.pack("<6d", *old_r, *old_v), struct.pack("<3d", *old_r)
            at_both, at_alone = _offsets(original, both), _offsets(original, alone)
            if len(at_both) != 1 or len(at_alone) != 2 or at_both[0] not in at_alone:
                raise LumpedStepError(f"cannot set the initial shape: node {i} is not found as expected in "
                                      "MoorDyn's serialized state (another MoorDyn version?)")
            # + 0.0 turns -0.0 into 0.0: MoorDyn's own encoding of reals reads the IEEE bytes of -0.0 as
            # -1.1e-308 (measured), of every other value used here as the value itself
            new_r = struct.pack("<3d", *(x + 0.0 for x in _to_moordyn(shape[i])))
            for offset in at_alone:   # written into a copy: later searches still see the original
                blob[offset:offset + 24] = new_r
            blob[at_both[0] + 24:at_both[0] + 48] = struct.pack("<3d", 0.0, 0.0, 0.0)
        _call_none(md.Deserialize, self._system, bytes(blob))
        got = np.array([md.GetLineNodePos(line, i) for i in range(1, n)], float)
        want = np.array([_to_moordyn(p) for p in shape[1:n]], float)
        if not np.array_equal(got, want):
            raise LumpedStepError("cannot set the initial shape: MoorDyn did not take the node positions")

    @classmethod
    def from_state(cls, params: LumpedParams, state: dict) -> "LumpedCable":
        """A new instance continuing exactly from get_state() of one with the same params.
        It pays MoorDyn's initial-condition solve first: initialised with Init_NoIC instead, the
        deserialized line continues only to rounding (measured 2e-15 N after a few steps)."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise LumpedParameterError("not a state of tethersim.cores.lumped.LumpedCable")
        return cls(params, state["top"], state["end"], state["current"], state["end_velocity"], _state=state)

    # ------------------------------------------------------------------------------------------------
    def get_state(self) -> dict:
        """Picklable copy of everything that affects later results (MoorDyn's serialized state too)."""
        return {"format": STATE_FORMAT, "moordyn": bytes(self._md.Serialize(self._system)),
                "time": self.time, "top": self._top.copy(), "end": self._end.copy(),
                "end_velocity": self._end_v.copy(), "length": self.length, "forces": self._forces.copy(),
                "end_loads": (self._end_loads[0].copy(), self._end_loads[1].copy()),
                "internal_steps": self.internal_steps, "current": self.current.copy()}

    def set_state(self, state: dict) -> None:
        """Restore a state of get_state() of an instance with the same parameters (any current:
        MoorDyn's serialized state holds no water kinematics, the current is set again here)."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise LumpedParameterError("not a state of tethersim.cores.lumped.LumpedCable (format "
                                       f"{state.get('format') if isinstance(state, dict) else type(state)!r})")
        if state["length"] != self.length:
            _call_none(self._md.SetLineUnstretchedLength, self._line, state["length"])
        _call_none(self._md.Deserialize, self._system, state["moordyn"])
        self.time = float(state["time"])
        self._set_water_kinematics(np.array(state["current"], float))
        self._top = np.array(state["top"], float)
        self._end = np.array(state["end"], float)
        self._end_v = np.array(state["end_velocity"], float)
        self.length = float(state["length"])
        self._forces = np.array(state["forces"], float)
        self._end_loads = (np.array(state["end_loads"][0], float), np.array(state["end_loads"][1], float))
        self.internal_steps = int(state["internal_steps"])

    def close(self) -> None:
        """Free the MoorDyn instance and its temporary folder (idempotent)."""
        system, self._system = self._system, None
        if system is not None:
            with contextlib.suppress(Exception), _captured_output(self.messages):
                self._md.Close(system)
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None

    def __del__(self):
        with contextlib.suppress(Exception):
            self.close()
