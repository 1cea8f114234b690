"""The four SPH schemes of theory.md §5: the per-pair terms (`pair_rates`) and the
per-particle inputs of the pair loop (`pair_inputs`); the loop itself is pair_loop.py.

All four share the kernel, neighbour grid, EOS and strength; they differ only in the pair terms:
- classic (Libersky & Petschek 1991; theory.md §5.1, with the energy equation's -1/2 that makes
  energy conserve pairwise);
- riemann: Parshikov & Medin (2002) inter-particle contact — the acoustic Riemann solution in the
  pair frame (e_R, e_S, e_T) with longitudinal impedances along e_R and transverse ones across it
  (theory.md §5.2; riemann.py), with the plastic limit on its shear traction and the limited
  linear reconstruction of its velocities and tractions at the pair's midpoint (theory.md §5.5,
  §5.6; solver `contact_shear_limit`, `reconstruction`);
- viscosity: classic plus Monaghan's (1992) artificial viscosity Pi_ik (theory.md §5.3);
- hybrid: (1 - beta) classic + beta Riemann for every rate (theory.md §5.4); beta is a per-particle
  field and the pair uses beta_ik = (beta_i + beta_k)/2 so that the pair terms stay antisymmetric.
Optionally Monaghan-Gray artificial stress (Gray, Monaghan & Swift 2001, eq. 24-30).

Contact pairs (theory.md §6, `contact_pair_rates`): a pair of particles of
different bodies (solver contact="sliding"; "welded" makes every pair of intact particles an
ordinary one), a particle and a rigid wall's image, or a pair with a failed particle (§4.4, last
paragraph). Only the normal traction crosses, clamped to compression; the Riemann form is closed
or open; Coulomb friction between intact bodies, the same in both forms; two bodies that do not
touch yet interact through the classic form without viscosity (no dissipation before touching).
The body of each particle reaches the pair loop packed with its failed flag in one int,
pair_tag = failed + 2 body (see `pair_inputs`): compute_rates takes no extra array for it
(the Vulkan limit on array arguments, docs/taichi-notes.md).

Pairs use h_ik = (h_i + h_k)/2. Every pair term is antisymmetric, so linear momentum is conserved
to round-off and total energy sum m (u^2/2 + e) up to time-integration error.
"""

import itertools

import taichi as ti

from taichi_sph.solver import materials as mat
from taichi_sph.solver.kernel import kernel_derivative, kernel_value
from taichi_sph.solver.linalg import symmetric_eigen
from taichi_sph.solver.state import particle_argpack
from taichi_sph.solver.riemann import (NO_SHEAR_LIMIT, acoustic_contact, friction_traction, impedances,
                                      normal_contact, reconstructed)

CLASSIC, RIEMANN, VISCOSITY, HYBRID = 0, 1, 2, 3
SCHEME_IDS = {"classic": CLASSIC, "riemann": RIEMANN, "viscosity": VISCOSITY, "hybrid": HYBRID}
# Not a scheme (no scene can name it): the pair loop's floor that the benchmark times
# (bench/timing.py, docs/studies/performance_pair_loop_floor.md): the same traversal with the
# continuity term alone.
DENSITY_ONLY = 4
# Entries of the scheme parameter array (model.Model.parameter_table), in order
_entry = itertools.count()
P_AV_ALPHA = next(_entry)           # Monaghan's alpha of the artificial viscosity (§5.3)
P_AV_BETA = next(_entry)            # Monaghan's beta
P_AS_EXPONENT = next(_entry)        # artificial-stress exponent n (Gray, Monaghan & Swift 2001)
P_AS_Q0 = next(_entry)              # W(dx)/W(0) argument q0 = 1/h_factor
P_CONTACT_FRICTION = next(_entry)   # Coulomb friction mu_f of contacts between bodies (§6)
P_ENERGY_OWN = next(_entry)         # 1: <solver energy_split="own-stress">, 0: "half" (§5.1)
N_PARAMS = next(_entry)
# the contact bits of a pair (pair_loop._neighbour sets them; theory.md §6): different bodies
# (a wall's image counts as one), touching (r < r_c = (d_i + d_k)/2), and a rigid wall's image
# (whose friction pair_loop applies, with the wall's coefficient)
CONTACT_BODIES = 1
CONTACT_TOUCHING = 2
CONTACT_WALL = 4
# which pairs a call of pair_rates evaluates (the others give zeros): every pair (the unbatched
# loop), or, in the batched CPU loop, the ordinary pairs in its vectorised pass and the contact
# pairs in a second pass taken only where the batch holds one (pair_loop._visit): the contact
# terms in the vectorised pass were computed for every pair, doubling its cost (measured)
PATH_ALL = 0
PATH_ORDINARY = 1
PATH_CONTACT = 2
# the `reconstruct` levels of the pair loop (model.RECONSTRUCTION_LEVELS): the velocities, or the
# velocities and the tractions (theory.md §5.5)
RECONSTRUCT_VELOCITY = 1
RECONSTRUCT_STRESS = 2


