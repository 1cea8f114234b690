"""The unbatched pair loop (the one GPUs run; on a CPU when defaults.NEIGHBOURS["cpu_pair_batch"]
is 0) against the batched CPU loop and against an O(N^2) NumPy brute force.

The scene: two bodies of different spacing on jittered lattices, random velocities, densities,
and deviatoric stresses, beside a tilted symmetry plane (mirror ghosts, boundaries.py).
- For each scheme of theory.md §5 both loops must give the same rates (density rate,
  acceleration, energy rate, Jaumann stress rate, strain rate, neighbour count, and the stored
  velocity gradient where the contact reconstruction keeps it) to f64 round-off: they visit the
  same candidates in the same order (measured: ~5e-16 of each field's largest value).
- The unbatched loop's neighbour counts and classic rates (theory.md §5.1: dρ/dt, du/dt,
  de/dt) must equal a brute-force sum over every pair within 2 h_ik, ghosts included
  (ghost of k: x -> M x + t, u -> M u, sigma -> M sigma M^T, M = I - 2 n n^T, t = 2 (p.n) n);
  a pair of the two bodies is a contact (theory.md §6, solver contact="sliding",
  the default): the classic form with the normal tractions clamped to compression and the chi
  gate of the density rate. The body ids reach both loops packed with the
  failed flags (schemes.pair_inputs), so the comparison of the loops covers them too.
- The start check (a particle with no neighbour within 2h is an input error) must work on it.
"""
import numpy as np
import pytest

from taichi_sph.scene import defaults
from taichi_sph.scene.description import Body, Boundary
from taichi_sph.errors import InputError
from taichi_sph.solver.kernel import kernel_derivative_np
from taichi_sph.solver.simulation import Simulation

from conftest import box_lattice, elastic_material, scene

PLANE_POINT = np.array([0.004, 0.0, 0.0])
PLANE_NORMAL = np.array([1.0, 0.3, 0.0]) / np.linalg.norm([1.0, 0.3, 0.0])
RATES = ("density_rate", "acceleration", "internal_energy_rate", "deviatoric_stress_rate",
         "strain_rate")
# stored only where the contact reconstruction reads it (Riemann, hybrid); elsewhere L shows in
# the Jaumann rate (strain and spin, the initial S being non-zero) and the strain rate
GRADIENTS = ("slopes",)


def _bodies(rng, material):
    """Two jittered lattices on the kept side of the plane, touching (pairs across bodies)."""
    bodies = []
    for name, center, size, dx in (("a", [0.03, 0.02, 0.0], [0.06, 0.05, 0.04], 0.01),
                                   ("b", [0.03, 0.02, 0.035], [0.04, 0.035, 0.03], 0.007)):
        x = box_lattice(center, size, dx)
        x += rng.uniform(-0.2, 0.2, x.shape) * dx
        x = x[(x - PLANE_POINT) @ PLANE_NORMAL > 0.1 * dx]
        stress = rng.normal(size=(len(x), 6)) * 1e6
        stress[:, :3] -= stress[:, :3].mean(axis=1, keepdims=True)   # deviatoric: trace 0
        bodies.append(Body(name, material.name, x, dx, velocities=rng.normal(size=x.shape) * 5.0,
                           deviatoric_stress=stress))
    return bodies


def _simulation(scheme, batch, monkeypatch, seed=5, adaptive=False, contact="sliding",
                reconstruction="linear"):
    """The scene of the module docstring on the pair loop of `batch` (0: unbatched), with rates
    evaluated three times after a random density change: the last two read the velocity
    gradients of the one before (the contact reconstruction of Riemann and hybrid). `adaptive`:
    solver smoothing_length="adaptive" and densities of 0.35-1.6 rho0, so that every particle
    has its own h (0.86-1.42 h0, theory.md §2.5) and the largest outgrows the start's grid."""
    monkeypatch.setitem(defaults.NEIGHBOURS, "cpu_pair_batch", batch)
    rng = np.random.default_rng(seed)
    m = elastic_material(murnaghan_n=4.0)
    bodies = _bodies(rng, m)
    planes = [Boundary("symmetry", tuple(PLANE_POINT), tuple(PLANE_NORMAL))]
    sim = Simulation(scene(bodies, [m], planes, scheme=scheme, beta=0.37, av_alpha=1.5,
                           smoothing_length="adaptive" if adaptive else "constant",
                           contact=contact, reconstruction=reconstruction))
    assert sim.model.pair_batch[0] == batch
    state = sim.read_state()
    spread = (0.35, 1.6) if adaptive else (0.98, 1.02)
    sim.write_state({"density": state["density"] * rng.uniform(*spread, len(state["density"]))})
    sim.refresh()
    sim.refresh()
    return sim


