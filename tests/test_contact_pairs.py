"""Contact pairs of theory.md §6 through the production `schemes.pair_rates`, one
pair at a time, on random states in every scheme:

- against an independent NumPy statement of §1.2 (classic form with the clamped normal traction
  and the chi gate; Riemann form closed or open; Coulomb friction the same in both; no
  dissipation before touching) for pairs of two bodies apart and touching and failed pairs;
- antisymmetry: the rates of i from k and of k from i conserve momentum and total energy
  pairwise (§3), contact pairs and ordinary ones;
- a contact pair never pulls: its force on i points away from k (du_i . e_R <= 0);
- the heat that the stress power (S:L/rho and p rho_dot/rho^2) leaves unaccounted is >= 0 per
  pair in each form and with friction (§1.2 "Why it is consistent"; equal densities there, as
  in §1.2's derivation);
- two bodies apart interact through the classic form without viscosity in every scheme.
The reconstruction is off here (zero slopes): tests/test_reconstruction.py has its own tests.
"""
import numpy as np
import pytest

from taichi_sph.solver import schemes
from taichi_sph.solver.riemann import NO_SHEAR_LIMIT

from test_pair_terms import (BETA, C_I, C_K, CONTACT, FAILED_I, FAILED_K, H, LIMIT, M_K, RHO_I,
                             RHO_K, ZL_I, ZL_K, ZT_I, ZT_K, _geometry, monaghan_pi, production,
                             random_pairs)

SCHEMES = ["classic", "riemann", "viscosity", "hybrid"]
APART = schemes.CONTACT_BODIES
TOUCHING = schemes.CONTACT_BODIES | schemes.CONTACT_TOUCHING


def contact_np(scheme, pairs, c, flags, friction):
    """theory.md §6 by hand: the rates (d rho, du, de, L) of i from contact pair c."""
    s = pairs["scalars"][c]
    dx, u_i, u_k = pairs["dx"][c], pairs["u_i"][c], pairs["u_k"][c]
    sigma_i, sigma_k = pairs["sigma_i"][c], pairs["sigma_k"][c]
    rho_i, rho_k, m_k = s[RHO_I], s[RHO_K], s[M_K]
    e, abs_dw, _ = _geometry(dx, s[H])
    different = bool(flags[CONTACT] & schemes.CONTACT_BODIES)
    apart = different and not flags[CONTACT] & schemes.CONTACT_TOUCHING
    failed = bool(flags[FAILED_I] or flags[FAILED_K])
    mu = friction if different and not failed else 0.0
    w = (u_k - u_i) @ e
    slip = (u_k - u_i) - w * e
    scale = 2.0 * m_k * abs_dw / (rho_i * rho_k)
    z_bar = s[ZT_I] * s[ZT_K] / (s[ZT_I] + s[ZT_K])

    def friction_of(normal):
        speed = np.linalg.norm(slip)
        magnitude = min(mu * abs(normal), s[LIMIT], z_bar * speed)
        return (magnitude / speed * slip if speed > 0 else np.zeros(3)), magnitude * speed

    sr_i, sr_k = e @ sigma_i @ e, e @ sigma_k @ e
    pi = 0.0
    if scheme == "viscosity" and not apart:
        pi = monaghan_pi(dx, u_i, u_k, s[C_I], s[C_K], rho_i, rho_k, s[H])
    a_elastic = min(sr_i, 0.0) / rho_i ** 2 + min(sr_k, 0.0) / rho_k ** 2
    a = a_elastic - pi
    chi = 0.0 if (sr_i >= 0.0 and w > 0.0) else 1.0
    t_f, heat_f = friction_of(0.5 * rho_i * rho_k * a_elastic)
    classic = (-chi * m_k * w * abs_dw, m_k * a * abs_dw * e + scale * t_f,
               0.5 * m_k * a * w * abs_dw + 0.5 * scale * heat_f,
               chi * m_k / rho_k * w * abs_dw * np.outer(e, e))
    if scheme in ("classic", "viscosity"):
        return classic
    zl_i, zl_k = s[ZL_I], s[ZL_K]
    u_star = (zl_i * (u_i @ e) + zl_k * (u_k @ e) + sr_k - sr_i) / (zl_i + zl_k)
    sigma_star = (zl_k * sr_i + zl_i * sr_k + zl_i * zl_k * (u_k @ e - u_i @ e)) / (zl_i + zl_k)
    riemann = (0.0, np.zeros(3), 0.0, np.zeros((3, 3)))
    if sigma_star < 0.0:                                  # closed
        gap = u_i @ e - u_star
        t_f, heat_f = friction_of(sigma_star)
        riemann = (2.0 * m_k * gap * abs_dw, scale * (sigma_star * e + t_f),
                   -scale * gap * sigma_star + 0.5 * scale * heat_f,
                   -2.0 * m_k / rho_k * gap * abs_dw * np.outer(e, e))
    weight = 0.0 if apart else (s[BETA] if scheme == "hybrid" else 1.0)
    return tuple((1.0 - weight) * x + weight * y for x, y in zip(classic, riemann))


