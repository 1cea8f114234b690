"""Pair terms of theory.md §5 through the production `schemes.pair_rates`, one pair at a time,
against hand formulas of §3 written here in NumPy (an independent computation).

- §3.2 "Check: in a uniform state t* = sigma.e_R and the Riemann rates equal the classic ones",
  for random pair geometries and general (non-diagonal) stresses; and with a relative velocity
  and equal impedances, where the acoustic solution gives u* = the mean velocity (so the
  density rate and L equal the classic ones) and adds the acoustic dissipation
  m_k |W'| (Z_l d_R^2 + Z_t |d_t|^2) / (2 rho^2) >= 0 to de_i (d = u_k - u_i).
- §3.4: the hybrid rates are (1 - beta) classic + beta Riemann, for random states and beta.
- §3.3: Monaghan's viscosity repels approaching pairs (adds -m_k Pi |W'| e_R to du_i, i.e.
  away from k) and heats them (adds m_k Pi |W'| (u_i - u_k).e_R / 2 > 0 to de_i); it adds
  nothing to a receding pair.
Artificial stress and the contact reconstruction are off here (they have their own tests).
Every pair here is an ordinary one (both intact, one body); `production` also takes the failed
flags and the contact flag of theory.md §4.4, §6, which tests/test_contact.py uses.
"""
import numpy as np
import taichi as ti

from taichi_sph.solver import runtime, schemes
from taichi_sph.solver.kernel import kernel_derivative_np
from taichi_sph.solver.riemann import NO_SHEAR_LIMIT

# columns of the per-pair scalar table
RHO_I, RHO_K, M_K, C_I, C_K, ZL_I, ZT_I, ZL_K, ZT_K, H, BETA, LIMIT = range(12)
N_SCALARS = 12
# columns of the per-pair flag table: failed_i, failed_k, contact (the pair's schemes.CONTACT_*
# bits: different bodies, touching, wall)
FAILED_I, FAILED_K, CONTACT = range(3)
AV_ALPHA, AV_BETA = 1.0, 2.0      # theory.md §5.3 defaults a = 1, b = 2


@ti.kernel
def _pair_kernel(scheme: ti.template(), n: ti.i32, params: ti.types.ndarray(dtype=float, ndim=1),
                 dx: ti.types.ndarray(ndim=1), u_i: ti.types.ndarray(ndim=1),
                 u_k: ti.types.ndarray(ndim=1), sigma_i: ti.types.ndarray(ndim=1),
                 sigma_k: ti.types.ndarray(ndim=1), scalars: ti.types.ndarray(dtype=float, ndim=2),
                 flags: ti.types.ndarray(dtype=ti.i32, ndim=2),
                 d_rho: ti.types.ndarray(dtype=float, ndim=1), d_u: ti.types.ndarray(ndim=1),
                 d_e: ti.types.ndarray(dtype=float, ndim=1), grad_u: ti.types.ndarray(ndim=1)):
    for c in range(n):
        s = sigma_i[c]
        t = sigma_k[c]
        rho_i = scalars[c, RHO_I]
        rho_k = scalars[c, RHO_K]
        m_k = scalars[c, M_K]
        zero = ti.Matrix.zero(float, 3, 3)
        no_slope = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        side_i = schemes.pair_side(u_i[c], rho_i, 1.0 / rho_i, 0.0, 0.0, s / (rho_i * rho_i), s,
                                   scalars[c, C_I], scalars[c, ZL_I], scalars[c, ZT_I],
                                   flags[c, FAILED_I], zero)
        side_k = schemes.pair_side(u_k[c], rho_k, 1.0 / rho_k, m_k, m_k / rho_k,
                                   t / (rho_k * rho_k), t, scalars[c, C_K], scalars[c, ZL_K],
                                   scalars[c, ZT_K], flags[c, FAILED_K], zero)
        pair = schemes.pair_geometry(dx[c], dx[c].dot(dx[c]), flags[c, CONTACT], scalars[c, H],
                                     scalars[c, BETA], scalars[c, LIMIT], no_slope, no_slope, 1.0)
        p_rho, p_u, p_e, p_grad = schemes.pair_rates(scheme, False, False, schemes.PATH_ALL,
                                                     params, pair, side_i, side_k)
        d_rho[c] = p_rho
        d_u[c] = p_u
        d_e[c] = p_e
        grad_u[c] = p_grad


