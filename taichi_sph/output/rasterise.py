"""Frames drawn by Taichi kernels on the simulation's own device: each particle a shaded sphere
(a disk of pixels with a sphere's depth and normal), no Vulkan needed.

Why: on a machine without a GPU, GGUI draws on Mesa's software Vulkan (lavapipe), whose
particle pipeline shades every covered pixel of every drawn sprite before the depth test (the
sprite writes its own depth): 0.3 s for the 10,112 visible particles of the README cube's
1280 x 720 view, ~0.4 µs per covered pixel on the 2-vCPU AMD EPYC guest. The same picture as
three passes of Taichi kernels over the particles' pixel disks (on the CPU or the run's CUDA
GPU) costs 0.0752 s there on the CPU, about 4x less (docs/studies/performance_frame_renderers.md).
On Taichi's Vulkan backend frames go to GGUI instead (particle_renderer.effective_renderer:
integer atomics inside a thread's loop lose updates there, tests/test_rasterise.py pins it down).

The picture is GGUI's (render.render_image): a pinhole camera at `camera` looking at `look_at`
with `up`, vertical field of view `fov`, image rows from the top; particle k is a sphere of
radius r_k at p_k, drawn as the disk of radius R_k = f r_k / z_k pixels around its projection
(f = (H/2) / tan(fov/2), z_k its depth along the view direction), at least its centre pixel;
its front surface at a pixel at distance d from the centre lies at z_k - r_k sqrt(1 - (d/R_k)^2),
and its normal there is (d_x/R_k, -d_y/R_k, -sqrt(1 - (d/R_k)^2)) in the camera's frame. The
colour is the particle's times (ambient + light max(0, n . l)), l the direction from the
particle to the camera (the point light at the camera of render.compose), on the white
background of render.BACKGROUND.

Passes (no floating-point atomics; integer atomics behave alike on every backend):
  1. per particle, per pixel of its disk: atomic_min of the depth key (the depth, in units of
     DEPTH_RESOLUTION of the camera's distance to `look_at`, as an i32) into the depth buffer;
  2. per particle, per pixel whose key equals the buffer's: atomic_max of the particle's slot
     into the winner buffer (equal depths: the larger slot, so the picture is deterministic);
  3. per pixel: the winner's shaded colour, or the background.
"""
import math

import numpy as np
import taichi as ti

from taichi_sph.solver import runtime

NO_DEPTH = 2 ** 31 - 1           # depth key of an empty pixel
FARTHEST = 2.0 ** 30             # the largest key of a surface (exact in f32; 1000x the distance)
DEPTH_RESOLUTION = 1e-6          # depth step, in units of the camera's distance to look_at
MIN_RADIUS_PIXELS = 0.5          # a smaller disk still covers its centre pixel (as a point)

Camera = ti.types.struct(origin=ti.math.vec3, right=ti.math.vec3, up=ti.math.vec3,
                         forward=ti.math.vec3, focal=ti.f32, sprite=ti.f32, depth_unit=ti.f32,
                         width=ti.i32, height=ti.i32)
# The camera reaches the kernels as VIEW_SIZE floats (`view`, unpacked by _camera): a struct
# kernel argument with vec3 members was misread on the Vulkan backend (lavapipe: every disk one
# pixel), so only ndarrays and scalars cross the kernel boundary.
VIEW_SIZE = 17


@ti.func
def _camera(view: ti.template()) -> Camera:
    return Camera(origin=ti.Vector([view[0], view[1], view[2]]),
                  right=ti.Vector([view[3], view[4], view[5]]),
                  up=ti.Vector([view[6], view[7], view[8]]),
                  forward=ti.Vector([view[9], view[10], view[11]]), focal=view[12],
                  sprite=view[13], depth_unit=view[14], width=ti.cast(view[15], ti.i32),
                  height=ti.cast(view[16], ti.i32))


