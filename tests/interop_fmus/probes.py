"""Build the interop probe FMUs, describe their mass-spring system in OSP-IS, recompute it in Python.

pythonfmu 0.7 writes no units, so the OSP model descriptions of the probes carry them (the
``unit`` attribute of a group variable, with UnitDefinitions), which OSP-IS allows.
"""
from __future__ import annotations

import signal
import sys
from dataclasses import dataclass
from pathlib import Path

from tethersim.interop.osp import (Connection, Endpoint, GroupVariable, OspModelDescription, OspSystem,
                                   SI_UNITS, Simulator, VariableGroup)

#: The exit status of a non-Python host that pythonfmu 0.7 aborted at exit. Its library destructor
#: (finalizePythonInterpreter) resets a static std::shared_ptr that the C++ static destructors have already
#: freed; glibc reports "free(): corrupted unsorted chunks" and raises SIGABRT (measured with valgrind: invalid
#: read in finalizePythonInterpreter of a block freed by __run_exit_handlers). Every line the host printed
#: before exit is complete; the host tests accept this exit status and no other failure. libcosim's C host
#: unloads the FMUs before exit and mostly exits cleanly: it aborted the same way in 5 of 1,300 runs of the OSP
#: system (2026-12-23, "corrupted double-linked list": glibc's wording depends on which heap check trips), and
#: a Python process running libcosim was seen once (in a CI run) to, each after printing its complete result.
PYTHONFMU_EXIT_ABORT = -signal.SIGABRT

HERE = Path(__file__).resolve().parent
SCRIPTS = {"InteropProbeMass": HERE / "interop_probe_mass.py", "InteropProbeSpring": HERE / "interop_probe_spring.py"}
C_HOSTS = {"fmi2": HERE / "interop_fmi2_host.c", "cosim": HERE / "interop_cosim_host.c"}


def build_probes(out_dir: Path) -> dict[str, Path]:
    """Build both probe FMUs into out_dir; returns model name -> FMU path. sys.path is restored
    (pythonfmu leaves the script folder on it)."""
    from pythonfmu.builder import FmuBuilder

    out_dir.mkdir(parents=True, exist_ok=True)
    saved = list(sys.path)
    try:
        return {name: Path(FmuBuilder.build_FMU(script, dest=out_dir)) for name, script in SCRIPTS.items()}
    finally:
        sys.path[:] = saved


def _quasi_port(name: str, force: str, position: str) -> VariableGroup:
    return VariableGroup("LinearMechanicalQuasiPort", name, groups=(
        VariableGroup("Force", f"{name}_force", (GroupVariable(force, "N", "x"),)),
        VariableGroup("LinearDisplacement", f"{name}_position", (GroupVariable(position, "m", "x"),))))


UNITS = (SI_UNITS["N"], SI_UNITS["m"])
MASS_DESCRIPTION = OspModelDescription("InteropProbeMass", (_quasi_port("end", "F", "x"),), UNITS)
SPRING_DESCRIPTION = OspModelDescription("InteropProbeSpring", (_quasi_port("end", "F", "x"),), UNITS)


