"""Compile the cable core's optional C kernel (tethersim/cores/cable_kernel.c) into a shared library.

    build_cable_kernel(out_path)   compile KERNEL_SOURCE into out_path -> out_path, or None
    c_compiler()                   the compiler command used, or None
    IN_TREE_KERNEL                 fmu_src/tethersim/<cable.KERNEL_FILENAME>, where the in-process
                                   cable core (tests, benchmarks, the monolithic reference) finds it

The kernel only makes the cable core faster: its results are bit-identical to the pure-Python
integrator (see the docstrings of cable.py and cable_kernel.c), so a missing compiler or a failed
compilation is never an error: build_cable_kernel logs a warning and returns None, and the core
runs in pure Python. The flags forbid what would change the bits: FMA contraction
(-ffp-contract=off) and fast-math reassociation; symbols other than the two entry points are hidden.
"""
from __future__ import annotations

import logging
import os
import shlex
import shutil
import subprocess
import sysconfig
import tempfile
from pathlib import Path

from tethersim.cores.cable import KERNEL_FILENAME

__all__ = ["KERNEL_SOURCE", "IN_TREE_KERNEL", "COMPILE_FLAGS", "c_compiler", "build_cable_kernel"]

logger = logging.getLogger(__name__)

_CORES = Path(__file__).resolve().parents[1] / "cores"
KERNEL_SOURCE = _CORES / "cable_kernel.c"
#: The kernel beside the in-process cable core (tethersim/cores/cable.py loads it from its own folder).
IN_TREE_KERNEL = _CORES / KERNEL_FILENAME
COMPILE_FLAGS = ("-O2", "-fPIC", "-shared", "-std=c99", "-ffp-contract=off", "-fno-fast-math",
                 "-fvisibility=hidden")
#: [s] a compilation taking longer than this counts as failed
COMPILE_TIMEOUT = 120.0


def c_compiler() -> list[str] | None:
    """The C compiler command (argv prefix): $CC, else sysconfig's CC (the compiler of this Python),
    else cc, else gcc, the first whose program exists; None if there is none."""
    for candidate in (os.environ.get("CC"), sysconfig.get_config_var("CC"), "cc", "gcc"):
        if not candidate:
            continue
        command = shlex.split(candidate)
        if command and shutil.which(command[0]):
            return [shutil.which(command[0]), *command[1:]]
    return None


def build_cable_kernel(out_path: Path = IN_TREE_KERNEL, source: Path = KERNEL_SOURCE) -> Path | None:
    """Compile `source` into the shared library `out_path`; returns out_path, or None (with a logged
    warning) when there is no compiler or the compilation fails. The library is written beside
    out_path and renamed onto it, so a process that has the old one loaded is not disturbed."""
    out_path = Path(out_path)
    compiler = c_compiler()
    if compiler is None:
        logger.warning("no C compiler found (set CC, or install cc/gcc): the cable core runs in pure Python")
        return None
    try:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        fd, partial = tempfile.mkstemp(prefix=f".{out_path.name}.", suffix=".partial", dir=out_path.parent)
        os.close(fd)
    except OSError as exc:
        logger.warning("cannot write the cable kernel to %s: %s; the cable core runs in pure Python", out_path, exc)
        return None
    command = [*compiler, *COMPILE_FLAGS, "-o", partial, str(source), "-lm"]
    try:
        proc = subprocess.run(command, capture_output=True, text=True, timeout=COMPILE_TIMEOUT)
        if proc.returncode != 0:
            logger.warning("cable kernel compilation failed (%s): %s; the cable core runs in pure Python",
                           " ".join(command), proc.stderr.strip())
            return None
        os.chmod(partial, 0o755)
        os.replace(partial, out_path)
    except (OSError, subprocess.TimeoutExpired) as exc:
        logger.warning("cable kernel compilation failed (%s): %s; the cable core runs in pure Python",
                       " ".join(command), exc)
        return None
    finally:
        if os.path.exists(partial):
            os.unlink(partial)
    return out_path
