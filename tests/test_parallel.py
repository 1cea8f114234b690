"""Domain decomposition (decomposition.py) and decomposed runs over MPI (parallel/distributed.py).

The decomposition and halo criteria are checked here against brute force; the runs are checked
under `mpirun -n 2` (tests/mpi/check_parallel.py, and the CLI end to end): a 2-process run is
bitwise equal to a single-process one (f32 and f64), which is what the exchange is built to
give (parallel/distributed.py's docstring says why), so the comparison of the particle state has no
tolerance. Slices are sums over the particles that each process forms over its own, so they
agree to the round-off of a reordered sum (the tolerance is argued where it is used)."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from taichi_sph.parallel import decomposition

from conftest import (MATPLOTLIB_MISSING, TINY_IMPACT, box_lattice, importable,
                      needs_tool, tool_missing, vulkan_available)

ROOT = Path(__file__).resolve().parents[1]


def _mpi_available() -> bool:
    if shutil.which("mpirun") is None:
        return False
    try:
        import mpi4py  # noqa: F401
    except ImportError:
        return False
    return True


MPI_MISSING = ("mpirun / mpi4py not installed (apt-get install mpich libmpich-dev; "
               "pip install --no-binary mpi4py mpi4py)")
needs_mpi = needs_tool(_mpi_available(), MPI_MISSING)  # a failure in CI (conftest.tool_missing)


def _mpirun(processes, *args, timeout=300):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(["mpirun", "-n", str(processes), sys.executable, *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT, env=env)


@pytest.mark.parametrize("processes", [2, 3, 5, 8])
def test_bisection_owns_every_particle_exactly_once(processes):
    rng = np.random.default_rng(processes)
    points = np.concatenate([box_lattice([0, 0, 0], [1.0, 0.6, 0.3], 0.02),
                             rng.normal(size=(500, 3))])
    parts = decomposition.bisect(points, processes)
    owner = parts.owner(points)
    counts = np.bincount(owner, minlength=processes)
    assert counts.sum() == len(points) and np.all(counts > 0)
    inside = [np.all((points >= b[:3]) & (points < b[3:]), axis=1) for b in parts.boxes]
    assert np.array_equal(np.sum(inside, axis=0), np.ones(len(points)))  # boxes do not overlap
    # RCB splits counts in proportion; lattice planes make it uneven by at most a plane or so
    assert decomposition.imbalance(counts) < 1.25


def test_halo_of_a_box_holds_every_neighbour_of_its_particles():
    """Brute force: every pair within the support 2h whose first particle lies in box p has its
    second particle in p or within the halo width of p."""
    rng = np.random.default_rng(7)
    points = rng.uniform(-1, 1, size=(1500, 3)) * [1.0, 0.5, 0.25]
    support = 0.15
    parts = decomposition.bisect(points, 4)
    owner = parts.owner(points)
    distance = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    for p, box in enumerate(parts.boxes):
        near = decomposition.distance_to_box(points, box) < support
        needed = np.any(distance[owner == p] < support, axis=0)
        assert np.all(near[needed])
        halo_senders = {int(q) for q in owner[near & (owner != p)]}
        assert halo_senders <= set(parts.neighbours(p, support))


def test_owner_refuses_a_point_without_coordinates():
    parts = decomposition.bisect(np.random.default_rng(1).normal(size=(50, 3)), 2)
    with pytest.raises(ValueError):
        parts.owner([[np.nan, 0.0, 0.0]])


@needs_mpi
@pytest.mark.parametrize("precision, mode", [("f64", "constant"), ("f32", "constant"),
                                              ("f64", "adaptive"), ("f64", "nonlocal"),
                                              ("f64", "interval"),
                                              ("f64", "corrected")])
def test_two_processes_step_bitwise_like_one(precision, mode):
    result = _mpirun(2, ROOT / "tests" / "mpi" / "check_parallel.py", precision, mode)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "parallel checks passed" in result.stdout


VULKAN = vulkan_available()


@pytest.fixture(scope="module")
def one_and_two(tmp_path_factory):
    """The same scene run in one process and under mpirun -n 2 (the main view drawn by the splat
    renderer, the cut by GGUI where Vulkan is)."""
    if not _mpi_available():  # as needs_mpi
        tool_missing(MPI_MISSING)
    tmp_path = tmp_path_factory.mktemp("one_and_two")
    frames = f"""    <frames field="velocity_z" every="1 us" width="240" height="180"/>
    <frames name="cut" field="pressure" every="1 us" width="240" height="180" section="0 1 0"
            renderer="{'ggui' if VULKAN else 'splat'}"/>
