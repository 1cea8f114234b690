"""Frames: particles coloured by a scalar field, rendered offscreen with GGUI on a schedule.

Each <frames> element of the scene (a description.FrameSpec) is one output task: at t = 0 and
every `every` seconds it writes OUT/frames/frame_STEP.png (the unnamed first view, called
`frames`) or OUT/frames/VIEW/frame_STEP.png (a named view), STEP = the step number (6 digits).

A frame is drawn on the device: one kernel computes the field of every particle from the
simulation's arrays (fields.scalar_of), adds its mirror images through the scene's symmetry
planes (a quarter model is drawn whole, velocity and stress reflected), and writes them, with
their positions in the view's frame, into fixed slots of the GGUI buffers (those cut away by
the section, or hidden inside a body, moved behind the camera); a second colours them through
the colour map. Only the visible particles' values come back to the host,
and only when the range is automatic (robust minimum and maximum: the 0.5 and 99.5 percentiles
of the visible particles that have not failed; symmetric about 0 for signed fields). Nothing
runs between output stops, so rendering costs the simulation only its own time. In a decomposed
run (parallel.py) each process runs the first kernel on its own particles (halo copies left out:
their neighbour counts are not computed there), and the visible slots of every process are
gathered into process 0's buffers, which only it colours and draws: a frame needs the memory of
the visible particles, not of all of them, and is the single-process picture.

Colour maps (tables sampled from the published maps, linearly interpolated): viridis for
fields >= 0, cool-warm (Moreland) for signed ones (velocity and stress components, pressure),
light grey at 0. Failed particles are drawn dark grey (except when the field is `failed`). A caption
(scene and view, time in µs, step, field with unit, range and whether it is fixed or automatic)
and a colour bar are drawn into the image with a small bitmap font (font.py). Each PNG holds
tEXt entries `time` [s], `step`, `field`, `range`.

Camera: the view's `camera`/`look_at`/`up`/`fov`; defaults from the extent of the scene's
initial particles (as render.preview): looking at the centre from the oblique (1.2, -1.6, 1)
direction, or, with a section, from the cut side (-normal, raised 20 degrees towards `up`), at
a distance where the scene's bounding sphere fills about 90% of the image height.
"""
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import taichi as ti

from . import boundaries, fields, font, materials, render, runtime
from .runner import OutputTask, schedule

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
TEXT_COLOUR = (20, 20, 20)


def colour_table(field: str) -> np.ndarray:
    return COOLWARM if field in fields.SIGNED else VIRIDIS


def map_colours(values, low, high, table) -> np.ndarray:
    """Colours (N, 3) in [0, 1] of values through a table, clamped to [low, high] (host)."""
    t = np.clip((np.asarray(values, dtype=np.float64) - low) / (high - low), 0.0, 1.0)
    x = t * (len(table) - 1)
    j = np.minimum(x.astype(int), len(table) - 2)
    f = (x - j)[..., None]
    return table[j] * (1.0 - f) + table[j + 1] * f


# ----------------------------------------------------------------------- views

@dataclass
class View:
    """A resolved camera (SI, float64 arrays) and section (normal None: no cut)."""

    camera: np.ndarray
    look_at: np.ndarray
    up: np.ndarray
    fov_degrees: float
    section_normal: np.ndarray = None
    section_point: np.ndarray = None


def scene_box(scene):
    """(centre, extent) of the scene's initial particles and their images through the symmetry
    planes (extent: the box diagonal)."""
    positions = np.concatenate([np.asarray(b.positions, dtype=np.float64).reshape(-1, 3)
                                for b in scene.bodies])
    images = [positions @ row[0:9].reshape(3, 3).T + row[9:12]
              for row in mirror_table(scene.boundaries)]
    positions = np.concatenate([positions] + images)
    low, high = positions.min(axis=0), positions.max(axis=0)
    return 0.5 * (low + high), float(np.linalg.norm(high - low)) or 1.0


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    norm = np.linalg.norm(v)
    return v / norm if norm > 0 else v


