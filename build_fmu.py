#!/usr/bin/env python3
"""Build UnderwaterVehicle.fmu, UmbilicalCable.fmu and HoverController.fmu into models/, complete and
validate them, with the OSP model descriptions of the tether models beside them.

    python build_fmu.py [--out DIR] [--no-validate] [--all]

A thin script around `tethersim build --core` (with --all: `tethersim build`, also the optional FMUs); it
works from a source checkout without installing the package.
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "fmu_src"))

from tethersim.cli import main  # noqa: E402 - after the path set-up above

if __name__ == "__main__":
    args = sys.argv[1:]
    raise SystemExit(main(["build", *([a for a in args if a != "--all"] if "--all" in args else ["--core", *args])]))
