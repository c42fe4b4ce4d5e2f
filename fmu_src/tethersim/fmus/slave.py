"""FMI plumbing shared by the two tethersim FMU slaves (pythonfmu 0.7), written once.

The slave scripts (fmu_src/UnderwaterVehicle.py, fmu_src/UmbilicalCable.py) subclass TethersimSlave,
declare their variables with add_input/add_output/add_parameter and implement five hooks; this module
does the rest: value storage, the FMI mode machine, lazy output refresh, never-raise entry points with
the FMI log, and real get/set/serialize FMU state. It imports nothing of tethersim: the FMU build
bundles it next to each slave under a project-unique module name (see tethersim/fmus/build.py), exactly
like the physics cores.

Status mapping. pythonfmu 0.7 turns a Python exception into fmi2Fatal (after which a further call can
crash the host) and a do_step returning False into fmi2Discard; it has no way to return fmi2Error or
fmi2Warning. So here:
  - no entry point ever raises; every problem is logged through the FMI logger (category logStatusError
    or logStatusDiscard, message naming the variable and value);
  - non-finite inputs, an infeasible cable, a solver failure or a bad step size make do_step return
    False -> fmi2Discard; the instance keeps its last good state, so a retry with other inputs or after
    fmi2SetFMUstate can succeed;
  - a parameter out of range is found when leaving initialisation mode (the core validates the whole
    parameter set); it is logged with status fmi2Error there and every later doStep returns fmi2Discard
    with the same message (pythonfmu cannot fail fmi2ExitInitializationMode without fmi2Fatal);
  - an unexpected exception (a bug) is logged with its traceback and the instance refuses further steps.
Note that pythonfmu forwards log messages only when logging is on (fmi2Instantiate loggingOn or
fmi2SetDebugLogging); a host should switch it on to see why a call failed.
"""

from __future__ import annotations

import copy
import functools
import math
import pickle
import traceback
from typing import Callable, Iterable, Sequence

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

__all__ = ["TethersimSlave", "STATE_FORMAT", "LoadLimitError", "BREAKING_LOAD", "WORKING_LOAD_FRACTION",
           "MAX_PHYSICAL_STRAIN"]

#: Version of the layout of the FMU state dict; a serialized state of another format is refused.
STATE_FORMAT = 2

_NAN = float("nan")

#: Default breaking load of a tether [N]: the 7.6 mm Blue Robotics Fathom ROV tether, breaking strength
#: "350+ lbf" per its documentation (350 lbf = 1557 N).
BREAKING_LOAD = 1557.0
#: Default working load as a fraction of the breaking load: a design factor of 5, the lowest the Cordage
#: Institute's guidelines give for the working load of ropes (5 to 12 by use).
WORKING_LOAD_FRACTION = 0.2
#: A strain that no physical tether reaches: ropes and tethers break far below it (aramid strength
#: members at 2-4 %, polyester about 15 %, nylon about 30 %), and the linear elastic law means nothing
#: there; a cable solution beyond it is refused whatever breaking load is set.
MAX_PHYSICAL_STRAIN = 1.0


class LoadLimitError(Exception):
    """A cable's tension beyond its breaking load (or its strain beyond MAX_PHYSICAL_STRAIN): reported as
    fmi2Error by the call that found it; the instance refuses further steps."""

# FMI modes (FMI 2.0 co-simulation state machine, as far as the slave needs it).
_INSTANTIATED, _INITIALIZATION, _STEP, _TERMINATED = "instantiated", "initialization", "step", "terminated"


def _never_raise(fallback: Callable[[tuple], object]):
    """Decorate an FMI entry point: an exception is logged (with traceback) and the instance is marked
    broken instead of reaching pythonfmu, which would make it fmi2Fatal."""

    def decorate(method):
        @functools.wraps(method)
        def wrapper(self, *args):
            try:
                return method(self, *args)
            except Exception as exc:  # noqa: BLE001 - the whole point: nothing may escape to pythonfmu
                self._mark_broken(method.__name__, exc)
                return fallback(args)

        return wrapper

    return decorate


