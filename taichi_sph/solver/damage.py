"""Nonlocal damage (theory.md §4; Pijaudier-Cabot & Bazant 1987, J. Eng. Mech. 113(10)).

The plastic strain increment that drives damage is averaged over the failure length l within
the particle's own body, over intact particles (i included):

    d eps_bar_i = sum_k V_k d eps_k W(r_ik, l/2) / sum_k V_k W(r_ik, l/2),
    D_i += d eps_bar_i / eps_f,i,   failure at D_i >= 1,

W the cubic spline of theory.md §2.2 with smoothing length l/2 (support l), eps_f,i from i's own
stress state (materials.damage_increment). Order in a step: the last constitutive update (radial
return gives d eps_p and, for materials with l = 0, the local damage) -> the average (its own
kernel, over the dense grid with a search radius of l) -> damage -> failure (S = 0, p >= 0).
Failed particles neither contribute nor accumulate.

Schedule (theory.md §4, `<solver damage_interval="n_D">`, default 1): the average, damage
and failure run at the steps n_D, 2 n_D, ... of the run's step count (Simulation._constitutive),
over plastic_strain_increment, the increments summed since the last average
(integrate.constitutive: restarted at the first step after one), with eps_f from the state at
that step; no damage accrues in between (a material with l > 0 has no local damage), and
plastic_strain_increment_average is 0 after a step without an average (a rate array: its slots
are not sorted with the particles, so a value left from the last average would follow its slot,
not its particle, and differ between a single-process and a decomposed run). The
increment is linear in d eps_p, so this moves failure by fewer than n_D steps. The step count
and the sums are checkpointed (Simulation.RESUME_ATTRIBUTES, state.LAYOUT): a resumed run keeps
the schedule's phase; every process of a decomposed run counts the same steps. n_D = 1 is the
average of every step, bitwise as before the setting.

Only particles within l of a particle that flowed plastically in the step need the traversal
(theory.md §4): elsewhere every term of the numerator is 0, so the average is 0 exactly. A
pass marks the cells of the damage grid that hold an intact particle with a nonzero increment,
and an exclusive prefix sum over the cells counts the marked cells before each (`plastic_cells`);
a particle then runs the traversal only if one of the rows of its stencil holds a marked cell
(two reads per row, over the same cells as the traversal: neighbours.row_cells_within), and no
particle runs it when no cell is marked (before impact, elastic phases). A particle that runs it
sums in the unchanged order; one that does not gets 0, which the traversal would give too
(0 / weights, or 0 without weights): the result is bitwise that of the full traversal.
Nor do particles whose own stress state adds no damage whatever the average (below the
triaxiality cut-off, or failure disabled: materials.accumulates_damage): their average is left
0, and accumulate_damage adds 0 for them either way, so the run is bitwise unchanged (the cube
at 1.2 mm, f64, 700 steps: every state array equal). On CPUs the contributors of a particle are
batched for LLVM's vectoriser as in the pair loop (average_plastic_increment).

The grid of the step's rate evaluation was built at the mid-step positions; the average needs
the end-of-step ones, so the cell lists are built again, without moving the particles (the
predictor of the next step reads the rates in their slots): the traversal gathers through the
grid's `order`, cells then particle id, which does not depend on the slot order, so a resumed
run sums in the same order.

In a domain-decomposed run (parallel/distributed.py) the halo copies of the rate evaluation hold mid-step
values, so the process drops them and exchanges a halo of width l_max (plus how far its particles
moved out of their boxes since the migration) first (DistributedSimulation.
refresh_halo_for_average), and bins its particles as the block of the single-process grid: each
owned particle sums the same terms in the same order as in one process, so the run stays bitwise
equal to a single-process one (tests/mpi/check_parallel.py, mode "nonlocal").
"""
import warnings

import taichi as ti

from taichi_sph.solver import kernel, materials as mat, runtime
from taichi_sph.solver.state import particle_argpack
from taichi_sph.solver.neighbours import (GI_CELLS, NeighbourGrid, cell_capacity,
                                         continuous_cell_coordinates, grid_bytes,
                                         row_cells_within, row_slots_within, scan_blocks,
                                         search_radius_cells, stencil_rows_within)


