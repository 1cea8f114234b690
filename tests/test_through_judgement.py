"""What counts as "through" a plate (theory.md §9.3), on constructed particle states
whose answers are known by construction: material is through when it lies beyond the intact
plate's rear face *as it is at that time* and moves away from the plate (velocity relative to
the plate's centre of mass, along the normal n, > 0); the residual velocity is reported
absolute (`residual_velocity`) and relative to the plate (`residual_velocity_relative`).

The states are those of tests/test_analysis.py (a 40 x 40 x 6 dx plate, n = -z, rear face at
s = 6 dx at t = 0), analysed at t = 100 us; "drifted" moves every particle rigidly by a drift
velocity along n for those 100 us (30 m/s: 3 mm = 3 dx) and adds it to every velocity, as a
free plate that took up the fragment's momentum does."""
import numpy as np
import pytest

from taichi_sph.runs.analysis import perforation

from conftest import box_lattice
from test_analysis import DX, HOLE_RADIUS, PLATE_THICKNESS, geometry, perforated_state, \
    plate_points, state_of

TIME = 1.0e-4
DRIFT = 30.0                  # m/s along n: 3 dx in TIME


def drifted(state, speed):
    """`state` moved rigidly along n (-z) at `speed` [m/s] for TIME: positions shifted by
    speed x TIME, `speed` added to every velocity along n."""
    velocity = np.array([0.0, 0.0, -speed])
    return dict(state, position=state["position"] + velocity * TIME,
                velocity=state["velocity"] + velocity)


def lodged_state():
    """A plate with a small drilled hole (radius 2 dx), its lining (the ring 2 dx < r < 3.5 dx,
    all six layers) failed, and the fragment (a 2 x 2 x 4 dx block) lodged in the hole, inside
    the plate's thickness (1 dx < s < 5 dx); everything at rest."""
    plate = plate_points(hole_radius=2 * DX)
    lining = np.hypot(plate[:, 0], plate[:, 1]) < 3.5 * DX
    fragment = box_lattice([0, 0, -3 * DX], [2 * DX, 2 * DX, 4 * DX], DX)
    failed = np.concatenate([lining, np.zeros(len(fragment), dtype=bool)])
    return state_of([(0, plate, (0, 0, 0)), (1, fragment, (0, 0, 0))], failed)


def plug_just_out_state():
    """A plug (a 4 x 4 x 2 dx slab of plate material) that has just left through a hole of
    radius 5 dx: its front face 2.25 dx behind the rear face (8.25 dx < s < 10.25 dx; apart
    from the plate by more than the links of its pieces, 1.5 dx voxels), moving away from the
    plate at rest at 30 m/s."""
    plug = box_lattice([0, 0, -9.25 * DX], [4 * DX, 4 * DX, 2 * DX], DX)
    return state_of([(0, plate_points(HOLE_RADIUS), (0, 0, 0)), (0, plug, (0, 0, -30.0))])


def judged(state):
    return perforation(state, geometry(), TIME)["plate"]


def test_drifting_plate_with_its_lining_and_fragment_behind_the_old_rear_face_is_not_perforated():
    """A plate's drift is no perforation: the plate of `lodged_state` drifting rigidly at
    30 m/s along n. Its failed lining and the lodged fragment now lie behind the rear face of
    t = 0 (up to 8.5 dx) and move away from where the plate was (+30 m/s absolute), but not
    beyond the plate's rear face now (9 dx) and not away from the plate (0 m/s relative): not
    perforated, as the same state at rest is not."""
    at_rest, moving = judged(lodged_state()), judged(drifted(lodged_state(), DRIFT))
    assert at_rest["hole_diameter"] > 0 and moving["hole_diameter"] > 0   # the lining has failed
    assert at_rest["perforated"] is False
    assert moving["perforated"] is False
    assert moving["residual_velocity"] == 0.0 and moving["residual_mass"] == 0.0
    assert moving["residual_velocity_relative"] == 0.0
    assert moving["rear_face_shift"] == pytest.approx(DRIFT * TIME)


def test_material_beyond_the_old_rear_face_but_inside_the_moved_plate_is_not_through():
    """The position criterion alone: the plate drifting at 30 m/s (rear face now at 9 dx), the
    fragment in its hole moving on at 50 m/s relative to it (80 m/s absolute), 4.5 dx < s <
    7.5 dx: behind the rear face of t = 0, moving away from the plate, but still inside it."""
    fragment = box_lattice([0, 0, -3 * DX], [2 * DX, 2 * DX, 4 * DX], DX)
    state = drifted(state_of([(0, plate_points(HOLE_RADIUS), (0, 0, 0)),
                              (1, fragment, (0, 0, -50.0))]), DRIFT)
    result = judged(state)
    assert result["hole_diameter"] > 0
    assert result["perforated"] is False
    assert result["residual_mass"] == 0.0