@ti.func
def symmetric_matrix(s):
    """3x3 matrix of a symmetric tensor stored as (xx, yy, zz, xy, yz, xz)."""
    return ti.Matrix([[s[0], s[3], s[5]], [s[3], s[1], s[4]], [s[5], s[4], s[2]]])


@ti.func
def pair_side(u, rho, inv_rho, mass, volume, a, sigma, c, z_l, z_t, failed, r):
    """One particle's side of a pair, as pair_rates reads it (for i and for k alike): velocity,
    density and its inverse, mass, volume V = m / rho, a = sigma / rho^2, the Cauchy stress
    sigma (3x3), sound speed, longitudinal and transverse impedances (theory.md §3.3), failed
    flag (0 or 1) and the artificial stress tensor R (3x3; zeros when it is off)."""
    return ti.Struct(u=u, rho=rho, inv_rho=inv_rho, mass=mass, volume=volume, a=a, sigma=sigma,
                     c=c, z_l=z_l, z_t=z_t, failed=failed, r=r)


@ti.func
def pair_geometry(x_ik, r2, contact, h, beta, shear_limit, increment_i, increment_k, weight):
    """What a pair has that neither particle has alone: x_ik = x_k - x_i and r2 = |x_ik|^2 > 0,
    the contact bits (CONTACT_*, pair_loop._neighbour), h_ik, beta_ik = (beta_i + beta_k)/2,
    shear_limit = min(k_i, k_k) (it bounds the Riemann shear traction and the friction), the
    two particles' gradients applied to x_ik (`reconstruct`: (L x_ik, (grad sigma . x_ik) e_R)
    as one 6-vector each; slopes.pair_increments), and `weight` (1; 0 gives exact zeros, for
    the batched loop's padding), which multiplies every term through |W'|."""
    return ti.Struct(x_ik=x_ik, r2=r2, contact=contact, h=h, beta=beta, shear_limit=shear_limit,
                     increment_i=increment_i, increment_k=increment_k, weight=weight)