def check_failure_lengths(scene) -> bool:
    """Whether any body's material has failure_length l > 0 (the nonlocal average runs then).
    Warns for each body whose l is positive but below its kernel support 2h: the average only
    controls the failing band when l >= 2h (theory.md §4)."""
    nonlocal_any = False
    for body in scene.bodies:
        material = scene.materials[body.material]
        length = material.failure_length
        if length <= 0.0:
            continue
        nonlocal_any = True
        support = 2.0 * scene.solver.h_factor * body.dx
        if length < support:
            warnings.warn(f"body '{body.name}', material '{material.name}': failure_length "
                          f"{length:.4g} m is below the kernel support 2h = {support:.4g} m; "
                          "the average only controls the band when l >= 2h", stacklevel=4)
    return nonlocal_any


def average_bytes(particles: int, grid=None, plastic_cells=None) -> int:
    """Device bytes of the nonlocal average's own arrays (average()): its cell lists (a second
    NeighbourGrid, not reordered) and their marked-cell prefix sums, for `particles` slots; of
    `grid` and `plastic_cells` where they are allocated (their cells may have grown)."""
    capacity = cell_capacity(particles) if grid is None else grid.capacity
    cells = grid_bytes(particles, capacity) if grid is None else grid.nbytes()
    return cells + 4 * (capacity + 1 if plastic_cells is None else int(plastic_cells.shape[0]))


def max_failure_length(table_np) -> float:
    """The largest failure length l [m] of a material table (0 if none is nonlocal)."""
    return float(table_np[:, mat.FAIL_LENGTH].max()) if len(table_np) else 0.0


