"""The OSP-IS view of the tether interface between UnderwaterVehicle and UmbilicalCable.

Variable names are those of design.md section 2. Each FMU declares its tether end twice:

- a ``LinearMechanicalPort`` (the power bond): Force + LinearVelocity, axes x y z (NED);
- a ``LinearMechanicalQuasiPort``: Force + LinearDisplacement, axes x y z (NED).

Both ports share the same force variables. The vehicle's force is an input (``cable_force_*``) and
its position and velocity are outputs (``tether_*``, ``tether_v*``); the cable is the opposite
(inputs ``end_*``, ``end_v*``, output ``end_force_*``), so causalities are opposite across the
connection as OSP-IS requires.

The standard system connects the two quasi-ports (position one way, force the other) and the two
LinearVelocity groups nested in the ports (velocity). Connecting both ports as a whole would
connect each force input twice, which libcosim refuses.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

from .osp import (AXES, SI_UNITS, Connection, Endpoint, GroupVariable, OspModelDescription, OspSystem,
                  Simulator, VariableGroup, write_model_description)

VEHICLE_MODEL = "UnderwaterVehicle"
CABLE_MODEL = "UmbilicalCable"
VEHICLE = "vehicle"
CABLE = "cable"

# model -> (force variable prefix, position prefix, velocity prefix), one variable per axis
_TETHER_VARIABLES = {
    VEHICLE_MODEL: ("cable_force_", "tether_", "tether_v"),
    CABLE_MODEL: ("end_force_", "end_", "end_v"),
}
# model -> names of (port, port force, port velocity, quasi-port, quasi-port force, quasi-port position)
GROUP_NAMES = {
    VEHICLE_MODEL: ("tether_port", "tether_port_force", "tether_velocity",
                    "tether_quasi_port", "tether_quasi_port_force", "tether_position"),
    CABLE_MODEL: ("end_port", "end_port_force", "end_velocity",
                  "end_quasi_port", "end_quasi_port_force", "end_position"),
}
_UNITS = tuple(SI_UNITS[name] for name in ("N", "m", "m/s"))


def _quantity(kind: str, name: str, prefix: str, unit: str) -> VariableGroup:
    return VariableGroup(kind, name, tuple(GroupVariable(prefix + axis, unit, axis) for axis in AXES))


def tether_model_description(model: str) -> OspModelDescription:
    """The OSP model description of UnderwaterVehicle or UmbilicalCable (by model name)."""
    if model not in _TETHER_VARIABLES:
        raise ValueError(f"model={model!r}, allowed {sorted(_TETHER_VARIABLES)}")
    force, position, velocity = _TETHER_VARIABLES[model]
    port, port_force, port_velocity, quasi, quasi_force, quasi_position = GROUP_NAMES[model]
    return OspModelDescription(model, (
        VariableGroup("LinearMechanicalPort", port, groups=(
            _quantity("Force", port_force, force, "N"),
            _quantity("LinearVelocity", port_velocity, velocity, "m/s"))),
        VariableGroup("LinearMechanicalQuasiPort", quasi, groups=(
            _quantity("Force", quasi_force, force, "N"),
            _quantity("LinearDisplacement", quasi_position, position, "m"))),
    ), _UNITS)


def write_tether_descriptions(fmus: Iterable[Path]) -> list[Path]:
    """Write <Model>_OspModelDescription.xml beside each UnderwaterVehicle.fmu or UmbilicalCable.fmu among
    `fmus` (where libcosim looks for it); other FMUs are passed over. Returns the files written."""
    return [write_model_description(tether_model_description(Path(f).stem), Path(f).parent)
            for f in fmus if Path(f).stem in _TETHER_VARIABLES]


def tether_connections(vehicle: str = VEHICLE, cable: str = CABLE) -> tuple[Connection, ...]:
    """The VariableGroupConnections of the standard system (see the module docstring)."""
    v, c = GROUP_NAMES[VEHICLE_MODEL], GROUP_NAMES[CABLE_MODEL]
    return (
        Connection(Endpoint(vehicle, v[3]), Endpoint(cable, c[3]), group=True),
        Connection(Endpoint(vehicle, v[2]), Endpoint(cable, c[2]), group=True),
    )


def tether_system(vehicle_source: str, cable_source: str, base_step_size: float,
                  vehicle_values: Mapping[str, float] | None = None,
                  cable_values: Mapping[str, float] | None = None,
                  start_time: float = 0.0, end_time: float | None = None) -> OspSystem:
    """The standard two-FMU system as an OspSystem (sources relative to the system file)."""
    return OspSystem(
        (Simulator(VEHICLE, vehicle_source, dict(vehicle_values or {})),
         Simulator(CABLE, cable_source, dict(cable_values or {}))),
        tether_connections(), base_step_size, start_time, end_time)
