"""The rod's outline from an interpolated surface: a footprint measure that converges with dx.

The validation's footprint (case.footprint_diameter) is 2 max r + dx over the particles of the
impact-face layer: an extreme value of a lattice, which jumps by whole spacings when the rim of
the curled lip lifts out of the layer (docs/studies/validation_taylor_convergence.md). Here the
body is the region where the SPH colour field

    c(x) = sum_j V_j W(|x - x_j|, h_j),     V_j = m_j / rho_j     (the Shepard sum of 1)

is at least half its value on the rod's axis in the same plane. For any radially symmetric
kernel, at a straight edge of a uniformly filled body the colour is exactly half of the
interior value (the two half-spaces on either side of the edge contribute equally), also next
to the face where the kernel reaches below the anvil: the threshold c_axis(z)/2 puts the
outline on the material's boundary in the continuum limit, where the particle centres lie dx/2
inside it. Each horizontal section's area A(z) (counted on a square grid of points, spacing
dx/4) gives an area-equivalent diameter 2 sqrt(A/pi): an integral over the section, so the
lattice's steps along the rim average out instead of deciding the value.

- `face_diameter`: the section at z = wall + dx/2 (the centre plane of the first layer);
- `largest_diameter`: the largest section between the face and `search_height` above the
  wall (the experiment's D_f is the largest diameter of the recovered specimen's foot).

The quarter model (x > 0, y > 0, symmetry planes x = 0 and y = 0) is mirrored into the full
rod first, as the solver's symmetry planes do, so sections near the planes see both sides.
"""
from __future__ import annotations

import math

import numpy as np

from taichi_sph.solver.kernel import SUPPORT_RADIUS, kernel_value_np

GRID_PER_DX = 4          # section sampling points per particle spacing
SEARCH_HEIGHT = 4.0e-3   # m above the wall searched for the largest section (the foot)
AZIMUTHS = 90            # rays of the quarter along which the outer outline is found


def mirrored(position: np.ndarray, *per_particle: np.ndarray):
    """The quarter rod (x > 0, y > 0) reflected into the full rod: positions and the
    per-particle arrays repeated four times."""
    signs = ((1, 1), (-1, 1), (1, -1), (-1, -1))
    full = np.concatenate([position * np.array([sx, sy, 1.0]) for sx, sy in signs])
    return (full, *(np.tile(a, 4) for a in per_particle))


def section_colour(z: float, position: np.ndarray, volume: np.ndarray, h: np.ndarray,
                   ticks: np.ndarray) -> np.ndarray:
    """c on the square grid ticks x ticks of the plane z (shape (n, n)): each particle within
    2h of the plane adds V W(r, h) to the grid points of its support."""
    n, step = len(ticks), float(ticks[1] - ticks[0])
    near = np.abs(position[:, 2] - z) < SUPPORT_RADIUS * h
    p, v, hn = position[near], volume[near], h[near]
    colour = np.zeros(n * n)
    if not len(p):
        return colour.reshape(n, n)
    ix = np.rint((p[:, 0] - ticks[0]) / step).astype(np.int64)
    iy = np.rint((p[:, 1] - ticks[0]) / step).astype(np.int64)
    reach = int(math.ceil(SUPPORT_RADIUS * float(hn.max()) / step))
    dz2 = (p[:, 2] - z) ** 2
    for a in range(-reach, reach + 1):
        gx = ix + a
        ddx2 = (ticks[0] + gx * step - p[:, 0]) ** 2
        for b in range(-reach, reach + 1):
            gy = iy + b
            valid = (gx >= 0) & (gx < n) & (gy >= 0) & (gy < n)
            r = np.sqrt(ddx2 + (ticks[0] + gy * step - p[:, 1]) ** 2 + dz2)
            weights = np.where(valid, v * kernel_value_np(r, hn), 0.0)
            colour += np.bincount(np.where(valid, gx * n + gy, 0), weights=weights,
                                  minlength=n * n)
    return colour.reshape(n, n)


