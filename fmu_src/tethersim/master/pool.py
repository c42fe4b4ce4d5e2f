"""FMU instances kept between the runs of one process (a sweep's worker runs case after case).

A run given a pool takes its instances from it where one of the same component and FMU file is there,
and gives them back at the end of a completed run, terminated and reset (fmi2Reset / fmi3Reset: the
state right after instantiation, FMI 2.0 section 4.2.4). A failed run closes its instances, so the next
run gets new ones. A pool instance is keyed by the component name (it is the instance name the FMU
logs under), the FMU file's path, size and modification time and the model's guid: a rebuilt FMU is
never served from an instance of the old one.

    pool = InstancePool()
    for settings in cases:
        Simulation(system, settings, pool=pool).run()
    pool.close()
"""
from __future__ import annotations

from pathlib import Path

from .slave import Slave

__all__ = ["InstancePool"]


class InstancePool:
    def __init__(self):
        self._free: dict[tuple, Slave] = {}
        self.taken = 0      # instances served again (for the worker's report and the tests)

    @staticmethod
    def _key(name: str, path: Path, guid: str) -> tuple:
        stat = Path(path).stat()
        return name, str(Path(path).resolve()), stat.st_size, stat.st_mtime_ns, guid

    def take(self, name: str, path: Path, description) -> Slave | None:
        """An instance of this component's FMU reset for a new run, or None (make one)."""
        slave = self._free.pop(self._key(name, path, description.guid), None)
        if slave is not None:
            self.taken += 1
        return slave

    def give_back(self, slave: Slave, time: float) -> None:
        """Reset the instance for the next run, or close it where it cannot be reset."""
        key = self._key(slave.name, slave.path, slave.description.guid)
        if key in self._free or not slave.reset(time):
            slave.close(time)
            return
        self._free[key] = slave

    def close(self) -> None:
        """Free every instance kept."""
        for slave in self._free.values():
            slave.close(0.0)
        self._free.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
