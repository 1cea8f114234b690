"""The four SPH schemes of physics.md §3: the per-pair terms (`pair_rates`) and the
per-particle inputs of the pair loop (`pair_inputs`); the loop itself is pair_loop.py.

All four share the kernel, neighbour grid, EOS and strength; they differ only in the pair terms:
- classic (Libersky & Petschek 1991; physics.md §3.1, with the energy equation's -1/2 that makes
  energy conserve pairwise);
- riemann: Parshikov & Medin (2002) inter-particle contact — the acoustic Riemann solution in the
  pair frame (e_R, e_S, e_T) with longitudinal impedances along e_R and transverse ones across it
  (physics.md §3.2; riemann.py), with the plastic limit on its shear traction and the linear
  reconstruction of its velocities (docs/numerics.md; solver `contact_shear_limit`, `reconstruction`);
- viscosity: classic plus Monaghan's (1992) artificial viscosity Pi_ik (physics.md §3.3);
- hybrid: (1 - beta) classic + beta Riemann for every rate (physics.md §3.4); beta is a per-particle
  field and the pair uses beta_ik = (beta_i + beta_k)/2 so that the pair terms stay antisymmetric.
Optionally Monaghan-Gray artificial stress (Gray, Monaghan & Swift 2001, eq. 24-30).

Pairs that carry pressure only (physics.md revision 2): a pair with a failed particle (§1.1, last
paragraph) and a contact pair, two particles of different bodies (§1.2, solver contact="sliding";
"welded" makes every pair an ordinary one). In the classic and viscosity terms both stresses of
such a pair are -max(p, 0) I; in the Riemann term riemann.acoustic_contact drops the tension and
the shear (failed pair) or limits the shear to Coulomb friction (contact pair); a contact pair's
velocity gradient L keeps only the normal part of its velocity difference. In hybrid these rules
act on both halves (docs/numerics.md). The body of each particle reaches the pair loop packed
with its failed flag in one int, pair_tag = failed + 2 body (see `pair_inputs`): compute_rates
takes no extra array for it (lavapipe/Vulkan breaks at ~32 array arguments per kernel).

Pairs use h_ik = (h_i + h_k)/2. Every pair term is antisymmetric, so linear momentum is conserved
to round-off and total energy sum m (u^2/2 + e) up to time-integration error.
"""

import itertools

import taichi as ti

from taichi_sph.solver import materials as mat
from taichi_sph.solver.kernel import kernel_derivative, kernel_value
from taichi_sph.solver.linalg import symmetric_eigen
from taichi_sph.solver.riemann import NO_SHEAR_LIMIT, acoustic_contact, impedances, reconstructed_velocities

CLASSIC, RIEMANN, VISCOSITY, HYBRID = 0, 1, 2, 3
SCHEME_IDS = {"classic": CLASSIC, "riemann": RIEMANN, "viscosity": VISCOSITY, "hybrid": HYBRID}
# Not a scheme (no scene can name it): the pair loop's floor that the benchmark times
# (bench_timing.py, docs/performance.md): the same traversal with the continuity term alone.
DENSITY_ONLY = 4
# Entries of the scheme parameter array (model.Model.parameter_table), in order
_entry = itertools.count()
P_AV_ALPHA = next(_entry)           # Monaghan's alpha of the artificial viscosity (§3.3)
P_AV_BETA = next(_entry)            # Monaghan's beta
P_AS_EXPONENT = next(_entry)        # artificial-stress exponent n (Gray, Monaghan & Swift 2001)
P_AS_Q0 = next(_entry)              # W(dx)/W(0) argument q0 = 1/h_factor
P_CONTACT_FRICTION = next(_entry)   # Coulomb friction mu_f of contacts between bodies (§1.2)
N_PARAMS = next(_entry)


@ti.func
def symmetric_matrix(s):
    """3x3 matrix of a symmetric tensor stored as (xx, yy, zz, xy, yz, xz)."""
    return ti.Matrix([[s[0], s[3], s[5]], [s[3], s[1], s[4]], [s[5], s[4], s[2]]])


