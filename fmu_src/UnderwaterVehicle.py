"""UnderwaterVehicle: FMI 2.0 co-simulation slave of the 6-DOF vehicle core (pythonfmu 0.7).

A thin wrapper: it registers the interface of design.md section 2, every vehicle parameter under its
flat name (core defaults as start values), the initial state x0 .. r0 and sub_step, and calls the core
(tethersim/cores/vehicle.py). doStep advances the vehicle over the communication step with the inputs held
(RK4 sub-steps inside the core). Its outputs do not depend directly on any input. With the optional
coupling inputs (cable_stiffness_<ij>, cable_damping_<ij>, cable_ref_*: the cable's derivatives and the
point they belong to) the cable force follows the tether point within the step instead of being held.

Bundling: the build (tethersim/fmus/build.py) stores this script as `<unique name>.py` in the FMU's
resources and the core and the shared FMI plumbing (tethersim/fmus/slave.py) beside it as
`<unique name>_core.py` and `<unique name>_support.py`; _bundled() loads them by file path under those
names, so neither an installed or imported `tethersim` nor another FMU's modules are ever used. Run from
the source tree (wrapper tests), the same names are loaded from fmu_src/tethersim/.
"""

import importlib.util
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


core = _bundled("core", "tethersim/cores/vehicle.py")
support = _bundled("support", "tethersim/fmus/slave.py")

INPUTS = (
    ("tau_X", "N", "thruster force along body x (surge)"),
    ("tau_Y", "N", "thruster force along body y (sway)"),
    ("tau_Z", "N", "thruster force along body z (heave)"),
    ("tau_K", "N.m", "thruster moment about body x (roll)"),
    ("tau_M", "N.m", "thruster moment about body y (pitch)"),
    ("tau_N", "N.m", "thruster moment about body z (yaw)"),
    ("cable_force_x", "N", "force of the cable ON the vehicle at the tether point, NED north"),
    ("cable_force_y", "N", "force of the cable ON the vehicle at the tether point, NED east"),
    ("cable_force_z", "N", "force of the cable ON the vehicle at the tether point, NED down"),
    ("current_x", "m/s", "uniform current velocity, NED north"),
    ("current_y", "m/s", "uniform current velocity, NED east"),
    ("current_z", "m/s", "uniform current velocity, NED down"),
)
_AXES = "xyz"
#: Stiffness-aware coupling (optional: all zero = the cable force is held over the step): the force at the
#: tether point p, moving at v, is cable_force + K (p - p_ref) + C (v - v_ref) in every RK4 stage.
COUPLING_INPUTS = (
    tuple((f"cable_stiffness_{i}{j}", "N/m", f"cable end stiffness d cable_force_{i} / d tether_{j}")
          for i in _AXES for j in _AXES)
    + tuple((f"cable_damping_{i}{j}", "N.s/m", f"cable end damping d cable_force_{i} / d tether_v{j}")
            for i in _AXES for j in _AXES)
    + tuple((f"cable_ref_{a}", "m", f"tether point position the cable force belongs to, NED {a}") for a in _AXES)
    + tuple((f"cable_ref_v{a}", "m/s", f"tether point velocity the cable force belongs to, NED {a}")
            for a in _AXES)
)
ETA = (
    ("x", "m", "position north, NED"), ("y", "m", "position east, NED"), ("z", "m", "depth (position down), NED"),
    ("phi", "rad", "roll angle (Euler zyx)"), ("theta", "rad", "pitch angle (Euler zyx)"),
    ("psi", "rad", "yaw angle (Euler zyx)"),
)
NU = (
    ("u", "m/s", "surge velocity, body x"), ("v", "m/s", "sway velocity, body y"),
    ("w", "m/s", "heave velocity, body z"), ("p", "rad/s", "roll rate, body x"),
    ("q", "rad/s", "pitch rate, body y"), ("r", "rad/s", "yaw rate, body z"),
)
TETHER = (
    ("tether_x", "m", "tether point position, NED north"),
    ("tether_y", "m", "tether point position, NED east"),
    ("tether_z", "m", "tether point position, NED down"),
    ("tether_vx", "m/s", "tether point velocity, NED north"),
    ("tether_vy", "m/s", "tether point velocity, NED east"),
    ("tether_vz", "m/s", "tether point velocity, NED down"),
)
INITIAL_STATE = tuple((f"{n}0", unit, f"initial {text}") for n, unit, text in ETA + NU)

_DOF = dict(zip("uvwpqr", ("surge", "sway", "heave", "roll", "pitch", "yaw")))
_TRANSLATION = "uvw"


