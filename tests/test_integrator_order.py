"""Temporal order of accuracy on a smooth elastic problem: a standing longitudinal wave in a
column confined by symmetry planes on all six sides. With the particles fixed, halving Δt must
divide the error at a fixed time by ~4 for the default predictor-corrector (second order) and by
~2 for the seed's scheme (first order); the reference is the same run at Δt/16."""
import numpy as np
import pytest

from taichi_sph.scene.description import Body, Boundary
from taichi_sph.solver.simulation import Simulation

from conftest import box_lattice, elastic_material, scene

DX = 1.0e-3
CELLS = (3, 3, 32)


def _run(integrator, dt, end_time):
    m = elastic_material(density=7850.0, bulk=160e9, shear=80e9)
    size = np.array(CELLS) * DX
    x = box_lattice(size / 2, size, DX)
    u = np.zeros_like(x)
    u[:, 2] = 2.0 * np.sin(2 * np.pi * x[:, 2] / size[2])
    planes = [Boundary("symmetry", (0, 0, 0), (1, 0, 0)), Boundary("symmetry", (0, 0, 0), (0, 1, 0)),
              Boundary("symmetry", (0, 0, 0), (0, 0, 1)),
              Boundary("symmetry", (size[0], 0, 0), (-1, 0, 0)),
              Boundary("symmetry", (0, size[1], 0), (0, -1, 0)),
              Boundary("symmetry", (0, 0, size[2]), (0, 0, -1))]
    body = Body("column", m.name, x, DX, velocities=u)
    sim = Simulation(scene([body], [m], planes, scheme="classic", integrator=integrator,
                           fixed_dt=dt))
    steps = int(round(end_time / dt))
    for _ in range(steps):
        sim.step()
    state = sim.read_state()
    return np.concatenate([state["velocity"][:, 2], state["density"] / 7850.0 * 100.0])


@pytest.mark.parametrize("integrator, order", [("predictor-corrector", 2), ("euler", 1)])
def test_convergence_order(integrator, order):
    dt = 4.0e-8  # about half the CFL step
    end_time = 24 * dt
    reference = _run(integrator, dt / 16, end_time)
    errors = [np.abs(_run(integrator, dt / 2**k, end_time) - reference).max() for k in range(3)]
    observed = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(observed - order) < 0.3), (errors, observed)
