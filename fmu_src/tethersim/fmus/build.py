"""Build, complete and validate the two tethersim FMUs (UnderwaterVehicle.fmu, UmbilicalCable.fmu).

    build_all(out_dir)        build both into out_dir (default: <repo>/models) -> [paths]
    build_fmu(spec, out_dir)  build one (SPECS holds the two specs)
    validate_fmu(path)        problems found by fmpy's validation and fmu-manipulation-toolbox's checker
    needs_build(out_dir)      whether an FMU there is missing or was built from other sources

Bundling (design.md section 5). pythonfmu puts the slave script and the listed files into the FMU's
resources/, puts that folder first on sys.path and imports the script under the module name
written in resources/slavemodule.txt; every FMU in a process shares one interpreter and sys.modules.
So each FMU carries its code under names unique to the project AND to the build:

    resources/<prefix>_<digest>.py           the slave script (e.g. fmu_src/UmbilicalCable.py)
    resources/<prefix>_<digest>_core.py      its physics core (tethersim/cores/cable.py or vehicle.py)
    resources/<prefix>_<digest>_support.py   the shared FMI plumbing (tethersim/fmus/slave.py)
    resources/tethersim_cable_kernel.so      UmbilicalCable and UnderwaterVehicle, when a C compiler is
    resources/tethersim_vehicle_kernel.so    present: the core's optional compiled kernel (KERNEL_FILENAMES,
                                             built from tethersim/cores/cable_kernel.c or vehicle_kernel.c
                                             by tethersim/fmus/kernelbuild.py), loaded by the bundled core
                                             by path from its own folder

<digest> is a hash of these sources, of this builder and of the pythonfmu version; the slave loads
its core and support by file path under those names (see _bundled() in the slave scripts). Hence an
imported or installed `tethersim`, another FMU, or another build of the same FMU in the same process
can never supply its code. The same digest gives the FMU's guid and version, which therefore change
exactly when the model changes (the kernel's C source is part of the digest; the kernel gives the same
bits as the pure-Python core, so an FMU built without a compiler is the same model).

build_all (and build_fmu.py / `tethersim build`) also compiles the kernel into fmu_src/tethersim/cores/,
beside cable.py, for the in-process core (tests, benchmarks, the monolithic reference).

modelDescription.xml completion (what pythonfmu 0.7 leaves out): unit on every Real with
UnitDefinitions (SI base-unit exponents), min/max of parameters, ModelStructure/Outputs with the
direct dependencies declared by the slave, InitialUnknowns, canGetAndSetFMUstate and
canSerializeFMUstate (implemented in tethersim/fmus/slave.py), generationTool, version and guid.
"""

from __future__ import annotations

import hashlib
import importlib.util
import logging
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tethersim import __version__
from tethersim.cores.cable import KERNEL_FILENAME
from tethersim.cores.vehicle import KERNEL_FILENAME as VEHICLE_KERNEL_FILENAME
from tethersim.fmus.kernelbuild import KERNEL_SOURCE, VEHICLE_KERNEL_SOURCE, build_in_tree_kernels, build_kernel
from tethersim.fmus.pythonenv import PYTHON_RECORD
from tethersim.fmus.pythonenv import record as python_record

__all__ = ["FmuSpec", "SPECS", "OPTIONAL_SPECS", "FmuBuildError", "build_all", "build_optional", "build_fmu", "validate_fmu", "source_digest",
           "expected_guid", "needs_build", "UNIT_DEFINITIONS", "bundles_kernel"]

logger = logging.getLogger(__name__)

PACKAGE = Path(__file__).resolve().parents[1]     # tethersim/
CORES = PACKAGE / "cores"                        # the physics cores and their C kernel
FMU_SIDE = PACKAGE / "fmus"                      # the FMI plumbing, the shim, the build


def _slaves_dir() -> Path:
    """Where the slave scripts are: fmu_src/ of a source checkout (beside the package), else the data
    package tethersim/_slaves of an installed wheel (pyproject.toml maps fmu_src/ there)."""
    tree = PACKAGE.parent
    return tree if (tree / "UnderwaterVehicle.py").is_file() else PACKAGE / "_slaves"


SRC = _slaves_dir()
#: True in a source checkout (the FMUs then default to its models/), False in an installed package.
SOURCE_CHECKOUT = SRC == PACKAGE.parent
REPO = SRC.parent
DEFAULT_OUT_DIR = REPO / "models" if SOURCE_CHECKOUT else Path.cwd() / "fmus"
SUPPORT = FMU_SIDE / "slave.py"
#: C source of the library put in front of pythonfmu's (it turns an Error the slave logs into fmi2Error)
STATUS_SHIM_SOURCE = FMU_SIDE / "fmi2_status_shim.c"
#: What the shim reads besides its C source (the record's format): part of every FMU's digest.
PYTHON_RECORD_SOURCE = FMU_SIDE / "pythonenv.py"

