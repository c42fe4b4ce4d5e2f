"""A regular install works: the wheel carries the slave scripts, C sources, systems, parameter sets and
manoeuvre tables, and `tethersim run` and `tethersim build --out` work from an empty folder.

Slow (it builds the wheel and installs it with its dependencies into a fresh virtual environment):
`pytest -m slow tests/test_packaging.py`. Prints the time of each step.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def _run(args, cwd, env=None, timeout=900):
    start = time.perf_counter()
    done = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    return done, time.perf_counter() - start


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    root = tmp_path_factory.mktemp("wheel")
    done, t_wheel = _run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "-q", "-w", str(root)], root)
    assert done.returncode == 0, done.stderr[-3000:]
    (wheel,) = root.glob("tethersim-*.whl")
    venv = root / "venv"
    done, _ = _run([sys.executable, "-m", "venv", str(venv)], root)
    assert done.returncode == 0, done.stderr
    done, t_install = _run([str(venv / "bin" / "pip"), "install", "-q", str(wheel)], root)
    assert done.returncode == 0, done.stderr[-3000:]
    print(f"\nwheel built in {t_wheel:.1f} s, installed with its dependencies in {t_install:.1f} s")
    return wheel, venv


def test_the_wheel_carries_what_the_builds_and_the_runs_need(installed):
    wheel, _ = installed
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
    for needed in ("tethersim/_slaves/UnderwaterVehicle.py", "tethersim/_slaves/UmbilicalCable.py",
                   "tethersim/_slaves/HoverController.py", "tethersim/fmus/fmi2_status_shim.c",
                   "tethersim/cores/cable_kernel.c", "tethersim/cores/vehicle_kernel.c", "tethersim/cores/cable.py",
                   "tethersim/studies/hover.py",
                   "tethersim/_models/Hovering.ssd", "tethersim/_models/Cable.ssv",
                   "tethersim/_models/manoeuvres/surge.csv", "tethersim/_models/parameters/bluerov2_heavy.json"):
        assert needed in names, needed
    assert not any(n.endswith((".fmu", ".so")) for n in names)      # nothing built is shipped


def test_run_and_build_from_an_empty_folder(installed, tmp_path):
    _, venv = installed
    work = tmp_path / "empty"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["TETHERSIM_MODELS"] = str(tmp_path / "cache" / "models")
    tethersim = str(venv / "bin" / "tethersim")
    done, t_run = _run([tethersim, "run", "--stop-time", "5", "--progress", "off"], work, env)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    assert f"building the FMUs into {tmp_path / 'cache' / 'models'}" in done.stderr   # said where
    assert (work / "results" / "Hovering.csv").is_file() and (tmp_path / "cache" / "models" / "Hovering.ssd").is_file()
    assert (tmp_path / "cache" / "models" / "HoverController.fmu").is_file()
    done, t_build = _run([tethersim, "build", "--out", "fmus"], work, env)
    assert done.returncode == 0, done.stderr[-3000:]
    for model in ("UnderwaterVehicle", "UmbilicalCable", "HoverController"):
        assert (work / "fmus" / f"{model}.fmu").is_file()
    assert (work / "fmus" / "UnderwaterVehicle_OspModelDescription.xml").is_file()
    print(f"\nfrom an empty folder: tethersim run (builds the FMUs, 5 s hover) {t_run:.1f} s, "
          f"tethersim build --out fmus {t_build:.1f} s")
