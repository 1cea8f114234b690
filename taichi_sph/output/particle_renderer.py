"""The device side of a frame: the particles of a simulation coloured by a field, in GGUI
buffers (frames.py writes them as PNG files on a schedule, gui.py draws them live).

One kernel computes the field of every particle from the simulation's arrays
(fields.scalar_of), adds its mirror images through the scene's symmetry planes (a quarter model
is drawn whole, velocity and stress reflected), and writes them, with their positions in the
view's frame, into fixed slots of the GGUI buffers (those cut away by the section, or hidden
inside a body, moved behind the camera); a second colours them through the colour map. Only the
visible particles' values come back to the host, and only when the range is automatic. In a
decomposed run (parallel/distributed.py) each process runs the first kernel on its own particles, and the
visible slots of every process are gathered into process 0's buffers, which only it colours and
draws.
"""
import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from taichi_sph.solver import boundaries, materials, runtime
from taichi_sph.output import fields, rasterise, render

# colour maps: 17 samples at t = 0, 1/16, ..., 1 (RGB 0-255)
VIRIDIS = np.array([
    (68, 1, 84), (72, 24, 106), (71, 45, 123), (66, 64, 134), (59, 82, 139), (51, 99, 141),
    (44, 114, 142), (38, 130, 142), (33, 145, 140), (31, 160, 136), (40, 174, 128),
    (63, 188, 115), (94, 201, 98), (132, 212, 75), (173, 220, 48), (216, 226, 25),
    (253, 231, 37)], dtype=np.float64) / 255.0
COOLWARM = np.array([
    (59, 76, 192), (78, 104, 216), (98, 130, 234), (119, 154, 247), (141, 176, 254),
    (163, 194, 254), (185, 208, 249), (204, 217, 237), (221, 220, 220), (236, 211, 197),
    (245, 196, 172), (247, 176, 147), (244, 152, 122), (235, 125, 98), (221, 95, 75),
    (202, 59, 55), (180, 4, 38)], dtype=np.float64) / 255.0
FAILED_COLOUR = (0.45, 0.45, 0.45)
AUTO_PERCENTILES = (0.5, 99.5)
LIGHTS = (0.7, 0.35)  # ambient, point light at the camera: 1.05 x the map's colour facing the camera


def colour_table(field: str) -> np.ndarray:
    return COOLWARM if field in fields.SIGNED else VIRIDIS


def map_colours(values, low, high, table) -> np.ndarray:
    """Colours (N, 3) in [0, 1] of values through a table, clamped to [low, high] (host)."""
    t = np.clip((np.asarray(values, dtype=np.float64) - low) / (high - low), 0.0, 1.0)
    x = t * (len(table) - 1)
    j = np.minimum(x.astype(int), len(table) - 2)
    f = (x - j)[..., None]
    return table[j] * (1.0 - f) + table[j + 1] * f


@dataclass
class View:
    """A resolved camera (SI, float64 arrays) and section (normal None: no cut)."""

    camera: np.ndarray
    look_at: np.ndarray
    up: np.ndarray
    fov_degrees: float
    section_normal: np.ndarray = None
    section_point: np.ndarray = None


# ----------------------------------------------------------------------- device side

# the particle arrays a frame reads (plastic_strain: the array the field's eps_p is read from,
# fields.strain_array; internal_energy: the one its e and temperature are, fields.energy_array),
# and the drawn slots it writes: argument packs
DrawnParticles = ti.types.argpack(
    position=ti.types.ndarray(ndim=1), velocity=ti.types.ndarray(ndim=1),
    density=ti.types.ndarray(ndim=1), pressure=ti.types.ndarray(ndim=1),
    deviatoric_stress=ti.types.ndarray(ndim=1), internal_energy=ti.types.ndarray(ndim=1),
    plastic_strain=ti.types.ndarray(ndim=1), failed=ti.types.ndarray(ndim=1),
    beta=ti.types.ndarray(ndim=1), body=ti.types.ndarray(ndim=1),
    process=ti.types.ndarray(ndim=1), material=ti.types.ndarray(ndim=1),
    smoothing_length=ti.types.ndarray(ndim=1), neighbour_count=ti.types.ndarray(ndim=1))
# (member names act as kernel-argument names in Taichi 1.7.4: no two packs of one kernel may
# share one, hence out_*)
DrawnSlots = ti.types.argpack(out_position=ti.types.ndarray(ndim=1),
                              out_radius=ti.types.ndarray(ndim=1),
                              out_value=ti.types.ndarray(ndim=1), out_flag=ti.types.ndarray(ndim=1))


