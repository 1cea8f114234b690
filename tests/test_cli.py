"""The command line contract: exit codes, error messages without tracebacks, the output folder's
summary.json and particle dumps, and generate → run."""
import json
import subprocess
import sys

import h5py
import numpy as np

from taichi_sph.output.files import PARTICLE_FIELDS

from conftest import TINY_IMPACT

SMALL = """<scene name="tiny">
  <solver scheme="hybrid" end_time="0.4 us" precision="f64"/>
""" + TINY_IMPACT + """  <output dir="out/tiny" every="0.2 us"><particles every="0.2 us"/></output>
</scene>
"""


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "taichi_sph", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_run_writes_summary_and_dumps(tmp_path):
    scene = tmp_path / "tiny.xml"
    scene.write_text(SMALL)
    out = tmp_path / "out"
    result = _cli(scene, "--out", out, "--quiet")
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    for key in ("scene", "scheme", "arch", "precision", "particles", "steps", "end_time",
                "wall_seconds", "particle_steps_per_second", "momentum", "energy", "bodies", "exit"):
        assert key in summary
    assert summary["exit"] == "done" and summary["arch"] == "x64" and summary["particles"] == 256 + 64
    assert set(summary["bodies"]) == {"plate", "fragment"}
    assert abs(summary["time"] - 0.4e-6) < 1e-12
    dumps = sorted((out / "particles").glob("particles_*.h5"))
    assert len(dumps) == 3  # t = 0, 0.2 us, 0.4 us
    with h5py.File(dumps[-1]) as f:
        assert set(PARTICLE_FIELDS) <= set(f)
        assert f["deviatoric_stress"].shape == (320, 6) and f["failed"].dtype == np.uint8
        assert abs(f.attrs["time"] - 0.4e-6) < 1e-12
        assert list(f.attrs["body_names"]) == ["plate", "fragment"]
    assert (out / "scene.xml").read_text().startswith("<")


def test_generate_then_run(tmp_path):
    scene = tmp_path / "tiny.xml"
    scene.write_text(SMALL)
    case = tmp_path / "case"
    assert _cli("generate", scene, "--out", case, "--quiet").returncode == 0
    assert (case / "particles.h5").is_file() and (case / "case.json").is_file()
    result = _cli("run", case, "--out", tmp_path / "out", "--quiet", "--max-steps", "3")
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["steps"] == 3


def test_bad_input_exits_2_with_located_message(tmp_path):
    scene = tmp_path / "bad.xml"
    scene.write_text(SMALL.replace('size="8 8 4 mm"', 'size="8 8 4 kg"'))
    result = _cli(scene, "--out", tmp_path / "out")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert f"{scene}:6:" in result.stderr and "size" in result.stderr


def test_unavailable_arch_is_an_error(tmp_path):
    scene = tmp_path / "tiny.xml"
    scene.write_text(SMALL)
    result = _cli(scene, "--arch", "cuda", "--out", tmp_path / "out")
    assert result.returncode == 2
    assert "not available" in result.stderr and "Traceback" not in result.stderr


def test_solver_warnings_are_one_line_each_and_none_with_quiet(tmp_path, capsys):
    """A warning the solver raises while it sets up (here: a failure length below the kernel
    support) reads `warning: ...` like the scene's own, without Python's file, line and source
    line, and --quiet silences it as it silences every other warning."""
    from taichi_sph import cli
    scene = tmp_path / "w.xml"
    scene.write_text('<scene name="w">\n  <solver scheme="hybrid" end_time="1 us"/>\n'
                     + TINY_IMPACT.replace('yield_stress="1 GPa"',
                                           'yield_stress="1 GPa" failure_strain="0.5" '
                                           'failure_length="1 mm"')
                     + "</scene>\n")
    assert cli.main([str(scene), "--out", str(tmp_path / "a"), "--max-steps", "1"]) == 0
    err = capsys.readouterr().err
    assert ("warning: body 'plate', material 'steel': failure_length 0.001 m is below the kernel "
            "support") in err
    assert "UserWarning" not in err and "warnings.warn" not in err
    assert cli.main([str(scene), "--out", str(tmp_path / "b"), "--max-steps", "1", "--quiet"]) == 0
    assert "failure_length" not in capsys.readouterr().err


def test_arch_choices_are_the_backends_the_runtime_knows():
    """--arch (run, resume, sweep, tools/reproduce_seed.py) offers exactly solver/runtime.ARCHES."""
    from taichi_sph.scene import defaults
    from taichi_sph.solver import runtime
    assert set(defaults.ARCH_CHOICES) == set(runtime.ARCHES)
    assert defaults.RUNTIME["arch"] in defaults.ARCH_CHOICES
