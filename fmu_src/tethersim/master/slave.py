"""One FMU instance (an FMI 2.0 Co-Simulation slave) on fmpy.

fmpy's FMU2Slave does the loading and the C prototypes. Its list-based getReal/setReal allocate
ctypes arrays on every call, so the master's hot loop calls the same C functions (with fmpy's
prototypes) on arrays it allocated once; every status code then goes through `check()`, the one
place where FMI status becomes logging or an FMUStatusError.

Status rules (design.md section 3): Warning is logged; Discard and Error stop the run with the
instance name, the time and the FMU's last log message; after Fatal no further call reaches the
instance (not even terminate or freeInstance: a pythonfmu instance can crash the host then).
"""
from __future__ import annotations

import logging
import shutil
from ctypes import byref
from pathlib import Path
from typing import Any

from .errors import ConfigurationError, FMUStatusError, SystemFileError

LOG = logging.getLogger("tethersim.master")
OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
_LEVELS = {OK: logging.DEBUG, WARNING: logging.WARNING, DISCARD: logging.ERROR, ERROR: logging.ERROR,
           FATAL: logging.CRITICAL}

# instance name -> last message logged with status >= Warning (for error reports)
_LAST_MESSAGE: dict[str, str] = {}
# instance name -> (status, message) of the last message logged with status Error or Fatal
_LOGGED_ERROR: dict[str, tuple[int, str]] = {}


def fmu_logger(instance: str) -> logging.Logger:
    """The Python logger that receives the log messages of FMU instance `instance`."""
    return logging.getLogger(f"tethersim.fmu.{instance}")


def _log_message(env, instance_name, status, category, message) -> None:
    instance = instance_name.decode("utf-8", "replace") if instance_name else "?"
    text = message.decode("utf-8", "replace") if message else ""
    if status >= WARNING:
        _LAST_MESSAGE[instance] = text
    if status >= ERROR:
        _LOGGED_ERROR[instance] = (status, text)
    fmu_logger(instance).log(_LEVELS.get(status, logging.ERROR), "%s", text)


_CALLBACKS = None
_PY_LOGGER = None


