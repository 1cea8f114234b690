"""A run's size before its particles exist: the particle count estimated from the
geometry, the memory it needs, the refusal (exit 2, before any lattice) when the machine has
less or the count is past Taichi's int32 indices, and --allow-large."""
import math
import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from taichi_sph.solver import footprint
from taichi_sph.scene import geometry
from taichi_sph.scene import shapes
from taichi_sph import cli
from taichi_sph.runs import runner
from taichi_sph.errors import InputError
from taichi_sph.scene.reader import load_scene

from conftest import TINY_IMPACT, colliding_blocks

ROOT = Path(__file__).resolve().parents[1]
SCENES = sorted((ROOT / "scenes").glob("*.xml"))
TINY = ('<scene name="tiny">\n  <solver end_time="0.2 us" precision="f64"/>\n' + TINY_IMPACT
        + '  <output every="0.2 us"/>\n</scene>\n')
MIB = float(1 << 20)


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.xml"
    path.write_text(TINY)
    return path


@pytest.fixture
def little_memory(monkeypatch):
    """A machine with 1 MiB of host memory available (smaller than any run)."""
    monkeypatch.setattr(footprint, "available_host_bytes", lambda: MIB)


def _refused_quickly(*args):
    """Run `python -m taichi_sph ARGS` under a 2 GiB address-space cap (a lattice of billions
    of points fails at once instead of filling the machine); -> (exit code, stderr, wall
    seconds, peak RSS bytes of that process alone)."""
    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))
    with open(os.devnull, "w") as sink, \
            open(Path(os.environ.get("TMPDIR", "/tmp")) / f"footprint_{os.getpid()}.err",
                 "w+") as err:
        start = time.perf_counter()
        child = subprocess.Popen([sys.executable, "-m", "taichi_sph", *map(str, args)],
                                 stdout=sink, stderr=err, cwd=ROOT, preexec_fn=cap)
        deadline = start + 120
        while True:
            pid, status, usage = os.wait4(child.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                child.kill()
                pid, status, usage = os.wait4(child.pid, 0)
                break
            time.sleep(0.05)
        wall = time.perf_counter() - start
        err.seek(0)
        text = err.read()
    os.unlink(err.name)
    return os.waitstatus_to_exitcode(status), text, wall, usage.ru_maxrss * 1024


@pytest.mark.parametrize("command", [(), ("generate",), ("preview",)],
                         ids=["main", "generate", "preview"])
def test_a_hundredth_of_a_millimetre_is_refused_before_any_particle(command, tmp_path):
    code, stderr, wall, peak = _refused_quickly(*command, "scenes/cube.xml", "--dx", "0.01 mm",
                                                "--out", tmp_path / "out")
    assert code == 2, stderr
    assert "Traceback" not in stderr
    assert "scenes/cube.xml at dx = 0.01 mm: about 2.5e9 particles" in stderr
    assert "more than a run can index" in stderr
    need = re.search(r"needs ~([\d.]+) GiB host", stderr)
    if footprint.available_host_bytes() < 50 * footprint.GIB:
        assert need and float(need.group(1)) > 56, stderr   # the positions alone: 24 B each
        assert "--allow-large" in stderr
    assert wall < 60, wall             # a few seconds (Python + Taichi import) when refused
    assert peak < 1 << 30, peak        # ~0.2 GB; the lattice alone would be 60 GB
    assert not (tmp_path / "out").exists()


def test_allow_large_does_not_pass_the_index_limit(tmp_path):
    code, stderr, _, peak = _refused_quickly("scenes/cube.xml", "--dx", "0.01 mm", "--allow-large",
                                             "--out", tmp_path / "out")
    assert code == 2, stderr
    assert "more than a run can index" in stderr and "Traceback" not in stderr
    assert peak < 1 << 30


def _coarse_dx(path) -> float:
    """A spacing at which the scene has about 30 000 particles (at most its own dx's count)."""
    scene = load_scene(path, generate=False)
    estimated = sum(footprint.estimate_particles(scene).values())
    return max(b.dx for b in scene.bodies) * max(1.0, (estimated / 30_000) ** (1 / 3))


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_estimate_is_near_the_generated_count_of_every_bundled_scene(path):
    dx = _coarse_dx(path)
    estimated = footprint.estimate_particles(load_scene(path, dx=dx, generate=False))
    generated = {b.name: len(b.positions) for b in load_scene(path, dx=dx).bodies}
    assert set(estimated) == set(generated)
    total = sum(generated.values())
    assert 1_000 < total < 100_000
    assert abs(sum(estimated.values()) / total - 1) < 0.1, (estimated, generated)
    for name, count in generated.items():   # a few layers: one face's rounding is ~10 %
        assert abs(estimated[name] / count - 1) < 0.2, (name, estimated, generated)


def _box(size, center=(0, 0, 0), operation="union", rotation=np.eye(3)):
    return geometry.Primitive(shapes.Box(tuple(size)), np.array(center, float), rotation,
                              operation)


def test_body_volume_combines_primitives_as_the_fill_does():
    sphere = geometry.Primitive(shapes.Sphere(0.4), np.zeros(3), operation="subtract")
    cases = {
        "box minus sphere": ([_box((1, 1, 1)), sphere], 1 - 4 / 3 * math.pi * 0.4 ** 3),
        "overlapping union": ([_box((1, 1, 1)), _box((1, 1, 1), (0.5, 0, 0))], 1.5),
        "intersection": ([_box((1, 1, 1)), _box((1, 1, 1), (0.5, 0.5, 0), "intersect")], 0.25),
        "rotated": ([_box((2, 1, 0.5), rotation=geometry.rotation_from_axis_angle(
            (1, 1, 1), 0.7))], 1.0),
        "capsule shell": ([geometry.Primitive(shapes.CapsuleShell(0.5, 1.0, 0.1, 2, 0.05))],
                          shapes.CapsuleShell(0.5, 1.0, 0.1, 2, 0.05).volume()),
    }
    for name, (primitives, exact) in cases.items():
        assert abs(footprint.body_volume(primitives) / exact - 1) < 0.02, name
    half = [geometry.Plane(np.zeros(3), np.array([1.0, 0, 0]))]
    assert abs(footprint.body_volume([_box((1, 1, 1))], half) - 0.5) < 0.01
    tilted = [geometry.Plane(np.zeros(3), np.array([1.0, 1.0, 0]) / math.sqrt(2))]
    assert abs(footprint.body_volume([_box((1, 1, 1))], tilted) - 0.5) < 0.01


def test_estimate_is_printed_on_start_and_quiet_keeps_silent(tiny, tmp_path, capsys):
    assert cli.main(["generate", str(tiny), "--out", str(tmp_path / "case")]) == 0
    line = capsys.readouterr().err
    assert re.search(r"tiny\.xml: about 3\d\d particles \(plate 2\d\d, fragment \d\d\) at dx = "
                     r"1 mm; needs ~[\d.]+ GiB host to generate; available [\d.]+ GiB host",
                     line), line
    assert cli.main(["generate", str(tiny), "--out", str(tmp_path / "case2"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_generate_and_preview_refuse_what_the_machine_cannot_hold(tiny, tmp_path, capsys,
                                                                  little_memory):
    assert cli.main(["generate", str(tiny), "--out", str(tmp_path / "case")]) == 2
    assert cli.main(["preview", str(tiny), "--out", str(tmp_path / "p.png")]) == 2
    errors = capsys.readouterr().err.splitlines()
    assert len(errors) == 2 and all(e.startswith(f"error: {tiny} at dx = 1 mm: about 3")
                                    for e in errors), errors
    assert "to generate anyway" in errors[0] and "to run anyway" in errors[1]
    assert "this machine has 0.00098 GiB host memory available" in errors[0]
    assert not (tmp_path / "case").exists() and not (tmp_path / "p.png").exists()
    assert cli.main(["generate", str(tiny), "--out", str(tmp_path / "case"), "--allow-large"]) == 0
    assert (tmp_path / "case" / "particles.h5").is_file()
    assert "going on (--allow-large)" in capsys.readouterr().err


def test_allow_large_lets_a_run_through(tiny, tmp_path, capsys, little_memory):
    out = tmp_path / "out"
    assert cli.main([str(tiny), "--out", str(out), "--max-steps", "1"]) == 2
    assert "--allow-large to run anyway" in capsys.readouterr().err and not out.exists()
    assert cli.main([str(tiny), "--out", str(out), "--max-steps", "1", "--quiet",
                     "--allow-large"]) == 0
    assert (out / "summary.json").is_file()


def test_run_of_a_generated_case_counts_its_particles(tiny, tmp_path, capsys, monkeypatch):
    case = tmp_path / "case"
    assert cli.main(["generate", str(tiny), "--out", str(case), "--quiet"]) == 0
    monkeypatch.setattr(footprint, "available_host_bytes", lambda: MIB)
    assert cli.main(["run", str(case), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert f"{case / 'scene.xml'} at dx = 1 mm: 320 particles, needs" in error, error
    assert not (tmp_path / "out").exists()


def test_cpu_arrays_count_as_host_memory_and_gpu_arrays_as_device_memory(monkeypatch):
    def footprint_with(arch, device_free):
        monkeypatch.setattr(footprint, "available_device_bytes", lambda a: device_free)
        return footprint.make_footprint("s.xml", [1e-3], {"a": 1e7}, "run", arch, "f32", False)

    cpu, unknown_gpu = footprint_with("cpu", None), footprint_with("cuda", None)
    assert cpu.host_total == cpu.host_bytes + cpu.device_bytes
    assert unknown_gpu.host_total == unknown_gpu.host_bytes == cpu.host_bytes
    # host memory between the host side alone and host side + arrays: too little on the CPU only
    for estimate in (cpu, unknown_gpu):
        estimate.available_host = 0.5 * (cpu.host_bytes + cpu.host_total)
    assert "GiB host memory available" in footprint.problems(cpu)[0]
    assert footprint.problems(unknown_gpu) == []        # device memory unknown: not checked
    gpu = footprint_with("cuda", 1e9)
    gpu.available_host = 1e15
    assert gpu.device_bytes > 1e9
    assert any("GiB free on the cuda device" in p for p in footprint.problems(gpu))
    assert footprint.problems(gpu, allow_large=True) == []
    roomy = footprint_with("cuda", 80e9)
    roomy.available_host = 1e15
    assert footprint.problems(roomy) == []


def test_free_gpu_memory_is_read_from_nvidia_smi(monkeypatch):
    def fake_run(argv, **kwargs):
        assert argv[0] == "nvidia-smi" and "-i" in argv and argv[argv.index("-i") + 1] == "3"
        return subprocess.CompletedProcess(argv, 0, stdout="81000\n", stderr="")
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "3,1")
    monkeypatch.setattr(footprint.subprocess, "run", fake_run)
    assert footprint.available_device_bytes("cuda") == 81000 * MIB
    assert footprint.available_device_bytes("cpu") is None


@pytest.mark.parametrize("artificial_stress", [False, True])
def test_device_bytes_is_what_a_simulation_holds(artificial_stress):
    import taichi as ti

    from taichi_sph.solver.simulation import Simulation
    scene = colliding_blocks(artificial_stress=artificial_stress)
    sim = Simulation(scene, arch="cpu")
    assert footprint.device_bytes(sim.n, "f64", artificial_stress) == sim.memory_bytes()
    held = sum(array.to_numpy().nbytes for part in (sim.state, sim.grid)
               for array in vars(part).values() if isinstance(array, ti.lang._ndarray.Ndarray))
    # the formula against the arrays allocated: equal but for the grid's few fixed scalars
    assert abs(held / sim.memory_bytes() - 1) < 1e-3, (held, sim.memory_bytes())


def test_device_bytes_counts_the_nonlocal_averages_cell_lists():
    """With a failure length the run holds a second grid and its marked-cell sums
    (damage.average): the estimate counts them before they exist, memory_bytes() after."""
    import taichi as ti

    from conftest import box_lattice, elastic_material, scene
    from taichi_sph.scene.description import Body
    from taichi_sph.solver.simulation import Simulation
    material = elastic_material(failure_length=0.03)
    dx = 0.01
    blocks = scene([Body(name, material.name, box_lattice([0, 0, z * dx], [8 * dx, 8 * dx, 6 * dx], dx),
                         dx, velocity=(0, 0, -z * 2.0)) for name, z in (("lower", -3.5), ("upper", 3.5))],
                   [material])
    sim = Simulation(blocks, arch="cpu")
    estimate = footprint.device_bytes(sim.n, "f64", False, nonlocal_damage=True)
    assert estimate == sim.memory_bytes() > footprint.device_bytes(sim.n, "f64", False)
    sim.step()
    assert sim.damage_grid is not None and sim.memory_bytes() == estimate
    held = sum(array.to_numpy().nbytes for part in (sim.state, sim.grid, sim.damage_grid)
               for array in vars(part).values() if isinstance(array, ti.lang._ndarray.Ndarray))
    held += sim.damage_plastic_cells.to_numpy().nbytes
    assert abs(held / sim.memory_bytes() - 1) < 1e-3, (held, sim.memory_bytes())
    with_length = footprint.scene_footprint(blocks, counts={"lower": 384, "upper": 384})
    assert with_length.device_bytes == estimate


@pytest.mark.parametrize("reconstruction, most, shown", [("linear", 238_609_294, "2.4e8"),
                                                         ("linear-stress", 79_536_431, "8e7")])
def test_every_run_refuses_particles_past_int32_indices(tmp_path, monkeypatch, reconstruction,
                                                        most, shown):
    """The widest per-particle arrays, the reconstruction's slopes, hold 9 scalars per particle
    (the velocity gradient, 3x3) or, with the tractions reconstructed, 27 (9x3, the stress
    gradient below it; state.slope_rows): (2^31 - 1) // 9 = 238 609 294 or // 27 = 79 536 431
    particles at most (a vector ndarray past 2^31 scalars crashed Taichi 1.7.4)."""
    scene = colliding_blocks(scheme="hybrid", reconstruction=reconstruction)
    other = len(scene.bodies[1].positions)

    def never(*args, **kwargs):
        raise AssertionError("the simulation was set up")
    monkeypatch.setattr(runner, "_simulation", never)
    for total in (most + 1, 300_000_000):   # under 2^31 particles, over it in slope scalars
        scene.bodies[0].positions = np.broadcast_to(np.zeros(3), (total - other, 3))  # no memory
        with pytest.raises(InputError, match=f"more than a run can index.* at most {shown}"):
            runner.run(scene, tmp_path / "out")
    scene.bodies[0].positions = np.broadcast_to(np.zeros(3), (most - other, 3))
    footprint.admit_indices(scene)   # exactly the most: accepted


def test_an_absurd_spacing_is_refused_without_a_traceback(tiny, tmp_path, capsys):
    # dx^3 underflows to zero: the estimate must not divide by it
    assert cli.main([str(tiny), "--dx", "1e-120 m", "--out", str(tmp_path / "o")]) == 2
    error = capsys.readouterr().err
    assert "about inf particles: more than a run can index" in error, error
