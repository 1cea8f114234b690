"""The pair loop (theory.md §5): for every particle, the neighbours within 2 h_ik on the dense
grid (neighbours.py) and in the mirror images of the symmetry planes and walls (boundaries.py),
each pair's terms from schemes.pair_rates summed into the particle's rates.

Two traversals of the same cells in the same order: the CPU one batches the accepted neighbours
of a row of cells (`batch`, `pad` of defaults.NEIGHBOURS) so that the pair terms run over a
dense block, the GPU one (batch 0) evaluates each pair as it is found; tests/
test_pair_loop_paths.py checks both against brute force."""

import taichi as ti

from taichi_sph.scene import defaults
from taichi_sph.solver import boundaries
from taichi_sph.solver.kernel import kernel_derivative
from taichi_sph.solver.pair_contact import contact_bits, wall_friction_acceleration
from taichi_sph.solver.state import particle_argpack
from taichi_sph.solver.slopes import pair_increments, pair_slopes, slope_rows, velocity_rows
from taichi_sph.solver.neighbours import (GR_EDGE, GR_RADIUS, continuous_cell_coordinates,
                                         row_slots, stencil_rows)
from taichi_sph.solver.schemes import (PATH_ALL, PATH_CONTACT, PATH_ORDINARY, PairInputs,
                                      pair_geometry, pair_rates, pair_side, symmetric_matrix)


@ti.func
def _accepted(k, query, h_i, position: ti.template(), smoothing_length: ti.template()):
    """1 when particle k lies within the support 2 h_ik of `query` (and not on it), else 0."""
    offset = position[k] - query
    r2 = offset.dot(offset)
    support = h_i + smoothing_length[k]               # 2 h_ik
    return ti.cast(r2 > 0.0, ti.i32) & ti.cast(r2 < support * support, ti.i32)


@ti.func
def loop_particle(x, side, tag, h, beta, shear_strength, size, slopes):
    """Particle i as the pair loop carries it to each of its pairs: position, its
    schemes.pair_side, pair_tag (failed + 2 body), h_i, beta_i, shear strength k_i, size d_i
    (theory.md §6) and its slopes of the last evaluation (slopes.py; zeros without
    reconstruction)."""
    return ti.Struct(x=x, side=side, tag=tag, h=h, beta=beta, shear_strength=shear_strength,
                     size=size, slopes=slopes)


@ti.func
def mirror_image(query, reflection, shift, is_wall, wall_normal, wall_friction, wall_mirror):
    """Where particle i looks for neighbours: `query` (x_i itself, or its mirror image through
    a symmetry plane or wall), the image's reflection and shift (a neighbour k counts as its
    ghost reflection @ x_k + shift), and for a rigid wall's image its normal, Coulomb
    coefficient and rule (wall_mirror: rule "mirror"; boundaries.py)."""
    return ti.Struct(query=query, reflection=reflection, shift=shift, is_wall=is_wall,
                     wall_normal=wall_normal, wall_friction=wall_friction, wall_mirror=wall_mirror)


@ti.func
def sums(rows: ti.template()):
    """Particle i's sums over its pairs, zero: d rho/dt, du/dt, de/dt, its slopes (L; under the
    tractions' reconstruction the stress gradient below it: `rows` = slopes.slope_rows), the
    moment matrix of theory.md §2.4 and the neighbour count."""
    return ti.Struct(density_rate=0.0, acceleration=ti.Vector([0.0, 0.0, 0.0]),
                     energy_rate=0.0, slopes=ti.Matrix.zero(float, rows, 3),
                     moment=ti.Matrix.zero(float, 3, 3), count=0)


