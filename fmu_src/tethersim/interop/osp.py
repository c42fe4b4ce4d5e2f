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
power-bond-causality   a power-bond connection does not run from an FMU output (a) to an   (libcosim pairs the wrong
                       FMU input (b), or joins non-Real variables                          variables, or fails)
=====================  ==================================================================  ============================

Units are compatible when dimension, factor and offset agree: libcosim connects values as they
are, without conversion.

ECCO (libcosim's energy-conservation-based co-simulation, adaptive step) in the system file, as
libcosim's parser (src/cosim/osp_config_parser.cpp, libcosimc 0.11) reads it:

- ``<Algorithm>ecco</Algorithm>`` and an ``<EccoConfiguration>`` after ``<Connections>``
  (`EccoConfiguration`, all ten parameters are required: libcosim dereferences each);
- a power bond is a scalar effort/flow pair: two ``VariableConnection`` elements with the same
  ``powerBond="<name>"`` attribute, one in each direction between the same two simulators, each
  ``Variable`` with ``causality="output"`` or ``"input"`` (libcosim takes the sides of the bond
  from these attributes, not from the FMUs). ECCO then compares, after every step, input x output
  of one side with input x output of the other and adapts the next step to the mismatch.
  Here a power-bond `Connection` has ``a`` = the output and ``b`` = the input.

Two libcosim limits shape what can be written. The schema allows ``powerBond`` on a
``VariableGroupConnection``, but the parser keeps no causality for group endpoints and fails ("bad
optional access"): OspSystem refuses such a bond (OspFormatError), bonds are declared on plain
connections only (`with_power_bonds` turns connected LinearMechanicalPorts into them, one bond per
axis). And the loader checks the bond count inside its loop over bond names, so a file with more
than one bond is refused ("The number of powerbonds (1) is not equal to the number of unique power
bond names (3)"): `libcosim_xml_refusal` reports that (`LIBCOSIM_XML_MAX_POWER_BONDS`); such a
file is still what the schema means, and tethersim.interop.peers.run_libcosim_ecco runs it through
libcosim's C API instead.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping, Sequence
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
ALGORITHMS = ("fixedStep", "ecco")  # libcosim compares them case-insensitively
CAUSALITIES = ("output", "input")    # the causality attribute of a power-bond connection's two ends
#: Power bonds a libcosim 0.11 (libcosimpy 0.0.6) OspSystemStructure.xml may declare (see above).
LIBCOSIM_XML_MAX_POWER_BONDS = 1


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
    """A VariableConnection (group=False: two variable names) or a VariableGroupConnection.

    power_bond: the name of the ECCO power bond this VariableConnection is one half of (None: an
    ordinary connection); then ``a`` is the output and ``b`` the input, written as their
    ``causality`` attributes."""

    a: Endpoint
    b: Endpoint
    group: bool = False
    power_bond: str | None = None


# <EccoConfiguration> element -> EccoConfiguration field, in the order of libcosim's parser
ECCO_ELEMENTS = (
    ("SafetyFactor", "safety_factor"), ("StepSize", "step_size"), ("MinimumStepSize", "min_step_size"),
    ("MaximumStepSize", "max_step_size"), ("MinimumChangeRate", "min_change_rate"),
    ("MaximumChangeRate", "max_change_rate"), ("ProportionalGain", "p_gain"), ("IntegralGain", "i_gain"),
    ("RelativeTolerance", "rel_tolerance"), ("AbsoluteTolerance", "abs_tolerance"),
)


@dataclass(frozen=True)
class EccoConfiguration:
    """libcosim's ECCO parameters (``cosim::ecco_algorithm_params``; Sadjina and Pedersen 2020).

    step_size [s] is the first step; min_step_size, max_step_size [s] bound every step (libcosim
    rounds them to whole nanoseconds). After each step libcosim takes, for every bond, the power
    residual r = |u_a y_a - u_b y_b| (input times output on each side), the error
    e = rms_bonds(r h / (abs_tolerance + rel_tolerance * max_bonds(r) h)) and the next step
    h * clamp(safety_factor * e^-(i_gain + p_gain) * e_prev^p_gain, min_change_rate, max_change_rate),
    then clamps it to [min_step_size, max_step_size]. It never repeats a step (no rollback), and the
    first two steps both have step_size.

    The defaults of the controller are those of libcosim's own ECCO example (tests/data/fmi2/
    quarter_truck); libcosimpy's EccoParams defaults min_change_rate=0.01, max_change_rate=0.2, with
    which every step is at most 0.2 times the one before it."""

    step_size: float
    min_step_size: float
    max_step_size: float
    abs_tolerance: float
    rel_tolerance: float
    safety_factor: float = 0.8
    min_change_rate: float = 0.2
    max_change_rate: float = 1.5
    p_gain: float = 0.2
    i_gain: float = 0.15

    def __post_init__(self):
        for name in ("step_size", "min_step_size", "max_step_size", "abs_tolerance", "rel_tolerance",
                     "safety_factor", "min_change_rate", "max_change_rate", "p_gain", "i_gain"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise OspFormatError(f"ECCO {name}={value!r} must be a finite number")
            object.__setattr__(self, name, float(value))
        if not 0.0 < self.min_step_size <= self.step_size <= self.max_step_size:
            raise OspFormatError(f"ECCO steps: need 0 < min_step_size={self.min_step_size!r} <= "
                                 f"step_size={self.step_size!r} <= max_step_size={self.max_step_size!r}")
        if round(self.min_step_size * 1e9) < 1:
            raise OspFormatError(f"ECCO min_step_size={self.min_step_size!r} is below libcosim's 1 ns resolution")
        if not (self.abs_tolerance > 0.0 and self.rel_tolerance >= 0.0):
            raise OspFormatError(f"ECCO tolerances: need abs_tolerance={self.abs_tolerance!r} > 0 (it is the "
                                 f"error's only floor) and rel_tolerance={self.rel_tolerance!r} >= 0")
        if not 0.0 < self.min_change_rate <= self.max_change_rate:
            raise OspFormatError(f"ECCO change rates: need 0 < min_change_rate={self.min_change_rate!r} <= "
                                 f"max_change_rate={self.max_change_rate!r}")
        if self.safety_factor <= 0.0 or self.p_gain < 0.0 or self.i_gain < 0.0:
            raise OspFormatError(f"ECCO controller: need safety_factor={self.safety_factor!r} > 0, "
                                 f"p_gain={self.p_gain!r} >= 0, i_gain={self.i_gain!r} >= 0")


@dataclass(frozen=True)
class PowerBond:
    """One ECCO power bond of a system: its two connections, `first` from simulator A (output) to
    B (input), `second` from B to A."""

    name: str
    first: Connection
    second: Connection


@dataclass(frozen=True)
class OspSystem:
    """The contents of an OspSystemStructure.xml: fixed-step, or ECCO (algorithm "ecco", its
    parameters in `ecco` and at least one power bond among the connections)."""

    simulators: tuple[Simulator, ...]
    connections: tuple[Connection, ...]
    base_step_size: float
    start_time: float = 0.0
    end_time: float | None = None
    algorithm: str = "fixedStep"
    ecco: EccoConfiguration | None = None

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
        bonds = self.power_bonds()  # checks their shape
        if self.algorithm == "ecco":
            if self.ecco is None:
                raise OspFormatError("algorithm='ecco' needs its parameters (ecco=EccoConfiguration(...)); libcosim: "
                                     "'No configuration parameters found for ecco algorithm.'")
            if not bonds:
                raise OspFormatError("algorithm='ecco' needs at least one power bond (Connection.power_bond); "
                                     "libcosim: 'No power bonds were found'")

    def simulator(self, name: str) -> Simulator | None:
        return next((s for s in self.simulators if s.name == name), None)

    def power_bonds(self) -> tuple[PowerBond, ...]:
        """The power bonds in order of first appearance (OspFormatError for one libcosim cannot form)."""
        by_name: dict[str, list[Connection]] = {}
        for connection in self.connections:
            if connection.power_bond is None:
                continue
            if connection.group:
                raise OspFormatError(
                    f"power bond {connection.power_bond!r} on the group connection {connection.a} <-> "
                    f"{connection.b}: libcosim keeps no causality for group endpoints and fails ('bad optional "
                    f"access'); declare the bond on VariableConnections (osp.with_power_bonds)")
            if not connection.power_bond:
                raise OspFormatError(f"{connection.a} -> {connection.b}: the power bond name is empty")
            by_name.setdefault(connection.power_bond, []).append(connection)
        bonds = []
        for name, pair in by_name.items():
            if len(pair) != 2:
                raise OspFormatError(f"power bond {name!r} has {len(pair)} connections; a bond is exactly two "
                                     f"(libcosim: 'does not have 2 connections')")
            first, second = pair
            if not (first.a.simulator == second.b.simulator != first.b.simulator == second.a.simulator):
                raise OspFormatError(f"power bond {name!r}: {first.a} -> {first.b} and {second.a} -> {second.b} "
                                     f"must join two simulators, one connection each way")
            bonds.append(PowerBond(name, first, second))
        return tuple(bonds)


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
            if connection.power_bond is not None:
                element.set("powerBond", connection.power_bond)
            for end, causality in zip((connection.a, connection.b), CAUSALITIES):
                attributes = {"simulator": end.simulator, "name": end.name}
                if connection.power_bond is not None:
                    attributes["causality"] = causality
                ET.SubElement(element, f"{{{ns}}}{endpoint}", attributes)
    if system.ecco is not None:
        ecco = ET.SubElement(root, f"{{{ns}}}EccoConfiguration")
        for tag, name in ECCO_ELEMENTS:
            ET.SubElement(ecco, f"{{{ns}}}{tag}").text = repr(getattr(system.ecco, name))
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


def _read_ecco(element: ET.Element, where: str) -> EccoConfiguration:
    values = {_local(child.tag): child.text for child in element}
    missing = [tag for tag, _ in ECCO_ELEMENTS if tag not in values]
    if missing:
        raise OspFormatError(f"{where} <EccoConfiguration>: {missing} missing (libcosim reads all ten)")
    return EccoConfiguration(**{name: _float(values[tag], f"{where} <{tag}>") for tag, name in ECCO_ELEMENTS})


def read_system_structure(path: Path) -> OspSystem:
    """Read an OspSystemStructure.xml (fixedStep or ecco systems; Functions are not supported).

    A power-bond connection comes back with a = the end whose causality attribute is "output"."""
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
        bond = element.get("powerBond")
        if bond is not None and kind == "VariableConnection":
            causalities = [e.get("causality") for e in element]
            if sorted(causalities, key=str) != sorted(CAUSALITIES):
                raise OspFormatError(f"{path.name}: power bond {bond!r} connection {ends[0]} <-> {ends[1]}: "
                                     f"causality attributes {causalities}, need one 'output' and one 'input'")
            if causalities[0] == "input":
                ends.reverse()
        connections.append(Connection(ends[0], ends[1], group=kind == "VariableGroupConnection", power_bond=bond))
    algorithm = children["Algorithm"].text.strip() if "Algorithm" in children else "fixedStep"
    algorithm = {a.lower(): a for a in ALGORITHMS}.get(algorithm.lower(), algorithm)  # libcosim lowercases it
    ecco = _read_ecco(children["EccoConfiguration"], path.name) if "EccoConfiguration" in children else None
    base_step = number("BaseStepSize", None)
    if base_step is None:
        raise OspFormatError(f"{path.name}: <BaseStepSize> is required (libcosim refuses a system without one)")
    return OspSystem(tuple(simulators), tuple(connections), base_step, number("StartTime", 0.0),
                     number("EndTime", None), algorithm, ecco)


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
    for connection in system.connections:
        if connection.power_bond is None or any(e.simulator not in models for e in (connection.a, connection.b)):
            continue
        where = f"power bond {connection.power_bond!r}: {connection.a} -> {connection.b}"
        for end, causality in zip((connection.a, connection.b), CAUSALITIES):
            var = models[end.simulator].fmu.variables.get(end.name)
            if var is None:
                continue  # unknown-variable, reported above
            if var.causality != causality:
                problems.append(Problem("power-bond-causality", where,
                                        f"{end} is declared {causality} but the FMU has it {var.causality}"))
            if var.type != "Real":
                problems.append(Problem("power-bond-causality", where,
                                        f"{end} is {var.type}; ECCO multiplies Real values"))
    return problems


def find_model_description(model_name: str, fmu_path: Path, system_dir: Path) -> Path | None:
    """Where libcosim finds ``<model_name>_OspModelDescription.xml``: beside the FMU, then beside
    the system file; None if in neither."""
    for folder in (Path(fmu_path).parent, Path(system_dir)):
        candidate = folder / (model_name + MODEL_DESCRIPTION_SUFFIX)
        if candidate.is_file():
            return candidate
    return None


def system_models(system: OspSystem, system_dir: Path) -> dict[str, Model]:
    """Simulator name -> Model: each FMU (source relative to system_dir) and the OSP model
    description libcosim would find for it (OspFormatError for a missing FMU)."""
    system_dir = Path(system_dir)
    models = {}
    for simulator in system.simulators:
        fmu = (system_dir / simulator.source).resolve()
        if not fmu.is_file():
            raise OspFormatError(f"simulator {simulator.name!r}: FMU {simulator.source!r} not found "
                                 f"(relative to {system_dir})")
        interface = FmuInterface.from_fmu(fmu)
        md_path = find_model_description(interface.model_name, fmu, system_dir)
        models[simulator.name] = Model(interface, read_model_description(md_path) if md_path else None)
    return models


def check_system_file(path: Path) -> list[Problem]:
    """Read an OspSystemStructure.xml with its FMUs and OSP model descriptions and check it.

    Raises OspFormatError for a file that cannot be read (schema-level errors, missing FMU)."""
    path = Path(path)
    if path.is_dir():
        path = path / SYSTEM_STRUCTURE_FILE
    system = read_system_structure(path)
    return check_system(system, system_models(system, path.parent))


# ------------------------------------------------------------------------------------------------------
# ECCO: power bonds from mechanical ports
# ------------------------------------------------------------------------------------------------------
def libcosim_xml_refusal(system: OspSystem) -> str | None:
    """Why libcosim 0.11 (libcosimpy 0.0.6) refuses to load this system from its XML file though the
    schema allows it, or None (see the module docstring)."""
    bonds = system.power_bonds()
    if len(bonds) > LIBCOSIM_XML_MAX_POWER_BONDS:
        return (f"{len(bonds)} power bonds: libcosim's loader accepts {LIBCOSIM_XML_MAX_POWER_BONDS} (it compares the "
                f"bonds added so far with all bond names inside its loop, osp_config_parser.cpp add_power_bonds)")
    return None


def _split_group_connection(connection: Connection, models: Mapping[str, Model]) -> list[Connection]:
    """One level of a group connection: a group connection per pair of sub-groups and a variable
    connection per pair of its own variables (in libcosim's positional pairing)."""
    a = models[connection.a.simulator].description.find(connection.a.name)
    b = models[connection.b.simulator].description.find(connection.b.name)
    parts = [Connection(Endpoint(connection.a.simulator, sub_a.name), Endpoint(connection.b.simulator, sub_b.name),
                        group=True) for sub_a, sub_b in zip(a.groups, b.groups)]
    parts += [Connection(Endpoint(connection.a.simulator, var_a.ref), Endpoint(connection.b.simulator, var_b.ref))
              for var_a, var_b in zip(a.variables, b.variables)]
    return parts


def with_power_bonds(system: OspSystem, ports: Sequence[Connection], models: Mapping[str, Model],
                     ecco: EccoConfiguration) -> OspSystem:
    """`system` as an ECCO system: every pair of connected LinearMechanicalPorts in `ports` (group
    connections, e.g. vehicle.tether_port <-> cable.end_port) becomes one power bond per axis, named
    ``<simulator>.<port>.<axis>`` after the port of side a: the force connection and the velocity
    connection of that axis, as VariableConnections from output to input with the bond's name.

    The bond variables must already be connected in `system` (plainly or inside group connections,
    either direction): a group connection holding some of them is split into its parts, down to
    the variables, and the parts without bond variables stay group connections (the tether's
    quasi-port connection becomes its LinearDisplacement connection plus the three force halves).
    Nothing else changes, so the system connects exactly the same variables. OspFormatError for a
    port connection that is not a LinearMechanicalPort pair or whose variables are not connected."""
    bonds: dict[frozenset, str] = {}   # {end, end} of a force or velocity connection -> bond name
    for port in ports:
        groups = []
        for end in (port.a, port.b):
            description = models[end.simulator].description
            group = description.find(end.name) if description is not None else None
            if group is None or group.kind != "LinearMechanicalPort":
                raise OspFormatError(f"power bond port {end}: {end.simulator} has no LinearMechanicalPort "
                                     f"{end.name!r}")
            groups.append(group.groups)  # (Force, LinearVelocity), VariableGroup enforces the order
        (force_a, velocity_a), (force_b, velocity_b) = groups
        sizes = {len(g.variables) for g in (force_a, velocity_a, force_b, velocity_b)}
        if len(sizes) != 1:
            raise OspFormatError(f"power bond ports {port.a} <-> {port.b}: the Force and LinearVelocity groups of "
                                 f"both ports must hold as many variables (one bond per axis)")
        for i, (fa, va, fb, vb) in enumerate(zip(force_a.variables, velocity_a.variables, force_b.variables,
                                                  velocity_b.variables)):
            name = f"{port.a}.{fa.axis if fa.axis is not None else i}"
            for var_a, var_b in ((fa, fb), (va, vb)):
                key = frozenset((Endpoint(port.a.simulator, var_a.ref), Endpoint(port.b.simulator, var_b.ref)))
                if key in bonds:
                    raise OspFormatError(f"{' <-> '.join(sorted(map(str, key)))} is in two power bonds")
                bonds[key] = name
    covered: set[frozenset] = set()
    kept: list[Connection] = []
    todo = list(system.connections)
    while todo:
        connection = todo.pop(0)
        if connection.group:
            problems = []
            inner = {frozenset((a, b)) for a, b, _, _ in expand_group_connection(connection, models, problems)}
            if problems:
                raise OspFormatError("; ".join(map(str, problems)))
            if inner & bonds.keys():
                todo[:0] = _split_group_connection(connection, models)
            else:
                kept.append(connection)
            continue
        key = frozenset((connection.a, connection.b))
        if key not in bonds:
            kept.append(connection)
            continue
        a, b = connection.a, connection.b
        if models[a.simulator].fmu.variables[a.name].causality == "input":
            a, b = b, a
        kept.append(Connection(a, b, power_bond=bonds[key]))
        covered.add(key)
    missing = [" <-> ".join(sorted(map(str, key))) for key in bonds if key not in covered]
    if missing:
        raise OspFormatError(f"power bond variables not connected in the system: {missing}")
    return OspSystem(system.simulators, tuple(kept), system.base_step_size, system.start_time, system.end_time,
                     "ecco", ecco)
