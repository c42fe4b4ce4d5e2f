"""Build the project's C FMUs (fmu_src/cfmu/<Name>/) when a C compiler is present.

    build_c_fmu(name, out_dir)   compile fmu_src/cfmu/<name>/*.c and zip <out_dir>/<name>.fmu -> path
    c_compiler()                 the compiler command used (tethersim.fmus.kernelbuild's), or None
    C_FMUS                       the names of the C FMUs in fmu_src/cfmu/

Each folder holds Reference-FMUs style sources: model.c (the equations and the FMI 2.0 functions),
config.h (value references, start values, guid) and a hand-written modelDescription.xml (FMI 2.0 or
3.0; a folder may include another's headers, as ElasticTether3 shares ElasticTether's equations). The
model is compiled against the FMI headers fmpy ships (fmpy/c-code) into a shared library for the
current platform (FMI 2.0: binaries/linux64/<name>.so, darwin64/<name>.dylib or win64/<name>.dll;
FMI 3.0: x86_64-linux, x86_64-darwin, x86_64-windows); the FMU also carries its sources (sources/).
The result is checked with fmpy's validation before it replaces a file in out_dir.
"""
from __future__ import annotations

import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

from .kernelbuild import c_compiler

__all__ = ["CFmuBuildError", "C_FMUS", "CFMU_DIR", "c_compiler", "fmi_headers", "build_c_fmu"]

CFMU_DIR = next((d for d in (Path(__file__).resolve().parents[2] / "cfmu",            # a source checkout
                             Path(__file__).resolve().parents[1] / "_slaves" / "cfmu")  # an installed wheel
                 if d.is_dir()), Path(__file__).resolve().parents[2] / "cfmu")
C_FMUS = tuple(sorted(p.name for p in CFMU_DIR.iterdir() if (p / "modelDescription.xml").is_file())) \
    if CFMU_DIR.is_dir() else ()

#: fmpy platform -> (FMI 2.0 binaries folder, FMI 3.0 binaries folder, shared library suffix)
_PLATFORMS = {"linux64": ("linux64", "x86_64-linux", ".so"), "darwin64": ("darwin64", "x86_64-darwin", ".dylib"),
              "win64": ("win64", "x86_64-windows", ".dll")}


class CFmuBuildError(Exception):
    """No compiler, a compilation error, or an FMU that fails validation."""


def fmi_headers() -> Path:
    """The folder of the FMI 2.0 and 3.0 C headers that fmpy ships."""
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"


def build_c_fmu(name: str, out_dir: Path, validate: bool = True) -> Path:
    """Compile fmu_src/cfmu/<name> into out_dir/<name>.fmu; CFmuBuildError if that is impossible."""
    import fmpy
    from fmpy.validation import validate_fmu

    source = CFMU_DIR / name
    if not (source / "modelDescription.xml").is_file():
        raise CFmuBuildError(f"no C FMU {name!r} in {CFMU_DIR} (known: {', '.join(C_FMUS) or 'none'})")
    compiler = c_compiler()
    if compiler is None:
        raise CFmuBuildError("no C compiler found (set CC, or install cc/gcc)")
    if fmpy.platform not in _PLATFORMS:
        raise CFmuBuildError(f"platform {fmpy.platform!r} is not supported by this builder")
    fmi2_folder, fmi3_folder, suffix = _PLATFORMS[fmpy.platform]
    description = (source / "modelDescription.xml").read_text()
    folder = fmi3_folder if 'fmiVersion="3.0"' in description else fmi2_folder
    headers = fmi_headers()
    sources = sorted(source.glob("*.c"))
    out_dir = Path(out_dir)
    with tempfile.TemporaryDirectory(prefix="tethersim_cfmubuild_") as tmp:
        library = Path(tmp) / f"{name}{suffix}"
        command = [*compiler, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", f"-I{headers}", f"-I{source}",
                   "-o", str(library), *map(str, sources), "-lm"]
        proc = subprocess.run(command, capture_output=True, text=True)
        if proc.returncode != 0:
            raise CFmuBuildError(f"{name}: compilation failed ({' '.join(command)}):\n{proc.stderr.strip()}")
        fmu = Path(tmp) / f"{name}.fmu"
        with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(source / "modelDescription.xml", "modelDescription.xml")
            zf.write(library, f"binaries/{folder}/{name}{suffix}")
            for path in sorted(source.iterdir()):
                if path.suffix in (".c", ".h"):
                    zf.write(path, f"sources/{path.name}")
        if validate:
            problems = validate_fmu(str(fmu))
            if problems:
                raise CFmuBuildError(f"{name}: fmpy validation: " + "; ".join(map(str, problems)))
        out_dir.mkdir(parents=True, exist_ok=True)
        target = out_dir / f"{name}.fmu"
        partial = out_dir / f".{name}.fmu.partial"
        shutil.copyfile(fmu, partial)
        partial.replace(target)
    return target
