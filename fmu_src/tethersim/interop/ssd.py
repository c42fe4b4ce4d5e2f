"""A flat SSP system description that other SSP masters read: libcosim and fmpy.ssp.

Both read less of SSP than tethersim's master (measured on models/TetheredVehicle.ssd):

- libcosim looks up every connected connector in the component's ``ssd:Connectors`` (before they
  were declared there: "No connector named: 'tether_x' in Component 'vehicle'!") and needs a
  startElement and endElement on every connection, so system connectors (the current fanned out to
  both FMUs) are not possible ("No such node (<xmlattr>.startElement)"); it reads the prefixes
  ``ssd:``, ``ssc:``, ``ssv:`` literally;
- fmpy.ssp transfers only declared connectors (an .ssd without them runs the FMUs uncoupled,
  silently), fails on a declared input that nothing feeds (``UnboundLocalError: cannot access
  local variable 'start_p'`` in fmpy.ssp.ssd.get_connections: the thruster inputs tau_* that a time
  table drives), and ignores ParameterBindings (it takes one parameter set as an argument, names
  ``<component>.<variable>``).

So the flat description declares the connected connectors and every output (kind and unit from the
FMUs; fmpy.ssp records only declared connectors, and unconnected outputs harm neither peer),
connects element to element only, and binds each component's start values inline
(``ssd:ParameterValues``); `parameter_set_xml` writes the same values as one prefixed set for fmpy.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from .osp import Endpoint, Model, OspFormatError, OspSystem, variable_connections

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
_TYPES = {bool: "Boolean", int: "Integer", float: "Real", str: "String"}


def _register() -> None:
    for prefix, uri in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV)):
        ET.register_namespace(prefix, uri)


def _parameter_set(parent: ET.Element, name: str) -> ET.Element:
    """A new ssv:ParameterSet under parent; returns its ssv:Parameters."""
    parameter_set = ET.SubElement(parent, f"{{{SSV}}}ParameterSet", version="1.0", name=name)
    return ET.SubElement(parameter_set, f"{{{SSV}}}Parameters")


def _add_parameters(parameters: ET.Element, values, prefix: str = "") -> None:
    for variable, value in values:
        element = ET.SubElement(parameters, f"{{{SSV}}}Parameter", name=prefix + variable)
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, float):
            text = repr(value)
        else:
            text = str(value)
        ET.SubElement(element, f"{{{SSV}}}{_TYPES[type(value)]}", value=text)


def system_input_name(end: Endpoint) -> str:
    """The system connector that feeds `end` in a description with system inputs (fmpy.ssp's inputs)."""
    return f"{end.simulator}_{end.name}"


def flat_ssd_xml(system: OspSystem, models: Mapping[str, Model], name: str,
                 system_inputs: Sequence[Endpoint] = ()) -> bytes:
    """The SystemStructureDescription text (FMU sources as in the OspSystem).

    system_inputs: component inputs fed by a system input connector each (named by system_input_name),
    the only inputs fmpy.ssp drives (its `input` argument). libcosim refuses such a description
    (connections without a startElement), so the export writes it as a separate file for fmpy."""
    _register()
    pairs = list(variable_connections(system, models))
    used: dict[str, set[str]] = {s.name: set() for s in system.simulators}
    for a, b in pairs:
        used[a.simulator].add(a.name)
        used[b.simulator].add(b.name)
    for end in system_inputs:
        used[end.simulator].add(end.name)
    root = ET.Element(f"{{{SSD}}}SystemStructureDescription", version="1.0", name=name)
    ssd_system = ET.SubElement(root, f"{{{SSD}}}System", name=name)
    if system_inputs:
        connectors = ET.SubElement(ssd_system, f"{{{SSD}}}Connectors")
        for end in system_inputs:
            fmu_variable = models[end.simulator].fmu.variables[end.name]
            connector = ET.SubElement(connectors, f"{{{SSD}}}Connector", name=system_input_name(end), kind="input")
            attributes = {"unit": fmu_variable.unit} if fmu_variable.unit else {}
            ET.SubElement(connector, f"{{{SSC}}}{fmu_variable.type}", attributes)
    elements = ET.SubElement(ssd_system, f"{{{SSD}}}Elements")
    for simulator in system.simulators:
        component = ET.SubElement(elements, f"{{{SSD}}}Component", name=simulator.name, source=simulator.source,
                                  type="application/x-fmu-sharedlibrary")
        variables = models[simulator.name].fmu.variables
        connectors = ET.SubElement(component, f"{{{SSD}}}Connectors")
        outputs = {n for n, v in variables.items() if v.causality == "output"}
        for variable in sorted(used[simulator.name] | outputs):
            fmu_variable = variables[variable]
            connector = ET.SubElement(connectors, f"{{{SSD}}}Connector", name=variable, kind=fmu_variable.causality)
            attributes = {"unit": fmu_variable.unit} if fmu_variable.unit else {}
            ET.SubElement(connector, f"{{{SSC}}}{fmu_variable.type}", attributes)
        if simulator.initial_values:
            bindings = ET.SubElement(component, f"{{{SSD}}}ParameterBindings")
            binding = ET.SubElement(bindings, f"{{{SSD}}}ParameterBinding")
            values = ET.SubElement(binding, f"{{{SSD}}}ParameterValues")
            _add_parameters(_parameter_set(values, simulator.name), simulator.initial_values)
    connections = ET.SubElement(ssd_system, f"{{{SSD}}}Connections")
    for a, b in pairs:
        ET.SubElement(connections, f"{{{SSD}}}Connection", startElement=a.simulator, startConnector=a.name,
                      endElement=b.simulator, endConnector=b.name)
    for end in system_inputs:
        ET.SubElement(connections, f"{{{SSD}}}Connection", startConnector=system_input_name(end),
                      endElement=end.simulator, endConnector=end.name)
    experiment = {"startTime": repr(float(system.start_time))}
    if system.end_time is not None:
        experiment["stopTime"] = repr(float(system.end_time))
    ET.SubElement(root, f"{{{SSD}}}DefaultExperiment", experiment)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def parameter_set_xml(system: OspSystem, name: str = "parameters") -> bytes:
    """All start values as one SSV parameter set with `<component>.` prefixes (for fmpy.ssp)."""
    _register()
    holder = ET.Element("holder")
    parameters = _parameter_set(holder, name)
    for simulator in system.simulators:
        _add_parameters(parameters, simulator.initial_values, simulator.name + ".")
    root = holder[0]
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def write_ssp(system: OspSystem, models: Mapping[str, Model], folder: Path, path: Path, name: str,
              system_inputs: Sequence[Endpoint] = ()) -> Path:
    """An .ssp archive: SystemStructure.ssd (flat, see flat_ssd_xml) and the FMUs under resources/
    (sources are resolved against folder, the folder of the OspSystem's relative sources)."""
    inside = {}
    simulators = []
    for simulator in system.simulators:
        source = (Path(folder) / simulator.source).resolve()
        if not source.is_file():
            raise OspFormatError(f"simulator {simulator.name!r}: FMU {source} not found")
        member = f"resources/{source.name}"
        inside[member] = source
        simulators.append(type(simulator)(simulator.name, member, simulator.initial_values, simulator.step_size))
    packed = OspSystem(tuple(simulators), system.connections, system.base_step_size, system.start_time,
                       system.end_time, system.algorithm)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", flat_ssd_xml(packed, models, name, system_inputs))
        for member, source in inside.items():
            zf.write(source, member)
    return Path(path)
