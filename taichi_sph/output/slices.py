"""Slices: fields interpolated onto probe points on a schedule (theory.md §9.1).

A slice is a set of probe points, made once on the host from a `description.SliceSpec`:

- line: N points from the first point to the second, both ends included; shape (N,);
- plane: the parallelogram origin p0, edges p1 - p0 and p2 - p0, N x M points (N along the first
  edge, M along the second), corners included; shape (N, M);
- box: the parallelepiped origin p0, edges p1 - p0, p2 - p0, p3 - p0; shape (N, M, L).

Point (i, j, k) is p0 + i/(N-1) (p1 - p0) + j/(M-1) (p2 - p0) + k/(L-1) (p3 - p0) (an edge with one
point puts it at the origin); arrays are C-ordered, the last index varying fastest.

The value at a probe point x is the Shepard-normalised kernel sum

    f(x) = sum_k V_k f_k W(x - x_k, h_k) / sum_k V_k W(x - x_k, h_k),     V_k = m_k / rho_k,

over the particles k within their support |x - x_k| < 2 h_k, and NaN where there is none. A
constant field is reproduced to round-off and a linear one to second order in h wherever the
probe's support is filled (inside a body, 2h away from its surface); near a free surface the
normalisation extrapolates the one-sided mean. Mirror images through the symmetry planes take
part like real particles (velocity and stress mirrored), so a quarter model is sampled as the full
symmetric body would be: a probe on a symmetry plane sees both halves (velocity normal to the
plane is zero there) and a probe on the removed side sees the mirror image. Walls have no
images here (the space behind a wall is empty).

Fields (units in SI; all scalar but `velocity`):
    density [kg/m3], pressure [Pa], velocity (3 components) [m/s], velocity_x|y|z,
    velocity_magnitude, stress_xx|yy|zz|xy|yz|xz: the Cauchy stress sigma = -p I + S (tension
    positive; S the deviatoric stress), von_mises_stress = sqrt(3/2 S:S), internal_energy [J/kg],
    temperature = T_room + e_T / c_v of each particle's material [K] (theory.md §3.6, e_T the
    thermal energy of either <solver temperature>), plastic_strain, failed (the
    interpolated failed flag: the failed fraction of the kernel weight), beta (hybrid coefficient),
    process (the interpolated owning process, parallel/distributed.py: 0 in a single-process run, fractional
    where two processes' particles meet), body (the interpolated body index:
    fractional where two bodies meet; round it for a label), damage (D of theory.md §4).
`velocity_magnitude` and `von_mises_stress` interpolate each particle's |u| and sigma_vm (the
usual SPH choice: the interpolant of a nonnegative quantity stays nonnegative and is zero only
where every neighbour's is) — they are not computed from the interpolated components, and so
are >= |interpolated u| and >= the von Mises stress of the interpolated stress.

The kernel runs on the device on the simulation's current neighbour grid (`sim.grid`: its
origin, cell edge, dimensions and `cell_start`; the traversal of neighbours.py's
`stencil_rows_within` / `row_slots_within`, as the damage average's), all fields at all probes in one
pass: a probe visits, one x-row of cells at a time (a row's cells are one range of slots), the
cells that reach within 2 h_max + skin of it, whatever the cell edge (with cells of 2 h_max this
is within the pair loop's 27-cell stencil), so nothing is brute-forced, and a probe farther than
that from the grid's box reads no cell (NaN). The grid was binned at the last rate evaluation
(mid-step for the predictor-corrector) and the particles have moved on since by at most about
cfl h; the skin cfl h_max covers that, so no particle within 2h of a probe is missed (with a
`fixed_dt` larger than the CFL step, a particle at the very edge of its support could be). The
channels are computed in groups (kinematic, stress, thermal, state), each only when a field of
it is asked for: one compiled kernel per combination in use. Only the probe values come back to
the host (no copy of the particle state). The kernel returns the two sums of the quotient, which
the host divides: in a decomposed run (parallel/distributed.py) each process sums over its own particles on
its own grid (halo copies left out), and process 0 adds the processes' sums first, so a slice
equals the single-process one to the round-off of the reordered sum.
"""

