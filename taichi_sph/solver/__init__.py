"""The solver stage: Taichi initialisation (`runtime`), the particle arrays (`state`), the
material model (`materials`, `damage`), the kernel and neighbour grid (`kernel`, `neighbours`),
the four SPH schemes and their pair loop (`schemes`, `riemann`), plane boundaries
(`boundaries`), time integration (`integrate`) and the `Simulation` that steps them;
`footprint` sizes a run before it exists."""