@pytest.mark.parametrize("scheme, reconstruction", [
    ("classic", "linear"), ("riemann", "linear"), ("viscosity", "linear"), ("hybrid", "linear"),
    ("hybrid", "linear-stress")])
def test_unbatched_loop_equals_batched_loop(scheme, reconstruction, monkeypatch):
    """Both loops sum the same pairs in the same order: equal to f64 round-off, same counts
    (linear-stress: the stress gradient's rows of the slopes too, theory.md §5.5)."""
    batch = defaults.NEIGHBOURS["cpu_pair_batch"] or 128         # the CPU default, if it batches
    batched = _simulation(scheme, batch, monkeypatch, reconstruction=reconstruction).read_state()
    unbatched = _simulation(scheme, 0, monkeypatch, reconstruction=reconstruction).read_state()
    assert np.array_equal(unbatched["neighbour_count"], batched["neighbour_count"])
    assert batched["neighbour_count"].min() > 0
    for name in RATES + (GRADIENTS if scheme in ("riemann", "hybrid") else ()):
        scale = np.abs(batched[name]).max()
        assert scale > 0.0, name
        assert np.allclose(unbatched[name], batched[name], rtol=0.0, atol=1e-12 * scale), name


def _mirror():
    n = PLANE_NORMAL
    return np.eye(3) - 2.0 * np.outer(n, n), 2.0 * (PLANE_POINT @ n) * n


def _stress_matrices(state):
    s = state["deviatoric_stress"]
    sigma = np.zeros((len(s), 3, 3))
    for c, (a, b) in enumerate(((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2))):
        sigma[:, a, b] = s[:, c]
        sigma[:, b, a] = s[:, c]
    return sigma - state["pressure"][:, None, None] * np.eye(3)


def brute_force_classic(state, body):
    """Neighbour counts and theory.md §5.1 rates over all pairs within 2 h_ik (h_ik the mean;
    de_i of the default own-stress split, -m_k (u_i - u_k).(sigma_i/rho_i^2) grad W),
    real neighbours and the ghosts of the symmetry plane; pairs of different bodies (`body`:
    each particle's body) in the classic contact form of theory.md §6.2:
    A = min(sigma^R_i, 0)/rho_i^2 + min(sigma^R_k, 0)/rho_k^2, du_i = m_k A |W'| e_R,
    de_i = m_k A w |W'| / 2, d rho_i = -chi_i m_k w |W'| (w = (u_k - u_i).e_R)."""
    x, u, m, rho, h = (state[k] for k in ("position", "velocity", "mass", "density",
                                          "smoothing_length"))
    sigma = _stress_matrices(state)
    a = sigma / rho[:, None, None] ** 2
    contact = body[:, None] != body[None, :]
    n = len(x)
    counts, d_rho, d_u, d_e = np.zeros(n, int), np.zeros(n), np.zeros((n, 3)), np.zeros(n)
    mirror, shift = _mirror()
    for M, t, real in ((np.eye(3), np.zeros(3), True), (mirror, shift, False)):
        x_k, u_k = x @ M.T + t, u @ M.T
        sigma_k = np.einsum("ab,kbc,dc->kad", M, sigma, M)
        a_k = sigma_k / rho[:, None, None] ** 2
        d = x[:, None, :] - x_k[None, :, :]                     # x_i - x_k
        r = np.linalg.norm(d, axis=2)
        h_ik = 0.5 * (h[:, None] + h[None, :])
        inside = (r < 2.0 * h_ik) & (r > 0.0)
        if real:
            np.fill_diagonal(inside, False)
        with np.errstate(invalid="ignore", divide="ignore"):
            abs_dw = -kernel_derivative_np(r, h_ik)
            e = -d / r[..., None]                               # e_R, from i to k
        abs_dw[~inside] = 0.0
        e[~inside] = 0.0
        grad = abs_dw[..., None] * e                            # nabla_i W_ik = |W'| e_R
        rel = u[:, None, :] - u_k[None, :, :]
        force = np.einsum("ikab,ikb->ika", a[:, None] + a_k[None, :], grad)
        drho_pair = np.einsum("ikc,ikc->ik", rel, grad)         # (u_i - u_k).grad W = -w |W'|
        # each particle its own stress's work (the default energy_split="own-stress", §5.1)
        own = np.einsum("iab,ikb->ika", a, grad)
        e_pair = -np.einsum("ika,ika->ik", rel, own)
        # the contact pairs (revision 3)
        w = np.einsum("ikc,ikc->ik", u_k[None, :, :] - u[:, None, :], e)
        sr_i = np.einsum("ika,iab,ikb->ik", e, sigma, e)
        sr_k = np.einsum("ika,kab,ikb->ik", e, sigma_k, e)
        a_c = np.minimum(sr_i, 0.0) / rho[:, None] ** 2 + np.minimum(sr_k, 0.0) / rho[None, :] ** 2
        chi = np.where((sr_i >= 0.0) & (w > 0.0), 0.0, 1.0)
        force = np.where(contact[..., None], a_c[..., None] * grad, force)
        drho_pair = np.where(contact, -chi * w * abs_dw, drho_pair)
        e_pair = np.where(contact, 0.5 * a_c * w * abs_dw, e_pair)
        counts += inside.sum(axis=1)
        d_rho += np.einsum("k,ik->i", m, drho_pair)
        d_u += np.einsum("k,ika->ia", m, force)
        d_e += np.einsum("k,ik->i", m, e_pair)
    return counts, d_rho, d_u, d_e


