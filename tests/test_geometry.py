"""Geometry primitives and the particle lattice (taichi_sph/scene/geometry.py).

Proves: for every primitive, particle count x dx^3 matches the analytic volume within 2 % at
a fine spacing, placed both unrotated and rotated; the lattice rule (a box of L dx holds
exactly L particles per side, symmetry planes lie half-way between layers, nothing lands on
them); partitions of capsule shells and hollow boxes are where they are asked to be; axis +
angle and direction rotations turn the shape; subtract carves in document order; intersect
keeps the common part; the shape checks reject shells thicker than their radius and
partitions that do not fit; a 2.7-million-particle body is generated in seconds.
"""
import math
import time

import numpy as np
import pytest

from taichi_sph.scene import geometry as g

from taichi_sph.scene import shapes

ROTATION = g.rotation_from_axis_angle((1.0, 2.0, 3.0), 0.7)
SHAPES = [
    (shapes.Box((1.0, 0.6, 0.4)), 0.02),
    (shapes.Sphere(0.5), 0.02),
    (shapes.Cylinder(0.4, 1.0), 0.02),
    (shapes.SphericalShell(0.6, 0.16), 0.02),
    (shapes.CapsuleShell(0.4, 1.0, 0.1, partitions=3, partition_thickness=0.06), 0.015),
    (shapes.HollowBox((1.0, 0.8, 0.6), 0.1, partitions=(2, 1, 1), partition_thickness=0.05), 0.0125),
]


@pytest.mark.parametrize("shape, dx", SHAPES, ids=[s.kind for s, _ in SHAPES])
@pytest.mark.parametrize("placement", ["aligned", "rotated", "across_lattice"])
def test_particle_volume_matches_analytic_volume(shape, dx, placement):
    rotation = np.eye(3) if placement == "aligned" else ROTATION
    primitives = [g.Primitive(shape, (0.1, -0.2, 0.3), rotation)]
    if placement == "across_lattice":
        # a first primitive without particles makes the lattice world-aligned: the rotated
        # shape then cuts the lattice obliquely
        primitives.insert(0, g.Primitive(shapes.Sphere(1e-9)))
    points = g.fill_body(primitives, dx)
    assert len(points) * dx ** 3 == pytest.approx(shape.volume(), rel=0.02)


def test_box_of_whole_layers_holds_exactly_that_many_particles():
    dx = 0.36e-3
    for layers in (16, 17):                      # even and odd counts, both centred
        box = shapes.Box((layers * dx, 5 * dx, 8 * dx))
        points = g.fill_body([g.Primitive(box, (1e-3, 2e-3, -3e-3))], dx)
        assert len(points) == layers * 5 * 8
        assert np.allclose(points.mean(axis=0), (1e-3, 2e-3, -3e-3))


def test_symmetry_planes_cut_the_body_half_way_between_layers():
    dx = 0.3
    planes = [g.Plane(np.zeros(3), np.array([1.0, 0, 0])),
              g.Plane(np.zeros(3), np.array([0, 1.0, 0]))]
    box = g.Primitive(shapes.Box((5.0, 6.0, 2.0)))    # 16.7 and 20 layers: odd/even, off the plane
    points = g.fill_body([box], dx, planes)
    assert points[:, 0].min() == pytest.approx(0.5 * dx)
    assert points[:, 1].min() == pytest.approx(0.5 * dx)
    full = g.fill_body([box], dx)
    assert len(points) * 4 == pytest.approx(len(full), rel=0.1)


def test_capsule_partitions_are_where_asked():
    shape = shapes.CapsuleShell(radius=1.0, length=4.0, thickness=0.1, partitions=3,
                           partition_thickness=0.1)
    dx = 0.02
    points = g.fill_body([g.Primitive(shape)], dx)
    core = points[(np.hypot(points[:, 0], points[:, 1]) < 0.5) & (np.abs(points[:, 2]) < 2.5)]
    assert np.abs(core[:, 2]).max() < 2.0       # inside the cylinder, only bulkheads
    for centre in (-1.0, 0.0, 1.0):                                # length / (3 + 1) apart
        near = np.abs(core[:, 2] - centre) < 0.05 + 1e-9
        assert near.any()
    between = np.abs(core[:, 2] - 0.5) < 0.3
    assert not between.any()