@ti.kernel
def _gather(n: ti.i32, code: ti.i32, particles: DrawnParticles, owner: ti.i32,
            table: ti.types.ndarray(ndim=2), interior_count: ti.i32,
            images: ti.types.ndarray(ndim=2), n_images: ti.i32,
            origin: ti.types.vector(3, ti.f32), scale: ti.f32, radius_factor: ti.f32,
            cut: ti.i32, normal: ti.types.vector(3, ti.f32), point: ti.types.vector(3, ti.f32),
            out: DrawnSlots, behind: ti.types.vector(3, ti.f32)):
    """Slot g n + i: particle i (g = 0) or its image through row g - 1 of `images` (reflection
    matrix, shift): position in the view's unit frame (`out`), radius, field value (velocity and stress
    reflected with the position), flag = failed (0 | 1), or -1 when not drawn: cut away by the
    section (cut != 0), or inside the body (at least `interior_count` neighbours, 0: none, and not
    within 2 dx of the section: hidden behind others), or another process's (`process` is not
    `owner`, -1: any; a decomposed run's halo copies); such a slot is put at `behind` (behind
    the camera, clipped) with radius 0. Fixed slots, no atomic counter: lavapipe's atomics are not
    reliable (shared/docs/taichi-notes.md), and the picture does not depend on a packing order."""
    for i, g in ti.ndrange(n, n_images + 1):
        x = particles.position[i]
        u = particles.velocity[i]
        s = particles.deviatoric_stress[i]
        if g > 0:
            r = g - 1
            m = boundaries.image_reflection(images, r)
            x = m @ x + boundaries.image_shift(images, r)
            u = m @ u
            sm = m @ ti.Matrix([[s[0], s[3], s[5]], [s[3], s[1], s[4]], [s[5], s[4], s[2]]]) \
                @ m.transpose()
            s = ti.Vector([sm[0, 0], sm[1, 1], sm[2, 2], sm[0, 1], sm[1, 2], sm[0, 2]])
        p = ti.cast(x, ti.f32)
        side = (p - point).dot(normal)
        hidden = interior_count > 0 and particles.neighbour_count[i] >= interior_count
        if cut != 0 and side < 4.0 * radius_factor / scale * ti.cast(particles.smoothing_length[i], ti.f32):
            hidden = False  # on the cut face (within 2 dx of the plane)
        k = g * n + i
        mat = particles.material[i]
        # internal_energy holds e_T when the field is the temperature (fields.energy_array)
        temperature = materials.temperature(table, mat, particles.internal_energy[i])
        out.out_value[k] = ti.cast(fields.scalar_of(code, u, s, particles.pressure[i], particles.density[i],
                                                particles.internal_energy[i], particles.plastic_strain[i], particles.failed[i],
                                                particles.beta[i], particles.body[i], temperature, particles.process[i],
                                                particles.smoothing_length[i]), ti.f32)
        mine = owner < 0 or particles.process[i] == owner
        if (cut == 0 or side >= 0.0) and not hidden and mine:
            out.out_position[k] = (p - origin) * scale
            out.out_radius[k] = ti.cast(particles.smoothing_length[i], ti.f32) * radius_factor
            out.out_flag[k] = ti.select(particles.failed[i] != 0, 1, 0)
        else:
            out.out_position[k] = behind
            out.out_radius[k] = ti.f32(0.0)
            out.out_flag[k] = -1


@ti.kernel
def _colourise(count: ti.i32, value: ti.types.ndarray(ndim=1), flag: ti.types.ndarray(ndim=1),
               low: ti.f32, high: ti.f32, lut: ti.types.ndarray(ndim=2), lut_size: ti.i32,
               grey_failed: ti.i32, failed_colour: ti.types.vector(3, ti.f32),
               colour: ti.types.ndarray(ndim=1)):
    for k in range(count):
        t = ti.math.clamp((value[k] - low) / (high - low), 0.0, 1.0)
        if value[k] != value[k]:  # NaN
            t = 0.0
        x = t * (lut_size - 1)
        j = ti.min(ti.cast(x, ti.i32), lut_size - 2)
        f = x - j
        c = ti.Vector([lut[j, 0] * (1.0 - f) + lut[j + 1, 0] * f,
                       lut[j, 1] * (1.0 - f) + lut[j + 1, 1] * f,
                       lut[j, 2] * (1.0 - f) + lut[j + 1, 2] * f])
        if grey_failed != 0 and flag[k] > 0:
            c = failed_colour
        colour[k] = c


@dataclass
class Drawn:
    """What `ParticleRenderer.prepare` set up: `add(scene)` puts the particles in a GGUI scene;
    the camera in the unit frame (render.unit_frame), the range used, and how it was chosen."""

    add: object
    camera: tuple
    up: tuple
    fov_degrees: float
    slots: int
    low: float
    high: float
    automatic: bool
    renderer: object = None

    @property
    def count(self) -> int:
        """How many particles (and images) are drawn: reads the flags back from the device, so
        ask before the renderer prepares the next picture."""
        return int((self.renderer.flag.to_numpy()[:self.slots] >= 0).sum())