@ti.func
def pair_rates(scheme: ti.template(), artificial_stress: ti.template(), reconstruct: ti.template(),
               path: ti.template(), params: ti.template(), pair, side_i, side_k):
    """Contribution of neighbour k to particle i's rates (d rho, du, de, L), theory.md §5.
    `pair`: pair_geometry; side_i, side_k: pair_side of each particle.
    `path`: PATH_ALL, or only the ordinary (PATH_ORDINARY) or contact (PATH_CONTACT) pairs.
    An ordinary pair (one body, both intact) takes each scheme's terms of theory.md §5; a
    contact pair (different bodies, or either particle failed) the rules of §6
    (`contact_pair_rates`). Artificial stress acts on ordinary pairs only (it counters tension,
    which a contact pair does not carry)."""
    x_ik = pair.x_ik
    r = ti.sqrt(pair.r2)
    e = x_ik * (1.0 / r)
    h = pair.h
    either_failed = side_i.failed != 0 or side_k.failed != 0
    different = (pair.contact & CONTACT_BODIES) != 0
    abs_dw = -kernel_derivative(r, h) * pair.weight
    grad_w = abs_dw * e                       # nabla_i W_ik = |W'| e_R
    relative = side_i.u - side_k.u
    # loads of params outside any branch, so that LLVM vectorises the batched pair loop
    # (docs/studies/performance_avx2_vectorisation.md)
    friction = ti.select((pair.contact & CONTACT_WALL) != 0, 0.0, params[P_CONTACT_FRICTION])
    energy_own = params[P_ENERGY_OWN]
    pi_ik = 0.0
    if ti.static(scheme == VISCOSITY):
        # Monaghan's Pi_ik (theory.md §5.3), +0 for a receding pair (branch-free)
        approach = ti.min(relative.dot(-x_ik), 0.0)   # (u_i - u_k).(x_i - x_k), if < 0
        mu_ik = h * approach / (pair.r2 + 0.01 * h * h)
        pi_ik = (-params[P_AV_ALPHA] * 0.5 * (side_i.c + side_k.c) * mu_ik
                 + params[P_AV_BETA] * mu_ik * mu_ik) / (0.5 * (side_i.rho + side_k.rho))
    # the Riemann term's left and right states: reconstructed at the midpoint (§5.5)
    u_left = side_i.u
    u_right = side_k.u
    t_left = side_i.sigma @ e
    t_right = side_k.sigma @ e
    if ti.static(reconstruct != 0 and (scheme == RIEMANN or scheme == HYBRID)):
        u_left, u_right = reconstructed(side_i.u, _head(pair.increment_i),
                                        side_k.u, _head(pair.increment_k))
    if ti.static(reconstruct == RECONSTRUCT_STRESS and (scheme == RIEMANN or scheme == HYBRID)):
        t_left, t_right = reconstructed(t_left, _tail(pair.increment_i),
                                        t_right, _tail(pair.increment_k))
    # what both forms read: the pair frame, the kernel slope and the pair's scale
    # 2 m_k |W'| / (rho_i rho_k), Pi, the reconstructed states
    terms = ti.Struct(e=e, r=r, h=h, abs_dw=abs_dw, scale=2.0 * abs_dw * side_k.volume * side_i.inv_rho,
                      pi_ik=pi_ik, friction=friction, energy_own=energy_own,
                      shear_limit=pair.shear_limit,
                      beta=pair.beta, contact=pair.contact, either_failed=either_failed,
                      u_left=u_left, t_left=t_left, u_right=u_right, t_right=t_right)
    d_rho = 0.0
    d_u = ti.Vector([0.0, 0.0, 0.0])
    d_e = 0.0
    grad_u = ti.Matrix.zero(float, 3, 3)
    is_contact = either_failed or different
    if ti.static(scheme == DENSITY_ONLY):
        d_rho = side_k.mass * relative.dot(grad_w)
    else:
        if ti.static(path != PATH_ORDINARY):
            if is_contact:
                d_rho, d_u, d_e, grad_u = contact_pair_rates(scheme, terms, side_i, side_k)
        if ti.static(path != PATH_CONTACT):
            if not is_contact:
                d_rho, d_u, d_e, grad_u = ordinary_pair_rates(scheme, artificial_stress, params,
                                                              terms, side_i, side_k)
    return d_rho, d_u, d_e, grad_u