def resolve_view(spec, scene, box=None) -> View:
    """The View of a FrameSpec, with the defaults filled in from the scene's extent."""
    centre, extent = box if box is not None else scene_box(scene)
    look_at = np.asarray(spec.look_at if spec.look_at is not None else centre, dtype=np.float64)
    up = _unit(spec.up if spec.up is not None else (0.0, 0.0, 1.0))
    normal = _unit(spec.section) if spec.section is not None else None
    point = np.asarray(spec.section_point if spec.section_point is not None else look_at,
                       dtype=np.float64)
    # default distance: the scene's bounding sphere (radius extent / 2) fills ~90% of the height
    distance = 0.55 * extent / math.sin(0.5 * spec.fov)
    if spec.camera is not None:
        camera = np.asarray(spec.camera, dtype=np.float64)
    elif normal is not None:
        raise_dir = up - np.dot(up, normal) * normal
        raise_dir = _unit(raise_dir) if np.linalg.norm(raise_dir) > 1e-6 else np.zeros(3)
        camera = look_at + distance * _unit(-normal + 0.35 * raise_dir)
    else:
        camera = look_at + distance * _unit([1.2, -1.6, 1.0])
    direction = _unit(look_at - camera)
    if np.linalg.norm(np.cross(direction, up)) < 1e-6:  # looking along `up`: any other up
        up = _unit(np.cross(direction, [1.0, 0.0, 0.0] if abs(direction[0]) < 0.9 else [0.0, 1.0, 0.0]))
    return View(camera, look_at, up, math.degrees(spec.fov), normal, point)


# ----------------------------------------------------------------------- device side

