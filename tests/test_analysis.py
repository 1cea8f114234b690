"""Perforation analysis (taichi_sph.analysis, docs/analysis.md) on constructed particle states
whose answers are known by construction: an intact plate, a plate with a drilled hole and a
plug behind it, a bulge without a hole, a hole with nothing through it yet, a fragment stopped
inside, a fragment bouncing back, and the same perforation as a quarter model."""
import numpy as np
import pytest

from taichi_sph.runs.analysis import ImpactGeometry, connected_pieces, perforation
from taichi_sph.scene.description import Body, Boundary

from conftest import box_lattice

DX = 1.0e-3
RHO = 7850.0
PLATE_THICKNESS = 6 * DX           # plate occupies -6 dx < z < 0
HOLE_RADIUS = 5 * DX


def plate_points(hole_radius=0.0, quarter=False):
    points = box_lattice([0, 0, -PLATE_THICKNESS / 2], [40 * DX, 40 * DX, PLATE_THICKNESS], DX)
    if hole_radius:
        points = points[np.hypot(points[:, 0], points[:, 1]) > hole_radius]
    return _quarter(points) if quarter else points


def cube_points(center, quarter=False):
    points = box_lattice(center, [6 * DX, 6 * DX, 6 * DX], DX)
    return _quarter(points) if quarter else points


def _quarter(points):
    return points[(points[:, 0] > 0) & (points[:, 1] > 0)]


def state_of(pieces, failed=None):
    """pieces: [(body index, positions, velocity vector)] -> dump-like dict; `failed`: an
    optional bool array over all particles."""
    position = np.concatenate([p for _, p, _ in pieces])
    velocity = np.concatenate([np.tile(v, (len(p), 1)) for _, p, v in pieces]).astype(float)
    body = np.concatenate([np.full(len(p), b, dtype=np.int32) for b, p, _ in pieces])
    state = {"position": position, "velocity": velocity, "body": body,
             "mass": np.full(len(position), RHO * DX ** 3)}
    if failed is not None:
        state["failed"] = failed.astype(np.uint8)
    return state


BODIES = [Body("plate", "steel", np.zeros((0, 3)), DX, role="target"),
          Body("fragment", "steel", np.zeros((0, 3)), DX, role="projectile")]
SYMMETRY = [Boundary("symmetry", (0, 0, 0), (1, 0, 0)), Boundary("symmetry", (0, 0, 0), (0, 1, 0))]


def geometry(quarter=False):
    initial = state_of([(0, plate_points(quarter=quarter), (0, 0, 0)),
                        (1, cube_points([0, 0, 5 * DX], quarter), (0, 0, -1000.0))])
    return ImpactGeometry.from_initial(initial, BODIES, SYMMETRY if quarter else ())


def test_geometry_finds_the_faces_and_the_axis():
    """The plate's faces are at z = 0 and z = -6 dx; the impact goes along -z, so the thickness
    direction points to -z, the front face is at s = 0 and the rear at s = 6 dx."""
    target = geometry().targets[0]
    assert np.allclose(target.normal, [0, 0, -1])
    assert target.front == pytest.approx(0.0, abs=1e-12)
    assert target.rear == pytest.approx(PLATE_THICKNESS)
    assert np.allclose(target.crossing, [0, 0, -PLATE_THICKNESS])


def test_intact_plate_with_fragment_above_is_not_perforated():
    state = state_of([(0, plate_points(), (0, 0, 0)), (1, cube_points([0, 0, 5 * DX]), (0, 0, -1000.0))])
    result = perforation(state, geometry(), 1e-6)["plate"]
    assert result["perforated"] is False
    assert result["hole_diameter"] == 0.0
    assert result["bulge_height"] == pytest.approx(0.0, abs=1e-12)
    assert result["penetration_depth"] == 0.0  # the fragment has not reached the front face
    assert result["plug_mass"] == 0.0


def perforated_state(quarter=False):
    """A plate with a hole of radius 5 dx, a plug (a 4 x 4 x 6 dx block of plate material) and
    the fragment behind the rear face, moving on at 300 m/s and 250 m/s."""
    plug = box_lattice([0, 0, -12 * DX], [4 * DX, 4 * DX, 6 * DX], DX)
    fragment = cube_points([0, 0, -20 * DX])
    if quarter:
        plug, fragment = _quarter(plug), _quarter(fragment)
    return state_of([(0, plate_points(HOLE_RADIUS, quarter), (0, 0, 0)),
                     (0, plug, (0, 0, -300.0)), (1, fragment, (0, 0, -250.0))])


