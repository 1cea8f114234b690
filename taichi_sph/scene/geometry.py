"""Geometry primitives and the particle lattice that fills a body. Pure NumPy, SI units.

Each primitive is a shape in its own local frame (centre at the origin, local axes) placed in
the world by a `Primitive` (centre + rotation). The `inside_*` functions are pure: local points
(N, 3) -> bool mask (N,). Points exactly on a surface count as outside.

A body is a list of primitives combined in document order: the first one and every
`union` primitive add material, `subtract` carves it away, `intersect` keeps only what lies
inside it.

Lattice rule (see docs/scene-format.md): a body's particles sit on a cubic lattice of spacing
dx aligned with the local axes of its first primitive, at
    x = c + R @ ((i + o_x) dx, (j + o_y) dx, (k + o_z) dx),   i, j, k integers,
where c, R are the first primitive's centre and rotation. The offsets o are 1/2 by default
(no particle on the primitive's central planes). Along an axis where the first primitive has
a flat extent s (box and hollow box sizes, the length of a cylinder), o = 1/2 when
round(s/dx) is even and 0 when it is odd, so that a box of size L dx holds exactly L particles
per side. A symmetry plane normal to a lattice axis overrides o on that axis so that the plane
lies half-way between two particle layers (the mirror ghosts then fill the lattice exactly).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from taichi_sph.scene.shapes import Shape

OPERATIONS = ("union", "subtract", "intersect", "fix")   # fix: selects particles held at rest
DEFAULT_CHUNK_POINTS = 1_000_000   # lattice points tested at once (memory ~ 100 B per point)


def unit_vector(vector, what: str) -> np.ndarray:
    """`vector` / |vector|, scaled first by its largest component so that neither huge
    (1e308) nor tiny (1e-200) components overflow or vanish in the norm. ValueError names
    `what` for the zero vector or a non-finite one. Subnormal components (below 2.2e-308)
    count as zero: once Taichi has started, the process computes with flush-to-zero, so they
    would be zero or not depending on what ran before."""
    v = np.asarray(vector, dtype=float)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{what} is not finite")
    v = np.where(np.abs(v) < np.finfo(float).tiny, 0.0, v)
    scale = float(np.max(np.abs(v)))
    if scale == 0.0:
        raise ValueError(f"{what} is the zero vector (components below 2.2e-308 count as zero)")
    v = v / scale
    return v / np.linalg.norm(v)


def rotation_from_axis_angle(axis, angle: float) -> np.ndarray:
    """Rotation matrix (Rodrigues) turning by `angle` [rad] about `axis` (right-hand rule)."""
    x, y, z = unit_vector(axis, "rotation axis")
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def rotation_from_direction(direction) -> np.ndarray:
    """The smallest rotation that turns the local z axis onto `direction`."""
    d = unit_vector(direction, "direction")
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    sine = np.linalg.norm(axis)
    cosine = float(d @ z)
    if sine < 1e-12:
        return np.eye(3) if cosine > 0 else np.diag([1.0, -1.0, -1.0])   # half turn about x
    return rotation_from_axis_angle(axis, math.atan2(sine, cosine))


@dataclass
class Primitive:
    """A shape placed in the world: world = center + rotation @ local."""

    shape: Shape
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))  # columns = local axes
    operation: str = "union"

    def __post_init__(self):
        self.center = np.asarray(self.center, dtype=float)
        self.rotation = np.asarray(self.rotation, dtype=float)
        if self.operation not in OPERATIONS:
            raise ValueError(f"unknown operation {self.operation!r}")

    def to_local(self, points: np.ndarray) -> np.ndarray:
        shifted = points - self.center
        if np.array_equal(self.rotation, np.eye(3)):
            return shifted                    # the common case: skip the matrix product
        return shifted @ self.rotation

    def inside(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> mask of those inside the shape."""
        return self.shape.inside_local(self.to_local(points))

    def corners(self) -> np.ndarray:
        """The 8 corners of the local bounding box, in world coordinates."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return self.center + (signs * self.shape.half_extent()) @ self.rotation.T


def body_bounds(primitives, to_frame=None) -> tuple:
    """Axis-aligned box (low, high) that holds the body (unions grow it, intersections shrink
    it, subtractions leave it), in world coordinates or in the frame of `to_frame`, a function
    that maps world points (N, 3) to that frame."""
    low, high = None, None
    for index, primitive in enumerate(primitives):
        if primitive.operation == "fix":
            continue                          # selects particles, shapes nothing
        corners = primitive.corners() if to_frame is None else to_frame(primitive.corners())
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        if index == 0 or primitive.operation == "union":
            low = lo if low is None else np.minimum(low, lo)
            high = hi if high is None else np.maximum(high, hi)
        elif primitive.operation == "intersect":
            low, high = np.maximum(low, lo), np.minimum(high, hi)
    return low, high


def inside_body(primitives, points: np.ndarray) -> np.ndarray:
    """Combine the primitives in order (union / subtract / intersect) on world points; "fix"
    primitives shape nothing (fixed_mask)."""
    mask = np.zeros(len(points), dtype=bool)
    for index, primitive in enumerate(primitives):
        if primitive.operation == "fix":
            continue
        inside = primitive.inside(points)
        if index == 0 or primitive.operation == "union":
            mask |= inside
        elif primitive.operation == "subtract":
            mask &= ~inside
        else:
            mask &= inside
    return mask


# ---------------------------------------------------------------- lattice

@dataclass
class Plane:
    """Half-space (x - point) . normal > 0 is kept; `normal` is a unit vector."""

    point: np.ndarray
    normal: np.ndarray


@dataclass
class Lattice:
    """Points origin + axes @ ((index + offset) * dx)."""

    origin: np.ndarray
    axes: np.ndarray          # 3x3, columns = lattice directions (unit, orthogonal)
    dx: float
    offset: np.ndarray        # (3,) in [0, 1)

    def lattice_coordinates(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, dtype=float) - self.origin) @ self.axes


def body_lattice(primitives, dx: float, symmetry_planes=()) -> Lattice:
    """The lattice of a body (see the module docstring for the rule)."""
    first = primitives[0]
    offset = np.full(3, 0.5)
    for axis, extent in enumerate(first.shape.flat_extents()):
        if extent is not None:
            offset[axis] = 0.0 if int(round(extent / dx)) % 2 else 0.5
    lattice = Lattice(first.center.copy(), first.rotation.copy(), float(dx), offset)
    for plane in symmetry_planes:
        axis, _ = aligned_axis(lattice, plane.normal)
        if axis is not None:
            position = float((plane.point - lattice.origin) @ lattice.axes[:, axis]) / dx
            offset[axis] = (position + 0.5) % 1.0
    return lattice


def aligned_axis(lattice: Lattice, normal) -> tuple:
    """(axis, sign) of the lattice axis parallel to `normal`, or (None, 0)."""
    cosines = lattice.axes.T @ np.asarray(normal, dtype=float)
    axis = int(np.argmax(np.abs(cosines)))
    if abs(cosines[axis]) > 1.0 - 1e-9:
        return axis, int(np.sign(cosines[axis]))
    return None, 0


def lattice_index_ranges(primitives, lattice: Lattice, keep_planes=()) -> list:
    """Per lattice axis, the (first, last) index whose points may belong to the body."""
    lower, upper = body_bounds(primitives, lattice.lattice_coordinates)
    for plane in keep_planes:
        axis, sign = aligned_axis(lattice, plane.normal)
        if axis is not None:
            position = float((plane.point - lattice.origin) @ lattice.axes[:, axis])
            if sign > 0:
                lower[axis] = max(lower[axis], position)
            else:
                upper[axis] = min(upper[axis], position)
    first = np.floor(lower / lattice.dx - lattice.offset).astype(np.int64)
    last = np.ceil(upper / lattice.dx - lattice.offset).astype(np.int64)
    return [(int(a), int(b)) for a, b in zip(first, last)]


def fixed_mask(primitives, positions: np.ndarray):
    """The particles (N,) held at rest: inside any primitive with operation "fix"
    (<... fixed="true">); None when the body has none."""
    fixing = [p for p in primitives if p.operation == "fix"]
    if not fixing:
        return None
    mask = np.zeros(len(positions), dtype=bool)
    for primitive in fixing:
        mask |= primitive.inside(np.asarray(positions, dtype=float))
    return mask


def fill_body(primitives, dx: float, keep_planes=(), symmetry_planes=None,
              chunk_points: int = DEFAULT_CHUNK_POINTS) -> np.ndarray:
    """Positions (N, 3) of the lattice points of spacing dx inside the body and inside every
    half-space of `keep_planes`. `symmetry_planes` (default: keep_planes) shift the lattice
    as the lattice rule says. Works in slabs of about `chunk_points` candidate points."""
    if symmetry_planes is None:
        symmetry_planes = keep_planes
    lattice = body_lattice(primitives, dx, symmetry_planes)
    ranges = lattice_index_ranges(primitives, lattice, keep_planes)
    if any(last < first for first, last in ranges):
        return np.zeros((0, 3))
    u = [(np.arange(first, last + 1) + lattice.offset[axis]) * dx
         for axis, (first, last) in enumerate(ranges)]
    a0, a1, a2 = lattice.axes.T
    layer = (u[0][:, None, None] * a0 + u[1][None, :, None] * a1).reshape(-1, 3) + lattice.origin
    layers_per_chunk = max(1, chunk_points // len(layer))
    found = []
    for start in range(0, len(u[2]), layers_per_chunk):
        heights = u[2][start:start + layers_per_chunk]
        points = (layer[None, :, :] + heights[:, None, None] * a2).reshape(-1, 3)
        mask = inside_body(primitives, points)
        for plane in keep_planes:
            mask &= (points - plane.point) @ plane.normal > 0.0
        found.append(points[mask])
    return np.concatenate(found) if found else np.zeros((0, 3))