def production(scheme, pairs, flags=None, friction=0.0, energy_own=0.0):
    """schemes.pair_rates for every pair of `pairs` (dict of arrays): (d_rho, d_u, d_e, L).
    flags: (n, 3) ints failed_i, failed_k, contact (default all 0: ordinary pairs); friction:
    the contact's Coulomb coefficient mu_f; energy_own: 1 for <solver energy_split=
    "own-stress">, 0 for "half"."""
    runtime.init("cpu", "f64")
    n = len(pairs["dx"])
    vec, mat = ti.types.vector(3, ti.f64), ti.types.matrix(3, 3, ti.f64)
    arrays = {}
    for key, kind in (("dx", vec), ("u_i", vec), ("u_k", vec), ("sigma_i", mat), ("sigma_k", mat)):
        arrays[key] = runtime.ndarray(kind, n)
        arrays[key].from_numpy(np.ascontiguousarray(pairs[key], dtype=np.float64))
    scalars = runtime.ndarray(ti.f64, (n, N_SCALARS))
    scalars.from_numpy(np.ascontiguousarray(pairs["scalars"], dtype=np.float64))
    params = runtime.ndarray(ti.f64, schemes.N_PARAMS)
    p = np.zeros(schemes.N_PARAMS)
    p[schemes.P_AV_ALPHA], p[schemes.P_AV_BETA] = AV_ALPHA, AV_BETA
    p[schemes.P_CONTACT_FRICTION] = friction
    p[schemes.P_ENERGY_OWN] = energy_own
    params.from_numpy(p)
    flag_table = runtime.ndarray(ti.i32, (n, 3))
    flag_table.from_numpy(np.zeros((n, 3), np.int32) if flags is None
                          else np.ascontiguousarray(flags, dtype=np.int32))
    d_rho, d_e = runtime.ndarray(ti.f64, n), runtime.ndarray(ti.f64, n)
    d_u, grad_u = runtime.ndarray(vec, n), runtime.ndarray(mat, n)
    _pair_kernel(schemes.SCHEME_IDS[scheme], n, params, arrays["dx"], arrays["u_i"], arrays["u_k"],
                 arrays["sigma_i"], arrays["sigma_k"], scalars, flag_table, d_rho, d_u, d_e, grad_u)
    return d_rho.to_numpy(), d_u.to_numpy(), d_e.to_numpy(), grad_u.to_numpy()


# ----------------------------------------------------------------- hand formulas of theory.md §5
def _geometry(dx, h):
    """e_R = (x_k - x_i)/r and |W'| of the cubic spline (theory.md §2.2)."""
    r = np.linalg.norm(dx)
    return dx / r, -float(kernel_derivative_np(r, h)), r


def classic_np(dx, u_i, u_k, s_i, s_k, rho_i, rho_k, m_k, h, viscous_pressure=0.0):
    """theory.md §5.1 (and §5.3 when viscous_pressure = Pi_ik): rates of i from the pair."""
    e, abs_dw, _ = _geometry(dx, h)
    grad_w = abs_dw * e
    a = s_i / rho_i**2 + s_k / rho_k**2 - viscous_pressure * np.eye(3)
    rel = u_i - u_k
    d_rho = m_k * rel @ grad_w
    d_u = m_k * a @ grad_w
    d_e = -0.5 * m_k * rel @ (a @ grad_w)
    grad_u = (m_k / rho_k) * np.outer(u_k - u_i, grad_w)
    return d_rho, d_u, d_e, grad_u


def monaghan_pi(dx, u_i, u_k, c_i, c_k, rho_i, rho_k, h):
    """Pi_ik of theory.md §5.3 (0 unless the pair approaches)."""
    mu = h * (u_i - u_k) @ (-dx) / (dx @ dx + 0.01 * h * h)
    if mu >= 0.0:
        return 0.0
    return (-AV_ALPHA * 0.5 * (c_i + c_k) * mu + AV_BETA * mu * mu) / (0.5 * (rho_i + rho_k))


def _frame(e):
    """An orthonormal pair frame (e_R, e_S, e_T) by Gram-Schmidt from the least aligned axis."""
    axis = np.eye(3)[np.argmin(np.abs(e))]
    e_s = axis - (axis @ e) * e
    e_s /= np.linalg.norm(e_s)
    return e, e_s, np.cross(e, e_s)


