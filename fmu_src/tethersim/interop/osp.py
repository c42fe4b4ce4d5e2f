"""OSP interface specification (OSP-IS): model descriptions, system structures and their rules.

The Open Simulation Platform's interface specification adds two files to plain FMUs:

- ``<modelName>_OspModelDescription.xml`` declares *variable groups* of an FMU: physical quantities
  (``Force``, ``LinearVelocity``, ``LinearDisplacement``: one to three Real variables, one per
  axis x, y, z) and ports made of two of them (``LinearMechanicalPort`` = Force + LinearVelocity,
  a power bond; ``LinearMechanicalQuasiPort`` = Force + LinearDisplacement). libcosim looks for the
  file beside the FMU, then beside the ``OspSystemStructure.xml``; ``modelName`` is the FMU's
  modelDescription ``modelName``.
- ``OspSystemStructure.xml`` is the system libcosim runs: simulators (FMU sources, initial values),
  ``VariableConnection`` and ``VariableGroupConnection`` elements, base step size and algorithm.

Element names, namespaces and element order follow the schemas ``OspModelDescription-1.0.1.xsd``
(osp-validator repository) and ``OspSystemStructure.xsd`` (libcosim ``data/xsd``). libcosim
expands a VariableGroupConnection by position: the n-th sub-group of one side to the n-th of the
other, then the n-th variable to the n-th variable, so the order inside a group is part of the
interface.

`check_model_description` and `check_system` report the rules that matter when models are
connected (named after the osp-validator rules they correspond to):

=====================  ==================================================================  ============================
rule                   meaning                                                             osp-validator
=====================  ==================================================================  ============================
unknown-variable       a group refers to a variable the FMU does not have                  VE_VariableGroup_1
duplicate-group-name   two groups of one model share a name                                VE_VariableGroup_2
duplicate-axis         two variables of one group declare the same axis                    VE_VariableGroup_4
group-causality        a quantity group mixes causalities, or holds a non-input/output    VE_Force_1 and siblings
group-type             a quantity group holds a non-Real variable                          VE_Force_2 and siblings
group-unit             unit missing, unknown, of the wrong dimension, or mixed in a group  VE_Force_3 and siblings
port-causality         the two halves of a port do not have opposite causalities           VE_LinearMechanicalPort_1,
                                                                                           VE_LinearMechanicalQuasiPort_1
connection-group-type  a group connection joins groups of different types                  VE_VariableGroupConnection_1
connection-shape       connected groups differ in sub-groups or variable count            (libcosim refuses to load)
connection-causality   a resulting variable connection is not one output to one input     VE_VariableConnection_2
connection-type        a resulting variable connection joins different data types          VE_VariableConnection_1
connection-unit        a resulting variable connection joins different units               VE_VariableConnection_3
connection-axis        a resulting variable connection joins different axes                VE_VariableConnection_5,
                                                                                           VE_VariableGroupConnection_4
input-connected-twice  one input is the target of two connections                          (libcosim refuses to load)
unknown-simulator      a connection names a simulator that is not in the system
unknown-group          a group connection names a group the model description lacks
=====================  ==================================================================  ============================

Units are compatible when dimension, factor and offset agree: libcosim connects values as they
are, without conversion.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

MODEL_DESCRIPTION_NAMESPACE = "https://open-simulation-platform.com/OspModelDescription/1.0.1"
MODEL_DESCRIPTION_VERSION = "1.0"  # the schema fixes the attribute value
SYSTEM_STRUCTURE_NAMESPACE = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
SYSTEM_STRUCTURE_VERSION = "0.1"  # the schema fixes the attribute value
MODEL_DESCRIPTION_SUFFIX = "_OspModelDescription.xml"
SYSTEM_STRUCTURE_FILE = "OspSystemStructure.xml"

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
AXES = ("x", "y", "z")
MAX_QUANTITY_VARIABLES = 3  # one per axis (maxOccurs="3" in the schema)

# Quantity groups and the SI dimension of their variables (exponents of BASE_UNITS).
QUANTITY_DIMENSIONS: dict[str, dict[str, int]] = {
    "Force": {"kg": 1, "m": 1, "s": -2},
    "LinearVelocity": {"m": 1, "s": -1},
    "LinearDisplacement": {"m": 1},
}
# Port groups: the two quantity groups they hold, in schema order; their causalities are opposite.
PORT_PARTS: dict[str, tuple[str, str]] = {
    "LinearMechanicalPort": ("Force", "LinearVelocity"),
    "LinearMechanicalQuasiPort": ("Force", "LinearDisplacement"),
}
GENERIC = "Generic"
# Order of the top-level group elements in VariableGroupsType (an xs:sequence), restricted to the
# kinds this module handles.
SCHEMA_ORDER = ("Generic", "Force", "LinearVelocity", "LinearDisplacement", "LinearMechanicalPort",
                "LinearMechanicalQuasiPort")
GROUP_KINDS = frozenset(SCHEMA_ORDER)
ALGORITHMS = ("fixedStep",)  # ecco needs its own configuration block, not written here


class OspFormatError(ValueError):
    """A description that breaks the OSP-IS schema (structure, names, values)."""


# ------------------------------------------------------------------------------------------------------
# Units
# ------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Unit:
    """An FMI/OSP unit: value_SI = factor * value + offset, dimension as exponents of BASE_UNITS."""

    name: str
    exponents: tuple[tuple[str, int], ...] = ()
    factor: float = 1.0
    offset: float = 0.0

    def __post_init__(self):
        cleaned = {}
        for base, exponent in self.exponents:
            if base not in BASE_UNITS:
                raise OspFormatError(f"unit {self.name!r}: base unit {base!r} is not one of {BASE_UNITS}")
            if exponent:
                cleaned[base] = int(exponent)
        object.__setattr__(self, "exponents", tuple(sorted(cleaned.items())))
        if not (math.isfinite(self.factor) and self.factor != 0.0 and math.isfinite(self.offset)):
            raise OspFormatError(f"unit {self.name!r}: factor={self.factor!r} must be finite and non-zero, "
                                 f"offset={self.offset!r} finite")

    @classmethod
    def si(cls, name: str, factor: float = 1.0, offset: float = 0.0, **exponents: int) -> "Unit":
        return cls(name, tuple(exponents.items()), factor, offset)

    def same_dimension(self, dimension: Mapping[str, int]) -> bool:
        return dict(self.exponents) == {k: v for k, v in dimension.items() if v}

    def compatible(self, other: "Unit") -> bool:
        """Same dimension, factor and offset: values can be passed on without conversion."""
        return (self.exponents, self.factor, self.offset) == (other.exponents, other.factor, other.offset)


# The SI units of the tether interface, used when neither file defines a unit of that name.
SI_UNITS: dict[str, Unit] = {u.name: u for u in (
    Unit.si("N", kg=1, m=1, s=-2),
    Unit.si("m", m=1),
    Unit.si("m/s", m=1, s=-1),
)}


# ------------------------------------------------------------------------------------------------------
# Model description (variable groups)
# ------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GroupVariable:
    """A reference to an FMU variable inside a group; unit None means the FMU variable's unit."""

    ref: str
    unit: str | None = None
    axis: str | None = None

    def __post_init__(self):
        if not self.ref:
            raise OspFormatError("a group variable needs a non-empty ref")
        if self.axis is not None and self.axis not in AXES:
            raise OspFormatError(f"variable {self.ref!r}: axis={self.axis!r}, allowed {AXES}")


