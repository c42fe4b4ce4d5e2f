"""Mock FMU that fails on purpose: output y = time; from fail_time on, do_step fails.

mode 0: never fails; mode 1: logs an error message and returns False (pythonfmu -> fmi2Discard);
mode 2: raises (pythonfmu -> fmi2Fatal); mode 3: logs a warning in every step and succeeds;
mode 4: logs an error when leaving initialisation mode, which pythonfmu still answers with OK (as
our FMUs report a parameter out of range or an initial solve that failed); mode 5: aborts the whole
process (SIGABRT, as pythonfmu can after Fatal); mode 6: hangs (sleeps for an hour) in do_step.
With the environment variable TSMOCK_FAIL_INSTANTIATE set, instantiation fails (fmi2Instantiate
returns NULL).
"""
import os
import time

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status


class TsMockFail(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if os.environ.get("TSMOCK_FAIL_INSTANTIATE"):
            raise RuntimeError("mock instantiation failure")
        self.mode = 0
        self.fail_time = 1.0
        self.y = 0.0
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("fail_time", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        if self.mode == 4:
            self.log("mock error in initialisation", Fmi2Status.error)

    def do_step(self, current_time, step_size):
        if self.mode == 3:
            self.log(f"mock warning at t={current_time:g}", Fmi2Status.warning)
        if self.mode in (5, 6) and current_time >= self.fail_time - 1e-12:
            if self.mode == 5:
                os.abort()
            time.sleep(3600.0)
        if self.mode in (1, 2) and current_time >= self.fail_time - 1e-12:
            if self.mode == 1:
                self.log(f"mock discard at t={current_time:g}", Fmi2Status.error)
                return False
            raise RuntimeError(f"mock fatal at t={current_time:g}")
        self.y = current_time + step_size
        return True