def _parameter_unit_and_meaning(name: str) -> tuple:
    """[unit], meaning of a flat core parameter name (KeyError for a name this wrapper does not know,
    which makes the build fail instead of shipping a parameter without a unit)."""
    fixed = {
        "mass": ("kg", "rigid-body mass"),
        "volume": ("m3", "displaced volume (buoyancy B = rho_water gravity volume)"),
        "rho_water": ("kg/m3", "water density"),
        "gravity": ("m/s2", "acceleration of gravity"),
    }
    if name in fixed:
        return fixed[name]
    if name in ("Ixx", "Iyy", "Izz"):
        return "kg.m2", f"moment of inertia about the CG, body {name[1]} axis"
    if name in ("Ixy", "Ixz", "Iyz"):
        return "kg.m2", f"product of inertia {name} = integral of {name[1]} {name[2]} dm (tensor entry -{name})"
    if name in ("xg", "yg", "zg", "xb", "yb", "zb"):
        point = "centre of gravity" if name[1] == "g" else "centre of buoyancy"
        return "m", f"{point}, body {name[0]} coordinate"
    if name.startswith("tether_point_"):
        return "m", f"tether point r_t, body {name[-1]} coordinate"
    kind, _, dof = name.rpartition("_")
    translation = dof in _TRANSLATION
    if kind == "added_mass":
        return ("kg" if translation else "kg.m2"), f"added mass in {_DOF[dof]}, entered positive"
    if kind == "damping_linear":
        return ("N.s/m" if translation else "N.m.s/rad"), f"linear damping in {_DOF[dof]}, >= 0"
    if kind == "damping_quadratic":
        return ("N.s2/m2" if translation else "N.m.s2/rad2"), f"quadratic damping in {_DOF[dof]}, >= 0"
    raise KeyError(f"no unit known for the vehicle parameter {name!r}: add it to UnderwaterVehicle.py")


def _parameter_range(name: str) -> tuple:
    """(min, max) the core accepts (the closure where the core's bound is strict), None = unbounded."""
    if name in ("mass", "Ixx", "Iyy", "Izz", "rho_water", "gravity", "volume"):
        return 0.0, None
    if name.startswith(("added_mass_", "damping_")):
        return 0.0, None
    return None, None


class UnderwaterVehicle(support.TethersimSlave):
    """6-DOF underwater vehicle (Fossen's equations of relative motion in a constant current, RK4)."""

    description = ("6-DOF underwater vehicle, Fossen 2021 equations of relative motion in a constant current, "
                   "classical RK4 sub-steps; default parameters BlueROV2 Heavy (von Benzon et al. 2022)")
    author = "tethersim"
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=60.0, step_size=0.05)
    core_errors = (core.VehicleError,)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._vehicle = None
        for name, unit, text in INPUTS:
            self.add_input(name, unit, text, 0.0)
        initial_names = [n for n, _, _ in INITIAL_STATE]
        defaults = core.VehicleParams().flat()
        geometry = [n for n in defaults if n.startswith("tether_point_")]
        for name, unit, text in ETA + NU:
            self.add_output(name, unit, text, initial_depends_on=[f"{name}0"])
        for name, unit, text in TETHER:
            # p + R r_t and R (nu1 + omega x r_t): the initial state and the tether point
            self.add_output(name, unit, text, initial_depends_on=initial_names + geometry)
        for name, unit, text in COUPLING_INPUTS:  # after the design interface (design.md section 2)
            self.add_input(name, unit, text, 0.0)
        for name, start in defaults.items():
            unit, meaning = _parameter_unit_and_meaning(name)
            source = core.PARAMETER_SOURCES.get(name)
            minimum, maximum = _parameter_range(name)
            self.add_parameter(name, unit, f"{meaning}; default: {source}" if source else meaning, start,
                               minimum=minimum, maximum=maximum)
        for name, unit, text in INITIAL_STATE:
            limit = core.PITCH_LIMIT if name == "theta0" else None
            self.add_parameter(name, unit, text, 0.0, minimum=None if limit is None else -limit, maximum=limit)
        self.add_parameter("sub_step", "s", "internal RK4 sub-step (the last one of a communication step is "
                           "shortened to end on it)", core.DEFAULT_SUB_STEP, minimum=0.0)
        self._param_names = tuple(defaults)
        self._eta_nu_names = tuple(n for n, _, _ in ETA + NU)
        self._tether_names = tuple(n for n, _, _ in TETHER)
        self._initial_names = tuple(initial_names)
        self._coupling_names = tuple(n for n, _, _ in COUPLING_INPUTS)
        self._output_order = self._eta_nu_names + self._tether_names   # Vehicle.outputs()' order

    # -- hooks ---------------------------------------------------------------------------------------
    def _configure(self):
        params = core.VehicleParams.from_flat(dict(zip(self._param_names, self.values(self._param_names))))
        x0 = self.values(self._initial_names)
        self._vehicle = core.Vehicle(params, x0[:6], x0[6:], self.value("sub_step"))
        self._publish()

    def _refresh_outputs(self):
        pass  # no direct feedthrough: the outputs change only in doStep (or with the parameters)

    def _advance(self, t, h):
        v = self._v
        coupling = self.values(self._coupling_names)
        self._vehicle.step(
            t, h,
            (v["tau_X"], v["tau_Y"], v["tau_Z"], v["tau_K"], v["tau_M"], v["tau_N"]),
            (v["cable_force_x"], v["cable_force_y"], v["cable_force_z"]),
            (v["current_x"], v["current_y"], v["current_z"]),
            core.CableLinearisation(coupling[0:9], coupling[9:18], coupling[18:21], coupling[21:24])
            if any(coupling[0:18]) else None,
        )
        self._publish()

    def _publish(self):
        self.publish(self._output_order, self._vehicle.outputs())

    def _core_state(self):
        return self._vehicle.get_state()

    def _restore_core_state(self, state):
        self._vehicle.set_state(state)
        self._publish()