@dataclass(frozen=True)
class VariableGroup:
    """A variable group: a quantity (variables only), a port (its two quantity groups) or Generic."""

    kind: str
    name: str
    variables: tuple[GroupVariable, ...] = ()
    groups: tuple["VariableGroup", ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "variables", tuple(self.variables))
        object.__setattr__(self, "groups", tuple(self.groups))
        if self.kind not in GROUP_KINDS:
            raise OspFormatError(f"group {self.name!r}: kind={self.kind!r}, allowed {sorted(GROUP_KINDS)}")
        if not self.name:
            raise OspFormatError(f"a {self.kind} group needs a non-empty name")
        if self.kind in QUANTITY_DIMENSIONS:
            if self.groups or not 1 <= len(self.variables) <= MAX_QUANTITY_VARIABLES:
                raise OspFormatError(f"{self.kind} {self.name!r}: holds 1 to {MAX_QUANTITY_VARIABLES} variables "
                                     f"and no groups, got {len(self.variables)} variables and "
                                     f"{len(self.groups)} groups")
        elif self.kind in PORT_PARTS:
            kinds = tuple(g.kind for g in self.groups)
            if self.variables or kinds != PORT_PARTS[self.kind]:
                raise OspFormatError(f"{self.kind} {self.name!r}: holds exactly {' + '.join(PORT_PARTS[self.kind])}"
                                     f" in this order, got groups {kinds} and {len(self.variables)} variables")

    def walk(self) -> Iterator["VariableGroup"]:
        """This group and all nested ones, depth first."""
        yield self
        for group in self.groups:
            yield from group.walk()


