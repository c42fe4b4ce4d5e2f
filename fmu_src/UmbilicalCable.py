"""UmbilicalCable: FMI 2.0 co-simulation slave of the quasi-static cable core (pythonfmu 0.7).

A thin wrapper: it registers the interface of design.md section 2, the cable parameters and the solver
settings under their core names (core defaults as start values), and calls the core
(tethersim/cores/cable.py). The cable is quasi-static: its outputs are the static solution for the current
inputs (direct feedthrough from end, top, current and length). It solves when its outputs are needed
after an input changed: in doStep (inputs held over the step, so the solution at its end) and lazily
before a getReal, e.g. right after the inputs were set in initialisation mode, so a master can
propagate initial values. Setting an input to the value it already has causes no new solve, so the
sequence of solves (and with it the warm start) is the same as calling the core once per step.

Bundling: as for UnderwaterVehicle.py, the core and the shared FMI plumbing are loaded from files
next to this script under names derived from this module's unique name (see tethersim/fmus/build.py).
"""

import dataclasses
import importlib.util
import math
import sys
from pathlib import Path

from pythonfmu import DefaultExperiment


def _bundled(suffix: str, tree_path: str):
    """The module `<this module>_<suffix>`: the copy next to this file (inside the FMU) or, in the
    source tree, fmu_src/<tree_path>; loaded once per process under that unique name."""
    name = f"{__name__}_{suffix}"
    module = sys.modules.get(name)
    if module is None:
        here = Path(__file__).resolve().parent
        path = here / f"{name}.py"
        if not path.is_file():
            path = here / tree_path
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # registered before running: dataclasses and pickle look it up
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    return module


core = _bundled("core", "tethersim/cores/cable.py")
support = _bundled("support", "tethersim/fmus/slave.py")

