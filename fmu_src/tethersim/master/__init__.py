"""Generic FMI 2.0 co-simulation master on fmpy; systems from SSP files.

It knows nothing of vehicles or cables. Layers (after libcosim): `ssp`/`system` read and hold the
system; `slave` wraps one FMU instance; `algorithm` resolves connections and steps
(Gauss-Seidel, Jacobi); `inputs` drives unconnected inputs from time tables; `results` records;
`execution` owns time and the loop.

    from tethersim.master import read_system, simulate, RunSettings
    result = simulate(read_system("models/TetheredVehicle.ssd"), RunSettings(stop_time=10))
"""
from .errors import (AlgebraicLoopError, ConfigurationError, FMUStatusError, MasterError, SystemFileError,
                     UnitMismatchError)
from .execution import RunResult, RunSettings, Simulation, simulate, time_grid
from .pool import InstancePool
from .ssp import read_system, validate_ssd, validate_ssv
from .system import ALGORITHMS, INTERPOLATIONS, SystemDescription

__all__ = [
    "AlgebraicLoopError", "ConfigurationError", "FMUStatusError", "MasterError", "SystemFileError",
    "UnitMismatchError", "InstancePool", "RunResult", "RunSettings", "Simulation", "simulate", "time_grid", "read_system",
    "validate_ssd", "validate_ssv", "ALGORITHMS", "INTERPOLATIONS", "SystemDescription",
]