def _contact_flags(rng, n):
    """Random contact pairs: a third of two bodies apart, a third touching, a third failed pairs
    of one body (either particle, or both)."""
    flags = np.zeros((n, 3), np.int32)
    kind = np.arange(n) % 3
    flags[kind == 0, CONTACT] = APART
    flags[kind == 1, CONTACT] = TOUCHING
    failed = kind == 2
    flags[failed, FAILED_I] = rng.integers(0, 2, failed.sum())
    flags[failed, FAILED_K] = 1 - flags[failed, FAILED_I] * rng.integers(0, 2, failed.sum())
    return flags


def _swapped(pairs):
    """The same pairs seen from k: dx -> -dx, every i quantity exchanged with k's; m_i (the
    returned masses) from the same lattice volume as m_k."""
    s = pairs["scalars"]
    m_i = s[:, RHO_I] * (s[:, H] / 1.3) ** 3
    t = s.copy()
    for a, b in ((RHO_I, RHO_K), (C_I, C_K), (ZL_I, ZL_K), (ZT_I, ZT_K)):
        t[:, a], t[:, b] = s[:, b], s[:, a]
    t[:, M_K] = m_i
    return {"dx": -pairs["dx"], "u_i": pairs["u_k"], "u_k": pairs["u_i"],
            "sigma_i": pairs["sigma_k"], "sigma_k": pairs["sigma_i"], "scalars": t}, m_i


def _swapped_flags(flags):
    out = flags.copy()
    out[:, FAILED_I], out[:, FAILED_K] = flags[:, FAILED_K], flags[:, FAILED_I]
    return out


def _scale(pairs, c):
    s = pairs["scalars"][c]
    _, abs_dw, _ = _geometry(pairs["dx"][c], s[H])
    stress = max(np.abs(pairs["sigma_i"][c]).max(), np.abs(pairs["sigma_k"][c]).max())
    speed = np.abs(pairs["u_i"][c]).max() + np.abs(pairs["u_k"][c]).max()
    force = s[M_K] * abs_dw * (stress + max(s[ZL_I], s[ZL_K]) * speed) / min(s[RHO_I], s[RHO_K]) ** 2
    return s[M_K] * abs_dw * speed, force, force * speed, s[M_K] / s[RHO_K] * abs_dw * speed