# Start values of the end position: a feasible default geometry (span 50 m < length 60 m); a system
# connects end_* to the vehicle's tether point.
INPUTS = (
    ("end_x", "m", "vehicle end position, NED north", 30.0),
    ("end_y", "m", "vehicle end position, NED east", 0.0),
    ("end_z", "m", "vehicle end position, NED down", 40.0),
    ("end_vx", "m/s", "vehicle end velocity, NED north (drag relative to the cable, relative_drag = 1)", 0.0),
    ("end_vy", "m/s", "vehicle end velocity, NED east (drag relative to the cable, relative_drag = 1)", 0.0),
    ("end_vz", "m/s", "vehicle end velocity, NED down (drag relative to the cable, relative_drag = 1)", 0.0),
    ("top_x", "m", "top end (ship/winch) position, NED north", 0.0),
    ("top_y", "m", "top end (ship/winch) position, NED east", 0.0),
    ("top_z", "m", "top end (ship/winch) position, NED down", 0.0),
    ("top_vx", "m/s", "top end velocity, NED north (drag relative to the cable, relative_drag = 1)", 0.0),
    ("top_vy", "m/s", "top end velocity, NED east (drag relative to the cable, relative_drag = 1)", 0.0),
    ("top_vz", "m/s", "top end velocity, NED down (drag relative to the cable, relative_drag = 1)", 0.0),
    ("current_x", "m/s", "uniform current velocity, NED north", 0.0),
    ("current_y", "m/s", "uniform current velocity, NED east", 0.0),
    ("current_z", "m/s", "uniform current velocity, NED down", 0.0),
    ("length", "m", "unstretched deployed length (a winch may drive it), > 0", core.CableParams().length),
)
OUTPUTS = (
    ("end_force_x", "N", "force of the cable ON the vehicle end, NED north"),
    ("end_force_y", "N", "force of the cable ON the vehicle end, NED east"),
    ("end_force_z", "N", "force of the cable ON the vehicle end, NED down"),
    ("top_force_x", "N", "force of the cable ON the top end, NED north"),
    ("top_force_y", "N", "force of the cable ON the top end, NED east"),
    ("top_force_z", "N", "force of the cable ON the top end, NED down"),
    ("end_tension", "N", "tension magnitude at the vehicle end"),
    ("top_tension", "N", "tension magnitude at the top end"),
    ("solver_residual", "m", "miss of the vehicle end by the last solve (shooting residual)"),
    ("solver_iterations", "1", "iterations of the last solve: Newton, and with multiple shooting (the fallback for "
     "folded cables) also those of its hybrid method (0: closed form)"),
)
_AXES = "xyz"
#: The linearisation of the end force for stiffness-aware coupling (computed only when read):
#: F(p, v) ~ F + K (p - p_ref) + C (v - v_ref), K_ij = dF_i/dp_j, C_ij = dF_i/dv_j, with p_ref, v_ref
#: the end position and velocity the force was solved at.
COUPLING_OUTPUTS = (
    tuple((f"end_stiffness_{i}{j}", "N/m", f"stiffness d end_force_{i} / d end_{j} (top end fixed)")
          for i in _AXES for j in _AXES)
    + tuple((f"end_damping_{i}{j}", "N.s/m", f"damping d end_force_{i} / d end_v{j} of the relative drag "
             f"(0 with relative_drag = 0)") for i in _AXES for j in _AXES)
)
REFERENCE_OUTPUTS = (
    tuple((f"end_ref_{a}", "m", f"end position the force and its derivatives belong to, NED {a}") for a in _AXES)
    + tuple((f"end_ref_v{a}", "m/s", f"end velocity the force and its derivatives belong to, NED {a}")
            for a in _AXES)
)
#: The estimated discretisation error of the last solution's forces (the same equations solved again with
#: every step halved: about 4 integrations, so computed only when read).
ERROR_OUTPUTS = (
    ("solver_error_estimate", "N", "estimated discretisation error of the end forces of the last solve (the "
     "larger end; Richardson estimate from a solve at half the steps; 0: closed form)"),
)
#: The cable's shape for viewers (tethersim animate): SHAPE_POINTS points equally spaced in unstretched arc
#: length from the top (point 1) to the vehicle end (point SHAPE_POINTS), NED, and the tension there. A
#: fixed number (FMI 2 has no variable-size outputs): change it here and rebuild for another. Computed only
#: when read (about 90 us: the last integration again, recording its steps, then one short integration
#: per point, in the C kernel).
SHAPE_POINTS = 20
SHAPE_OUTPUTS = tuple(
    (f"shape_{a}_{i}", "m", f"cable point {i} of {SHAPE_POINTS} (1: top, {SHAPE_POINTS}: vehicle end, equally spaced "
     f"in unstretched arc length), NED {a}") for i in range(1, SHAPE_POINTS + 1) for a in _AXES
) + tuple((f"shape_tension_{i}", "N", f"tension at cable point {i} of {SHAPE_POINTS}")
          for i in range(1, SHAPE_POINTS + 1))
#: The inputs the static solution depends on; the velocities only with relative drag.
POSITION_INPUTS = ("top_x", "top_y", "top_z", "end_x", "end_y", "end_z", "current_x", "current_y", "current_z",
                   "length")
VELOCITY_INPUTS = ("top_vx", "top_vy", "top_vz", "end_vx", "end_vy", "end_vz")
SOLVE_INPUTS = POSITION_INPUTS + VELOCITY_INPUTS

