"""Offscreen GGUI rendering (Vulkan; Mesa's lavapipe on a machine without a GPU), and the preview.

`preview(scene, path)` draws every particle coloured by body, and the slices' geometry as lines,
from an oblique view and a section view (cut through the scene's centre, normal to the view's
right-hand axis), side by side in one PNG: a mistake in geometry or slices shows before a run. It is drawn
by the frames' Taichi kernels (rasterise.py) and needs no Vulkan.
Below the views a legend names each view, each body's colour (with its material, particle count
and role) and each slice's outline colour, in the frames' caption font (font.py, frames.py).
One GGUI window per process, reused.
"""
import numpy as np
import taichi as ti

from taichi_sph.output import font

BODY_COLOURS = np.array([[0.85, 0.33, 0.10], [0.00, 0.45, 0.74], [0.47, 0.67, 0.19],
                         [0.49, 0.18, 0.56], [0.93, 0.69, 0.13], [0.30, 0.75, 0.93]])
# slice outlines: dark colours none of the bodies has, so an outline reads against any body
SLICE_COLOURS = np.array([[0.0, 0.0, 0.0], [0.80, 0.0, 0.55], [0.0, 0.50, 0.40],
                          [0.55, 0.0, 0.0], [0.45, 0.45, 0.45]])
BACKGROUND = (1.0, 1.0, 1.0)
# GGUI (Taichi 1.7.4) crashes (SIGSEGV) when one of two windows is destroyed, and so at the exit
# of any process that made two: the process has one window at a time, offscreen unless the
# interactive window opened it visible, and renders every view size through it (a view smaller
# than the window is its centre, drawn with a wider field of view; see `render_image`). A window
# also holds the Taichi program it was made under (it crashes once a ti.init replaced that): after
# a re-initialisation the old window is destroyed first, then a new one made.
_window = {}     # "window", "size" (W, H), "visible", "runtime" (Taichi's, when it was made)
_reserved = [0, 0]  # the smallest size the window will have when it is made
_warned = set()


def reserve(width, height):
    """Make the process's window (when it is made) at least width x height: call it for every
    view size before rendering the first (a view larger than the window is rendered at the
    window's size and enlarged)."""
    _reserved[0], _reserved[1] = max(_reserved[0], int(width)), max(_reserved[1], int(height))


def open_window(width, height, title="taichi_sph", visible=False):
    """The process's GGUI window, made now at (at least) width x height; visible for the
    interactive window (then offscreen rendering is not available: see `window_is_visible`)."""
    if "window" in _window and _window["runtime"] is not ti.lang.impl.get_runtime():
        old = _window.pop("window")  # made under a program that ti.init has replaced
        _window.clear()
        old.destroy()
    if "window" in _window:
        if visible and not _window["visible"]:
            raise RuntimeError("an offscreen GGUI window exists already: the visible window must "
                               "be opened before any rendering")
        return _window["window"]
    reserve(width, height)
    size = tuple(_reserved) if not visible else (int(width), int(height))
    _window.update(window=ti.ui.Window(title, size, show_window=visible), size=size, visible=visible,
                   runtime=ti.lang.impl.get_runtime())
    return _window["window"]


def window_is_visible() -> bool:
    return bool(_window.get("visible"))


def _get_window(width, height):
    return open_window(width, height)


def unit_frame(camera, look_at):
    """(origin, scale) of the frame views are drawn in: coordinates are mapped to a unit-sized
    frame around `look_at` first (camera 3 units away), because GGUI's camera clips closer than
    0.1 units, which would hide a millimetre-sized scene given in metres."""
    distance = float(np.linalg.norm(np.asarray(camera, dtype=np.float64) - np.asarray(look_at)))
    return np.asarray(look_at, dtype=np.float64), 1.0 / max(distance / 3.0, 1e-30)