def test_debris_behind_a_plate_that_catches_up_with_it_is_not_through():
    """The velocity criterion alone: the plate drifting at 30 m/s, a fragment beyond its
    current rear face (12 dx < s < 18 dx) moving along n at 10 m/s absolute, 20 m/s slower than
    the plate: the plate comes after it, the fragment does not move away from the plate."""
    fragment = box_lattice([0, 0, -12 * DX], [6 * DX, 6 * DX, 6 * DX], DX)
    state = drifted(state_of([(0, plate_points(HOLE_RADIUS), (0, 0, 0)),
                              (1, fragment, (0, 0, DRIFT - 10.0))]), DRIFT)
    assert state["velocity"][-1] == pytest.approx([0.0, 0.0, -10.0])   # absolute: away, 10 m/s
    result = judged(state)
    assert result["perforated"] is False
    assert result["residual_mass"] == 0.0


def test_plug_that_leaves_is_perforated_with_its_relative_speed():
    """The plate at rest, the plug (96 particles at 300 m/s) and the fragment (216 at 250 m/s)
    behind it: perforated; the residual velocity relative to the plate is the mass-weighted mean
    of the two, the same as the absolute one (the plate does not move)."""
    result = judged(perforated_state())
    expected = (96 * 300 + 216 * 250) / (96 + 216)
    assert result["perforated"] is True
    assert result["residual_velocity_relative"] == pytest.approx(expected)
    assert result["residual_velocity"] == pytest.approx(expected)
    assert result["rear_face_shift"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("speed", [DRIFT, -DRIFT], ids=["drift along n", "recoil"])
@pytest.mark.parametrize("make, perforated, relative", [
    (lodged_state, False, 0.0),
    (perforated_state, True, (96 * 300 + 216 * 250) / (96 + 216)),
    (plug_just_out_state, True, 30.0)], ids=["lodged", "plug and fragment", "plug just out"])
def test_a_rigid_drift_changes_neither_the_verdict_nor_the_relative_speed(make, perforated,
                                                                         relative, speed):
    """Every state moved rigidly at +-30 m/s along n (a plate that drifts with the impact, or
    recoils against it) is judged as at rest: the same verdict, the same through mass and
    residual velocity relative to the plate; the absolute residual velocity is the relative
    one plus the drift; the rear face has moved by the drift x t. The plug just out under the
    recoil moves at 0 m/s absolute and half of it lies in front of the rear face of t = 0
    (5.25 dx < s < 7.25 dx), yet it has left the plate, whose rear face is now at 3 dx."""
    at_rest, moving = judged(make()), judged(drifted(make(), speed))
    assert at_rest["perforated"] is perforated
    assert moving["perforated"] is perforated
    assert moving["residual_mass"] == pytest.approx(at_rest["residual_mass"])
    assert moving["residual_velocity_relative"] == pytest.approx(relative)
    assert at_rest["residual_velocity_relative"] == pytest.approx(relative)
    assert moving["residual_velocity"] == pytest.approx(relative + speed if perforated else 0.0)
    assert moving["rear_face_shift"] == pytest.approx(speed * TIME)
    assert moving["hole_diameter"] == pytest.approx(at_rest["hole_diameter"])


def dome(height):
    """The plate with its middle (r < 12 dx, 28 % of its area) pushed `height` out along n."""
    plate = plate_points()
    plate[:, 2] -= height * np.clip(1 - np.hypot(plate[:, 0], plate[:, 1]) / (12 * DX), 0, 1)
    return plate


def test_the_rear_face_now_is_that_of_the_plate_not_of_its_bulge():
    """The current rear face is the median over the plate's area of its rear surface
    (docs/analysis.md): a dome 3 dx high over 28 % of the area leaves it where it was; the same
    dome drifting at 30 m/s moves it by 3 dx. The median s of all of the plate's particles
    would move by half a dx for the dome at rest (every bulged particle changes its rank)."""
    fragment = box_lattice([0, 0, -1 * DX], [2 * DX, 2 * DX, 2 * DX], DX)   # in the dome's cup
    state = state_of([(0, dome(3 * DX), (0, 0, 0)), (1, fragment, (0, 0, 0))])
    assert judged(state)["rear_face_shift"] == pytest.approx(0.0, abs=1e-12)
    assert judged(drifted(state, DRIFT))["rear_face_shift"] == pytest.approx(DRIFT * TIME)
    s = -dome(3 * DX)[:, 2]
    assert np.median(s) - PLATE_THICKNESS / 2 == pytest.approx(0.5 * DX)
