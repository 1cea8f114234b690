#!/usr/bin/env python
"""How the target's plastic flow, damage and heating compare between runs (typically the same
impact at two lattice spacings): the evidence behind a V50 that moves with refinement.

    python tools/studies/compare_levels.py [--time '101 us'] [--target plate] [--layers N] LABEL=OUT [LABEL=OUT ...]

For each run folder OUT (a run or a sweep case: its scene.xml and particle dumps), the last
dump at or before --time is read and one Markdown row is printed: the fractions of the
target's mass with plastic strain above 0.5 and 1.0, with damage above 0.5, failed, and at or
above its material's melt temperature (Johnson-Cook's thermal softening is complete there:
theory.md §3), the largest plastic strain in the whole target and in its middle layer (the
particles whose initial position, from the first dump, lies in the lattice layer nearest the
target's mid-depth along z: the plate's mid-thickness, away from the crater's surface), the
largest temperature, the target's mass-weighted mean plastic strain, and the target's
internal energy as a fraction of the projectiles' initial kinetic energy (the energy the plate
took up; the fractions do not depend on a symmetry model's quarter), split, for a target of
constant yield stress (strength="von-mises", the seed model), into its plastic work and the
rest (`plastic_work`). Reads only files: no Taichi.

The split: with a constant yield stress Y the radial return dissipates Y d eps_p per unit volume
(theory.md §3.5), so the plastic work is sum_i m_i Y eps_p,i / rho0 (the reference density for
the current volume: the plate is back near rho0 after the impact, a few per cent at most). The
rest of the internal energy is the elastic energy of the deviatoric stress (S:S / 4G per unit
volume, about 2 J in a steel plate at yield), the compression energy left in the body, and the
heating by the scheme's dissipative terms (the Riemann contact's and the artificial viscosity's,
theory.md §5): the Murnaghan EOS of the seed model is barotropic, so shock heating is the
dissipation the scheme gives the shock. For Johnson-Cook strength Y varies along each particle's
history, which the dumps do not keep: the split is "–" there.

--layers N adds a second table: where that heat sits, by lattice layer counted from each
body's impact face (the target's face towards the projectiles and each projectile's face
towards the target, along the projectiles' initial momentum; layer k holds the particles whose
initial position lies k spacings from it), as fractions of the initial kinetic energy:
the heat other than plastic work (constant yield stress) or the whole internal energy
(Johnson-Cook, marked "E_int"). A dissipation confined to a few particle layers at the faces
(the wall heating of shock-capturing schemes: Noh 1987, J. Comput. Phys. 72, 78) takes an amount
of energy that falls with the spacing, and shows as first layers whose heat falls with dx
(tools/studies/face_heating.py measures the order in a flyer-plate impact).
"""
import argparse
import glob
import sys
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from taichi_sph.scene.reader import load_scene  # noqa: E402
from taichi_sph.scene.units import parse_quantity  # noqa: E402

FIELDS = ("body", "mass", "plastic_strain", "damage", "failed", "internal_energy", "velocity",
          "temperature")
HEADER = ("| run | t [µs] | ε_p > 0.5 | ε_p > 1 | D > 0.5 | failed | T ≥ T_melt | ε_p max | "
          "ε_p max, middle layer | T max [K] | mean ε_p | internal energy / initial KE | "
          "plastic work / initial KE | other heat / initial KE |")


def plastic_work(mass, plastic_strain, yield_stress: float, density: float) -> np.ndarray:
    """m_i Y eps_p,i / rho0 [J] of each particle: the work the radial return dissipated in
    particles of constant yield stress Y [Pa] and reference density rho0 [kg/m3] (module
    docstring)."""
    return np.asarray(mass, np.float64) * np.asarray(plastic_strain, np.float64) * \
        (yield_stress / density)


def initial_kinetic_energy(scene, mass, body) -> float:
    """The projectiles' kinetic energy at the start [J], from their bodies' initial velocities
    and the particles' masses (`mass`, `body`: per particle)."""
    return sum(0.5 * mass[body == i].sum() * float(np.dot(b.velocity, b.velocity))
               for i, b in enumerate(scene.bodies) if b.role == "projectile")


def last_dump(folder: Path, time: float):
    """(path, time) of the last particle dump of `folder` at or before `time`."""
    best = None
    for path in sorted(glob.glob(str(folder / "particles" / "particles_*.h5"))):
        with h5py.File(path, "r") as f:
            t = float(f.attrs["time"])
        if t <= time * (1 + 1e-9) and (best is None or t > best[1]):
            best = (path, t)
    if best is None:
        raise SystemExit(f"tools/studies/compare_levels.py: {folder}: no particle dump at or before "
                         f"{time * 1e6:g} µs")
    return best


def initial_state(folder: Path, ids) -> tuple:
    """(initial position (N, 3), initial body (N,)) of the particles whose ids are `ids`, from
    the first particle dump of `folder` (every particle is in it: ids only disappear later)."""
    first = sorted(glob.glob(str(folder / "particles" / "particles_*.h5")))[0]
    with h5py.File(first, "r") as f:
        initial_id, position, body = f["id"][...], f["position"][...], f["body"][...]
    order = np.argsort(initial_id)
    slot = order[np.searchsorted(initial_id[order], np.asarray(ids))]
    return position[slot].astype(np.float64), body[slot]


def middle_layer(folder: Path, index: int, ids) -> np.ndarray:
    """Whether each particle (of the dump whose particle ids are `ids`) belongs to body `index`'s
    lattice layer nearest its mid-depth in z, by the initial positions (the first dump)."""
    position, body = initial_state(folder, ids)
    z_now = np.where(body == index, position[:, 2], np.nan)
    layers = np.unique(np.round(z_now[np.isfinite(z_now)], 9))
    middle = layers[np.argmin(np.abs(layers - 0.5 * (layers.min() + layers.max())))]
    return np.isfinite(z_now) & (np.abs(z_now - middle) < 1e-9 + 1e-6 * abs(middle))