@ti.func
def _neighbour(scheme: ti.template(), artificial_stress: ti.template(), reconstruct: ti.template(),
               path: ti.template(), correct: ti.template(), mirrored: ti.template(),
               params: ti.template(),
               gradient: ti.template(), hot: ti.template(), pairs: ti.template(),
               k, weight, image, particle):
    """Rates contributed to `particle` i (loop_particle) by the accepted neighbour k (by its
    ghost through `image`, a mirror_image, when `mirrored`), times `weight` (1; 0 gives exact
    zeros, for padding), and (`correct`) its term of the moment matrix of theory.md §2.4,
    V_k (x_k - x_i) (x) grad_i W_ik.
    The pair's contact bits (schemes.CONTACT_*, theory.md §6): different bodies (by the
    pair tags; a rigid wall's image always), touching when r < (d_i + d_k)/2 with the particle
    sizes d of pair_inputs, and the wall, whose friction is added here.
    With `reconstruct` i's slopes and the neighbour's `gradient` (L, 3x3, and under the
    tractions' reconstruction the stress gradient below it, 9x3: theory.md §5.5) are applied
    to x_ik (an image's rotated by its reflection), and the pair's own term of i's slopes, the
    stress gradient's V_k (sigma_k - sigma_i) (x) grad_i W_ik over ordinary pairs, is returned
    below L's."""
    side_i = particle.side
    x_k = hot.position[k]
    x_ik = x_k - image.query                          # = x_k - x_i for a real neighbour
    r2 = x_ik.dot(x_ik)
    support = particle.h + hot.smoothing_length[k]    # 2 h_ik
    u_k = hot.velocity[k]
    sigma_k = symmetric_matrix(pairs.stress[k])
    r_k = ti.Matrix.zero(float, 3, 3)
    if ti.static(artificial_stress):
        r_k = symmetric_matrix(pairs.artificial_stress_tensor[k])
    offset_k = x_ik
    if ti.static(mirrored):                           # neighbour seen through the mirror
        reflection = image.reflection
        x_ik = reflection @ x_k + image.shift - particle.x
        r2 = x_ik.dot(x_ik)
        u_k = reflection @ u_k
        sigma_k = reflection @ sigma_k @ reflection.transpose()
        if ti.static(artificial_stress):
            r_k = reflection @ r_k @ reflection.transpose()
        offset_k = reflection.transpose() @ x_ik      # x_ik in the frame of the real particle k
    r = ti.sqrt(r2)
    e = x_ik * (1.0 / r)
    increment_i, increment_k = pair_increments(reconstruct, mirrored, gradient, k, particle.slopes,
                                               x_ik, offset_k, e, image.reflection)
    iv_k = pairs.impedance_volume[k]                  # (Z_l, Z_t, V)
    tag_i = particle.tag
    tag_k = pairs.pair_tag[k]                         # failed + 2 body (pair_inputs)
    contact, different, wall = contact_bits(mirrored, image, particle, tag_k, u_k, sigma_k, e, r,
                                             pairs.particle_size[k])
    rho_k = hot.density[k]
    side_k = pair_side(u_k, rho_k, rho_k * pairs.inverse_density_squared[k], hot.mass[k], iv_k[2],
                       sigma_k * pairs.inverse_density_squared[k], sigma_k, hot.sound_speed[k],
                       iv_k[0], iv_k[1], tag_k & 1, r_k)
    pair = pair_geometry(x_ik, r2, contact, 0.5 * support, 0.5 * (particle.beta + hot.beta[k]),
                         ti.min(particle.shear_strength, pairs.shear_strength[k]), increment_i,
                         increment_k, weight)
    p_rho, p_u, p_e, p_grad = pair_rates(scheme, artificial_stress, reconstruct, path, params,
                                         pair, side_i, side_k)
    abs_dw = -kernel_derivative(r, 0.5 * support) * weight      # |W'|, as pair_rates
    p_moment = ti.Matrix.zero(float, 3, 3)
    if ti.static(correct and path != PATH_CONTACT):   # once per pair: not in the contact pass
        p_moment = iv_k[2] * abs_dw * r * e.outer_product(e)       # V_k x_ik (x) |W'| e_R
    if ti.static(mirrored):
        if wall and image.wall_friction > 0.0:
            scale = 2.0 * abs_dw * iv_k[2] * side_i.inv_rho
            friction = wall_friction_acceleration(image.wall_friction,
                                                  p_u.dot(image.wall_normal), side_i.u,
                                                  image.wall_normal, scale, side_i.z_t,
                                                  particle.shear_strength)
            p_u += friction
            p_e -= side_i.u.dot(friction)         # the wall does no work: all of it is heat
    ordinary = not different and (tag_i & 1) == 0 and (tag_k & 1) == 0 and \
        ti.static(path != PATH_CONTACT)
    p_slopes = pair_slopes(reconstruct, p_grad, ordinary, iv_k[2], sigma_k - side_i.sigma,
                           abs_dw * e)
    return p_rho, p_u, p_e, p_slopes, p_moment