@dataclass(frozen=True)
class MassSpring:
    """Parameters of the probe system (the FMUs' defaults are m=2, x0=1, v0=0, k=4, anchor=0)."""

    m: float = 2.0
    x0: float = 1.5
    v0: float = 0.25
    k: float = 4.0
    anchor: float = 0.5
    step: float = 0.1

    def system(self, mass_source: str, spring_source: str) -> OspSystem:
        """The probes joined by one VariableGroupConnection of their quasi-ports."""
        return OspSystem(
            (Simulator("mass", mass_source, {"m": self.m, "x0": self.x0, "v0": self.v0}),
             Simulator("spring", spring_source, {"k": self.k, "anchor": self.anchor})),
            (Connection(Endpoint("mass", "end"), Endpoint("spring", "end"), group=True),),
            self.step)

    def jacobi(self, n_steps: int, nanosecond_clock: bool = False,
               zero_start: bool = False) -> list[tuple[float, float, float]]:
        """(x, v, F) after each of n_steps fixed steps of the Jacobi scheme that libcosim's
        fixedStep and tethersim's `jacobi` both use: every FMU steps on its inputs, then every
        output is sampled, then every input is set. The spring's F has direct feedthrough but is
        sampled before its input x is updated, so the mass steps on F(x two exchanges back).
        Arithmetic as in the probes: F = -k (x - anchor); a = F / m; x += v h + 0.5 a h h; v += a h.

        nanosecond_clock: step sizes as libcosim passes them. Its clock counts integer nanoseconds
        and each step gets h = seconds(t_k+1) - seconds(t_k), which differs from the base step in
        the last bits (0.1 becomes 0.09999999999999998 or 0.10000000000000009 at some steps).
        zero_start: both inputs start at 0 instead of the initialised values (fmpy.ssp sets every
        connector to 0.0 before the first step).
        """
        step_ns = round(self.step * 1e9)
        x, v = self.x0, self.v0            # mass state
        x_in = 0.0 if zero_start else self.x0  # spring input, set at initialisation
        force_in = 0.0 if zero_start else -self.k * (x_in - self.anchor)  # mass input
        rows = []
        for k in range(n_steps):
            h = ((k + 1) * step_ns) / 1e9 - (k * step_ns) / 1e9 if nanosecond_clock else self.step
            a = force_in / self.m
            x += v * h + 0.5 * a * h * h
            v += a * h
            force_out = -self.k * (x_in - self.anchor)  # sampled before x_in changes
            x_in, force_in = x, force_out
            rows.append((x, v, force_out))
        return rows

    def gauss_seidel(self, n_steps: int) -> list[tuple[float, float, float]]:
        """(x, v, F) after each step when the mass steps first and the spring then takes the new x
        (its F, with direct feedthrough, reflects x at once): the mass steps on F(x_k)."""
        h = self.step
        x, v = self.x0, self.v0
        rows = []
        for _ in range(n_steps):
            a = -self.k * (x - self.anchor) / self.m
            x += v * h + 0.5 * a * h * h
            v += a * h
            rows.append((x, v, -self.k * (x - self.anchor)))
        return rows


class CHostUnavailable(RuntimeError):
    """A C host cannot be built here (no compiler, headers or library); the message says which."""


def build_c_host(kind: str, out_dir: Path) -> Path:
    """Compile C_HOSTS[kind] ("fmi2": fmpy's FMI 2.0 headers; "cosim": libcosimc.so of the
    libcosimpy wheel) into out_dir; raises CHostUnavailable with the reason when it cannot."""
    import shutil
    import subprocess

    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise CHostUnavailable("no C compiler (cc/gcc) on PATH to build the C hosts")
    exe = Path(out_dir) / f"interop_{kind}_host"
    if kind == "fmi2":
        from tethersim.fmus.cbuild import fmi_headers

        headers = fmi_headers()
        if not (headers / "fmi2Functions.h").is_file():
            raise CHostUnavailable(f"fmpy ships no FMI 2.0 headers at {headers}")
        flags = ["-D_POSIX_C_SOURCE=200809L", f"-I{headers}", "-ldl"]
    elif kind == "cosim":
        try:
            import libcosimpy
        except ImportError:
            raise CHostUnavailable("libcosimpy is not installed (pip install libcosimpy; it is not in the test "
                                   "extra yet)") from None
        libdir = Path(libcosimpy.__file__).parent / "libcosimc"
        if not (libdir / "libcosimc.so").is_file():
            raise CHostUnavailable(f"no libcosimc.so in the libcosimpy wheel at {libdir}")
        flags = [f"-L{libdir}", "-lcosimc", f"-Wl,-rpath,{libdir}"]
    else:
        raise ValueError(f"kind={kind!r}, allowed {sorted(C_HOSTS)}")
    source = str(C_HOSTS[kind])
    subprocess.run([compiler, "-std=c99", "-Wall", "-Wextra", "-Werror", "-o", str(exe), source, *flags],
                   check=True, timeout=120)
    return exe
