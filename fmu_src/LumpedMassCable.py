"""LumpedMassCable: FMI 2.0 co-simulation slave of the lumped-mass cable core (MoorDyn; pythonfmu 0.7).

A stand-in for UmbilicalCable with exactly its interface (design.md section 2: the same input and
output names, units and meanings; the cable parameters under the same names) whose model is MoorDyn's
lumped-mass line (tethersim/cores/lumped.py) instead of the quasi-static catenary. Extra parameters:
n_segments, added_mass_normal, damping_ratio, gravity, time_step_fraction, coupling_substeps,
end_node_loads (see tethersim/cores/lumped.py).

Semantics:
  - until the first doStep the outputs follow the inputs: MoorDyn is (re)created at the current
    inputs and its initial state is the static equilibrium there (the master's initial-value
    propagation sees the same forces as from the quasi-static cable);
  - doStep(t, h) moves the ends to the input positions (the values at t + h, as a Gauss-Seidel
    master gives them) on continuous paths and integrates MoorDyn over h; the outputs are the forces
    at t + h. Between steps, setting an input does not change the outputs: the next doStep takes it.
  - the current may change at any doStep: the value given for the step is held over it (zero fluid
    acceleration, MoorDyn's external water kinematics; see tethersim/cores/lumped.py), so the change shows in
    the outputs at t + h, as the quasi-static cable's. In a current at initialisation the line starts
    from the quasi-static cable's shape (tethersim/cores/cable.py, when the build bundles it), settled 10 s
    with the ends held;

  - solver_residual is 0 (the coupled points sit exactly at the inputs), solver_iterations the number
    of MoorDyn internal time steps of the last doStep;
  - the FMU state (get/set/serialize) includes MoorDyn's own serialized state and the current in
    effect (MoorDyn's state does not hold its water kinematics; the core sets them again on restore).
MoorDyn's console output is captured by the core and forwarded to the FMI logger (category logAll).

Bundling: as for UmbilicalCable.py, the core and the shared FMI plumbing are loaded from files next to
this script under names derived from this module's unique name (see tethersim/fmus/build.py). moordyn
itself comes from the host's Python environment (like numpy).
"""

import dataclasses
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
from pythonfmu import DefaultExperiment


def _bundled(suffix: str, tree_path: str):
    """The module `<this module>_<suffix>`: the copy next to this file (inside the FMU) or, in the
    source tree, fmu_src/<tree_path>; loaded once per process under that unique name. (The same
    loader as in UmbilicalCable.py: it cannot be shared, it is what loads the shared code.)"""
    name = f"{__name__}_{suffix}"
    module = sys.modules.get(name)
    if module is None:
        here = Path(__file__).resolve().parent
        path = here / f"{name}.py"
        if not path.is_file():
            path = here / tree_path
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    return module


core = _bundled("core", "tethersim/cores/lumped.py")
support = _bundled("support", "tethersim/fmus/slave.py")
try:
    # The quasi-static cable core gives the initial shape in a current (MoorDyn's own initial condition
    # ignores the current). A build that does not bundle it (fmubuild stages one core per FMU) runs
    # without it and says so in the log when there is a current.
    quasi_static = _bundled("qs", "tethersim/cores/cable.py")
except (OSError, ImportError):
    quasi_static = None

_DEFAULTS = core.LumpedParams()

# Names, units and meanings of design.md section 2 (UmbilicalCable), with its start values.
INPUTS = (
    ("end_x", "m", "vehicle end position, NED north", 30.0),
    ("end_y", "m", "vehicle end position, NED east", 0.0),
    ("end_z", "m", "vehicle end position, NED down", 40.0),
    ("end_vx", "m/s", "vehicle end velocity, NED north (shapes the end's path within a step)", 0.0),
    ("end_vy", "m/s", "vehicle end velocity, NED east (shapes the end's path within a step)", 0.0),
    ("end_vz", "m/s", "vehicle end velocity, NED down (shapes the end's path within a step)", 0.0),
    ("top_x", "m", "top end (ship/winch) position, NED north", 0.0),
    ("top_y", "m", "top end (ship/winch) position, NED east", 0.0),
    ("top_z", "m", "top end (ship/winch) position, NED down", 0.0),
    ("current_x", "m/s", "uniform current velocity, NED north", 0.0),
    ("current_y", "m/s", "uniform current velocity, NED east", 0.0),
    ("current_z", "m/s", "uniform current velocity, NED down", 0.0),
    ("length", "m", "unstretched deployed length (a winch may drive it), > 0", _DEFAULTS.length),
)
OUTPUTS = (
    ("end_force_x", "N", "force of the cable ON the vehicle end, NED north"),
    ("end_force_y", "N", "force of the cable ON the vehicle end, NED east"),
    ("end_force_z", "N", "force of the cable ON the vehicle end, NED down"),
    ("top_force_x", "N", "force of the cable ON the top end, NED north"),
    ("top_force_y", "N", "force of the cable ON the top end, NED east"),
    ("top_force_z", "N", "force of the cable ON the top end, NED down"),
    ("end_tension", "N", "tension magnitude at the vehicle end (magnitude of end_force)"),
    ("top_tension", "N", "tension magnitude at the top end (magnitude of top_force)"),
    ("solver_residual", "m", "miss of the vehicle end (0: MoorDyn's coupled point sits at the input)"),
    ("solver_iterations", "1", "MoorDyn internal time steps of the last doStep"),
)
#: The cable's shape for viewers (tethersim animate), as UmbilicalCable has it: SHAPE_POINTS points equally
#: spaced in unstretched arc length from the top (1) to the vehicle end, NED, and the tension there, linearly
#: interpolated between MoorDyn's nodes (which are equally spaced in unstretched length too); computed only
#: when read.
SHAPE_POINTS = 20
SHAPE_OUTPUTS = tuple(
    (f"shape_{a}_{i}", "m", f"cable point {i} of {SHAPE_POINTS} (1: top, {SHAPE_POINTS}: vehicle end, equally spaced "
     f"in unstretched arc length, between MoorDyn's nodes), NED {a}") for i in range(1, SHAPE_POINTS + 1) for a in "xyz"
) + tuple((f"shape_tension_{i}", "N", f"tension at cable point {i} of {SHAPE_POINTS} (between MoorDyn's nodes)")
          for i in range(1, SHAPE_POINTS + 1))