class ParticleRenderer:
    """GGUI buffers for one simulation's particles (f32 ndarrays of its size, grown with it),
    filled on the device. Made per Simulation: after a new ti.init the arrays of the old one are
    gone. In a decomposed run (parallel/distributed.py) every process marks its own visible particles, and
    process 0 draws those of every process (`prepare` is collective there, None elsewhere)."""

    def __init__(self, sim):
        self.sim = sim
        mirrors = mirror_table(sim.scene.boundaries)
        self.n_images = len(mirrors)
        self.images = runtime.ndarray(float, (max(len(mirrors), 1), boundaries.IMAGE_COLUMNS))
        if len(mirrors):
            self.images.from_numpy(mirrors.astype(runtime.float_dtype()))
        self.slots = 0
        self._allocate(max(sim.n, 1) * (1 + self.n_images))
        self._luts = {}
        self.rasteriser = None  # made at the first splat-rendered picture

    def _allocate(self, slots: int):
        vec3 = ti.types.vector(3, ti.f32)
        self.slots = slots
        self.position = runtime.ndarray(vec3, slots)
        self.colour = runtime.ndarray(vec3, slots)
        self.radius = runtime.ndarray(ti.f32, slots)
        self.value = runtime.ndarray(ti.f32, slots)
        self.flag = runtime.ndarray(ti.i32, slots)  # 0 intact, 1 failed, -1 not drawn

    def _ensure(self, slots: int):
        if slots > self.slots:  # a decomposed run's process holds more particles than before
            self._allocate(int(1.25 * slots) + 64)

    def _lut(self, table):
        key = id(table)
        if key not in self._luts:
            lut = runtime.ndarray(ti.f32, table.shape)
            lut.from_numpy(table.astype(np.float32))
            self._luts[key] = lut
        return self._luts[key]

    def prepare(self, field, view: View, value_range=None, section=True, mirror=True,
                cull=True, grey_failed=True) -> Drawn:
        """Fill the buffers for `field` seen from `view` (range None: automatic); `mirror`:
        with the images through the symmetry planes (a quarter model drawn whole); `cull`:
        without the particles inside the bodies (see `interior_count`); `grey_failed`: failed
        particles dark grey and out of the automatic range (else coloured like the others;
        the field `failed` itself is always coloured)."""
        sim, s = self.sim, self.sim.state
        origin, scale = render.unit_frame(view.camera, view.look_at)
        cut = section and view.section_normal is not None
        normal = view.section_normal if cut else np.zeros(3)
        point = view.section_point if cut else np.zeros(3)
        radius_factor = 0.5 / sim.settings.h_factor * scale  # radius dx/2 = h / (2 h_factor)
        vec = ti.math.vec3
        camera = (view.camera - origin) * scale
        images = self.n_images if mirror else 0
        slots = sim.n * (1 + images)
        self._ensure(slots)
        behind = ti.Vector((camera * 10.0).tolist(), ti.f32)
        arrays = {name: getattr(s, name) for name in DrawnParticles.members}
        arrays["plastic_strain"] = fields.strain_array(s, field)
        arrays["internal_energy"] = fields.energy_array(s, field)
        _gather(sim.n, fields.code(field), DrawnParticles(**arrays),
                sim.rank if sim.processes.decomposed else -1, sim.model.table,
                interior_count(sim.settings.h_factor) if cull else 0, self.images, images,
                ti.Vector(origin.tolist(), ti.f32), float(scale), float(radius_factor), int(cut),
                ti.Vector(normal.tolist(), ti.f32), ti.Vector(point.tolist(), ti.f32),
                DrawnSlots(out_position=self.position, out_radius=self.radius,
                           out_value=self.value, out_flag=self.flag), behind)
        if sim.processes.decomposed:
            slots = self._merge(slots, behind)
            if slots is None:
                return None
        automatic = value_range is None
        grey = grey_failed and field != "failed"
        if automatic:
            low, high = self._automatic_range(field, slots, grey)
        else:
            low, high = float(value_range[0]), float(value_range[1])
        table = colour_table(field)
        _colourise(slots, self.value, self.flag, low, high, self._lut(table), len(table),
                   int(grey), vec(*FAILED_COLOUR), self.colour)

        def add(scene):
            scene.particles(self.position, radius=1e-3, per_vertex_color=self.colour,
                            per_vertex_radius=self.radius, index_count=slots)
        return Drawn(add, tuple(camera), tuple(view.up), view.fov_degrees, slots, low, high,
                     automatic, self)

    def _merge(self, slots: int, behind):
        """A decomposed run: the drawn slots of every process in process 0's buffers (their
        count; None on the other processes). Collective."""
        flag = self.flag.to_numpy()[:slots]
        drawn = flag >= 0
        part = (self.position.to_numpy()[:slots][drawn], self.radius.to_numpy()[:slots][drawn],
                self.value.to_numpy()[:slots][drawn], flag[drawn])
        parts = self.sim.processes.gather_on_root(part)
        if parts is None:
            return None
        position, radius, value, flag = (np.concatenate(column) for column in zip(*parts))
        total = len(flag)
        if total == 0:  # nothing visible: one undrawn slot (GGUI draws at least one)
            position = np.array([behind.to_numpy()], dtype=np.float32)
            radius, value = np.zeros(1, np.float32), np.zeros(1, np.float32)
            flag, total = np.full(1, -1, np.int32), 1
        self._ensure(total)
        for target, data in ((self.position, position), (self.radius, radius),
                             (self.value, value), (self.flag, flag)):
            full = np.zeros(target.shape + tuple(data.shape[1:]), dtype=data.dtype)
            full[:total] = data
            target.from_numpy(full)
        return total

    def _automatic_range(self, field, slots, grey):
        """The AUTO_PERCENTILES of the drawn values (of the intact ones when failed particles
        are drawn grey and some are intact)."""
        flag = self.flag.to_numpy()[:slots]
        values = self.value.to_numpy()[:slots].astype(np.float64)[flag >= 0]
        intact = flag[flag >= 0] == 0
        if intact.any() and grey:
            values = values[intact]
        values = values[np.isfinite(values)]
        if not len(values):
            return (-1.0, 1.0) if field in fields.SIGNED else (0.0, 1.0)
        low, high = np.percentile(values, AUTO_PERCENTILES)
        return widen(low, high, field in fields.SIGNED)

    def image(self, field, view: View, width, height, value_range=None, section=True,
              mirror=True, cull=True, grey_failed=True, renderer="splat"):
        """(RGB uint8 image (height, width, 3), Drawn) of the particles, without caption
        ((None, None) off process 0 of a decomposed run). `renderer`: "splat" (Taichi kernels
        on the simulation's device, output/rasterise.py) or "ggui" (GGUI on Vulkan): the same
        picture."""
        drawn = self.prepare(field, view, value_range, section, mirror, cull, grey_failed)
        if drawn is None:
            return None, None
        if effective_renderer(renderer) == "splat":
            if self.rasteriser is None:
                self.rasteriser = rasterise.SplatRasteriser()
            image = self.rasteriser.draw(width, height, drawn.camera, (0.0, 0.0, 0.0), drawn.up,
                                         drawn.fov_degrees, drawn.slots, self.position,
                                         self.radius, self.flag, self.colour, LIGHTS,
                                         render.BACKGROUND)
        else:
            image = render.render_image(width, height, drawn.camera, (0.0, 0.0, 0.0), drawn.up,
                                        drawn.add, drawn.fov_degrees, LIGHTS)
        return image, drawn