@ti.kernel
def mark_plastic_cells(n: ti.i32, failed: ti.types.ndarray(dtype=ti.i32, ndim=1),
                       plastic_strain_increment: ti.types.ndarray(dtype=float, ndim=1),
                       particle_cell: ti.types.ndarray(dtype=ti.i32, ndim=1),
                       grid_int: ti.types.ndarray(dtype=ti.i32, ndim=1),
                       marked: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """marked[c] = 1 for the cells c (of the grid of `particle_cell`) that hold an intact
    particle with a nonzero plastic increment (of any material: a superset of the contributors),
    0 for the others."""
    for c in range(grid_int[GI_CELLS]):
        marked[c] = 0
    for i in range(n):
        if failed[i] == 0 and plastic_strain_increment[i] != 0.0:
            marked[particle_cell[i]] = 1


# the particle arrays the nonlocal average reads (state.ParticleState attributes of these
# names), and the arrays of its own neighbour grid (neighbours.NeighbourGrid, with the marks)
AverageSources = particle_argpack(("material", "body", "failed", "position", "mass",
                                   "density", "plastic_strain_increment", "pressure",
                                   "deviatoric_stress", "process"))
AVERAGE_SOURCES = tuple(AverageSources.members)
AverageGrid = ti.types.argpack(
    grid_real=ti.types.ndarray(dtype=float, ndim=1),
    grid_int=ti.types.ndarray(dtype=ti.i32, ndim=1),
    cell_start=ti.types.ndarray(dtype=ti.i32, ndim=1),
    order=ti.types.ndarray(dtype=ti.i32, ndim=1),
    plastic_cells=ti.types.ndarray(dtype=ti.i32, ndim=1))


@ti.func
def _contributes(k, point, particles: ti.template()):
    """1 when particle k is an intact particle of point.body closer than point.length to point.x
    (the point's own particle included), else 0."""
    offset = particles.position[k] - point.x
    r2 = offset.dot(offset)
    return ti.cast(particles.body[k] == point.body, ti.i32) & \
        ti.cast(particles.failed[k] == 0, ti.i32) & \
        ti.cast(r2 < point.length * point.length, ti.i32)


@ti.func
def _terms(k, point, factor, particles: ti.template()):
    """(V_k d eps_k W, V_k W) of a contributing particle k, times `factor` (0: a padding entry)."""
    w = factor * particles.mass[k] / particles.density[k] * \
        kernel.kernel_value((particles.position[k] - point.x).norm(), point.h)
    return w * particles.plastic_strain_increment[k], w


@ti.func
def _contributions(point, stencil, particles: ti.template(), grid: ti.template(),
                   batch: ti.template(), pad: ti.template()):
    """(sum V_k d eps_k W, sum V_k W) over the contributors of `point` (x, h = l/2, length l,
    body; `_contributes`) in the stencil rows stencil.y0..y1 x z0..z1 within stencil.radius
    cells of its cell coordinates stencil.t, visited row by row in slot order. batch == 0
    (GPUs): each is added as it is found. batch > 0 (CPUs, as pair_loop._visit): their particle
    indices are collected (branch-free) into a local list of `batch`, padded to a multiple of
    `pad` with zero-weight copies of its first entry, and summed in one loop that LLVM
    vectorises; the same terms in the same order in every run and process (the lanes' partial
    sums make the last bits differ from the direct sum)."""
    t = stencil.t
    radius = stencil.radius
    y0, y1, z0, z1 = stencil.y0, stencil.y1, stencil.z0, stencil.z1
    weighted = 0.0
    weights = 0.0
    if ti.static(batch == 0):
        for cz in range(z0, z1 + 1):
            for cy in range(y0, y1 + 1):
                begin, end = row_slots_within(t, radius, cy, cz, grid.grid_int, grid.cell_start)
                for j in range(begin, end):
                    k = grid.order[j]
                    if _contributes(k, point, particles) != 0:
                        w_increment, w = _terms(k, point, 1.0, particles)
                        weighted += w_increment
                        weights += w
    else:
        found = ti.Vector([0] * batch, ti.i32)
        ny = y1 - y0 + 1
        rows = ti.max(ny, 0) * ti.max(z1 - z0 + 1, 0)
        row = 0
        j = 0
        end = 0
        done = False
        while not done:
            count = 0
            while count < batch:          # collect up to `batch` contributors
                if j >= end:
                    if row >= rows:
                        done = True
                        break
                    j, end = row_slots_within(t, radius, y0 + row % ny, z0 + row // ny,
                                              grid.grid_int, grid.cell_start)
                    row += 1
                else:
                    k = grid.order[j]
                    found[count] = k
                    count += _contributes(k, point, particles)
                    j += 1
            accepted = count
            if count > 0:
                while count % pad != 0:
                    found[count] = found[0]
                    count += 1
            for q in range(count):
                w_increment, w = _terms(found[q], point, ti.cast(q < accepted, float), particles)
                weighted += w_increment
                weights += w
    return weighted, weights


@ti.kernel
def average_plastic_increment(n: ti.i32, table: ti.types.ndarray(dtype=float, ndim=2),
                              particles: AverageSources, grid: AverageGrid,
                              average: ti.types.ndarray(dtype=float, ndim=1), rank: ti.i32,
                              batch: ti.template(), pad: ti.template()):
    """average[i] = the Shepard-normalised kernel average of d eps_p over the intact particles
    of i's body within l_i (module docstring), for intact owned particles of a material with
    l > 0 (0 elsewhere). grid.cell_start and grid.order are the cell lists of the current
    positions (slot j of the cell order holds particle order[j]); grid.plastic_cells[c] the
    number of marked cells before cell c (mark_plastic_cells, then an exclusive scan; [cells] =
    all of them).
    Only particles with a neighbour that flowed plastically in the step get a nonzero average;
    the traversal is skipped where l = 0, for failed particles, for halo copies, where no
    cell of the stencil is marked (the average is 0 there exactly: module docstring), and where
    the particle's own stress state adds no damage whatever the average (below the triaxiality
    cut-off, or failure disabled: materials.accumulates_damage; the average is then left 0, which
    gives accumulate_damage the same zero increment).

    The sums: _contributions."""
    any_marked = grid.plastic_cells[grid.grid_int[GI_CELLS]] > 0
    for i in range(n):
        m = particles.material[i]
        length = table[m, mat.FAIL_LENGTH]
        result = 0.0
        if any_marked and length > 0.0 and particles.failed[i] == 0 and \
                particles.process[i] == rank and \
                mat.accumulates_damage(table, m, particles.pressure[i],
                                       particles.deviatoric_stress[i]):
            x = particles.position[i]
            radius = search_radius_cells(length, grid.grid_real, grid.grid_int)
            t = continuous_cell_coordinates(x, grid.grid_real)
            y0, y1, z0, z1 = stencil_rows_within(t, radius, grid.grid_int)
            marked = 0
            for cz in range(z0, z1 + 1):
                for cy in range(y0, y1 + 1):
                    first, last = row_cells_within(t, radius, cy, cz, grid.grid_int)
                    if first < last:
                        marked += grid.plastic_cells[last] - grid.plastic_cells[first]
            if marked > 0:
                point = ti.Struct(x=x, h=0.5 * length, length=length, body=particles.body[i])
                stencil = ti.Struct(t=t, radius=radius, y0=y0, y1=y1, z0=z0, z1=z1)
                weighted, weights = _contributions(point, stencil, particles, grid, batch, pad)
                if weights > 0.0:
                    result = weighted / weights
        average[i] = result


@ti.kernel
def accumulate_damage(n: ti.i32, table: ti.types.ndarray(dtype=float, ndim=2),
                      material: ti.types.ndarray(dtype=ti.i32, ndim=1),
                      failed: ti.types.ndarray(dtype=ti.i32, ndim=1),
                      pressure: ti.types.ndarray(dtype=float, ndim=1),
                      deviatoric_stress: ti.types.ndarray(ndim=1),
                      strain_rate: ti.types.ndarray(dtype=float, ndim=1),
                      thermal_energy: ti.types.ndarray(dtype=float, ndim=1),
                      average: ti.types.ndarray(dtype=float, ndim=1),
                      damage: ti.types.ndarray(dtype=float, ndim=1)):
    """D += d eps_bar / eps_f (materials.damage_increment), then the failure check
    (materials.failure_check), for the intact particles of materials with l > 0."""
    for i in range(n):
        m = material[i]
        if table[m, mat.FAIL_LENGTH] > 0.0 and failed[i] == 0:
            p = pressure[i]
            s = deviatoric_stress[i]
            d = damage[i] + mat.damage_increment(table, m, p, s, average[i], strain_rate[i],
                                                 thermal_energy[i])
            p, s, is_failed = mat.failure_check(table, m, p, s, d, 0)
            damage[i] = d
            pressure[i] = p
            deviatoric_stress[i] = s
            failed[i] = is_failed


def nonlocal_damage(sim):
    """Average, damage and failure of the step (module docstring), after the last constitutive
    update of `sim` (a single-process Simulation)."""
    average(sim)
    s = sim.state
    accumulate_damage(sim.n, sim.model.table, s.material, s.failed, s.pressure, s.deviatoric_stress,
                      s.strain_rate, s.thermal_energy, s.plastic_strain_increment_average,
                      s.damage)


def average(sim):
    """state.plastic_strain_increment_average <- the nonlocal average of the current
    plastic_strain_increment over the current positions (average_plastic_increment)."""
    if not sim.refresh_halo_for_average():   # may grow (reallocate) the state
        sim.state.plastic_strain_increment_average.fill(0.0)
        return
    s = sim.state
    g = sim.damage_grid
    if g is None or g.n != sim.state.n:
        # its own cell lists: the rate evaluation's grid stays that of the sorted slots, which
        # slices and frames read between steps
        g = sim.damage_grid = NeighbourGrid(sim.state.n)
    sim.bin(g, reorder=False)
    plastic_cells = sim.damage_plastic_cells
    if plastic_cells is None or plastic_cells.shape[0] != g.capacity + 1:
        plastic_cells = sim.damage_plastic_cells = runtime.ndarray(ti.i32, g.capacity + 1)
    # the grid's cell_count is scratch once it is built (rebuilt by the next build): the marks
    mark_plastic_cells(sim.n, s.failed, s.plastic_strain_increment, g.particle_cell, g.grid_int,
                       g.cell_count)
    scan_blocks(g.cell_count, plastic_cells, g.block_sum, g.grid_int, g.block)
    run_average(sim, g, plastic_cells, s.plastic_strain_increment_average, sim.model.pair_batch)


def run_average(sim, g, plastic_cells, out, pair_batch):
    """average_plastic_increment of sim's state on the grid g (built on the current positions)
    with the cell marks' scan `plastic_cells`, into `out`, batched as pair_batch = (batch, pad)."""
    s = sim.state
    particles = sim._pack(AverageSources, {k: getattr(s, k) for k in AVERAGE_SOURCES})
    grid = sim._pack(AverageGrid, {"grid_real": g.grid_real, "grid_int": g.grid_int,
                                   "cell_start": g.cell_start, "order": g.order,
                                   "plastic_cells": plastic_cells})
    average_plastic_increment(sim.n, sim.model.table, particles, grid, out, sim.rank, *pair_batch)