def riemann_np(dx, u_i, u_k, s_i, s_k, rho_i, rho_k, m_k, h, zl_i, zt_i, zl_k, zt_k):
    """theory.md §5.2: acoustic contact in the frame (e_R, e_S, e_T), then the four rates."""
    e, abs_dw, _ = _geometry(dx, h)
    u_star, t_star = np.zeros(3), np.zeros(3)
    for basis, z_i, z_k in zip(_frame(e), (zl_i, zt_i, zt_i), (zl_k, zt_k, zt_k)):
        ui, uk = u_i @ basis, u_k @ basis
        ti_, tk_ = basis @ s_i @ e, basis @ s_k @ e        # sigma^{RR}, sigma^{SR}, sigma^{TR}
        u_star += (z_i * ui + z_k * uk + tk_ - ti_) / (z_i + z_k) * basis
        t_star += (z_k * ti_ + z_i * tk_ + z_i * z_k * (uk - ui)) / (z_i + z_k) * basis
    grad_w = abs_dw * e
    d_rho = 2.0 * m_k * (u_i - u_star) @ grad_w
    d_u = 2.0 * m_k * t_star * abs_dw / (rho_i * rho_k)
    d_e = -2.0 * m_k * (u_i - u_star) @ t_star * abs_dw / (rho_i * rho_k)
    grad_u = 2.0 * (m_k / rho_k) * np.outer(u_star - u_i, grad_w)
    return d_rho, d_u, d_e, grad_u


# ----------------------------------------------------------------- random pairs
def _symmetric(rng, scale):
    a = rng.normal(size=(3, 3)) * scale
    return a + a.T


def random_pairs(rng, n, uniform=False, relative_velocity=True):
    """n pairs at random distances 0.05 h .. 1.95 h in random directions, steel-like states.
    `uniform`: both particles share sigma, rho, c, Z (and u unless `relative_velocity`)."""
    h = rng.uniform(0.5e-3, 2e-3, n)
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    dx = direction * (rng.uniform(0.05, 1.95, n) * h)[:, None]
    u_i = rng.normal(size=(n, 3)) * 300.0
    sigma_i = np.array([_symmetric(rng, 3e8) for _ in range(n)])
    scalars = np.zeros((n, N_SCALARS))
    scalars[:, RHO_I] = rng.uniform(6000, 9000, n)
    scalars[:, C_I] = rng.uniform(3000, 6000, n)
    scalars[:, ZL_I] = scalars[:, RHO_I] * rng.uniform(4000, 6500, n)
    scalars[:, ZT_I] = scalars[:, RHO_I] * rng.uniform(2000, 3500, n)
    if uniform:
        sigma_k = sigma_i.copy()
        u_k = u_i + rng.normal(size=(n, 3)) * 300.0 if relative_velocity else u_i.copy()
        for own, other in ((RHO_I, RHO_K), (C_I, C_K), (ZL_I, ZL_K), (ZT_I, ZT_K)):
            scalars[:, other] = scalars[:, own]
    else:
        sigma_k = np.array([_symmetric(rng, 3e8) for _ in range(n)])
        u_k = rng.normal(size=(n, 3)) * 300.0
        scalars[:, RHO_K] = rng.uniform(6000, 9000, n)
        scalars[:, C_K] = rng.uniform(3000, 6000, n)
        scalars[:, ZL_K] = scalars[:, RHO_K] * rng.uniform(4000, 6500, n)
        scalars[:, ZT_K] = scalars[:, RHO_K] * rng.uniform(2000, 3500, n)
    scalars[:, M_K] = scalars[:, RHO_K] * (h / 1.3) ** 3
    scalars[:, H] = h
    scalars[:, BETA] = rng.uniform(0.05, 0.95, n)
    scalars[:, LIMIT] = NO_SHEAR_LIMIT
    return {"dx": dx, "u_i": u_i, "u_k": u_k, "sigma_i": sigma_i, "sigma_k": sigma_k,
            "scalars": scalars}


def _case(pairs, c):
    s = pairs["scalars"][c]
    return (pairs["dx"][c], pairs["u_i"][c], pairs["u_k"][c], pairs["sigma_i"][c],
            pairs["sigma_k"][c], s[RHO_I], s[RHO_K], s[M_K], s[H])


def _impedances(pairs, c):
    s = pairs["scalars"][c]
    return s[ZL_I], s[ZT_I], s[ZL_K], s[ZT_K]