def effective_renderer(renderer: str) -> str:
    """The renderer a frame is drawn with: `renderer`, but GGUI for "splat" on Taichi's Vulkan
    backend, whose integer atomics inside a thread's loop lose updates (measured on lavapipe:
    15 of 280 atomic_min/atomic_add in one thread's loop took effect; docs/outputs.md), while
    GGUI draws the same picture and is there whenever that backend is."""
    if renderer == "splat" and runtime.is_initialised() and runtime.obtained_arch() == "vulkan":
        return "ggui"
    return renderer


def interior_count(h_factor) -> int:
    """Neighbour count from which a particle is taken to be inside a body, not drawn (hidden by
    the particles around it, which cost the software rasteriser most of its time): 85% of the
    count of an unstrained lattice, (4/3) pi (2 h / dx)^3 - 1 (~74 at h = 1.3 dx). A particle at
    a free surface has about half of it (more when compressed: still below 85%); counts include
    the mirror images, so a particle on a symmetry plane counts as inside, as it is in the
    mirrored body."""
    return max(8, int(0.85 * (4.0 / 3.0 * math.pi * (2.0 * h_factor) ** 3 - 1.0)))


def mirror_table(boundary_list) -> np.ndarray:
    """Rows of boundaries.image_table for the symmetry planes only (every combination of
    perpendicular ones): the images that complete a half or quarter model."""
    symmetric = [b for b in boundary_list if b.type == "symmetry"]
    if not symmetric:
        return np.zeros((0, boundaries.IMAGE_COLUMNS))
    table, count = boundaries.image_table(symmetric)
    return table[:count]


def widen(low, high, signed):
    """A usable colour range from a data range: symmetric about 0 when signed, never empty."""
    low, high = float(low), float(high)
    if signed:
        top = max(abs(low), abs(high))
        return (-top, top) if top > 0 else (-1.0, 1.0)
    if high > low:
        return low, high
    if low == 0.0:
        return 0.0, 1.0
    return min(0.9 * low, 1.1 * low), max(0.9 * low, 1.1 * low)
