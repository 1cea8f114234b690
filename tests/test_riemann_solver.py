"""The acoustic contact (Riemann) solver of Parshikov & Medin (2002), theory.md §5.2, against a
NumPy reference written in the explicit pair frame (e_R, e_S, e_T), and its analytic limits.
The pairs here are ordinary ones (one body, both intact); the contact pairs of theory.md §6
(closed or open, Coulomb friction) are tested in tests/test_contact.py and
tests/test_pair_terms.py through schemes.pair_rates."""
import numpy as np
import taichi as ti

from taichi_sph.solver import runtime
from taichi_sph.solver.riemann import NO_SHEAR_LIMIT, acoustic_contact


def reference(e, u_i, s_i, zl_i, zt_i, u_k, s_k, zl_k, zt_k, limit=NO_SHEAR_LIMIT):
    """theory.md §5.2 component by component in the frame (e_R, e_S, e_T); then the shear
    traction (S and T components together) scaled back to at most `limit` (theory.md §5.6).
    An ordinary pair: contact pairs (theory.md §6) are tested in tests/test_contact.py."""
    helper = np.array([1.0, 0, 0]) if abs(e[0]) < 0.9 else np.array([0, 1.0, 0])
    e_s = np.cross(e, helper)
    e_s /= np.linalg.norm(e_s)
    e_t = np.cross(e, e_s)
    u_star = np.zeros(3)
    t_star = np.zeros(3)
    for basis, zi, zk in ((e, zl_i, zl_k), (e_s, zt_i, zt_k), (e_t, zt_i, zt_k)):
        ui, uk = u_i @ basis, u_k @ basis
        si, sk = basis @ s_i @ e, basis @ s_k @ e   # sigma^{RR}, sigma^{SR}, sigma^{TR}
        if zi + zk > 0:
            us = (zi * ui + zk * uk + sk - si) / (zi + zk)
            ss = (zk * si + zi * sk + zi * zk * (uk - ui)) / (zi + zk)
        else:
            us, ss = 0.5 * (ui + uk), 0.0
        u_star += us * basis
        t_star += ss * basis
    shear = t_star - (t_star @ e) * e
    if np.linalg.norm(shear) > limit:
        t_star = (t_star @ e) * e + shear * (limit / np.linalg.norm(shear))
    return u_star, t_star


@ti.kernel
def _solve(e: ti.types.ndarray(ndim=1), u_i: ti.types.ndarray(ndim=1), s_i: ti.types.ndarray(ndim=1),
           z_i: ti.types.ndarray(ndim=2), u_k: ti.types.ndarray(ndim=1),
           s_k: ti.types.ndarray(ndim=1), z_k: ti.types.ndarray(ndim=2),
           limit: ti.types.ndarray(ndim=1),
           u_out: ti.types.ndarray(ndim=1), t_out: ti.types.ndarray(ndim=1)):
    for c in range(e.shape[0]):
        u_star, t_star = acoustic_contact(e[c], u_i[c], s_i[c] @ e[c], z_i[c, 0], z_i[c, 1],
                                          u_k[c], s_k[c] @ e[c], z_k[c, 0], z_k[c, 1], limit[c])
        u_out[c] = u_star
        t_out[c] = t_star


def _run(cases):
    runtime.init("cpu", "f64")
    n = len(cases)
    vec = ti.types.vector(3, ti.f64)
    mat = ti.types.matrix(3, 3, ti.f64)
    arrays = {}
    for key, kind in (("e", vec), ("u_i", vec), ("s_i", mat), ("u_k", vec), ("s_k", mat)):
        arrays[key] = runtime.ndarray(kind, n)
        arrays[key].from_numpy(np.array([c[key] for c in cases]))
    z_i = runtime.ndarray(ti.f64, (n, 2))
    z_i.from_numpy(np.array([c["z_i"] for c in cases]))
    z_k = runtime.ndarray(ti.f64, (n, 2))
    z_k.from_numpy(np.array([c["z_k"] for c in cases]))
    limit = runtime.ndarray(ti.f64, n)
    limit.from_numpy(np.array([c.get("limit", NO_SHEAR_LIMIT) for c in cases]))
    u_out, t_out = runtime.ndarray(vec, n), runtime.ndarray(vec, n)
    _solve(arrays["e"], arrays["u_i"], arrays["s_i"], z_i, arrays["u_k"], arrays["s_k"], z_k,
           limit, u_out, t_out)
    return u_out.to_numpy(), t_out.to_numpy()