def test_drilled_hole_with_plug_and_fragment_through_is_perforated():
    """Known by construction: the hole's material edge is the disk free of particle footprints
    (within dx of radius 5 dx); the plug is 96 particles of plate material; the residual velocity
    is the mass-weighted mean of 300 (96 particles) and 250 m/s (216 particles)."""
    result = perforation(perforated_state(), geometry(), 2e-5)["plate"]
    assert result["perforated"] is True
    assert 2 * (HOLE_RADIUS - DX) <= result["hole_diameter"] <= 2 * (HOLE_RADIUS + DX)
    assert result["plug_mass"] == pytest.approx(96 * RHO * DX ** 3)
    assert result["residual_velocity"] == pytest.approx((96 * 300 + 216 * 250) / (96 + 216))
    assert result["residual_mass"] == pytest.approx((96 + 216) * RHO * DX ** 3)
    assert result["penetration_depth"] is None
    assert result["time"] == 2e-5


def test_quarter_model_gives_the_full_model_answer():
    """Unfolding across the symmetry planes x = 0 and y = 0 reproduces the full model."""
    full = perforation(perforated_state(), geometry(), 2e-5)["plate"]
    quarter = perforation(perforated_state(True), geometry(True), 2e-5)["plate"]
    for key in ("perforated", "plug_mass", "residual_velocity", "residual_mass"):
        assert quarter[key] == pytest.approx(full[key])
    assert quarter["hole_diameter"] == pytest.approx(full["hole_diameter"], rel=0.05)


def test_bulge_without_hole_is_not_perforated():
    """The plate's middle pushed 3 dx out of the rear face (a dome, still one piece): no hole,
    bulge height 3 dx."""
    plate = plate_points()
    r = np.hypot(plate[:, 0], plate[:, 1])
    plate[:, 2] -= 3 * DX * np.clip(1 - r / (12 * DX), 0, 1)
    state = state_of([(0, plate, (0, 0, 0)), (1, cube_points([0, 0, 1 * DX]), (0, 0, -100.0))])
    result = perforation(state, geometry(), 1e-5)["plate"]
    assert result["perforated"] is False
    assert result["hole_diameter"] == 0.0
    assert result["bulge_height"] == pytest.approx(3 * DX, rel=0.1)


def test_stretched_bulge_without_hole_is_not_perforated():
    """A dome stretched at its apex: the four columns next to the axis pushed apart to a
    spacing of 1.36 dx (as in a coarse cube run at 60 us) is thinned material, not a hole."""
    plate = plate_points()
    r = np.hypot(plate[:, 0], plate[:, 1])
    plate[:, 2] -= 4 * DX * np.clip(1 - r / (12 * DX), 0, 1)
    inner = (np.abs(plate[:, 0]) < DX) & (np.abs(plate[:, 1]) < DX)
    plate[inner, :2] *= 1.36
    fragment = cube_points([0, 0, -6 * DX])  # in the cup, partly behind the rear face
    state = state_of([(0, plate, (0, 0, -25.0)), (1, fragment, (0, 0, -45.0))])
    result = perforation(state, geometry(), 6e-5)["plate"]
    assert result["perforated"] is False
    assert result["hole_diameter"] == 0.0
    # still moving: the apex and the fragment's leading face go on along n = -z
    assert result["bulge_velocity"] == pytest.approx(25.0)
    assert result["penetration_velocity"] == pytest.approx(45.0)


def test_leading_velocity_is_that_of_the_apex_layer_only():
    """bulge_velocity is the mass-weighted speed along n of the plate material within one dx of
    the bulge's apex, not of the whole plate: a dome whose apex layer moves at 30 m/s while the
    rest of the plate rests; a fragment bouncing back has a negative penetration_velocity."""
    plate = plate_points()
    r = np.hypot(plate[:, 0], plate[:, 1])
    plate[:, 2] -= 3 * DX * np.clip(1 - r / (12 * DX), 0, 1)
    s = -plate[:, 2]
    apex = s >= s.max() - DX
    assert 0 < apex.sum() < len(plate) // 10
    fragment = cube_points([0, 0, 1 * DX])
    state = state_of([(0, plate, (0, 0, 0)), (1, fragment, (0, 0, 80.0))])
    state["velocity"][np.nonzero(apex)[0]] = (0, 0, -30.0)
    result = perforation(state, geometry(), 1e-5)["plate"]
    assert result["bulge_velocity"] == pytest.approx(30.0)
    assert result["penetration_velocity"] == pytest.approx(-80.0)


