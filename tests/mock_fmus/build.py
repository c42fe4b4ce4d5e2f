"""Build the mock FMUs and complete their modelDescription.xml.

pythonfmu 0.7 writes neither units nor output dependencies; the master relies on both (unit
checks, step order, algebraic loops), so `complete_model_description` adds them the way a real
FMU build does: `unit` on Real variables, UnitDefinitions, `dependencies` on ModelStructure/Outputs
and the matching ModelStructure/InitialUnknowns.
"""
from __future__ import annotations

import shutil
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

HERE = Path(__file__).resolve().parent

# script -> (units per variable, output -> inputs it depends on directly)
MOCKS: dict[str, tuple[dict[str, str], dict[str, list[str]]]] = {
    "TsMockMass": ({"m": "kg", "x0": "m", "v0": "m/s", "F": "N", "x": "m", "v": "m/s"},
                   {"x": [], "v": []}),
    "TsMockSpring": ({"k": "N/m", "anchor": "m", "x": "m", "F": "N"}, {"F": ["x"]}),
    "TsMockClock": ({"t": "s"}, {"t": []}),
    "TsMockAdder": ({"offset": "s", "a": "s", "b": "s", "y": "s"}, {"y": ["a", "b"]}),
    "TsMockFail": ({"fail_time": "s", "y": "s"}, {"y": []}),
}


def complete_model_description(fmu: Path, units: dict[str, str], dependencies: dict[str, list[str]]) -> None:
    """Rewrite fmu's modelDescription.xml in place with units and dependencies added."""
    with zipfile.ZipFile(fmu) as zf:
        members = {info.filename: zf.read(info) for info in zf.infolist()}
    root = ET.fromstring(members["modelDescription.xml"])
    variables = root.find("ModelVariables").findall("ScalarVariable")
    index = {v.get("name"): i + 1 for i, v in enumerate(variables)}
    for var in variables:
        real = var.find("Real")
        if real is not None and var.get("name") in units:
            real.set("unit", units[var.get("name")])
    unit_defs = ET.Element("UnitDefinitions")
    for name in sorted(set(units.values())):
        ET.SubElement(unit_defs, "Unit", name=name)
    position = list(root).index(root.find("CoSimulation")) + 1
    root.insert(position, unit_defs)
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = ET.SubElement(structure, "Outputs")
    initial = ET.SubElement(structure, "InitialUnknowns")
    for name, inputs in dependencies.items():
        deps = " ".join(str(index[i]) for i in inputs)
        ET.SubElement(outputs, "Unknown", index=str(index[name]), dependencies=deps)
        ET.SubElement(initial, "Unknown", index=str(index[name]), dependencies=deps)
    members["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    tmp.replace(fmu)


def build_mocks(out_dir: Path) -> dict[str, Path]:
    """Build every mock FMU into out_dir; returns name -> path.

    Besides one FMU per script, `TsMockSpringMM.fmu` is the spring with its input x declared in
    mm (a unit-mismatch case; it runs the same code as TsMockSpring), and `TsMockErrorC.fmu` is
    compiled from C when a C compiler is present (linux64 only).
    """
    from pythonfmu.builder import FmuBuilder

    out_dir.mkdir(parents=True, exist_ok=True)
    built = {}
    for name, (units, deps) in MOCKS.items():
        fmu = Path(FmuBuilder.build_FMU(HERE / f"{name}.py", dest=out_dir))
        complete_model_description(fmu, units, deps)
        built[name] = fmu
    mm = out_dir / "TsMockSpringMM.fmu"
    units, deps = MOCKS["TsMockSpring"]
    fmu = Path(FmuBuilder.build_FMU(HERE / "TsMockSpring.py", dest=out_dir / "raw"))
    complete_model_description(fmu, dict(units, x="mm"), deps)
    shutil.move(fmu, mm)
    built["TsMockSpringMM"] = mm
    for name, build in (("TsMockErrorC", build_c_mock), ("TsMockClock3", build_c3_mock)):
        c_fmu = build(out_dir)
        if c_fmu is not None:
            built[name] = c_fmu
    return built


_CACHE: dict[Path, dict[str, Path]] = {}


def build_mocks_once(out_dir: Path) -> dict[str, Path]:
    """build_mocks, but only once per process (several test modules share the FMUs)."""
    if not _CACHE:
        _CACHE[out_dir] = build_mocks(out_dir)
    return next(iter(_CACHE.values()))


C_MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="TsMockErrorC" guid="{8c4e810f-3df3-4a00-8276-176fa3c9f001}"
    generationTool="tethersim tests" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="TsMockErrorC" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions><Unit name="s"><BaseUnit s="1"/></Unit></UnitDefinitions>
  <LogCategories><Category name="logStatusError"/></LogCategories>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous" initial="exact">
      <Real unit="s" start="0"/></ScalarVariable>
    <ScalarVariable name="fail_time" valueReference="1" causality="parameter" variability="fixed">
      <Real unit="s" start="0.5"/></ScalarVariable>
    <ScalarVariable name="fail_status" valueReference="2" causality="parameter" variability="fixed">
      <Integer start="3"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>
"""


C3_MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="TsMockClock3" instantiationToken="{5b1e3c55-3c3e-4f5e-9d7b-3a1f0c3e0003}"
    generationTool="tethersim tests">
  <CoSimulation modelIdentifier="TsMockClock3" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions><Unit name="s"><BaseUnit s="1"/></Unit></UnitDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="t" valueReference="1" causality="output" variability="continuous" unit="s"/>
    <Float64 name="u" valueReference="2" causality="input" variability="continuous" start="0" unit="s"/>
    <Float64 name="y" valueReference="3" causality="output" variability="continuous" unit="s"/>
    <Float64 name="fail_time" valueReference="4" causality="parameter" variability="fixed" start="1e9" unit="s"/>
    <Int32 name="fail_status" valueReference="5" causality="parameter" variability="fixed" start="3"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies=""/>
    <Output valueReference="3" dependencies="2"/>
    <InitialUnknown valueReference="1" dependencies=""/>
    <InitialUnknown valueReference="3" dependencies="2"/>
  </ModelStructure>
</fmiModelDescription>
"""


def _compile_fmu(out_dir: Path, source: str, model: str, model_description: str) -> Path | None:
    import subprocess

    import fmpy

    from tethersim.fmus.cbuild import fmi_headers

    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None or fmpy.platform != "linux64":
        return None
    work = out_dir / "c_build"
    work.mkdir(parents=True, exist_ok=True)
    library = work / f"{model}.so"
    headers = fmi_headers()
    subprocess.run([compiler, "-shared", "-fPIC", "-O1", f"-I{headers}", "-o", str(library), str(HERE / source)],
                   check=True, capture_output=True)
    platform = "x86_64-linux" if model_description.count('fmiVersion="3.0"') else "linux64"
    fmu = out_dir / f"{model}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", model_description)
        zf.write(library, f"binaries/{platform}/{model}.so")
    return fmu


def build_c_mock(out_dir: Path) -> Path | None:
    """Compile TsMockErrorC.c into an FMU with the C compiler `cc`; None if there is none."""
    return _compile_fmu(out_dir, "TsMockErrorC.c", "TsMockErrorC", C_MODEL_DESCRIPTION)


def build_c3_mock(out_dir: Path) -> Path | None:
    """Compile TsMockClock3.c into an FMI 3.0 FMU; None without a C compiler."""
    return _compile_fmu(out_dir, "TsMockClock3.c", "TsMockClock3", C3_MODEL_DESCRIPTION)
