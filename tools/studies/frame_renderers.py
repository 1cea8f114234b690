"""Time the two frame renderers on a scene's own views and compare their pictures.

    python tools/studies/frame_renderers.py scenes/cube.xml --dx '0.5 mm' [--repeat 5] [--arch cpu]

For each <frames> of the scene, at t = 0 (the scene as generated): the particles drawn, the
seconds per picture of the splat renderer (Taichi kernels, output/rasterise.py) and of GGUI
(offscreen, Vulkan: lavapipe without a GPU), the median of --repeat pictures after one
warm-up each (without caption, colour bar and PNG, which both share), and how the two
pictures differ: pixels covered by one and not the other, and the mean and largest colour
difference (of 255) where both cover. Needs Vulkan for the GGUI half.
"""
import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene")
    parser.add_argument("--dx", help="lattice spacing of every body, e.g. '0.5 mm'")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--arch", default="cpu")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    from taichi_sph.output import frames, render
    from taichi_sph.scene.reader import load_scene
    from taichi_sph.scene.units import parse_quantity
    from taichi_sph.solver.simulation import Simulation
    dx = parse_quantity(args.dx, "length") if args.dx else None
    scene = load_scene(args.scene, dx=dx)
    sim = Simulation(scene, arch=args.arch)
    for spec in scene.output.frames:
        render.reserve(spec.width, spec.height)
    particles = frames.ParticleRenderer(sim)
    box = frames.scene_box(scene)
    print(f"{args.scene}: {sim.n} particles, arch {args.arch}")
    for spec in scene.output.frames:
        view = frames.resolve_view(spec, scene, box)
        seconds, pictures = {}, {}
        for renderer in ("splat", "ggui"):
            times = []
            for _ in range(args.repeat + 1):
                started = time.perf_counter()
                image, drawn = particles.image(spec.field, view, spec.width, spec.height,
                                               spec.range, grey_failed=spec.failed == "grey",
                                               renderer=renderer)
                times.append(time.perf_counter() - started)
            seconds[renderer], pictures[renderer] = statistics.median(times[1:]), image
        count = drawn.count
        splat, ggui = pictures["splat"], pictures["ggui"]
        covered = [~np.all(p == 255, axis=2) for p in (splat, ggui)]
        both = covered[0] & covered[1]
        difference = np.abs(splat.astype(int) - ggui.astype(int)).max(axis=2)[both]
        print(f"view {spec.name} ({spec.width} x {spec.height}, {count} particles drawn): "
              f"splat {seconds['splat']:.4f} s, ggui {seconds['ggui']:.4f} s "
              f"({seconds['ggui'] / seconds['splat']:.1f}x); coverage differs at "
              f"{int((covered[0] != covered[1]).sum())} of {splat.shape[0] * splat.shape[1]} pixels, "
              f"colour difference where both cover: mean {difference.mean():.3f}, "
              f"largest {difference.max()} (of 255)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