import sys
import warnings

import numpy as np
import taichi as ti

from taichi_sph.scene import description
from taichi_sph.solver import boundaries, materials, runtime
from taichi_sph.output import files as output
from taichi_sph.solver.kernel import kernel_value
from taichi_sph.solver.state import particle_argpack
from taichi_sph.solver.pair_loop import GRID_ARRAYS, GridArrays
from taichi_sph.solver.neighbours import (continuous_cell_coordinates, row_slots_within,
                                         search_radius_cells, stencil_rows_within)
from taichi_sph.output.tasks import OutputTask, schedule

# interpolated channels, in the order of the kernel's sample vector
CHANNELS = ("density", "pressure", "velocity_x", "velocity_y", "velocity_z", "velocity_magnitude",
            "stress_xx", "stress_yy", "stress_zz", "stress_xy", "stress_yz", "stress_xz",
            "von_mises_stress", "internal_energy", "temperature", "plastic_strain", "failed",
            "beta", "body", "process", "damage", "smoothing_length")
N_CHANNELS = len(CHANNELS)
WEIGHT = N_CHANNELS                   # last column of the result: sum_k V_k W (0: no particle)
CHANNEL = {name: index for index, name in enumerate(CHANNELS)}
VELOCITY = (CHANNEL["velocity_x"], CHANNEL["velocity_y"], CHANNEL["velocity_z"])
# groups of channels, each computed only when a field of it is asked for (a compile-time mask:
# one compiled kernel per combination in use); density and pressure are always computed
KINEMATIC, STRESS, THERMAL, STATE = 1, 2, 4, 8
GROUPS = {KINEMATIC: CHANNELS[2:6], STRESS: CHANNELS[6:13], THERMAL: CHANNELS[13:15],
          STATE: CHANNELS[15:22]}
GROUP_OF = {name: bit for bit, names in GROUPS.items() for name in names}
GROUP_OF["velocity"] = KINEMATIC
ALL_GROUPS = KINEMATIC | STRESS | THERMAL | STATE


def groups_of(fields) -> int:
    """The channel groups the fields need (bit mask)."""
    mask = 0
    for name in fields:
        mask |= GROUP_OF.get(name, 0)
    return mask


# warn when probes are closer than this fraction of the smallest smoothing length along an edge
DENSE_SPACING = 1.0 / 20.0


# ----------------------------------------------------------------------- probe points (host)

def probe_points(spec) -> np.ndarray:
    """Probe coordinates of a SliceSpec: shape resolution + (3,), float64 [m] (see module doc)."""
    corners = np.asarray(spec.points, dtype=np.float64).reshape(-1, 3)
    wanted = description.SLICE_POINT_COUNTS[spec.type]
    resolution = tuple(int(r) for r in spec.resolution)
    if len(corners) != wanted or len(resolution) != wanted - 1 or min(resolution) < 1:
        raise ValueError(f"slice '{spec.name}': a {spec.type} slice takes {wanted} points and "
                         f"{wanted - 1} positive resolution numbers, got {len(corners)} and "
                         f"{resolution}")
    origin = corners[0]
    points = np.broadcast_to(origin, resolution + (3,)).copy()
    for axis, count in enumerate(resolution):
        edge = corners[axis + 1] - origin
        fraction = np.arange(count) / (count - 1) if count > 1 else np.zeros(1)
        shape = [1] * len(resolution) + [3]
        shape[axis] = count
        points += (fraction[:, None] * edge).reshape(shape)
    return points


def spacings(spec) -> list:
    """Distance between neighbouring probes along each edge [m] (None for a one-point edge)."""
    corners = np.asarray(spec.points, dtype=np.float64).reshape(-1, 3)
    return [float(np.linalg.norm(corners[a + 1] - corners[0])) / (count - 1) if count > 1 else None
            for a, count in enumerate(spec.resolution)]


