"""The inter-particle contact of the Riemann and hybrid schemes (theory.md §5.2): impedances,
the acoustic contact solution of Parshikov & Medin (2002) with the plastic limit on its shear
traction, its normal part for the contact pairs of theory.md §6 (closed or open), the Coulomb
friction of contacts between bodies (§6, the same in the classic and the Riemann form), and
the limited linear reconstruction of the contact's velocities and tractions at the pair's
midpoint (§5.5).
Pure ti.funcs: `impedances` of one particle (for schemes.pair_inputs), the others of one pair
(for schemes' pair terms, which pair_loop.py sums)."""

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
def acoustic_contact(e, u_i, t_i, z_l_i, z_t_i, u_k, t_k, z_l_k, z_t_k, shear_limit):
    """Acoustic solution of the contact problem between i (left) and k (right) along e = e_R
    (Parshikov & Medin 2002; theory.md §5.2) for an ordinary pair (one body, both intact).
    `t_i = sigma_i e` is particle i's traction (reconstructed at the midpoint, or not).

        u^R*    = (Z_l,i u_i^R + Z_l,k u_k^R + s_k^RR - s_i^RR) / (Z_l,i + Z_l,k)
        s^RR*   = (Z_l,k s_i^RR + Z_l,i s_k^RR + Z_l,i Z_l,k (u_k^R - u_i^R)) / (Z_l,i + Z_l,k)
    and the same across e_R with Z_t; Z_t,i + Z_t,k = 0 gives averaged transverse velocity and
    no shear traction.
    Plastic limit (not in the specification; theory.md §5.6): the shear traction is scaled back to
    |t*_t| <= shear_limit = min(k_i, k_k), k = Y/sqrt(3) the shear yield stress, the largest shear
    traction a von Mises material transmits on any plane. The contact velocity u* stays the
    acoustic one (a limited traction changes how the pair's heat is shared between i and k,
    not the pair's total energy). Contact pairs (theory.md §6) use `normal_contact` and
    `friction_traction` instead.
    Returns (contact velocity u*, contact traction t*)."""
    u_star_r, t_star_r = normal_contact(e, u_i, t_i, z_l_i, u_k, t_k, z_l_k)
    u_i_t = u_i - u_i.dot(e) * e
    u_k_t = u_k - u_k.dot(e) * e
    t_i_t = t_i - t_i.dot(e) * e
    t_k_t = t_k - t_k.dot(e) * e
    u_star_t = 0.5 * (u_i_t + u_k_t)
    t_star_t = ti.Vector([0.0, 0.0, 0.0])
    zt_sum = z_t_i + z_t_k
    if zt_sum > 0.0:
        inv_t = 1.0 / zt_sum
        u_star_t = (z_t_i * u_i_t + z_t_k * u_k_t + t_k_t - t_i_t) * inv_t
        t_star_t = (z_t_k * t_i_t + z_t_i * t_k_t + z_t_i * z_t_k * (u_k_t - u_i_t)) * inv_t
        shear2 = t_star_t.dot(t_star_t)
        if shear2 > shear_limit * shear_limit:
            t_star_t *= shear_limit / ti.sqrt(shear2)
    return u_star_r * e + u_star_t, t_star_r * e + t_star_t


@ti.func
def normal_contact(e, u_i, t_i, z_l_i, u_k, t_k, z_l_k):
    """The normal part of the acoustic solution (theory.md §5.2): (u^R*, sigma^RR*) from the
    two sides' normal velocities and normal tractions along e = e_R. A contact pair (theory.md
    §6) is closed when sigma^RR* < 0 (the acoustic solution presses the two sides together)
    and open otherwise."""
    u_i_r = u_i.dot(e)
    u_k_r = u_k.dot(e)
    t_i_r = t_i.dot(e)
    t_k_r = t_k.dot(e)
    inv_sum = 1.0 / (z_l_i + z_l_k)          # one division, several products (no arcp in Taichi)
    u_star_r = (z_l_i * u_i_r + z_l_k * u_k_r + t_k_r - t_i_r) * inv_sum
    t_star_r = (z_l_k * t_i_r + z_l_i * t_k_r + z_l_i * z_l_k * (u_k_r - u_i_r)) * inv_sum
    return u_star_r, t_star_r


@ti.func
def friction_traction(friction, normal_traction, shear_limit, z_t_i, z_t_k, slip):
    """Coulomb friction of a contact pair of two bodies (theory.md §6), the same in the
    classic and the Riemann form: t_f = min(mu_f |sigma_n|, k_ik, Z_t_bar |s|) s/|s|, with
    sigma_n the pair's normal traction (<= 0), k_ik = min(k_i, k_k) (`shear_limit`),
    Z_t_bar = Z_t,i Z_t,k / (Z_t,i + Z_t,k) (the traction that stops the slip acoustically) and
    s = the tangential part of u_k - u_i (`slip`). t_f acts on i towards k's sliding velocity;
    its heat, |t_f| |s| per unit of the pair's scale, is shared equally (pair_rates). Returns
    (t_f, |t_f| |s|). Select-only (no branch on a load) so that the batched loop vectorises."""
    speed = ti.sqrt(slip.dot(slip))
    z_sum = z_t_i + z_t_k
    z_bar = z_t_i * z_t_k / ti.max(z_sum, 1.0e-30)
    magnitude = ti.min(ti.min(friction * ti.abs(normal_traction), shear_limit), z_bar * speed)
    scale = ti.select(speed > 0.0, magnitude / ti.max(speed, 1.0e-30), 0.0)
    return scale * slip, magnitude * speed


@ti.func
def limited_slope(slope, jump):
    """Vector minmod: the slope s scaled by clamp(s.d / s.s, 0, 1), d the pair's velocity jump.
    Like the scalar minmod(s, d) it gives s where s is shorter than d's projection on it, that
    projection's length where s is longer, and 0 where s opposes d, so the reconstructed jump
    never exceeds or reverses d (theory.md §5.5)."""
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
    left, right = reconstructed(u_i, grad_i @ dx, u_k, grad_k @ dx)
    return left, right


@ti.func
def reconstructed(value_i, increment_i, value_k, increment_k):
    """The limited linear reconstruction of one quantity (a velocity or a traction vector) at the
    pair's midpoint: value_i + phi_i / 2 and value_k - phi_k / 2, phi = limited_slope(increment,
    value_k - value_i), `increment` the particle's gradient applied to dx = x_k - x_i."""
    jump = value_k - value_i
    phi_i = limited_slope(increment_i, jump)
    phi_k = limited_slope(increment_k, jump)
    return value_i + 0.5 * phi_i, value_k - 0.5 * phi_k
