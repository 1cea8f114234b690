"""Slices (theory.md §9.1): probe points, the Shepard-normalised kernel interpolation against
analytic fields and a brute-force NumPy sum, symmetry images, the HDF5 files a run writes,
resume truncation, atomic writes, and the matplotlib tools."""
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import TINY_IMPACT, box_lattice, colliding_blocks, elastic_material, scene
from taichi_sph.output import files as output, slices
from taichi_sph.runs import runner
from taichi_sph.scene.description import SLICE_FIELDS, Body, Boundary, SliceSpec
from taichi_sph.solver.kernel import kernel_value_np
from taichi_sph.solver.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
DX = 0.01
H = 1.3 * DX
HALF = 0.1  # the test body is the cube [-0.1, 0.1]^3 (20 x 20 x 20 particles)


@pytest.fixture(scope="module")
def cube_sim():
    """A 20^3 elastic cube at rest, f64; tests set fields with write_state."""
    m = elastic_material(specific_heat=500.0, room_temperature=300.0)
    body = Body("cube", m.name, box_lattice([0, 0, 0], [2 * HALF] * 3, DX), DX)
    return Simulation(scene([body], [m]))


def _random_points(count, half, seed=1):
    return np.random.default_rng(seed).uniform(-half, half, (count, 3))


