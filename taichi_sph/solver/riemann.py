"""The inter-particle contact of the Riemann and hybrid schemes (physics.md §3.2): impedances,
the acoustic contact solution of Parshikov & Medin (2002) with the plastic limit on its shear
traction, and the linear reconstruction of the contact's velocities (docs/numerics.md).
The no-tension and Coulomb rules of failed pairs and of contacts between bodies (physics.md
§1.1, §1.2) act on the acoustic solution here. Pure ti.funcs of one pair; the pair loop that
calls them is in schemes.py."""

import taichi as ti

from taichi_sph.solver import materials as mat

NO_SHEAR_LIMIT = 1.0e15   # [Pa] stands in for "no limit" (its square stays finite in f32)


@ti.func
def impedances(density, sound_speed, shear_modulus):
    """Z_l = rho C_l (materials.longitudinal_sound_speed) and Z_t = rho C_t = sqrt(mu rho)."""
    z_l = density * mat.longitudinal_sound_speed(sound_speed, shear_modulus, density)
    z_t = ti.sqrt(shear_modulus * density)
    return z_l, z_t


@ti.func
def acoustic_contact(e, u_i, t_i, z_l_i, z_t_i, u_k, t_k, z_l_k, z_t_k, either_failed, contact,
                     friction, shear_limit):
    """Acoustic solution of the contact problem between i (left) and k (right) along e = e_R
    (Parshikov & Medin 2002; physics.md §3.2). `t_i = sigma_i e` is particle i's traction.

        u^R*    = (Z_l,i u_i^R + Z_l,k u_k^R + s_k^RR - s_i^RR) / (Z_l,i + Z_l,k)
        s^RR*   = (Z_l,k s_i^RR + Z_l,i s_k^RR + Z_l,i Z_l,k (u_k^R - u_i^R)) / (Z_l,i + Z_l,k)
    and the same across e_R with Z_t; Z_t,i + Z_t,k = 0 gives averaged transverse velocity and
    no shear traction.
    A pair with a failed particle (`either_failed`) carries pressure only: s^RR* <- min(s^RR*, 0)
    and no shear traction (physics.md §1.1, last paragraph).
    A pair of particles of different bodies (`contact`, physics.md §1.2) carries no tension,
    s^RR* <- min(s^RR*, 0), and a shear traction of at most friction * |s^RR*| (Coulomb with
    mu_f = `friction`, the shear vector (S and T together) scaled back, its direction kept).
    Plastic limit (not in physics.md; docs/numerics.md): the shear traction is scaled back to
    |t*_t| <= shear_limit = min(k_i, k_k), k = Y/sqrt(3) the shear yield stress, the largest shear
    traction a von Mises material transmits on any plane. The limits combine: the smallest acts.
    The contact velocity u* stays the acoustic one in every case (a limited traction changes
    how the pair's heat is shared between i and k, not the pair's total energy).
    Returns (contact velocity u*, contact traction t*)."""
    u_i_r = u_i.dot(e)
    u_k_r = u_k.dot(e)
    t_i_r = t_i.dot(e)
    t_k_r = t_k.dot(e)
    inv_sum = 1.0 / (z_l_i + z_l_k)          # one division, several products (no arcp in Taichi)
    u_star_r = (z_l_i * u_i_r + z_l_k * u_k_r + t_k_r - t_i_r) * inv_sum
    t_star_r = (z_l_k * t_i_r + z_l_i * t_k_r + z_l_i * z_l_k * (u_k_r - u_i_r)) * inv_sum
    if either_failed or contact:
        t_star_r = ti.min(t_star_r, 0.0)
    # Coulomb: |t*_t| <= mu_f |s^RR*| for a contact; a select, not a branch: `friction` reaches
    # here as a load of the params array, and a load under a branch keeps LLVM from
    # vectorising the batched pair loop (docs/performance.md, "AVX2")
    limit = ti.select(contact, ti.min(shear_limit, friction * (-t_star_r)), shear_limit)
    if either_failed:
        limit = 0.0
    u_i_t = u_i - u_i_r * e
    u_k_t = u_k - u_k_r * e
    t_i_t = t_i - t_i_r * e
    t_k_t = t_k - t_k_r * e
    u_star_t = 0.5 * (u_i_t + u_k_t)
    t_star_t = ti.Vector([0.0, 0.0, 0.0])
    zt_sum = z_t_i + z_t_k
    if zt_sum > 0.0:
        inv_t = 1.0 / zt_sum
        u_star_t = (z_t_i * u_i_t + z_t_k * u_k_t + t_k_t - t_i_t) * inv_t
        t_star_t = (z_t_k * t_i_t + z_t_i * t_k_t + z_t_i * z_t_k * (u_k_t - u_i_t)) * inv_t
        shear2 = t_star_t.dot(t_star_t)
        if shear2 > limit * limit:
            t_star_t *= limit / ti.sqrt(shear2)
    return u_star_r * e + u_star_t, t_star_r * e + t_star_t



@ti.func
def limited_slope(slope, jump):
    """Vector minmod: the slope s scaled by clamp(s.d / s.s, 0, 1), d the pair's velocity jump.
    Like the scalar minmod(s, d) it gives s where s is shorter than d's projection on it, that
    projection's length where s is longer, and 0 where s opposes d, so the reconstructed jump
    never exceeds or reverses d (docs/numerics.md)."""
    ss = slope.dot(slope)
    factor = 0.0
    if ss > 0.0:
        factor = ti.min(ti.max(slope.dot(jump) / ss, 0.0), 1.0)
    return factor * slope


@ti.func
def reconstructed_velocities(dx, u_i, grad_i, u_k, grad_k):
    """MUSCL-type linear reconstruction of the contact's left and right velocities at the pair's
    midpoint (van Leer 1979; in Godunov SPH after Inutsuka 2002 and Cha & Whitworth 2003):
    u_L = u_i + phi_i / 2, u_R = u_k - phi_k / 2 with phi = limited_slope(L dx, u_k - u_i),
    L the particle's velocity gradient of the last rate evaluation and dx = x_k - x_i. In a
    linear velocity field u_R = u_L: the contact adds no dissipation there. Swapping i and k
    swaps u_L and u_R, so the pair terms stay antisymmetric."""
    jump = u_k - u_i
    phi_i = limited_slope(grad_i @ dx, jump)
    phi_k = limited_slope(grad_k @ dx, jump)
    return u_i + 0.5 * phi_i, u_k - 0.5 * phi_k