def _scales(pairs, c):
    """Magnitude of the terms that make up each rate (d_rho, d_u, d_e, L) of pair c: round-off of
    a correct sum is ~1e-16 of it."""
    dx, u_i, u_k, s_i, s_k, rho_i, rho_k, m_k, h = _case(pairs, c)
    _, abs_dw, _ = _geometry(dx, h)
    zl = max(_impedances(pairs, c))
    speed = np.abs(u_i).max() + np.abs(u_k).max()
    stress = max(np.abs(s_i).max(), np.abs(s_k).max()) + zl * speed
    force = m_k * abs_dw * stress / min(rho_i, rho_k) ** 2
    return m_k * abs_dw * speed, force, force * speed, m_k / rho_k * abs_dw * speed


def assert_rates_close(got, want, scales, rtol=1e-12):
    for name, g, w, s in zip(("density rate", "acceleration", "energy rate", "velocity gradient"),
                             got, want, scales):
        assert np.allclose(g, w, rtol=0.0, atol=rtol * s), f"{name}: {g} != {w}"


def _rows(rates, c):
    return tuple(r[c] for r in rates)


# ----------------------------------------------------------------- §3.2: uniform state
def test_riemann_equals_classic_in_a_uniform_state():
    """theory.md §5.2 check: same sigma (non-diagonal), rho, Z and velocity on both sides give
    t* = sigma.e_R, u* = u, and Riemann rates equal to the classic ones (and to §3.1 by hand)."""
    rng = np.random.default_rng(11)
    pairs = random_pairs(rng, 40, uniform=True, relative_velocity=False)
    classic, riemann = production("classic", pairs), production("riemann", pairs)
    for c in range(40):
        scales = _scales(pairs, c)
        want = classic_np(*_case(pairs, c))
        assert_rates_close(_rows(classic, c), want, scales)
        assert_rates_close(_rows(riemann, c), want, scales)
        assert_rates_close(_rows(riemann, c), riemann_np(*_case(pairs, c), *_impedances(pairs, c)),
                           scales)
    # the check has teeth: the acceleration is a stress term, not zero
    assert np.all(np.linalg.norm(riemann[1], axis=1) > 1e3)


def test_riemann_with_relative_velocity_in_a_uniform_stress_state():
    """Same sigma, rho and impedances, different velocities (d = u_k - u_i): by §3.2 with equal
    impedances u* is the mean velocity, so d rho_i/dt and L_i equal the classic ones; t* - sigma.e_R
    = (Z_l d_R e_R + Z_t d_t)/2, so du_i gains m_k |W'| (Z_l d_R e_R + Z_t d_t)/rho^2 and de_i gains
    the acoustic dissipation m_k |W'| (Z_l d_R^2 + Z_t |d_t|^2)/(2 rho^2) > 0."""
    rng = np.random.default_rng(12)
    pairs = random_pairs(rng, 40, uniform=True, relative_velocity=True)
    classic, riemann = production("classic", pairs), production("riemann", pairs)
    for c in range(40):
        dx, u_i, u_k, s_i, s_k, rho_i, rho_k, m_k, h = _case(pairs, c)
        zl, zt, _, _ = _impedances(pairs, c)
        e, abs_dw, _ = _geometry(dx, h)
        d = u_k - u_i
        d_r = d @ e
        d_t = d - d_r * e
        extra_u = m_k * abs_dw * (zl * d_r * e + zt * d_t) / rho_i**2
        heat = m_k * abs_dw * (zl * d_r**2 + zt * d_t @ d_t) / (2.0 * rho_i**2)
        scales = _scales(pairs, c)
        hand = classic_np(dx, u_i, u_k, s_i, s_k, rho_i, rho_k, m_k, h)
        want = (hand[0], hand[1] + extra_u, hand[2] + heat, hand[3])
        assert_rates_close(_rows(riemann, c), want, scales)
        assert_rates_close(_rows(classic, c), hand, scales)
        assert heat > 0.0 and riemann[2][c] - classic[2][c] > 0.5 * heat


def test_riemann_matches_the_pair_frame_formulas_for_random_states():
    """theory.md §5.2 for unequal states and impedances: production against the NumPy pair-frame
    solution (u^{R*}, sigma^{RR*} and their S, T twins) and the four Riemann rates."""
    rng = np.random.default_rng(13)
    pairs = random_pairs(rng, 40)
    riemann = production("riemann", pairs)
    for c in range(40):
        want = riemann_np(*_case(pairs, c), *_impedances(pairs, c))
        assert_rates_close(_rows(riemann, c), want, _scales(pairs, c))