def dome_plate(height=3 * DX):
    """The plate with its middle pushed `height` out of the rear face (one piece, no hole), and
    the mask of its apex layer (the particles within one dx of the bulge's largest s = -z)."""
    plate = plate_points()
    r = np.hypot(plate[:, 0], plate[:, 1])
    plate[:, 2] -= height * np.clip(1 - r / (12 * DX), 0, 1)
    s = -plate[:, 2]
    return plate, s >= s.max() - DX


def test_plate_in_rigid_drift_has_no_relative_bulge_or_penetration_speed():
    """Every particle, the bulged plate and the fragment lodged in it, moving at 40 m/s along n
    (-z): a plate in rigid motion, not a bulge that still grows. The absolute apex and leading-face
    speeds are 40 m/s; relative to the plate's centre of mass (theory.md §9.3) they are 0."""
    plate, _ = dome_plate()
    drift = (0, 0, -40.0)
    state = state_of([(0, plate, drift), (1, cube_points([0, 0, 1 * DX]), drift)])
    result = perforation(state, geometry(), 1e-4)["plate"]
    assert result["perforated"] is False
    assert result["bulge_velocity"] == pytest.approx(40.0)
    assert result["penetration_velocity"] == pytest.approx(40.0)
    assert result["plate_centre_of_mass_velocity"] == pytest.approx([0.0, 0.0, -40.0])
    assert result["bulge_velocity_relative"] == pytest.approx(0.0, abs=1e-9)
    assert result["penetration_velocity_relative"] == pytest.approx(0.0, abs=1e-9)


def test_relative_bulge_speed_of_a_drifting_plate_uses_the_plate_alone():
    """A dome drifting at 10 m/s along n whose apex layer moves 30 m/s faster, apex particles of
    twice the mass, and a detached chunk of plate material far behind it at 300 m/s. The plate's
    centre of mass is the mass-weighted mean over the connected plate only (the chunk's momentum
    is not the plate's drift): v_cm = 10 + 30 f with f the apex's share of the plate's mass, and
    the apex moves at 30 (1 - f) m/s relative to it."""
    plate, apex = dome_plate()
    chunk = box_lattice([0, 0, -30 * DX], [4 * DX, 4 * DX, 4 * DX], DX)
    state = state_of([(0, plate, (0, 0, -10.0)), (0, chunk, (0, 0, -300.0)),
                      (1, cube_points([0, 0, 1 * DX]), (0, 0, 0.0))])
    apex_index = np.nonzero(apex)[0]
    state["velocity"][apex_index] = (0, 0, -40.0)
    state["mass"][apex_index] *= 2
    plate_mass = state["mass"][: len(plate)]
    share = plate_mass[apex].sum() / plate_mass.sum()
    assert 0.01 < share < 0.2
    result = perforation(state, geometry(), 1e-4)["plate"]
    assert result["perforated"] is False and result["plug_mass"] > 0
    assert result["bulge_velocity"] == pytest.approx(40.0)
    assert result["plate_centre_of_mass_velocity"] == pytest.approx([0.0, 0.0, -(10.0 + 30.0 * share)])
    assert result["bulge_velocity_relative"] == pytest.approx(30.0 * (1 - share))
    # the fragment at rest, seen from the plate: moving back out at the plate's speed
    assert result["penetration_velocity_relative"] == pytest.approx(-(10.0 + 30.0 * share))


