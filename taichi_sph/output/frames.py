"""Frames: particles coloured by a scalar field, rendered on a schedule: by Taichi kernels on the
simulation's own device (<frames renderer="splat">, the default: output/rasterise.py, no Vulkan
needed) or offscreen with GGUI on Vulkan (renderer="ggui"; Mesa's software Vulkan without a
GPU); both draw the same picture, the first about 4x faster on a CPU
(docs/studies/performance_frame_renderers.md).

Each <frames> element of the scene (a description.FrameSpec) is one output task: at t = 0 and
every `every` seconds it writes OUT/frames/frame_STEP.png (the unnamed first view, called
`frames`) or OUT/frames/VIEW/frame_STEP.png (a named view), STEP = the step number (6 digits).

A frame is drawn on the device (particle_renderer.py): one kernel computes the field of every particle from the
simulation's arrays (fields.scalar_of), adds its mirror images through the scene's symmetry
planes (a quarter model is drawn whole, velocity and stress reflected), and writes them, with
their positions in the view's frame, into fixed slots of the GGUI buffers (those cut away by
the section, or hidden inside a body, moved behind the camera); a second colours them through
the colour map. Only the visible particles' values come back to the host,
and only when the range is automatic (robust minimum and maximum: the 0.5 and 99.5 percentiles
of the visible particles that have not failed; symmetric about 0 for signed fields). Nothing
runs between output stops, so rendering costs the simulation only its own time. In a decomposed
run (parallel/distributed.py) each process runs the first kernel on its own particles (halo copies left out:
their neighbour counts are not computed there), and the visible slots of every process are
gathered into process 0's buffers, which only it colours and draws: a frame needs the memory of
the visible particles, not of all of them, and is the single-process picture.

Colour maps (tables sampled from the published maps, linearly interpolated): viridis for
fields >= 0, cool-warm (Moreland) for signed ones (velocity and stress components, pressure),
light grey at 0. Failed particles are drawn dark grey (except when the field is `failed`, or
with <frames failed="field">, which colours them like the others: a debris cloud). A caption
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
from pathlib import Path

import numpy as np

from taichi_sph.output import fields, font, render
from taichi_sph.output.particle_renderer import (  # noqa: F401  (the names frames.* has always offered)
    AUTO_PERCENTILES, COOLWARM, FAILED_COLOUR, LIGHTS, VIRIDIS, Drawn, ParticleRenderer, View,
    colour_table, effective_renderer, interior_count, map_colours, mirror_table, widen)
from taichi_sph.output.tasks import OutputTask, schedule



# ----------------------------------------------------------------------- views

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


def layout(width, height):
    """Boxes (x0, y0, x1, y1) of the caption (top left) and the colour bar (bottom left) and
    the failed swatch beside it, for an image of width x height."""
    s = font.text_scale(height)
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
        font.draw_text(image, x0 + pad, y0 + pad + k * line, text, s, font.TEXT_COLOUR)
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
        font.draw_text(image, x, by1 + s, text, s, font.TEXT_COLOUR)
    if show_failed:
        sx0, sy0, sx1, sy1 = box["swatch"]
        image[sy0:sy1, sx0:sx1] = np.array(FAILED_COLOUR) * 255
        font.draw_text(image, sx1 + 2 * s, sy0 - s, "failed", s, font.TEXT_COLOUR)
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

    name = kind = "frames"
    root = True

    def __init__(self, spec, scene, out_dir, renderer, box=None):
        self.spec, self.scene_name, self.out_dir = spec, scene.name, Path(out_dir)
        self.view = resolve_view(spec, scene, box)
        self.renderer = renderer
        self.root = renderer.sim.processes.is_root  # the process that writes the files
        self.written, self.seconds = 0, 0.0  # frames written by this process, time spent

    def times(self, end_time):
        return schedule(self.spec.every, end_time)

    def render(self, sim):
        """The decorated frame (RGB uint8) of the current state."""
        spec = self.spec
        grey_failed = spec.failed == "grey"
        image, drawn = self.renderer.image(spec.field, self.view, spec.width, spec.height,
                                           spec.range, grey_failed=grey_failed,
                                           renderer=spec.renderer)
        if drawn is None:  # not process 0 of a decomposed run
            return None, None
        lines = caption_lines(self.scene_name, spec.name, sim.time, sim.step_count, spec.field,
                              drawn.low, drawn.high, drawn.automatic)
        return decorate(image, lines, spec.field, drawn.low, drawn.high,
                        grey_failed and spec.field != "failed"), drawn

    def write(self, sim):
        import time as clock
        from taichi_sph.output.files import atomic_write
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
    """One FrameTask per <frames> of the scene; they share the device buffers (and GGUI's window:
    opened here when a view is drawn with renderer="ggui", so that a missing Vulkan stops the run
    before t = 0)."""
    specs = list(scene.output.frames) if scene.output is not None else []
    if not specs:
        return []
    if render.window_is_visible() and any(effective_renderer(spec.renderer) == "ggui" for spec in specs):
        print('note: <frames renderer="ggui"> are not written while the interactive window is '
              "open (GGUI allows one window per process); run without --gui to write them, or "
              'draw them with renderer="splat"', file=sys.stderr)
        specs = [spec for spec in specs if effective_renderer(spec.renderer) != "ggui"]
        if not specs:
            return []
    problem = None
    ggui = [spec for spec in specs if effective_renderer(spec.renderer) == "ggui"]
    if ggui and sim.processes.is_root:  # the process that draws (a decomposed run's others only mark particles)
        for spec in ggui:
            render.reserve(spec.width, spec.height)
        try:
            render.open_window(1, 1)  # now (at the reserved size): a missing Vulkan shows before t = 0
        except RuntimeError as error:
            problem = str(error)
    problem = sim.processes.broadcast(problem)  # every process of a decomposed run stops alike
    if problem is not None:
        from taichi_sph.errors import BackendError
        names = ", ".join(f"'{spec.name}'" for spec in ggui)
        raise BackendError(f"the scene's <frames> {names} are rendered with Taichi's GGUI "
                           f'(renderer="ggui"), which needs Vulkan ({problem}): install a GPU '
                           f"driver or Mesa's software Vulkan (apt-get install mesa-vulkan-drivers), "
                           f'or draw them with renderer="splat" (no Vulkan needed)')
    renderer = ParticleRenderer(sim)
    box = scene_box(scene)
    return [FrameTask(spec, scene, out_dir, renderer, box) for spec in specs]