# [unit] (None: Integer), meaning, (min, max) as the core validates them (closure of strict bounds).
PARAMETERS = {
    "diameter": ("m", "hydrodynamic diameter d, >= 0", (0.0, None)),
    "wet_weight": ("N/m", "weight in water per unit unstretched length, positive sinks, != 0", (None, None)),
    "EA": ("N", "axial stiffness, >= 0; 0 = inextensible", (0.0, None)),
    "cd_normal": ("1", "normal drag coefficient on the diameter, >= 0", (0.0, None)),
    "cd_tangential": ("1", "tangential drag coefficient on the perimeter pi d, >= 0", (0.0, None)),
    "rho_water": ("kg/m3", "water density, > 0", (0.0, None)),
    "relative_drag": (None, "1 = drag from the water velocity relative to the moving cable, v(s) linear between "
                      "the end velocities; 0 = the current alone, as if the cable were at rest (the paper's "
                      "model)", (0, 1)),
    "position_tolerance": ("m", "solver: largest accepted miss of the vehicle end, > 0", (0.0, None)),
    "force_tolerance": ("1", "solver: converged when the next Newton correction of T(0) is below this fraction "
                        "of |T(0)| (that correction is then applied), > 0", (0.0, None)),
    "max_iterations": (None, "solver: Newton iterations per solve before failing, >= 1", (1, None)),
    "max_step_length": ("m", "solver: largest shooting integration step, > 0", (0.0, None)),
    "turn_per_step": ("rad", "solver: target turning of the tangent per integration step, in (0, 1]",
                      (0.0, 1.0)),
    "load_change_per_step": ("1", "solver: target change of the load over an integration step relative to the "
                             "tension, in (0, 1]", (0.0, 1.0)),
    "max_steps": (None, "solver: integration steps per shooting pass before failing, >= 1", (1, None)),
    "max_integrations": (None, "solver: shooting integrations per solve before failing, >= 1", (1, None)),
    "force_shooting": (None, "solver: 1 = shooting also without current, 0 = closed form then", (0, 1)),
}

#: A solve needing more than this fraction of max_iterations is logged as a warning (close to failing).
ITERATION_WARNING_FRACTION = 0.5


def _fields(cls, skip=()):
    return [f for f in dataclasses.fields(cls) if f.name not in skip]


