"""Monaghan-Gray artificial stress (Gray, Monaghan & Swift 2001, eqs. 24-29): the per-particle
tensor R against a NumPy reference in the principal frame of sigma, and the conservation laws
with it switched on (its pair term (R_i + R_k) f^n grad W is antisymmetric, so total momentum
is conserved to round-off; the energy term keeps sum m (u^2/2 + e) within 1%); in compression,
where R = 0, a run with it equals the run without it."""
import numpy as np
import taichi as ti

from taichi_sph.solver import runtime
from taichi_sph.scene.description import Body
from taichi_sph.solver.linalg import symmetric_eigen
from taichi_sph.solver.simulation import Simulation

from conftest import box_lattice, elastic_material, scene

EPSILON = 0.3


def expanding_block(rate=200.0, **solver):
    """An elastic block whose velocity field u = rate (x - c) puts it in tension."""
    dx = 0.01
    m = elastic_material()
    points = box_lattice([0, 0, 0], np.array([8, 8, 8]) * dx, dx)
    body = Body("block", m.name, points, dx, velocities=rate * points)
    solver.setdefault("artificial_stress", True)
    solver.setdefault("artificial_stress_epsilon", EPSILON)
    return scene([body], [m], **solver)


def reference_tensor(pressure, deviatoric, density, epsilon):
    """R = Q diag(R'_aa) Q^T, R'_aa = -epsilon sigma'_aa / rho^2 for sigma'_aa > 0, else 0."""
    result = np.zeros((len(pressure), 3, 3))
    for i, (p, s, rho) in enumerate(zip(pressure, deviatoric, density)):
        sigma = np.array([[s[0], s[3], s[5]], [s[3], s[1], s[4]], [s[5], s[4], s[2]]]) - p * np.eye(3)
        values, vectors = np.linalg.eigh(sigma)
        principal = np.diag(np.where(values > 0, -epsilon * values / rho ** 2, 0.0))
        result[i] = vectors @ principal @ vectors.T
    return result


def test_artificial_stress_tensor_in_the_principal_frame():
    sim = Simulation(expanding_block())
    state = sim.read_state()
    rng = np.random.default_rng(7)
    n = sim.n
    # a mix of tension and compression: densities either side of rho0, random deviators
    density = 1000.0 * (1.0 + rng.uniform(-2e-3, 2e-3, n))
    deviatoric = rng.uniform(-2e6, 2e6, (n, 6))
    deviatoric[:, 2] = -deviatoric[:, 0] - deviatoric[:, 1]  # traceless
    sim.write_state({"density": density, "deviatoric_stress": deviatoric})
    sim.refresh()  # EOS -> pressure, then the pair inputs (R) and the rates
    slots = sim.read_state(order_by_id=False)
    tensor = sim.state.artificial_stress.to_numpy()
    expected = reference_tensor(slots["pressure"], slots["deviatoric_stress"], slots["density"],
                                EPSILON)
    got = np.stack([tensor[:, 0], tensor[:, 3], tensor[:, 5], tensor[:, 3], tensor[:, 1],
                    tensor[:, 4], tensor[:, 5], tensor[:, 4], tensor[:, 2]], axis=1).reshape(-1, 3, 3)
    scale = np.abs(expected).max()
    assert scale > 0  # some particles are in tension
    assert np.abs(got - expected).max() < 1e-9 * scale
    assert np.any(np.all(np.abs(expected) < 1e-30, axis=(1, 2)))  # all-compressive ones give 0
    del state


def test_conservation_with_artificial_stress_in_tension():
    sim = Simulation(expanding_block())
    before = sim.diagnostics()
    largest = []
    sim.advance_to(2e-4, callback=lambda s: largest.append(np.abs(s.state.artificial_stress.to_numpy()).max()))
    after = sim.diagnostics()
    assert max(largest) > 0  # the artificial stress acted (the block rings: ~2.6 wave transits)
    mass = sim.read_state()["mass"].sum()
    assert np.all(np.abs(np.subtract(after["momentum"], before["momentum"])) < 1e-12 * mass * 8.0)
    assert abs(after["energy"] - before["energy"]) < 0.01 * before["energy"]