# ----------------------------------------------------------------- §3.4: hybrid
def test_hybrid_is_the_beta_blend_of_classic_and_riemann():
    """theory.md §5.4: every rate is (1 - beta) classic + beta Riemann (beta the pair's value,
    random in 0.05..0.95), for random unequal states; hand formulas of §3.1 and §3.2."""
    rng = np.random.default_rng(14)
    pairs = random_pairs(rng, 40)
    hybrid = production("hybrid", pairs)
    for c in range(40):
        beta = pairs["scalars"][c, BETA]
        classic = classic_np(*_case(pairs, c))
        riemann = riemann_np(*_case(pairs, c), *_impedances(pairs, c))
        want = tuple((1.0 - beta) * a + beta * b for a, b in zip(classic, riemann))
        assert_rates_close(_rows(hybrid, c), want, _scales(pairs, c))


# ----------------------------------------------------------------- §3.3: artificial viscosity
def _approaching(pairs, c):
    return (pairs["u_i"][c] - pairs["u_k"][c]) @ (-pairs["dx"][c]) < 0.0


def test_viscosity_repels_and_heats_approaching_pairs_only():
    """theory.md §5.3: for an approaching pair the viscosity scheme's du_i minus the classic one
    is -m_k Pi |W'| e_R with Pi > 0 (away from k), its de_i minus the classic one is
    m_k Pi |W'| (u_i - u_k).e_R / 2 > 0 (heating); for a receding pair both differences are 0."""
    rng = np.random.default_rng(15)
    pairs = random_pairs(rng, 60)
    classic, viscosity = production("classic", pairs), production("viscosity", pairs)
    approaching = 0
    for c in range(60):
        dx, u_i, u_k, s_i, s_k, rho_i, rho_k, m_k, h = _case(pairs, c)
        sc = pairs["scalars"][c]
        pi = monaghan_pi(dx, u_i, u_k, sc[C_I], sc[C_K], rho_i, rho_k, h)
        e, abs_dw, _ = _geometry(dx, h)
        push = viscosity[1][c] - classic[1][c]
        heat = viscosity[2][c] - classic[2][c]
        scales = _scales(pairs, c)
        if _approaching(pairs, c):
            approaching += 1
            assert pi > 0.0
            assert push @ e < 0.0                              # away from k
            assert np.allclose(push, -m_k * pi * abs_dw * e, rtol=1e-10, atol=1e-12 * scales[1])
            assert heat > 0.0
            assert np.isclose(heat, 0.5 * m_k * pi * abs_dw * (u_i - u_k) @ e, rtol=1e-10,
                              atol=1e-12 * scales[2])
        else:            # nothing beyond round-off of the classic terms (compiled apart)
            assert np.abs(push).max() <= 1e-13 * scales[1] and abs(heat) <= 1e-13 * scales[2]
        assert_rates_close(_rows(viscosity, c),
                           classic_np(dx, u_i, u_k, s_i, s_k, rho_i, rho_k, m_k, h, pi), scales)
        # density rate and L carry no viscosity
        assert abs(viscosity[0][c] - classic[0][c]) <= 1e-13 * scales[0]
        assert np.abs(viscosity[3][c] - classic[3][c]).max() <= 1e-13 * scales[3]
    assert 15 < approaching < 45                                # both kinds were tried


def test_viscosity_of_a_head_on_pair():
    """A stress-free pair closing at speed v along e_R (u_i = v e_R / 2, u_k = -v e_R / 2):
    classic rates give no force; viscosity pushes i back along -e_R by m_k Pi |W'| with
    Pi = (a c mu_ik' + b mu_ik^2)/rho from theory.md §5.3, mu_ik = -h v r/(r^2 + 0.01 h^2)."""
    h, r, v, rho, c0 = 1e-3, 1.2e-3, 400.0, 7850.0, 4500.0
    e = np.array([0.0, 0.6, 0.8])
    pairs = {"dx": (r * e)[None], "u_i": (0.5 * v * e)[None], "u_k": (-0.5 * v * e)[None],
             "sigma_i": np.zeros((1, 3, 3)), "sigma_k": np.zeros((1, 3, 3)),
             "scalars": np.array([[rho, rho, rho * 1e-9, c0, c0, 4e7, 2e7, 4e7, 2e7, h, 0.5, NO_SHEAR_LIMIT]])}
    mu = -h * v * r / (r * r + 0.01 * h * h)
    pi = (-AV_ALPHA * c0 * mu + AV_BETA * mu * mu) / rho
    abs_dw = -float(kernel_derivative_np(r, h))
    classic, viscosity = production("classic", pairs), production("viscosity", pairs)
    assert np.allclose(classic[1][0], 0.0, atol=0.0)
    assert np.allclose(viscosity[1][0], -rho * 1e-9 * pi * abs_dw * e, rtol=1e-12)
    assert np.isclose(viscosity[2][0], 0.5 * rho * 1e-9 * pi * abs_dw * v, rtol=1e-12)


