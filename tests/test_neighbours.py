"""Neighbour search against brute force.

The production pair loop's density rate, dρ_i/dt = Σ_k m_k (u_i - u_k)·∇_i W_ik with random
velocities, equals a brute-force NumPy sum over all pairs within 2 h_ik only if every pair is found
exactly once; the neighbour counts are compared too. Cases: two bodies of different spacing on a
jittered lattice, mirror images of a symmetry plane, and a grid forced to grow its cells by a far
outlier particle.
"""
import numpy as np
import pytest

from taichi_sph.scene.description import Body, Boundary
from taichi_sph.solver import neighbours
from taichi_sph.solver.kernel import kernel_derivative_np
from taichi_sph.solver.simulation import Simulation

from conftest import box_lattice, elastic_material, scene


def _brute_force(x, u, m, h, images=()):
    """Counts and classic density rates over all pairs (and mirror images (M, t))."""
    counts = np.zeros(len(x), dtype=int)
    rates = np.zeros(len(x))
    transforms = [(np.eye(3), np.zeros(3), True)] + [(M, t, False) for M, t in images]
    for M, t, real in transforms:
        xk = x @ M.T + t
        uk = u @ M.T
        d = x[:, None, :] - xk[None, :, :]          # x_i - x_k
        r = np.linalg.norm(d, axis=2)
        hik = 0.5 * (h[:, None] + h[None, :])
        inside = (r < 2 * hik) & (r > 0)
        if real:
            np.fill_diagonal(inside, False)
        with np.errstate(invalid="ignore", divide="ignore"):
            grad = kernel_derivative_np(r, hik)[..., None] * d / r[..., None]
        grad[~inside] = 0.0
        rel = u[:, None, :] - uk[None, :, :]
        rates += np.einsum("k,ikc,ikc->i", m, rel, grad)
        counts += inside.sum(axis=1)
    return counts, rates


def _jittered_two_bodies(rng):
    a = box_lattice([0, 0, 0], [0.1, 0.08, 0.06], 0.01)
    b = box_lattice([0.02, 0.0, 0.055], [0.05, 0.05, 0.05], 0.007)
    a += rng.uniform(-0.2, 0.2, a.shape) * 0.01
    b += rng.uniform(-0.2, 0.2, b.shape) * 0.007
    return a, b


def _check(sim, images=()):
    state = sim.read_state()
    counts, rates = _brute_force(state["position"], state["velocity"], state["mass"],
                                 state["smoothing_length"], images)
    assert np.array_equal(state["neighbour_count"], counts)
    assert np.allclose(state["density_rate"], rates, rtol=1e-10, atol=1e-9 * np.abs(rates).max())


def test_two_bodies_on_a_jittered_lattice():
    rng = np.random.default_rng(1)
    a, b = _jittered_two_bodies(rng)
    m = elastic_material()
    bodies = [Body("a", m.name, a, 0.01, velocities=rng.normal(size=a.shape)),
              Body("b", m.name, b, 0.007, velocities=rng.normal(size=b.shape))]
    # welded: every pair an ordinary one, so the density rate is the plain continuity sum (a
    # contact pair's is gated, theory.md §6.2; tests/test_pair_loop_paths.py checks that)
    _check(Simulation(scene(bodies, [m], scheme="classic", contact="welded")))


def test_mirror_images_of_perpendicular_symmetry_planes():
    rng = np.random.default_rng(2)
    x = box_lattice([0.05, 0.04, 0.0], [0.1, 0.08, 0.06], 0.01)
    x += rng.uniform(-0.2, 0.2, x.shape) * 0.01
    x[:, :2] = np.abs(x[:, :2])  # stay on the kept side of both planes
    m = elastic_material()
    bodies = [Body("a", m.name, x, 0.01, velocities=rng.normal(size=x.shape))]
    planes = [Boundary("symmetry", (0, 0, 0), (1, 0, 0)), Boundary("symmetry", (0, 0, 0), (0, 1, 0))]
    mx = np.diag([-1.0, 1, 1])
    my = np.diag([1.0, -1, 1])
    images = [(mx, np.zeros(3)), (my, np.zeros(3)), (mx @ my, np.zeros(3))]
    _check(Simulation(scene(bodies, [m], planes, scheme="classic")), images)


def test_far_outlier_makes_cells_grow_without_losing_pairs():
    rng = np.random.default_rng(3)
    x = box_lattice([0, 0, 0], [0.08, 0.08, 0.08], 0.01)
    x = np.vstack([x, [[50.0, 40.0, 30.0]]])  # the grid would need ~1e13 cells of 2h
    m = elastic_material()
    bodies = [Body("a", m.name, x, 0.01, velocities=rng.normal(size=x.shape))]
    sim = Simulation(scene(bodies, [m], scheme="classic"), check_neighbours=False)
    edge = sim.grid.grid_real.to_numpy()[neighbours.GR_EDGE]
    assert edge > 2 * sim.max_smoothing_length  # the cells grew
    assert int(sim.grid.grid_int.to_numpy()[neighbours.GI_CELLS]) <= sim.grid.capacity
    _check(sim)


def test_particle_without_neighbours_at_start_is_an_input_error():
    from taichi_sph.errors import InputError
    m = elastic_material()
    x = np.vstack([box_lattice([0, 0, 0], [0.04, 0.04, 0.04], 0.01), [[1.0, 1.0, 1.0]]])
    with pytest.raises(InputError, match="no neighbour"):
        Simulation(scene([Body("a", m.name, x, 0.01)], [m]))