def _callbacks():
    """FMI 2 callbacks shared by all instances: the logger forwards to Python logging.

    fmpy's native proxy formats the printf-style message before it reaches Python, but it keeps
    the Python callback in ONE process-wide static (`s_logger` in fmpy/logging), which the last
    call of addLoggerProxy sets, e.g. by fmpy.simulate_fmu(logger=...) with a callback that is
    freed afterwards; a later FMU message then jumps into freed memory. So the proxy is pointed at
    this module's callback again before every instantiation and every run. The struct and the
    callback live as long as the process (the FMUs keep pointers into them).
    """
    global _CALLBACKS, _PY_LOGGER
    from fmpy.fmi2 import (calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
    from fmpy.logging import addLoggerProxy

    if _CALLBACKS is None:
        _PY_LOGGER = fmi2CallbackLoggerTYPE(_log_message)
        cb = fmi2CallbackFunctions()
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        _CALLBACKS = cb
    _CALLBACKS.logger = _PY_LOGGER
    addLoggerProxy(byref(_CALLBACKS))   # s_logger = _PY_LOGGER; _CALLBACKS.logger = the proxy
    return _CALLBACKS


def claim_fmu_logger() -> None:
    """Point fmpy's process-wide logger proxy at this module's callback (see _callbacks)."""
    _callbacks()


def read_fmu_description(path: Path):
    """fmpy ModelDescription of an FMU, or SystemFileError with a one-line reason."""
    from fmpy import read_model_description

    path = Path(path)
    if not path.is_file():
        raise SystemFileError(f"FMU not found: {path} (build it, or fix the component's source)")
    try:
        return read_model_description(str(path), validate=True)
    except Exception as e:  # fmpy raises bare Exception/ValidationError/BadZipFile
        lines = [line.strip() for line in str(e).splitlines() if line.strip()] or [type(e).__name__]
        first = f"{lines[0]} {lines[1]}" if len(lines) > 1 and lines[0].endswith(":") else lines[0]
        raise SystemFileError(f"{path}: not a valid FMU: {first}") from None


def variable_unit(variable) -> str | None:
    """Unit of an fmpy ModelVariable (its own, or its declared type's)."""
    if variable.unit:
        return variable.unit
    declared = variable.declaredType
    return getattr(declared, "unit", None) if declared is not None else None


REAL_TYPES = ("Real", "Float64")    # FMI 2 / FMI 3 names of a double


def make_slave(name: str, path: Path, description=None) -> "Slave":
    """The slave class for the FMU's FMI version (2.0: Slave, 3.0: Slave3)."""
    description = description if description is not None else read_fmu_description(path)
    if description.fmiVersion.startswith("3."):
        return Slave3(name, path, description)
    return Slave(name, path, description)


class Slave:
    """An FMI 2.0 instance named `name` (the SSP component name, also its FMI instance name).

    The hot loop calls c_get_real(component, vrs, n, values), c_set_real(component, vrs, n, values)
    and c_do_step(component, t, h, noSetFMUStatePriorToCurrentPoint), which return the FMI status.
    """

    FMI_VERSION = "2."
    #: the teardown functions of this FMI version (close() calls them by name)
    TERMINATE, FREE_INSTANCE, RESET = "fmi2Terminate", "fmi2FreeInstance", "fmi2Reset"

    def __init__(self, name: str, path: Path, description=None):
        self.name = name
        self.path = Path(path)
        self.description = description if description is not None else read_fmu_description(path)
        md = self.description
        if md.coSimulation is None:
            raise ConfigurationError(f"component {name!r}: {self.path.name} does not support co-simulation")
        if not md.fmiVersion.startswith(self.FMI_VERSION):
            raise ConfigurationError(f"component {name!r}: FMI {md.fmiVersion} is not supported "
                                     "(FMI 2.0 and 3.0 Co-Simulation)")
        self.variables = {v.name: v for v in md.modelVariables}
        self.can_vary_step = bool(md.coSimulation.canHandleVariableCommunicationStepSize)
        self.fmu = None
        self.component = None
        self.unzipdir: str | None = None
        self.fatal = False          # after Fatal no call may reach the instance
        self.errored = False        # after Error only freeInstance is allowed
        self.state = "loaded"

    # -- setup ---------------------------------------------------------------------------------
    def instantiate(self) -> None:
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave

        md = self.description
        self.unzipdir = extract(str(self.path))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
        _LAST_MESSAGE.pop(self.name, None)
        try:
            self.fmu.instantiate(callbacks=_callbacks(), loggingOn=True)
        except Exception:   # fmpy: "Failed to instantiate model" when fmi2Instantiate returns NULL
            # no instance to free, but unload the library now: left loaded after a failed
            # pythonfmu instantiation it corrupted the heap at interpreter exit (seen in the tests)
            self.fmu.freeLibrary()
            self.fmu = None
            raise FMUStatusError(self.name, "fmi2Instantiate", ERROR, 0.0,
                                 _LAST_MESSAGE.get(self.name, "instantiation failed")) from None
        self.component = self.fmu.component
        dll = self.fmu.dll
        # fmpy set the prototypes (argtypes/restype) on these function objects when loading.
        self.c_get_real = dll.fmi2GetReal
        self.c_set_real = dll.fmi2SetReal
        self.c_do_step = dll.fmi2DoStep
        self.state = "instantiated"

    def check(self, status: int, function: str, time: float, logged_message: str | None = None) -> None:
        """Turn an FMI status into logging (Warning) or FMUStatusError (Discard, Error, Fatal).
        logged_message: the status was only logged during the call, with this message."""
        if status == OK:
            return
        if status == WARNING:
            fmu_logger(self.name).warning("%s returned Warning at t=%.6g s", function, time)
            return
        if status == FATAL:
            self.fatal = True
        elif status == ERROR:
            self.errored = True
        message = _LAST_MESSAGE.get(self.name, "") if logged_message is None else logged_message
        raise FMUStatusError(self.name, function, status, time, message, logged=logged_message is not None)

    def _call(self, function: str, time: float, *args) -> None:
        self.check(getattr(self.fmu.dll, function)(self.component, *args), function, time)

    def setup_experiment(self, start_time: float, stop_time: float | None) -> None:
        self._call("fmi2SetupExperiment", start_time, False, 0.0, start_time,
                   stop_time is not None, 0.0 if stop_time is None else stop_time)

    def set_start_values(self, values: dict[str, Any], time: float) -> None:
        """Set start values / parameters by variable name (before initialisation)."""
        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        for name, value in values.items():
            var = self.variables[name]
            vrs, vals = by_type.setdefault(var.type, ([], []))
            vrs.append(var.valueReference)
            vals.append(value)
        from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2ValueReference
        for vtype, (vrs, vals) in by_type.items():
            n = len(vrs)
            vr = (fmi2ValueReference * n)(*vrs)
            if vtype == "Real":
                self._call("fmi2SetReal", time, vr, n, (fmi2Real * n)(*[float(v) for v in vals]))
            elif vtype in ("Integer", "Enumeration"):
                self._call("fmi2SetInteger", time, vr, n, (fmi2Integer * n)(*[int(v) for v in vals]))
            elif vtype == "Boolean":
                self._call("fmi2SetBoolean", time, vr, n, (fmi2Boolean * n)(*[bool(v) for v in vals]))
            elif vtype == "String":
                from fmpy.fmi2 import fmi2String
                self._call("fmi2SetString", time, vr, n,
                           (fmi2String * n)(*[str(v).encode("utf-8") for v in vals]))
            else:
                raise ConfigurationError(f"{self.name}: cannot set variables of type {vtype}")

    def enter_initialization_mode(self, time: float) -> None:
        self._call("fmi2EnterInitializationMode", time)
        self.state = "initializing"

    def exit_initialization_mode(self, time: float) -> None:
        self._exit_initialization("fmi2ExitInitializationMode", time)

    def _exit_initialization(self, function: str, time: float, *args) -> None:
        """Leave initialisation mode. A message the FMU logs with status Error or Fatal during this call
        counts as that status returned: FMUs that cannot return an error from initialisation (pythonfmu
        0.7 maps everything but an exception to OK) report it so, and the run must not step on outputs
        the FMU itself called invalid."""
        _LOGGED_ERROR.pop(self.name, None)
        self._call(function, time, *args)
        logged = _LOGGED_ERROR.pop(self.name, None)
        if logged is not None:
            status, message = logged
            self.check(status, function, time, logged_message=message)
        self.state = "stepping"

    def get_real(self, vrs, n: int, out, time: float) -> None:
        self.check(self.c_get_real(self.component, vrs, n, out), "fmi2GetReal", time)

    def set_real(self, vrs, n: int, values, time: float) -> None:
        self.check(self.c_set_real(self.component, vrs, n, values), "fmi2SetReal", time)

    def real_values(self, names: list[str], time: float) -> list[float]:
        """Values of Real variables by name (not for the hot loop)."""
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference
        n = len(names)
        vrs = (fmi2ValueReference * n)(*[self.variables[v].valueReference for v in names])
        out = (fmi2Real * n)()
        self.get_real(vrs, n, out, time)
        return list(out)

    # -- teardown ------------------------------------------------------------------------------
    def reset(self, time: float) -> bool:
        """Terminate the run and reset the instance (fmi2Reset: the state right after instantiation), for
        another run in the same process; False, with nothing called, where the FMI state machine or a
        status of this run does not allow it (then close() it)."""
        if self.fmu is None or self.component is None or self.fatal or self.errored:
            return False
        if self.state in ("initializing", "stepping"):
            if getattr(self.fmu.dll, self.TERMINATE)(self.component) >= DISCARD:
                return False
        if getattr(self.fmu.dll, self.RESET)(self.component) >= DISCARD:
            return False
        self.state = "instantiated"
        return True

    def close(self, time: float) -> None:
        """Terminate and free the instance as far as its state allows; never raises FMU errors."""
        if self.fmu is not None and self.component is not None and not self.fatal:
            try:
                if not self.errored and self.state in ("initializing", "stepping"):
                    status = getattr(self.fmu.dll, self.TERMINATE)(self.component)
                    if status >= DISCARD:
                        LOG.warning("%s: %s returned status %d", self.name, self.TERMINATE, status)
                getattr(self.fmu.dll, self.FREE_INSTANCE)(self.component)
                self.fmu.freeLibrary()
            finally:
                self.component = None
        self.state = "closed"
        if self.unzipdir is not None and not self.fatal:
            # after Fatal the library stays loaded from this folder, so it stays too
            shutil.rmtree(self.unzipdir, ignore_errors=True)
            self.unzipdir = None


def real_array(n: int, values=None):
    """A ctypes fmi2Real[n] (zeros, or the given values)."""
    from fmpy.fmi2 import fmi2Real
    return (fmi2Real * n)() if values is None else (fmi2Real * n)(*values)


def vr_array(vrs: list[int]):
    """A ctypes fmi2ValueReference[len(vrs)]."""
    from fmpy.fmi2 import fmi2ValueReference
    return (fmi2ValueReference * len(vrs))(*vrs)




class Slave3(Slave):
    """An FMI 3.0 Co-Simulation instance behind the same interface as Slave (scalar variables only).

    The FMI 3 functions take the number of values beside the number of value references, and
    fmi3DoStep reports through four out-arguments; thin adapters give the hot loop the FMI 2
    call shapes. Event mode, early return and clocks are not used.
    """

    FMI_VERSION = "3."
    TERMINATE, FREE_INSTANCE, RESET = "fmi3Terminate", "fmi3FreeInstance", "fmi3Reset"

    def instantiate(self) -> None:
        from ctypes import byref as ref

        from fmpy import extract
        from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64

        md = self.description
        self.unzipdir = extract(str(self.path))
        self.fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=self.unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
        _LAST_MESSAGE.pop(self.name, None)
        encoded = self.name.encode("utf-8")

        def log(env, status, category, message):
            _log_message(env, encoded, status, category, message)

        try:
            self.fmu.instantiate(loggingOn=True, logMessage=log)
        except Exception:
            self.fmu.freeLibrary()
            self.fmu = None
            raise FMUStatusError(self.name, "fmi3InstantiateCoSimulation", ERROR, 0.0,
                                 _LAST_MESSAGE.get(self.name, "instantiation failed")) from None
        self.component = self.fmu.component
        dll = self.fmu.dll
        get64, set64, do_step = dll.fmi3GetFloat64, dll.fmi3SetFloat64, dll.fmi3DoStep
        event, terminate, early, last = fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()
        out = (ref(event), ref(terminate), ref(early), ref(last))
        self.c_get_real = lambda c, vrs, n, values: get64(c, vrs, n, values, n)
        self.c_set_real = lambda c, vrs, n, values: set64(c, vrs, n, values, n)
        self.c_do_step = lambda c, t, h, no_set: do_step(c, t, h, no_set, *out)
        self.state = "instantiated"

    _FMI3_NAMES = {"fmi2GetReal": "fmi3GetFloat64", "fmi2SetReal": "fmi3SetFloat64", "fmi2DoStep": "fmi3DoStep"}

    def check(self, status: int, function: str, time: float, logged_message: str | None = None) -> None:
        super().check(status, self._FMI3_NAMES.get(function, function), time, logged_message)

    def setup_experiment(self, start_time: float, stop_time: float | None) -> None:
        self._experiment = (start_time, stop_time)   # FMI 3 takes them when entering initialisation

    def enter_initialization_mode(self, time: float) -> None:
        start, stop = self._experiment
        self._call("fmi3EnterInitializationMode", time, False, 0.0, start, stop is not None,
                   0.0 if stop is None else stop)
        self.state = "initializing"

    def exit_initialization_mode(self, time: float) -> None:
        self._exit_initialization("fmi3ExitInitializationMode", time)

    def get_real(self, vrs, n: int, out, time: float) -> None:
        self.check(self.c_get_real(self.component, vrs, n, out), "fmi3GetFloat64", time)

    def set_real(self, vrs, n: int, values, time: float) -> None:
        self.check(self.c_set_real(self.component, vrs, n, values), "fmi3SetFloat64", time)

    def set_start_values(self, values: dict[str, Any], time: float) -> None:
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64, fmi3Int32, fmi3ValueReference

        kinds = {"Float64": (fmi3Float64, float, "fmi3SetFloat64"), "Int32": (fmi3Int32, int, "fmi3SetInt32"),
                 "Boolean": (fmi3Boolean, bool, "fmi3SetBoolean")}
        for name, value in values.items():
            var = self.variables[name]
            if var.type not in kinds:
                raise ConfigurationError(f"{self.name}: cannot set FMI 3 variables of type {var.type} ({name})")
            ctype, convert, function = kinds[var.type]
            self._call(function, time, (fmi3ValueReference * 1)(var.valueReference), 1, (ctype * 1)(convert(value)), 1)
