"""The throughput benchmark (`python -m taichi_sph bench`, also `python -m taichi_sph.bench`):
the colliding elastic shells and the command (`shells`), a perforation in progress resumed from
a checkpoint (`impact`), and the timing both cases share (`timing`)."""
