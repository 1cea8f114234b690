"""ParaView export (XDMF and VTU + PVD) read back with meshio, and tools/plot_histories.py on a
small output."""
import os
import subprocess
import sys
from pathlib import Path

import h5py
import meshio
import numpy as np
import pytest

from taichi_sph.output import export
from taichi_sph import cli
from taichi_sph.runs import runner
from taichi_sph.output.files import PARTICLE_FIELDS
from taichi_sph.scene.reader import load_scene_string

SCENE = """<scene name="exported">
  <solver scheme="hybrid" end_time="0.3 us" precision="f32"/>
  <material name="steel" density="7850 kg/m3" eos="murnaghan" bulk_modulus="160 GPa"
            murnaghan_n="4" shear_modulus="80 GPa" strength="von-mises" yield_stress="1 GPa"/>
  <body name="plate" material="steel" dx="1 mm" role="target">
    <box center="0 0 -2 mm" size="6 6 4 mm"/>
  </body>
  <body name="fragment" material="steel" dx="1 mm" velocity="0 0 -800 m/s" role="projectile">
    <box center="0 0 2.01 mm" size="4 4 4 mm"/>
  </body>
  <output dir="out" every="0.1 us"><particles every="0.1 us"/></output>
</scene>
"""
TOOLS = Path(__file__).resolve().parent.parent / "tools"


@pytest.fixture(scope="module")
def run_output(tmp_path_factory):
    out = tmp_path_factory.mktemp("exported")
    assert runner.run(load_scene_string(SCENE), out, quiet=True) == 0
    return out


def _dumps(out):
    result = []
    for path in sorted((out / "particles").glob("particles_*.h5")):
        with h5py.File(path) as f:
            result.append((float(f.attrs["time"]), {name: f[name][...] for name in PARTICLE_FIELDS}))
    return result


def test_xdmf_reads_back_with_every_field_and_time(run_output, tmp_path):
    assert cli.main(["export", str(run_output), "--format", "xdmf", "--out", str(tmp_path),
                     "--quiet"]) == 0
    dumps = _dumps(run_output)
    assert len(dumps) == 4
    with meshio.xdmf.TimeSeriesReader(tmp_path / "particles.xdmf") as reader:
        points, cells = reader.read_points_cells()
        assert cells[0].type == "vertex" and len(cells[0].data) == len(points)
        assert np.array_equal(points, dumps[0][1]["position"])
        assert reader.num_steps == len(dumps)
        for k, (time, fields) in enumerate(dumps):
            t, point_data, _ = reader.read_data(k)
            assert t == time
            assert set(point_data) == set(PARTICLE_FIELDS)
            for name in PARTICLE_FIELDS:
                assert np.array_equal(point_data[name], fields[name]), name
    assert point_data["deviatoric_stress"].shape[1] == 6 and point_data["velocity"].shape[1] == 3
    # every time has its own geometry (the particles move)
    with h5py.File(tmp_path / "particles.h5") as f:
        geometries = [f[name][...] for name in f if f[name].shape == points.shape
                      and f[name].dtype == points.dtype]
    assert any(np.array_equal(g, dumps[-1][1]["position"]) for g in geometries)
    assert (tmp_path / "bodies.txt").read_text() == "0 plate\n1 fragment\n"


def test_vtu_and_pvd_read_back_with_every_field_and_time(run_output):
    main = export.export(run_output, "vtu")
    assert main == run_output / "paraview" / "particles.pvd"
    dumps = _dumps(run_output)
    series = export.read_pvd(main)
    assert [t for t, _ in series] == [t for t, _ in dumps]
    for (time, fields), (_, path) in zip(dumps, series):
        mesh = meshio.read(path)
        assert np.array_equal(mesh.points, fields["position"])
        assert mesh.cells[0].type == "vertex"
        for name in PARTICLE_FIELDS:
            assert np.array_equal(mesh.point_data[name], fields[name]), name


def test_export_without_dumps_is_an_input_error(tmp_path, capsys):
    assert cli.main(["export", str(tmp_path)]) == 2
    assert "no particle dumps" in capsys.readouterr().err


def test_plot_histories(run_output, tmp_path):
    script = str(TOOLS / "plot_histories.py")
    env = dict(os.environ, MPLBACKEND="Agg")
    result = subprocess.run([sys.executable, script, "--help"], capture_output=True, text=True,
                            env=env, timeout=120)
    assert result.returncode == 0 and "usage" in result.stdout
    result = subprocess.run([sys.executable, script, str(run_output), "--dest", str(tmp_path)],
                            capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 0, result.stderr
    for name in ("energy", "momentum", "com_velocity", "max_pressure"):
        png = tmp_path / f"histories_{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = np.genfromtxt(tmp_path / "histories.csv", delimiter=",", names=True)
    assert len(table) == 4 and table["time"][0] == 0.0
    # the fragment's centre-of-mass velocity starts at -800 m/s
    header = (tmp_path / "histories.csv").read_text().splitlines()[0].split(",")
    column = header.index("com_velocity_z:fragment")
    assert abs(np.loadtxt(tmp_path / "histories.csv", delimiter=",", skiprows=1)[0, column] + 800) < 1e-3
    result = subprocess.run([sys.executable, script, str(tmp_path / "nothing")],
                            capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 2 and "no particle dumps" in result.stderr
