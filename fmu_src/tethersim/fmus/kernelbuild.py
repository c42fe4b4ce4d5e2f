"""Compile the cores' optional C kernels (tethersim/cores/cable_kernel.c, vehicle_kernel.c) into shared libraries.

    build_cable_kernel(out_path)   compile KERNEL_SOURCE into out_path -> out_path, or None
    build_kernel(out_path, source) the same for any kernel source (VEHICLE_KERNEL_SOURCE)
    build_in_tree_kernels()        both beside their cores (IN_TREE_KERNEL, IN_TREE_VEHICLE_KERNEL), where the
                                   in-process cores (tests, benchmarks, the monolithic reference) find them
    c_compiler()                   the compiler command used, or None

A kernel only makes its core faster: its results are bit-identical to the pure-Python path (see the
docstrings of cable.py, vehicle.py and the C files), so a missing compiler or a failed compilation is
never an error: the build logs a warning and returns None, and the core runs in pure Python.
The flags forbid what would change the bits: FMA contraction
(-ffp-contract=off) and fast-math reassociation; symbols other than the entry points are hidden.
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
from tethersim.cores.vehicle import KERNEL_FILENAME as VEHICLE_KERNEL_FILENAME

__all__ = ["KERNEL_SOURCE", "IN_TREE_KERNEL", "VEHICLE_KERNEL_SOURCE", "IN_TREE_VEHICLE_KERNEL", "COMPILE_FLAGS",
           "c_compiler", "build_cable_kernel", "build_kernel", "build_in_tree_kernels"]

logger = logging.getLogger(__name__)

_CORES = Path(__file__).resolve().parents[1] / "cores"
KERNEL_SOURCE = _CORES / "cable_kernel.c"
#: The kernel beside the in-process cable core (tethersim/cores/cable.py loads it from its own folder).
IN_TREE_KERNEL = _CORES / KERNEL_FILENAME
VEHICLE_KERNEL_SOURCE = _CORES / "vehicle_kernel.c"
IN_TREE_VEHICLE_KERNEL = _CORES / VEHICLE_KERNEL_FILENAME
#: -O3 rather than -O2 (2026-12-24): its complete unrolling of the tangent section's short loops (over the 3
#: components, the stages' coefficients) lets GCC replace more of the duals' arrays by scalars (-O2 with
#: -funroll-loops, or with unroll pragmas on those loops, measured the same; without scalar replacement of aggregates
#: the pass takes 3.5x as long): the cable's tangent integration takes 16 % less time (6 tangents 119 -> 100 us)
#: with the same bits (the kernel tests compare with ==); the plain integration and the vehicle's step are
#: unchanged. -O3 adds no FP reassociation or contraction.
COMPILE_FLAGS = ("-O3", "-fPIC", "-shared", "-std=c99", "-ffp-contract=off", "-fno-fast-math",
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
    """Compile the cable kernel `source` into the shared library `out_path` (build_kernel)."""
    return build_kernel(out_path, source)


def build_in_tree_kernels() -> dict[str, Path | None]:
    """Both kernels beside their cores: {core: the library, or None (logged) without a compiler}."""
    return {"cable": build_kernel(IN_TREE_KERNEL, KERNEL_SOURCE),
            "vehicle": build_kernel(IN_TREE_VEHICLE_KERNEL, VEHICLE_KERNEL_SOURCE)}


def build_kernel(out_path: Path, source: Path) -> Path | None:
    """Compile `source` into the shared library `out_path`; returns out_path, or None (with a logged
    warning) when there is no compiler or the compilation fails. The library is written beside
    out_path and renamed onto it, so a process that has the old one loaded is not disturbed."""
    what = Path(source).stem.replace("_", " ")
    out_path = Path(out_path)
    compiler = c_compiler()
    if compiler is None:
        logger.warning("no C compiler found (set CC, or install cc/gcc): the %s is not built, its core runs in pure Python", what)
        return None
    try:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        fd, partial = tempfile.mkstemp(prefix=f".{out_path.name}.", suffix=".partial", dir=out_path.parent)
        os.close(fd)
    except OSError as exc:
        logger.warning("cannot write the %s to %s: %s; its core runs in pure Python", what, out_path, exc)
        return None
    command = [*compiler, *COMPILE_FLAGS, "-o", partial, str(source), "-lm"]
    try:
        proc = subprocess.run(command, capture_output=True, text=True, timeout=COMPILE_TIMEOUT)
        if proc.returncode != 0:
            logger.warning("%s compilation failed (%s): %s; its core runs in pure Python",
                           what, " ".join(command), proc.stderr.strip())
            return None
        os.chmod(partial, 0o755)
        os.replace(partial, out_path)
    except (OSError, subprocess.TimeoutExpired) as exc:
        logger.warning("%s compilation failed (%s): %s; its core runs in pure Python",
                       what, " ".join(command), exc)
        return None
    finally:
        if os.path.exists(partial):
            os.unlink(partial)
    return out_path