def plateau(colour: np.ndarray) -> float:
    """The section's interior value of c: the median over the points where c is at least half
    its largest value in the plane (not the axis: the deformed rod's face can be hollow there,
    docs/studies/validation_taylor_convergence.md, "Noticed")."""
    largest = float(colour.max())
    return float(np.median(colour[colour >= 0.5 * largest])) if largest > 0.0 else 0.0


def outer_radii(colour: np.ndarray, ticks: np.ndarray, threshold: float,
                azimuths: int = AZIMUTHS) -> np.ndarray:
    """Along each of `azimuths` rays of the quarter (0 < phi < pi/2, mid-angles), the outermost
    radius at which c (bilinear between the grid points) is at least `threshold`, with the
    crossing placed linearly between the samples; 0 where no point of the ray is."""
    step = float(ticks[1] - ticks[0])
    radii = np.arange(0.0, float(ticks[-1]), 0.25 * step)
    phi = (np.arange(azimuths) + 0.5) * (0.5 * math.pi / azimuths)
    gx = (np.outer(np.cos(phi), radii) - ticks[0]) / step
    gy = (np.outer(np.sin(phi), radii) - ticks[0]) / step
    i, j = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
    fx, fy = gx - i, gy - j
    i1, j1 = np.minimum(i + 1, len(ticks) - 1), np.minimum(j + 1, len(ticks) - 1)
    c = ((1 - fx) * (1 - fy) * colour[i, j] + fx * (1 - fy) * colour[i1, j]
         + (1 - fx) * fy * colour[i, j1] + fx * fy * colour[i1, j1])
    result = np.zeros(azimuths)
    for ray in range(azimuths):
        inside = np.nonzero(c[ray] >= threshold)[0]
        if not len(inside):
            continue
        last = int(inside[-1])
        if last + 1 < len(radii):
            c0, c1 = c[ray, last], c[ray, last + 1]
            result[ray] = radii[last] + (c0 - threshold) / (c0 - c1) * (radii[last + 1] - radii[last])
        else:
            result[ray] = radii[last]
    return result


def section_diameter(z: float, position: np.ndarray, volume: np.ndarray, h: np.ndarray,
                     dx: float, half_width: float) -> float:
    """Area-equivalent diameter of the section's outer outline in the plane z [m]:
    2 sqrt(mean r_out^2), r_out the outermost radius along a ray where c >= plateau / 2
    (the area inside the outline, holes included, is pi mean r_out^2)."""
    step = dx / GRID_PER_DX
    ticks = np.arange(-half_width, half_width + 0.5 * step, step)
    colour = section_colour(z, position, volume, h, ticks)
    interior = plateau(colour)
    if interior <= 0.0:
        return 0.0
    radii = outer_radii(colour, ticks, 0.5 * interior)
    return 2.0 * math.sqrt(float(np.mean(radii ** 2)))


def section_diameters(position: np.ndarray, volume: np.ndarray, smoothing_length: np.ndarray,
                      dx: float, wall_z: float, heights: np.ndarray) -> np.ndarray:
    """Area-equivalent diameters of the quarter rod's outline in the planes `heights` above
    the wall [m] (module docstring)."""
    reach = 2.0 * SUPPORT_RADIUS * float(smoothing_length.max())
    low = position[:, 2] < wall_z + float(np.max(heights)) + reach
    full, volume_full, h_full = mirrored(position[low], volume[low], smoothing_length[low])
    half_width = float(np.abs(full[:, :2]).max()) + SUPPORT_RADIUS * float(h_full.max())
    return np.array([section_diameter(wall_z + z, full, volume_full, h_full, dx, half_width)
                     for z in heights])


def measure(position: np.ndarray, volume: np.ndarray, smoothing_length: np.ndarray,
            dx: float, wall_z: float, search_height: float = SEARCH_HEIGHT) -> dict:
    """{"face_diameter", "largest_diameter", "largest_at_height"} of the quarter rod's
    interpolated outline [m] (module docstring)."""
    heights = np.arange(0.5 * dx, search_height + 1e-12, 0.5 * dx)
    diameters = section_diameters(position, volume, smoothing_length, dx, wall_z, heights)
    largest = int(np.argmax(diameters))
    return {"face_diameter": float(diameters[0]), "largest_diameter": float(diameters[largest]),
            "largest_at_height": float(heights[largest])}