@ti.func
def _disk(camera: Camera, centre: ti.math.vec3, radius: ti.f32):
    """(x, y, z, R) of a sphere: its projection (pixels from the image's top left), depth along
    the view direction and radius in pixels; z <= 0: behind the camera (not drawn)."""
    v = centre - camera.origin
    z = v.dot(camera.forward)
    x, y, pixel_radius = 0.0, 0.0, 0.0
    if z > 0.0:
        x = 0.5 * camera.width + camera.focal * v.dot(camera.right) / z
        y = 0.5 * camera.height - camera.focal * v.dot(camera.up) / z
        # GGUI's sprite (Particles_vk.vert): half-size r / (tan(fov/2) d) of the image width's
        # half, d the distance to the camera: W/H times the sphere's projected radius
        pixel_radius = camera.sprite * radius / v.norm()
    return x, y, z, pixel_radius


@ti.func
def _rows(camera: Camera, y: ti.f32, pixel_radius: ti.f32):
    """The pixel rows [i0, i1) a disk may cover, clipped to the image."""
    reach = ti.max(pixel_radius, MIN_RADIUS_PIXELS)
    i0 = ti.max(ti.cast(ti.floor(y - reach), ti.i32), 0)
    i1 = ti.min(ti.cast(ti.floor(y + reach), ti.i32) + 1, camera.height)
    return i0, i1


@ti.func
def _row_span(camera: Camera, x: ti.f32, y: ti.f32, pixel_radius: ti.f32, i: ti.i32):
    """(j0, j1, dy^2): the columns [j0, j1) of row i whose pixel centres lie inside the disk,
    clipped to the image, and the row's squared distance from the centre (pixels^2). A disk
    below MIN_RADIUS_PIXELS covers the pixel holding its centre."""
    dy = i + 0.5 - y
    dy2 = dy * dy
    j0, j1 = 0, 0
    if pixel_radius < MIN_RADIUS_PIXELS:
        if ti.cast(ti.floor(y), ti.i32) == i:
            j0 = ti.cast(ti.floor(x), ti.i32)
            j1 = j0 + 1
        dy2 = 0.0
    else:
        room = pixel_radius * pixel_radius - dy2
        if room > 0.0:
            half = ti.sqrt(room)
            j0 = ti.cast(ti.floor(x - half - 0.5), ti.i32) + 1
            j1 = ti.cast(ti.ceil(x + half - 0.5), ti.i32)
    return ti.max(j0, 0), ti.min(j1, camera.width), dy2


@ti.func
def _depth_key(camera: Camera, z: ti.f32, radius: ti.f32, x: ti.f32, pixel_radius: ti.f32,
               j: ti.i32, dy2: ti.f32) -> ti.i32:
    """The depth key of the sphere's front surface at column j of a row at dy^2 (_row_span)."""
    q = 0.0
    if pixel_radius >= MIN_RADIUS_PIXELS:
        dx = j + 0.5 - x
        q = (dx * dx + dy2) / (pixel_radius * pixel_radius)
    front = z - radius * ti.sqrt(ti.max(1.0 - q, 0.0))
    return ti.cast(ti.min(ti.max(front / camera.depth_unit, 0.0), FARTHEST), ti.i32)


@ti.kernel
def _clear(height: ti.i32, width: ti.i32, depth: ti.types.ndarray(dtype=ti.i32, ndim=2),
           winner: ti.types.ndarray(dtype=ti.i32, ndim=2)):
    for i, j in ti.ndrange(height, width):
        depth[i, j] = NO_DEPTH
        winner[i, j] = -1


@ti.kernel
def _disk_pass(count: ti.i32, view: ti.types.ndarray(dtype=ti.f32, ndim=1),
               position: ti.types.ndarray(ndim=1), radius: ti.types.ndarray(ndim=1),
               flag: ti.types.ndarray(ndim=1), depth: ti.types.ndarray(dtype=ti.i32, ndim=2),
               winner: ti.types.ndarray(dtype=ti.i32, ndim=2), pick: ti.template()):
    """Every covered pixel of every drawn particle's disk: pick = False, pass 1 (atomic_min of
    the depth key into `depth`); pick = True, pass 2 (atomic_max of the slot into `winner`
    where the key equals the buffer's). One traversal, so both passes visit the same pixels."""
    for k in range(count):
        camera = _camera(view)
        if flag[k] >= 0:
            x, y, z, pixel_radius = _disk(camera, position[k], radius[k])
            if z > 0.0:
                i0, i1 = _rows(camera, y, pixel_radius)
                for i in range(i0, i1):
                    j0, j1, dy2 = _row_span(camera, x, y, pixel_radius, i)
                    for j in range(j0, j1):
                        key = _depth_key(camera, z, radius[k], x, pixel_radius, j, dy2)
                        if ti.static(pick):
                            if key == depth[i, j]:
                                ti.atomic_max(winner[i, j], k)
                        elif key < depth[i, j]:
                            ti.atomic_min(depth[i, j], key)


