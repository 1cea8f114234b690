"""The linear (MUSCL-type) reconstruction of the Riemann contact's velocities (theory.md §5.5):
the limiter's properties on random pairs, and, on a lattice in a linear velocity field with no
stress, the analytic result that no heat is produced (sigma : eps_dot = 0), which the first-order
contact violates."""
import numpy as np
import pytest
import taichi as ti

from taichi_sph.solver import runtime
from taichi_sph.scene.description import Body
from taichi_sph.solver.riemann import reconstructed_velocities
from taichi_sph.solver.simulation import Simulation

from conftest import box_lattice, elastic_material, scene


@ti.kernel
def _reconstruct(dx: ti.types.ndarray(ndim=1), u_i: ti.types.ndarray(ndim=1),
                 grad_i: ti.types.ndarray(ndim=1), u_k: ti.types.ndarray(ndim=1),
                 grad_k: ti.types.ndarray(ndim=1), left: ti.types.ndarray(ndim=1),
                 right: ti.types.ndarray(ndim=1)):
    for c in range(dx.shape[0]):
        u_left, u_right = reconstructed_velocities(dx[c], u_i[c], grad_i[c], u_k[c], grad_k[c])
        left[c] = u_left
        right[c] = u_right


def _run(dx, u_i, grad_i, u_k, grad_k):
    runtime.init("cpu", "f64")
    vec, mat = ti.types.vector(3, ti.f64), ti.types.matrix(3, 3, ti.f64)
    arrays = []
    for values, kind in ((dx, vec), (u_i, vec), (grad_i, mat), (u_k, vec), (grad_k, mat)):
        a = runtime.ndarray(kind, len(dx))
        a.from_numpy(np.asarray(values, dtype=np.float64))
        arrays.append(a)
    left, right = runtime.ndarray(vec, len(dx)), runtime.ndarray(vec, len(dx))
    _reconstruct(*arrays, left, right)
    return left.to_numpy(), right.to_numpy()


def _random_pairs(rng, n=200):
    dx = rng.normal(size=(n, 3)) * 1e-3
    return (dx, rng.normal(size=(n, 3)) * 100, rng.normal(size=(n, 3, 3)) * 1e5,
            rng.normal(size=(n, 3)) * 100, rng.normal(size=(n, 3, 3)) * 1e5)


def test_linear_field_reconstructs_to_one_state():
    """u = L x with the exact L on both sides: u_L = u_R = the midpoint value."""
    rng = np.random.default_rng(1)
    n = 50
    grad = rng.normal(size=(n, 3, 3)) * 1e5
    x_i, dx = rng.normal(size=(n, 3)) * 1e-2, rng.normal(size=(n, 3)) * 1e-3
    u_i = np.einsum("nab,nb->na", grad, x_i)
    u_k = np.einsum("nab,nb->na", grad, x_i + dx)
    left, right = _run(dx, u_i, grad, u_k, grad)
    midpoint = np.einsum("nab,nb->na", grad, x_i + 0.5 * dx)
    assert np.allclose(left, midpoint, rtol=1e-12, atol=1e-9)
    assert np.allclose(right, midpoint, rtol=1e-12, atol=1e-9)


def test_reconstructed_jump_never_grows_or_reverses():
    """Limiter: 0 <= (u_R - u_L) . d <= d . d for the jump d = u_k - u_i, whatever the slopes."""
    rng = np.random.default_rng(2)
    dx, u_i, grad_i, u_k, grad_k = _random_pairs(rng)
    left, right = _run(dx, u_i, grad_i, u_k, grad_k)
    jump = u_k - u_i
    along = np.einsum("na,na->n", right - left, jump)
    assert np.all(along >= -1e-9)
    assert np.all(along <= np.einsum("na,na->n", jump, jump) * (1 + 1e-12))
    assert np.mean(along < 0.999 * np.einsum("na,na->n", jump, jump)) > 0.5   # it does act


def test_swapping_the_pair_swaps_left_and_right():
    """Seen from k, the pair's left state is i's right one: the pair terms stay antisymmetric."""
    rng = np.random.default_rng(3)
    dx, u_i, grad_i, u_k, grad_k = _random_pairs(rng)
    left, right = _run(dx, u_i, grad_i, u_k, grad_k)
    left_k, right_k = _run(-dx, u_k, grad_k, u_i, grad_i)
    assert np.allclose(left_k, right, rtol=1e-12, atol=1e-9)
    assert np.allclose(right_k, left, rtol=1e-12, atol=1e-9)


