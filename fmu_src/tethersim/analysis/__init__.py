"""Working with results: `compare` (a run against another tool's, per variable) and `animate` (the 3-D
replay page and GIF). They read the master's result files; they run no simulation."""