def compose(window, camera, look_at, up, fov_degrees, add, lights=(0.6, 0.5)):
    """Set up `window`'s canvas: camera (in the unit frame), lights (ambient, point light at
    the camera), background, and `add(scene)` to put particles and lines in."""
    canvas = window.get_canvas()
    scene = window.get_scene()
    cam = ti.ui.Camera()
    cam.position(*map(float, camera))
    cam.lookat(*map(float, look_at))
    cam.up(*map(float, up))
    cam.fov(float(fov_degrees))
    scene.set_camera(cam)
    scene.ambient_light((lights[0],) * 3)
    scene.point_light(pos=tuple(map(float, camera)), color=(lights[1],) * 3)
    # on a GPU arch (Vulkan: the device GGUI shares) the kernels that filled the buffers may
    # still run: without these syncs lavapipe drew stale or missing particles
    ti.sync()
    add(scene)
    ti.sync()
    canvas.set_background_color(BACKGROUND)
    canvas.scene(scene)


def render_image(width, height, camera, look_at, up, add, fov_degrees=35.0, lights=(0.6, 0.5)):
    """Render a view of width x height pixels offscreen; returns RGB uint8 (height, width, 3).

    The view is the centre of the process's window, drawn with the vertical field of view
    widened so that the centre covers `fov_degrees`: same pixels as a window of the view's size."""
    if window_is_visible():
        raise RuntimeError("offscreen rendering is not available while the interactive window is open")
    window = _get_window(width, height)
    big_w, big_h = _window["size"]
    shrink = min(1.0, big_w / width, big_h / height)
    w, h = max(1, int(width * shrink)), max(1, int(height * shrink))
    if shrink < 1.0 and (width, height) not in _warned:
        _warned.add((width, height))
        import warnings
        warnings.warn(f"rendering {width}x{height} views at {w}x{h}, enlarged: the process's GGUI "
                      f"window is {big_w}x{big_h} (render.reserve the largest size first)")
    half = np.radians(fov_degrees) / 2.0
    wide = 2.0 * np.degrees(np.arctan(np.tan(half) * big_h / h))
    compose(window, camera, look_at, up, wide, add, lights)
    buffer = window.get_image_buffer_as_numpy()  # (W, H, 4) float32, y up
    top, left = (big_h - h) // 2, (big_w - w) // 2
    image = np.flipud(buffer.transpose(1, 0, 2))[top:top + h, left:left + w, :3]
    image = (np.clip(image, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    if (w, h) != (width, height):  # nearest-neighbour enlargement
        rows = np.minimum((np.arange(height) * h) // height, h - 1)
        cols = np.minimum((np.arange(width) * w) // width, w - 1)
        image = image[rows][:, cols]
    return image


def _slice_segments(slice_spec):
    """Line segments (pairs of points) outlining a slice: segment, parallelogram or box."""
    p = [np.asarray(q, dtype=np.float64) for q in slice_spec.points]
    if slice_spec.type == "line":
        return [(p[0], p[1])]
    o, a, b = p[0], p[1] - p[0], p[2] - p[0]
    if slice_spec.type == "plane":
        corners = [o, o + a, o + a + b, o + b]
        return [(corners[i], corners[(i + 1) % 4]) for i in range(4)]
    c = p[3] - p[0]
    segments = []
    for base in (o, o + c):
        corners = [base, base + a, base + a + b, base + b]
        segments += [(corners[i], corners[(i + 1) % 4]) for i in range(4)]
    segments += [(o + d, o + d + c) for d in (np.zeros(3), a, a + b, b)]
    return segments


def render_view(positions, colours, camera, look_at, up, width, height, radius, outlines=(),
                fov_degrees=35.0, lights=(0.6, 0.5)):
    """Render particles (N,3) with colours (N,3), and `outlines` (pairs of a list of line
    segments and its RGB colour) to an RGB uint8 image (height, width, 3).

    The particles are drawn by the frames' Taichi kernels (rasterise.SplatRasteriser: GGUI's
    picture, no Vulkan needed), the outlines on the host over them, 3 pixels wide and not hidden
    by the particles (a slice inside a body stays visible in the preview)."""
    from taichi_sph.output import rasterise
    from taichi_sph.solver import runtime
    origin, scale = unit_frame(camera, look_at)
    positions = (np.asarray(positions, dtype=np.float64) - origin) * scale
    camera = (np.asarray(camera, dtype=np.float64) - origin) * scale
    vec3 = ti.types.vector(3, ti.f32)
    count = max(len(positions), 1)   # one undrawn slot when there is nothing to draw
    pos = runtime.ndarray(vec3, count)
    col = runtime.ndarray(vec3, count)
    rad = runtime.ndarray(ti.f32, count)
    flag = runtime.ndarray(ti.i32, count)
    if len(positions):
        pos.from_numpy(positions.astype(np.float32))
        col.from_numpy(np.asarray(colours, dtype=np.float32))
        rad.from_numpy(np.full(count, radius * scale, np.float32))
        flag.from_numpy(np.zeros(count, np.int32))
    else:
        flag.from_numpy(np.full(1, -1, np.int32))
    image = rasterise.SplatRasteriser().draw(width, height, camera, (0.0, 0.0, 0.0), up,
                                             fov_degrees, count, pos, rad, flag, col, lights,
                                             BACKGROUND)
    image = np.array(image)
    for segments, colour in outlines:
        rgb = (np.clip(np.asarray(colour, dtype=np.float64), 0.0, 1.0) * 255.0 + 0.5)
        for a, b in segments:
            draw_segment(image, [(np.asarray(q, dtype=np.float64) - origin) * scale for q in (a, b)],
                         camera, up, fov_degrees, rgb.astype(np.uint8))
    return image


def project(points, camera, up, fov_degrees, width, height, look_at=(0.0, 0.0, 0.0)):
    """Pixel coordinates (column, row from the top) and depth of points (N,3) seen by the
    pinhole camera of rasterise.SplatRasteriser (the same frame, focal length and rows)."""
    camera = np.asarray(camera, dtype=np.float64)
    forward = np.asarray(look_at, dtype=np.float64) - camera
    forward /= np.linalg.norm(forward) or 1.0
    right = np.cross(forward, np.asarray(up, dtype=np.float64))
    right /= np.linalg.norm(right) or 1.0
    true_up = np.cross(right, forward)
    focal = 0.5 * height / np.tan(0.5 * np.radians(fov_degrees))
    d = np.asarray(points, dtype=np.float64) - camera
    depth = d @ forward
    safe = np.where(depth > 1e-12, depth, np.nan)
    column = 0.5 * width + focal * (d @ right) / safe
    row = 0.5 * height - focal * (d @ true_up) / safe
    return column, row, depth


def draw_segment(image, ends, camera, up, fov_degrees, rgb, half_width=1):
    """Draw the 3D segment `ends` into image (H, W, 3) in place, (2 half_width + 1) pixels
    wide; the parts behind the camera are left out."""
    height, width = image.shape[:2]
    a, b = (np.asarray(q, dtype=np.float64) for q in ends)
    samples = np.linspace(0.0, 1.0, 2)[:, None]
    column, row, depth = project(a + samples * (b - a), camera, up, fov_degrees, width, height)
    length = np.hypot(column[1] - column[0], row[1] - row[0])
    if not np.isfinite(length):  # an end behind the camera: sample in 3D instead
        samples = np.linspace(0.0, 1.0, 4 * max(width, height))[:, None]
        column, row, depth = project(a + samples * (b - a), camera, up, fov_degrees, width, height)
    else:
        t = np.linspace(0.0, 1.0, int(np.ceil(2 * length)) + 2)
        column = column[0] + t * (column[1] - column[0])
        row = row[0] + t * (row[1] - row[0])
    keep = np.isfinite(column) & np.isfinite(row)
    j, i = np.floor(column[keep]).astype(np.int64), np.floor(row[keep]).astype(np.int64)
    for di in range(-half_width, half_width + 1):
        for dj in range(-half_width, half_width + 1):
            ii, jj = i + di, j + dj
            inside = (ii >= 0) & (ii < height) & (jj >= 0) & (jj < width)
            image[ii[inside], jj[inside]] = rgb


def preview(scene, path, width=800, height=600):
    """Write the oblique + section preview of `scene` (a SceneDescription), with its legend
    below the two views (each width x height), to `path` (PNG); returns the image."""
    from taichi_sph.solver import runtime
    if not runtime.is_initialised():
        runtime.init("cpu", "f32")
    positions = np.concatenate([b.positions for b in scene.bodies])
    body = np.concatenate([np.full(len(b.positions), i) for i, b in enumerate(scene.bodies)])
    colours = BODY_COLOURS[body % len(BODY_COLOURS)]
    low, high = positions.min(axis=0), positions.max(axis=0)
    centre = 0.5 * (low + high)
    extent = float(np.linalg.norm(high - low)) or 1.0
    dx = min(b.dx for b in scene.bodies)
    slices = list(scene.output.slices) if scene.output is not None else []
    # line slices drawn last: one along a plane's edge (an axis on a section) stays visible
    order = sorted(range(len(slices)), key=lambda k: slices[k].type == "line")
    outlines = [(_slice_segments(slices[k]), slice_colour(k)) for k in order]
    oblique = centre + extent * np.array([1.2, -1.6, 1.0])
    views = [render_view(positions, colours, oblique, centre, (0, 0, 1), width, height, 0.5 * dx,
                         outlines)]
    # section: the half behind the plane y = centre, seen from -y; a model cut by a symmetry
    # plane normal to y already shows its section on that plane
    cut_by_symmetry = any(b.type == "symmetry" and abs(abs(np.asarray(b.normal)[1]) - 1) < 1e-9
                          for b in scene.boundaries)
    keep = np.ones(len(positions), bool) if cut_by_symmetry else positions[:, 1] >= centre[1]
    side = centre + extent * np.array([0.0, -2.2, 0.0])
    views.append(render_view(positions[keep], colours[keep], side, centre, (0, 0, 1), width, height,
                             0.5 * dx, outlines))
    section_title = ("section: the symmetry plane, seen from -y" if cut_by_symmetry else
                     f"section: the half y >= {centre[1] * 1e3:.4g} mm, seen from -y")
    titles = [f"{scene.name}: oblique view", section_title]
    image = np.concatenate(views, axis=1)
    image = np.concatenate([image, draw_legend(titles, legend_entries(scene), width, height)])
    from taichi_sph.output.files import atomic_write
    atomic_write(path, lambda tmp: _write_png(tmp, image))
    return image


def slice_colour(k):
    """The outline colour (RGB in [0, 1]) of the scene's k-th slice."""
    return SLICE_COLOURS[k % len(SLICE_COLOURS)]


def legend_entries(scene):
    """(kind, label, colour in [0, 1]) of each body ("body": its particles' colour) and each
    slice ("line" or "outline": its outline colour), in the scene's order."""
    entries = []
    for i, b in enumerate(scene.bodies):
        role = "" if b.role in (None, "", "other") else f", {b.role}"
        entries.append(("body", f"{b.name}: {b.material}, {len(b.positions)} particles{role}",
                        BODY_COLOURS[i % len(BODY_COLOURS)]))
    slices = scene.output.slices if scene.output is not None else []
    for k, s in enumerate(slices):
        kind = "line" if s.type == "line" else "outline"
        entries.append((kind, f"slice {s.name} ({s.type})", slice_colour(k)))
    return entries


def legend_layout(titles, entries, view_width, view_height):
    """Where draw_legend puts things, in a strip of 2 x view_width columns: a dict with
    `scale`, `line` (row height), `height` (of the strip), `titles` ((x, y) of each view's
    title) and `entries` ((x, y) of each entry's symbol, the label drawn after it)."""
    s = font.text_scale(view_height)
    margin, line = 6 * s, font.CELL_HEIGHT * s
    symbol = 3 * font.CELL_WIDTH * s  # a swatch or a short piece of outline, then a gap
    titles_at = [(k * view_width + margin, margin) for k in range(len(titles))]
    x, y = margin, margin + int(1.5 * line)
    entries_at = []
    for _, label, _ in entries:
        w = symbol + font.text_size(label, s)[0]
        if x > margin and x + w > 2 * view_width - margin:  # wrap to the next row
            x, y = margin, y + int(1.4 * line)
        entries_at.append((x, y))
        x += w + 4 * font.CELL_WIDTH * s
    return {"scale": s, "line": line, "height": y + line + margin, "titles": titles_at,
            "entries": entries_at, "symbol": symbol}


def draw_legend(titles, entries, view_width, view_height):
    """The legend strip (RGB uint8, 2 x view_width wide, white): each view's title under it,
    then each entry's symbol (a filled swatch for a body, a line or a rectangle outline for a
    slice) and label, flowing over rows."""
    box = legend_layout(titles, entries, view_width, view_height)
    s, line = box["scale"], box["line"]
    strip = np.full((box["height"], 2 * view_width, 3), 255, np.uint8)
    for (x, y), text in zip(box["titles"], titles):
        font.draw_text(strip, x, y, text, s, font.TEXT_COLOUR)
    for (x, y), (kind, label, colour) in zip(box["entries"], entries):
        rgb = (np.asarray(colour) * 255.0 + 0.5).astype(np.uint8)
        x0, x1, y0, y1 = x, x + 2 * font.CELL_WIDTH * s, y, y + line - 2 * s
        if kind == "body":
            strip[y0:y1, x0:x1] = rgb
        elif kind == "line":
            middle = (y0 + y1) // 2
            strip[middle - s:middle + s + 1, x0:x1] = rgb
        else:  # a rectangle outline, 2 s thick
            t = 2 * s
            strip[y0:y0 + t, x0:x1] = strip[y1 - t:y1, x0:x1] = rgb
            strip[y0:y1, x0:x0 + t] = strip[y0:y1, x1 - t:x1] = rgb
        font.draw_text(strip, x + box["symbol"], y, label, s, font.TEXT_COLOUR)
    return strip


def _write_png(path, image, text=None, level=6):
    """Minimal PNG writer (8-bit RGB), so rendering needs no imaging library. `text`: a dict of
    tEXt entries (Latin-1 keys and values), e.g. the time and step of a frame."""
    import struct
    import zlib
    image = np.ascontiguousarray(image, dtype=np.uint8)
    height, width, _ = image.shape
    raw = np.concatenate([np.zeros((height, 1), np.uint8), image.reshape(height, -1)], axis=1)

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))
    notes = b"".join(chunk(b"tEXt", f"{key}\0{value}".encode("latin-1", "replace"))
                     for key, value in (text or {}).items())
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
                + notes + chunk(b"IDAT", zlib.compress(raw.tobytes(), level)) + chunk(b"IEND", b""))


def read_png_text(path) -> dict:
    """The tEXt entries of a PNG file (those before its image data)."""
    import struct
    entries = {}
    with open(path, "rb") as f:
        if f.read(8) != b"\x89PNG\r\n\x1a\n":
            raise ValueError(f"{path}: not a PNG file")
        while True:
            head = f.read(8)
            if len(head) < 8:
                break
            length, tag = struct.unpack(">I4s", head)
            if tag in (b"IDAT", b"IEND"):
                break
            data = f.read(length)
            f.read(4)
            if tag == b"tEXt" and b"\0" in data:
                key, value = data.split(b"\0", 1)
                entries[key.decode("latin-1")] = value.decode("latin-1")
    return entries