def row(label: str, folder: Path, time: float, target: str) -> str:
    scene = load_scene(folder / "scene.xml", generate=False)
    names = [b.name for b in scene.bodies]
    if target not in names:
        raise SystemExit(f"tools/studies/compare_levels.py: {folder}: no body '{target}' "
                         f"(bodies: {', '.join(names)})")
    index = names.index(target)
    material = scene.materials[scene.bodies[index].material]
    melt = material.melt_temperature
    path, t = last_dump(folder, time)
    with h5py.File(path, "r") as f:
        a = {name: f[name][...] for name in FIELDS + ("id",)}
    body, mass = a["body"], a["mass"].astype(np.float64)
    plate = body == index
    plate_mass = mass[plate].sum()

    def share(selection):
        return f"{100.0 * mass[plate & selection].sum() / plate_mass:.2f} %"
    initial_ke = initial_kinetic_energy(scene, mass, body)
    internal = float((mass[plate] * a["internal_energy"][plate]).sum())
    mean_strain = float((mass[plate] * a["plastic_strain"][plate]).sum() / plate_mass)
    work = None
    if material.strength == "von-mises":
        work = float(plastic_work(mass[plate], a["plastic_strain"][plate],
                                  material.yield_stress, material.density).sum())

    def of_initial(energy):
        return f"{energy / initial_ke:.3f}" if initial_ke > 0 and energy is not None else "–"
    cells = [label, f"{t * 1e6:.0f}", share(a["plastic_strain"] > 0.5),
             share(a["plastic_strain"] > 1.0), share(a["damage"] > 0.5), share(a["failed"] > 0),
             share(a["temperature"] >= melt), f"{a['plastic_strain'][plate].max():.2f}",
             f"{a['plastic_strain'][middle_layer(folder, index, a['id'])].max():.2f}",
             f"{a['temperature'][plate].max():.0f}", f"{mean_strain:.3f}",
             of_initial(internal), of_initial(work),
             of_initial(None if work is None else internal - work)]
    return "| " + " | ".join(cells) + " |"


def face_layers(label: str, folder: Path, time: float, target: str, count: int) -> list:
    """Rows of the --layers table for the target and each projectile of run `folder`."""
    scene = load_scene(folder / "scene.xml", generate=False)
    names = [b.name for b in scene.bodies]
    projectiles = [i for i, b in enumerate(scene.bodies) if b.role == "projectile"]
    path, _ = last_dump(folder, time)
    with h5py.File(path, "r") as f:
        a = {name: f[name][...] for name in ("id", "body", "mass", "plastic_strain",
                                             "internal_energy")}
    x0, _ = initial_state(folder, a["id"])
    mass = a["mass"].astype(np.float64)
    momentum = sum(mass[a["body"] == i].sum() * np.asarray(scene.bodies[i].velocity, float)
                   for i in projectiles)
    initial_ke = initial_kinetic_energy(scene, mass, a["body"])
    if not projectiles or initial_ke <= 0.0:
        raise SystemExit(f"tools/studies/compare_levels.py: {folder}: --layers needs a moving projectile")
    direction = momentum / np.linalg.norm(momentum)
    rows = []
    for index in [names.index(target)] + projectiles:
        body = scene.bodies[index]
        material = scene.materials[body.material]
        mine = a["body"] == index
        along = x0 @ direction
        # depth from the face: the target's face is its least advanced side, a projectile's its most
        depth = along - along[mine].min() if index == names.index(target) else \
            along[mine].max() - along
        layer = np.rint(depth / body.dx).astype(np.int64)
        heat = mass * a["internal_energy"].astype(np.float64)
        quantity = "E_int"
        if material.strength == "von-mises":
            heat = heat - plastic_work(mass, a["plastic_strain"], material.yield_stress,
                                       material.density)
            quantity = "other heat"
        cells = [label, body.name, f"{body.dx * 1e3:.3f}", quantity]
        cells += [f"{heat[mine & (layer == k)].sum() / initial_ke:.4f}" for k in range(count)]
        cells += [f"{heat[mine & (layer >= count)].sum() / initial_ke:.4f}",
                  f"{heat[mine].sum() / initial_ke:.4f}"]
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="tools/studies/compare_levels.py",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", metavar="LABEL=OUT")
    parser.add_argument("--time", default="101 us", help="dump time to compare (default 101 us)")
    parser.add_argument("--target", default="plate", help="the target body (default plate)")
    parser.add_argument("--layers", type=int, default=0, metavar="N",
                        help="also tabulate the heat in the first N layers from each impact face")
    args = parser.parse_args(argv)
    time = parse_quantity(args.time, "time")
    lines = [HEADER, "|" + "---|" * (HEADER.count(" | ") + 1)]
    for item in args.runs:
        label, equals, folder = item.partition("=")
        if not equals:
            parser.error(f"'{item}': expected LABEL=OUT")
        lines.append(row(label, Path(folder), time, args.target))
    if args.layers > 0:
        header = ["run", "body", "dx [mm]", "heat"] + [f"layer {k}" for k in range(args.layers)] \
            + [f"layers ≥ {args.layers}", "all"]
        lines += ["", "Heat by layer from the impact face, / initial KE:", "",
                  "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for item in args.runs:
            label, _, folder = item.partition("=")
            lines += face_layers(label, Path(folder), time, args.target, args.layers)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
