#!/usr/bin/env python
"""Time one slice evaluation (the Taichi interpolation kernel and the copy of the probe values
to the host) on a scene's state after a few steps, against the time of one step.

    python tools/studies/bench_slices.py scenes/cube.xml [--dx '1 mm'] [--steps 2] [--repeat 15]

Times a 400-point line along z through the centre of the particles' bounding box and a
200 x 200 x-z plane at its lowest y (the symmetry plane y = 0 of the bundled quarter models,
like their `section` slices), both spanning the box, with the fields of the bundled slices.
"""
import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from taichi_sph.output import slices  # noqa: E402
from taichi_sph.scene import units
from taichi_sph.scene.description import SliceSpec  # noqa: E402
from taichi_sph.scene.reader import load_scene  # noqa: E402
from taichi_sph.solver.simulation import Simulation  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(prog="tools/studies/bench_slices.py", description=__doc__.split("\n")[0])
    parser.add_argument("scene")
    parser.add_argument("--dx", help="lattice spacing of every body, e.g. '1 mm'")
    parser.add_argument("--steps", type=int, default=2, help="steps before timing (default 2)")
    parser.add_argument("--repeat", type=int, default=15, help="timed evaluations (default 15)")
    parser.add_argument("--arch", default="cpu")
    args = parser.parse_args(argv)
    dx = units.parse_quantity(args.dx, "length") if args.dx else None
    scene = load_scene(args.scene, dx=dx)
    sim = Simulation(scene, arch=args.arch)
    sim.step()  # compile
    start = time.perf_counter()
    for _ in range(args.steps):
        sim.step()
    step = (time.perf_counter() - start) / max(args.steps, 1)
    x = sim.read_state()["position"]
    low, high = x.min(axis=0), x.max(axis=0)
    mid = 0.5 * (low + high)
    line = SliceSpec("line", "line", ((mid[0], mid[1], high[2]), (mid[0], mid[1], low[2])), (400,),
                     ("density", "pressure", "velocity_z", "plastic_strain", "failed", "beta"), 1.0)
    plane = SliceSpec("plane", "plane", ((low[0], low[1], low[2]), (high[0], low[1], low[2]),
                                         (low[0], low[1], high[2])), (200, 200),
                      ("density", "pressure", "velocity", "von_mises_stress", "failed"), 1.0)
    print(f"{scene.name}: {sim.n} particles on {sim.arch} ({sim.precision}); one step "
          f"{step * 1e3:.0f} ms")
    for spec in (line, plane):
        sampler = slices.Sampler(sim, slices.probe_points(spec))
        sampler.sample(sim, spec.fields)  # compile
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            values = sampler.sample(sim, spec.fields)
            times.append(time.perf_counter() - t)
        filled = np.isfinite(values["density"]).mean()
        print(f"{spec.type} {'x'.join(map(str, spec.resolution))} ({sampler.count} probes, "
              f"{100 * filled:.0f}% in material): median {np.median(times) * 1e3:.2f} ms, "
              f"min {min(times) * 1e3:.2f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
