"""The FMU side: what turns the cores into FMI 2.0 co-simulation FMUs, and the build.

- `slave`: the FMI plumbing every pythonfmu slave shares (variables, lazy outputs, state save/restore,
  status); the slave scripts themselves are fmu_src/*.py.
- `build`: builds, completes (units, dependencies, guid) and validates the FMUs.
- `cbuild`: the C FMUs of fmu_src/cfmu (FMI 2.0 and 3.0).
- `kernelbuild`: compiles the cable core's C kernel.
- `pythonenv` and `fmi2_status_shim.c`: the C shim in front of pythonfmu's library (fmi2Error statuses; it
  loads the Python recorded at build time in a host that has none).

Imports the cores only; knows nothing of the master.
"""