@ti.func
def _add(total, correct: ti.template(), p_rho, p_u, p_e, p_slopes, p_moment):
    """total (sums) plus one pair's terms (the moment matrix only when `correct`)."""
    total.density_rate += p_rho
    total.acceleration += p_u
    total.energy_rate += p_e
    total.slopes += p_slopes
    if ti.static(correct):
        total.moment += p_moment
    return total


@ti.func
def _visit(scheme: ti.template(), artificial_stress: ti.template(), reconstruct: ti.template(),
           correct: ti.template(), mirrored: ti.template(), batch: ti.template(),
           pad: ti.template(),
           params: ti.template(), gradient: ti.template(), grid: ti.template(),
           hot: ti.template(), pairs: ti.template(), image, particle, total):
    """`total` (sums) plus the pairs of `particle` i (loop_particle) with the particles near
    image.query (x_i itself, or its mirror image: then each particle k found counts as its
    ghost reflection @ x_k + shift; mirror_image). Candidates are visited row by row (z, then
    y), each row in slot order: x, then particle id.

    batch == 0 (GPU): each accepted candidate is evaluated at once. batch > 0 (CPU): the indices
    of accepted candidates are first collected (branch-free) into a local list of `batch`, which
    is then evaluated in one loop that LLVM vectorises; the list is padded to a multiple of `pad`
    with zero-weight copies of its first entry, so that no pair falls to a scalar remainder loop.
    That loop evaluates the ordinary pairs (schemes.PATH_ORDINARY); a second one, taken only
    where the list holds a contact pair (two bodies, a failed particle, a wall), adds the contact
    pairs (PATH_CONTACT): computed in the first, the contact terms cost every pair as much again
    (measured). Either way the neighbours are summed in a fixed order for every run (the two
    paths' orders differ by round-off: tests/test_pair_loop_paths.py)."""
    query = image.query
    h_i = particle.h
    tag_i = particle.tag
    t = continuous_cell_coordinates(query, grid.grid_real)
    y0, y1, z0, z1 = stencil_rows(t, grid.grid_real, grid.grid_int)
    if ti.static(batch == 0):
        for cz in range(z0, z1 + 1):
            for cy in range(y0, y1 + 1):
                begin, end = row_slots(t, cy, cz, grid.grid_real, grid.grid_int, grid.cell_start)
                for k in range(begin, end):
                    if _accepted(k, query, h_i, hot.position, hot.smoothing_length) != 0:
                        p_rho, p_u, p_e, p_slopes, p_moment = _neighbour(
                            scheme, artificial_stress, reconstruct, PATH_ALL, correct, mirrored,
                            params, gradient, hot, pairs, k, 1.0, image, particle)
                        total = _add(total, correct, p_rho, p_u, p_e, p_slopes, p_moment)
                        total.count += 1
    else:
        found = ti.Vector([0] * batch, ti.i32)
        ny = y1 - y0 + 1
        rows = ti.max(ny, 0) * ti.max(z1 - z0 + 1, 0)
        row = 0
        k = 0
        end = 0
        done = False
        while not done:
            m = 0
            while m < batch:                  # collect up to `batch` accepted candidates
                if k >= end:
                    if row >= rows:
                        done = True
                        break
                    k, end = row_slots(t, y0 + row % ny, z0 + row // ny, grid.grid_real,
                                       grid.grid_int, grid.cell_start)
                    row += 1
                else:
                    found[m] = k
                    m += _accepted(k, query, h_i, hot.position, hot.smoothing_length)
                    k += 1
            accepted = m
            total.count += accepted
            if m > 0:
                while m % pad != 0:
                    found[m] = found[0]
                    m += 1
            for j in range(m):               # the ordinary pairs (vectorised)
                p_rho, p_u, p_e, p_slopes, p_moment = _neighbour(
                    scheme, artificial_stress, reconstruct, PATH_ORDINARY, correct, mirrored,
                    params, gradient, hot, pairs, found[j], ti.cast(j < accepted, float),
                    image, particle)
                total = _add(total, correct, p_rho, p_u, p_e, p_slopes, p_moment)
            contacts = 0                      # the contact pairs, where the batch holds one
            for j in range(accepted):
                tag_k = pairs.pair_tag[found[j]]
                contacts += ti.cast((tag_k >> 1) != (tag_i >> 1) or ((tag_k | tag_i) & 1) != 0,
                                    ti.i32)
            if ti.static(mirrored):
                contacts += ti.cast(image.is_wall != 0, ti.i32) * accepted
            if contacts > 0:
                for j in range(m):
                    p_rho, p_u, p_e, p_slopes, p_moment = _neighbour(
                        scheme, artificial_stress, reconstruct, PATH_CONTACT, correct, mirrored,
                        params, gradient, hot, pairs, found[j], ti.cast(j < accepted, float),
                        image, particle)
                    total = _add(total, False, p_rho, p_u, p_e, p_slopes, p_moment)
    return total