def test_hollow_box_partitions_are_where_asked():
    shape = shapes.HollowBox((3.0, 2.0, 2.0), wall_thickness=0.1, partitions=(2, 0, 0),
                        partition_thickness=0.1)
    points = g.fill_body([g.Primitive(shape)], 0.02)
    cavity = points[(np.abs(points[:, 1]) < 0.8) & (np.abs(points[:, 2]) < 0.8)]
    xs = np.unique(np.round(cavity[:, 0], 6))
    # cavity from -1.4 to 1.4, walls at -1.4 + 2.8 k / 3: x = -0.4667, +0.4667
    for centre in (-1.4 + 2.8 / 3, -1.4 + 5.6 / 3):
        assert np.any(np.abs(xs - centre) < 0.05)
    assert not np.any(np.abs(xs) < 0.3)


def test_axis_angle_rotation_turns_the_shape():
    box = shapes.Box((4.0, 1.0, 1.0))
    turned = g.Primitive(box, rotation=g.rotation_from_axis_angle((0, 0, 1), math.pi / 2))
    points = g.fill_body([turned], 0.1)
    extent = points.max(axis=0) - points.min(axis=0)
    assert extent[1] == pytest.approx(3.9) and extent[0] == pytest.approx(0.9)


def test_direction_puts_the_local_z_axis_along_it():
    rotation = g.rotation_from_direction((1.0, 0.0, 0.0))
    assert np.allclose(rotation @ (0, 0, 1), (1, 0, 0))
    assert np.allclose(g.rotation_from_direction((0, 0, -1)) @ (0, 0, 1), (0, 0, -1))
    cylinder = g.Primitive(shapes.Cylinder(0.5, 4.0), rotation=rotation)
    points = g.fill_body([cylinder], 0.1)
    extent = points.max(axis=0) - points.min(axis=0)
    assert extent[0] == pytest.approx(3.9) and extent[2] < 1.0
    with pytest.raises(ValueError):
        g.rotation_from_direction((0, 0, 0))


def test_subtract_carves_in_document_order():
    dx = 0.02
    outer, inner = shapes.Sphere(0.5), shapes.Sphere(0.3)
    shell = g.fill_body([g.Primitive(outer), g.Primitive(inner, operation="subtract")], dx)
    expected = outer.volume() - inner.volume()
    assert len(shell) * dx ** 3 == pytest.approx(expected, rel=0.02)
    assert np.linalg.norm(shell, axis=1).min() >= 0.3
    # subtracting first and adding back afterwards gives the full sphere again
    again = g.fill_body([g.Primitive(outer), g.Primitive(inner, operation="subtract"),
                         g.Primitive(inner)], dx)
    assert len(again) * dx ** 3 == pytest.approx(outer.volume(), rel=0.02)


def test_intersect_keeps_the_common_part():
    dx = 0.02
    sphere = g.Primitive(shapes.Sphere(0.5))
    half_space = g.Primitive(shapes.Box((2.0, 2.0, 1.0)), center=(0, 0, 0.5), operation="intersect")
    cap = g.fill_body([sphere, half_space], dx)
    assert cap[:, 2].min() > 0
    assert len(cap) * dx ** 3 == pytest.approx(0.5 * sphere.shape.volume(), rel=0.02)


@pytest.mark.parametrize("shape, attribute", [
    (shapes.SphericalShell(1.0, 1.5), "thickness"),
    (shapes.CapsuleShell(1.0, 2.0, 1.2), "thickness"),
    (shapes.CapsuleShell(1.0, 2.0, 0.1, partitions=10, partition_thickness=0.3), "partitions"),
    (shapes.HollowBox((1.0, 1.0, 1.0), 0.1, (0, 0, 5), 0.2), "partitions"),
    (shapes.HollowBox((1.0, 1.0, 1.0), 0.6), "wall_thickness"),
    (shapes.Box((1.0, 0.0, 1.0)), "size"),
    (shapes.Sphere(-1.0), "radius"),
])
def test_impossible_shapes_are_reported(shape, attribute):
    assert attribute in [name for name, _ in shape.problems()]


def test_millions_of_particles_in_seconds():
    dx = 0.01
    shell = g.Primitive(shapes.SphericalShell(1.2, 0.3))
    start = time.perf_counter()
    points = g.fill_body([shell], dx, chunk_points=500_000)
    elapsed = time.perf_counter() - start
    assert len(points) * dx ** 3 == pytest.approx(shell.shape.volume(), rel=0.01)
    assert len(points) > 2_500_000
    assert elapsed < 10.0