#: The inputs the outputs depend on directly (as UmbilicalCable declares: the force responds at once to
#: the end position through the stiff end segment; the end velocity only shapes the path in a step).
FEEDTHROUGH = ("top_x", "top_y", "top_z", "end_x", "end_y", "end_z", "current_x", "current_y", "current_z",
               "length")
TOP, END, END_V, CURRENT = INPUTS[6:9], INPUTS[0:3], INPUTS[3:6], INPUTS[9:12]

# [unit] (None: Integer), meaning, (min, max) as the core validates them (closure of strict bounds).
PARAMETERS = {
    "diameter": ("m", "hydrodynamic diameter d, > 0", (0.0, None)),
    "wet_weight": ("N/m", "weight in water per unit unstretched length, positive sinks", (None, None)),
    "EA": ("N", "axial stiffness, > 0 (MoorDyn has no inextensible line)", (0.0, None)),
    "cd_normal": ("1", "normal drag coefficient on the diameter, >= 0", (0.0, None)),
    "cd_tangential": ("1", "tangential drag coefficient on the perimeter pi d, >= 0", (0.0, None)),
    "rho_water": ("kg/m3", "water density, > 0", (0.0, None)),
    "n_segments": (None, "number of MoorDyn line segments, >= 1", (1, None)),
    "added_mass_normal": ("1", "normal added-mass coefficient (MoorDyn Ca), >= 0", (0.0, None)),
    "damping_ratio": ("1", "internal axial damping, fraction of critical (MoorDyn -BA), in [0, 1]", (0.0, 1.0)),
    "gravity": ("m/s2", "gravitational acceleration (mass = wet_weight / gravity + displaced water), > 0",
                (0.0, None)),
    "time_step_fraction": ("1", "MoorDyn time step as a fraction of one segment's axial natural period, "
                                "in (0, 0.2]", (0.0, 0.2)),
    "coupling_substeps": (None, "straight pieces of the vehicle end's Hermite path per doStep, >= 1", (1, None)),
    "end_node_loads": (None, "1: end forces = MoorDyn's coupled-point forces; 0: without the end nodes' drag "
                             "and inertia (faster convergence in fast motion)", (0, 1)),
}
_CORE_FIELDS = [f.name for f in dataclasses.fields(core.LumpedParams) if f.name != "length"]