def largest_principal_stress(sim):
    """max over particles of the largest eigenvalue of sigma = -p I + S (tension positive)."""
    state = sim.read_state(order_by_id=False)
    s, p = state["deviatoric_stress"], state["pressure"]
    sigma = np.stack([s[:, 0] - p, s[:, 3], s[:, 5], s[:, 3], s[:, 1] - p, s[:, 4],
                      s[:, 5], s[:, 4], s[:, 2] - p], axis=1).reshape(-1, 3, 3)
    return np.linalg.eigvalsh(sigma).max()


COMPRESSION_TIME = 2e-5  # 7 steps; the release from the free faces brings tension after ~50 us


def test_artificial_stress_changes_nothing_in_compression():
    """R is zero where every principal stress is compressive (Gray, Monaghan & Swift 2001,
    eq. 29), so a block squeezed by u = -rate (x - c) runs exactly as without artificial stress:
    the same scene with it off and on gives the same state to round-off (f64, fast-math
    reordering only), while the run without it stays in compression at every step."""
    runs = {}
    for switched_on in (False, True):
        sim = Simulation(expanding_block(rate=-200.0, artificial_stress=switched_on))
        tension, largest_r = [], []

        def watch(s):
            tension.append(largest_principal_stress(s))
            if switched_on:
                largest_r.append(np.abs(s.state.artificial_stress.to_numpy()).max())
        sim.advance_to(COMPRESSION_TIME, callback=watch)
        runs[switched_on] = (sim.read_state(), tension, largest_r, sim.time)
    without, tension, _, time_off = runs[False]
    with_r, _, largest_r, time_on = runs[True]
    assert len(tension) >= 5 and max(tension) < 0.0   # the scene is compressive throughout
    assert time_on == time_off
    for name, reference in without.items():
        scale = max(np.abs(reference).max(), 1e-300)
        assert np.abs(with_r[name] - reference).max() <= 1e-12 * scale, name
    assert max(largest_r) == 0.0


@ti.kernel
def _eigen(matrices: ti.types.ndarray(ndim=3), values: ti.types.ndarray(ndim=2),
           vectors: ti.types.ndarray(ndim=3)):
    for c in range(matrices.shape[0]):
        a = ti.Matrix([[matrices[c, i, j] for j in ti.static(range(3))] for i in ti.static(range(3))])
        w, q = symmetric_eigen(a)
        for i in ti.static(range(3)):
            values[c, i] = w[i]
            for j in ti.static(range(3)):
                vectors[c, i, j] = q[i, j]


def test_principal_frame_of_repeated_and_distinct_eigenvalues():
    """a = Q diag(w) Q^T with Q orthogonal, for hydrostatic, uniaxial (two equal eigenvalues),
    nearly repeated and random symmetric matrices (ti.sym_eig fails the repeated ones)."""
    runtime.init("cpu", "f64")
    rng = np.random.default_rng(11)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    cases = [np.eye(3) * 5e4, np.diag([1.0, 1.0, 2.0]) * 5e4,
             rotation @ np.diag([-3.0, 1.0, 1.0]) @ rotation.T,
             np.eye(3) * 5e4 + 1e-6 * rng.normal(size=(3, 3)), np.zeros((3, 3))]
    cases += [rng.normal(size=(3, 3)) for _ in range(20)]
    matrices = np.array([(m + m.T) / 2 for m in cases])
    arrays = [runtime.ndarray(ti.f64, matrices.shape), runtime.ndarray(ti.f64, (len(cases), 3)),
              runtime.ndarray(ti.f64, matrices.shape)]
    arrays[0].from_numpy(matrices)
    _eigen(*arrays)
    values, vectors = arrays[1].to_numpy(), arrays[2].to_numpy()
    for a, w, q in zip(matrices, values, vectors):
        scale = max(np.abs(a).max(), 1e-300)
        assert np.abs(q @ np.diag(w) @ q.T - a).max() <= 1e-12 * scale
        assert np.abs(q.T @ q - np.eye(3)).max() < 1e-12
        assert np.allclose(np.sort(w), np.linalg.eigvalsh(a), atol=1e-12 * scale)