@pytest.mark.parametrize("batched, adaptive", [(False, False), (False, True), (True, True)],
                         ids=["unbatched", "unbatched-adaptive-h", "batched-adaptive-h"])
def test_loop_equals_brute_force(batched, adaptive, monkeypatch):
    """Neighbour sets (counts, and the density rate with random velocities, which weighs every
    neighbour differently) and the classic acceleration and energy rate against the O(N^2)
    sum: the unbatched loop, and both loops with per-particle h (adaptive, h_ik the mean)."""
    batch = (defaults.NEIGHBOURS["cpu_pair_batch"] or 128) if batched else 0
    sim = _simulation("classic", batch, monkeypatch, adaptive=adaptive)
    state = sim.read_state()
    h = state["smoothing_length"]
    if adaptive:   # h varies per particle, and the grid was built for a larger h than at start
        assert h.max() / h.min() > 1.5
        assert sim.max_smoothing_length == h.max() > 1.3 * 1.3 * 0.01
    body = state["body"]
    assert body.min() == 0 and body.max() == 1                # contact pairs took part
    counts, d_rho, d_u, d_e = brute_force_classic(state, body)
    assert np.array_equal(state["neighbour_count"], counts)
    ghosts = counts - real_neighbour_counts(state)
    assert ghosts.max() > 0                                   # the plane's ghosts took part
    for got, want in ((state["density_rate"], d_rho), (state["acceleration"], d_u),
                      (state["internal_energy_rate"], d_e)):
        assert np.allclose(got, want, rtol=0.0, atol=1e-12 * np.abs(want).max())


def real_neighbour_counts(state):
    """Neighbours within 2 h_ik among the real particles only (no ghosts)."""
    x, h = state["position"], state["smoothing_length"]
    r = np.linalg.norm(x[:, None] - x[None, :], axis=2)
    inside = (r < h[:, None] + h[None, :]) & (r > 0.0)
    return inside.sum(axis=1)


def test_unbatched_start_check_finds_a_lonely_particle(monkeypatch):
    """A particle far from every other has no neighbour within 2h: an InputError at start,
    on the unbatched loop as on the batched one."""
    monkeypatch.setitem(defaults.NEIGHBOURS, "cpu_pair_batch", 0)
    m = elastic_material()
    x = np.vstack([box_lattice([0, 0, 0], [0.04, 0.04, 0.04], 0.01), [[1.0, 1.0, 1.0]]])
    with pytest.raises(InputError, match="1 particle"):
        Simulation(scene([Body("a", m.name, x, 0.01)], [m]))


@pytest.mark.parametrize("batched", [False, True], ids=["unbatched", "batched"])
def test_density_only_floor_is_the_classic_continuity_term(batched, monkeypatch):
    """The benchmark's floor (schemes.DENSITY_ONLY: the same loop with the continuity term
    alone) sums the classic scheme's density rate over the same neighbours (theory.md §5.1,
    the term is the same in both) and nothing else: a floor that skipped pairs or terms of the
    traversal would time less than the loop it bounds. Welded bodies: the floor has no contact
    pairs' chi gate (theory.md §6.2), which only the classic form's contact pairs apply."""
    from taichi_sph.solver.schemes import DENSITY_ONLY
    batch = (defaults.NEIGHBOURS["cpu_pair_batch"] or 128) if batched else 0
    sim = _simulation("classic", batch, monkeypatch, contact="welded")
    classic = sim.read_state()
    sim.model.scheme_id = DENSITY_ONLY
    sim.evaluate_rates()
    floor = sim.read_state()
    assert np.array_equal(floor["neighbour_count"], classic["neighbour_count"])
    scale = np.abs(classic["density_rate"]).max()
    assert scale > 0.0
    assert np.allclose(floor["density_rate"], classic["density_rate"], rtol=0.0, atol=1e-12 * scale)
    assert np.abs(classic["acceleration"]).max() > 0.0
    assert not floor["acceleration"].any() and not floor["internal_energy_rate"].any()
