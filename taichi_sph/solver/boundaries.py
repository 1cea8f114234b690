"""Plane boundaries by mirror ghosts: symmetry planes and frictionless rigid walls.

A plane has a point p and a unit normal n pointing into the simulated side. Its ghost of particle k
is the mirror image: position x' = (I - 2 n n^T) x + 2 (p.n) n, velocity (I - 2 n n^T) u, stress
M sigma M^T. Ghosts are never stored: the pair loop visits, for each image G, the real particles
near G x_i and treats each as the ghost G x_k (|x_i - G x_k| = |G x_i - x_k| since G is an
involutive isometry). Mutually perpendicular planes combine (a quarter model needs the images
through x, through y and through both), so every subset of perpendicular planes is one image.
Two parallel planes facing each other (a laterally confined column) appear as single images only:
their combined image, a translation by twice the gap, matters only for bodies thinner than 2h.

- symmetry: the ghost pair contributes every term (density, momentum, energy, velocity gradient),
  which is exactly the missing half of a symmetric problem.
- wall (rigid, can only push; theory.md §7.3): with rule "contact" (the default, the
  specification's rule) every wall-image pair is a contact pair (schemes.contact_pair_rates:
  the normal traction only, clamped to compression, the chi gate on L and the density rate),
  with the wall's Coulomb `friction` (default 0) applied by pair_contact.wall_friction_acceleration, all of its
  heat to the particle. With rule "mirror" a wall-image pair whose two stresses both compress
  along the pair's line (e_R . sigma . e_R < 0 for the particle and the ghost) is the mirror
  problem's ordinary pair, as at a symmetry plane (the mirror problem is exact for a body
  pressed on a frictionless wall), and any other a contact pair, so the body still leaves the
  wall freely; no friction then. theory.md §7.3 measures the two on the Taylor bars.
  A ghost of another body is a contact pair like the real one.
A particle that nevertheless ends a step behind a plane is reflected back (position and normal
velocity), so it can never leave the simulated side.
"""

import itertools

import numpy as np
import taichi as ti

from taichi_sph.errors import InputError

SYMMETRY, WALL = 0, 1
# image table columns: reflection matrix (9, row-major), translation (3), wall normal (3), is_wall,
# the wall's Coulomb friction coefficient, 1 for a wall of rule "mirror"
IMAGE_REFLECTION, IMAGE_SHIFT, IMAGE_WALL_NORMAL, IMAGE_IS_WALL, IMAGE_WALL_FRICTION = 0, 9, 12, 15, 16
IMAGE_WALL_MIRROR = 17
IMAGE_COLUMNS = 18
PLANE_COLUMNS = 9  # point (3), normal (3), type, friction, mirror rule


def plane_table(boundaries) -> np.ndarray:
    """(n_planes, 9) float64: point, unit normal, type (0 symmetry, 1 wall), friction, 1 for a
    wall of rule "mirror"."""
    table = np.zeros((max(len(boundaries), 1), PLANE_COLUMNS))
    for row, b in enumerate(boundaries):
        normal = np.asarray(b.normal, dtype=np.float64)
        length = np.linalg.norm(normal)
        if not length > 0:
            raise InputError(f"boundary {row}: normal must be a non-zero vector, got {tuple(b.normal)}")
        table[row, 0:3] = b.point
        table[row, 3:6] = normal / length
        table[row, 6] = SYMMETRY if b.type == "symmetry" else WALL
        table[row, 7] = b.friction
        table[row, 8] = 1.0 if getattr(b, "rule", "contact") == "mirror" else 0.0
    return table