"""
    xml = tmp_path / "tiny.xml"
    xml.write_text(f"""<scene name="tiny">
  <solver scheme="hybrid" end_time="3 us" precision="f64"/>
{TINY_IMPACT}  <output every="1 us"><particles every="1 us"/>
    <slice name="axis" type="line" points="0 0 6 mm; 0 0 -6 mm" resolution="25"
           fields="density velocity_z process" every="1 us"/>
    <slice name="plane" type="plane" points="-5 0 -5 mm; 5 0 -5 mm; -5 0 5 mm"
           resolution="21 21" fields="density velocity_z von_mises_stress" every="1 us"/>
{frames}  </output>
</scene>""")
    single = subprocess.run([sys.executable, "-m", "taichi_sph", str(xml), "--out",
                             str(tmp_path / "one"), "--quiet"], capture_output=True, text=True,
                            cwd=ROOT, timeout=600)
    assert single.returncode == 0, single.stderr
    double = _mpirun(2, "-m", "taichi_sph", xml, "--out", tmp_path / "two", "--quiet")
    assert double.returncode == 0, double.stdout + double.stderr
    return tmp_path


@needs_mpi
def test_cli_run_on_two_processes_writes_the_single_process_outputs(one_and_two):
    tmp_path = one_and_two
    one = sorted((tmp_path / "one" / "particles").glob("*.h5"))
    two = sorted((tmp_path / "two" / "particles").glob("*.h5"))
    assert [p.name for p in one] == [p.name for p in two] and len(one) >= 4
    with h5py.File(one[-1]) as a, h5py.File(two[-1]) as b:
        for name in a:
            if name != "process":
                assert np.array_equal(a[name][()], b[name][()]), name
        assert set(np.unique(b["process"][()])) == {0, 1}
        merged_ids = b["id"][()]
    own = []
    for rank in (0, 1):
        dumps = sorted((tmp_path / "two" / f"process_{rank}" / "particles").glob("*.h5"))
        assert [p.name for p in dumps] == [p.name for p in two]
        with h5py.File(dumps[-1]) as f:
            assert np.all(f["process"][()] == rank)
            own.append(f["id"][()])
    assert np.array_equal(np.sort(np.concatenate(own)), np.sort(merged_ids))
    summary_one = json.loads((tmp_path / "one" / "summary.json").read_text())
    summary_two = json.loads((tmp_path / "two" / "summary.json").read_text())
    assert summary_two["steps"] == summary_one["steps"]
    assert summary_two["particles"] == summary_one["particles"]
    assert summary_two["parallel"]["processes"] == 2
    assert sum(summary_two["parallel"]["owned_particles"]) == summary_one["particles"]
    # the analysis reads the same (gathered) arrays: the same numbers
    assert "perforation" in summary_one and summary_two["perforation"] == summary_one["perforation"]
    for name, body in summary_one["bodies"].items():  # float64 sums in another order
        other = summary_two["bodies"][name]
        assert other["mass"] == pytest.approx(body["mass"], rel=1e-12)
        assert other["velocity"] == pytest.approx(body["velocity"], rel=1e-9, abs=1e-9)
        assert other["failed_fraction"] == body["failed_fraction"]
    with h5py.File(tmp_path / "two" / "slices" / "axis.h5") as b:
        process = b["process"][()]
        assert np.nanmax(process) > 0 and np.nanmin(process) < 1  # both owners on the axis
    # each process sums the kernel sums over its own particles, process 0 adds them: the same
    # terms in another order, so f64 round-off of a reordered sum (a probe has at most a few
    # hundred terms: relative error <= ~1e-13 of the sum of their magnitudes; measured: <= 2e-15
    # relative to the field's largest value), and NaN at the same probes
    for name, fields in (("axis", ("density", "velocity_z")),
                         ("plane", ("density", "velocity_z", "von_mises_stress"))):
        with h5py.File(tmp_path / "one" / "slices" / f"{name}.h5") as a, \
                h5py.File(tmp_path / "two" / "slices" / f"{name}.h5") as b:
            for field in fields:
                one, two = a[field][()], b[field][()]
                assert one.shape == two.shape and len(one) == 4, (name, field)
                assert np.array_equal(np.isnan(one), np.isnan(two)), (name, field)
                scale = np.nanmax(np.abs(one))
                assert np.allclose(one, two, rtol=1e-12, atol=1e-12 * scale, equal_nan=True), \
                    (name, field)


@needs_mpi
@needs_tool(importable("matplotlib"), MATPLOTLIB_MISSING)
def test_frames_of_two_processes_are_the_single_process_pictures(one_and_two):
    """Each process marks its own visible particles, process 0 draws them all: the same
    particles with the same values and range, so the same pixels (draw order does not matter
    for opaque spheres that do not coincide)."""
    from taichi_sph.output import render
    import matplotlib.image as image
    one = sorted((one_and_two / "one" / "frames").rglob("*.png"))
    two = sorted((one_and_two / "two" / "frames").rglob("*.png"))
    assert len(one) == 8 and [p.relative_to(one_and_two / "one") for p in one] == \
        [p.relative_to(one_and_two / "two") for p in two]
    for a, b in zip(one, two):
        assert render.read_png_text(a)["range"] == render.read_png_text(b)["range"], a.name
        assert np.array_equal(image.imread(a), image.imread(b)), a


def test_generator_writes_one_metadata_and_particle_file_per_process(tmp_path):
    from taichi_sph.parallel import process_output as parallel_output
    xml = tmp_path / "tiny.xml"
    xml.write_text(f'<scene name="tiny"><solver end_time="1 us"/>{TINY_IMPACT}</scene>')
    result = subprocess.run([sys.executable, "-m", "taichi_sph", "generate", str(xml), "--out",
                             str(tmp_path / "case"), "--processes", "3"], capture_output=True,
                            text=True, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    files = parallel_output.read_process_files(tmp_path / "case")
    assert sorted(files) == [0, 1, 2]
    ids = np.concatenate([arrays["id"] for _, arrays in files.values()])
    assert np.array_equal(np.sort(ids), np.arange(320))
    for rank, (meta, arrays) in files.items():
        assert meta["process"] == rank and meta["processes"] == 3
        assert meta["particles"] == len(arrays["id"]) == sum(meta["bodies"].values())
        low = [-np.inf if v is None else v for v in meta["box"]["low"]]
        high = [np.inf if v is None else v for v in meta["box"]["high"]]
        assert np.all((arrays["position"] >= low) & (arrays["position"] < high))
    bad = subprocess.run([sys.executable, "-m", "taichi_sph", "generate", str(xml), "--out",
                          str(tmp_path / "bad"), "--processes", "0"], capture_output=True,
                         text=True, cwd=ROOT)
    assert bad.returncode == 2 and "--processes" in bad.stderr and "Traceback" not in bad.stderr


@needs_mpi
def test_a_decomposed_run_resumes_on_two_processes_or_on_one(tmp_path):
    """Stopped at --max-steps (a checkpoint of every particle), resumed under mpirun -n 2 and,
    from a copy, in a single process: both end bitwise equal to an uninterrupted run, the
    2-process one writing a wall-clock checkpoint after every step (--checkpoint-wall). With
    nonlocal damage (l = 3 mm > 2h = 2.6 mm, theory.md §4.2), which accumulates."""
    xml = tmp_path / "tiny.xml"
    nonlocal_impact = TINY_IMPACT.replace(
        'yield_stress="1 GPa"/>', 'yield_stress="1 GPa" failure_strain="0.05"\n'
        '            failure_length="3 mm"/>')
    assert nonlocal_impact != TINY_IMPACT
    xml.write_text(f"""<scene name="tiny">
  <solver scheme="hybrid" end_time="3 us" precision="f64"/>
{nonlocal_impact}  <output><particles every="1 us"/></output>
</scene>""")
    run = [sys.executable, "-m", "taichi_sph"]
    whole = subprocess.run(run + [str(xml), "--out", str(tmp_path / "whole"), "--quiet"],
                           capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert whole.returncode == 0, whole.stderr
    first = _mpirun(2, "-m", "taichi_sph", xml, "--out", tmp_path / "two", "--quiet",
                    "--max-steps", "17")
    assert first.returncode == 0, first.stdout + first.stderr
    assert (tmp_path / "two" / "checkpoint" / "manifest.json").is_file()
    shutil.copytree(tmp_path / "two", tmp_path / "one")
    # resumed with a wall-clock checkpoint after every step (collective): bitwise neutral too
    again = _mpirun(2, "-m", "taichi_sph", "resume", tmp_path / "two", "--quiet",
                    "--checkpoint-wall", "1 ns")
    assert again.returncode == 0, again.stdout + again.stderr
    steps = json.loads((tmp_path / "whole" / "summary.json").read_text())["steps"]
    manifest = json.loads((tmp_path / "two" / "checkpoint" / "manifest.json").read_text())
    assert manifest["sequence"] == 1 + steps - 17   # the first part's, then one per step
    single = subprocess.run(run + ["resume", str(tmp_path / "one"), "--quiet"],
                            capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert single.returncode == 0, single.stderr
    reference = sorted((tmp_path / "whole" / "particles").glob("*.h5"))[-1]
    for folder in ("two", "one"):
        final = tmp_path / folder / "particles" / reference.name
        with h5py.File(reference) as a, h5py.File(final) as b:
            assert a["damage"][()].max() > 0.0   # the average ran
            for name in a:
                if name != "process":
                    assert np.array_equal(a[name][()], b[name][()]), (folder, name)
        summary = json.loads((tmp_path / folder / "summary.json").read_text())
        assert summary["exit"] == "done" and summary["steps"] == json.loads(
            (tmp_path / "whole" / "summary.json").read_text())["steps"]


@needs_mpi
def test_a_numerical_failure_stops_every_process_and_keeps_the_outputs(tmp_path):
    """A time-step collapse (made certain by a ratio of 0.999: any shrinking counts) found by
    the processes together: exit code 3 everywhere, summary.json says where and when."""
    xml = tmp_path / "tiny.xml"
    xml.write_text(f"""<scene name="tiny">
  <solver scheme="hybrid" end_time="3 us" precision="f64" dt_collapse_ratio="0.999"/>
{TINY_IMPACT}  <output><particles every="1 us"/></output>
</scene>""")
    result = _mpirun(2, "-m", "taichi_sph", xml, "--out", tmp_path / "out", "--quiet")
    assert result.returncode == 3, result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["exit"] == "numerical-failure"
    assert "time step collapsed" in summary["message"] and "process" in summary["message"]
    assert "particle" in summary["message"] and "t = " in summary["message"]
    assert (tmp_path / "out" / "particles" / "particles_000000.h5").is_file()
