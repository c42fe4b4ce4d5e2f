"""Test session setup: the cores' C kernels built beside them before any test imports a core.

They are build outputs, never committed, so a clean clone (CI) has none. A core loads its kernel when it
is imported. Without this, every in-process core ran in pure Python until some test built FMUs (build_all
compiles the kernels there too), and the suite's cost depended on the order of the tests: a clean-clone
run took 989 s, against 474 s in a built tree (2026-12-23). The build runs in a child process, so that
this process imports the cores only after the kernels exist. Without a C compiler nothing is built and
the cores run in pure Python, as they would for a user. Tests that need the pure-Python path ask for it
(tests/core_loading.py, which loads a core with its kernel switched off).
"""
from __future__ import annotations

import subprocess
import sys


def pytest_configure(config):
    subprocess.run([sys.executable, "-c", "from tethersim.fmus import kernelbuild; kernelbuild.build_in_tree_kernels()"],
                   check=False, capture_output=True, timeout=300)