def density_warnings(spec, smoothing_length: float) -> list:
    """A warning when probes are far closer than h (more than 1/DENSE_SPACING per h along an
    edge): allowed, useful when developing kernels, but the interpolant varies on the scale h."""
    close = [s for s in spacings(spec) if s is not None and s < DENSE_SPACING * smoothing_length]
    if not close:
        return []
    count = int(np.prod(spec.resolution))
    return [f"slice '{spec.name}': probe spacing {min(close):.3g} m is below h/"
            f"{1 / DENSE_SPACING:g} (h = {smoothing_length:.3g} m; {count} points): the "
            f"interpolated fields vary on the scale of h, so the extra points cost time and "
            f"space without adding detail"]


# ----------------------------------------------------------------------- device kernel

@ti.func
def _stress_channels(pressure, s):
    """sigma = -p I + S (xx yy zz xy yz xz) and the von Mises stress of S."""
    ss = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
          + 2.0 * (s[3] * s[3] + s[4] * s[4] + s[5] * s[5]))
    return ti.Vector([s[0] - pressure, s[1] - pressure, s[2] - pressure, s[3], s[4], s[5],
                      ti.sqrt(1.5 * ss)])


# the particle arrays a slice reads (one argument pack)
SampledParticles = particle_argpack(("position", "velocity", "density", "mass", "pressure",
                                     "deviatoric_stress", "smoothing_length", "material",
                                     "failed", "beta", "internal_energy", "thermal_energy",
                                     "plastic_strain", "damage", "body", "process"))
SAMPLED_PARTICLES = tuple(SampledParticles.members)


@ti.kernel
def interpolate_kernel(groups: ti.template(), n_probes: ti.i32, probes: ti.types.ndarray(ndim=1),
                       particles: SampledParticles, owner: ti.i32,
                       table: ti.types.ndarray(dtype=float, ndim=2),
                       images: ti.types.ndarray(dtype=float, ndim=2), n_images: ti.i32,
                       reach: float,
                       grid: GridArrays,
                       values: ti.types.ndarray(dtype=float, ndim=2)):
    """values[p, :N_CHANNELS] = the kernel sums sum_k V_k f_k W at probe p (density, pressure
    and the channel `groups` asked for; the others 0), values[p, WEIGHT] = the normalisation
    sum_k V_k W (0 where no particle is within its support); the host divides (after adding
    the sums of every process in a decomposed run). Over the particles whose `process` is
    `owner` (-1: all; a decomposed run's halo copies are another process's particles).
    `reach` = radius searched around each probe (>= 2 h_max).
    Every channel at every probe in one traversal of the grid (the interpolation of theory.md
    §9.1)."""
    for p in range(n_probes):
        x = probes[p]
        weight = 0.0
        base = ti.Vector.zero(float, 2)          # CHANNELS in groups (unused groups stay 0)
        kinematic = ti.Vector.zero(float, 4)
        stress = ti.Vector.zero(float, 7)
        thermal = ti.Vector.zero(float, 2)
        state = ti.Vector.zero(float, 7)
        for g in range(-1, n_images):        # g = -1: the real particles; g >= 0: mirror images
            query = x
            reflection = ti.Matrix.identity(float, 3)
            use = True
            if g >= 0:
                reflection = boundaries.image_reflection(images, g)
                query = reflection @ x + boundaries.image_shift(images, g)
                use = not boundaries.image_is_wall(images, g)  # symmetry images only: nothing lies behind a wall
            if use:
                t = continuous_cell_coordinates(query, grid.grid_real)
                radius = search_radius_cells(reach, grid.grid_real, grid.grid_int)
                y0, y1, z0, z1 = stencil_rows_within(t, radius, grid.grid_int)
                for cz in range(z0, z1 + 1):
                    for cy in range(y0, y1 + 1):
                        # the part of this x-row of cells within `reach` of the query (a sphere):
                        # cells are numbered x fastest, so it is one range of slots
                        begin, end = row_slots_within(t, radius, cy, cz, grid.grid_int, grid.cell_start)
                        for k in range(begin, end):
                            offset = particles.position[k] - query
                            h = particles.smoothing_length[k]
                            r2 = offset.dot(offset)
                            if r2 < 4.0 * h * h and (owner < 0 or particles.process[k] == owner):
                                rho = particles.density[k]
                                w = particles.mass[k] / rho * kernel_value(ti.sqrt(r2), h)
                                weight += w
                                base += w * ti.Vector([rho, particles.pressure[k]])
                                if ti.static(groups & KINEMATIC):
                                    u = particles.velocity[k]
                                    if g >= 0:   # the ghost's velocity: mirrored
                                        u = reflection @ u
                                    kinematic += w * ti.Vector([u[0], u[1], u[2], u.norm()])
                                if ti.static(groups & STRESS):
                                    s = particles.deviatoric_stress[k]
                                    if g >= 0:   # the ghost's stress: mirrored
                                        m = reflection @ ti.Matrix(
                                            [[s[0], s[3], s[5]], [s[3], s[1], s[4]],
                                             [s[5], s[4], s[2]]]) @ reflection.transpose()
                                        s = ti.Vector([m[0, 0], m[1, 1], m[2, 2], m[0, 1],
                                                       m[1, 2], m[0, 2]])
                                    stress += w * _stress_channels(particles.pressure[k], s)
                                if ti.static(groups & THERMAL):
                                    e = particles.internal_energy[k]
                                    temp = materials.temperature(table, particles.material[k],
                                                                 particles.thermal_energy[k])
                                    thermal += w * ti.Vector([e, temp])
                                if ti.static(groups & STATE):
                                    state += w * ti.Vector(
                                        [particles.plastic_strain[k], ti.cast(particles.failed[k], float), particles.beta[k],
                                         ti.cast(particles.body[k], float), ti.cast(particles.process[k], float),
                                         particles.damage[k], h])
        total = ti.Vector([base[0], base[1], kinematic[0], kinematic[1], kinematic[2],
                           kinematic[3], stress[0], stress[1], stress[2], stress[3], stress[4],
                           stress[5], stress[6], thermal[0], thermal[1], state[0], state[1],
                           state[2], state[3], state[4], state[5], state[6]])
        for c in ti.static(range(N_CHANNELS)):
            values[p, c] = total[c]
        values[p, WEIGHT] = weight