#: Bump when the layout of the built FMU changes in a way the sources do not show.
BUILD_FORMAT = "tethersim-fmubuild-1"
#: Hex digits of the source digest used in module names and the version string.
DIGEST_LENGTH = 12

#: SI base-unit exponents of every unit the slaves use (FMI 2.0 section 2.2.2, BaseUnit).
UNIT_DEFINITIONS: dict[str, dict[str, int]] = {
    "1": {},
    "m": {"m": 1},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "m3": {"m": 3},
    "kg/m3": {"kg": 1, "m": -3},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N/(m.s)": {"kg": 1, "s": -3},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m/(rad.s)": {"kg": 1, "m": 2, "s": -3, "rad": -1},
    "N.s2/m2": {"kg": 1, "m": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.m.s2/rad2": {"kg": 1, "m": 2, "rad": -2},
}


class FmuBuildError(Exception):
    """The FMU could not be built, or the result failed validation."""


@dataclass(frozen=True)
class FmuSpec:
    """One FMU: model identifier (= slave class name), slave script, physics core, module-name prefix, and
    the C source of the core's optional compiled kernel (bundled as resources/KERNEL_FILENAMES[model_identifier]); kernel
    None means the model's default, KERNEL_SOURCES[model_identifier] (none for most models). extras:
    further modules the slave loads, (suffix, source) bundled as resources/<prefix>_<digest>_<suffix>.py;
    requires: a package the slave imports that the FMU does not carry (the host must have it)."""

    model_identifier: str
    script: Path
    core: Path
    prefix: str
    kernel: Path | None = None
    extras: tuple[tuple[str, Path], ...] = ()
    requires: str | None = None

    def kernel_source(self) -> Path | None:
        return self.kernel if self.kernel is not None else KERNEL_SOURCES.get(self.model_identifier)

    def sources(self) -> tuple[Path, ...]:
        kernel = self.kernel_source()
        return (self.script, self.core, SUPPORT, Path(__file__).resolve(), STATUS_SHIM_SOURCE, PYTHON_RECORD_SOURCE,
                *(() if kernel is None else (kernel,)), *(source for _, source in self.extras))


#: model identifier -> C source of the compiled kernel of its core
KERNEL_SOURCES: dict[str, Path] = {"UmbilicalCable": KERNEL_SOURCE, "UnderwaterVehicle": VEHICLE_KERNEL_SOURCE}
#: model identifier -> the file name its core loads the kernel from (beside itself, in resources/)
KERNEL_FILENAMES: dict[str, str] = {"UmbilicalCable": KERNEL_FILENAME, "UnderwaterVehicle": VEHICLE_KERNEL_FILENAME}


SPECS: tuple[FmuSpec, ...] = (
    FmuSpec("UnderwaterVehicle", SRC / "UnderwaterVehicle.py", CORES / "vehicle.py",
            "tethersim_underwatervehicle"),
    FmuSpec("UmbilicalCable", SRC / "UmbilicalCable.py", CORES / "cable.py",
            "tethersim_umbilicalcable"),
    FmuSpec("HoverController", SRC / "HoverController.py", CORES / "controller.py",
            "tethersim_hovercontroller"),
)

#: FMUs built besides SPECS when their host package is installed (tethersim build, build_fmu.py --all):
#: the MoorDyn lumped-mass cable with the UmbilicalCable interface, which starts from the quasi-static
#: cable's shape (the bundled "qs" module).
OPTIONAL_SPECS: tuple[FmuSpec, ...] = (
    FmuSpec("LumpedMassCable", SRC / "LumpedMassCable.py", CORES / "lumped.py",
            "tethersim_lumpedmasscable", extras=(("qs", CORES / "cable.py"),), requires="moordyn"),
)


def _pythonfmu_version() -> str:
    from pythonfmu import __version__ as version

    return version


def source_digest(spec: FmuSpec) -> str:
    """sha256 (hex) of everything that defines the built FMU."""
    h = hashlib.sha256()
    h.update(BUILD_FORMAT.encode())
    h.update(_pythonfmu_version().encode())
    for path in spec.sources():
        h.update(path.name.encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def _guid(model_identifier: str, digest: str) -> str:
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"tethersim:{model_identifier}:{digest}")) + "}"


