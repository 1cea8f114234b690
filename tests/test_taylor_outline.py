"""The Taylor bars' interpolated outline (validation/taylor_bar/outline.py) against the known
geometry of lattice-filled bodies: a straight rod, a rod on a wider foot, and a lip wider than
the face (the widest section above the impact face).

Exact reference: the radii the bodies were built with. The bound, 1 % of the diameter at 9
particles across the rod's radius, is the lattice's own quantisation: the cells whose centres
lie inside a circle of radius R cover an area whose equivalent diameter differs from 2R by
up to 0.4 % at this spacing (computed in `test_lattice_quantisation_is_below_the_bound`), and
the half-colour edge is located to a quarter spacing of the section grid."""
import math
from pathlib import Path

import numpy as np
import pytest

from validation.taylor_bar import outline

RADIUS = 3.81e-3
DX = RADIUS / 9
BOUND = 0.01


def lattice_body(radius_at, height, dx=DX, hole_at=lambda z: 0.0):
    """Quarter body (x, y > 0) of lattice cells centred at (i + 1/2) dx whose centre lies within
    radius_at(z) of the z axis (and not within hole_at(z)); volumes dx^3 and h = 1.3 dx."""
    reach = max(radius_at(z) for z in np.arange(0.5 * dx, height, dx))
    ticks = (np.arange(int(reach / dx) + 1) + 0.5) * dx
    z = (np.arange(int(round(height / dx))) + 0.5) * dx
    x, y, zz = np.meshgrid(ticks, ticks, z, indexing="ij")
    r = np.hypot(x, y)
    keep = (r < np.vectorize(radius_at)(zz)) & (r >= np.vectorize(hole_at)(zz))
    position = np.column_stack([x[keep], y[keep], zz[keep]])
    n = len(position)
    return position, np.full(n, dx ** 3), np.full(n, 1.3 * dx)


def test_lattice_quantisation_is_below_the_bound():
    ticks = (np.arange(10) + 0.5) * DX
    x, y = np.meshgrid(ticks, ticks)
    cells = np.count_nonzero(np.hypot(x, y) < RADIUS)
    equivalent = 2.0 * math.sqrt(4 * cells * DX * DX / math.pi)
    assert abs(equivalent / (2 * RADIUS) - 1.0) < 0.4 * BOUND


def test_straight_rod_gives_its_diameter():
    position, volume, h = lattice_body(lambda z: RADIUS, 8e-3)
    measured = outline.measure(position, volume, h, DX, 0.0)
    assert measured["face_diameter"] == pytest.approx(2 * RADIUS, rel=BOUND)
    assert measured["largest_diameter"] == pytest.approx(2 * RADIUS, rel=BOUND)


def test_wide_foot_is_the_face_and_the_largest_section():
    foot = 1.8 * RADIUS
    position, volume, h = lattice_body(lambda z: foot if z < 1.5e-3 else RADIUS, 8e-3)
    measured = outline.measure(position, volume, h, DX, 0.0)
    assert measured["face_diameter"] == pytest.approx(2 * foot, rel=BOUND)
    assert measured["largest_diameter"] == pytest.approx(2 * foot, rel=BOUND)


def test_lip_above_the_face_is_the_largest_section():
    face, lip = 1.4 * RADIUS, 1.8 * RADIUS

    def radius_at(z):
        return face if z < 1.0e-3 else lip if z < 2.0e-3 else RADIUS
    position, volume, h = lattice_body(radius_at, 8e-3)
    measured = outline.measure(position, volume, h, DX, 0.0)
    assert measured["face_diameter"] == pytest.approx(2 * face, rel=BOUND)
    assert measured["largest_diameter"] == pytest.approx(2 * lip, rel=BOUND)
    assert 1.0e-3 < measured["largest_at_height"] < 2.0e-3


def test_hollow_face_keeps_its_outer_diameter():
    """The deformed rod's face can be hollow on the axis (docs/studies/
    validation_taylor_convergence.md, "Noticed"): the outline is the outer one (holes inside it
    count as inside), and the colour's plateau is not taken on the axis."""
    position, volume, h = lattice_body(lambda z: RADIUS, 8e-3,
                                       hole_at=lambda z: 0.4 * RADIUS if z < 1.5e-3 else 0.0)
    measured = outline.measure(position, volume, h, DX, 0.0)
    assert measured["face_diameter"] == pytest.approx(2 * RADIUS, rel=BOUND)


def test_remeasure_tool_reads_a_saved_state(tmp_path):
    """tools/taylor_outline.py on a state saved as validation/run.py saves it: the straight rod
    (a rod at rest: L_f = its length, both footprints its diameter), errors against the copper
    reference."""
    import json
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    import taylor_outline

    length = 19 * DX                 # whole layers
    position, volume, h = lattice_body(lambda z: RADIUS, length)
    state = tmp_path / "taylor_bar_n9_final.npz"
    np.savez(state, dx=DX, wall_z=0.0, position=position, mass=volume * 8960.0,
             density=np.full(len(position), 8960.0), smoothing_length=h)
    out = tmp_path / "rows.json"
    assert taylor_outline.main([str(state), "--json", str(out)]) == 0
    (row,) = json.loads(out.read_text())["rows"]
    assert (row["case"], row["label"]) == ("taylor_bar", "n9")
    assert row["final_length"] == pytest.approx(length, rel=1e-9)
    assert row["face_diameter"] == pytest.approx(2 * RADIUS, rel=BOUND)
    assert row["face_diameter_error"] == pytest.approx(row["face_diameter"] / 13.564e-3 - 1, rel=1e-9)


def test_axis_column_is_the_lowest_layers_nearest_the_axis():
    """tools/studies/taylor_axis_column.py follows the particles within dx of the axis, lowest layers
    first: on the quarter rod's lattice one per layer at r = dx / sqrt(2), on the full rod four."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools" / "studies"))
    import taylor_axis_column
    dx = 1.0
    quarter = np.array([[(i + 0.5) * dx, (j + 0.5) * dx, (k + 0.5) * dx]
                        for i in range(4) for j in range(4) for k in range(10)])
    column = taylor_axis_column.axis_column(quarter, dx, layers=6)
    assert np.allclose(np.hypot(quarter[column, 0], quarter[column, 1]), dx / np.sqrt(2))
    assert np.allclose(quarter[column, 2], np.arange(6) + 0.5)
    full = np.concatenate([quarter * [sx, sy, 1] for sx in (1, -1) for sy in (1, -1)])
    column = taylor_axis_column.axis_column(full, dx, layers=3)
    assert len(column) == 12 and np.all(np.diff(full[column, 2]) >= 0)