class Sampler:
    """Device arrays of one set of probe points; `sample(sim, fields)` interpolates them."""

    def __init__(self, sim, points):
        points = np.asarray(points, dtype=np.float64)
        self.shape = points.shape[:-1]
        flat = points.reshape(-1, 3)
        self.count = len(flat)
        fp = ti.lang.impl.get_runtime().default_fp
        self.float_dtype = runtime.float_dtype(sim.precision)
        self.probes = runtime.ndarray(ti.types.vector(3, fp), self.count)
        self.probes.from_numpy(np.ascontiguousarray(flat, dtype=self.float_dtype))
        self.values = runtime.ndarray(float, (self.count, N_CHANNELS + 1))
        self._particles = self._grid = None   # argument packs of interpolate_kernel (evaluate)

    def evaluate(self, sim, groups: int = ALL_GROUPS) -> np.ndarray:
        """(count, N_CHANNELS + 1) float64 array: the channels (of `groups`; the others 0), NaN
        where the weight is 0, and the weight; None off process 0 (in a decomposed run every
        process sums over its own particles, process 0 adds the sums: collective)."""
        s, g = sim.state, sim.grid
        if self._particles is None:
            self._particles = SampledParticles(**{k: getattr(s, k) for k in SAMPLED_PARTICLES})
            self._grid = GridArrays(**{k: getattr(g, k) for k in GRID_ARRAYS})
        for name in SAMPLED_PARTICLES:   # the state's arrays are swapped by every sort
            self._particles[name] = getattr(s, name)
        for name in GRID_ARRAYS:
            self._grid[name] = getattr(g, name)
        # the grid was binned at the last rate evaluation: particles moved <= ~cfl h since
        # (and an adaptive h may have grown: the reach follows the largest h now)
        reach = 2.0 * sim.max_smoothing_length * (1.0 + 0.5 * max(sim.settings.cfl, 0.0))
        interpolate_kernel(int(groups), self.count, self.probes, self._particles,
                           sim.rank if sim.processes.decomposed else -1, sim.model.table,
                           sim.model.images, sim.model.n_images, reach, self._grid,
                           self.values)
        result = sim.processes.sum_on_root(self.values.to_numpy().astype(np.float64))
        if result is None:
            return None
        weight = result[:, WEIGHT]
        empty = weight <= 0.0
        result[:, :N_CHANNELS] /= np.where(empty, 1.0, weight)[:, None]
        result[empty, :N_CHANNELS] = np.nan
        return result

    def sample(self, sim, fields) -> dict:
        """field name -> array of shape `shape` (+ (3,) for velocity), in the run's precision
        (None off process 0 of a decomposed run; collective there)."""
        result = self.evaluate(sim, groups_of(fields))
        if result is None:
            return None
        values = {}
        for name in fields:
            if name == "velocity":
                data = result[:, list(VELOCITY)]
                data = data.reshape(self.shape + (3,))
            else:
                data = result[:, CHANNEL[name]].reshape(self.shape)
            values[name] = np.ascontiguousarray(data, dtype=self.float_dtype)
        return values