def expected_guid(spec: FmuSpec) -> str:
    """The guid an FMU built now from the current sources gets."""
    return _guid(spec.model_identifier, source_digest(spec))


def needs_build(out_dir: Path = DEFAULT_OUT_DIR, specs: Sequence[FmuSpec] | None = None) -> bool:
    """Whether out_dir lacks one of the FMUs of `specs` (default: the two standard ones) or holds one
    built from other sources (its guid differs from expected_guid). Used by `tethersim run` and the
    study to rebuild stale FMUs."""
    for spec in SPECS if specs is None else specs:
        path = Path(out_dir) / f"{spec.model_identifier}.fmu"
        try:
            with zipfile.ZipFile(path) as zf:
                guid = ET.fromstring(zf.read("modelDescription.xml")).get("guid")
        except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
            return True
        if guid != expected_guid(spec):
            return True
    return False


# ------------------------------------------------------------------------------------------------------
# Building
# ------------------------------------------------------------------------------------------------------
def _run_pythonfmu(script: Path, dest: Path, project_files: list[Path]) -> tuple[Path, object]:
    """pythonfmu's builder on the staged script, with sys.path and sys.modules restored afterwards
    (pythonfmu leaves the script folder on sys.path and the imported script in sys.modules).
    Returns the built file and the slave class."""
    from pythonfmu import FmuBuilder

    saved_path = list(sys.path)
    saved_modules = set(sys.modules)
    try:
        fmu = FmuBuilder.build_FMU(script, dest=dest, project_files=project_files)
        module = sys.modules.get(script.stem)
        if module is None:
            raise FmuBuildError(f"pythonfmu did not import {script.name}")
        return Path(fmu), module
    finally:
        sys.path[:] = saved_path
        for name in set(sys.modules) - saved_modules:
            if name.startswith(script.stem):
                del sys.modules[name]


def build_fmu(spec: FmuSpec, out_dir: Path = DEFAULT_OUT_DIR, validate: bool = True) -> Path:
    """Build one FMU into out_dir/<model_identifier>.fmu (replaced only when the new one is valid). The
    OSP model descriptions of the tether models are written above this layer (interop.tether, called by
    tethersim.studies.project.build)."""
    out_dir = Path(out_dir)
    for path in spec.sources():
        if not path.is_file():
            raise FmuBuildError(f"{spec.model_identifier}: source {path} is missing")
    digest = source_digest(spec)
    module_name = f"{spec.prefix}_{digest[:DIGEST_LENGTH]}"
    with tempfile.TemporaryDirectory(prefix="tethersim_fmubuild_") as tmp:
        tmp = Path(tmp)
        stage = tmp / "stage"
        stage.mkdir()
        script = stage / f"{module_name}.py"
        shutil.copyfile(spec.script, script)
        core = stage / f"{module_name}_core.py"
        shutil.copyfile(spec.core, core)
        support = stage / f"{module_name}_support.py"
        shutil.copyfile(SUPPORT, support)
        project_files = [core, support]
        for suffix, source in spec.extras:
            extra = stage / f"{module_name}_{suffix}.py"
            shutil.copyfile(source, extra)
            project_files.append(extra)
        if spec.kernel_source() is not None:
            kernel = build_kernel(stage / KERNEL_FILENAMES[spec.model_identifier],  # None: no compiler (logged)
                                  spec.kernel_source())
            if kernel is not None:
                project_files.append(kernel)
        try:
            raw, module = _run_pythonfmu(script, tmp / "raw" / f"{spec.model_identifier}.fmu", project_files)
            slave_class = getattr(module, spec.model_identifier)
            slave = slave_class(instance_name="fmubuild", resources=str(stage))
        except FmuBuildError:
            raise
        except Exception as exc:
            raise FmuBuildError(f"{spec.model_identifier}: pythonfmu build failed: {type(exc).__name__}: {exc}") \
                from exc
        xml = _complete_model_description(raw, slave, spec, digest)
        built = tmp / f"{spec.model_identifier}.fmu"
        extra = _status_shim(raw, spec.model_identifier, tmp)
        if extra:   # the shim loads the recorded Python in a host that has none
            record = tmp / PYTHON_RECORD
            record.write_text(python_record())
            extra[f"resources/{PYTHON_RECORD}"] = record
        _rewrite_zip(raw, built, xml, extra)
        if validate:
            problems = validate_fmu(built)
            if problems:
                raise FmuBuildError(f"{spec.model_identifier}: validation found {len(problems)} problem(s):\n  "
                                    + "\n  ".join(problems))
        out_dir.mkdir(parents=True, exist_ok=True)
        target = out_dir / f"{spec.model_identifier}.fmu"
        partial = out_dir / f".{spec.model_identifier}.fmu.partial"
        shutil.copyfile(built, partial)
        partial.replace(target)
    return target