@ti.func
def ordinary_pair_rates(scheme: ti.template(), artificial_stress: ti.template(), params: ti.template(),
                        terms, side_i, side_k):
    """Rates of i from an ordinary pair (one body, both intact), theory.md §5: classic (§5.1,
    with Monaghan's Pi of §5.3 for the viscosity scheme), Riemann (§5.2, the acoustic solution of
    the reconstructed states, the shear traction limited to shear_limit), their beta blend
    (§5.4), and the artificial stress of Gray, Monaghan & Swift (2001) when enabled.
    `terms`: what pair_rates prepared (the pair frame e, r, h, |W'|, scale, Pi, the states)."""
    e = terms.e
    m_k = side_k.mass
    scale = terms.scale
    grad_w = terms.abs_dw * e
    relative = side_i.u - side_k.u
    d_rho = 0.0
    d_u = ti.Vector([0.0, 0.0, 0.0])
    d_e = 0.0
    grad_u = ti.Matrix.zero(float, 3, 3)
    if ti.static(scheme != RIEMANN):
        identity = ti.Matrix.identity(float, 3)
        a = side_i.a + side_k.a - terms.pi_ik * identity
        force = a @ grad_w
        d_rho = m_k * relative.dot(grad_w)
        d_u = m_k * force
        # the pair's stress work split half and half (own = 0: theory.md §5.1), or each particle
        # its own stress's work (own = 1: Monaghan 1992 eq. 2.23; Gray, Monaghan & Swift 2001);
        # Pi's heat half and half
        own = terms.energy_own
        share = (0.5 + 0.5 * own) * side_i.a + (0.5 - 0.5 * own) * side_k.a \
            - 0.5 * terms.pi_ik * identity
        d_e = -m_k * relative.dot(share @ grad_w)
        grad_u = side_k.volume * (-relative).outer_product(grad_w)
    if ti.static(scheme == RIEMANN or scheme == HYBRID):
        u_star, t_star = acoustic_contact(e, terms.u_left, terms.t_left, side_i.z_l, side_i.z_t,
                                          terms.u_right, terms.t_right, side_k.z_l, side_k.z_t,
                                          terms.shear_limit)
        slip = side_i.u - u_star
        rho_r = 2.0 * m_k * slip.dot(grad_w)
        u_r = scale * t_star
        e_r = -scale * slip.dot(t_star)
        grad_u_r = 2.0 * side_k.volume * (-slip).outer_product(grad_w)
        if ti.static(scheme == HYBRID):
            d_rho, d_u, d_e, grad_u = _blend(terms.beta, d_rho, d_u, d_e, grad_u,
                                             rho_r, u_r, e_r, grad_u_r)
        else:
            d_rho = rho_r
            d_u = u_r
            d_e = e_r
            grad_u = grad_u_r
    if ti.static(artificial_stress):
        # Gray, Monaghan & Swift (2001) eq. 24: (R_i + R_k) f^n, f = W(r)/W(q0 h), q0 h the
        # initial lattice spacing
        f = kernel_value(terms.r, terms.h) / kernel_value(params[P_AS_Q0] * terms.h, terms.h)
        force_as = (side_i.r + side_k.r) @ grad_w * ti.pow(f, params[P_AS_EXPONENT])
        d_u += m_k * force_as
        d_e += -0.5 * m_k * relative.dot(force_as)
    return d_rho, d_u, d_e, grad_u


