"""The environment a non-Python host needs to run pythonfmu FMUs (measured, see test_interop_hosts).

A pythonfmu 0.7 FMU binary calls the Python C API but does not link libpython (its ELF has
undefined ``Py*`` symbols and no ``NEEDED libpython``). Inside a Python process (fmpy,
libcosimpy) the interpreter already provides the symbols. A C or C++ host (a C program, libcosim's
``cosim`` CLI, any FMI tool) fails at ``dlopen`` with ``undefined symbol: _Py_NoneStruct`` unless it
preloads the interpreter's shared library. The embedded interpreter then finds its standard
library from its compiled-in prefix, but not a virtual environment's site-packages: numpy and scipy
come from wherever ``PYTHONPATH`` points, else from the base installation (if it has them at all).

Recipe (what `host_environment` returns):

    LD_PRELOAD=<LIBDIR>/<LDLIBRARY>          # sysconfig of the interpreter that has numpy and scipy
    PYTHONHOME=<sys.base_prefix>             # its standard library, wherever the host runs
    PYTHONPATH=<its site-packages>           # numpy, scipy (a venv's own site-packages)
    OPENBLAS_NUM_THREADS=1                   # unless set: numpy's BLAS without a thread pool of its own

The last: the FMUs' linear algebra is on 3x3 to 150x150 matrices, where BLAS threads gain nothing, and
a host that steps FMUs on its own worker threads (libcosim) would share its cores with OpenBLAS's pool
as well (in a profile of the cable's solves, OpenBLAS's waiting thread server held 12-20 % of the
samples). The OSP system in libcosim's C API (tests/interop_fmus/interop_cosim_host.c) aborted at exit,
after its results were out (pythonfmu's exit abort, see tests/test_interop_hosts.py), in 5 of 1,300 runs
with the pool and in 0 of 700 without it (2026-12-23): too few to call the pool its cause.
"""
from __future__ import annotations

import os
import sys
from collections.abc import Mapping

from ..fmus.pythonenv import NoSharedLibpythonError, libpython_path, site_packages

__all__ = ["NoSharedLibpythonError", "libpython_path", "site_packages", "host_environment", "shell_exports"]


def _prepend(value: str, existing: str | None, separator: str) -> str:
    return value if not existing else f"{value}{separator}{existing}"


def host_environment(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """A copy of base (default os.environ) with LD_PRELOAD, PYTHONHOME and PYTHONPATH set so a
    non-Python host runs pythonfmu FMUs with this interpreter and its packages, and OPENBLAS_NUM_THREADS
    1 unless base sets it."""
    env = dict(os.environ if base is None else base)
    env["LD_PRELOAD"] = _prepend(str(libpython_path()), env.get("LD_PRELOAD"), " ")
    env["PYTHONHOME"] = sys.base_prefix
    env["PYTHONPATH"] = _prepend(os.pathsep.join(site_packages()), env.get("PYTHONPATH"), os.pathsep)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def shell_exports() -> str:
    """The recipe as POSIX shell lines: `eval "$(python -m tethersim.interop.hostenv)"` before
    starting a C/C++ host from that shell."""
    import shlex

    env = host_environment({})
    return "".join(f"export {name}={shlex.quote(env[name])}\n"
                   for name in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH", "OPENBLAS_NUM_THREADS"))


if __name__ == "__main__":
    sys.stdout.write(shell_exports())
