"""HoverController: FMI 2.0 co-simulation slave of the station-keeping autopilot (pythonfmu 0.7).

A thin wrapper around the controller core (tethersim/cores/controller.py), the third swappable component
`controller` of models/Hovering.ssd: it reads the vehicle's state x .. r, the setpoint x_ref y_ref z_ref
psi_ref (unconnected inputs: start values or a time table) and the pilot's feed-forward wrench
tau_ff_*, and outputs the wrench tau_* the saturated thrusters deliver (connected to the vehicle's
tau_* inputs), the eight thrusts thrust_1 .. thrust_8 and how saturated they are. Its outputs depend
directly on its inputs (a sampled-data controller without delay: the wrench over [t, t + h] follows the
state at t); doStep advances the setpoint filter and the integrators.

Bundling as for the other slaves (see UnderwaterVehicle.py): the core and the shared FMI plumbing are
stored beside this script in the FMU's resources under project-unique module names.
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


core = _bundled("core", "tethersim/cores/controller.py")
support = _bundled("support", "tethersim/fmus/slave.py")

STATE = (
    ("x", "m", "vehicle position north, NED"), ("y", "m", "vehicle position east, NED"),
    ("z", "m", "vehicle depth (position down), NED"), ("phi", "rad", "vehicle roll angle (Euler zyx)"),
    ("theta", "rad", "vehicle pitch angle (Euler zyx)"), ("psi", "rad", "vehicle yaw angle (Euler zyx)"),
    ("u", "m/s", "vehicle surge velocity, body x"), ("v", "m/s", "vehicle sway velocity, body y"),
    ("w", "m/s", "vehicle heave velocity, body z"), ("p", "rad/s", "vehicle roll rate, body x"),
    ("q", "rad/s", "vehicle pitch rate, body y"), ("r", "rad/s", "vehicle yaw rate, body z"),
)
SETPOINT = (
    ("x_ref", "m", "position setpoint north, NED (station keeping)"),
    ("y_ref", "m", "position setpoint east, NED (station keeping)"),
    ("z_ref", "m", "depth setpoint, NED (depth hold, station keeping)"),
    ("psi_ref", "rad", "heading setpoint (heading hold, station keeping)"),
)
_WRENCH = (("X", "N", "force along body x (surge)"), ("Y", "N", "force along body y (sway)"),
           ("Z", "N", "force along body z (heave)"), ("K", "N.m", "moment about body x (roll)"),
           ("M", "N.m", "moment about body y (pitch)"), ("N", "N.m", "moment about body z (yaw)"))
FEEDFORWARD = tuple((f"tau_ff_{a}", unit, f"pilot feed-forward {text}, added to the autopilot's command")
                    for a, unit, text in _WRENCH)
WRENCH = tuple((f"tau_{a}", unit, f"delivered thruster {text}: what the saturated thrusters give")
               for a, unit, text in _WRENCH)
THRUSTS = tuple((f"thrust_{i}", "N", f"thrust of thruster {i} (BlueROV2 Heavy layout), positive along its axis")
                for i in range(1, 9))
SATURATION = (
    ("thrust_demand", "1", "largest commanded thrust / its limit before saturation (> 1: the thrusters "
     "cannot deliver the command)"),
    ("saturated_thrusters", "1", "number of thrusters at their limit"),
)
_GAIN_TEXT = {"Kp": "proportional gain", "Kd": "derivative gain", "Ki": "integral gain"}
_GAIN_UNITS = {("Kp", True): "N/m", ("Kd", True): "N.s/m", ("Ki", True): "N/(m.s)",
               ("Kp", False): "N.m/rad", ("Kd", False): "N.m.s/rad", ("Ki", False): "N.m/(rad.s)"}


class HoverController(support.TethersimSlave):
    """Station-keeping autopilot of a hovering ROV: setpoint filter, nonlinear PID (Fossen 2021), thrust
    allocation to the BlueROV2 Heavy's eight T200 thrusters with asymmetric saturation and deadband."""

    description = ("station-keeping autopilot: setpoint filter, nonlinear PID by pole placement (Fossen 2021 "
                   "ch. 15), thrust allocation to the BlueROV2 Heavy's eight T200 thrusters with asymmetric "
                   "saturation and deadband")
    author = "tethersim"
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=120.0, step_size=0.1)
    core_errors = (core.ControllerError,)
    outputs_stale_after_step = True   # recomputed from the next inputs when read: one evaluation per step

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._ctl = None
        self._result = None
        defaults = core.ControllerParams()
        for name, unit, text in STATE + SETPOINT + FEEDFORWARD:
            self.add_input(name, unit, text, 0.0)
        inputs = [n for n, _, _ in STATE + SETPOINT + FEEDFORWARD]
        self.add_parameter("mode", None, "0 off (feed-forward through the allocation), 1 stabilise (roll and "
                           "pitch hold), 2 depth and heading hold, 3 station keeping (position and heading)",
                           defaults.mode, minimum=0, maximum=3, integer=True)
        gain_names = []
        for axis in core.GAIN_AXES:
            for kind in ("Kp", "Kd", "Ki"):
                name = f"{kind}_{axis}"
                gain_names.append(name)
                self.add_parameter(name, _GAIN_UNITS[(kind, axis in "XYZ")],
                                   f"{_GAIN_TEXT[kind]} on {axis} (>= 0); default: pole placement for the default "
                                   f"vehicle (tethersim.cores.controller.DEFAULT_TUNING)", defaults.gains[name], minimum=0.0)
        scalar = (
            ("setpoint_bandwidth", "rad/s", "natural frequency of the critically damped setpoint filter, > 0"),
            ("setpoint_speed", "m/s", "largest speed of the filtered position setpoint, > 0"),
            ("setpoint_yaw_rate", "rad/s", "largest turn rate of the filtered heading setpoint, > 0"),
            ("thrust_forward_max", "N", f"largest forward thrust per thruster, > 0; default: T200 at "
                                        f"{core.SUPPLY_VOLTAGE:g} V, 5.25 kgf (Blue Robotics)"),
            ("thrust_reverse_max", "N", f"largest reverse thrust per thruster, > 0; default: T200 at "
                                        f"{core.SUPPLY_VOLTAGE:g} V, 4.1 kgf (Blue Robotics)"),
            ("thrust_deadband", "N", "commanded thrusts below it deliver nothing (ESC deadband), >= 0"),
        )
        for name, unit, text in scalar:
            self.add_parameter(name, unit, text, getattr(defaults, name), minimum=0.0)
        trim_names = []
        for (axis, unit, text), start in zip(_WRENCH, defaults.trim):
            trim_names.append(f"trim_{axis}")
            self.add_parameter(f"trim_{axis}", unit, f"start of the integrator: {text} the vehicle needs at rest "
                               f"at the setpoint (trimmed equilibrium); 0 = start from nothing", start)
        geometry_names = []
        for i, (position, axis) in enumerate(defaults.thrusters, start=1):
            for c, value in zip("xyz", position):
                geometry_names.append(f"thruster_{i}_{c}")
                self.add_parameter(f"thruster_{i}_{c}", "m", f"thruster {i} position, body {c}; default: "
                                   f"{core.THRUSTER_SOURCES}", value)
            for c, value in zip("xyz", axis):
                geometry_names.append(f"thruster_{i}_axis_{c}")
                self.add_parameter(f"thruster_{i}_axis_{c}", "1", f"thruster {i} unit thrust axis, body {c} "
                                   f"component (positive thrust pushes the vehicle along it)", value,
                                   minimum=-1.0, maximum=1.0)
        parameters = ["mode", *gain_names, *(n for n, _, _ in scalar), *trim_names, *geometry_names]
        for name, unit, text in WRENCH + THRUSTS + SATURATION:
            self.add_output(name, unit, text, depends_on=inputs, initial_depends_on=inputs + parameters)
        self._input_order = tuple(inputs)
        self._gain_names = tuple(gain_names)
        self._scalar_names = tuple(n for n, _, _ in scalar)
        self._trim_names = tuple(trim_names)
        self._geometry_names = tuple(geometry_names)
        self._result_names = tuple(n for n, _, _ in WRENCH + THRUSTS + SATURATION)

    # -- hooks ---------------------------------------------------------------------------------------
    def _configure(self):
        g = self.values(self._geometry_names)
        thrusters = tuple((tuple(g[6 * i:6 * i + 3]), tuple(g[6 * i + 3:6 * i + 6])) for i in range(8))
        params = core.ControllerParams(
            mode=int(self.value("mode")), gains=dict(zip(self._gain_names, self.values(self._gain_names))),
            trim=self.values(self._trim_names), thrusters=thrusters,
            **dict(zip(self._scalar_names, self.values(self._scalar_names))))
        self._ctl = core.HoverController(params)

    def _inputs(self):
        s = self.values(self._input_order)
        return s[:6], s[6:12], s[12:16], s[16:22]

    def _refresh_outputs(self):
        eta, nu, setpoint, ff = self._inputs()
        result = self._ctl.output(eta, nu, setpoint, ff)
        self._result = result
        self.publish(self._result_names, (*result.wrench, *result.thrusts, result.demand, result.saturated))

    def _advance(self, t, h):
        if self._dirty or self._result is None:
            self._refresh_outputs()
        eta, nu, setpoint, ff = self._inputs()
        self._ctl.advance(h, eta, nu, setpoint, ff, scale=self._result.scale)

    def _core_state(self):
        return self._ctl.get_state()

    def _restore_core_state(self, state):
        self._ctl.set_state(state)
        self._refresh_outputs()