def _random_case(rng, fluid=False):
    e = rng.normal(size=3)
    e /= np.linalg.norm(e)
    sym = lambda: (lambda a: a + a.T)(rng.normal(size=(3, 3)) * 1e8)
    zt = (0.0, 0.0) if fluid else (rng.uniform(1e6, 3e7), rng.uniform(1e6, 3e7))
    return {"e": e, "u_i": rng.normal(size=3) * 300, "s_i": sym(), "u_k": rng.normal(size=3) * 300,
            "s_k": sym(), "z_i": (rng.uniform(2e7, 5e7), zt[0]), "z_k": (rng.uniform(2e7, 5e7), zt[1])}


def test_matches_numpy_reference_in_the_pair_frame():
    rng = np.random.default_rng(7)
    cases = [_random_case(rng) for _ in range(20)] + [_random_case(rng, fluid=True) for _ in range(5)]
    u_star, t_star = _run(cases)
    for c, us, ts in zip(cases, u_star, t_star):
        ref_u, ref_t = reference(c["e"], c["u_i"], c["s_i"], c["z_i"][0], c["z_i"][1],
                                 c["u_k"], c["s_k"], c["z_k"][0], c["z_k"][1])
        assert np.allclose(us, ref_u, rtol=1e-12, atol=1e-9)
        assert np.allclose(ts, ref_t, rtol=1e-12, atol=1e-3)


def test_equal_states_give_the_state_itself():
    """Equal states on both sides: u* = u and t* = σ e_R (no jump to resolve)."""
    rng = np.random.default_rng(8)
    c = _random_case(rng)
    c["u_k"], c["s_k"], c["z_k"] = c["u_i"], c["s_i"], c["z_i"]
    u_star, t_star = _run([c])
    assert np.allclose(u_star[0], c["u_i"], rtol=1e-12)
    assert np.allclose(t_star[0], c["s_i"] @ c["e"], rtol=1e-12)


def test_symmetric_head_on_collision():
    """Equal impedances, u_i = v e_R, u_k = -v e_R, no stress: u* = 0 and σ^{RR*} = -Z v."""
    z, v = 4.0e7, 250.0
    e = np.array([0.0, 0.6, 0.8])
    c = {"e": e, "u_i": v * e, "u_k": -v * e, "s_i": np.zeros((3, 3)), "s_k": np.zeros((3, 3)),
         "z_i": (z, 1e7), "z_k": (z, 1e7)}
    u_star, t_star = _run([c])
    assert np.allclose(u_star[0], 0.0, atol=1e-12)
    assert np.allclose(t_star[0], -z * v * e, rtol=1e-12)


def test_shear_traction_is_scaled_back_to_the_shear_yield():
    """The plastic limit of theory.md §5.6: |t*_t| <= min(k_i, k_k); the normal traction, the
    contact velocity and the direction of the shear traction are those of the acoustic solution.
    Random pairs, half of them with a limit below their acoustic shear traction."""
    rng = np.random.default_rng(9)
    cases = [_random_case(rng) for _ in range(20)]
    for j, c in enumerate(cases):
        c["limit"] = rng.uniform(1e7, 1e8) if j % 2 == 0 else 1e12
    u_star, t_star = _run(cases)
    limited = 0
    for c, us, ts in zip(cases, u_star, t_star):
        free_u, free_t = reference(c["e"], c["u_i"], c["s_i"], c["z_i"][0], c["z_i"][1],
                                   c["u_k"], c["s_k"], c["z_k"][0], c["z_k"][1])
        e = c["e"]
        shear, free_shear = ts - (ts @ e) * e, free_t - (free_t @ e) * e
        assert np.allclose(us, free_u, rtol=1e-12, atol=1e-9)
        assert np.isclose(ts @ e, free_t @ e, rtol=1e-12)
        assert np.linalg.norm(shear) <= c["limit"] * (1 + 1e-12)
        assert np.allclose(shear, free_shear * min(1.0, c["limit"] / np.linalg.norm(free_shear)),
                           rtol=1e-12, atol=1e-3)
        limited += np.linalg.norm(free_shear) > c["limit"]
    assert limited == 10          # the limit acted exactly where it was below the acoustic value
