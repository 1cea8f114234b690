#!/usr/bin/env python
"""How the target's plastic flow, damage and heating compare between runs (typically the same
impact at two lattice spacings): the evidence behind a V50 that moves with refinement.

    python tools/compare_levels.py [--time '101 us'] [--target plate] LABEL=OUT [LABEL=OUT ...]

For each run folder OUT (a run or a sweep case: its scene.xml and particle dumps), the last
dump at or before --time is read and one Markdown row is printed: the fractions of the
target's mass with plastic strain above 0.5 and 1.0, with damage above 0.5, failed, and at or
above its material's melt temperature (Johnson-Cook's thermal softening is complete there:
physics.md §1), the largest plastic strain in the whole target and in its middle layer (the
particles whose initial position, from the first dump, lies in the lattice layer nearest the
target's mid-depth along z: the plate's mid-thickness, away from the crater's surface), the
largest temperature, and the target's internal energy
as a fraction of the projectiles' initial kinetic energy (the energy the plate took up; the
fractions do not depend on a symmetry model's quarter). Reads only files: no Taichi.
"""
import argparse
import glob
import sys
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from taichi_sph.scene.reader import load_scene  # noqa: E402
from taichi_sph.scene.units import parse_quantity  # noqa: E402

FIELDS = ("body", "mass", "plastic_strain", "damage", "failed", "internal_energy", "velocity",
          "temperature")
HEADER = ("| run | t [µs] | ε_p > 0.5 | ε_p > 1 | D > 0.5 | failed | T ≥ T_melt | ε_p max | "
          "ε_p max, middle layer | T max [K] | internal energy / initial KE |")


def last_dump(folder: Path, time: float):
    """(path, time) of the last particle dump of `folder` at or before `time`."""
    best = None
    for path in sorted(glob.glob(str(folder / "particles" / "particles_*.h5"))):
        with h5py.File(path, "r") as f:
            t = float(f.attrs["time"])
        if t <= time * (1 + 1e-9) and (best is None or t > best[1]):
            best = (path, t)
    if best is None:
        raise SystemExit(f"tools/compare_levels.py: {folder}: no particle dump at or before "
                         f"{time * 1e6:g} µs")
    return best


def middle_layer(folder: Path, index: int, ids) -> np.ndarray:
    """Whether each particle (of the dump whose particle ids are `ids`) belongs to body `index`'s
    lattice layer nearest its mid-depth in z, by the initial positions (the first dump)."""
    first = sorted(glob.glob(str(folder / "particles" / "particles_*.h5")))[0]
    with h5py.File(first, "r") as f:
        initial_id, z, body = f["id"][...], f["position"][:, 2], f["body"][...]
    z_of = dict(zip(initial_id.tolist(), np.where(body == index, z, np.nan).tolist()))
    z_now = np.array([z_of.get(i, np.nan) for i in ids.tolist()])
    layers = np.unique(np.round(z_now[np.isfinite(z_now)], 9))
    middle = layers[np.argmin(np.abs(layers - 0.5 * (layers.min() + layers.max())))]
    return np.isfinite(z_now) & (np.abs(z_now - middle) < 1e-9 + 1e-6 * abs(middle))


def row(label: str, folder: Path, time: float, target: str) -> str:
    scene = load_scene(folder / "scene.xml", generate=False)
    names = [b.name for b in scene.bodies]
    if target not in names:
        raise SystemExit(f"tools/compare_levels.py: {folder}: no body '{target}' "
                         f"(bodies: {', '.join(names)})")
    index = names.index(target)
    melt = scene.materials[scene.bodies[index].material].melt_temperature
    projectiles = [i for i, b in enumerate(scene.bodies) if b.role == "projectile"]
    path, t = last_dump(folder, time)
    with h5py.File(path, "r") as f:
        a = {name: f[name][...] for name in FIELDS + ("id",)}
    body, mass = a["body"], a["mass"].astype(np.float64)
    plate = body == index
    plate_mass = mass[plate].sum()

    def share(selection):
        return f"{100.0 * mass[plate & selection].sum() / plate_mass:.2f} %"
    initial_ke = sum(0.5 * mass[body == i].sum() * float(np.dot(scene.bodies[i].velocity,
                                                                 scene.bodies[i].velocity))
                     for i in projectiles)
    internal = float((mass[plate] * a["internal_energy"][plate]).sum())
    cells = [label, f"{t * 1e6:.0f}", share(a["plastic_strain"] > 0.5),
             share(a["plastic_strain"] > 1.0), share(a["damage"] > 0.5), share(a["failed"] > 0),
             share(a["temperature"] >= melt), f"{a['plastic_strain'][plate].max():.2f}",
             f"{a['plastic_strain'][middle_layer(folder, index, a['id'])].max():.2f}",
             f"{a['temperature'][plate].max():.0f}",
             f"{internal / initial_ke:.3f}" if initial_ke > 0 else "–"]
    return "| " + " | ".join(cells) + " |"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="tools/compare_levels.py",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", metavar="LABEL=OUT")
    parser.add_argument("--time", default="101 us", help="dump time to compare (default 101 us)")
    parser.add_argument("--target", default="plate", help="the target body (default plate)")
    args = parser.parse_args(argv)
    time = parse_quantity(args.time, "time")
    lines = [HEADER, "|" + "---|" * (HEADER.count(" | ") + 1)]
    for item in args.runs:
        label, equals, folder = item.partition("=")
        if not equals:
            parser.error(f"'{item}': expected LABEL=OUT")
        lines.append(row(label, Path(folder), time, args.target))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
