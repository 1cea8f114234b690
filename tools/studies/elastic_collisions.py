"""Elastic collisions of two steel bodies (theory.md §6, §5.5): how much kinetic energy each
scheme keeps when nothing in the physics dissipates it.

Two flat-faced cubes (edge 3 mm) or two spheres (diameter 3 mm) of elastic steel (yield far
above the contact stress) meet head-on at +-10 m/s, one empty lattice site between their
nearest particles; `oblique`: the cubes offset by a third of their edge and sliding past each
other at +-5 m/s as they meet (with --set solver.contact_friction=0.3 the Coulomb case);
`wall`: one cube at 10 m/s onto a rigid wall, its nearest particles one lattice site from it;
`wall-mirror`: the same wall with rule="mirror" (theory.md §7.3). An elastic collision has restitution 1 (Hertz for the spheres, a plane wave
reflected at the free faces for the cubes); what a scheme loses is numerical. Printed per
scheme: the restitution (relative velocity of the bodies' centres of mass after / before), the
kinetic energy kept, the largest kinetic energy over the run / the initial one, the lowest
particle e / v0^2, the relative energy error, and the closest approach of two particles of
different bodies (in dx).

    python tools/studies/elastic_collisions.py --shape cube --dx '0.3 mm' --schemes classic riemann viscosity hybrid
    python tools/studies/elastic_collisions.py --shape sphere --dx '0.3 mm' --set solver.contact=welded

Runs on the CPU in f64; a 0.3 mm case is ~2,000 particles and takes seconds to a minute.
"""
import argparse
import json
import sys

import numpy as np

from taichi_sph.scene.reader import load_scene_string
from taichi_sph.scene.units import parse_quantity
from taichi_sph.solver.simulation import Simulation

STEEL = ('<material name="steel" density="7850 kg/m3" eos="murnaghan" bulk_modulus="160 GPa" '
         'murnaghan_n="4" shear_modulus="80 GPa" strength="von-mises" yield_stress="100 GPa"/>')


SHAPES = ("cube", "sphere", "oblique", "wall", "wall-mirror")


def scene_text(shape: str, dx: float, speed: float, scheme: str, end_time: float) -> str:
    """The XML scene: two bodies of edge/diameter 3 mm along z, nearest particles 2 dx apart
    (`wall`: one body, nearest particles dx from the wall at z = 0, so 2 dx from their images)."""
    size = 3.0e-3
    # lattice points at +-(k + 1/2) dx about each centre: a centre 1.5 mm + 1.5 dx off z = 0
    # puts the nearest particle layers at z = +-dx
    offset = 0.5 * size + 0.5 * dx
    primitive = '<box center="{x} 0 {z} m" size="{s} {s} {s} m"/>'
    if shape == "sphere":
        primitive = '<sphere center="{x} 0 {z} m" radius="{r} m"/>'
    shift = size / 3.0 if shape == "oblique" else 0.0
    slide = 0.5 * speed if shape == "oblique" else 0.0
    bodies, boundary = [], ""
    sides = (("lower", -1.0), ("upper", 1.0))
    if shape in ("wall", "wall-mirror"):
        sides = (("upper", 1.0),)
        rule = ' rule="mirror"' if shape == "wall-mirror" else ""
        boundary = f'<boundary type="wall" point="0 0 0" normal="0 0 1"{rule}/>'
    for name, sign in sides:
        geometry = primitive.format(x=sign * shift, z=sign * offset, s=size, r=0.5 * size)
        bodies.append(f'<body name="{name}" material="steel" dx="{dx} m" '
                      f'velocity="{-sign * slide} 0 {-sign * speed} m/s">{geometry}</body>')
    return (f'<scene name="elastic_{shape}"><solver scheme="{scheme}" end_time="{end_time} s" '
            f'precision="f64"/>{STEEL}{"".join(bodies)}{boundary}'
            f'<output dir="out/elastic"/></scene>')


def body_velocity(state, body):
    mask = state["body"] == body
    m = state["mass"][mask]
    return (m[:, None] * state["velocity"][mask]).sum(axis=0) / m.sum()


def kinetic(state):
    return 0.5 * float((state["mass"] * (state["velocity"] ** 2).sum(axis=1)).sum())


def total_energy(state):
    return kinetic(state) + float((state["mass"] * state["internal_energy"]).sum())