def interpolate(sim, points, fields=description.SLICE_FIELDS) -> dict:
    """Fields interpolated at arbitrary points (shape (..., 3), metres) of the current state."""
    return Sampler(sim, points).sample(sim, fields)


# ----------------------------------------------------------------------- output task

class SliceTask(OutputTask):
    """OUT/slices/NAME.h5 for one <slice>: a sample at t = 0 and every `every` (output/files.py)."""

    at_start = True
    kind = "slices"

    def __init__(self, spec, sim, out_dir, scene_name=""):
        self.spec = spec
        self.name = f"slice {spec.name}"
        self.path = output.slice_path(out_dir, spec.name)
        self.points = probe_points(spec)
        self.sampler = Sampler(sim, self.points)
        own = sim.owned_field("smoothing_length", sim.owned_slots())
        h_min = sim.processes.allreduce(float(own.min()) if len(own) else float("inf"), "min")
        self.warnings = density_warnings(spec, h_min)
        for warning in self.warnings if sim.processes.is_root else ():
            warnings.warn(warning, stacklevel=2)  # `warning: ...` on the command line, none with --quiet
        dimensions = description.FIELD_DIMENSIONS
        from taichi_sph.scene.units import SI_UNIT
        self.header = output.SliceHeader(
            name=spec.name, scene=scene_name, type=spec.type,
            corners=np.asarray(spec.points, dtype=np.float64).reshape(-1, 3),
            resolution=tuple(int(r) for r in spec.resolution), fields=tuple(spec.fields),
            units=tuple(SI_UNIT[dimensions[f]] for f in spec.fields), points=self.points,
            dtype=self.sampler.float_dtype, warnings=tuple(self.warnings))
        self._continue = False  # append to the file on disk (after resume) rather than start anew
        self.root = sim.processes.is_root  # the process that writes the file

    def times(self, end_time):
        return schedule(self.spec.every, end_time)

    def write(self, sim):
        values = self.sampler.sample(sim, self.spec.fields)
        if values is None:  # not process 0 of a decomposed run
            return
        output.append_slice_sample(self.path, self.header, values, sim.time, sim.step_count,
                                   fresh=not self._continue)
        self._continue = True

    def resume(self, time):
        """Keep the samples at or before `time` in the existing file; append after them."""
        if not self.root:
            return
        existed = self.path.exists()
        self._continue = output.truncate_slice(self.path, time, self.header)
        if existed and not self._continue:
            print(f"note: {self.path} was written for another definition of slice "
                  f"'{self.spec.name}' (corners, resolution or fields); it is started anew",
                  file=sys.stderr)


def tasks(scene, sim, out_dir) -> list:
    """One SliceTask per <slice> of the scene's <output>."""
    settings = scene.output
    if settings is None:
        return []
    return [SliceTask(spec, sim, out_dir, scene.name) for spec in settings.slices]
