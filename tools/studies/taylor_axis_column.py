#!/usr/bin/env python
"""Follow the column of particles nearest the Taylor rod's axis
(docs/studies/validation_taylor_convergence.md, "Noticed"): where they go when the face looks
hollow on the axis.

    python tools/studies/taylor_axis_column.py [--per-radius 6] [--full-rod] [--every-us 4] \
        [--json validation/results/diagnostics/taylor_bar_axis_column.json]

Runs validation/taylor_bar's scene (the quarter rod, or with --full-rod the same scene without
its two symmetry planes) at `--per-radius` particles across the radius, picks the particles
whose start lies within dx of the axis and in the lowest `--layers` layers (the axis column;
in the quarter rod one particle per layer at r = dx / sqrt(2)), and prints, every `--every-us`
to 80 us, each one's distance from the axis r / dx, its height z / dx above the anvil and its
pressure; then the lowest height among the particles found within dx of the axis at the end
(what the doc's "axis lift" measured). CPU; about a minute at 6 per radius.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
from taichi_sph.output import files as output  # noqa: E402
from validation.run import code_version, machine  # noqa: E402
from validation.taylor_bar import case  # noqa: E402


def axis_column(position: np.ndarray, dx: float, layers: int) -> np.ndarray:
    """Rows of the particles within dx of the axis (x = y = 0), lowest `layers` per column."""
    radius = np.hypot(position[:, 0], position[:, 1])
    near = np.where(radius < dx)[0]
    near = near[np.argsort(position[near, 2], kind="stable")]
    heights = np.round(position[near, 2] / dx - 0.5).astype(int)
    return near[heights < layers]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--per-radius", type=int, default=6)
    parser.add_argument("--full-rod", action="store_true",
                        help="the scene without its symmetry planes (the whole cylinder)")
    parser.add_argument("--layers", type=int, default=6, help="layers of the column followed")
    parser.add_argument("--every-us", type=float, default=4.0)
    parser.add_argument("--json", help="write the trajectories here (atomically)")
    args = parser.parse_args(argv)
    from taichi_sph.scene.reader import load_scene_string
    from taichi_sph.solver.simulation import Simulation
    text = case.SCENE.read_text()
    if args.full_rod:
        text = "\n".join(line for line in text.splitlines() if 'type="symmetry"' not in line)
    dx = case.spacing("coarse", args.per_radius)
    scene = load_scene_string(text, str(case.SCENE), dx=dx)
    sim = Simulation(scene, arch="cpu")
    start = sim.read_state()["position"]
    column = axis_column(start, dx, args.layers)
    print(f"{len(column)} particles: start r/dx {np.round(np.hypot(*start[column, :2].T) / dx, 3)}, "
          f"z/dx {np.round(start[column, 2] / dx, 2)}")
    samples = []
    end, t = 80e-6, 0.0
    while t < end * (1 - 1e-9):
        t = min(t + args.every_us * 1e-6, end)
        sim.advance_to(t)
        state = sim.read_state()
        x = state["position"][column].astype(np.float64)
        pressure = state["pressure"][column].astype(np.float64)
        sample = {"time_us": round(sim.time * 1e6, 3),
                  "r_over_dx": np.round(np.hypot(x[:, 0], x[:, 1]) / dx, 3).tolist(),
                  "z_over_dx": np.round(x[:, 2] / dx, 3).tolist(),
                  "pressure_MPa": np.round(pressure / 1e6, 1).tolist()}
        samples.append(sample)
        print(f"t = {sample['time_us']:5.1f} us  r/dx {sample['r_over_dx']}  "
              f"z/dx {sample['z_over_dx']}  p [MPa] {sample['pressure_MPa']}", flush=True)
    final = state["position"]
    within = np.hypot(final[:, 0], final[:, 1]) < dx
    lowest_near_axis = round(float(final[within, 2].min()) / dx, 3) if within.any() else None
    print(f"at 80 us the lowest particle within dx of the axis is {lowest_near_axis} dx above "
          f"the anvil; the column's lowest particle is at r = {samples[-1]['r_over_dx'][0]} dx")
    if args.json:
        record = {"case": "taylor_bar", "per_radius": args.per_radius, "full_rod": args.full_rod,
                  "dx": dx, "particles": sim.total_particles, "column_rows": column.tolist(),
                  "samples": samples, "lowest_within_dx_of_axis_at_end_over_dx": lowest_near_axis,
                  "command": "python tools/studies/taylor_axis_column.py " + " ".join(argv or sys.argv[1:]),
                  "run_on": code_version(), "machine": machine()}
        output.write_text(Path(args.json), json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