@pytest.mark.parametrize("scheme", SCHEMES)
def test_contact_pairs_follow_revision_3(scheme):
    """Production rates of random contact pairs (tension and shear on both sides, friction 0.3,
    a shear cap on some) equal the NumPy statement of theory.md §6; every kind occurs."""
    rng = np.random.default_rng(41)
    n = 60
    pairs = random_pairs(rng, n)
    pairs["scalars"][::4, LIMIT] = 2.0e6                      # k_ik caps some friction
    flags = _contact_flags(rng, n)
    got = production(scheme, pairs, flags, friction=0.3)
    for c in range(n):
        want = contact_np(scheme, pairs, c, flags[c], 0.3)
        for g, w, scale in zip((r[c] for r in got), want, _scale(pairs, c)):
            assert np.allclose(g, w, rtol=0.0, atol=1e-12 * scale), (c, flags[c], g, w)


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("kind", ["ordinary", "contact"])
def test_pair_terms_conserve_momentum_and_energy(scheme, kind):
    """i from k and k from i: m_i du_i + m_k du_k = 0 and
    m_i (de_i + u_i.du_i) + m_k (de_k + u_k.du_k) = 0 to round-off (theory.md §5.8: every term
    antisymmetric, energy with the same traction as momentum), with friction 0.3."""
    rng = np.random.default_rng(42)
    n = 60
    pairs = random_pairs(rng, n)
    flags = _contact_flags(rng, n) if kind == "contact" else np.zeros((n, 3), np.int32)
    back, m_i = _swapped(pairs)
    _, du_i, de_i, _ = production(scheme, pairs, flags, friction=0.3)
    _, du_k, de_k, _ = production(scheme, back, _swapped_flags(flags), friction=0.3)
    m_k = pairs["scalars"][:, M_K]
    momentum = m_i[:, None] * du_i + m_k[:, None] * du_k
    energy = m_i * (de_i + (pairs["u_i"] * du_i).sum(1)) + m_k * (de_k + (pairs["u_k"] * du_k).sum(1))
    for c in range(n):
        _, force, power, _ = _scale(pairs, c)
        assert np.abs(momentum[c]).max() <= 1e-12 * m_i[c] * force
        assert abs(energy[c]) <= 1e-12 * m_i[c] * power


@pytest.mark.parametrize("scheme", SCHEMES)
def test_a_contact_pair_never_pulls(scheme):
    """The force of a contact pair on i points away from k: du_i . e_R <= 0 (theory.md §6.1),
    for pairs whose stresses are tensile, compressive or mixed."""
    rng = np.random.default_rng(43)
    n = 90
    pairs = random_pairs(rng, n)
    flags = _contact_flags(rng, n)
    _, du, _, _ = production(scheme, pairs, flags, friction=0.3)
    pushed = 0
    for c in range(n):
        e, _, _ = _geometry(pairs["dx"][c], pairs["scalars"][c, H])
        assert du[c] @ e <= 1e-13 * _scale(pairs, c)[1]
        pushed += du[c] @ e < -1e-6 * _scale(pairs, c)[1]
    assert pushed > n // 4                      # the check has teeth: most pairs do push


def _stress_power(pairs, c, d_rho, grad_u, side):
    """m_j (S_j : L_j / rho_j + p_j rho_dot_j / rho_j^2) of one side of pair c."""
    s = pairs["scalars"][c]
    sigma = pairs["sigma_i" if side == "i" else "sigma_k"][c]
    rho = s[RHO_I] if side == "i" else s[RHO_K]
    p = -np.trace(sigma) / 3.0
    deviatoric = sigma + p * np.eye(3)
    return np.sum(deviatoric * grad_u) / rho + p * d_rho / rho ** 2


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("friction", [0.0, 0.3])
def test_contact_pairs_heat_is_never_negative(scheme, friction):
    """Per pair, (m_i de_i + m_k de_k) - (the two sides' stress power) >= 0 (theory.md §6.6):
    classic sum_j (sigma_hat_j - chi_j sigma^R_j) w - Pi w, Riemann Z_l,i ((u* - u_i).e_R)^2,
    friction |t_f| |s|; random contact pairs with equal densities, as in §1.2's statement."""
    rng = np.random.default_rng(44)
    n = 90
    pairs = random_pairs(rng, n, )
    pairs["scalars"][:, RHO_K] = pairs["scalars"][:, RHO_I]
    pairs["scalars"][:, M_K] = pairs["scalars"][:, RHO_K] * (pairs["scalars"][:, H] / 1.3) ** 3
    flags = _contact_flags(rng, n)
    back, m_i = _swapped(pairs)
    d_rho_i, _, de_i, l_i = production(scheme, pairs, flags, friction=friction)
    d_rho_k, _, de_k, l_k = production(scheme, back, _swapped_flags(flags), friction=friction)
    m_k = pairs["scalars"][:, M_K]
    heated = 0
    for c in range(n):
        heat = (m_i[c] * (de_i[c] - _stress_power(pairs, c, d_rho_i[c], l_i[c], "i"))
                + m_k[c] * (de_k[c] - _stress_power(pairs, c, d_rho_k[c], l_k[c], "k")))
        bound = 1e-12 * m_i[c] * _scale(pairs, c)[2]
        assert heat >= -bound, (c, flags[c], heat)
        heated += heat > 1e3 * bound
    assert heated > n // 4


