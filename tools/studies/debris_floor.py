"""How often the debris density floor acts (theory.md §4.5), dump by dump, and the smoothing
length's range (theory.md §2.5): python tools/studies/debris_floor.py OUT

Reads OUT/scene.xml (the resolved scene: each body's material density and the solver's
debris_density_ratio) and OUT/particles/particles_*.h5; prints, per dump, the time and, per
body, the share of its particles that have failed and sit at the floor (density <=
ratio x rho0, to f32 round-off) and its largest h."""
import argparse
import glob
from pathlib import Path

import h5py
import numpy as np

from taichi_sph.scene.reader import load_scene


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", help="output folder of a run")
    args = parser.parse_args(argv)
    out = Path(args.out)
    scene = load_scene(out / "scene.xml")
    ratio = scene.solver.debris_density_ratio
    floors = np.array([ratio * scene.materials[b.material].density for b in scene.bodies])
    names = [b.name for b in scene.bodies]
    print("time [us]  " + "  ".join(f"{n}: at floor, h max [mm]" for n in names))
    for path in sorted(glob.glob(str(out / "particles" / "particles_*.h5"))):
        with h5py.File(path) as f:
            time, density = float(f.attrs["time"]), f["density"][...]
            failed, body = f["failed"][...] != 0, f["body"][...]
            h = f["smoothing_length"][...] if "smoothing_length" in f else None
        at_floor = failed & (density <= floors[body] * (1.0 + 1.0e-6))
        cells = []
        for index in range(len(names)):
            mine = body == index
            largest = f"{h[mine].max() * 1e3:.3f}" if h is not None and mine.any() else "-"
            cells.append(f"{at_floor[mine].mean() if mine.any() else 0.0:.4f}, {largest}")
        print(f"{time * 1e6:9.2f}  " + "  ".join(cells))


if __name__ == "__main__":
    main()
