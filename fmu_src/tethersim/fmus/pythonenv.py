"""The Python a built FMU runs in: this interpreter's shared libpython, home and package folders.

A pythonfmu 0.7 FMU binary calls the Python C API but does not link libpython. Inside a Python process
(fmpy, libcosimpy) the interpreter is there; a C or C++ host (a C program, libcosim's `cosim`, an FMI
tool) has none. The build records this interpreter in each FMU (resources/PYTHON_RECORD, `record()`),
and the FMU's C shim (tethersim/fmus/fmi2_status_shim.c) loads that libpython with RTLD_GLOBAL and sets
PYTHONHOME and PYTHONPATH from it before pythonfmu's library starts, unless the host already has a
Python. interop.hostenv gives the same as environment variables for FMUs without the shim.
"""
from __future__ import annotations

import site
import sys
import sysconfig
from pathlib import Path

__all__ = ["NoSharedLibpythonError", "libpython_path", "site_packages", "PYTHON_RECORD", "record",
           "OVERRIDES"]

#: The file in an FMU's resources/ that names the Python it was built with (`record()`).
PYTHON_RECORD = "tethersim_python.txt"
#: Environment variables that override the record, read by the shim: record key -> variable.
OVERRIDES = {"library": "TETHERSIM_PYTHON_LIBRARY", "home": "TETHERSIM_PYTHONHOME", "path": "TETHERSIM_PYTHONPATH"}


class NoSharedLibpythonError(RuntimeError):
    """This interpreter is linked statically: there is no libpython a host could load."""


def libpython_path() -> Path:
    """The shared libpython of this interpreter (sysconfig LIBDIR / LDLIBRARY)."""
    name = sysconfig.get_config_var("LDLIBRARY") or ""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    path = Path(libdir) / name
    if not name.endswith((".so", ".dylib")) and ".so." not in name:
        raise NoSharedLibpythonError(
            f"{sys.executable} was built without a shared libpython (LDLIBRARY={name!r}); a non-Python "
            f"host cannot load pythonfmu FMUs with it: use a Python built with --enable-shared")
    if not path.is_file():
        raise NoSharedLibpythonError(f"{path} (sysconfig LIBDIR/LDLIBRARY) does not exist")
    return path


def site_packages() -> list[str]:
    """The site-packages folders of this interpreter (a venv's own first)."""
    return [p for p in site.getsitepackages() if Path(p).is_dir()]


def record() -> str:
    """The contents of PYTHON_RECORD: `key=value` lines library (the shared libpython), home
    (sys.base_prefix: its standard library) and path (the site-packages with numpy and scipy, joined
    by ':'); without a shared libpython the library line is left out (the shim then says so)."""
    lines = []
    try:
        lines.append(f"library={libpython_path()}")
    except NoSharedLibpythonError:
        pass
    lines.append(f"home={sys.base_prefix}")
    lines.append("path=" + ":".join(site_packages()))
    return "\n".join(lines) + "\n"
