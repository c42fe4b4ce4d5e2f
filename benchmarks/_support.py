"""What several benchmarks share: the systems with freshly built FMUs, and the cable core loaded by path.

Imported by the benchmark scripts as `_support` (they run as `python benchmarks/<name>.py`, so this
folder is first on sys.path). Never builds into models/: FMUs go into the folder given.
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CABLE_PY = REPO / "fmu_src" / "tethersim" / "cores" / "cable.py"


def prepare_models(folder: Path, lumped: bool = False) -> Path:
    """The project's systems, parameter sets and manoeuvres copied into ``folder`` and the FMUs built
    there (UnderwaterVehicle, UmbilicalCable; with ``lumped`` also the optional LumpedMassCable, which
    needs moordyn). Returns ``folder``."""
    from tethersim.fmus import build as fmubuild

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for f in list((REPO / "models").glob("*.ssd")) + list((REPO / "models").glob("*.ssv")):
        shutil.copy(f, folder)
    shutil.copytree(REPO / "models" / "manoeuvres", folder / "manoeuvres")
    fmubuild.build_all(folder)
    if lumped:
        spec = next(s for s in fmubuild.OPTIONAL_SPECS if s.model_identifier == "LumpedMassCable")
        fmubuild.build_fmu(spec, folder)
    return folder


def load_cable_core(kernel: bool, prefix: str, path: Path = None):
    """The in-tree cable.py (or the one at ``path``, with the kernel built beside it) under its own module name
    (``prefix`` + kernel/python), with the kernel switch set as asked while it loads (TETHERSIM_CABLE_KERNEL=0
    gives the pure-Python core)."""
    name = f"{prefix}_{'kernel' if kernel else 'python'}"
    saved = os.environ.get("TETHERSIM_CABLE_KERNEL")
    os.environ["TETHERSIM_CABLE_KERNEL"] = "1" if kernel else "0"
    try:
        spec = importlib.util.spec_from_file_location(name, CABLE_PY if path is None else path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    finally:
        if saved is None:
            del os.environ["TETHERSIM_CABLE_KERNEL"]
        else:
            os.environ["TETHERSIM_CABLE_KERNEL"] = saved
    return module