def test_bodies_apart_interact_through_the_classic_form_in_every_scheme():
    """No dissipation before touching (theory.md §6.5): for two bodies apart, the Riemann,
    viscosity and hybrid rates equal the classic ones (the viscosity of approaching pairs and the
    Riemann form are off); touching, they differ (the check has teeth)."""
    rng = np.random.default_rng(45)
    n = 40
    pairs = random_pairs(rng, n)
    for bits, same in ((APART, True), (TOUCHING, False)):
        flags = np.zeros((n, 3), np.int32)
        flags[:, CONTACT] = bits
        classic = production("classic", pairs, flags, friction=0.2)
        for scheme in ("riemann", "viscosity", "hybrid"):
            other = production(scheme, pairs, flags, friction=0.2)
            equal = all(np.allclose(a, b, rtol=1e-13, atol=0.0) for a, b in zip(classic, other))
            assert equal == same, (scheme, bits)


def test_friction_is_the_same_in_both_forms_and_coulomb():
    """Friction (theory.md §6.4): a touching pair pressed together with equal normal tractions in
    both forms (equal states, no normal velocity jump) gets the same tangential force from the
    classic, Riemann and hybrid terms, of magnitude min(mu_f |sigma_n|, k, Z_t_bar |s|) scale."""
    n = 3
    e = np.array([0.0, 0.0, 1.0])
    h = 1.0e-3
    pairs = random_pairs(np.random.default_rng(46), n, uniform=True, relative_velocity=False)
    sigma = -np.diag([1e8, 1e8, 2e8])                 # sigma^RR = -200 MPa on both sides
    pairs["dx"] = np.tile(0.8 * h * e, (n, 1))
    pairs["scalars"][:, H] = h
    pairs["sigma_i"] = np.tile(sigma, (n, 1, 1))
    pairs["sigma_k"] = np.tile(sigma, (n, 1, 1))
    pairs["u_i"] = np.zeros((n, 3))
    pairs["u_k"] = np.array([[1.0, 0, 0], [30.0, 0, 0], [300.0, 0, 0]])   # sliding along x
    pairs["scalars"][:, LIMIT] = NO_SHEAR_LIMIT
    flags = np.zeros((n, 3), np.int32)
    flags[:, CONTACT] = TOUCHING
    tangential = {}
    for scheme in ("classic", "riemann", "hybrid"):
        du = production(scheme, pairs, flags, friction=0.1)[1]
        tangential[scheme] = du[:, 0]
    s = pairs["scalars"]
    _, abs_dw, _ = _geometry(pairs["dx"][0], h)
    scale = 2.0 * s[:, M_K] * abs_dw / (s[:, RHO_I] * s[:, RHO_K])
    z_bar = 0.5 * s[:, ZT_I]
    want = scale * np.minimum(0.1 * 2e8, z_bar * np.abs(pairs["u_k"][:, 0]))
    for scheme, got in tangential.items():
        assert np.allclose(got, want, rtol=1e-12), scheme
    assert want[0] < scale[0] * 0.1 * 2e8 and np.isclose(want[2], scale[2] * 0.1 * 2e8)
