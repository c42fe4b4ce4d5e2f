"""Errors of the co-simulation master.

Every error a user can cause or meet (a bad file, an unknown variable, an FMU that fails) is a
`MasterError`; the CLI prints its message as one line. Programming errors stay ordinary exceptions.
"""
from __future__ import annotations


class MasterError(Exception):
    """Base of all errors the master reports to a user."""


class SystemFileError(MasterError):
    """A system, parameter, FMU or table file is missing, unreadable or not valid."""


class ConfigurationError(MasterError):
    """The system is readable but cannot run as configured (unknown variable, bad setting, ...)."""


class UnitMismatchError(ConfigurationError):
    """A connection joins two variables with different units."""


class AlgebraicLoopError(ConfigurationError):
    """The direct dependencies through connections form a cycle (a real algebraic loop)."""


class FMUStatusError(MasterError):
    """An FMU returned Discard, Error or Fatal; the run stopped.

    Attributes: component (instance name), function (FMI function), status (2, 3 or 4),
    time [s] (communication point at which the call was made), message (last FMU log message),
    logged (True: the function returned OK but the FMU logged a message with this status during it).
    """

    STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}

    def __init__(self, component: str, function: str, status: int, time: float, message: str = "",
                 logged: bool = False):
        self.component = component
        self.function = function
        self.status = status
        self.time = time
        self.message = " ".join(message.split())    # one line, whatever the FMU logged
        self.logged = logged
        name = self.STATUS_NAMES.get(status, f"illegal status {status}")
        if function == "fmi2Instantiate":
            text = f"FMU '{component}' could not be instantiated"
        elif logged:
            text = f"FMU '{component}' logged {name} during {function} at t={time:.6g} s"
        else:
            text = f"FMU '{component}' returned {name} from {function} at t={time:.6g} s"
        if self.message:
            text += f": {self.message}"
        super().__init__(text)

    @property
    def status_name(self) -> str:
        return self.STATUS_NAMES.get(self.status, str(self.status))