# the per-particle 'hot' inputs compute_rates reads (state.LAYOUT group "hot", less pressure and
# failed, which reach it through pair_inputs' stress and pair_tag), in one argument pack.
# Its ndarrays still count one each against the Vulkan limit on array arguments
# (docs/taichi-notes.md). Only ndarray members: a scalar member annotated `float` is refused by
# Taichi 1.7.4 at pack creation.
HotInputs = particle_argpack(("position", "velocity", "density", "mass", "deviatoric_stress",
                              "sound_speed", "smoothing_length", "material", "beta"))
HOT_INPUTS = tuple(HotInputs.members)     # the ParticleState attribute of each member
# the rates compute_rates writes (state.LAYOUT group "rate"), in one pack likewise
Rates = particle_argpack(("density_rate", "acceleration", "internal_energy_rate",
                          "deviatoric_stress_rate", "strain_rate", "neighbour_count"))
RATES = tuple(Rates.members)
# what schemes.pair_inputs leaves for the pair loop: schemes.PairInputs (imported above)
# the neighbour grid's arrays the traversal reads (neighbours.NeighbourGrid)
GridArrays = ti.types.argpack(
    grid_real=ti.types.ndarray(dtype=float, ndim=1),
    grid_int=ti.types.ndarray(dtype=ti.i32, ndim=1),
    cell_start=ti.types.ndarray(dtype=ti.i32, ndim=1))
GRID_ARRAYS = tuple(GridArrays.members)