def image_table(boundaries) -> np.ndarray:
    """(n_images, IMAGE_COLUMNS) float64: one row per combination of mutually perpendicular planes
    (with at most one wall). Empty scenes get a single unused row and zero images."""
    planes = plane_table(boundaries)
    rows = []
    count = len(boundaries)
    for size in range(1, count + 1):
        for combo in itertools.combinations(range(count), size):
            normals = planes[list(combo), 3:6]
            if size > 1 and np.max(np.abs(np.triu(normals @ normals.T, 1))) > 1e-9:
                continue  # not mutually perpendicular: no combined image
            walls = [c for c in combo if planes[c, 6] == WALL]
            if len(walls) > 1:
                continue
            matrix = np.eye(3)
            shift = np.zeros(3)
            for c in combo:
                n = planes[c, 3:6]
                reflection = np.eye(3) - 2.0 * np.outer(n, n)
                offset = 2.0 * np.dot(planes[c, 0:3], n) * n
                matrix, shift = reflection @ matrix, reflection @ shift + offset
            row = np.zeros(IMAGE_COLUMNS)
            row[IMAGE_REFLECTION:IMAGE_REFLECTION + 9] = matrix.reshape(-1)
            row[IMAGE_SHIFT:IMAGE_SHIFT + 3] = shift
            if walls:
                row[IMAGE_WALL_NORMAL:IMAGE_WALL_NORMAL + 3] = planes[walls[0], 3:6]
                row[IMAGE_IS_WALL] = 1.0
                row[IMAGE_WALL_FRICTION] = planes[walls[0], 7]
                row[IMAGE_WALL_MIRROR] = planes[walls[0], 8]
            rows.append(row)
    if not rows:
        return np.zeros((1, IMAGE_COLUMNS)), 0
    return np.array(rows), len(rows)


@ti.func
def image_reflection(images: ti.template(), g):
    """The reflection matrix of row g of the image table (image_table)."""
    c = ti.static(IMAGE_REFLECTION)
    return ti.Matrix([[images[g, c + 0], images[g, c + 1], images[g, c + 2]],
                      [images[g, c + 3], images[g, c + 4], images[g, c + 5]],
                      [images[g, c + 6], images[g, c + 7], images[g, c + 8]]])


@ti.func
def image_shift(images: ti.template(), g):
    """The translation of row g of the image table: image = reflection @ x + shift."""
    c = ti.static(IMAGE_SHIFT)
    return ti.Vector([images[g, c + 0], images[g, c + 1], images[g, c + 2]])


@ti.func
def image_wall_normal(images: ti.template(), g):
    """The unit normal of the wall of row g (zero for symmetry images)."""
    c = ti.static(IMAGE_WALL_NORMAL)
    return ti.Vector([images[g, c + 0], images[g, c + 1], images[g, c + 2]])


@ti.func
def image_wall_friction(images: ti.template(), g):
    """The Coulomb friction coefficient of the wall of row g (0: frictionless, and for symmetry
    images)."""
    return images[g, ti.static(IMAGE_WALL_FRICTION)]


@ti.func
def image_wall_mirror(images: ti.template(), g):
    """Whether row g of the image table involves a wall of rule "mirror" (a pair compressed
    along its line acts as the mirror problem's ordinary pair)."""
    return images[g, ti.static(IMAGE_WALL_MIRROR)] > 0.5


@ti.func
def image_is_wall(images: ti.template(), g):
    """Whether row g of the image table involves a rigid wall."""
    return images[g, ti.static(IMAGE_IS_WALL)] > 0.5


def validate(boundaries) -> list:
    """Messages for boundary sets the ghost method cannot represent."""
    problems = []
    planes = plane_table(boundaries) if boundaries else np.zeros((0, PLANE_COLUMNS))
    symmetry = [i for i, b in enumerate(boundaries) if b.type == "symmetry"]
    for a, b in itertools.combinations(symmetry, 2):
        cosine = float(np.dot(planes[a, 3:6], planes[b, 3:6]))
        if abs(cosine) > 1e-9 and abs(cosine) < 1.0 - 1e-9:
            problems.append(f"symmetry planes {a} and {b} are neither perpendicular nor parallel; "
                            "mirror ghosts need symmetry planes at right angles")
        elif cosine > 1.0 - 1e-9:
            problems.append(f"symmetry planes {a} and {b} are parallel with the same normal; two "
                            "parallel planes must face each other (normals into the domain)")
    return problems


@ti.kernel
def keep_inside(n: ti.i32, position: ti.types.ndarray(ndim=1),
                velocity: ti.types.ndarray(ndim=1),
                planes: ti.types.ndarray(dtype=float, ndim=2), n_planes: ti.i32):
    """Reflect back any particle found behind a plane (position and normal velocity)."""
    for i in range(n):
        x = position[i]
        u = velocity[i]
        for b in range(n_planes):
            p = ti.Vector([planes[b, 0], planes[b, 1], planes[b, 2]])
            nrm = ti.Vector([planes[b, 3], planes[b, 4], planes[b, 5]])
            d = (x - p).dot(nrm)
            if d < 0.0:
                x -= 2.0 * d * nrm
                un = u.dot(nrm)
                if un < 0.0:
                    u -= 2.0 * un * nrm
        position[i] = x
        velocity[i] = u