def test_constant_field_reproduced_to_round_off(cube_sim):
    """Against the analytic constant: Shepard normalisation reproduces a constant exactly
    wherever any particle is within 2h, interior or surface."""
    n = cube_sim.n
    values = {"density": np.full(n, 1234.5), "velocity": np.tile([3.0, -4.0, 12.0], (n, 1)),
              "pressure": np.full(n, 2.0e8), "internal_energy": np.full(n, 1000.0),
              "thermal_energy": np.full(n, 1000.0),   # T = T_room + e_T / c_v, theory.md §3.6
              "deviatoric_stress": np.tile([1.0e7, -4.0e6, -6.0e6, 2.0e6, -3.0e6, 5.0e5], (n, 1)),
              "plastic_strain": np.full(n, 0.25), "beta": np.full(n, 0.5)}
    cube_sim.write_state(values)
    points = _random_points(300, HALF + H)  # includes the surface layer
    got = slices.interpolate(cube_sim, points)
    inside = ~np.isnan(got["density"])
    assert inside.sum() > 250
    s = values["deviatoric_stress"][0]
    expected = {"density": 1234.5, "pressure": 2.0e8, "velocity_x": 3.0, "velocity_y": -4.0,
                "velocity_z": 12.0, "velocity_magnitude": 13.0, "stress_xx": s[0] - 2.0e8,
                "stress_yy": s[1] - 2.0e8, "stress_zz": s[2] - 2.0e8, "stress_xy": s[3],
                "stress_yz": s[4], "stress_xz": s[5],
                "von_mises_stress": np.sqrt(1.5 * (s[:3] @ s[:3] + 2 * s[3:] @ s[3:])),
                "internal_energy": 1000.0, "temperature": 300.0 + 1000.0 / 500.0,
                "plastic_strain": 0.25, "failed": 0.0, "beta": 0.5, "process": 0.0, "body": 0.0}
    for name, value in expected.items():
        np.testing.assert_allclose(got[name][inside], value, rtol=1e-12, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(got["velocity"][inside], np.tile([3.0, -4.0, 12.0], (inside.sum(), 1)),
                               rtol=1e-12)


def test_linear_field_within_one_percent_inside(cube_sim):
    """Against the analytic linear fields density = 1000 + 2000 x, velocity_x = 50 + 400 x,
    temperature through e_T linear in z: within 1 % at probes 2h inside the surface (the
    lattice's symmetry makes the interior error far smaller; the bound is the contract)."""
    x = cube_sim.read_state()["position"]
    n = cube_sim.n
    points = _random_points(400, HALF - 2 * H, seed=2)
    # density linear (the volumes m/rho then vary too)
    cube_sim.write_state({"density": 1000.0 + 2000.0 * x[:, 0]})
    got = slices.interpolate(cube_sim, points, ["density"])
    exact = 1000.0 + 2000.0 * points[:, 0]
    assert np.max(np.abs(got["density"] - exact) / exact) < 0.01
    # velocity_x and temperature linear at uniform volumes
    cube_sim.write_state({
        "density": np.full(n, 1000.0),
        "velocity": np.stack([50.0 + 400.0 * x[:, 0], np.zeros(n), np.zeros(n)], axis=1),
        "thermal_energy": 1.0e4 * (1.0 + x[:, 2])})
    got = slices.interpolate(cube_sim, points, ["velocity_x", "temperature"])
    for name, exact in (("velocity_x", 50.0 + 400.0 * points[:, 0]),
                        ("temperature", 300.0 + 1.0e4 * (1.0 + points[:, 2]) / 500.0)):
        error = np.abs(got[name] - exact) / np.abs(exact)
        assert np.all(error < 0.01), (name, error.max())


def test_nan_outside_the_body(cube_sim):
    """Against the definition: NaN where no particle is within its support 2h — just beyond
    the support of the outermost layer, far away, and far outside the neighbour grid (1 km)."""
    outer = HALF - 0.5 * DX  # outermost particle layer
    points = np.array([[outer + 2 * H + 1e-4, 0, 0], [0, -(outer + 2 * H + 1e-4), 0],
                       [0, 0, 0.5], [1000.0, 0, 0], [-1000.0, 2000.0, -3000.0],
                       [outer + 2 * H - 1e-3, 0, 0]])
    got = slices.interpolate(cube_sim, points)
    for name in SLICE_FIELDS:
        values = got[name]
        assert np.all(np.isnan(values[:5])), name
        assert np.all(np.isfinite(values[5])), name  # still within the support


def test_probe_shapes_and_order():
    """Against the definition of the probe points: line (N,), plane (N, M), box (N, M, L), C
    order, point (i, j, k) = p0 + i/(N-1) e1 + j/(M-1) e2 + k/(L-1) e3, corners included."""
    line = SliceSpec("l", "line", ((0, 0, 1), (0, 0, -1)), (5,), ("density",), 1.0)
    p = slices.probe_points(line)
    assert p.shape == (5, 3)
    np.testing.assert_allclose(p[:, 2], [1, 0.5, 0, -0.5, -1])
    plane = SliceSpec("p", "plane", ((0, 0, 0), (2, 0, 0), (0, 0, 3)), (3, 4), ("density",), 1.0)
    p = slices.probe_points(plane)
    assert p.shape == (3, 4, 3)
    np.testing.assert_allclose(p[2, 0], [2, 0, 0])
    np.testing.assert_allclose(p[0, 3], [0, 0, 3])
    np.testing.assert_allclose(p[1, 2], [1, 0, 2])
    box = SliceSpec("b", "box", ((1, 1, 1), (2, 1, 1), (1, 3, 1), (1, 1, 5)), (2, 3, 5),
                    ("density",), 1.0)
    p = slices.probe_points(box)
    assert p.shape == (2, 3, 5, 3)
    np.testing.assert_allclose(p[1, 2, 4], [2, 3, 5])
    np.testing.assert_allclose(p[0, 1, 2], [1, 2, 3])
    one = SliceSpec("o", "plane", ((0, 0, 0), (1, 0, 0), (0, 1, 0)), (1, 3), ("density",), 1.0)
    np.testing.assert_allclose(slices.probe_points(one)[0, :, 1], [0, 0.5, 1])


def test_sampled_arrays_follow_probe_order(cube_sim):
    """Against the analytic field velocity = x (position): the value at box probe (i, j, k)
    is (to the interpolation error) the position of that probe, so arrays come back in probe
    order."""
    x = cube_sim.read_state()["position"]
    cube_sim.write_state({"velocity": x.copy(), "density": np.full(cube_sim.n, 1000.0)})
    spec = SliceSpec("b", "box", ((-0.05, -0.04, -0.03), (0.05, -0.04, -0.03),
                                  (-0.05, 0.04, -0.03), (-0.05, -0.04, 0.03)), (4, 3, 2),
                     ("velocity", "velocity_y"), 1.0)
    points = slices.probe_points(spec)
    got = slices.Sampler(cube_sim, points).sample(cube_sim, spec.fields)
    assert got["velocity"].shape == (4, 3, 2, 3) and got["velocity_y"].shape == (4, 3, 2)
    # Shepard reproduces a linear field to O(h^2) off the lattice's symmetry points: 1e-3 dx
    # here, far below the 0.02 m between neighbouring probes
    np.testing.assert_allclose(got["velocity"], points, atol=0.01 * DX)
    np.testing.assert_allclose(got["velocity_y"], points[..., 1], atol=0.01 * DX)


def _brute_force(state, points, table_temperature):
    """Shepard sum over every particle (NumPy), for fields read from read_state()."""
    x, h = state["position"], state["smoothing_length"]
    r = np.linalg.norm(points[:, None, :] - x[None, :, :], axis=2)
    w = state["mass"] / state["density"] * kernel_value_np(r, h[None, :])
    total = w.sum(axis=1)
    s = state["deviatoric_stress"]
    per_particle = {
        "density": state["density"], "pressure": state["pressure"],
        "velocity_z": state["velocity"][:, 2],
        "velocity_magnitude": np.linalg.norm(state["velocity"], axis=1),
        "stress_zz": s[:, 2] - state["pressure"], "stress_xy": s[:, 3],
        "von_mises_stress": np.sqrt(1.5 * (np.sum(s[:, :3] ** 2, axis=1)
                                           + 2 * np.sum(s[:, 3:] ** 2, axis=1))),
        "internal_energy": state["internal_energy"], "temperature": table_temperature,
        "body": state["body"].astype(float)}
    with np.errstate(invalid="ignore", divide="ignore"):
        return {name: (w @ f) / total for name, f in per_particle.items()}


def test_matches_brute_force_sum_after_steps():
    """Shepard consistency: after steps of a head-on collision (particles have moved since the
    grid was binned mid-step), the grid-based kernel equals the brute-force sum over all
    particles, at probes spread through and around both blocks."""
    sim = Simulation(colliding_blocks(speed=400.0))
    for _ in range(6):
        sim.step()
    state = sim.read_state()
    points = np.random.default_rng(3).uniform([-0.06, -0.06, -0.09], [0.06, 0.06, 0.09], (500, 3))
    expected = _brute_force(state, points, state["temperature"])
    got = slices.interpolate(sim, points, list(expected))
    for name, value in expected.items():
        np.testing.assert_allclose(got[name], value, rtol=1e-9, atol=1e-9 * np.nanmax(np.abs(value)),
                                   err_msg=name)
    assert np.isnan(got["density"]).sum() == np.isnan(expected["density"]).sum() > 0


def test_symmetry_images_give_the_full_body():
    """Against the full model: a half cube with a symmetry plane at x = 0 (velocity (x, y, 0),
    stress_xy = x) sampled across the plane equals the full cube at every probe, including on
    the removed side; velocity_x and stress_xy vanish on the plane."""
    m = elastic_material()
    full = box_lattice([0, 0, 0], [0.12] * 3, DX)
    half = full[full[:, 0] > 0]
    results = []
    for positions, boundaries in ((full, []), (half, [Boundary("symmetry", (0, 0, 0), (1, 0, 0))])):
        sim = Simulation(scene([Body("b", m.name, positions, DX)], [m], boundaries))
        x = sim.read_state()["position"]
        stress = np.zeros((sim.n, 6))
        stress[:, 3] = 1.0e6 * x[:, 0]
        sim.write_state({"velocity": np.stack([x[:, 0], x[:, 1], np.zeros(sim.n)], axis=1),
                         "deviatoric_stress": stress})
        line = np.stack([np.linspace(-0.08, 0.08, 33), np.full(33, 0.01), np.full(33, -0.02)], 1)
        results.append(slices.interpolate(sim, line, ["velocity", "stress_xy", "density"]))
    for name in ("velocity", "stress_xy", "density"):
        scale = np.nanmax(np.abs(results[0][name]))  # sums in another order: round-off of it
        np.testing.assert_allclose(results[1][name], results[0][name], rtol=1e-10,
                                   atol=1e-12 * scale, err_msg=name)
    middle = 16  # x = 0
    assert abs(results[1]["velocity"][middle, 0]) < 1e-12
    assert abs(results[1]["stress_xy"][middle]) < 1e-12 * 1e6


def _task(sim, tmp_path, spec):
    return slices.SliceTask(spec, sim, tmp_path, "test")


def test_too_dense_slice_warns_once_and_is_stored(cube_sim, tmp_path):
    """Against the rule spacing < h/20 -> warning (not an error), raised once at set-up (the
    command line prints it as `warning: ...`, none with --quiet: test_cli.py) and kept in the
    file's `warnings` attribute; an ordinary slice gives none."""
    dense = SliceSpec("dense", "line", ((0, 0, 0), (0.01, 0, 0)), (1000,), ("density",), 1e-6)
    with pytest.warns(UserWarning, match=r"slice 'dense'.*h/20") as raised:
        task = _task(cube_sim, tmp_path, dense)
        task.write(cube_sim)
        task.write(cube_sim)
    assert sum("slice 'dense'" in str(w.message) for w in raised) == 1
    assert len(task.warnings) == 1 and "dense" in task.warnings[0] and "h/20" in task.warnings[0]
    with h5py.File(task.path) as f:
        assert "h/20" in f.attrs["warnings"]
    sparse = SliceSpec("ok", "line", ((0, 0, 0), (0.1, 0, 0)), (50,), ("density",), 1e-6)
    assert _task(cube_sim, tmp_path, sparse).warnings == []


RUN_SCENE = """<scene name="tiny">
  <solver scheme="hybrid" end_time="0.4 us" precision="f64"/>
""" + TINY_IMPACT + """  <output dir="out/tiny" every="0.2 us">
    <slice name="axis" type="line" points="0 0 10 mm; 0 0 -10 mm" resolution="41"
           fields="density pressure velocity_z failed" every="0.1 us"/>
    <slice name="section" type="plane" points="-4 0 -5 mm; 4 0 -5 mm; -4 0 5 mm"
           resolution="17 21" fields="velocity von_mises_stress body"/>
    <slice name="block" type="box" points="-2 -2 -4 mm; 2 -2 -4 mm; -2 2 -4 mm; -2 -2 0"
           resolution="3 4 5" fields="temperature process"/>
  </output>
</scene>
"""


@pytest.fixture(scope="module")
def run_output(tmp_path_factory):
    """A short run through runner.run (the CLI's path) with a line, a plane and a box slice."""
    from taichi_sph.scene.reader import load_scene_string
    out = tmp_path_factory.mktemp("run")
    scene_description = load_scene_string(RUN_SCENE, "tiny.xml")
    assert runner.run(scene_description, out, quiet=True) == 0
    return out


def test_run_writes_slice_files(run_output):
    """Against the documented layout (docs/outputs.md): datasets, shapes, dtypes, attributes
    and the time series written at t = 0 and on each slice's schedule."""
    folder = run_output / "slices"
    assert sorted(p.name for p in folder.iterdir()) == ["axis.h5", "block.h5", "section.h5"]
    with h5py.File(folder / "axis.h5") as f:
        assert set(f) == {"points", "time", "step", "density", "pressure", "velocity_z", "failed"}
        np.testing.assert_allclose(f["time"][...], [0, 1e-7, 2e-7, 3e-7, 4e-7], rtol=1e-9, atol=1e-15)
        assert np.all(np.diff(f["step"][...]) > 0) and f["step"][0] == 0
        assert f["points"].shape == (41, 3) and f["density"].shape == (5, 41)
        assert f["density"].dtype == np.float64
        assert f.attrs["type"] == "line" and f.attrs["scene"] == "tiny" and f.attrs["name"] == "axis"
        assert list(f.attrs["resolution"]) == [41]
        assert list(f.attrs["fields"]) == ["density", "pressure", "velocity_z", "failed"]
        assert list(f.attrs["units"]) == ["kg/m3", "Pa", "m/s", ""]
        assert f["density"].attrs["units"] == "kg/m3" and f["time"].attrs["units"] == "s"
        np.testing.assert_allclose(f.attrs["corners"], [[0, 0, 0.01], [0, 0, -0.01]])
        density = f["density"][...]
        velocity = f["velocity_z"][...]
    inside = ~np.isnan(density[0])
    assert inside.any() and (~inside).any()
    np.testing.assert_allclose(density[0][inside], 7850.0, rtol=1e-12)  # t = 0: rest density
    assert np.nanmin(velocity[0]) < -400 and np.nanmax(velocity[0]) > -1e-9
    with h5py.File(folder / "section.h5") as f:
        assert f["points"].shape == (17, 21, 3)
        assert f["velocity"].shape == (3, 17, 21, 3) and f["body"].shape == (3, 17, 21)
        assert f["velocity"].attrs["components"] == "x y z"
        np.testing.assert_allclose(f["time"][...], [0, 2e-7, 4e-7], rtol=1e-9, atol=1e-15)
        body = f["body"][0]
    assert set(np.unique(body[np.isfinite(body)])) >= {0.0, 1.0}
    data = output.read_slice(folder / "block.h5")
    assert data["points"].shape == (3, 4, 5, 3) and data["temperature"].shape == (3, 3, 4, 5)
    assert data["attrs"]["type"] == "box" and data["attrs"]["units"] == ["K", ""]
    assert np.all(data["process"][np.isfinite(data["process"])] == 0)


def _fake_samples(task, sim, times):
    for step, time in enumerate(times):
        sim.time, sim.step_count = time, step
        task.write(sim)


def test_resume_drops_samples_after_the_checkpoint(cube_sim, tmp_path):
    """Against the contract of OutputTask.resume: a fresh task resumed at t keeps the samples
    at t and before, appends after them; a repeated time replaces its sample; resuming without
    a file (or with a file of another slice) starts a new file at the next write."""
    spec = SliceSpec("axis", "line", ((0, 0, -0.05), (0, 0, 0.05)), (11,), ("density", "velocity"),
                     1e-6)
    time, step = cube_sim.time, cube_sim.step_count
    try:
        first = _task(cube_sim, tmp_path, spec)
        _fake_samples(first, cube_sim, [0.0, 1e-6, 2e-6, 3e-6])
        resumed = _task(cube_sim, tmp_path, spec)
        resumed.resume(1e-6 * (1 + 1e-13))
        data = output.read_slice(resumed.path)
        np.testing.assert_allclose(data["time"], [0.0, 1e-6])
        assert data["velocity"].shape == (2, 11, 3)
        cube_sim.time, cube_sim.step_count = 1e-6, 1  # the checkpoint's own time again
        resumed.write(cube_sim)
        cube_sim.time, cube_sim.step_count = 2.5e-6, 7
        resumed.write(cube_sim)
        data = output.read_slice(resumed.path)
        np.testing.assert_allclose(data["time"], [0.0, 1e-6, 2.5e-6])
        assert list(data["step"]) == [0, 1, 7] and data["density"].shape == (3, 11)

        other = SliceSpec("axis", "line", ((0, 0, -0.05), (0, 0, 0.05)), (7,), ("density",), 1e-6)
        changed = _task(cube_sim, tmp_path, other)
        changed.resume(1e-6)
        assert output.read_slice(changed.path)["density"].shape == (3, 11)  # untouched so far
        cube_sim.time = 2e-6
        changed.write(cube_sim)
        data = output.read_slice(changed.path)
        assert data["density"].shape == (1, 7) and list(data["time"]) == [2e-6]

        missing = SliceSpec("none", "line", ((0, 0, 0), (0, 0, 0.01)), (3,), ("density",), 1e-6)
        task = _task(cube_sim, tmp_path, missing)
        task.resume(1e-6)
        assert not task.path.exists()
        task.write(cube_sim)
        assert output.read_slice(task.path)["time"].shape == (1,)
    finally:
        cube_sim.time, cube_sim.step_count = time, step


def test_failed_write_leaves_previous_file(cube_sim, tmp_path, monkeypatch):
    """Atomicity: a write that dies midway (an exception standing in for a kill) leaves the
    previous complete file readable and no temporary file behind."""
    spec = SliceSpec("axis", "line", ((0, 0, -0.05), (0, 0, 0.05)), (11,), ("density",), 1e-6)
    task = _task(cube_sim, tmp_path, spec)
    task.write(cube_sim)
    before = task.path.read_bytes()

    def dying(f, fields, index, sample, time, step):
        f["time"].resize(index + 1, axis=0)
        raise KeyboardInterrupt

    monkeypatch.setattr(output, "_put_sample", dying)
    with pytest.raises(KeyboardInterrupt):
        task.write(cube_sim)
    assert task.path.read_bytes() == before
    assert sorted(p.name for p in task.path.parent.iterdir()) == ["axis.h5"]
    assert output.read_slice(task.path)["time"].shape == (1,)


def _tool(name, *args):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, str(ROOT / "tools" / name), *map(str, args)],
                          capture_output=True, text=True, timeout=120, env=env)


