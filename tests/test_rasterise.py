"""The splat rasteriser of frames (output/rasterise.py) against the pinhole camera it states:
a sphere covers the pixels whose centres lie within its sprite radius around its projection,
the nearer of two spheres hides the farther whatever their order, equal depths go to the later
slot, shading is the colour times (ambient + light facing), undrawn and behind-camera slots
leave the background; and, where Vulkan exists, it draws the picture GGUI draws, and Taichi's
Vulkan backend still loses atomics in a thread's loop (why a --arch vulkan run uses GGUI)."""
import math
from pathlib import Path

import numpy as np
import pytest
import taichi as ti

from taichi_sph.output import rasterise, render
from taichi_sph.solver import runtime

W, H = 400, 300   # the size of the tests' GGUI window (test_frames.py): no widening
FOV = 40.0
LIGHTS = (0.7, 0.35)
CAMERA, LOOK_AT, UP = (0.0, 0.0, 3.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)
BACKGROUND = (1.0, 1.0, 1.0)


@pytest.fixture(params=["f32", "f64"])
def precision(request):
    runtime.init("cpu", request.param)
    return request.param


def _draw(spheres, flags=None, camera=CAMERA):
    """spheres: (x, y, z, radius, r, g, b) rows, drawn in this order (slot = row)."""
    spheres = np.asarray(spheres, dtype=np.float32).reshape(-1, 7)
    n = len(spheres)
    vec3 = ti.types.vector(3, ti.f32)
    position, colour = runtime.ndarray(vec3, n), runtime.ndarray(vec3, n)
    radius, flag = runtime.ndarray(ti.f32, n), runtime.ndarray(ti.i32, n)
    position.from_numpy(spheres[:, 0:3])
    radius.from_numpy(spheres[:, 3])
    colour.from_numpy(spheres[:, 4:7])
    flag.from_numpy(np.zeros(n, np.int32) if flags is None else np.asarray(flags, np.int32))
    return rasterise.SplatRasteriser().draw(W, H, camera, LOOK_AT, UP, FOV, n, position, radius,
                                            flag, colour, LIGHTS, BACKGROUND)


def _sprite_radius(centre, radius, camera=CAMERA):
    """GGUI's sprite radius in pixels (rasterise module docstring)."""
    focal = 0.5 * H / math.tan(math.radians(FOV / 2))
    return focal * W / H * radius / np.linalg.norm(np.asarray(centre) - camera)


def test_a_sphere_covers_its_sprite_disk_around_its_projection(precision):
    centre, radius = (0.4, -0.3, 0.2), 0.05
    image = _draw([(*centre, radius, 1.0, 0.0, 0.0)])
    drawn = ~np.all(image == 255, axis=2)
    rows, cols = np.nonzero(drawn)
    # pinhole projection: x right, y up, image rows from the top
    focal = 0.5 * H / math.tan(math.radians(FOV / 2))
    depth = CAMERA[2] - centre[2]
    expected_col = W / 2 + focal * centre[0] / depth
    expected_row = H / 2 - focal * centre[1] / depth
    assert abs(cols.mean() + 0.5 - expected_col) < 0.3 and abs(rows.mean() + 0.5 - expected_row) < 0.3
    # the count of pixel centres within a circle of radius R differs from pi R^2 by less than
    # the pixels its boundary crosses (< 2 pi R + 4)
    big_r = _sprite_radius(centre, radius)
    assert abs(drawn.sum() - math.pi * big_r ** 2) < 2 * math.pi * big_r + 4
    # and every drawn pixel centre lies within R of the projection
    assert np.hypot(cols + 0.5 - expected_col, rows + 0.5 - expected_row).max() < big_r + 0.5


