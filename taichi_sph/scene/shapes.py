"""The shapes a body is made of, each in its own local frame (centre at the origin, local
axes): the pure `inside_*` tests (local points (N, 3) -> bool mask (N,); points exactly on a
surface count as outside) and one `Shape` dataclass per <primitive> element of the scene format
(`SHAPES`: element name -> class). geometry.py places them in the world and fills bodies.
Pure NumPy, SI units."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


# ---------------------------------------------------------------- pure inside tests (local frame)

def inside_box(p: np.ndarray, size) -> np.ndarray:
    """Box of edge lengths `size` centred at the origin, edges along the axes."""
    half = 0.5 * np.asarray(size, dtype=float)
    return np.all(np.abs(p) < half, axis=1)


def inside_sphere(p: np.ndarray, radius: float) -> np.ndarray:
    return np.einsum("ij,ij->i", p, p) < radius * radius


def inside_cylinder(p: np.ndarray, radius: float, length: float) -> np.ndarray:
    """Solid cylinder along z, from -length/2 to length/2."""
    rho2 = p[:, 0] ** 2 + p[:, 1] ** 2
    return (rho2 < radius * radius) & (np.abs(p[:, 2]) < 0.5 * length)


def inside_spherical_shell(p: np.ndarray, outer_radius: float, thickness: float) -> np.ndarray:
    """outer_radius - thickness <= |p| < outer_radius."""
    r2 = np.einsum("ij,ij->i", p, p)
    inner = outer_radius - thickness
    return (r2 < outer_radius ** 2) & (r2 >= inner * inner)


def partition_centres(span: float, count: int) -> np.ndarray:
    """Centres of `count` equally spaced partitions across a cavity [-span/2, span/2]."""
    return -0.5 * span + span * np.arange(1, count + 1) / (count + 1)


def _in_any_slab(coordinate: np.ndarray, centres: np.ndarray, thickness: float) -> np.ndarray:
    """coordinate lies within thickness/2 of one of the (equally spaced) centres."""
    mask = np.zeros(coordinate.shape, dtype=bool)
    for centre in centres:          # a few partitions: a loop over walls, not over particles
        mask |= np.abs(coordinate - centre) < 0.5 * thickness
    return mask


def inside_capsule_shell(p: np.ndarray, radius: float, length: float, thickness: float,
                         partitions: int = 0, partition_thickness: float = 0.0) -> np.ndarray:
    """Cylindrical shell along z (cylindrical part from -length/2 to length/2, outer radius
    `radius`, wall `thickness`) closed by hemispherical ends, plus `partitions` flat discs
    (bulkheads) across the cylinder, equally spaced along the cylindrical part."""
    rho2 = p[:, 0] ** 2 + p[:, 1] ** 2
    beyond = np.maximum(np.abs(p[:, 2]) - 0.5 * length, 0.0)
    d2 = rho2 + beyond * beyond              # squared distance from the axis segment
    inner = radius - thickness
    mask = (d2 < radius * radius) & (d2 >= inner * inner)
    if partitions > 0:
        discs = _in_any_slab(p[:, 2], partition_centres(length, partitions), partition_thickness)
        mask |= discs & (rho2 < radius * radius)
    return mask


def inside_hollow_box(p: np.ndarray, size, wall_thickness: float, partitions=(0, 0, 0),
                      partition_thickness: float = 0.0) -> np.ndarray:
    """Box walls of `wall_thickness` around a cavity, plus partitions[a] internal walls normal
    to axis a, equally spaced across the cavity."""
    size = np.asarray(size, dtype=float)
    outer = inside_box(p, size)
    cavity_size = size - 2.0 * wall_thickness
    cavity = inside_box(p, cavity_size)
    mask = outer & ~cavity
    for axis, count in enumerate(partitions):
        if count > 0:
            walls = _in_any_slab(p[:, axis], partition_centres(cavity_size[axis], count),
                                 partition_thickness)
            mask |= cavity & walls
    return mask


# ---------------------------------------------------------------- shapes

class Shape:
    """A primitive in its local frame. Subclasses are dataclasses of their SI parameters."""

    kind = ""

    def inside_local(self, p: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def half_extent(self) -> np.ndarray:
        """Half sizes of the local axis-aligned bounding box."""
        raise NotImplementedError

    def volume(self) -> float:
        """Analytic volume (tests compare particle counts x dx^3 with it)."""
        raise NotImplementedError

    def flat_extents(self) -> tuple:
        """Per local axis, the length that the lattice should hold a whole number of layers
        of (see the lattice rule), or None."""
        return (None, None, None)

    def problems(self) -> list:
        """[(attribute, message)] for parameters that make no shape."""
        return []


def _metres(values) -> str:
    return " ".join(f"{v:.6g}" for v in values) + " m"


def _positive(values: dict) -> list:
    return [(name, f"must be positive, got {value:.6g}") for name, value in values.items()
            if not value > 0]


@dataclass
class Box(Shape):
    size: tuple
    kind = "box"

    def inside_local(self, p):
        return inside_box(p, self.size)

    def half_extent(self):
        return 0.5 * np.asarray(self.size, dtype=float)

    def volume(self):
        return float(np.prod(self.size))

    def flat_extents(self):
        return tuple(self.size)

    def problems(self):
        return [("size", f"every edge must be positive, got '{_metres(self.size)}'")] \
            if min(self.size) <= 0 else []


@dataclass
class Sphere(Shape):
    radius: float
    kind = "sphere"

    def inside_local(self, p):
        return inside_sphere(p, self.radius)

    def half_extent(self):
        return np.full(3, self.radius)

    def volume(self):
        return 4.0 / 3.0 * math.pi * self.radius ** 3

    def problems(self):
        return _positive({"radius": self.radius})


@dataclass
class Cylinder(Shape):
    radius: float
    length: float
    kind = "cylinder"

    def inside_local(self, p):
        return inside_cylinder(p, self.radius, self.length)

    def half_extent(self):
        return np.array([self.radius, self.radius, 0.5 * self.length])

    def volume(self):
        return math.pi * self.radius ** 2 * self.length

    def flat_extents(self):
        return (None, None, self.length)

    def problems(self):
        return _positive({"radius": self.radius, "length": self.length})


@dataclass
class SphericalShell(Shape):
    outer_radius: float
    thickness: float
    kind = "spherical_shell"

    def inside_local(self, p):
        return inside_spherical_shell(p, self.outer_radius, self.thickness)

    def half_extent(self):
        return np.full(3, self.outer_radius)

    def volume(self):
        inner = self.outer_radius - self.thickness
        return 4.0 / 3.0 * math.pi * (self.outer_radius ** 3 - inner ** 3)

    def problems(self):
        found = _positive({"outer_radius": self.outer_radius, "thickness": self.thickness})
        if not found and self.thickness > self.outer_radius:
            found.append(("thickness", f"shell thicker than its radius: thickness "
                          f"{self.thickness:.6g} m > outer_radius {self.outer_radius:.6g} m"))
        return found


@dataclass
class CapsuleShell(Shape):
    radius: float
    length: float
    thickness: float
    partitions: int = 0
    partition_thickness: float = 0.0
    kind = "capsule_shell"

    def inside_local(self, p):
        return inside_capsule_shell(p, self.radius, self.length, self.thickness,
                                    self.partitions, self.partition_thickness)

    def half_extent(self):
        return np.array([self.radius, self.radius, 0.5 * self.length + self.radius])

    def volume(self):
        inner = self.radius - self.thickness
        wall = math.pi * (self.radius ** 2 - inner ** 2) * self.length \
            + 4.0 / 3.0 * math.pi * (self.radius ** 3 - inner ** 3)
        return wall + self.partitions * math.pi * inner ** 2 * self.partition_thickness

    def flat_extents(self):
        return (None, None, self.length + 2.0 * self.radius)

    def problems(self):
        found = _positive({"radius": self.radius, "thickness": self.thickness})
        if self.length < 0:
            found.append(("length", f"must not be negative, got {self.length:.6g}"))
        if not found and self.thickness > self.radius:
            found.append(("thickness", f"shell thicker than its radius: thickness "
                          f"{self.thickness:.6g} m > radius {self.radius:.6g} m"))
        if self.partitions < 0:
            found.append(("partitions", f"must not be negative, got {self.partitions}"))
        elif self.partitions > 0:
            if not self.partition_thickness > 0:
                found.append(("partition_thickness",
                              f"must be positive, got {self.partition_thickness:.6g}"))
            elif self.length / (self.partitions + 1) <= self.partition_thickness:
                found.append(("partitions", f"{self.partitions} partitions of thickness "
                              f"{self.partition_thickness:.6g} m do not fit in the cylindrical "
                              f"length {self.length:.6g} m"))
        return found


@dataclass
class HollowBox(Shape):
    size: tuple
    wall_thickness: float
    partitions: tuple = (0, 0, 0)
    partition_thickness: float = 0.0
    kind = "hollow_box"

    def inside_local(self, p):
        return inside_hollow_box(p, self.size, self.wall_thickness, self.partitions,
                                 self.partition_thickness)

    def half_extent(self):
        return 0.5 * np.asarray(self.size, dtype=float)

    def volume(self):
        size = np.asarray(self.size, dtype=float)
        cavity = size - 2.0 * self.wall_thickness
        covered = [n * self.partition_thickness / c for n, c in zip(self.partitions, cavity)]
        free = np.prod([1.0 - f for f in covered])      # cavity not crossed by any wall
        return float(np.prod(size) - np.prod(cavity) * free)

    def flat_extents(self):
        return tuple(self.size)

    def problems(self):
        if min(self.size) <= 0:
            return [("size", f"every edge must be positive, got '{_metres(self.size)}'")]
        found = _positive({"wall_thickness": self.wall_thickness})
        if found:
            return found
        if 2.0 * self.wall_thickness > min(self.size):
            return [("wall_thickness", f"walls of {self.wall_thickness:.6g} m leave no cavity "
                     f"in a box of size '{_metres(self.size)}'")]
        if min(self.partitions) < 0:
            return [("partitions", f"must not be negative, got {tuple(self.partitions)}")]
        if max(self.partitions) > 0 and not self.partition_thickness > 0:
            return [("partition_thickness",
                     f"must be positive, got {self.partition_thickness:.6g}")]
        for axis, count in enumerate(self.partitions):
            cavity = self.size[axis] - 2.0 * self.wall_thickness
            if count > 0 and cavity / (count + 1) <= self.partition_thickness:
                found.append(("partitions", f"{count} partitions of thickness "
                              f"{self.partition_thickness:.6g} m do not fit in the cavity length "
                              f"{cavity:.6g} m along {'xyz'[axis]}"))
        return found


SHAPES = {cls.kind: cls
          for cls in (Box, Sphere, Cylinder, SphericalShell, CapsuleShell, HollowBox)}


# ---------------------------------------------------------------- placement and rotation