class LumpedMassCable(support.TethersimSlave):
    """Lumped-mass umbilical cable (MoorDyn), interface of UmbilicalCable."""

    description = ("Lumped-mass umbilical cable: MoorDyn line between two coupled points (top end and "
                   "vehicle end), static initial state, Hermite end path; interface of UmbilicalCable")
    author = "tethersim"
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=60.0, step_size=0.05)
    core_errors = (core.LumpedCableError,)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._cable = None
        self._created_for = None   # the inputs MoorDyn was created and initialised at
        self._stepped = False      # after the first doStep the outputs change only in doStep
        self._params = None
        for name, unit, text, start in INPUTS:
            self.add_input(name, unit, text, start)
        knowns = list(FEEDTHROUGH) + _CORE_FIELDS
        for name, unit, text in OUTPUTS + SHAPE_OUTPUTS:
            self.add_output(name, unit, text, depends_on=FEEDTHROUGH, initial_depends_on=knowns,
                            lazy="shape" if (name, unit, text) in SHAPE_OUTPUTS else False)
        for name in _CORE_FIELDS:
            if name not in PARAMETERS:
                raise KeyError(f"no unit known for the lumped-cable parameter {name!r}: add it to LumpedMassCable.py")
            unit, text, (minimum, maximum) = PARAMETERS[name]
            self.add_parameter(name, unit, text, getattr(_DEFAULTS, name), minimum=minimum, maximum=maximum,
                               integer=unit is None)
        self.add_tension_rating()
        self._output_names = tuple(n for n, _, _ in OUTPUTS)
        self._shape_names = tuple(n for n, _, _ in SHAPE_OUTPUTS)

    def _vector(self, group):
        return self.values(n for n, *_ in group)

    # -- hooks ---------------------------------------------------------------------------------------
    def _configure(self):
        params = core.LumpedParams(length=_DEFAULTS.length, **{n: self.value(n) for n in _CORE_FIELDS})
        if params != self._params:
            self._close()
        self._params = params
        self._stepped = False

    def _create(self):
        """(Re)create MoorDyn at the current inputs, static initial state."""
        key = self.values(n for n, *_ in INPUTS)
        if key == self._created_for and self._cable is not None:
            return
        bad = self.first_non_finite([n for n, *_ in INPUTS])
        if bad is not None:
            raise core.LumpedParameterError(f"input {bad} is not finite")
        self._close()
        params = dataclasses.replace(self._params, length=self.value("length"))
        top, end, current = self._vector(TOP), self._vector(END), self._vector(CURRENT)
        shape = self._initial_shape(params, top, end, current) if any(current) else None
        try:
            self._cable = core.LumpedCable(params, top, end, current, self._vector(END_V), initial_shape=shape)
        finally:
            self._forward_messages()
        self._created_for = key
        self._publish()

    def _initial_shape(self, params, top, end, current):
        """Node positions of the quasi-static cable in the current, or None (logged) without it."""
        if quasi_static is None:
            self.log_warning("this build carries no quasi-static cable core: in the current the lumped cable "
                             "starts from MoorDyn's no-current equilibrium (its held ends take ~1000 s to settle)")
            return None
        # the shape of a cable at rest in the current (relative drag would change nothing: no velocities)
        names = [f.name for f in dataclasses.fields(quasi_static.CableParams) if hasattr(params, f.name)]
        try:
            qs_params = quasi_static.CableParams(**{n: getattr(params, n) for n in names})
            solution = quasi_static.CableSolver(qs_params).solve(top, end, current)
        except quasi_static.CableError as exc:
            self.log_warning(f"no quasi-static initial shape ({exc}); starting from MoorDyn's no-current "
                             "equilibrium")
            return None
        return solution.shape(int(params.n_segments) + 1)

    def _refresh_outputs(self):
        if not self._stepped:
            self._create()

    def _advance(self, t, h):
        if not self._stepped:
            self._create()
        cable = self._cable
        try:
            cable.step(h, self._vector(TOP), self._vector(END), self._vector(END_V), self.value("length"),
                       self._vector(CURRENT))
        finally:
            self._forward_messages()
        self._stepped = True
        self._publish()

    def _publish(self):
        cable = self._cable
        end, top = cable.end_force, cable.top_force
        end_tension, top_tension = float((end @ end) ** 0.5), float((top @ top) ** 0.5)
        self.publish(self._output_names, end.tolist() + top.tolist()
                     + [end_tension, top_tension, 0.0, float(cable.internal_steps)])
        self.lazy_outputs_stale()
        self.rate_tension(max(end_tension, top_tension), self._params.EA, geometry=("end_x", "end_y", "end_z"))

    def _fill_lazy_outputs(self, group):
        """The shape (group "shape"): MoorDyn's node positions and tensions resampled at SHAPE_POINTS points."""
        cable = self._cable
        if cable is None:
            self.publish(self._shape_names, [math.nan] * len(self._shape_names))
            return
        nodes, tensions = cable.node_positions(), cable.node_tensions()
        at = np.linspace(0.0, len(nodes) - 1.0, SHAPE_POINTS)      # the points, in node indices
        index = np.arange(len(nodes), dtype=float)
        points = np.column_stack([np.interp(at, index, nodes[:, a]) for a in range(3)])
        self.publish(self._shape_names, points.ravel().tolist() + np.interp(at, index, tensions).tolist())

    def _forward_messages(self):
        cable = self._cable
        messages = cable.messages if cable is not None else []
        if messages:
            self.log("MoorDyn: " + "\n".join(messages), category="logAll")
            messages.clear()

    def _close(self):
        if self._cable is not None:
            self._cable.close()
        self._cable = None
        self._created_for = None

    def _core_state(self):
        return {"cable": None if self._cable is None else self._cable.get_state(),
                "created_for": self._created_for, "stepped": self._stepped}

    def _restore_core_state(self, state):
        saved = state["cable"]
        if saved is None:
            self._close()
        elif self._cable is not None:
            self._cable.set_state(saved)   # same parameters (see _configure): restore in place
        else:
            self._close()
            params = dataclasses.replace(self._params, length=saved["length"])
            self._cable = core.LumpedCable.from_state(params, saved)
            self._forward_messages()
        self._created_for = state["created_for"]
        self._stepped = state["stepped"]

    def terminate(self):
        super().terminate()
        self._close()