@dataclass(frozen=True)
class OspModelDescription:
    """The contents of ``<model_name>_OspModelDescription.xml``."""

    model_name: str
    groups: tuple[VariableGroup, ...]
    units: tuple[Unit, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "groups", tuple(self.groups))
        object.__setattr__(self, "units", tuple(self.units))
        if not self.model_name:
            raise OspFormatError("an OSP model description needs the FMU's modelName")

    @property
    def file_name(self) -> str:
        return self.model_name + MODEL_DESCRIPTION_SUFFIX

    def walk(self) -> Iterator[VariableGroup]:
        for group in self.groups:
            yield from group.walk()

    def find(self, name: str) -> VariableGroup | None:
        """The group of that name, top level or nested (libcosim accepts both in connections)."""
        return next((g for g in self.walk() if g.name == name), None)


def _indent(element: ET.Element) -> None:
    ET.indent(element, space="    ")


def _tostring(root: ET.Element) -> bytes:
    _indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def model_description_xml(description: OspModelDescription) -> bytes:
    """The XML text of an OspModelDescription (UTF-8, top-level groups in schema order)."""
    ns = MODEL_DESCRIPTION_NAMESPACE
    root = ET.Element(f"{{{ns}}}OspModelDescription", version=MODEL_DESCRIPTION_VERSION)
    if description.units:
        units = ET.SubElement(root, f"{{{ns}}}UnitDefinitions")
        for unit in description.units:
            element = ET.SubElement(units, f"{{{ns}}}Unit", name=unit.name)
            base = {k: str(v) for k, v in unit.exponents}
            if unit.factor != 1.0:
                base["factor"] = repr(unit.factor)
            if unit.offset != 0.0:
                base["offset"] = repr(unit.offset)
            ET.SubElement(element, f"{{{ns}}}BaseUnit", base)
    groups = ET.SubElement(root, f"{{{ns}}}VariableGroups")

    def add(parent: ET.Element, group: VariableGroup) -> None:
        element = ET.SubElement(parent, f"{{{ns}}}{group.kind}", name=group.name)
        for variable in group.variables:
            attributes = {"ref": variable.ref}
            if variable.unit is not None:
                attributes["unit"] = variable.unit
            if variable.axis is not None:
                attributes["axis"] = variable.axis
            ET.SubElement(element, f"{{{ns}}}Variable", attributes)
        for sub in group.groups:
            add(element, sub)

    for group in sorted(description.groups, key=lambda g: SCHEMA_ORDER.index(g.kind)):
        add(groups, group)
    ET.register_namespace("", ns)
    return _tostring(root)


