"""Object model of a co-simulation system, as read from an SSP system structure file.

Plain data only: nothing here touches an FMU. Names follow SSP: an *element* is a component of
the system, a *connector* is a variable it exposes, a connection joins two connectors; an endpoint
whose element is None is a connector of the system itself (e.g. one current input fanned out to
several components).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ALGORITHMS = ("gauss-seidel", "jacobi")
#: How connected inputs start (RunSettings.connection_start).
CONNECTION_STARTS = ("propagate", "zero")
INTERPOLATIONS = ("linear", "hold")


@dataclass(frozen=True)
class Endpoint:
    """One end of a connection: `element` None means the system's own connector."""

    element: str | None
    connector: str

    def __str__(self) -> str:
        return self.connector if self.element is None else f"{self.element}.{self.connector}"


@dataclass(frozen=True)
class Connection:
    """start -> end; the value is transformed as end = factor * start + offset (SSP LinearTransformation)."""

    start: Endpoint
    end: Endpoint
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Connector:
    """A connector as declared in the .ssd: kind is input/output/parameter/calculatedParameter/inout."""

    name: str
    kind: str
    type: str | None = None
    unit: str | None = None


@dataclass(frozen=True)
class Component:
    """An FMU instance of the system; `source` is the resolved path of its .fmu file."""

    name: str
    source: Path
    connectors: tuple[Connector, ...] = ()


@dataclass(frozen=True)
class Experiment:
    """Default experiment: SSP startTime/stopTime plus the master settings SSP 1.0 has no place for
    (kept in an annotation of type `org.tethersim.experiment`). None means "not given"."""

    start_time: float = 0.0
    stop_time: float | None = None
    step_size: float | None = None
    algorithm: str | None = None
    input: Path | None = None
    interpolation: str | None = None


@dataclass
class SystemDescription:
    """A system ready to be resolved against its FMUs.

    parameters: hierarchical name (`component.variable`, or a system connector name) -> typed value
    (float, int, bool or str), with SSP precedence already applied (later bindings over earlier,
    system level over component level); parameter_units: the unit written with a Real value, if any.
    """

    name: str
    path: Path
    components: dict[str, Component]
    connectors: dict[str, Connector]
    connections: list[Connection]
    parameters: dict[str, Any]
    experiment: Experiment
    parameter_sources: list[str] = field(default_factory=list)
    parameter_units: dict[str, str] = field(default_factory=dict)   # units given with the values
    _keepalive: Any = field(default=None, repr=False)   # temporary directory of an extracted .ssp