# ----------------------------------------------------------------- theory.md §5.1: energy_split
def _swapped(pairs):
    """The same pairs seen from k: i and k exchanged (x_ik reversed, m_i = rho_i (h/1.3)^3 as
    random_pairs makes m_k)."""
    swapped = {"dx": -pairs["dx"], "u_i": pairs["u_k"], "u_k": pairs["u_i"],
               "sigma_i": pairs["sigma_k"], "sigma_k": pairs["sigma_i"]}
    scalars = pairs["scalars"].copy()
    for own, other in ((RHO_I, RHO_K), (C_I, C_K), (ZL_I, ZL_K), (ZT_I, ZT_K)):
        scalars[:, own], scalars[:, other] = pairs["scalars"][:, other], pairs["scalars"][:, own]
    scalars[:, M_K] = pairs["scalars"][:, RHO_I] * (pairs["scalars"][:, H] / 1.3) ** 3
    swapped["scalars"] = scalars
    return swapped


def test_own_stress_split_gives_each_particle_its_own_stress_work_and_conserves_energy():
    """<solver energy_split="own-stress"> (theory.md §5.1; Monaghan 1992, eq. 2.23; Gray,
    Monaghan & Swift 2001): in the classic form de_i = -m_k (u_i - u_k).(sigma_i/rho_i^2 - Pi/2 I) grad_i W, whatever sigma_k
    (against the hand formula), and the pair conserves energy exactly, like the half split:
    m_i de_i + m_k de_k + m_i u_i.du_i + m_k u_k.du_k = 0 (i's and k's rates from the production
    code, k's by exchanging the two). Viscosity and hybrid likewise (Pi's heat, the Riemann
    half's own terms)."""
    rng = np.random.default_rng(35)
    pairs = random_pairs(rng, 40)
    _, _, d_e, _ = production("classic", pairs, energy_own=1.0)
    for c in range(len(pairs["dx"])):
        dx, u_i, u_k, s_i, s_k, rho_i, rho_k, m_k, h = _case(pairs, c)
        e, abs_dw, _ = _geometry(dx, h)
        want = -m_k * (u_i - u_k) @ (s_i / rho_i**2 @ (abs_dw * e))
        assert np.isclose(d_e[c], want, rtol=0.0, atol=1e-12 * _scales(pairs, c)[2])
    masses_i = pairs["scalars"][:, RHO_I] * (pairs["scalars"][:, H] / 1.3) ** 3
    masses_k = pairs["scalars"][:, M_K]
    for scheme in ("classic", "viscosity", "hybrid"):
        for own in (0.0, 1.0):
            _, du_i, de_i, _ = production(scheme, pairs, energy_own=own)
            _, du_k, de_k, _ = production(scheme, _swapped(pairs), energy_own=own)
            budget = (masses_i * de_i + masses_k * de_k
                      + masses_i * np.einsum("nd,nd->n", pairs["u_i"], du_i)
                      + masses_k * np.einsum("nd,nd->n", pairs["u_k"], du_k))
            scale = np.array([masses_i[c] * _scales(pairs, c)[2] for c in range(len(budget))])
            assert np.all(np.abs(budget) <= 1e-11 * scale), (scheme, own, np.abs(budget / scale).max())
    # the split matters: with it the classic d_e does not depend on sigma_k
    changed = dict(pairs, sigma_k=pairs["sigma_k"] * 3.0)
    assert np.allclose(production("classic", changed, energy_own=1.0)[2], d_e, rtol=1e-12, atol=0)
    assert not np.allclose(production("classic", changed)[2], production("classic", pairs)[2])