def build_all(out_dir: Path = DEFAULT_OUT_DIR, validate: bool = True) -> list[Path]:
    """Build UnderwaterVehicle.fmu and UmbilicalCable.fmu into out_dir (with their OSP model descriptions,
    see build_fmu), and the cable kernel beside tethersim/cores/cable.py (skipped with a logged warning
    without a compiler); returns the FMU paths."""
    build_in_tree_kernels()
    return [build_fmu(spec, out_dir, validate=validate) for spec in SPECS]


def available_optional_specs() -> tuple[list[FmuSpec], list[str]]:
    """The OPTIONAL_SPECS whose required package is importable, and one line for each that is not."""
    available, skipped = [], []
    for spec in OPTIONAL_SPECS:
        if spec.requires is None or importlib.util.find_spec(spec.requires) is not None:
            available.append(spec)
        else:
            skipped.append(f"{spec.model_identifier}: skipped, it needs the package {spec.requires!r} "
                           f"(pip install {spec.requires})")
    return available, skipped


def build_optional(out_dir: Path = DEFAULT_OUT_DIR, validate: bool = True) -> tuple[list[Path], list[str]]:
    """Build the OPTIONAL_SPECS whose host package is installed, and the C FMUs of fmu_src/cfmu when a C
    compiler is present; returns the paths and one line for each FMU skipped."""
    from .cbuild import C_FMUS, build_c_fmu, c_compiler

    available, skipped = available_optional_specs()
    paths = [build_fmu(spec, out_dir, validate=validate) for spec in available]
    if c_compiler() is None:
        skipped += [f"{name}: skipped, no C compiler (CC, cc, gcc)" for name in C_FMUS]
    else:
        paths += [build_c_fmu(name, out_dir, validate=validate) for name in C_FMUS]
    return paths, skipped


def _rewrite_zip(source: Path, target: Path, model_description: bytes,
                 binaries: dict[str, Path] | None = None) -> None:
    """Copy the FMU `source` to `target` with the new modelDescription.xml; binaries: archive name ->
    file to store there (replacing or adding), a value None drops the member."""
    binaries = binaries or {}
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename != "modelDescription.xml" and item.filename not in binaries:
                zout.writestr(item, zin.read(item.filename))
        zout.writestr("modelDescription.xml", model_description)
        for name, path in binaries.items():
            zout.write(path, name)


def _status_shim(fmu: Path, model_identifier: str, work: Path) -> dict[str, Path]:
    """Compile tethersim/fmus/fmi2_status_shim.c for this FMU: {archive name: file} that puts the shim in
    place of pythonfmu's library and that library beside it (see the C file), or {} with a logged
    warning when there is no C compiler, the platform is not linux64 or the compilation fails (the FMU
    then keeps pythonfmu's library and its statuses: an Error is only logged)."""
    import fmpy

    from .cbuild import fmi_headers
    from .kernelbuild import COMPILE_TIMEOUT, c_compiler

    library = f"binaries/linux64/{model_identifier}.so"
    with zipfile.ZipFile(fmu) as zf:
        present = library in zf.namelist()
    if fmpy.platform != "linux64" or not present:
        logger.warning("%s: no status shim for platform %s: an error is only logged", model_identifier, fmpy.platform)
        return {}
    compiler = c_compiler()
    if compiler is None:
        logger.warning("%s: no C compiler, no status shim: an error is only logged", model_identifier)
        return {}
    inner_name = f"{model_identifier}_pythonfmu.so"
    inner, shim = work / inner_name, work / f"{model_identifier}_shim.so"
    with zipfile.ZipFile(fmu) as zf:
        inner.write_bytes(zf.read(library))
    headers = fmi_headers()
    command = [*compiler, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", f"-I{headers}",
               f'-DSHIM_INNER_LIBRARY="{inner_name}"', "-o", str(shim), str(STATUS_SHIM_SOURCE), "-ldl"]
    try:
        proc = subprocess.run(command, capture_output=True, text=True, timeout=COMPILE_TIMEOUT)
    except (OSError, subprocess.TimeoutExpired) as exc:
        logger.warning("%s: status shim not compiled (%s): an error is only logged", model_identifier, exc)
        return {}
    if proc.returncode != 0:
        logger.warning("%s: status shim not compiled: %s", model_identifier, proc.stderr.strip()[:500])
        return {}
    return {library: shim, f"binaries/linux64/{inner_name}": inner}


