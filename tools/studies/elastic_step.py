"""How much energy each scheme loses on an elastic step wave (theory.md §5.5): the 1D study.

A column of elastic steel in uniaxial strain (3 x 3 particles across between four symmetry
planes, as validation/elastic_plastic_wave) of 2 N particles along z, one body, its two halves
moving towards each other at +-v: a compression step starts at the middle, runs to the free
ends, comes back as release and, at t = 2 L / C_l (L = N dx, C_l = sqrt((K + 4 mu/3)/rho)),
leaves the halves moving apart at -+v with all the energy kinetic again. What a scheme keeps of
the mechanical energy (kinetic + elastic, sum V (p^2 / 2K + S:S / 4 mu) + 1/2 m u^2) at that time,
per particle the step crossed (2 N), is its dissipation on an elastic wave. The same problem in
1D finite volumes (linear acoustics, the exact acoustic Riemann solver as theory.md §5.2) gives
the reference a Godunov scheme loses: first order (piecewise constant) and second order (minmod
slopes of u and sigma, Heun's predictor-corrector), on N cells a half, at the SPH run's CFL.

    python tools/studies/elastic_step.py [--cells 10 20 40] [--schemes classic riemann viscosity hybrid]
                                 [--set solver.reconstruction=none]

The run's table: scheme (or FV order), N, energy kept at 2 L / C_l, loss per particle crossed.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

RHO, BULK, SHEAR = 7850.0, 160.0e9, 80.0e9
SPEED = 10.0                       # each half's speed [m/s]
DX = 0.5e-3
WIDTH = 3


def _c_l():
    return np.sqrt((BULK + 4.0 * SHEAR / 3.0) / RHO)


def sph_column(cells: int, scheme: str, overrides=()):
    """(energy kept at 2 L / C_l, time) of the SPH column with `cells` particles a half."""
    from taichi_sph.scene.description import Body, Boundary, Material, SceneDescription, SolverSettings
    from taichi_sph.solver.simulation import Simulation
    i = (np.arange(WIDTH) + 0.5) * DX
    k = (np.arange(2 * cells) + 0.5 - cells) * DX
    x, y, z = np.meshgrid(i, i, k, indexing="ij")
    points = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    velocities = np.zeros_like(points)
    velocities[:, 2] = np.where(points[:, 2] < 0.0, SPEED, -SPEED)
    material = Material(name="steel", density=RHO, bulk_modulus=BULK, murnaghan_n=1.0,
                        shear_modulus=SHEAR, strength="von-mises", yield_stress=1.0e11)
    width = WIDTH * DX
    planes = [Boundary("symmetry", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
              Boundary("symmetry", (width, 0.0, 0.0), (-1.0, 0.0, 0.0)),
              Boundary("symmetry", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
              Boundary("symmetry", (0.0, width, 0.0), (0.0, -1.0, 0.0))]
    end = 2.0 * cells * DX / _c_l()
    settings = dict(scheme=scheme, precision="f64", end_time=end)
    settings.update(_solver_options(overrides))
    scene = SceneDescription(name="elastic_step", solver=SolverSettings(**settings),
                             materials={"steel": material},
                             bodies=[Body("column", "steel", points, DX, velocities=velocities)],
                             boundaries=planes)
    sim = Simulation(scene, arch="cpu")
    e0 = _mechanical(sim.read_state())
    sim.advance_to(end)
    return _mechanical(sim.read_state()) / e0, sim.time


def _solver_options(overrides) -> dict:
    """'solver.NAME=VALUE' strings as SolverSettings fields (numbers where they parse)."""
    options = {}
    for item in overrides:
        name, _, value = item.partition("=")
        if not name.startswith("solver.") or not value:
            raise SystemExit(f"tools/studies/elastic_step.py: --set expects solver.NAME=VALUE, got {item!r}")
        try:
            options[name[len("solver."):]] = float(value)
        except ValueError:
            options[name[len("solver."):]] = value
    return options


def _mechanical(state):
    m, rho = state["mass"], state["density"]
    s = state["deviatoric_stress"]
    ss = (s[:, :3] ** 2).sum(axis=1) + 2.0 * (s[:, 3:] ** 2).sum(axis=1)
    elastic = (m / rho) * (state["pressure"] ** 2 / (2.0 * BULK) + ss / (4.0 * SHEAR))
    return float((0.5 * m * (state["velocity"] ** 2).sum(axis=1) + elastic).sum())


def _minmod(a, b):
    return np.where(a * b > 0.0, np.sign(a) * np.minimum(np.abs(a), np.abs(b)), 0.0)


def fv_column(cells: int, order: int, cfl: float = 0.39):
    """Energy kept at 2 L / C_l by a 1D Godunov scheme for linear acoustics (u, sigma), the
    acoustic Riemann solver of theory.md §5.2 at every face, free ends (sigma = 0 outside)."""
    c = _c_l()
    z = RHO * c
    u = np.where(np.arange(2 * cells) < cells, SPEED, -SPEED).astype(float)
    sigma = np.zeros(2 * cells)
    dt = cfl * DX / c
    end = 2.0 * cells * DX / c
    steps = int(np.ceil(end / dt))
    dt = end / steps

    def energy(u, sigma):
        return float((0.5 * RHO * u ** 2 + sigma ** 2 / (2.0 * z * c)).sum() * DX)

    def rates(u, sigma):
        # ghost cells of a free end: mirror velocity, opposite stress (sigma* = 0 at the face)
        ug = np.concatenate([[u[0]], u, [u[-1]]])
        sg = np.concatenate([[-sigma[0]], sigma, [-sigma[-1]]])
        if order == 2:
            du = _minmod(ug[1:-1] - ug[:-2], ug[2:] - ug[1:-1])
            ds = _minmod(sg[1:-1] - sg[:-2], sg[2:] - sg[1:-1])
            du = np.concatenate([[0.0], du, [0.0]])
            ds = np.concatenate([[0.0], ds, [0.0]])
        else:
            du = ds = np.zeros_like(ug)
        u_l, s_l = ug[:-1] + 0.5 * du[:-1], sg[:-1] + 0.5 * ds[:-1]
        u_r, s_r = ug[1:] - 0.5 * du[1:], sg[1:] - 0.5 * ds[1:]
        u_star = 0.5 * (u_l + u_r) + (s_r - s_l) / (2.0 * z)
        s_star = 0.5 * (s_l + s_r) + 0.5 * z * (u_r - u_l)
        # rho du/dt = d sigma/dz, d sigma/dt = rho c^2 du/dz (uniaxial strain, tension > 0)
        return ((s_star[1:] - s_star[:-1]) / (RHO * DX),
                z * c * (u_star[1:] - u_star[:-1]) / DX)

    e0 = energy(u, sigma)
    for _ in range(steps):
        a_u, a_s = rates(u, sigma)
        if order == 1:
            u, sigma = u + dt * a_u, sigma + dt * a_s
        else:
            u1, s1 = u + dt * a_u, sigma + dt * a_s
            b_u, b_s = rates(u1, s1)
            u, sigma = u + 0.5 * dt * (a_u + b_u), sigma + 0.5 * dt * (a_s + b_s)
    return energy(u, sigma) / e0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cells", nargs="+", type=int, default=[10, 20, 40],
                        help="particles (cells) a half")
    parser.add_argument("--schemes", nargs="+", default=["classic", "riemann", "viscosity", "hybrid"])
    parser.add_argument("--set", action="append", default=[], metavar="solver.ATTRIBUTE=VALUE")
    args = parser.parse_args(argv)
    print("| method | N | energy kept at 2L/C_l | loss per particle crossed |")
    print("|---|---|---|---|")
    for cells in args.cells:
        for order in (1, 2):
            kept = fv_column(cells, order)
            print(f"| FV Godunov, order {order} | {cells} | {kept:.4f} | {(1 - kept) / (2 * cells):.2e} |",
                  flush=True)
        for scheme in args.schemes:
            kept, _ = sph_column(cells, scheme, args.set)
            print(f"| SPH {scheme} | {cells} | {kept:.4f} | {(1 - kept) / (2 * cells):.2e} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