@ti.kernel
def _shade_pass(height: ti.i32, width: ti.i32, view: ti.types.ndarray(dtype=ti.f32, ndim=1), position: ti.types.ndarray(ndim=1),
                radius: ti.types.ndarray(ndim=1), colour: ti.types.ndarray(ndim=1),
                winner: ti.types.ndarray(dtype=ti.i32, ndim=2), ambient: ti.f32, light: ti.f32,
                background: ti.math.vec3, image: ti.types.ndarray(dtype=ti.i32, ndim=2)):
    """image[i, j] = the pixel's RGB, 8 bits each (red lowest), of the winner or the background."""
    for i, j in ti.ndrange(height, width):
        camera = _camera(view)
        c = background
        k = winner[i, j]
        if k >= 0:
            x, y, z, pixel_radius = _disk(camera, position[k], radius[k])
            nx, ny, nz = 0.0, 0.0, -1.0
            if pixel_radius >= MIN_RADIUS_PIXELS:
                nx = (j + 0.5 - x) / pixel_radius
                ny = -(i + 0.5 - y) / pixel_radius
                nz = -ti.sqrt(ti.max(1.0 - nx * nx - ny * ny, 0.0))
            # towards the camera from the particle, in the camera's frame
            v = position[k] - camera.origin
            to_camera = -ti.Vector([v.dot(camera.right), v.dot(camera.up), z]).normalized()
            facing = ti.max(nx * to_camera[0] + ny * to_camera[1] + nz * to_camera[2], 0.0)
            c = ti.cast(colour[k], ti.f32) * (ambient + light * facing)
        rgb = ti.cast(ti.math.clamp(c, 0.0, 1.0) * 255.0 + 0.5, ti.i32)
        image[i, j] = rgb[0] | (rgb[1] << 8) | (rgb[2] << 16)


class SplatRasteriser:
    """Depth, winner and image buffers on the device, one set per image size drawn."""

    def __init__(self):
        self._buffers = {}
        self.view = runtime.ndarray(ti.f32, VIEW_SIZE)

    def _ensure(self, height: int, width: int):
        if (height, width) not in self._buffers:
            self._buffers[(height, width)] = (runtime.ndarray(ti.i32, (height, width)),
                                              runtime.ndarray(ti.i32, (height, width)),
                                              runtime.ndarray(ti.i32, (height, width)))
        return self._buffers[(height, width)]

    def draw(self, width, height, camera, look_at, up, fov_degrees, count, position, radius,
             flag, colour, lights, background):
        """RGB uint8 (height, width, 3) of the first `count` slots of the particle buffers
        (position, radius in any frame the camera is given in; flag < 0: not drawn)."""
        width, height = int(width), int(height)
        depth, winner, image = self._ensure(height, width)
        camera = np.asarray(camera, dtype=np.float64)
        forward = np.asarray(look_at, dtype=np.float64) - camera
        distance = float(np.linalg.norm(forward)) or 1.0
        forward /= distance
        right = np.cross(forward, np.asarray(up, dtype=np.float64))
        right /= np.linalg.norm(right) or 1.0
        true_up = np.cross(right, forward)
        focal = 0.5 * height / math.tan(0.5 * math.radians(fov_degrees))
        self.view.from_numpy(np.concatenate([
            camera, right, true_up, forward,
            [focal, focal * width / height, DEPTH_RESOLUTION * distance, width, height]]).astype(np.float32))
        _clear(height, width, depth, winner)
        _disk_pass(count, self.view, position, radius, flag, depth, winner, False)
        _disk_pass(count, self.view, position, radius, flag, depth, winner, True)
        _shade_pass(height, width, self.view, position, radius, colour, winner, float(lights[0]),
                    float(lights[1]), ti.math.vec3(*background), image)
        packed = image.to_numpy().astype("<i4", copy=False)
        return np.ascontiguousarray(packed.view(np.uint8).reshape(height, width, 4)[:, :, :3])