def test_plug_held_only_by_failed_material_is_detached():
    """A plug pushed 6 dx out of the plate, joined to it only by a sleeve of failed particles
    (as in the runs: failed material flows along but carries no tension): the plug is detached,
    the sleeve is not plate, so there is a hole and the plug and fragment are through."""
    plate = plate_points()
    r = np.hypot(plate[:, 0], plate[:, 1])
    plug = r < 3 * DX
    sleeve = (r >= 3 * DX) & (r < 6.5 * DX)  # wider than the voxel links (up to 3 dx)
    plate[plug, 2] -= 6 * DX
    plate[sleeve, 2] -= 6 * DX * (6.5 * DX - r[sleeve]) / (3.5 * DX)  # a continuous sleeve
    fragment = cube_points([0, 0, -3 * DX])
    failed = np.concatenate([sleeve, np.zeros(len(fragment), dtype=bool)])
    velocity = np.where(plug[:, None], [0, 0, -200.0], [0, 0, 0.0])
    state = state_of([(0, plate, (0, 0, 0)), (1, fragment, (0, 0, -200.0))], failed)
    state["velocity"][: len(plate)] = velocity
    result = perforation(state, geometry(), 2e-5)["plate"]
    assert result["perforated"] is True
    assert result["plug_mass"] >= plug.sum() * RHO * DX ** 3
    assert 2 * 5 * DX <= result["hole_diameter"] <= 2 * 7 * DX  # the sleeve's outer edge
    # the same state with the sleeve intact: the plug is still part of the plate
    state["failed"][:] = 0
    assert perforation(state, geometry(), 2e-5)["plate"]["perforated"] is False


def test_failed_crater_lining_with_intact_rear_is_not_perforated():
    """The fragment stopped in a crater whose walls and floor have failed: the intact rear
    layers still cover the axis, so there is no hole."""
    plate = plate_points()
    crater = (np.abs(plate[:, 0]) < 3 * DX) & (np.abs(plate[:, 1]) < 3 * DX) & (plate[:, 2] > -4 * DX)
    plate = plate[~crater]
    lining = (np.abs(plate[:, 0]) < 4 * DX) & (np.abs(plate[:, 1]) < 4 * DX) & (plate[:, 2] > -5 * DX)
    fragment = cube_points([0, 0, -1 * DX])
    failed = np.concatenate([lining, np.zeros(len(fragment), dtype=bool)])
    state = state_of([(0, plate, (0, 0, -5.0)), (1, fragment, (0, 0, -5.0))], failed)
    result = perforation(state, geometry(), 3e-5)["plate"]
    assert result["perforated"] is False
    assert result["hole_diameter"] == 0.0


def test_hole_with_nothing_through_yet_is_not_perforated():
    """A hole but the fragment still in front of the plate: not perforated, the hole measured."""
    state = state_of([(0, plate_points(HOLE_RADIUS), (0, 0, 0)),
                      (1, cube_points([0, 0, 5 * DX]), (0, 0, -1000.0))])
    result = perforation(state, geometry(), 1e-6)["plate"]
    assert result["perforated"] is False
    assert result["hole_diameter"] > 2 * (HOLE_RADIUS - DX)


def test_fragment_stopped_inside_gives_penetration_depth():
    """The fragment at rest in a crater 4 dx deep: not perforated, depth = 4 dx (its leading
    face), the rear face intact."""
    plate = plate_points()
    crater = (np.abs(plate[:, 0]) < 3 * DX) & (np.abs(plate[:, 1]) < 3 * DX) & (plate[:, 2] > -4 * DX)
    fragment = cube_points([0, 0, -1 * DX])  # spans -4 dx < z < 2 dx
    state = state_of([(0, plate[~crater], (0, 0, 0)), (1, fragment, (0, 0, 0))])
    result = perforation(state, geometry(), 3e-5)["plate"]
    assert result["perforated"] is False
    assert result["penetration_depth"] == pytest.approx(4 * DX)
    assert result["hole_diameter"] == 0.0
    assert result["penetration_velocity"] == 0.0 and result["bulge_velocity"] == 0.0  # at rest


def test_fragment_bouncing_back_is_not_perforated():
    state = state_of([(0, plate_points(), (0, 0, 0)), (1, cube_points([0, 0, 8 * DX]), (0, 0, 200.0))])
    result = perforation(state, geometry(), 3e-5)["plate"]
    assert result["perforated"] is False


def test_debris_through_a_hole_but_flying_back_is_not_perforated():
    """Material behind the rear face that moves back towards the plate has not passed it."""
    fragment = cube_points([0, 0, -20 * DX])
    state = state_of([(0, plate_points(HOLE_RADIUS), (0, 0, 0)), (1, fragment, (0, 0, 50.0))])
    assert perforation(state, geometry(), 3e-5)["plate"]["perforated"] is False