@ti.func
def pair_rates(scheme: ti.template(), artificial_stress: ti.template(), reconstruct: ti.template(),
               params: ti.template(), dx, r2, u_i, rho_i, inv_rho_i, a_i, sigma_i, c_i, z_l_i, z_t_i, failed_i, r_i,
               u_k, rho_k, m_k, volume_k, a_k, sigma_k, c_k, z_l_k, z_t_k, failed_k, r_k, contact, h,
               beta, shear_limit, grad_i, grad_k, weight):
    """Contribution of neighbour k to particle i's rates (d rho, du, de, L), physics.md §3.
    dx = x_k - x_i, r2 = |dx|^2 > 0; a = sigma / rho^2; volume_k = m_k / rho_k. Every term is
    proportional to |W'|, which `weight` multiplies; shear_limit bounds the contact shear traction;
    grad_i, grad_k are the velocity gradients of the contact's reconstruction (`reconstruct`).
    failed_i, failed_k, contact: 0 or 1; contact = 1 for particles of different bodies in contact
    (physics.md §1.2), whose Coulomb coefficient is params[P_CONTACT_FRICTION]. A pair with a
    failed particle or a contact pair carries pressure only (module docstring):
    -max(p, 0) I / rho^2 = min(tr(a)/3, 0) I, and no artificial stress (it counters tension,
    which such a pair does not carry).
    One function whose length is the physics: the four schemes' pair terms of physics.md §3
    side by side, so that the hybrid blends exactly the classic and Riemann terms."""
    r = ti.sqrt(r2)
    e = dx * (1.0 / r)
    either_failed = failed_i != 0 or failed_k != 0
    pressure_only = either_failed or contact != 0
    abs_dw = -kernel_derivative(r, h) * weight
    grad_w = abs_dw * e                       # nabla_i W_ik = |W'| e_R
    d_rho = 0.0
    d_u = ti.Vector([0.0, 0.0, 0.0])
    d_e = 0.0
    grad_u = ti.Matrix.zero(float, 3, 3)
    relative = u_i - u_k
    if ti.static(scheme == DENSITY_ONLY):
        d_rho = m_k * relative.dot(grad_w)
    if ti.static(scheme != RIEMANN and scheme != DENSITY_ONLY):
        a = a_i + a_k                         # sigma_i / rho_i^2 + sigma_k / rho_k^2
        if pressure_only:                     # -(max(p_i, 0)/rho_i^2 + max(p_k, 0)/rho_k^2) I
            a = (ti.min(a_i.trace(), 0.0) + ti.min(a_k.trace(), 0.0)) * (1.0 / 3.0) * \
                ti.Matrix.identity(float, 3)
        if ti.static(scheme == VISCOSITY):
            # Monaghan's Pi_ik, 0 for a receding pair: branch-free (mu_ik = 0 then, so Pi_ik =
            # +0 and a is unchanged to the bit), so that LLVM vectorises the batched pair loop
            # (a load of params under a branch stops it: docs/performance.md, "AVX2")
            approach = ti.min(relative.dot(-dx), 0.0)   # (u_i - u_k).(x_i - x_k), if < 0
            mu_ik = h * approach / (r2 + 0.01 * h * h)
            pi_ik = (-params[P_AV_ALPHA] * 0.5 * (c_i + c_k) * mu_ik
                     + params[P_AV_BETA] * mu_ik * mu_ik) / (0.5 * (rho_i + rho_k))
            a -= pi_ik * ti.Matrix.identity(float, 3)
        force = a @ grad_w
        d_rho = m_k * relative.dot(grad_w)
        d_u = m_k * force
        d_e = -0.5 * m_k * relative.dot(force)
        difference = -relative                # u_k - u_i; a contact pair: its normal part only
        if contact != 0:
            difference = difference.dot(e) * e
        grad_u = volume_k * difference.outer_product(grad_w)
    if ti.static(scheme == RIEMANN or scheme == HYBRID):
        u_left = u_i
        u_right = u_k
        if ti.static(reconstruct):
            u_left, u_right = reconstructed_velocities(dx, u_i, grad_i, u_k, grad_k)
        u_star, t_star = acoustic_contact(e, u_left, sigma_i @ e, z_l_i, z_t_i,
                                          u_right, sigma_k @ e, z_l_k, z_t_k,
                                          either_failed, contact != 0,
                                          params[P_CONTACT_FRICTION], shear_limit)
        scale = 2.0 * abs_dw * volume_k * inv_rho_i   # 2 m_k |W'| / (rho_i rho_k)
        slip = u_i - u_star
        rho_r = 2.0 * m_k * slip.dot(grad_w)
        u_r = scale * t_star
        e_r = -scale * slip.dot(t_star)
        difference_r = -slip                  # u*_ik - u_i; a contact pair: its normal part only
        if contact != 0:
            difference_r = difference_r.dot(e) * e
        grad_u_r = 2.0 * volume_k * difference_r.outer_product(grad_w)
        if ti.static(scheme == HYBRID):
            d_rho = (1.0 - beta) * d_rho + beta * rho_r
            d_u = (1.0 - beta) * d_u + beta * u_r
            d_e = (1.0 - beta) * d_e + beta * e_r
            grad_u = (1.0 - beta) * grad_u + beta * grad_u_r
        else:
            d_rho = rho_r
            d_u = u_r
            d_e = e_r
            grad_u = grad_u_r
    if ti.static(artificial_stress):
        # Gray, Monaghan & Swift (2001) eq. 24: (R_i + R_k) f^n, f = W(r)/W(dx)
        f = kernel_value(r, h) / kernel_value(params[P_AS_Q0] * h, h)
        force_as = (r_i + r_k) @ grad_w * ti.pow(f, params[P_AS_EXPONENT])
        if pressure_only:
            force_as = ti.Vector([0.0, 0.0, 0.0])
        d_u += m_k * force_as
        d_e += -0.5 * m_k * relative.dot(force_as)
    return d_rho, d_u, d_e, grad_u


