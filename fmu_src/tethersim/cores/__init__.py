"""The physics cores and the autopilot: plain Python (numpy, scipy), no FMI.

- `cable`: the quasi-static 3-D catenary of the umbilical under weight and current drag, its two-point
  boundary value problem solved by single shooting with multiple shooting as the fallback; end forces,
  stiffness, damping, shape and error estimate. Its optional C kernel (`cable_kernel.c`, compiled by
  tethersim.fmus.kernelbuild) gives the same bits.
- `vehicle`: the 6-DOF vehicle (Fossen-style hydrodynamics, RK4), the cable force through the rotation
  matrix and the tether point's lever arm.
- `controller`: the hover autopilot (attitude, depth, heading and position hold; thrusters that saturate).
- `lumped`: the lumped-mass dynamic cable on MoorDyn.

The FMUs carry these files as they are (tethersim.fmus.build); a user can call them directly:

    from tethersim.cores.cable import CableParams, CableSolver
"""