def _heating_in_shear_flow(reconstruction):
    """Interior particles' d e/dt / (mu_eff eps_dot^2 scale) in the isochoric linear field
    u = (g y, g x, 0) (pure shear, no stress, rho = rho0): analytically 0 (theory.md §2.1,
    de/dt = sigma : eps_dot / rho). Returns (mean interior |de/dt|, kinetic scale g^2 dx^2)."""
    dx, rate = 1.0e-3, 1.0e4
    material = elastic_material(density=7850.0, bulk=160e9, shear=80e9)
    body = Body("block", material.name, box_lattice([0, 0, 0], [12 * dx] * 3, dx), dx)
    sim = Simulation(scene([body], [material], scheme="riemann", reconstruction=reconstruction))
    position = sim.state.position.to_numpy()
    velocity = np.stack([rate * position[:, 1], rate * position[:, 0], 0 * position[:, 0]], axis=1)
    sim._write_arrays({"velocity": velocity})
    sim.evaluate_rates()        # the first evaluation stores L; the second reconstructs with it
    sim.evaluate_rates()
    state = sim.read_state(order_by_id=False)
    inside = np.all(np.abs(state["position"]) < 3.5 * dx, axis=1)
    assert inside.sum() >= 216
    return np.mean(np.abs(state["internal_energy_rate"][inside])), (rate * dx) ** 2 * rate


def test_no_heating_in_a_linear_velocity_field():
    """With the reconstruction the contact adds (almost) no dissipation to a smooth flow; the
    first-order contact heats it at a rate of order Z |du|^2 / (rho^2 h), the over-stiffness of
    theory.md §5.5. The residual comes from the SPH gradient of the lattice (about 1 %
    off the exact L at h = 1.3 dx), which the limiter turns into a small remaining jump."""
    first_order, scale = _heating_in_shear_flow("none")
    linear, _ = _heating_in_shear_flow("linear")
    assert first_order > 10.0 * scale          # the dissipation is really there without it
    assert linear < 0.02 * first_order


def test_an_unknown_reconstruction_is_refused():
    material = elastic_material()
    body = Body("block", material.name, box_lattice([0, 0, 0], [4e-3] * 3, 1e-3), 1e-3)
    from taichi_sph.errors import InputError
    with pytest.raises(InputError, match="reconstruction: expected one of linear, linear-stress, none, got 'cubic'"):
        Simulation(scene([body], [material], reconstruction="cubic"))


@pytest.mark.parametrize("reconstruction", ["linear", "linear-stress"])
def test_the_slopes_are_the_gradients_of_a_linear_field(reconstruction):
    """The stored slopes (solver/slopes.py) of interior particles in u = G x and a stress with
    S_xy linear in x: rows 0-2 the velocity gradient G, rows 3-8 the stress gradient (theory.md
    §5.5) under linear-stress, absent under linear (velocities only): within 4 % (the lattice's SPH
    gradient, Sum V_k (x_k - x_i) (x) grad W, is about 3 % off the identity at h = 1.3 dx)."""
    dx = 0.01
    material = elastic_material(bulk=1e9, shear=5e8)
    body = Body("block", material.name, box_lattice([0, 0, 0], [10 * dx] * 3, dx), dx)
    sim = Simulation(scene([body], [material], scheme="riemann", reconstruction=reconstruction))
    state = sim.read_state()
    x = state["position"]
    g = np.array([[1.0, 2.0, 0.0], [0.0, -1.0, 3.0], [0.5, 0.0, 1.0]]) * 10.0
    stress = np.zeros((len(x), 6))
    stress[:, 3] = 1.0e8 * x[:, 0]                         # dS_xy/dx = 1e8 Pa/m
    sim.write_state({"velocity": x @ g.T, "deviatoric_stress": stress})
    sim.refresh()
    sim.refresh()
    slopes = sim.read_state()["slopes"]
    inner = np.all(np.abs(x) < 2 * dx, axis=1)       # full kernel support: 2h = 2.6 dx inside
    assert inner.sum() == 64
    assert np.allclose(slopes[inner, :3, :], g, rtol=0.0, atol=0.04 * np.abs(g).max())
    if reconstruction == "linear":                   # L alone (state.slope_rows)
        assert slopes.shape[1:] == (3, 3)
        return
    want = np.zeros((6, 3))
    want[3, 0] = 1.0e8                                 # row 3 + 3 = sigma_xy, along x
    assert np.allclose(slopes[inner, 3:, :], want, rtol=0.0, atol=0.04e8)