@ti.kernel
def _gather(n: ti.i32, code: ti.i32, position: ti.types.ndarray(ndim=1),
            velocity: ti.types.ndarray(ndim=1), density: ti.types.ndarray(ndim=1),
            pressure: ti.types.ndarray(ndim=1), deviatoric_stress: ti.types.ndarray(ndim=1),
            internal_energy: ti.types.ndarray(ndim=1), plastic_strain: ti.types.ndarray(ndim=1),
            failed: ti.types.ndarray(ndim=1), beta: ti.types.ndarray(ndim=1),
            body: ti.types.ndarray(ndim=1), process: ti.types.ndarray(ndim=1), owner: ti.i32,
            material: ti.types.ndarray(ndim=1),
            smoothing_length: ti.types.ndarray(ndim=1), table: ti.types.ndarray(ndim=2),
            neighbour_count: ti.types.ndarray(ndim=1), interior_count: ti.i32,
            images: ti.types.ndarray(ndim=2), n_images: ti.i32,
            origin: ti.types.vector(3, ti.f32), scale: ti.f32, radius_factor: ti.f32,
            cut: ti.i32, normal: ti.types.vector(3, ti.f32), point: ti.types.vector(3, ti.f32),
            out_position: ti.types.ndarray(ndim=1), out_radius: ti.types.ndarray(ndim=1),
            out_value: ti.types.ndarray(ndim=1), out_flag: ti.types.ndarray(ndim=1),
            behind: ti.types.vector(3, ti.f32)):
    """Slot g n + i: particle i (g = 0) or its image through row g - 1 of `images` (reflection
    matrix, shift): position in the view's unit frame, radius, field value (velocity and stress
    reflected with the position), flag = failed (0 | 1), or -1 when not drawn: cut away by the
    section (cut != 0), or inside the body (at least `interior_count` neighbours, 0: none, and not
    within 2 dx of the section: hidden behind others), or another process's (`process` is not
    `owner`, -1: any; a decomposed run's halo copies); such a slot is put at `behind` (behind
    the camera, clipped) with radius 0. Fixed slots, no atomic counter: lavapipe's atomics are not
    reliable (shared/docs/taichi-notes.md), and the picture does not depend on a packing order."""
    for i, g in ti.ndrange(n, n_images + 1):
        x = position[i]
        u = velocity[i]
        s = deviatoric_stress[i]
        if g > 0:
            r = g - 1
            m = ti.Matrix([[images[r, 0], images[r, 1], images[r, 2]],
                           [images[r, 3], images[r, 4], images[r, 5]],
                           [images[r, 6], images[r, 7], images[r, 8]]])
            x = m @ x + ti.Vector([images[r, 9], images[r, 10], images[r, 11]])
            u = m @ u
            sm = m @ ti.Matrix([[s[0], s[3], s[5]], [s[3], s[1], s[4]], [s[5], s[4], s[2]]]) \
                @ m.transpose()
            s = ti.Vector([sm[0, 0], sm[1, 1], sm[2, 2], sm[0, 1], sm[1, 2], sm[0, 2]])
        p = ti.cast(x, ti.f32)
        side = (p - point).dot(normal)
        hidden = interior_count > 0 and neighbour_count[i] >= interior_count
        if cut != 0 and side < 4.0 * radius_factor / scale * ti.cast(smoothing_length[i], ti.f32):
            hidden = False  # on the cut face (within 2 dx of the plane)
        k = g * n + i
        mat = material[i]
        temperature = table[mat, materials.T_ROOM] + internal_energy[i] / table[mat, materials.CV]
        out_value[k] = ti.cast(fields.scalar_of(code, u, s, pressure[i], density[i],
                                                internal_energy[i], plastic_strain[i], failed[i],
                                                beta[i], body[i], temperature, process[i]), ti.f32)
        mine = owner < 0 or process[i] == owner
        if (cut == 0 or side >= 0.0) and not hidden and mine:
            out_position[k] = (p - origin) * scale
            out_radius[k] = ti.cast(smoothing_length[i], ti.f32) * radius_factor
            out_flag[k] = ti.select(failed[i] != 0, 1, 0)
        else:
            out_position[k] = behind
            out_radius[k] = ti.f32(0.0)
            out_flag[k] = -1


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
    gone. In a decomposed run (parallel.py) every process marks its own visible particles, and
    process 0 draws those of every process (`prepare` is collective there, None elsewhere)."""

    def __init__(self, sim):
        self.sim = sim
        mirrors = mirror_table(sim.scene.boundaries)
        self.n_images = len(mirrors)
        self.images = runtime.ndarray(float, (max(len(mirrors), 1), boundaries.IMAGE_COLUMNS))
        if len(mirrors):
            dtype = np.float64 if runtime.current_precision() == "f64" else np.float32
            self.images.from_numpy(mirrors.astype(dtype))
        self.slots = 0
        self._allocate(max(sim.n, 1) * (1 + self.n_images))
        self._luts = {}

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
                cull=True) -> Drawn:
        """Fill the buffers for `field` seen from `view` (range None: automatic); `mirror`:
        with the images through the symmetry planes (a quarter model drawn whole); `cull`:
        without the particles inside the bodies (see `interior_count`)."""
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
        _gather(sim.n, fields.code(field), s.position, s.velocity, s.density, s.pressure,
                s.deviatoric_stress, s.internal_energy, s.plastic_strain, s.failed, s.beta, s.body,
                s.process, sim.rank if sim.decomposed else -1, s.material, s.smoothing_length,
                sim.table, s.neighbour_count,
                interior_count(sim.settings.h_factor) if cull else 0, self.images, images,
                ti.Vector(origin.tolist(), ti.f32), float(scale), float(radius_factor), int(cut),
                ti.Vector(normal.tolist(), ti.f32), ti.Vector(point.tolist(), ti.f32),
                self.position, self.radius, self.value, self.flag, behind)
        if sim.decomposed:
            slots = self._merge(slots, behind)
            if slots is None:
                return None
        automatic = value_range is None
        if automatic:
            low, high = self._automatic_range(field, slots)
        else:
            low, high = float(value_range[0]), float(value_range[1])
        table = colour_table(field)
        _colourise(slots, self.value, self.flag, low, high, self._lut(table), len(table),
                   int(field != "failed"), vec(*FAILED_COLOUR), self.colour)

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
        parts = self.sim.gather_on_root(part)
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

    def _automatic_range(self, field, slots):
        flag = self.flag.to_numpy()[:slots]
        values = self.value.to_numpy()[:slots].astype(np.float64)[flag >= 0]
        intact = flag[flag >= 0] == 0
        if intact.any() and field != "failed":
            values = values[intact]
        values = values[np.isfinite(values)]
        if not len(values):
            return (-1.0, 1.0) if field in fields.SIGNED else (0.0, 1.0)
        low, high = np.percentile(values, AUTO_PERCENTILES)
        return widen(low, high, field in fields.SIGNED)

    def image(self, field, view: View, width, height, value_range=None, section=True,
              mirror=True, cull=True):
        """(RGB uint8 image (height, width, 3), Drawn) of the particles, without caption
        ((None, None) off process 0 of a decomposed run)."""
        drawn = self.prepare(field, view, value_range, section, mirror, cull)
        if drawn is None:
            return None, None
        image = render.render_image(width, height, drawn.camera, (0.0, 0.0, 0.0), drawn.up,
                                    drawn.add, drawn.fov_degrees, LIGHTS)
        return image, drawn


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


# ----------------------------------------------------------------------- caption and colour bar

_PREFIXED = {"pressure": [(1e9, "GPa"), (1e6, "MPa"), (1e3, "kPa"), (1.0, "Pa")],
             "specific_energy": [(1e6, "MJ/kg"), (1e3, "kJ/kg"), (1.0, "J/kg")]}
_UNIT_TEXT = {"kg/m3": "kg/m³"}


def display_unit(field, low, high):
    """(unit text, divisor) to write values of `field` in the range [low, high]."""
    dimension = fields.dimension(field)
    magnitude = max(abs(low), abs(high))
    for divisor, name in _PREFIXED.get(dimension, []):
        if magnitude >= divisor:
            return name, divisor
    if dimension in _PREFIXED:
        return _PREFIXED[dimension][-1][1], 1.0
    unit = fields.unit(field)
    return _UNIT_TEXT.get(unit, unit), 1.0


def _number(value):
    text = f"{value:.4g}"
    return "0" if text in ("-0", "0") else text


def text_scale(height):
    return max(1, int(round(height / 400.0)))


def layout(width, height):
    """Boxes (x0, y0, x1, y1) of the caption (top left) and the colour bar (bottom left) and
    the failed swatch beside it, for an image of width x height."""
    s = text_scale(height)
    margin, pad = 6 * s, 3 * s
    line = font.CELL_HEIGHT * s
    caption = (margin, margin, margin + 2 * pad, margin + 2 * pad + 2 * line)  # x1 set by text
    bar_w = max(60, min(width - 2 * margin - 30 * s, width // 3))
    bar_h = max(6, 8 * s)
    y1 = height - margin - pad - line
    bar = (margin + pad, y1 - bar_h, margin + pad + bar_w, y1)
    swatch = (bar[2] + 6 * s, bar[1], bar[2] + 6 * s + bar_h, bar[3])
    return {"caption": caption, "bar": bar, "swatch": swatch, "scale": s, "pad": pad,
            "line": line, "margin": margin}


def _backdrop(image, x0, y0, x1, y1, alpha=0.8):
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, image.shape[1]), min(y1, image.shape[0])
    if x1 > x0 and y1 > y0:
        region = image[y0:y1, x0:x1].astype(np.float32)
        image[y0:y1, x0:x1] = (region * (1 - alpha) + 255.0 * alpha).astype(np.uint8)


def caption_lines(scene_name, view_name, time, step, field, low, high, automatic):
    unit, divisor = display_unit(field, low, high)
    unit_text = f" [{unit}]" if unit else ""
    how = (f"auto: {AUTO_PERCENTILES[0]:g}–{AUTO_PERCENTILES[1]:g} % of visible"
           if automatic else "fixed")
    title = scene_name if view_name in (None, "", "frames") else f"{scene_name} / {view_name}"
    return [f"{title}   t = {time * 1e6:.3f} µs   step {step}",
            f"{field}{unit_text}   {_number(low / divisor)} – {_number(high / divisor)} ({how})"]


def decorate(image, lines, field, low, high, show_failed=True):
    """Draw the caption `lines` and the colour bar of `field` over [low, high] into `image`."""
    height, width, _ = image.shape
    box = layout(width, height)
    s, pad, line = box["scale"], box["pad"], box["line"]
    x0, y0 = box["caption"][:2]
    text_w = max(font.text_size(t, s)[0] for t in lines)
    _backdrop(image, x0, y0, x0 + text_w + 2 * pad, y0 + len(lines) * line + 2 * pad)
    for k, text in enumerate(lines):
        font.draw_text(image, x0 + pad, y0 + pad + k * line, text, s, TEXT_COLOUR)
    # colour bar with its end and middle values below it
    bx0, by0, bx1, by1 = box["bar"]
    unit, divisor = display_unit(field, low, high)
    labels = [_number(low / divisor), _number(0.5 * (low + high) / divisor),
              _number(high / divisor) + (f" {unit}" if unit else "")]
    right = box["swatch"][2] + (font.text_size(" failed", s)[0] if show_failed else 0)
    right = max(right, bx1 + font.text_size(labels[2], s)[0] // 2)
    _backdrop(image, bx0 - pad, by0 - pad, right + pad, by1 + line + pad)
    table = colour_table(field)
    ramp = map_colours(np.linspace(0.0, 1.0, bx1 - bx0), 0.0, 1.0, table)
    image[by0:by1, bx0:bx1] = (ramp[None, :, :] * 255.0 + 0.5).astype(np.uint8)
    numbers_w = [font.text_size(text.split(" ")[0], s)[0] for text in labels]
    for x, text, w in zip((bx0, (bx0 + bx1) // 2 - numbers_w[1] // 2, bx1 - numbers_w[2] // 2),
                          labels, numbers_w):
        font.draw_text(image, x, by1 + s, text, s, TEXT_COLOUR)
    if show_failed:
        sx0, sy0, sx1, sy1 = box["swatch"]
        image[sy0:sy1, sx0:sx1] = np.array(FAILED_COLOUR) * 255
        font.draw_text(image, sx1 + 2 * s, sy0 - s, "failed", s, TEXT_COLOUR)
    return image


# ----------------------------------------------------------------------- the output task

def frame_folder(out_dir, view_name) -> Path:
    """OUT/frames for the unnamed view (`frames`), OUT/frames/VIEW for a named one."""
    base = Path(out_dir) / "frames"
    return base if view_name == "frames" else base / view_name


def frame_path(out_dir, view_name, step) -> Path:
    return frame_folder(out_dir, view_name) / f"frame_{int(step):06d}.png"


class FrameTask(OutputTask):
    """OUT/frames[/VIEW]/frame_STEP.png every <frames every>, and at t = 0."""

    name = "frames"
    root = True

    def __init__(self, spec, scene, out_dir, renderer, box=None):
        self.spec, self.scene_name, self.out_dir = spec, scene.name, Path(out_dir)
        self.view = resolve_view(spec, scene, box)
        self.renderer = renderer
        self.root = renderer.sim.is_root  # the process that writes the files
        self.written, self.seconds = 0, 0.0  # frames written by this process, time spent

    def times(self, end_time):
        return schedule(self.spec.every, end_time)

    def render(self, sim):
        """The decorated frame (RGB uint8) of the current state."""
        spec = self.spec
        image, drawn = self.renderer.image(spec.field, self.view, spec.width, spec.height,
                                           spec.range)
        if drawn is None:  # not process 0 of a decomposed run
            return None, None
        lines = caption_lines(self.scene_name, spec.name, sim.time, sim.step_count, spec.field,
                              drawn.low, drawn.high, drawn.automatic)
        return decorate(image, lines, spec.field, drawn.low, drawn.high, spec.field != "failed"), drawn

    def write(self, sim):
        import time as clock
        from .output import atomic_write
        started = clock.perf_counter()
        image, drawn = self.render(sim)
        if image is None:
            return
        text = {"time": repr(float(sim.time)), "step": str(sim.step_count), "field": self.spec.field,
                "range": f"{drawn.low!r} {drawn.high!r}",
                "range_kind": "automatic" if drawn.automatic else "fixed",
                "scene": self.scene_name, "view": self.spec.name, "Software": "taichi_sph"}
        atomic_write(frame_path(self.out_dir, self.spec.name, sim.step_count),
                     lambda tmp: render._write_png(tmp, image, text, level=3))
        self.written += 1
        self.seconds += clock.perf_counter() - started

    def resume(self, time):
        """Drop the frames written after `time` (those of the run being continued)."""
        if not self.root:
            return
        folder = frame_folder(self.out_dir, self.spec.name)
        for path in sorted(folder.glob("frame_*.png")):
            try:
                later = float(render.read_png_text(path)["time"]) > time * (1 + 1e-12)
            except (OSError, KeyError, ValueError):
                later = True  # unreadable: rewritten if its step comes again
            if later:
                path.unlink()


def tasks(scene, sim, out_dir) -> list:
    """One FrameTask per <frames> of the scene; they share the window and the device buffers."""
    specs = list(scene.output.frames) if scene.output is not None else []
    if not specs:
        return []
    if render.window_is_visible():
        print("note: <frames> are not written while the interactive window is open (GGUI "
              "allows one window per process); run without --gui to write them", file=sys.stderr)
        return []
    problem = None
    if sim.is_root:  # the process that draws (a decomposed run's others only mark particles)
        for spec in specs:
            render.reserve(spec.width, spec.height)
        try:
            render.open_window(1, 1)  # now (at the reserved size): a missing Vulkan shows before t = 0
        except RuntimeError as error:
            problem = str(error)
    problem = sim.broadcast(problem)  # every process of a decomposed run stops alike
    if problem is not None:
        from .errors import BackendError
        raise BackendError(f"the scene's <frames> are rendered with Taichi's GGUI, which needs "
                           f"Vulkan ({problem}): install a GPU driver or Mesa's software Vulkan "
                           f"(apt-get install mesa-vulkan-drivers), or remove the <frames>")
    renderer = ParticleRenderer(sim)
    box = scene_box(scene)
    return [FrameTask(spec, scene, out_dir, renderer, box) for spec in specs]
