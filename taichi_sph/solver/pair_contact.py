"""Which pairs of the pair loop are contact pairs (theory.md §6.1, §7.3), and a rigid wall's
Coulomb friction on a particle (theory.md §7.4): ti.funcs of one pair, which pair_loop._neighbour
calls."""

import taichi as ti

from taichi_sph.solver.schemes import CONTACT_BODIES, CONTACT_TOUCHING, CONTACT_WALL


@ti.func
def wall_friction_acceleration(friction, push, u_i, wall_normal, scale, z_t_i, shear_strength_i):
    """The Coulomb friction of a rigid wall on particle i from one of its wall-image pairs
    (theory.md §7.3, last paragraph; boundaries.py), as an acceleration against i's sliding
    velocity u_t (the wall is at rest): magnitude min(mu_f push, scale k_i, scale Z_t,i |u_t|),
    push = the pair's normal acceleration away from the wall, scale = 2 m_k |W'|/(rho_i rho_k),
    k_i = shear_strength_i: the contact's t_f = min(mu_f |sigma_n|, k, Z_t_bar |s|) with
    Z_t_bar = Z_t,i for a rigid wall, so a slow particle is brought to rest, not pushed
    backwards. Zero when i does not slide or the pair does not push."""
    slide = u_i - u_i.dot(wall_normal) * wall_normal
    speed = slide.norm()
    result = ti.Vector([0.0, 0.0, 0.0])
    if speed > 0.0 and push > 0.0:
        magnitude = ti.min(ti.min(friction * push, scale * shear_strength_i), scale * z_t_i * speed)
        result = -magnitude / speed * slide
    return result


# compute_rates' `has_images` (and the traversal's `mirrored`): no image, mirror images, mirror
# images with a wall of rule "mirror" among them (model.Model.image_level)
NO_IMAGES, IMAGES, MIRROR_RULE_WALLS = 0, 1, 2


@ti.func
def contact_bits(mirrored: ti.template(), image, particle, tag_k, u_k, sigma_k, e, r, size_k):
    """(the pair's schemes.CONTACT_* bits, different, wall) of particle i and neighbour k (its
    ghost through `image` when `mirrored`: IMAGES or MIRROR_RULE_WALLS), theory.md §6.1:
    different bodies by the pair tags;
    a rigid wall's image pair is a contact pair too, unless the wall's rule is "mirror" and the
    pair is pressed (neither side in tension along e_R, and both compressed or the pair closing:
    then the mirror problem's ordinary pair, boundaries.py); touching when r < (d_i + d_k)/2."""
    different = (tag_k >> 1) != (particle.tag >> 1)
    wall = False
    if ti.static(mirrored):
        wall = image.is_wall != 0
    # only scenes with a wall of rule "mirror" compile this (mirrored == MIRROR_RULE_WALLS):
    # with it, scenes without such a wall disagreed with the CPU on Vulkan (lavapipe) by 1 %
    # of the stress, although it never ran there (tests/test_vulkan_agreement.py)
    if ti.static(mirrored == MIRROR_RULE_WALLS):
        if wall and image.wall_mirror != 0:          # rule "mirror": is the pair pressed?
            normal_i = e.dot(particle.side.sigma @ e)
            normal_k = e.dot(sigma_k @ e)
            closing = (u_k - particle.side.u).dot(e) < 0.0
            if normal_i <= 0.0 and normal_k <= 0.0 and \
                    (closing or (normal_i < 0.0 and normal_k < 0.0)):
                wall = False
    different = different or wall
    touching = r < 0.5 * (particle.size + size_k)     # r < r_c (theory.md §6.5)
    contact = ti.cast(different, ti.i32) * CONTACT_BODIES + \
        ti.cast(different and touching, ti.i32) * CONTACT_TOUCHING + \
        ti.cast(wall, ti.i32) * CONTACT_WALL
    return contact, different, wall