@ti.kernel
def compute_rates(scheme: ti.template(), artificial_stress: ti.template(), reconstruct: ti.template(),
                  correct: ti.template(), has_images: ti.template(), batch: ti.template(), pad: ti.template(), n: ti.i32,
                  hot: HotInputs, pairs: PairInputs,
                  params: ti.types.ndarray(dtype=float, ndim=1),
                  grid: GridArrays,
                  images: ti.types.ndarray(dtype=float, ndim=2), n_images: ti.i32,
                  rates: Rates,
                  gradient: ti.types.ndarray(ndim=1), gradient_new: ti.types.ndarray(ndim=1),
                  process: ti.types.ndarray(dtype=ti.i32, ndim=1), rank: ti.i32):
    """Rates of every particle owned by process `rank` (all of them in a single-process run;
    a decomposed run's halo copies only serve as neighbours) (one thread each, gather only): its pairs with the real particles
    near it, then (`has_images`) with the ghosts of each mirror image (boundaries.py); then the
    Jaumann stress rate of theory.md §3.1: dS/dt = 2 mu (eps_dot - tr(eps_dot)/3 I) + Omega S - S Omega.
    Needs `pair_inputs` of the current state in stress, impedance_volume, inverse_density_squared,
    shear_strength, pair_tag (failed + 2 body: the failed flags and, for contact, the bodies)
    and particle_size. With `reconstruct`, the pairs read the slopes of the last evaluation
    from `gradient` (slopes.py: L, and the stress gradient under the tractions' reconstruction)
    and this evaluation's go to `gradient_new`, which `store_slopes` copies over once all pairs
    are done. Its array arguments stay under the Vulkan limit (docs/taichi-notes.md). In one
    pass over its neighbours: a particle's own pairs, those of each mirror image, and the
    finishing of its rates (theory.md §5, §8)."""
    # the grid's search radius (>= 2 h_max, neighbours.py): a mirror image farther than twice
    # it from the particle holds no ghost within 2 h_ik of it
    support = grid.grid_real[GR_EDGE] * grid.grid_real[GR_RADIUS]
    for i in range(n):
        if process[i] != rank:
            continue
        x_i = hot.position[i]
        rho_i = hot.density[i]
        tag_i = pairs.pair_tag[i]
        failed_i = tag_i & 1
        s_i = symmetric_matrix(hot.deviatoric_stress[i])
        sigma_i = symmetric_matrix(pairs.stress[i])
        iv_i = pairs.impedance_volume[i]              # (Z_l, Z_t, V)
        mu_i = iv_i[1] * iv_i[1] / rho_i              # Z_t^2 / rho (0 for a failed particle)
        r_i = ti.Matrix.zero(float, 3, 3)
        if ti.static(artificial_stress):
            r_i = symmetric_matrix(pairs.artificial_stress_tensor[i])
        slopes_i = ti.Matrix.zero(float, ti.static(slope_rows(reconstruct)), 3)   # slopes.py
        if ti.static(reconstruct):
            slopes_i = gradient[i]
        side_i = pair_side(hot.velocity[i], rho_i, 1.0 / rho_i, hot.mass[i], iv_i[2],
                           sigma_i * pairs.inverse_density_squared[i], sigma_i,
                           hot.sound_speed[i], iv_i[0], iv_i[1], failed_i, r_i)
        particle = loop_particle(x_i, side_i, tag_i, hot.smoothing_length[i], hot.beta[i],
                                 pairs.shear_strength[i], pairs.particle_size[i], slopes_i)
        zero3 = ti.Vector([0.0, 0.0, 0.0])
        itself = mirror_image(x_i, ti.Matrix.identity(float, 3), zero3, 0, zero3, 0.0, 0)
        total = _visit(scheme, artificial_stress, reconstruct, correct, False, batch, pad, params,
                       gradient, grid, hot, pairs, itself, particle,
                       sums(ti.static(slope_rows(reconstruct))))
        if ti.static(has_images):
            for g in range(n_images):         # mirror images, in table order
                reflection = boundaries.image_reflection(images, g)
                shift = boundaries.image_shift(images, g)
                query = reflection @ x_i + shift
                if (query - x_i).norm() < 2.0 * support:
                    image = mirror_image(query, reflection, shift,
                                         boundaries.image_is_wall(images, g),
                                         boundaries.image_wall_normal(images, g),
                                         boundaries.image_wall_friction(images, g),
                                         boundaries.image_wall_mirror(images, g))
                    total = _visit(scheme, artificial_stress, reconstruct, correct, has_images, batch,
                                   pad, params, gradient, grid, hot, pairs, image, particle,
                                   total)
        moment = total.moment
        slopes = total.slopes
        rates.density_rate[i] = total.density_rate
        rates.acceleration[i] = total.acceleration
        rates.internal_energy_rate[i] = total.energy_rate
        rates.neighbour_count[i] = total.count
        if ti.static(correct):    # theory.md §2.4: L <- L B, B = moment^-1; B = I if ill-conditioned
            trace = moment.trace()
            smallest = 4.0 * moment.determinant() / ti.max(trace * trace, 1.0e-30)  # <= lambda_min
            if smallest >= ti.static(defaults.SOLVER["gradient_correction_min_eigenvalue"]):
                slopes = slopes @ moment.inverse()
        grad_u = ti.Matrix.zero(float, 3, 3)
        if ti.static(reconstruct):
            gradient_new[i] = slopes
        if ti.static(slope_rows(reconstruct) == 9):
            grad_u = velocity_rows(slopes)
        else:
            grad_u = slopes
        strain = 0.5 * (grad_u + grad_u.transpose())
        spin = 0.5 * (grad_u - grad_u.transpose())
        deviatoric_strain = strain - strain.trace() / 3.0 * ti.Matrix.identity(float, 3)
        rate = 2.0 * mu_i * deviatoric_strain + spin @ s_i - s_i @ spin
        if failed_i != 0:
            rate = ti.Matrix.zero(float, 3, 3)
        rates.deviatoric_stress_rate[i] = ti.Vector([rate[0, 0], rate[1, 1], rate[2, 2],
                                               rate[0, 1], rate[1, 2], rate[0, 2]])
        dd = 0.0
        for a, b in ti.static(ti.ndrange(3, 3)):
            dd += deviatoric_strain[a, b] * deviatoric_strain[a, b]
        rates.strain_rate[i] = ti.sqrt(2.0 / 3.0 * dd)




@ti.kernel
def store_slopes(n: ti.i32, gradient: ti.types.ndarray(ndim=1),
                 gradient_new: ti.types.ndarray(ndim=1)):
    """slopes <- slopes_new (the reconstruction's slopes of the next evaluation)."""
    for i in range(n):
        gradient[i] = gradient_new[i]