def closest_approach(state):
    """Smallest distance between particles of the two bodies (brute force on the facing layers);
    of one body, twice its lowest particle's height (the distance to its wall image)."""
    z = state["position"][:, 2]
    if state["body"].max() == 0:
        return float(2.0 * z.min())
    a = state["position"][(state["body"] == 0) & (z > z[state["body"] == 0].max() - 1.0e-3)]
    b = state["position"][(state["body"] == 1) & (z < z[state["body"] == 1].min() + 1.0e-3)]
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    return float(d.min())


def run(shape, dx, speed, scheme, end_time, samples, overrides, history=None):
    """One collision: its row (below); with `history` a list, (t, KE/KE0, normal relative speed,
    closest approach / dx) at each sample is appended to it."""
    text = scene_text(shape, dx, speed, scheme, end_time)
    sim = Simulation(load_scene_string(text, overrides=overrides), arch="cpu")
    state = sim.read_state()
    ke0, e_total0 = kinetic(state), total_energy(state)
    two = state["body"].max() > 0
    normal_speed = (lambda st: body_velocity(st, 1)[2] - body_velocity(st, 0)[2]) if two else \
        (lambda st: body_velocity(st, 0)[2])
    momentum0 = (state["mass"][:, None] * state["velocity"]).sum(axis=0)
    approach0 = normal_speed(state)
    ke_max, e_min, closest = ke0, 0.0, closest_approach(state)
    for t in np.linspace(end_time / samples, end_time, samples):
        sim.advance_to(t)
        state = sim.read_state()
        ke_max = max(ke_max, kinetic(state))
        e_min = min(e_min, float(state["internal_energy"].min()))
        closest = min(closest, closest_approach(state))
        if history is not None:
            history.append((float(t), kinetic(state) / ke0, float(normal_speed(state)),
                            closest_approach(state) / dx))
    separation = normal_speed(state)
    momentum = (state["mass"][:, None] * state["velocity"]).sum(axis=0)
    scale = float((state["mass"] * speed).sum())
    return {"shape": shape, "scheme": scheme, "dx": dx, "particles": int(len(state["mass"])),
            "momentum_error": float(np.abs(momentum - momentum0).max() / scale) if two else None,
            "restitution": float(-separation / approach0), "kinetic_kept": kinetic(state) / ke0,
            "kinetic_max": ke_max / ke0, "e_min_over_v2": e_min / speed ** 2,
            "energy_error": (total_energy(state) - e_total0) / e_total0,
            "closest_over_dx": closest / dx, "steps": sim.step_count}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--shape", choices=SHAPES, default="cube")
    parser.add_argument("--dx", default="0.3 mm")
    parser.add_argument("--speed", default="10 m/s", help="each body's speed")
    parser.add_argument("--end-time", default="20 us")
    parser.add_argument("--samples", type=int, default=40)
    parser.add_argument("--schemes", nargs="+", default=["classic", "riemann", "viscosity", "hybrid"])
    parser.add_argument("--set", action="append", default=[], metavar="NAME.ATTRIBUTE=VALUE")
    parser.add_argument("--json", action="store_true", help="one JSON object per line")
    parser.add_argument("--history", action="store_true",
                        help="also print KE/KE0, the relative normal speed and the closest "
                             "approach at each sample")
    args = parser.parse_args(argv)
    dx = parse_quantity(args.dx, "length")
    speed = parse_quantity(args.speed, "velocity")
    end = parse_quantity(args.end_time, "time")
    for scheme in args.schemes:
        history = [] if args.history else None
        row = run(args.shape, dx, speed, scheme, end, args.samples, args.set, history)
        for t, ke, relative, gap in history or ():
            print(f"  {scheme:9s} t {t * 1e6:7.2f} us  KE/KE0 {ke:.3f}  relative speed "
                  f"{relative:7.2f} m/s  closest {gap:.2f} dx", flush=True)
        if args.json:
            print(json.dumps(row), flush=True)
        else:
            print(f"{row['shape']:6s} {scheme:9s} dx {dx * 1e3:.3f} mm  n {row['particles']:6d}  "
                  f"restitution {row['restitution']:.3f}  KE kept {row['kinetic_kept']:.3f}  "
                  f"KE max {row['kinetic_max']:.4f}  min e/v0^2 {row['e_min_over_v2']:.2e}  "
                  f"dE/E0 {row['energy_error']:.1e}  closest {row['closest_over_dx']:.2f} dx",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