class UmbilicalCable(support.TethersimSlave):
    """Quasi-static umbilical cable (elastic catenary / shooting with current drag)."""

    description = ("Quasi-static umbilical cable: elastic catenary without current, shooting method with "
                   "normal and tangential current drag; warm-started Newton iteration")
    author = "tethersim"
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=60.0, step_size=0.05)
    core_errors = (core.CableError,)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._solver = None
        self._solved_key = None
        self._failure = None  # (key, message) of the last refused solve
        for name, unit, text, start in INPUTS:
            self.add_input(name, unit, text, start)
        self._param_fields = _fields(core.CableParams, skip=("length",))
        self._setting_fields = _fields(core.SolverSettings)
        knowns = list(SOLVE_INPUTS) + [f.name for f in self._param_fields + self._setting_fields]
        lazy = {**{name: "coupling" for name, _, _ in COUPLING_OUTPUTS},
                **{name: "error" for name, _, _ in ERROR_OUTPUTS},
                **{name: "shape" for name, _, _ in SHAPE_OUTPUTS}}
        for name, unit, text in OUTPUTS + COUPLING_OUTPUTS + REFERENCE_OUTPUTS + ERROR_OUTPUTS + SHAPE_OUTPUTS:
            self.add_output(name, unit, text, depends_on=SOLVE_INPUTS, initial_depends_on=knowns,
                            lazy=lazy.get(name, False))
        defaults = {**dataclasses.asdict(core.CableParams()), **dataclasses.asdict(core.SolverSettings())}
        for f in self._param_fields + self._setting_fields:
            if f.name not in PARAMETERS:
                raise KeyError(f"no unit known for the cable parameter {f.name!r}: add it to UmbilicalCable.py")
            unit, text, (minimum, maximum) = PARAMETERS[f.name]
            self.add_parameter(f.name, unit, text, defaults[f.name], minimum=minimum, maximum=maximum,
                               integer=unit is None)
        self.add_tension_rating()
        self._output_names = tuple(n for n, _, _ in OUTPUTS)
        self._coupling_names = tuple(n for n, _, _ in COUPLING_OUTPUTS)
        self._reference_names = tuple(n for n, _, _ in REFERENCE_OUTPUTS)
        self._shape_names = tuple(n for n, _, _ in SHAPE_OUTPUTS)
        self._solve_inputs = SOLVE_INPUTS
        self._solution = None
        self._validity_warned = False
        self._top_lift_warned = False
        self._ends_together_warned = False

    # -- hooks ---------------------------------------------------------------------------------------
    def _configure(self):
        params = core.CableParams(**{f.name: self.value(f.name) for f in self._param_fields})
        settings = core.SolverSettings(**{f.name: self.value(f.name) for f in self._setting_fields})
        self._solver = core.CableSolver(params, settings)
        self._solved_key = None
        self._failure = None
        self._solution = None
        # without relative drag the velocities change nothing: they do not cause a new solve
        self._solve_inputs = SOLVE_INPUTS if params.relative_drag else POSITION_INPUTS
        self._speed_limit = params.quasi_static_speed

    def _refresh_outputs(self):
        bad = self.first_non_finite(SOLVE_INPUTS)
        if bad is not None:
            self._solved_key = None
            self._nan_outputs()
            raise core.CableParameterError(f"input {bad} is not finite")
        key = self.values(self._solve_inputs)
        if key == self._solved_key:
            return
        if self._failure is not None and self._failure[0] == key:
            raise core.CableError(self._failure[1])  # deterministic: the same solve would fail again
        top, end, current, length = key[0:3], key[3:6], key[6:9], key[9]
        velocities = self.values(VELOCITY_INPUTS)
        try:
            sol = self._solver.solve(top, end, current, length, velocities[0:3], velocities[3:6])
        except core.CableError as exc:
            self._failure = (key, f"{type(exc).__name__}: {exc}")
            self._solved_key = None  # the outputs are NaN now, no longer those of the last solve
            self._nan_outputs()
            raise
        self._solved_key = key
        self._failure = None
        self._solution = sol
        self.publish(self._output_names, (*sol.forces(), sol.residual, sol.iterations))
        self.publish(self._reference_names, end + velocities[3:6])
        self.lazy_outputs_stale()
        self._check_validity(velocities)
        self._check_top_lifted(sol, top)
        self._check_ends_together(sol, top, end)
        self.rate_tension(max(sol.end_tension, sol.top_tension), self._solver.params.EA,
                          lambda: f" (top = {list(top)}, end = {list(end)}, length = {length!r} m)",
                          ("end_x", "end_y", "end_z"))
        limit = self._solver.settings.max_iterations
        # (multiple shooting counts the iterations of its hybrid method from several starts; each start has
        # its own bound, so the count says nothing about being close to failing)
        if sol.method == "shooting" and sol.iterations > ITERATION_WARNING_FRACTION * limit:
            # (a solve can go through several Newton stages, a cold solve's second orientation or a warm solve's
            # continuation, each bounded by max_iterations: the count is their sum and may exceed it)
            self.log_warning(f"cable solve needed {sol.iterations} Newton iterations in all (max_iterations = {limit} "
                             f"bounds each of its stages) "
                             f"(top = {top}, end = {end}, current = {current}, length = {length})")

    def _check_top_lifted(self, sol, top):
        """One Warning per instance when the cable leaves its top end upwards (top_force_z < 0: it lifts
        the top): part of it is then above the top, which for a top at the water surface means a buoyant
        tether floating there, out of the water, and this model has no surface. With the default,
        slightly buoyant tether this happens where the current is too weak to hold the cable down."""
        lift = -self._v["top_force_z"]   # as published (sol.top_force would build an array every step)
        if self._top_lift_warned or lift <= 0.0:
            return
        if not {"end_x", "end_y", "end_z"} <= self._inputs_set:
            return  # start values, not the run's geometry
        self._top_lift_warned = True
        self.log_warning(
            f"the cable rises above its top end (it pulls the top up with {lift:.3g} N; top at "
            f"z = {top[2]:g} m): with the top at the water surface the solution lies partly above it, where "
            f"a buoyant tether (wet_weight = {self._solver.params.wet_weight:g} N/m) would float on the "
            f"surface instead; this cable model has no surface (warned once per run)")

    def _check_ends_together(self, sol, top, end):
        """One Warning per instance when a solve returned the limit of a vanishing span (the ends within
        ENDS_TOGETHER_FRACTION L of each other, where multiple shooting found no solution): its forces are those
        of the cable folded in half, about 8 span/L of the force off, more while relative drag sees the ends move
        (solver_error_estimate says how much)."""
        if self._ends_together_warned or sol.method != "ends together":
            return
        self._ends_together_warned = True
        self.log_warning(
            f"the cable's ends are {sol.residual:.3g} m apart (top = {list(top)}, end = {list(end)}): no solution was "
            f"found for the hairpin between them, so the forces are those of the cable folded in half at its "
            f"free-hanging angle (the limit of ends together), within about {sol.error_estimate:.2g} N; the "
            f"stiffness outputs are 0 (warned once per run)")

    def _check_validity(self, velocities):
        """One Warning per instance when the cable's own motion (end relative to top) is faster than the
        quasi-static model covers (CableParams.quasi_static_speed)."""
        if self._validity_warned:
            return
        dv = [a - b for a, b in zip(velocities[3:6], velocities[0:3])]
        speed = math.sqrt(sum(c * c for c in dv))
        if speed > self._speed_limit:
            self._validity_warned = True
            self.log_warning(
                f"the vehicle end moves at {speed:.3g} m/s relative to the top, faster than the "
                f"{self._speed_limit:.3g} m/s up to which the quasi-static cable holds (where the drag of its "
                f"own motion equals its wet weight, sqrt(|w| / (0.5 rho d Cd_n))): its shape and force are "
                f"those of a cable without inertia; the dynamic cable LumpedMassCable.fmu models this "
                f"(warned once per run)")

    def _fill_lazy_outputs(self, group):
        """The stiffness and damping of the last solution (group "coupling": forward sensitivities of the
        shooting map, one tangent integration), or its error estimate (group "error"); each
        only when a host reads it."""
        sol = self._solution
        if group == "shape":
            names = self._shape_names
            try:
                if sol is None:
                    raise core.CableError("no solution")
                points, tensions = sol.profile(SHAPE_POINTS)
                values = points.ravel().tolist() + [math.hypot(*t) for t in tensions.tolist()]
            except core.CableError as exc:
                values = [math.nan] * len(names)
                if sol is not None:
                    self.log_warning(f"no cable shape for the last solve ({exc}); published as NaN")
            self.publish(names, values)
            return
        if group == "error":
            try:
                value = math.nan if sol is None else sol.error_estimate
            except core.CableError as exc:
                value = math.nan
                self.log_warning(f"no error estimate for the last solve ({exc}); published as NaN")
            self.publish(("solver_error_estimate",), [value])
            return
        if sol is None:
            values = [math.nan] * len(self._coupling_names)
        else:
            try:
                values = sol.stiffness_and_damping()
            except core.CableError as exc:
                values = [0.0] * len(self._coupling_names)
                self.log_warning(f"end stiffness and damping not available ({exc}); published as 0: the force "
                                 f"is held over the step")
        self.publish(self._coupling_names, values)

    def _advance(self, t, h):
        self._refresh_outputs()  # inputs are held over the step: the static solution at its end

    def _core_state(self):
        return {"solver": self._solver.get_state(), "solved_key": self._solved_key, "failure": self._failure}

    def _restore_core_state(self, state):
        self._solver.set_state(state["solver"])
        self._solved_key = state["solved_key"]
        self._failure = state["failure"]