def test_line_slice_tool_writes_pngs(run_output, tmp_path):
    """The tool runs headless on a run's output and writes profile and x-t PNG files."""
    assert _tool("plot_line_slice.py", "--help").returncode == 0
    result = _tool("plot_line_slice.py", run_output, "axis", "--field", "velocity_z",
                   "--times", "0", "0.2us", "--dest", tmp_path)
    assert result.returncode == 0, result.stderr
    for name in ("axis_velocity_z_profiles.png", "axis_velocity_z_xt.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = _tool("plot_line_slice.py", run_output, "axis", "--field", "temperature")
    assert bad.returncode == 2 and "not in this slice" in bad.stderr


def test_plane_slice_tool_writes_pngs(run_output, tmp_path):
    """The tool writes one heat map PNG per chosen time, also for a box slice's layer and for
    a velocity component taken from the stored vector."""
    assert _tool("plot_plane_slice.py", "--help").returncode == 0
    result = _tool("plot_plane_slice.py", run_output, "section", "--field", "velocity_z",
                   "--dest", tmp_path)
    assert result.returncode == 0, result.stderr
    assert len(list(tmp_path.glob("section_velocity_z_*.png"))) == 3
    result = _tool("plot_plane_slice.py", run_output, "block", "--field", "temperature",
                   "--times", "0.4us", "--dest", tmp_path)
    assert result.returncode == 0, result.stderr
    assert len(list(tmp_path.glob("block_layer2_temperature_*.png"))) == 1