# ------------------------------------------------------------------------------------------------------
# modelDescription.xml completion
# ------------------------------------------------------------------------------------------------------
def _number(value) -> str:
    return repr(float(value)) if isinstance(value, float) else str(value)


def _complete_model_description(fmu: Path, slave, spec: FmuSpec, digest: str) -> bytes:
    with zipfile.ZipFile(fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    model = spec.model_identifier

    root.set("guid", _guid(model, digest))
    root.set("version", f"{__version__}+{digest[:DIGEST_LENGTH]}")
    root.set("generationTool", f"tethersim {__version__} fmubuild (PythonFMU {_pythonfmu_version()})")
    cosim = root.find("CoSimulation")
    cosim.set("canGetAndSetFMUstate", "true")
    cosim.set("canSerializeFMUstate", "true")

    info = slave.fmu_variable_info
    index: dict[str, int] = {}  # name -> 1-based index (ModelStructure refers to variables by it)
    used_units: list[str] = []
    variables = root.find("ModelVariables")
    for i, sv in enumerate(variables.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        index[name] = i
        if name not in info:
            raise FmuBuildError(f"{model}: variable {name!r} has no declaration info")
        meta = info[name]
        typed = sv.find("Real")
        if typed is not None:
            if typed.get("start") is not None:  # pythonfmu writes 16 digits, which does not round-trip
                typed.set("start", repr(float(slave.value(name))))
            unit = meta.get("unit")
            if unit not in UNIT_DEFINITIONS:
                raise FmuBuildError(f"{model}: Real variable {name!r} has unit {unit!r}, not in UNIT_DEFINITIONS")
            typed.set("unit", unit)
            if unit not in used_units:
                used_units.append(unit)
        else:
            typed = sv.find("Integer")
            if typed is None:
                raise FmuBuildError(f"{model}: variable {name!r} is neither Real nor Integer")
        for attr in ("min", "max"):
            if meta.get(attr) is not None:
                typed.set(attr, _number(meta[attr]))
        if not sv.get("description"):
            raise FmuBuildError(f"{model}: variable {name!r} has no description")

    units = ET.Element("UnitDefinitions")
    for unit in sorted(used_units):
        element = ET.SubElement(units, "Unit", name=unit)
        ET.SubElement(element, "BaseUnit", {k: str(v) for k, v in UNIT_DEFINITIONS[unit].items()})
    root.insert(list(root).index(cosim) + 1, units)

    root.remove(root.find("ModelStructure"))
    structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    initial = ET.SubElement(structure, "InitialUnknowns")
    for name in slave.output_names:
        meta = info[name]
        ET.SubElement(outputs, "Unknown", index=str(index[name]),
                      dependencies=" ".join(str(i) for i in sorted(index[d] for d in meta["depends_on"])))
        ET.SubElement(initial, "Unknown", index=str(index[name]),
                      dependencies=" ".join(str(i) for i in sorted(index[d] for d in meta["initial_depends_on"])))
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


# ------------------------------------------------------------------------------------------------------
# Validation
# ------------------------------------------------------------------------------------------------------
def validate_fmu(path: Path) -> list[str]:
    """Problems reported by fmpy.validation.validate_fmu and, when fmu-manipulation-toolbox is installed
    (test extra), by `fmutool -input <path> -check` (its errors and warnings). Empty list = valid."""
    from fmpy.validation import validate_fmu as fmpy_validate

    problems = [f"fmpy: {p}" for p in fmpy_validate(str(path))]
    if importlib.util.find_spec("fmu_manipulation_toolbox") is None:
        logger.info("fmu-manipulation-toolbox not installed: fmutool -check skipped for %s", path)
        return problems
    proc = subprocess.run(
        [sys.executable, "-m", "fmu_manipulation_toolbox.cli.fmutool", "-input", str(path), "-check"],
        capture_output=True, text=True, timeout=120)
    lines = (proc.stdout + proc.stderr).splitlines()
    problems += [f"fmutool: {line.strip()}" for line in lines if "ERROR" in line or "WARNING" in line]
    if proc.returncode != 0 and not any(p.startswith("fmutool") for p in problems):
        problems.append(f"fmutool: exit code {proc.returncode}: {' | '.join(lines[-3:])}")
    return problems


def bundles_kernel(fmu: Path) -> bool | None:
    """Whether a built FMU carries its core's compiled kernel (resources/KERNEL_FILENAMES[model]); None for
    a model without a kernel."""
    name = KERNEL_FILENAMES.get(Path(fmu).stem)
    if name is None:
        return None
    with zipfile.ZipFile(fmu) as zf:
        return f"resources/{name}" in zf.namelist()