@ti.kernel
def pair_inputs(artificial_stress: ti.template(), shear_limited: ti.template(), n: ti.i32,
                density: ti.types.ndarray(dtype=float, ndim=1),
                mass: ti.types.ndarray(dtype=float, ndim=1),
                pressure: ti.types.ndarray(dtype=float, ndim=1),
                deviatoric_stress: ti.types.ndarray(ndim=1),
                sound_speed: ti.types.ndarray(dtype=float, ndim=1),
                material: ti.types.ndarray(dtype=ti.i32, ndim=1),
                failed: ti.types.ndarray(dtype=ti.i32, ndim=1),
                plastic_strain: ti.types.ndarray(dtype=float, ndim=1),
                strain_rate: ti.types.ndarray(dtype=float, ndim=1),
                internal_energy: ti.types.ndarray(dtype=float, ndim=1),
                body: ti.types.ndarray(dtype=ti.i32, ndim=1), separate_bodies: ti.i32,
                table: ti.types.ndarray(dtype=float, ndim=2), artificial_stress_epsilon: float,
                stress: ti.types.ndarray(ndim=1), impedance_volume: ti.types.ndarray(ndim=1),
                inverse_density_squared: ti.types.ndarray(dtype=float, ndim=1),
                shear_strength: ti.types.ndarray(dtype=float, ndim=1),
                artificial_stress_tensor: ti.types.ndarray(ndim=1),
                pair_tag: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """Per-particle values every pair needs, computed once per rate evaluation (after the sort):
    sigma = -p I + S, (Z_l, Z_t, V = m/rho) with the impedances of physics.md §1 (mu = 0 for a
    failed particle), 1/rho^2, the shear yield stress k = Y/sqrt(3) that bounds the contact shear
    traction when `shear_limited` (else, and for a material without yield, NO_SHEAR_LIMIT),
    and, when enabled, the artificial stress R of Gray, Monaghan &
    Swift (2001), eq. 28-29: in the principal frame of sigma, R'_aa = -epsilon sigma'_aa / rho^2
    where sigma'_aa > 0 (tension), else 0; and pair_tag = failed + 2 body (body 0 for every
    particle unless `separate_bodies`, i.e. solver contact="welded" has no contact pairs), which
    compute_rates reads in place of the failed flags: two particles are a contact pair of
    physics.md §1.2 when their tags differ beyond the lowest bit."""
    for i in range(n):
        rho = density[i]
        mu = table[material[i], mat.SHEAR] * ti.cast(failed[i] == 0, float)
        z_l, z_t = impedances(rho, sound_speed[i], mu)
        p = pressure[i]
        s = deviatoric_stress[i]
        stress[i] = ti.Vector([s[0] - p, s[1] - p, s[2] - p, s[3], s[4], s[5]])
        impedance_volume[i] = ti.Vector([z_l, z_t, mass[i] / rho])
        inverse_density_squared[i] = 1.0 / (rho * rho)
        k = NO_SHEAR_LIMIT
        if ti.static(shear_limited):
            m = material[i]
            if table[m, mat.STRENGTH] != mat.STRENGTH_NONE:
                y = mat.yield_stress(table, m, plastic_strain[i], strain_rate[i], internal_energy[i])
                k = ti.min(y * (1.0 / ti.sqrt(3.0)), NO_SHEAR_LIMIT)
        shear_strength[i] = k
        pair_tag[i] = failed[i] + 2 * body[i] * separate_bodies
        if ti.static(artificial_stress):
            sigma = symmetric_matrix(s) - p * ti.Matrix.identity(float, 3)
            values, vectors = symmetric_eigen(sigma)
            principal = ti.Matrix.zero(float, 3, 3)
            for a in ti.static(range(3)):
                if values[a] > 0.0:
                    principal[a, a] = -artificial_stress_epsilon * values[a] / (rho * rho)
            r = vectors @ principal @ vectors.transpose()
            artificial_stress_tensor[i] = ti.Vector([r[0, 0], r[1, 1], r[2, 2], r[0, 1], r[1, 2], r[0, 2]])
