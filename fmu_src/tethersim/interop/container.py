"""A system as a fmu-manipulation-toolbox container description (the JSON `fmucontainer` reads).

`fmucontainer -container <file>.json -fmu-directory <dir>` then builds one FMU holding the system's
FMUs. Measured (tests/test_interop_peers.py): its default mode is the sample-all-then-set Jacobi
scheme, ``sequential=True`` is Gauss-Seidel in the order of the "fmu" list.

Group connections are expanded first (the container knows variables only); the container's own
outputs are named ``<simulator>.<variable>`` with the dot replaced, as the JSON gives them.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .osp import Endpoint, Model, OspFormatError, OspSystem, variable_connections


def output_name(end: Endpoint) -> str:
    """The container port exposing a variable (output or input): simulator and variable joined by '_'."""
    return f"{end.simulator}_{end.name}"


def container_description(system: OspSystem, outputs: Sequence[str], name: str = "Container.fmu",
                          models: Mapping[str, Model] | None = None, sequential: bool = False,
                          inputs: Sequence[str] = ()) -> dict[str, Any]:
    """The JSON-ready description of `system` as one container FMU.

    outputs, inputs: `simulator.variable` names to expose as the container's outputs and inputs (an
    exposed input is how a host drives, e.g., the thrusters from a manoeuvre table). models are needed
    only when the system has group connections. FMUs are referred to by file name (give
    -fmu-directory their folder)."""
    by_name = {s.name: s for s in system.simulators}
    fmu_names = [Path(s.source).name for s in system.simulators]
    if len(set(fmu_names)) != len(fmu_names):
        raise OspFormatError(f"FMU file names {fmu_names} repeat: a container refers to FMUs by file name")
    fmu_of = {s.name: Path(s.source).name for s in system.simulators}
    links = [[fmu_of[a.simulator], a.name, fmu_of[b.simulator], b.name] for a, b in variable_connections(system, models)]
    def endpoint(full: str, what: str) -> Endpoint:
        simulator, dot, variable = full.partition(".")
        if not dot or simulator not in by_name:
            raise OspFormatError(f"{what} {full!r}: write simulator.variable with a simulator of the system")
        return Endpoint(simulator, variable)

    exposed = [[fmu_of[e.simulator], e.name, output_name(e)] for e in (endpoint(n, "output") for n in outputs)]
    driven = [[output_name(e), fmu_of[e.simulator], e.name] for e in (endpoint(n, "input") for n in inputs)]
    starts = [[fmu_of[s.name], variable, value] for s in system.simulators for variable, value in s.initial_values]
    description: dict[str, Any] = {"name": name, "step_size": system.base_step_size, "fmu": fmu_names,
                                   "link": links, "output": exposed, "start": starts}
    if driven:
        description["input"] = driven
    if sequential:
        description["sequential"] = True
    return description