def test_connected_pieces_against_brute_force():
    """Voxel connectivity equals the components of the graph 'voxels touch' built by brute force."""
    rng = np.random.default_rng(3)
    points = rng.uniform(0, 10, (300, 3))
    labels, count = connected_pieces(points, 1.0)
    cells = np.floor((points - points.min(axis=0)) / 1.0).astype(int)
    touching = (np.abs(cells[:, None, :] - cells[None, :, :]) <= 1).all(axis=2)
    reference = -np.ones(len(points), dtype=int)
    component = 0
    for start in range(len(points)):
        if reference[start] >= 0:
            continue
        stack = [start]
        reference[start] = component
        while stack:
            i = stack.pop()
            for j in np.nonzero(touching[i] & (reference < 0))[0]:
                reference[j] = component
                stack.append(j)
        component += 1
    assert count == component
    # same partition: labels map one-to-one onto the reference components
    pairs = set(zip(labels.tolist(), reference.tolist()))
    assert len(pairs) == component


def test_run_stores_the_analysis_in_summary_and_analyze_repeats_it(tmp_path):
    """A run of a scene with a projectile and a target writes summary.json['perforation'] (the
    fragment has only just touched the plate: not perforated, depth about its first layer);
    `analyze OUT` reproduces it from the dumps; a folder without a run exits 2."""
    import json
    import subprocess
    import sys

    from test_cli import SMALL

    scene = tmp_path / "tiny.xml"
    scene.write_text(SMALL)
    out = tmp_path / "out"

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "taichi_sph", *map(str, args)],
                              capture_output=True, text=True, timeout=300)
    assert cli(scene, "--out", out, "--quiet").returncode == 0
    stored = json.loads((out / "summary.json").read_text())["perforation"]
    assert set(stored) == {"plate"}
    assert stored["plate"]["perforated"] is False
    assert stored["plate"]["hole_diameter"] == 0.0
    assert 0.0 <= stored["plate"]["penetration_depth"] < 1e-3  # 0.4 us at 500 m/s: 0.2 mm
    again = cli("analyze", out, "--json")
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout) == stored
    # --history: every dump (t = 0, 0.2, 0.4 us) in order, the last one as stored
    history = cli("analyze", out, "--history", "--json")
    assert history.returncode == 0, history.stderr
    entries = json.loads(history.stdout)["plate"]
    dump_steps = [int(p.stem.split("_")[-1]) for p in sorted((out / "particles").glob("*.h5"))]
    assert [e["step"] for e in entries] == dump_steps
    assert [round(e["time"] * 1e7) for e in entries] == [0, 2, 4]
    assert {k: v for k, v in entries[-1].items() if k != "step"} == stored["plate"]
    text = cli("analyze", out, "--history")
    assert text.returncode == 0 and "plate: never perforated in the dumps" in text.stdout
    both = cli("analyze", out, "--history", "--step", "0")
    assert both.returncode == 2 and "not allowed with" in both.stderr
    missing = cli("analyze", tmp_path / "nothing")
    assert missing.returncode == 2 and "no scene.xml" in missing.stderr


def test_first_perforated_is_the_earliest_perforated_entry():
    """`first_perforated` picks the first perforated entry of a history, None when there is
    none (a hole closing again later does not move it)."""
    from taichi_sph.runs.analysis import first_perforated
    history = [{"time": t, "perforated": p} for t, p in
               [(0.0, False), (1e-5, False), (2e-5, True), (3e-5, False), (4e-5, True)]]
    assert first_perforated(history)["time"] == 2e-5
    assert first_perforated(history[:2]) is None
    assert first_perforated([]) is None


def test_analyze_line_shows_the_apex_and_leading_face_speeds_relative_to_the_plate():
    """`analyze` prints the speeds that judge (relative, theory.md §9.3), not the absolute ones;
    a result made before the relative figures existed still prints its absolute ones."""
    from taichi_sph.cli import _analysis_line
    plate, _ = dome_plate()
    drift = (0, 0, -40.0)
    state = state_of([(0, plate, drift), (1, cube_points([0, 0, 1 * DX]), drift)])
    result = perforation(state, geometry(), 1e-4)["plate"]
    line = _analysis_line("plate", result)
    assert "leading face at +0.0 m/s relative to the plate" in line
    assert "apex at +0.0 m/s relative to the plate" in line
    old = {k: v for k, v in result.items() if not k.endswith("_relative")}
    assert "apex at +40.0 m/s)" in _analysis_line("plate", old)