def write_model_description(description: OspModelDescription, directory: Path) -> Path:
    """Write ``<model_name>_OspModelDescription.xml`` into directory (beside the FMU); returns its path."""
    path = Path(directory) / description.file_name
    path.write_bytes(model_description_xml(description))
    return path


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _float(text: str | None, what: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise OspFormatError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise OspFormatError(f"{what}: {text!r} is not finite")
    return value


def read_model_description(path: Path) -> OspModelDescription:
    """Read an ``<modelName>_OspModelDescription.xml``; the model name comes from the file name."""
    path = Path(path)
    if not path.name.endswith(MODEL_DESCRIPTION_SUFFIX):
        raise OspFormatError(f"{path.name}: an OSP model description is named <modelName>{MODEL_DESCRIPTION_SUFFIX}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise OspFormatError(f"{path}: not well-formed XML: {exc}") from None
    if _local(root.tag) != "OspModelDescription":
        raise OspFormatError(f"{path}: root element is {_local(root.tag)!r}, expected 'OspModelDescription'")
    units = []
    for element in root.iter():
        if _local(element.tag) == "Unit":
            base = next((c for c in element if _local(c.tag) == "BaseUnit"), None)
            attributes = dict(base.attrib) if base is not None else {}
            factor = _float(attributes.pop("factor", "1"), f"unit {element.get('name')!r} factor")
            offset = _float(attributes.pop("offset", "0"), f"unit {element.get('name')!r} offset")
            exponents = tuple((k, int(v)) for k, v in attributes.items())
            units.append(Unit(element.get("name", ""), exponents, factor, offset))

    def parse(element: ET.Element) -> VariableGroup:
        variables, groups = [], []
        for child in element:
            if _local(child.tag) == "Variable":
                variables.append(GroupVariable(child.get("ref", ""), child.get("unit"), child.get("axis")))
            else:
                groups.append(parse(child))
        return VariableGroup(_local(element.tag), element.get("name", ""), tuple(variables), tuple(groups))

    groups_element = next((c for c in root if _local(c.tag) == "VariableGroups"), None)
    groups = tuple(parse(child) for child in groups_element) if groups_element is not None else ()
    return OspModelDescription(path.name[:-len(MODEL_DESCRIPTION_SUFFIX)], groups, tuple(units))


# ------------------------------------------------------------------------------------------------------
# The FMU side: what a check needs from modelDescription.xml
# ------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FmuVariable:
    name: str
    causality: str        # FMI 2.0 causality: input, output, parameter, ...
    type: str             # Real, Integer, Boolean, String, Enumeration
    unit: str | None = None


@dataclass(frozen=True)
class FmuInterface:
    """The variables and unit definitions of one FMU, by name."""

    model_name: str
    variables: Mapping[str, FmuVariable]
    units: Mapping[str, Unit] = field(default_factory=dict)

    @classmethod
    def from_fmu(cls, fmu: Path) -> "FmuInterface":
        """Read an FMU's (or an extracted modelDescription.xml's) interface with fmpy."""
        from fmpy import read_model_description

        md = read_model_description(str(fmu))
        units = {}
        for unit in md.unitDefinitions:
            base = unit.baseUnit
            if base is None:
                units[unit.name] = Unit(unit.name)
            else:
                exponents = tuple((b, getattr(base, b)) for b in BASE_UNITS)
                units[unit.name] = Unit(unit.name, exponents, base.factor, base.offset)
        variables = {v.name: FmuVariable(v.name, v.causality, v.type, getattr(v, "unit", None))
                     for v in md.modelVariables}
        return cls(md.modelName, variables, units)


# ------------------------------------------------------------------------------------------------------
# Problems and the model description check
# ------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Problem:
    """One broken rule: `rule` (see the module table), `where` (simulator/group), `message`."""

    rule: str
    where: str
    message: str

    def __str__(self) -> str:
        return f"{self.where}: {self.message} [{self.rule}]"


def _resolve_unit(name: str | None, description: OspModelDescription, fmu: FmuInterface) -> Unit | None:
    """Look a unit name up as OSP-IS says: the OSP file's UnitDefinitions override the FMU's."""
    if name is None:
        return None
    for unit in description.units:
        if unit.name == name:
            return unit
    if name in fmu.units:
        return fmu.units[name]
    return SI_UNITS.get(name)


def _variable_unit_name(variable: GroupVariable, fmu: FmuInterface) -> str | None:
    if variable.unit is not None:
        return variable.unit
    fmu_variable = fmu.variables.get(variable.ref)
    return fmu_variable.unit if fmu_variable is not None else None


def check_model_description(description: OspModelDescription, fmu: FmuInterface,
                            where: str | None = None) -> list[Problem]:
    """All OSP-IS rule violations of one model description against its FMU (empty list: fine)."""
    where = where or description.model_name
    problems: list[Problem] = []
    seen: set[str] = set()
    for group in description.walk():
        at = f"{where}/{group.name}"
        if group.name in seen:
            problems.append(Problem("duplicate-group-name", at, f"group name {group.name!r} is used twice"))
        seen.add(group.name)
        axes = [v.axis for v in group.variables if v.axis is not None]
        for axis in sorted({a for a in axes if axes.count(a) > 1}):
            problems.append(Problem("duplicate-axis", at, f"axis {axis!r} is declared by more than one variable"))
        for variable in group.variables:
            if variable.ref not in fmu.variables:
                problems.append(Problem("unknown-variable", at, f"variable {variable.ref!r} is not in the FMU "
                                                                f"{fmu.model_name}"))
        if group.kind in QUANTITY_DIMENSIONS:
            problems.extend(_check_quantity(group, description, fmu, at))
        elif group.kind in PORT_PARTS:
            first, second = group.groups
            a, b = _group_causality(first, fmu), _group_causality(second, fmu)
            if a is not None and b is not None and not {a, b} == {"input", "output"}:
                problems.append(Problem(
                    "port-causality", at,
                    f"{first.kind} {first.name!r} is {a} and {second.kind} {second.name!r} is {b}; "
                    f"a {group.kind} needs one input and one output"))
    return problems


def _group_causality(group: VariableGroup, fmu: FmuInterface) -> str | None:
    """The common causality of a quantity group, None if mixed or unknown (reported elsewhere)."""
    causalities = {fmu.variables[v.ref].causality for v in group.variables if v.ref in fmu.variables}
    return causalities.pop() if len(causalities) == 1 else None


def _check_quantity(group: VariableGroup, description: OspModelDescription, fmu: FmuInterface,
                    at: str) -> list[Problem]:
    problems = []
    known = [fmu.variables[v.ref] for v in group.variables if v.ref in fmu.variables]
    causalities = sorted({v.causality for v in known})
    if len(causalities) > 1:
        problems.append(Problem("group-causality", at, f"{group.kind} mixes causalities {causalities}"))
    for causality in causalities:
        if causality not in ("input", "output"):
            problems.append(Problem("group-causality", at,
                                    f"{group.kind} holds a variable of causality {causality!r}; "
                                    f"a physical quantity group is input or output"))
    for variable in known:
        if variable.type != "Real":
            problems.append(Problem("group-type", at, f"variable {variable.name!r} is {variable.type}, "
                                                      f"a {group.kind} holds Real variables"))
    units = []
    for variable in group.variables:
        name = _variable_unit_name(variable, fmu)
        unit = _resolve_unit(name, description, fmu)
        if name is None:
            problems.append(Problem("group-unit", at, f"variable {variable.ref!r} has no unit"))
        elif unit is None:
            problems.append(Problem("group-unit", at, f"variable {variable.ref!r}: unit {name!r} is not defined"))
        elif not unit.same_dimension(QUANTITY_DIMENSIONS[group.kind]):
            problems.append(Problem("group-unit", at, f"variable {variable.ref!r}: unit {name!r} is not a "
                                                      f"{group.kind} unit"))
        else:
            units.append(unit)
    if any(not units[0].compatible(u) for u in units[1:]):
        problems.append(Problem("group-unit", at, f"{group.kind} mixes units {sorted({u.name for u in units})}"))
    return problems


# ------------------------------------------------------------------------------------------------------
# System structure
# ------------------------------------------------------------------------------------------------------
InitialValue = float | int | bool | str


@dataclass(frozen=True)
class Simulator:
    """One FMU instance. `source` is the FMU path as written (relative to the system file's folder).

    initial_values: variable name -> value; the Python type picks the OSP element (float Real,
    int Integer, bool Boolean, str String), so give floats for Real parameters.
    """

    name: str
    source: str
    initial_values: tuple[tuple[str, InitialValue], ...] = ()
    step_size: float | None = None

    def __post_init__(self):
        if isinstance(self.initial_values, Mapping):
            object.__setattr__(self, "initial_values", tuple(self.initial_values.items()))
        else:
            object.__setattr__(self, "initial_values", tuple(self.initial_values))
        if not self.name or "." in self.name:
            raise OspFormatError(f"simulator name {self.name!r} must be non-empty and without '.'")
        if not self.source:
            raise OspFormatError(f"simulator {self.name!r}: source (FMU path) is empty")
        for variable, value in self.initial_values:
            if not isinstance(value, (float, int, bool, str)):
                raise OspFormatError(f"simulator {self.name!r}: initial value of {variable!r} is a "
                                     f"{type(value).__name__}, allowed float, int, bool, str")
            if isinstance(value, float) and not math.isfinite(value):
                raise OspFormatError(f"simulator {self.name!r}: initial value of {variable!r} is {value!r}")
        if self.step_size is not None and not (math.isfinite(self.step_size) and self.step_size > 0.0):
            raise OspFormatError(f"simulator {self.name!r}: step_size={self.step_size!r} must be > 0")


@dataclass(frozen=True)
class Endpoint:
    simulator: str
    name: str

    def __str__(self) -> str:
        return f"{self.simulator}.{self.name}"


@dataclass(frozen=True)
class Connection:
    """A VariableConnection (group=False: two variable names) or a VariableGroupConnection."""

    a: Endpoint
    b: Endpoint
    group: bool = False


@dataclass(frozen=True)
class OspSystem:
    """The contents of an OspSystemStructure.xml (fixed-step algorithm)."""

    simulators: tuple[Simulator, ...]
    connections: tuple[Connection, ...]
    base_step_size: float
    start_time: float = 0.0
    end_time: float | None = None
    algorithm: str = "fixedStep"

    def __post_init__(self):
        object.__setattr__(self, "simulators", tuple(self.simulators))
        object.__setattr__(self, "connections", tuple(self.connections))
        if not (math.isfinite(self.base_step_size) and self.base_step_size > 0.0):
            raise OspFormatError(f"base_step_size={self.base_step_size!r} must be finite and > 0")
        if not math.isfinite(self.start_time):
            raise OspFormatError(f"start_time={self.start_time!r} must be finite")
        if self.end_time is not None and not (math.isfinite(self.end_time) and self.end_time > self.start_time):
            raise OspFormatError(f"end_time={self.end_time!r} must be finite and after start_time={self.start_time!r}")
        if self.algorithm not in ALGORITHMS:
            raise OspFormatError(f"algorithm={self.algorithm!r}, allowed {ALGORITHMS}")
        names = [s.name for s in self.simulators]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise OspFormatError(f"simulator names {duplicates} are used more than once")

    def simulator(self, name: str) -> Simulator | None:
        return next((s for s in self.simulators if s.name == name), None)


def _initial_value_element(value: InitialValue) -> tuple[str, str]:
    if isinstance(value, bool):
        return "Boolean", "true" if value else "false"
    if isinstance(value, int):
        return "Integer", str(value)
    if isinstance(value, float):
        return "Real", repr(value)
    return "String", value


def system_structure_xml(system: OspSystem) -> bytes:
    """The XML text of an OspSystemStructure (UTF-8, elements in schema order)."""
    ns = SYSTEM_STRUCTURE_NAMESPACE
    ET.register_namespace("", ns)
    root = ET.Element(f"{{{ns}}}OspSystemStructure", version=SYSTEM_STRUCTURE_VERSION)
    ET.SubElement(root, f"{{{ns}}}StartTime").text = repr(float(system.start_time))
    if system.end_time is not None:
        ET.SubElement(root, f"{{{ns}}}EndTime").text = repr(float(system.end_time))
    ET.SubElement(root, f"{{{ns}}}BaseStepSize").text = repr(float(system.base_step_size))
    ET.SubElement(root, f"{{{ns}}}Algorithm").text = system.algorithm
    simulators = ET.SubElement(root, f"{{{ns}}}Simulators")
    for simulator in system.simulators:
        attributes = {"name": simulator.name, "source": simulator.source}
        if simulator.step_size is not None:
            attributes["stepSize"] = repr(float(simulator.step_size))
        element = ET.SubElement(simulators, f"{{{ns}}}Simulator", attributes)
        if simulator.initial_values:
            values = ET.SubElement(element, f"{{{ns}}}InitialValues")
            for variable, value in simulator.initial_values:
                initial = ET.SubElement(values, f"{{{ns}}}InitialValue", variable=variable)
                kind, text = _initial_value_element(value)
                ET.SubElement(initial, f"{{{ns}}}{kind}", value=text)
    if system.connections:
        connections = ET.SubElement(root, f"{{{ns}}}Connections")
        for connection in system.connections:
            kind, endpoint = ("VariableGroupConnection", "VariableGroup") if connection.group \
                else ("VariableConnection", "Variable")
            element = ET.SubElement(connections, f"{{{ns}}}{kind}")
            for end in (connection.a, connection.b):
                ET.SubElement(element, f"{{{ns}}}{endpoint}", simulator=end.simulator, name=end.name)
    return _tostring(root)


def write_system_structure(system: OspSystem, path: Path) -> Path:
    """Write the system to path (a folder gets OspSystemStructure.xml); returns the file path."""
    path = Path(path)
    if path.is_dir():
        path = path / SYSTEM_STRUCTURE_FILE
    path.write_bytes(system_structure_xml(system))
    return path


def _initial_value(element: ET.Element, what: str) -> InitialValue:
    kind, text = _local(element.tag), element.get("value")
    if text is None:
        raise OspFormatError(f"{what}: <{kind}> has no value attribute")
    if kind == "Real":
        return _float(text, what)
    if kind == "Integer":
        try:
            return int(text)
        except ValueError:
            raise OspFormatError(f"{what}: {text!r} is not an integer") from None
    if kind == "Boolean":
        if text not in ("true", "false", "1", "0"):
            raise OspFormatError(f"{what}: {text!r} is not a boolean")
        return text in ("true", "1")
    if kind == "String":
        return text
    raise OspFormatError(f"{what}: unknown value element <{kind}>")


def read_system_structure(path: Path) -> OspSystem:
    """Read an OspSystemStructure.xml (fixedStep systems; Functions are not supported)."""
    path = Path(path)
    if path.is_dir():
        path = path / SYSTEM_STRUCTURE_FILE
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise OspFormatError(f"{path}: not well-formed XML: {exc}") from None
    if _local(root.tag) != "OspSystemStructure":
        raise OspFormatError(f"{path}: root element is {_local(root.tag)!r}, expected 'OspSystemStructure'")
    children = {_local(c.tag): c for c in root}
    if "Functions" in children:
        raise OspFormatError(f"{path}: <Functions> are not supported")

    def number(tag: str, default: float | None) -> float | None:
        element = children.get(tag)
        return default if element is None else _float(element.text, f"{path.name} <{tag}>")

    simulators = []
    for element in children.get("Simulators", ET.Element("Simulators")):
        name = element.get("name", "")
        values = []
        for initial in element.iter():
            if _local(initial.tag) == "InitialValue":
                value_element = next(iter(initial), None)
                what = f"simulator {name!r} initial value {initial.get('variable')!r}"
                if value_element is None:
                    raise OspFormatError(f"{what}: no value element")
                values.append((initial.get("variable", ""), _initial_value(value_element, what)))
        step = element.get("stepSize")
        simulators.append(Simulator(name, element.get("source", ""), tuple(values),
                                    None if step is None else _float(step, f"simulator {name!r} stepSize")))
    connections = []
    for element in children.get("Connections", ()):
        kind = _local(element.tag)
        if kind not in ("VariableConnection", "VariableGroupConnection"):
            raise OspFormatError(f"{path.name}: <{kind}> is not supported")
        ends = [Endpoint(e.get("simulator", ""), e.get("name", "")) for e in element]
        if len(ends) != 2:
            raise OspFormatError(f"{path.name}: a <{kind}> has two endpoints, got {len(ends)}")
        connections.append(Connection(ends[0], ends[1], group=kind == "VariableGroupConnection"))
    algorithm = children["Algorithm"].text.strip() if "Algorithm" in children else "fixedStep"
    base_step = number("BaseStepSize", None)
    if base_step is None:
        raise OspFormatError(f"{path.name}: <BaseStepSize> is required for a fixedStep system")
    return OspSystem(tuple(simulators), tuple(connections), base_step, number("StartTime", 0.0),
                     number("EndTime", None), algorithm)


# ------------------------------------------------------------------------------------------------------
# The system check
# ------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Model:
    """What a system check knows about one simulator: its FMU and (optional) OSP description."""

    fmu: FmuInterface
    description: OspModelDescription | None = None


def expand_group_connection(connection: Connection, models: Mapping[str, Model],
            problems: list[Problem]) -> list[tuple[Endpoint, Endpoint, str | None, str | None]]:
    """A group connection as libcosim expands it: [(variable a, variable b, axis a, axis b)]."""
    where = f"{connection.a} <-> {connection.b}"
    groups = []
    for end in (connection.a, connection.b):
        description = models[end.simulator].description
        group = description.find(end.name) if description is not None else None
        if group is None:
            problems.append(Problem("unknown-group", where, f"{end.simulator} has no variable group {end.name!r}"))
        groups.append(group)
    if None in groups:
        return []
    pairs = []

    def pair(a: VariableGroup, b: VariableGroup) -> None:
        if a.kind != b.kind:
            problems.append(Problem("connection-group-type", where,
                                    f"{a.kind} {a.name!r} is connected to {b.kind} {b.name!r}"))
            return
        if len(a.groups) != len(b.groups) or len(a.variables) != len(b.variables):
            problems.append(Problem("connection-shape", where,
                                    f"{a.name!r} has {len(a.groups)} groups and {len(a.variables)} variables, "
                                    f"{b.name!r} has {len(b.groups)} and {len(b.variables)}"))
            return
        for sub_a, sub_b in zip(a.groups, b.groups):
            pair(sub_a, sub_b)
        for var_a, var_b in zip(a.variables, b.variables):
            pairs.append((Endpoint(connection.a.simulator, var_a.ref), Endpoint(connection.b.simulator, var_b.ref),
                          var_a.axis, var_b.axis))

    pair(*groups)
    return pairs


def variable_connections(system: OspSystem, models: Mapping[str, Model] | None = None) -> Iterator[tuple[Endpoint, Endpoint]]:
    """(output end, input end) of every variable connection of the system, group connections expanded
    (OspFormatError naming what does not pair). models None: only for a system without group connections,
    whose pairs then come as written."""
    for connection in system.connections:
        if connection.group:
            if models is None:
                raise OspFormatError("the system has group connections: give the models to expand them")
            problems: list[Problem] = []
            pairs = [(a, b) for a, b, _, _ in expand_group_connection(connection, models, problems)]
            if problems:
                raise OspFormatError("; ".join(map(str, problems)))
        else:
            pairs = [(connection.a, connection.b)]
        for a, b in pairs:
            if models is not None and models[a.simulator].fmu.variables[a.name].causality == "input":
                a, b = b, a
            yield a, b


def _unit_of(end: Endpoint, model: Model) -> Unit | None:
    """The unit a variable has in the system: the one its OSP group gives, else the FMU's."""
    name = None
    if model.description is not None:
        for group in model.description.walk():
            for variable in group.variables:
                if variable.ref == end.name and variable.unit is not None:
                    name = variable.unit
    if name is None:
        fmu_variable = model.fmu.variables.get(end.name)
        name = fmu_variable.unit if fmu_variable is not None else None
    if name is None:
        return None
    empty = OspModelDescription(model.fmu.model_name, ())
    return _resolve_unit(name, model.description or empty, model.fmu)


def check_system(system: OspSystem, models: Mapping[str, Model]) -> list[Problem]:
    """All rule violations of a system: every model description, then every connection."""
    problems: list[Problem] = []
    for simulator in system.simulators:
        model = models.get(simulator.name)
        if model is not None and model.description is not None:
            problems.extend(check_model_description(model.description, model.fmu, simulator.name))
    variable_pairs = []
    for connection in system.connections:
        missing = [e.simulator for e in (connection.a, connection.b) if e.simulator not in models]
        if missing:
            problems.append(Problem("unknown-simulator", f"{connection.a} <-> {connection.b}",
                                    f"no simulator named {sorted(set(missing))}"))
            continue
        if connection.group:
            variable_pairs.extend(expand_group_connection(connection, models, problems))
        else:
            variable_pairs.append((connection.a, connection.b, None, None))
    targets: dict[Endpoint, int] = {}
    for a, b, axis_a, axis_b in variable_pairs:
        where = f"{a} <-> {b}"
        var_a, var_b = models[a.simulator].fmu.variables.get(a.name), models[b.simulator].fmu.variables.get(b.name)
        for end, var in ((a, var_a), (b, var_b)):
            if var is None:
                problems.append(Problem("unknown-variable", where, f"{end.simulator} has no variable {end.name!r}"))
        if var_a is None or var_b is None:
            continue
        if {var_a.causality, var_b.causality} != {"input", "output"}:
            problems.append(Problem("connection-causality", where,
                                    f"causalities are {var_a.causality} and {var_b.causality}; "
                                    f"a connection joins one output to one input"))
        else:
            target = a if var_a.causality == "input" else b
            targets[target] = targets.get(target, 0) + 1
        if var_a.type != var_b.type:
            problems.append(Problem("connection-type", where, f"types are {var_a.type} and {var_b.type}"))
        unit_a, unit_b = _unit_of(a, models[a.simulator]), _unit_of(b, models[b.simulator])
        if (unit_a is None) != (unit_b is None) or (unit_a is not None and not unit_a.compatible(unit_b)):
            problems.append(Problem("connection-unit", where,
                                    f"units are {unit_a.name if unit_a else None} and "
                                    f"{unit_b.name if unit_b else None}"))
        if axis_a is not None and axis_b is not None and axis_a != axis_b:
            problems.append(Problem("connection-axis", where, f"axes are {axis_a} and {axis_b}"))
    for target, count in targets.items():
        if count > 1:
            problems.append(Problem("input-connected-twice", str(target), f"input is the target of {count} connections"))
    return problems


def find_model_description(model_name: str, fmu_path: Path, system_dir: Path) -> Path | None:
    """Where libcosim finds ``<model_name>_OspModelDescription.xml``: beside the FMU, then beside
    the system file; None if in neither."""
    for folder in (Path(fmu_path).parent, Path(system_dir)):
        candidate = folder / (model_name + MODEL_DESCRIPTION_SUFFIX)
        if candidate.is_file():
            return candidate
    return None


def check_system_file(path: Path) -> list[Problem]:
    """Read an OspSystemStructure.xml with its FMUs and OSP model descriptions and check it.

    Raises OspFormatError for a file that cannot be read (schema-level errors, missing FMU)."""
    path = Path(path)
    if path.is_dir():
        path = path / SYSTEM_STRUCTURE_FILE
    system = read_system_structure(path)
    models = {}
    for simulator in system.simulators:
        fmu = (path.parent / simulator.source).resolve()
        if not fmu.is_file():
            raise OspFormatError(f"simulator {simulator.name!r}: FMU {simulator.source!r} not found "
                                 f"(relative to {path.parent})")
        interface = FmuInterface.from_fmu(fmu)
        md_path = find_model_description(interface.model_name, fmu, path.parent)
        models[simulator.name] = Model(interface, read_model_description(md_path) if md_path else None)
    return check_system(system, models)
