"""Load a copy of a physics core (cable.py, vehicle.py) under a module name of its own, with its C kernel
switched on or off while it loads: a core finds its kernel beside its own file and reads the switch once."""
from __future__ import annotations

import importlib.util
import os
import shutil
import sys
import uuid
from pathlib import Path


def load_core_copy(source: Path, folder: Path, switch: str, kernel_enabled: bool):
    """The core `source` copied into `folder` (once) and imported from there under a unique name, with the
    environment variable `switch` set to "1" or "0" while it loads."""
    path = Path(folder) / Path(source).name
    if not path.exists():
        shutil.copyfile(source, path)
    name = f"tethersim_core_copy_{path.stem}_{uuid.uuid4().hex}"
    saved = os.environ.get(switch)
    os.environ[switch] = "1" if kernel_enabled else "0"
    try:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses look the module up while the class is created
        spec.loader.exec_module(module)
    finally:
        if saved is None:
            del os.environ[switch]
        else:
            os.environ[switch] = saved
    return module
