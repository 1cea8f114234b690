"""Geometry of particle sets for the perforation analysis (analysis.py, docs/analysis.md):
unfolding a quarter model, connected pieces on a voxel grid, the hole in a plate's projection,
and the plate's rear surface. Host-side NumPy, no Taichi.

theory.md §9.3 judges material "through" against the intact plate's rear face as it
is at that time: `rear_surface` measures where that face is now (the median over the plate's
area of its rear surface), `hole_diameter` the hole the material passed."""
from __future__ import annotations

import numpy as np

LINK_FACTOR = 1.5       # voxel edge / dx for connectivity and the hole raster
RASTER_SUBDIVISION = 4  # hole raster cells per dx


def unfold(position, velocity, arrays, boundaries):
    """Mirror particles across each symmetry plane (perpendicular planes only) so that a
    quarter model becomes the full one. `arrays` are per-particle arrays copied along."""
    planes = [b for b in boundaries if b.type == "symmetry"]
    normals = [np.asarray(b.normal, float) / np.linalg.norm(b.normal) for b in planes]
    parallel = any(abs(abs(a @ b) - 1) < 1e-9 for i, a in enumerate(normals) for b in normals[i + 1:])
    if parallel:  # a confined column: mirroring would never end; analyse the model as it is
        return position, velocity, arrays
    for plane, normal in zip(planes, normals):
        point = np.asarray(plane.point, float)
        distance = (position - point) @ normal
        mirrored_position = position - 2 * distance[:, None] * normal
        mirrored_velocity = velocity - 2 * (velocity @ normal)[:, None] * normal
        position = np.concatenate([position, mirrored_position])
        velocity = np.concatenate([velocity, mirrored_velocity])
        arrays = {k: np.concatenate([v, v]) for k, v in arrays.items()}
    return position, velocity, arrays


def connected_pieces(position, edge):
    """Label of the connected piece of every point: points whose voxels of size `edge` touch
    (26-connectivity) are in the same piece. Returns (labels, number of pieces)."""
    if len(position) == 0:
        return np.zeros(0, dtype=np.int64), 0
    cell = np.floor((position - position.min(axis=0)) / edge).astype(np.int64) + 1
    dims = cell.max(axis=0) + 2
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    voxels, voxel_of_point = np.unique(key, return_inverse=True)
    edges = []
    offsets = [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
               if (a, b, c) > (0, 0, 0)]  # 13 forward offsets
    for a, b, c in offsets:
        neighbour = voxels + (a * dims[1] + b) * dims[2] + c
        where = np.searchsorted(voxels, neighbour)
        where = np.minimum(where, len(voxels) - 1)
        hit = voxels[where] == neighbour
        edges.append(np.stack([np.nonzero(hit)[0], where[hit]], axis=1))
    edges = np.concatenate(edges) if edges else np.zeros((0, 2), dtype=np.int64)
    labels = _components(len(voxels), edges)
    _, labels = np.unique(labels, return_inverse=True)
    return labels[voxel_of_point], int(labels.max()) + 1


def _components(count, edges):
    """Connected components of a graph: minimum-label propagation with pointer jumping."""
    labels = np.arange(count)
    if len(edges) == 0:
        return labels
    i, j = edges[:, 0], edges[:, 1]
    while True:
        low = np.minimum(labels[i], labels[j])
        updated = labels.copy()
        np.minimum.at(updated, labels[i], low)  # hook the roots
        np.minimum.at(updated, labels[j], low)
        np.minimum.at(updated, i, low)
        np.minimum.at(updated, j, low)
        while True:  # pointer jumping: every node to its root
            jumped = updated[updated]
            if np.array_equal(jumped, updated):
                break
            updated = jumped
        if np.array_equal(updated, labels):
            return labels
        labels = updated


def _flood(empty, seed):
    """Cells of the 4-connected region of `empty` cells containing `seed` (bool mask)."""
    index = -np.ones(empty.shape, dtype=np.int64)
    index[empty] = np.arange(int(empty.sum()))
    pairs = []
    for first, second in ((index[1:, :], index[:-1, :]), (index[:, 1:], index[:, :-1])):
        both = (first >= 0) & (second >= 0)
        pairs.append(np.stack([first[both], second[both]], axis=1))
    labels = _components(int(empty.sum()), np.concatenate(pairs))
    return empty & (labels[np.maximum(index, 0)] == labels[index[seed]])


def lateral_basis(normal):
    """Two unit vectors (e1, e2) that span the plane perpendicular to `normal`."""
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(normal, e1)


def rear_surface(position, normal, dx) -> float:
    """The median over the body's area of its rear surface along `normal` [m]: the body's
    points projected along the normal onto lateral cells of edge dx, the largest x . n in each
    cell, the median of those over the cells. Under a rigid motion it moves with the body;
    a bulge, petals or a plug (a minority of the area) leave it where the rest of the plate's
    rear face is, and material removed from the front face does not touch it. NaN for no
    points."""
    if len(position) == 0:
        return float("nan")
    e1, e2 = lateral_basis(normal)
    lateral = np.stack([position @ e1, position @ e2], axis=1)
    cell = np.floor((lateral - lateral.min(axis=0)) / dx).astype(np.int64)
    key = cell[:, 0] * (int(cell[:, 1].max()) + 1) + cell[:, 1]
    cells, cell_of_point = np.unique(key, return_inverse=True)
    deepest = np.full(len(cells), -np.inf)
    np.maximum.at(deepest, cell_of_point, position @ normal)
    return float(np.median(deepest))


def hole_diameter(plate_position, normal, dx, crossing):
    """Equivalent diameter sqrt(4 A / pi) of the closed empty region of the plate's projection
    (along its normal) around the point `crossing` where the impact axis crosses it; 0 when that
    point is covered by the plate, or when the empty region reaches the edge of the raster (the
    axis misses the plate). Each particle covers a square footprint of LINK_FACTOR x dx, painted
    on a raster of dx / RASTER_SUBDIVISION: an intact lattice covers the plane, and so does
    material stretched up to LINK_FACTOR x its spacing (the same tolerance as the connectivity
    of the pieces); the hole is measured to within about dx of the material's edge."""
    if len(plate_position) == 0:
        return 0.0
    cell = dx / RASTER_SUBDIVISION
    e1, e2 = lateral_basis(normal)
    lateral = np.stack([plate_position @ e1, plate_position @ e2], axis=1)
    seed_point = np.array([crossing @ e1, crossing @ e2])
    low = np.minimum(lateral.min(axis=0), seed_point) - 2 * dx
    high = np.maximum(lateral.max(axis=0), seed_point) + 2 * dx
    shape = np.ceil((high - low) / cell).astype(int) + 1
    occupied = np.zeros(shape, dtype=bool)
    side = int(round(LINK_FACTOR * RASTER_SUBDIVISION))  # footprint in raster cells
    corner = np.round((lateral - side * cell / 2 - low) / cell).astype(int)
    for a in range(side):
        for b in range(side):
            occupied[corner[:, 0] + a, corner[:, 1] + b] = True
    seed = tuple(np.floor((seed_point - low) / cell).astype(int))
    if occupied[seed]:
        return 0.0
    region = _flood(~occupied, seed)
    if region[0, :].any() or region[-1, :].any() or region[:, 0].any() or region[:, -1].any():
        return 0.0
    area = region.sum() * cell * cell
    return float(np.sqrt(4 * area / np.pi))
