"""Time the nonlocal damage average (taichi_sph/solver/damage.py) at a perforation in progress,
for damage grids of different cell sizes, and check that the averages agree to round-off.

    python tools/studies/time_nonlocal_average.py [--dx '0.5 mm'] [--start-time '30 us'] [--folder DIR]

The README cube at `dx` is run to `start_time` and checkpointed into DIR (reused when it is
there; `bench --case impact` makes the same checkpoint), resumed, stepped 3 times, then
`damage.average` is timed over 20 calls between two ti.sync() for each (cells per support,
cells per particle) of the damage grid (neighbours.NeighbourGrid settings; the solver's are
those of defaults.NEIGHBOURS: 1, 1). Each line: the grid's cell edge and cells, ms per average,
particles with a nonzero average, and the largest difference from the first variant relative
to the largest average (the sums run in another order: round-off). First, how far the solver's
damage grid's cell order is from the slot order its gathers read."""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

VARIANTS = [(1, 1), (2, 1), (2, 8), (3, 27), (4, 64), (1, 1)]


def main(argv=None) -> int:
    from taichi_sph.bench import impact as bench_impact
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dx", type=bench_impact.length_argument, default=bench_impact.DEFAULT_DX)
    parser.add_argument("--start-time", type=bench_impact.time_argument,
                        default=bench_impact.DEFAULT_START_TIME)
    parser.add_argument("--folder", type=Path, default=None)
    args = parser.parse_args(argv)
    from taichi_sph.solver import runtime
    from taichi_sph.solver.neighbours import GI_CELLS, GR_EDGE
    runtime.init("cpu", "f32")
    import taichi as ti
    from taichi_sph.solver import damage
    from taichi_sph.solver.neighbours import NeighbourGrid

    folder = args.folder or Path(tempfile.mkdtemp(prefix="taichi_sph_average_"))
    if not (folder / "checkpoint").exists():
        scene = bench_impact.load_impact_scene(bench_impact.DEFAULT_SCENE, args.dx)
        print("checkpoint:", bench_impact.write_impact_checkpoint(scene, folder, args.start_time))
    sim = bench_impact.resume_impact_checkpoint(folder)
    for _ in range(3):
        sim.step()
    damage.average(sim)
    order = sim.damage_grid.order.to_numpy()[:sim.n]
    apart = np.abs(order - np.arange(sim.n))
    print(f"the solver's damage grid: slot j holds particle order[j]; |order[j] - j| = 0 for "
          f"{np.mean(apart == 0):.1%}, <= 8 for {np.mean(apart <= 8):.1%}, <= 64 for "
          f"{np.mean(apart <= 64):.1%} of the slots (median {np.median(apart):.0f})", flush=True)
    reference = None
    for per_support, per_particle in VARIANTS:
        sim.damage_grid = NeighbourGrid(sim.state.n, settings={
            "cells_per_support": per_support, "max_cells_per_particle": per_particle})
        sim.damage_plastic_cells = None
        damage.average(sim)                     # compiles, allocates
        ti.sync()
        start = time.perf_counter()
        for _ in range(20):
            damage.average(sim)
        ti.sync()
        ms = (time.perf_counter() - start) / 20 * 1e3
        average = sim.state.plastic_strain_increment_average.to_numpy()
        reference = average if reference is None else reference
        grid = sim.damage_grid
        print(f"cells per support {per_support}, cells per particle {per_particle}: edge "
              f"{float(grid.grid_real[GR_EDGE]) * 1e3:.3f} mm, {int(grid.grid_int[GI_CELLS])} cells, "
              f"{ms:.2f} ms per average, {np.count_nonzero(average)} nonzero, largest difference "
              f"{np.abs(average - reference).max() / np.abs(reference).max():.2e}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
