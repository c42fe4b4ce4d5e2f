"""The studies, on the public API a user has (the master, the interop checks, the analysis tools):

- `project`: the project's models folder (the checkout's models/ or, installed, a user cache) and
  building our FMUs there when missing or stale, with the OSP descriptions of the tether models;
- `manoeuvres`: surge, heave, sway and turning with and without the cable (`tethersim study`);
- `hover`: station keeping on the tether and its operability envelope (`tethersim hover-study`);
- `sweep`: a product of parameter variations on local processes or a Dask cluster (`tethersim sweep`).
"""