def test_the_nearer_sphere_hides_the_farther_in_either_order(precision):
    near = (0.02, 0.0, 0.5, 0.06, 0.0, 0.0, 1.0)   # blue, nearer the camera (z = 3)
    far = (0.0, 0.0, 0.0, 0.08, 1.0, 0.0, 0.0)     # red, behind it
    one, other = _draw([near, far]), _draw([far, near])
    assert np.array_equal(one, other)
    centre = one[H // 2, W // 2 + 1]
    assert centre[2] > 150 and centre[0] < 10      # blue in front
    assert np.any((one[:, :, 0] > 150) & (one[:, :, 2] < 10))  # red where blue does not cover


def test_equal_depths_go_to_the_later_slot(precision):
    red, green = (0.0, 0.0, 0.0, 0.05, 1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.05, 0.0, 1.0, 0.0)
    assert _draw([red, green])[H // 2, W // 2][1] > 150
    assert _draw([green, red])[H // 2, W // 2][0] > 150


def test_shading_is_the_colour_times_ambient_plus_light_facing(precision):
    colour = (0.8, 0.4, 0.2)
    image = _draw([(0.0, 0.0, 0.0, 0.2, *colour)]).astype(float)
    # the pixel next to the centre faces the camera (facing ~ 1): (ambient + light) x colour
    expected = np.clip(np.array(colour) * (LIGHTS[0] + LIGHTS[1]), 0, 1) * 255
    assert np.abs(image[H // 2, W // 2] - expected).max() <= 2.0
    # towards the rim the sphere turns away: darker, never below the ambient share
    big_r = _sprite_radius((0, 0, 0), 0.2)
    rim = image[H // 2, int(W / 2 + 0.95 * big_r)]
    assert np.all(rim < image[H // 2, W // 2] - 5)
    assert np.all(rim >= np.array(colour) * LIGHTS[0] * 255 - 2)


def test_undrawn_and_behind_camera_slots_leave_the_background(precision):
    spheres = [(0.0, 0.0, 0.0, 0.1, 1.0, 0.0, 0.0),    # flag -1: not drawn
               (0.0, 0.0, 5.0, 0.5, 0.0, 1.0, 0.0)]    # behind the camera (z = 3 looks at -z)
    image = _draw(spheres, flags=[-1, 0])
    assert np.all(image == 255)


def test_a_tiny_sphere_still_covers_its_centre_pixel(precision):
    image = _draw([(0.0, 0.0, 0.0, 1e-5, 0.0, 0.0, 0.0)])
    assert (~np.all(image == 255, axis=2)).sum() == 1


def test_splat_and_ggui_draw_the_same_picture():
    """The same drawn buffers through both renderers (a sheet of particles and a sphere in front
    of it, as in a frame): the covered pixels agree and the colours agree to a few levels of 255
    except on sprite rims, where the two rasterisers round differently."""
    from conftest import VULKAN_MISSING, tool_missing, vulkan_available
    if not vulkan_available():
        tool_missing(VULKAN_MISSING)  # skipped here, a failure in CI (conftest)
    runtime.init("cpu", "f32")
    rng = np.random.default_rng(5)
    grid = np.stack(np.meshgrid(np.linspace(-0.6, 0.6, 25), np.linspace(-0.4, 0.4, 17)), -1)
    sheet = np.column_stack([grid.reshape(-1, 2), np.full(25 * 17, -0.2)])
    points = np.vstack([sheet, [(0.1, 0.05, 0.4)]])
    colours = rng.random((len(points), 3))
    radii = np.full(len(points), 0.022)
    radii[-1] = 0.15
    spheres = np.column_stack([points, radii, colours])
    splat = _draw(spheres)
    vec3 = ti.types.vector(3, ti.f32)
    position, colour = runtime.ndarray(vec3, len(points)), runtime.ndarray(vec3, len(points))
    radius = runtime.ndarray(ti.f32, len(points))
    position.from_numpy(points.astype(np.float32))
    colour.from_numpy(colours.astype(np.float32))
    radius.from_numpy(radii.astype(np.float32))
    render.reserve(400, 300)

    def add(scene):
        scene.particles(position, radius=0.01, per_vertex_color=colour, per_vertex_radius=radius)
    ggui = render.render_image(W, H, CAMERA, LOOK_AT, UP, add, FOV, LIGHTS)
    covered_splat, covered_ggui = ~np.all(splat == 255, axis=2), ~np.all(ggui == 255, axis=2)
    assert (covered_splat != covered_ggui).mean() < 0.01
    difference = np.abs(splat.astype(int) - ggui.astype(int)).max(axis=2)
    assert (difference > 8).mean() < 0.02 and np.median(difference[covered_splat]) <= 2


VULKAN_LOOP_ATOMICS = r"""
import numpy as np, taichi as ti
ti.init(arch=ti.vulkan)
d = ti.ndarray(ti.i32, 300 * 400)
@ti.kernel
def in_one_thread(d: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    for k in range(1):
        for i in range(184, 204):
            for j in range(252, 266):
                ti.atomic_min(d[i * 400 + j], i * 100 + j)
@ti.kernel
def one_per_thread(d: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    for i, j in ti.ndrange((184, 204), (252, 266)):
        ti.atomic_min(d[i * 400 + j], i * 100 + j)
for kernel in (in_one_thread, one_per_thread):
    d.from_numpy(np.full(300 * 400, 2 ** 31 - 1, np.int32))
    kernel(d)
    print(int((d.to_numpy() < 2 ** 31 - 1).sum()))
from taichi_sph.solver import runtime
runtime.init("vulkan", "f32")
from taichi_sph.output import particle_renderer
print(particle_renderer.effective_renderer("splat"), particle_renderer.effective_renderer("ggui"))
"""


def test_vulkan_loses_atomics_in_a_threads_loop_so_its_frames_use_ggui(tmp_path):
    """Why a --arch vulkan run draws splat frames with GGUI (particle_renderer.effective_renderer):
    on Taichi 1.7.4's Vulkan backend (lavapipe here) 280 atomic_min on distinct elements in one
    thread's loop leave most elements untouched, the same 280 one per thread all land. When a
    Taichi or driver fixes the first, this test fails: then the splat renderer can run there."""
    import subprocess
    import sys
    from conftest import VULKAN_MISSING, tool_missing, vulkan_available
    if not vulkan_available():
        tool_missing(VULKAN_MISSING)
    root = str(Path(__file__).resolve().parents[1])
    script = tmp_path / "loop_atomics.py"     # Taichi reads a kernel's source from its file
    script.write_text(VULKAN_LOOP_ATOMICS)
    result = subprocess.run([sys.executable, str(script)], capture_output=True,
                            text=True, timeout=300, cwd=root,
                            env=dict(__import__("os").environ, PYTHONPATH=root))
    assert result.returncode == 0, result.stderr
    in_one_thread, one_per_thread, renderers = result.stdout.strip().splitlines()[-3:]
    assert int(one_per_thread) == 280
    assert int(in_one_thread) < 280
    assert renderers == "ggui ggui"