@ti.func
def contact_pair_rates(scheme: ti.template(), terms, side_i, side_k):
    """Rates of i from a contact pair, theory.md §6: a pair of different bodies
    or with a failed particle pushes, never pulls, carries shear only up to Coulomb friction
    (different intact bodies only) and creates no energy.

    Classic form (classic, viscosity, the classic half of hybrid), w = (u_k - u_i).e_R,
    sigma^R_j = e_R.sigma_j.e_R, sigma_hat_j = min(sigma^R_j, 0),
    A = sigma_hat_i/rho_i^2 + sigma_hat_k/rho_k^2 - Pi_ik:
        du_i = m_k A |W'| e_R,  de_i = m_k A w |W'| / 2,  d rho_i = -chi_i m_k w |W'|,
        L_i = chi_i V_k w |W'| e_R (x) e_R,   chi_i = 0 if sigma^R_i >= 0 and w > 0, else 1.
    Riemann form (Riemann, the Riemann half of hybrid): the normal acoustic solution of the
    reconstructed states gives (u^R*, sigma^RR*); closed (sigma^RR* < 0): t* = sigma^RR* e_R +
    t_f, d rho_i = 2 m_k ((u_i - u*).e_R) |W'|, L_i = 2 V_k ((u* - u_i).e_R) |W'| e_R (x) e_R,
    momentum and energy as §5.2 with this t* (the tangential u* the mean of the two sides);
    open: nothing.
    Friction t_f (riemann.friction_traction) in both forms with the form's normal traction
    (classic: rho_i rho_k (sigma_hat_i/rho_i^2 + sigma_hat_k/rho_k^2)/2, Pi excluded; Riemann:
    sigma^RR* when closed), its heat shared equally between i and k.
    No dissipation before touching: two bodies apart (r >= r_c, CONTACT_TOUCHING unset) take the
    classic form with Pi = 0 in every scheme, beta = 0 in hybrid. A failed pair of one body is
    never gated (§4). Every heat term is >= 0 (tests/test_contact_pairs.py)."""
    e = terms.e
    abs_dw = terms.abs_dw
    scale = terms.scale
    m_k = side_k.mass
    rho_i = side_i.rho
    rho_k = side_k.rho
    u_i = side_i.u
    contact = terms.contact
    different = (contact & CONTACT_BODIES) != 0
    apart = different and (contact & CONTACT_TOUCHING) == 0
    frictional = different and not terms.either_failed
    mu_f = ti.select(frictional, terms.friction, 0.0)
    w = (side_k.u - u_i).dot(e)               # < 0: closing
    slip = (side_k.u - u_i) - w * e           # s: tangential part of u_k - u_i
    normal = e.outer_product(e)
    d_rho = 0.0
    d_u = ti.Vector([0.0, 0.0, 0.0])
    d_e = 0.0
    grad_u = ti.Matrix.zero(float, 3, 3)
    # classic form (every scheme needs it: for pairs apart in Riemann, and hybrid's half)
    sigma_r_i = e.dot(side_i.sigma @ e)
    sigma_r_k = e.dot(side_k.sigma @ e)
    a_elastic = ti.min(sigma_r_i, 0.0) / (rho_i * rho_i) + ti.min(sigma_r_k, 0.0) / (rho_k * rho_k)
    a = a_elastic - ti.select(apart, 0.0, terms.pi_ik)
    chi = ti.select(sigma_r_i >= 0.0 and w > 0.0, 0.0, 1.0)
    t_f, heat_f = friction_traction(mu_f, 0.5 * rho_i * rho_k * a_elastic, terms.shear_limit,
                                    side_i.z_t, side_k.z_t, slip)
    c_rho = -chi * m_k * w * abs_dw
    c_u = m_k * a * abs_dw * e + scale * t_f
    c_e = 0.5 * m_k * a * w * abs_dw + 0.5 * scale * heat_f
    c_grad = chi * side_k.volume * w * abs_dw * normal
    if ti.static(scheme == RIEMANN or scheme == HYBRID):
        u_star_r, t_star_r = normal_contact(e, terms.u_left, terms.t_left, side_i.z_l,
                                            terms.u_right, terms.t_right, side_k.z_l)
        closed = ti.select(t_star_r < 0.0, 1.0, 0.0)
        gap = (u_i.dot(e) - u_star_r) * closed        # (u_i - u*).e_R of a closed pair, else 0
        sigma_star = t_star_r * closed
        t_f_r, heat_f_r = friction_traction(mu_f, sigma_star, terms.shear_limit, side_i.z_t,
                                            side_k.z_t, slip)
        r_rho = 2.0 * m_k * gap * abs_dw
        r_u = scale * (sigma_star * e + t_f_r)
        r_e = -scale * gap * sigma_star + 0.5 * scale * heat_f_r
        r_grad = -2.0 * side_k.volume * gap * abs_dw * normal
        weight_r = ti.select(apart, 0.0, 1.0)
        if ti.static(scheme == HYBRID):
            weight_r *= terms.beta
        d_rho, d_u, d_e, grad_u = _blend(weight_r, c_rho, c_u, c_e, c_grad, r_rho, r_u, r_e, r_grad)
    else:
        d_rho = c_rho
        d_u = c_u
        d_e = c_e
        grad_u = c_grad
    return d_rho, d_u, d_e, grad_u


@ti.func
def _blend(weight, rho_c, u_c, e_c, grad_c, rho_r, u_r, e_r, grad_r):
    """(1 - weight) classic + weight Riemann of each of the four rates (theory.md §5.4)."""
    keep = 1.0 - weight
    return (keep * rho_c + weight * rho_r, keep * u_c + weight * u_r, keep * e_c + weight * e_r,
            keep * grad_c + weight * grad_r)


@ti.func
def _head(v6):
    """The first three components of a 6-vector (the velocity increment L dx)."""
    return ti.Vector([v6[0], v6[1], v6[2]])


@ti.func
def _tail(v6):
    """The last three components of a 6-vector (the traction increment (grad sigma . dx) e_R)."""
    return ti.Vector([v6[3], v6[4], v6[5]])


# the particle arrays pair_inputs reads (state.ParticleState attributes of these names)
PairSources = particle_argpack(("density", "mass", "pressure", "deviatoric_stress",
                                "sound_speed", "material", "failed", "plastic_strain",
                                "strain_rate", "thermal_energy", "body"))