class TethersimSlave(Fmi2Slave):
    """Base of the tethersim slaves. Subclasses call the add_* methods in __init__ (the order of these
    calls is the value-reference order) and implement:

    _configure()          build the core from the current parameter values; raise one of core_errors
                          for a bad parameter set
    _refresh_outputs()    make the outputs consistent with the current inputs and parameters (called
                          lazily before a get after something was set, and when initialisation ends)
    _advance(t, h)        the work of doStep from t over h; raise one of core_errors if the step fails
                          (the core's state must then be unchanged)
    _core_state()         picklable deep copy of all hidden state that affects later outputs
    _restore_core_state(state)   the inverse, called after _configure()
    and, if it declares lazy outputs (add_output(..., lazy=True or a group name): costly values that only
    some hosts read), _fill_lazy_outputs(group), which publishes one group of them; it runs when a get
    asks for an output of that group after lazy_outputs_stale() was called, and before the FMU state is
    saved. Groups are filled independently (reading one does not pay for the others); lazy=True is the
    group "lazy".
    """

    log_categories = {
        "logStatusWarning": "Messages with status fmi2Warning.",
        "logStatusDiscard": "Messages with status fmi2Discard: a step was refused (bad input, infeasible "
                            "geometry, solver failure); the instance keeps its last good state.",
        "logStatusError": "Messages with status fmi2Error: bad parameter, misuse of the FMI API, internal error.",
        "logStatusFatal": "Messages with status fmi2Fatal.",
        "logAll": "All messages.",
    }

    #: Exceptions of the core that mean "this input/parameter set is refused", not a bug.
    core_errors: tuple[type[BaseException], ...] = ()
    #: False: _advance leaves the outputs consistent with the current inputs. True: it only advances the
    #: state, and the outputs are recomputed from the inputs and the new state when next read (for a slave
    #: whose outputs depend directly on its inputs, which a master sets anew before it reads them).
    outputs_stale_after_step = False

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._v: dict[str, float | int] = {}  # current value of every variable, by name
        self._real_vr: dict[int, str] = {}
        self._integer_vr: dict[int, str] = {}
        self._settable: dict[str, str] = {}  # name -> causality, for inputs and parameters
        self.input_names: list[str] = []
        self.output_names: list[str] = []
        self.parameter_names: list[str] = []
        #: {name: {"unit", "min", "max", "depends_on", "initial_depends_on"}}, read by tethersim.fmus.build
        #: to complete modelDescription.xml
        self.fmu_variable_info: dict[str, dict] = {}
        self._mode = _INSTANTIATED
        self._configured = False
        self._config_error: str | None = None
        self._broken: str | None = None
        self._dirty = True
        self._start_time = 0.0
        self._lazy_vrs: dict[int, str] = {}   # value reference -> its lazy group
        self._lazy_stale: set[str] = set()    # the groups not yet filled since lazy_outputs_stale()
        self._over_working_load = False
        self._load_failure: str | None = None
        self._inputs_set: set[str] = set()   # the inputs the host has set (to tell start values from facts)
        self._input_by_vr: dict[str, dict[int, str]] = {"Real": {}}   # inputs by value reference, per type

    # ---------------------------------------------------------------------------------------------------
    # Declaration
    # ---------------------------------------------------------------------------------------------------
    def _add(self, name: str, causality: Fmi2Causality, description: str, start, *, integer: bool,
             info: dict) -> int:
        """Register the variable; returns its value reference."""
        if name in self._v:
            raise ValueError(f"variable {name!r} declared twice")
        self._v[name] = start
        variability = Fmi2Variability.fixed if causality is Fmi2Causality.parameter else None
        kind = Integer if integer else Real
        var = kind(name, causality=causality, variability=variability, description=description,
                   getter=lambda n=name: self._v[n], setter=lambda value, n=name: self._v.__setitem__(n, value))
        self.register_variable(var)
        (self._integer_vr if integer else self._real_vr)[var.value_reference] = name
        self.fmu_variable_info[name] = info
        return var.value_reference

    def add_input(self, name: str, unit: str, description: str, start: float) -> None:
        """Continuous Real input [unit] with its start value."""
        vr = self._add(name, Fmi2Causality.input, description, float(start), integer=False, info={"unit": unit})
        self._input_by_vr["Real"][vr] = name
        self._settable[name] = "input"
        self.input_names.append(name)

    def add_output(self, name: str, unit: str, description: str, depends_on: Sequence[str] = (),
                   initial_depends_on: Sequence[str] = (), lazy: bool | str = False) -> None:
        """Continuous Real output [unit]; depends_on: the inputs it depends on directly (ModelStructure/
        Outputs), initial_depends_on: the inputs and parameters its initial value depends on; lazy: filled
        by _fill_lazy_outputs(group) only when read, group = lazy if it is a name, else "lazy" (see the
        class docstring)."""
        vr = self._add(name, Fmi2Causality.output, description, _NAN, integer=False,
                       info={"unit": unit, "depends_on": tuple(depends_on),
                             "initial_depends_on": tuple(initial_depends_on)})
        self.output_names.append(name)
        if lazy:
            self._lazy_vrs[vr] = lazy if isinstance(lazy, str) else "lazy"

    def add_parameter(self, name: str, unit: str | None, description: str, start, *, minimum=None,
                      maximum=None, integer: bool = False) -> None:
        """Fixed parameter (Real [unit], or Integer without a unit) with start value and optional range."""
        value = int(start) if integer else float(start)
        self._add(name, Fmi2Causality.parameter, description, value, integer=integer,
                  info={"unit": unit, "min": minimum, "max": maximum})
        self._settable[name] = "parameter"
        self.parameter_names.append(name)

    def add_tension_rating(self) -> None:
        """The parameters breaking_load [N] and working_load_fraction [1] of a cable slave (rate_tension)."""
        self.add_parameter("breaking_load", "N", "breaking load of the tether, > 0; default: Blue Robotics Fathom "
                           "ROV tether, 350+ lbf", BREAKING_LOAD, minimum=0.0)
        self.add_parameter("working_load_fraction", "1", "working load as a fraction of the breaking load, in "
                           "(0, 1]; default: design factor 5 (Cordage Institute, ropes)", WORKING_LOAD_FRACTION,
                           minimum=0.0, maximum=1.0)

    def rate_tension(self, tension: float, EA: float, where: str | Callable[[], str] = "",
                     geometry: Sequence[str] = ()) -> None:
        """The largest tension of the cable [N] against its rating: one Warning each time it rises above the
        working load; LoadLimitError above the breaking load, or at a strain tension / EA above
        MAX_PHYSICAL_STRAIN (EA [N]; 0 = inextensible; ``where``: the geometry, for the message, or a function
        giving it, called only for the message: formatting the geometry took 4 us of every step).
        Before step mode, with one of the ``geometry`` inputs never set by the host, an overload is only a
        Warning: it comes from start values (a master such as fmpy.ssp sets its connections only after
        initialisation), not from the run."""
        breaking = float(self.value("breaking_load"))
        working = float(self.value("working_load_fraction")) * breaking
        strain = tension / EA if EA > 0.0 else 0.0

        def stretch():
            return f"strain {100.0 * strain:.3g} %" if EA > 0.0 else "inextensible"

        if tension > breaking or strain > MAX_PHYSICAL_STRAIN:
            why = (f"exceeds its breaking load {breaking:.6g} N" if tension > breaking else
                   f"is beyond any physical tether (strain above {100 * MAX_PHYSICAL_STRAIN:g} %)")
            if callable(where):
                where = where()
            message = f"{self.instance_name}: tension {tension:.6g} N ({stretch()}) {why}; the tether would part{where}"
            unset = [n for n in geometry if n not in self._inputs_set]
            if self._mode != _STEP and unset:
                self.log_warning(f"{message}, at the start values of {', '.join(unset)} (never set by the host): "
                                 f"checked again once stepping")
                return
            raise LoadLimitError(message)
        if tension > working:
            if not self._over_working_load:
                self.log_warning(f"{self.instance_name}: tension {tension:.6g} N ({stretch()}) above the working load "
                                 f"{working:.6g} N ({self.value('working_load_fraction'):g} of the breaking load "
                                 f"{breaking:.6g} N)")
            self._over_working_load = True
        else:
            self._over_working_load = False

    def value(self, name: str):
        """Current value of a variable."""
        return self._v[name]

    def values(self, names: Iterable[str]) -> tuple:
        v = self._v
        return tuple([v[n] for n in names])

    def publish(self, names: Sequence[str], values: Iterable[float]) -> None:
        """Set outputs (floats) by name."""
        v = self._v
        for n, x in zip(names, values):
            v[n] = float(x)

    # ---------------------------------------------------------------------------------------------------
    # Hooks (see the class docstring)
    # ---------------------------------------------------------------------------------------------------
    def _configure(self) -> None:
        raise NotImplementedError

    def _refresh_outputs(self) -> None:
        raise NotImplementedError

    def _advance(self, t: float, h: float) -> None:
        raise NotImplementedError

    def _core_state(self):
        raise NotImplementedError

    def _restore_core_state(self, state) -> None:
        raise NotImplementedError

    def _fill_lazy_outputs(self, group: str) -> None:
        pass

    def lazy_outputs_stale(self) -> None:
        """The lazy outputs no longer match the other outputs: each group is filled when next read."""
        if self._lazy_vrs:
            self._lazy_stale = set(self._lazy_vrs.values())

    def _complete_lazy_outputs(self, vrs=None) -> None:
        """Fill the stale groups (those of the value references vrs, or all)."""
        if vrs is None:
            groups = sorted(self._lazy_stale)
        else:
            lazy = self._lazy_vrs
            groups = sorted({lazy[vr] for vr in vrs if vr in lazy} & self._lazy_stale)
        for group in groups:
            self._lazy_stale.discard(group)
            self._fill_lazy_outputs(group)

    # ---------------------------------------------------------------------------------------------------
    # Logging and failure helpers
    # ---------------------------------------------------------------------------------------------------
    def log(self, msg: str, status: Fmi2Status = Fmi2Status.ok, category: str | None = None, debug=None) -> None:
        # The FMI logger takes a printf format (FMI 2.0 section 2.1.5): a literal % must be doubled.
        super().log(msg.replace("%", "%%"), status, category)

    def log_error(self, message: str) -> None:
        self.log(message, Fmi2Status.error, "logStatusError")

    def log_warning(self, message: str) -> None:
        self.log(message, Fmi2Status.warning, "logStatusWarning")

    def _discard(self, message: str) -> bool:
        self.log(message, Fmi2Status.discard, "logStatusDiscard")
        return False

    def _mark_broken(self, where: str, exc: BaseException) -> None:
        # Must not raise itself: it runs inside the except clause of every entry point.
        try:
            self._broken = f"internal error in {where}: {type(exc).__name__}: {exc}"
            detail = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
            self.log_error(f"{self._broken}; the instance refuses further steps.\n{detail}")
        except Exception:  # noqa: BLE001
            self._broken = f"internal error in {where}"

    def _refuse_for_load(self, message: str) -> None:
        """Log the load limit as an Error (the status shim makes the call return fmi2Error) and refuse every
        later step with it (without the shim pythonfmu could only log it)."""
        if message != self._load_failure:
            self.log_error(message)
        self._load_failure = message

    def _nan_outputs(self) -> None:
        for n in self.output_names:
            self._v[n] = _NAN
        self._lazy_stale = set()

    def first_non_finite(self, names: Sequence[str]) -> str | None:
        """'name = value' of the first of `names` whose value is not finite, else None."""
        v = self._v
        if math.isfinite(sum([v[n] for n in names])):
            return None   # the common case, in one pass (a sum that overflows is searched below, finding none)
        for n in names:
            if not math.isfinite(v[n]):
                return f"{n} = {v[n]!r}"
        return None

    def _refresh(self) -> None:
        """Lazy update before a get: (re)configure the core if parameters changed, then the outputs.
        Failures are logged and leave NaN outputs; do_step reports them again with its status."""
        self._dirty = False
        if self._broken is not None:
            return
        if not self._configured:
            try:
                self._configure()
            except self.core_errors as exc:
                message = f"{self.instance_name}: parameters refused: {exc}"
                if message != self._config_error:
                    self.log_error(message)
                self._config_error = message
                self._nan_outputs()
                return
            self._configured = True
            self._config_error = None
        try:
            self._refresh_outputs()
        except self.core_errors as exc:
            self._nan_outputs()
            self.log_error(f"{self.instance_name}: outputs set to NaN: {exc}")
        except LoadLimitError as exc:
            self._refuse_for_load(str(exc))

    # ---------------------------------------------------------------------------------------------------
    # FMI entry points (called by pythonfmu's C++ layer)
    # ---------------------------------------------------------------------------------------------------
    @_never_raise(lambda args: None)
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = start_time

    @_never_raise(lambda args: None)
    def enter_initialization_mode(self):
        if self._mode != _INSTANTIATED:
            self.log_error(f"fmi2EnterInitializationMode called in mode {self._mode!r}")
        self._mode = _INITIALIZATION

    @_never_raise(lambda args: None)
    def exit_initialization_mode(self):
        if self._mode != _INITIALIZATION:
            self.log_error(f"fmi2ExitInitializationMode called in mode {self._mode!r}")
        self._refresh()  # builds the core from the final parameters and makes the outputs consistent
        self._mode = _STEP

    @_never_raise(lambda args: False)
    def do_step(self, current_time, step_size):
        ok = (self._broken is None and self._mode == _STEP and self._configured and self._config_error is None
              and self._load_failure is None and step_size > 0.0 and math.isfinite(step_size))
        if not ok or self.first_non_finite(self.input_names) is not None:
            return self._refuse_step(current_time, step_size)
        try:
            self._advance(current_time, step_size)
        except self.core_errors as exc:
            return self._discard(f"{self._step_text(current_time, step_size)} failed: {exc}; state kept, the step "
                                 f"may be retried with other inputs")
        except LoadLimitError as exc:
            self._refuse_for_load(f"{self._step_text(current_time, step_size)}: {exc}")
            return True  # with the Error logged, the status shim returns fmi2Error
        self._dirty = self.outputs_stale_after_step  # else _advance left them consistent with the inputs
        return True

    @staticmethod
    def _step_text(current_time, step_size) -> str:
        return f"doStep from t = {current_time!r} s over h = {step_size!r} s"

    def _refuse_step(self, current_time, step_size):
        """The checks of do_step one by one (the step is refused, or it goes ahead after a late
        configuration): the discard message names why."""
        where = self._step_text(current_time, step_size)
        if self._broken is not None:
            return self._discard(f"{where} refused: {self._broken}")
        if self._mode != _STEP:
            return self._discard(f"{where} refused: the instance is in mode {self._mode!r}, not step mode")
        if not self._configured:
            self._refresh()  # parameters are fixed in step mode: only after a refused parameter set
        if self._config_error is not None:
            return self._discard(f"{where} refused: {self._config_error}")
        if not (math.isfinite(step_size) and step_size > 0.0):
            return self._discard(f"{where} refused: the step size must be finite and > 0")
        if self._load_failure is not None:
            return self._discard(f"{where} refused: {self._load_failure}")
        bad = self.first_non_finite(self.input_names)
        if bad is not None:
            return self._discard(f"{where} refused: input {bad} is not finite; state kept, retry with "
                                 f"finite inputs")
        return self.do_step(current_time, step_size)   # configured now: the step itself

    @_never_raise(lambda args: None)
    def terminate(self):
        self._mode = _TERMINATED

    def _set(self, vrs, values, by_vr: dict[int, str], kind: str, convert) -> None:
        v = self._v
        inputs = self._input_by_vr.get(kind)
        if inputs is not None:   # the common case, every reference an input of this type: no checks needed
            try:
                names = [inputs[vr] for vr in vrs]
            except KeyError:
                pass
            else:
                self._inputs_set.update(names)
                for name, value in zip(names, values):
                    value = convert(value)
                    if v[name] != value or value != value:  # also NaN: always re-evaluate
                        v[name] = value
                        self._dirty = True
                return
        settable = self._settable
        for vr, value in zip(vrs, values):
            name = by_vr.get(vr)
            if name is None:
                self.log_error(f"set{kind}: value reference {vr} is not a {kind} variable; ignored")
                continue
            causality = settable.get(name)
            if causality is None:
                self.log_error(f"set{kind}: {name} is an output and cannot be set; ignored")
                continue
            if causality == "parameter" and self._mode in (_STEP, _TERMINATED):
                self.log_error(f"set{kind}: parameter {name} is fixed after initialisation; "
                               f"{name} = {value!r} ignored (it stays {v[name]!r})")
                continue
            value = convert(value)
            if causality == "input":
                self._inputs_set.add(name)
            if v[name] != value or value != value:  # also NaN: always re-evaluate
                v[name] = value
                self._dirty = True
                if causality == "parameter":
                    self._configured = False

    def _get(self, vrs, by_vr: dict[int, str], kind: str, missing) -> list:
        if self._dirty:
            self._refresh()
        if self._lazy_stale:
            self._complete_lazy_outputs(vrs)
        v = self._v
        try:
            return [v[by_vr[vr]] for vr in vrs]
        except KeyError:
            out = []
            for vr in vrs:
                name = by_vr.get(vr)
                if name is None:
                    self.log_error(f"get{kind}: value reference {vr} is not a {kind} variable")
                    out.append(missing)
                else:
                    out.append(v[name])
            return out

    @_never_raise(lambda args: None)
    def set_real(self, vrs, values):
        self._set(vrs, values, self._real_vr, "Real", float)

    @_never_raise(lambda args: [_NAN] * len(args[0]))
    def get_real(self, vrs):
        return self._get(vrs, self._real_vr, "Real", _NAN)

    @_never_raise(lambda args: None)
    def set_integer(self, vrs, values):
        self._set(vrs, values, self._integer_vr, "Integer", int)

    @_never_raise(lambda args: [0] * len(args[0]))
    def get_integer(self, vrs):
        return self._get(vrs, self._integer_vr, "Integer", 0)

    @_never_raise(lambda args: None)
    def set_boolean(self, vrs, values):
        self.log_error(f"setBoolean: this FMU has no Boolean variables (value references {list(vrs)})")

    @_never_raise(lambda args: [False] * len(args[0]))
    def get_boolean(self, vrs):
        self.log_error(f"getBoolean: this FMU has no Boolean variables (value references {list(vrs)})")
        return [False] * len(vrs)

    @_never_raise(lambda args: None)
    def set_string(self, vrs, values):
        self.log_error(f"setString: this FMU has no String variables (value references {list(vrs)})")

    @_never_raise(lambda args: [""] * len(args[0]))
    def get_string(self, vrs):
        self.log_error(f"getString: this FMU has no String variables (value references {list(vrs)})")
        return [""] * len(vrs)

    # ---------------------------------------------------------------------------------------------------
    # FMU state: everything that affects later outputs, deep-copied both ways
    # ---------------------------------------------------------------------------------------------------
    @_never_raise(lambda args: {"invalid": "fmi2GetFMUstate failed (see the previous error)"})
    def _get_fmu_state(self):
        self._complete_lazy_outputs()  # the state holds values, not the solution they come from
        return copy.deepcopy({
            "format": STATE_FORMAT,
            "build": type(self).__module__,
            "values": self._v,
            "mode": self._mode,
            "configured": self._configured,
            "config_error": self._config_error,
            "broken": self._broken,
            "dirty": self._dirty,
            "start_time": self._start_time,
            "over_working_load": self._over_working_load,
            "load_failure": self._load_failure,
            "inputs_set": sorted(self._inputs_set),
            "core": self._core_state() if self._configured else None,
        })

    @_never_raise(lambda args: None)
    def _set_fmu_state(self, state):
        problem = self._state_problem(state)
        if problem is not None:
            self.log_error(f"fmi2SetFMUstate: {problem}; the state was not changed")
            return
        state = copy.deepcopy(state)  # the host may set the same state again later
        self._v = state["values"]
        self._mode = state["mode"]
        self._config_error = state["config_error"]
        self._broken = state["broken"]
        self._dirty = state["dirty"]
        self._start_time = state["start_time"]
        self._over_working_load = state["over_working_load"]
        self._load_failure = state["load_failure"]
        self._inputs_set = set(state["inputs_set"])
        self._lazy_stale = set()  # a saved state is complete (see _get_fmu_state)
        self._configured = False
        if state["configured"]:
            self._configure()
            self._restore_core_state(state["core"])
            self._configured = True

    def _state_problem(self, state) -> str | None:
        if not isinstance(state, dict):
            return f"not an FMU state of this FMU ({type(state).__name__})"
        if "invalid" in state:
            return state["invalid"]
        if state.get("format") != STATE_FORMAT:
            return f"state format {state.get('format')!r}, this FMU reads format {STATE_FORMAT}"
        if state.get("build") != type(self).__module__:
            return (f"the state comes from another build or model ({state.get('build')!r}), "
                    f"this instance is {type(self).__module__!r}")
        if set(state["values"]) != set(self._v):
            return "the state's variables differ from this FMU's"
        return None

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        try:
            return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:  # noqa: BLE001 - must not reach pythonfmu
            return pickle.dumps({"invalid": f"fmi2SerializeFMUstate failed: {type(exc).__name__}: {exc}"})

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        # The bytes come from the host, which runs this FMU's code anyway; pickle is no new trust boundary.
        try:
            return pickle.loads(data)
        except Exception as exc:  # noqa: BLE001 - must not reach pythonfmu
            return {"invalid": f"fmi2DeSerializeFMUstate: not a serialized state of this FMU "
                               f"({type(exc).__name__}: {exc})"}