PAIR_SOURCES = tuple(PairSources.members)
# what pair_inputs leaves for the pair loop (in scratch arrays, state.ParticleState.
# pair_inputs), and the artificial stress tensor R; compute_rates reads them
PairInputs = ti.types.argpack(
    pair_tag=ti.types.ndarray(dtype=ti.i32, ndim=1),          # failed + 2 body
    artificial_stress_tensor=ti.types.ndarray(ndim=1),
    stress=ti.types.ndarray(ndim=1),                          # Cauchy sigma, v6
    impedance_volume=ti.types.ndarray(ndim=1),                # (Z_l, Z_t, V = m / rho)
    inverse_density_squared=ti.types.ndarray(dtype=float, ndim=1),
    shear_strength=ti.types.ndarray(dtype=float, ndim=1),
    particle_size=ti.types.ndarray(dtype=float, ndim=1))     # d = V^(1/3), theory.md §6


@ti.kernel
def pair_inputs(artificial_stress: ti.template(), shear_limited: ti.template(), n: ti.i32,
                source: PairSources, separate_bodies: ti.i32,
                table: ti.types.ndarray(dtype=float, ndim=2), artificial_stress_epsilon: float,
                out: PairInputs):
    """Per-particle values every pair needs, computed once per rate evaluation (after the sort):
    sigma = -p I + S, (Z_l, Z_t, V = m/rho) with the impedances of theory.md §3.3 (mu = 0 for a
    failed particle), 1/rho^2, the shear yield stress k = Y/sqrt(3) that bounds the contact shear
    traction when `shear_limited` (else, and for a material without yield, NO_SHEAR_LIMIT),
    and, when enabled, the artificial stress R of Gray, Monaghan &
    Swift (2001), eq. 28-29: in the principal frame of sigma, R'_aa = -epsilon sigma'_aa / rho^2
    where sigma'_aa > 0 (tension), else 0; and pair_tag = failed + 2 body (body 0 for every
    particle unless `separate_bodies`, i.e. solver contact="welded" has no contact pairs), which
    compute_rates reads in place of the failed flags: two particles are a contact pair of
    theory.md §6 when their tags differ beyond the lowest bit; and the particle size
    d = (m/rho)^(1/3) of the touching test of §6."""
    for i in range(n):
        rho = source.density[i]
        mu = table[source.material[i], mat.SHEAR] * ti.cast(source.failed[i] == 0, float)
        z_l, z_t = impedances(rho, source.sound_speed[i], mu)
        p = source.pressure[i]
        s = source.deviatoric_stress[i]
        out.stress[i] = ti.Vector([s[0] - p, s[1] - p, s[2] - p, s[3], s[4], s[5]])
        out.impedance_volume[i] = ti.Vector([z_l, z_t, source.mass[i] / rho])
        out.particle_size[i] = ti.pow(source.mass[i] / rho, 1.0 / 3.0)
        out.inverse_density_squared[i] = 1.0 / (rho * rho)
        k = NO_SHEAR_LIMIT
        if ti.static(shear_limited):
            m = source.material[i]
            if table[m, mat.STRENGTH] != mat.STRENGTH_NONE:
                y = mat.yield_stress(table, m, source.plastic_strain[i], source.strain_rate[i], source.thermal_energy[i])
                k = ti.min(y * (1.0 / ti.sqrt(3.0)), NO_SHEAR_LIMIT)
        out.shear_strength[i] = k
        out.pair_tag[i] = source.failed[i] + 2 * source.body[i] * separate_bodies
        if ti.static(artificial_stress):
            sigma = symmetric_matrix(s) - p * ti.Matrix.identity(float, 3)
            values, vectors = symmetric_eigen(sigma)
            principal = ti.Matrix.zero(float, 3, 3)
            for a in ti.static(range(3)):
                if values[a] > 0.0:
                    principal[a, a] = -artificial_stress_epsilon * values[a] / (rho * rho)
            r = vectors @ principal @ vectors.transpose()
            out.artificial_stress_tensor[i] = ti.Vector([r[0, 0], r[1, 1], r[2, 2], r[0, 1], r[1, 2], r[0, 2]])
