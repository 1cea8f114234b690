"""Checkpoints and resume: a resumed run ends bitwise equal to an uninterrupted one, an interrupted
run (SIGINT/SIGTERM) stops at a step boundary with a usable checkpoint, a write killed at any
moment leaves the previous checkpoint usable, and resume refuses what it cannot trust."""
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

from taichi_sph.output import checkpoint
from taichi_sph import cli
from taichi_sph.runs import runner
from taichi_sph.output.files import PARTICLE_FIELDS
from taichi_sph.scene.reader import load_scene

from conftest import TINY_IMPACT

SCENE = """<scene name="ck">
  <solver scheme="hybrid" end_time="{end}" precision="{precision}"{extra}/>
""" + TINY_IMPACT + """  <output dir="out" every="0.2 us" checkpoint_every="0.3 us"><particles every="0.2 us"/></output>
</scene>
"""


def _scene_file(tmp_path, precision="f64", end="1 us", extra=""):
    path = tmp_path / f"ck_{precision}.xml"
    path.write_text(SCENE.format(precision=precision, end=end, extra=extra))
    return path


def _run(scene_file, out, **options):
    return runner.run(load_scene(scene_file), out, quiet=True, **options)


def _final_dump(out):
    summary = json.loads((out / "summary.json").read_text())
    with h5py.File(out / "particles" / f"particles_{summary['steps']:06d}.h5") as f:
        return summary, {name: f[name][...] for name in PARTICLE_FIELDS}, float(f.attrs["time"])


def _assert_same_end(a, b):
    summary_a, state_a, time_a = _final_dump(a)
    summary_b, state_b, time_b = _final_dump(b)
    assert summary_b["exit"] == "done" and summary_a["steps"] == summary_b["steps"]
    assert time_a == time_b
    for name in PARTICLE_FIELDS:
        assert np.array_equal(state_a[name], state_b[name]), name  # bitwise
    for key in ("momentum", "energy", "bodies", "time", "energy_history"):
        assert summary_a[key] == summary_b[key], key


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_resumed_run_is_bitwise_equal_to_uninterrupted(tmp_path, precision):
    scene_file = _scene_file(tmp_path, precision)
    whole, split = tmp_path / "whole", tmp_path / "split"
    assert _run(scene_file, whole) == 0
    # stopped between output times (a checkpoint at an arbitrary step), then resumed
    assert _run(scene_file, split, max_steps=7) == 0
    saved = checkpoint.load(split)
    assert saved.step == 7 and 0 < saved.time < 1e-6
    assert json.loads((split / "summary.json").read_text())["steps"] == 7
    assert runner.resume(split, quiet=True) == 0
    _assert_same_end(whole, split)
    # every scheduled dump is there and equal (plus the one where the first part stopped)
    names = {p.name for p in (whole / "particles").glob("*.h5")}
    assert names | {"particles_000007.h5"} == {p.name for p in (split / "particles").glob("*.h5")}
    # resumed from the last scheduled checkpoint of the finished run: it redoes the tail
    again = tmp_path / "again"
    shutil.copytree(whole, again)
    scheduled = checkpoint.load(again)
    assert abs(scheduled.time - 0.9e-6) < 1e-15
    assert runner.resume(again, quiet=True) == 0
    _assert_same_end(whole, again)
    assert json.loads((again / "summary.json").read_text())["wall_seconds"] > 0


def test_wall_clock_checkpoints_change_nothing_and_resume_bitwise(tmp_path):
    """--checkpoint-wall: a checkpoint at the first step boundary after the wall interval,
    between the scene's own. With an interval shorter than a step one is written after every
    step: the run is bitwise the run without them (writing one reads the state, and the time
    steps do not stop at them), and a run stopped after 7 steps resumes from the last one
    bitwise equal to an uninterrupted run."""
    scene_file = _scene_file(tmp_path)
    plain, walled, split = tmp_path / "plain", tmp_path / "walled", tmp_path / "split"
    assert _run(scene_file, plain, checkpoint_wall=None) == 0
    assert _run(scene_file, walled, checkpoint_wall=1e-12) == 0
    _assert_same_end(plain, walled)
    assert _run(scene_file, split, max_steps=7, checkpoint_wall=1e-12) == 0
    manifest = json.loads((split / "checkpoint" / "manifest.json").read_text())
    assert manifest["sequence"] == 7        # one after each of the 7 steps (none twice)
    assert runner.resume(split, quiet=True, checkpoint_wall=None) == 0
    _assert_same_end(plain, split)


def test_checkpoint_wall_option_takes_durations_and_refuses_others(tmp_path, capsys):
    from taichi_sph.errors import InputError
    from taichi_sph.runs.control import checkpoint_wall_seconds
    from taichi_sph.scene import defaults

    class Args:
        def __init__(self, text):
            self.checkpoint_wall = text
    assert checkpoint_wall_seconds(Args(None)) == defaults.RUNTIME["checkpoint_wall"]
    assert checkpoint_wall_seconds(Args("10 min")) == 600.0
    assert checkpoint_wall_seconds(Args("1.5 h")) == 5400.0
    assert checkpoint_wall_seconds(Args("off")) is None
    for bad in ("-5 s", "ten minutes", "3 mm"):
        with pytest.raises(InputError, match="--checkpoint-wall"):
            checkpoint_wall_seconds(Args(bad))
    # on the command line: a clear error, exit 2, nothing run
    code = cli.main([str(_scene_file(tmp_path)), "--out", str(tmp_path / "out"), "--quiet",
                     "--checkpoint-wall", "3 mm"])
    assert code == 2 and "--checkpoint-wall '3 mm': expected a time" in capsys.readouterr().err
    assert not (tmp_path / "out" / "summary.json").exists()


@pytest.mark.parametrize("extra", [' beta_mode="adaptive" beta_gain="20"',
                                   ' gradient_correction="on" smoothing_length="adaptive"'])
def test_resume_with_an_option_is_bitwise_equal(tmp_path, extra):
    """beta is state when it adapts (theory.md §5.4): the checkpoint must carry it; the
    kernel-gradient correction (§2.1) has none: the resumed run recomputes the same B; an
    adaptive h (§2.2) is state, and the largest h (the grid's) a resumed clock value."""
    scene_file = _scene_file(tmp_path, extra=extra)
    whole, split = tmp_path / "whole", tmp_path / "split"
    assert _run(scene_file, whole) == 0
    assert _run(scene_file, split, max_steps=7) == 0
    assert runner.resume(split, quiet=True) == 0
    _assert_same_end(whole, split)
    _, state, _ = _final_dump(whole)
    if "beta_mode" in extra:
        assert state["beta"].max() > 0.2   # the sensor fired: beta is not just its start value
    if "smoothing_length" in extra:        # h followed the density: not its start value
        assert np.ptp(state["smoothing_length"]) > 1e-3 * state["smoothing_length"].max()


def test_max_steps_of_resume_counts_more_steps(tmp_path):
    scene_file = _scene_file(tmp_path)
    out = tmp_path / "out"
    assert _run(scene_file, out, max_steps=3) == 0
    assert runner.resume(out, quiet=True, max_steps=2) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 5
    assert checkpoint.load(out).step == 5
    # the resumed part alone: its two steps, its own wall time and phases (they add up to it)
    part = summary["since_resume"]
    assert part["from_step"] == 3 and part["steps"] == 2
    assert 0.0 < part["wall_seconds"] < summary["wall_seconds"]
    assert part["particle_steps_per_second"] == pytest.approx(
        summary["particles"] * 2 / part["wall_seconds"])
    split, whole = part["wall_seconds_by_phase"], summary["wall_seconds_by_phase"]
    total = sum(split["solver"].values()) + sum(split["outputs"].values()) + split["other"]
    assert total == pytest.approx(part["wall_seconds"], rel=1e-6)
    assert 0.0 < split["solver"]["rates"] < whole["solver"]["rates"]
    # what made each part: this part from the checkpoint's step, the first part kept by the
    # checkpoint (output/provenance.py)
    assert summary["run_on"]["from_step"] == 3
    assert [earlier["from_step"] for earlier in summary["run_on_earlier"]] == [0]
    assert summary["run_on_earlier"][0]["commit"] == summary["run_on"]["commit"]


CHILD = """
import sys
from taichi_sph import cli
sys.exit(cli.main(sys.argv[1:]))
"""


def test_signals_stop_at_a_step_boundary_with_a_usable_checkpoint(tmp_path):
    scene_file = _scene_file(tmp_path, end="1 ms")  # far longer than the test waits
    out = tmp_path / "out"
    child = subprocess.Popen([sys.executable, "-m", "taichi_sph", str(scene_file), "--out", str(out),
                              "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (out / "checkpoint" / checkpoint.MANIFEST).exists():  # first scheduled one
            assert child.poll() is None, child.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        child.send_signal(signal.SIGINT)
        time.sleep(0.02)
        child.send_signal(signal.SIGTERM)  # a second signal while it writes changes nothing
        _, stderr = child.communicate(timeout=120)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == runner.EXIT_INTERRUPTED, stderr
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit"] == "interrupted" and "SIGINT" in summary["message"]
    saved = checkpoint.load(out)
    assert saved.step == summary["steps"] and saved.time == summary["time"]
    assert (out / "particles" / f"particles_{saved.step:06d}.h5").is_file()
    assert not [p for p in (out / "checkpoint").iterdir() if p.name.startswith(".")]
    # and it resumes
    assert runner.resume(out, quiet=True, max_steps=2) == 0
    assert json.loads((out / "summary.json").read_text())["steps"] == saved.step + 2


def test_interrupt_request_inside_the_loop(tmp_path, monkeypatch):
    """The in-process path: a stop requested during a step is honoured after it."""
    scene_file = _scene_file(tmp_path)
    out = tmp_path / "out"
    original = runner.Progress.__call__

    def progress(self, sim, force=False):
        if sim.step_count == 4:
            os.kill(os.getpid(), signal.SIGTERM)  # handled by the runner: sets the flag only
        return original(self, sim, force)
    monkeypatch.setattr(runner.Progress, "__call__", progress)
    assert _run(scene_file, out) == runner.EXIT_INTERRUPTED
    assert checkpoint.load(out).step == 4
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit"] == "interrupted" and summary["steps"] == 4
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handlers restored


def test_stored_arrays_read_selected_rows_in_blocks(tmp_path):
    """What a decomposed resume reads of each array (its own particles' rows, a block at a
    time) equals the same rows of the whole array."""
    scene_file = _scene_file(tmp_path)
    out = tmp_path / "out"
    assert _run(scene_file, out, max_steps=3) == 0
    arrays = checkpoint.load(out).arrays
    arrays.BLOCK = 7  # several blocks, the last one partial
    whole = checkpoint.load(out).arrays
    mask = np.random.default_rng(3).random(len(whole["particle_id"])) < 0.4
    for name in ("position", "deviatoric_stress", "particle_id", "failed"):
        assert np.array_equal(arrays.rows(name, mask), whole[name][mask]), name
    assert len(arrays.rows("mass", np.zeros(len(mask), dtype=bool))) == 0


def test_failed_write_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    scene_file = _scene_file(tmp_path)
    out = tmp_path / "out"
    assert _run(scene_file, out, max_steps=3) == 0
    before = checkpoint.load(out)

    class Killed(Exception):
        pass

    def resume_and_fail():
        with pytest.raises(Killed):
            runner.resume(out, quiet=True, max_steps=2)
        saved = checkpoint.load(out)
        assert saved.step == before.step and saved.meta["data"] == before.meta["data"]
        for name, array in before.arrays.items():
            assert np.array_equal(saved.arrays[name], array)

    # killed halfway through the data file
    created = []
    real_create = h5py.Group.create_dataset

    def create_dataset(self, name, *args, **kwargs):
        if self.name == "/arrays":  # the checkpoint's data file, not a particle dump
            created.append(name)
            if len(created) == 5:
                raise Killed()
        return real_create(self, name, *args, **kwargs)
    monkeypatch.setattr(h5py.Group, "create_dataset", create_dataset)
    resume_and_fail()
    monkeypatch.undo()
    # killed after the data file is in place, before the manifest switches to it
    real_write_json = checkpoint.output.write_json

    def write_json(path, data):
        if path.name == checkpoint.MANIFEST:
            raise Killed()
        return real_write_json(path, data)
    monkeypatch.setattr(checkpoint.output, "write_json", write_json)
    resume_and_fail()
    monkeypatch.undo()
    assert len(list((out / "checkpoint").glob("state_*.h5"))) == 2  # the new one, not named
    # the next complete write cleans up
    assert runner.resume(out, quiet=True, max_steps=2) == 0
    assert checkpoint.load(out).step == 5
    assert len(list((out / "checkpoint").iterdir())) == 2  # manifest + the file it names


KILLER = """
import sys, time
import numpy as np
from taichi_sph.output import checkpoint
from taichi_sph.solver.communicator import SingleProcess
from taichi_sph.solver.state import LAYOUT, SHAPES

class Array:
    def __init__(self, a): self.a, self.shape = a, a.shape
    def to_numpy(self): return self.a

class Sim:
    RESUME_ATTRIBUTES = ("time", "step_count")
    n, precision, arch = 50000, "f64", "x64"
    total_particles, processes = n, SingleProcess()
    class settings: scheme, integrator = "hybrid", "predictor-corrector"
    class state: pass

sim = Sim()
for name, (kind, _) in LAYOUT.items():
    dtype = np.int32 if kind == "i" else np.float64
    setattr(sim.state, name, Array(np.zeros((sim.n,) + SHAPES[kind], dtype)))
for step in range(1, 10 ** 6):
    sim.time, sim.step_count = step * 1e-9, step
    sim.state.position.a[:] = step
    checkpoint.write(sys.argv[1], sim, {"marker": step, "scene_hash": None, "initial": {},
                                        "initial_bodies": {}, "wall_seconds": 0.0})
    print(step, flush=True)
"""


def test_sigkill_during_writes_leaves_a_usable_checkpoint(tmp_path):
    """A process writing ~20 MB checkpoints back to back, killed at odd moments."""
    out = tmp_path / "out"
    for delay in (0.13, 0.37, 0.61):
        child = subprocess.Popen([sys.executable, "-c", textwrap.dedent(KILLER), str(out)],
                                 stdout=subprocess.PIPE, text=True)
        try:
            while not child.stdout.readline().strip().isdigit():  # one checkpoint complete
                assert child.poll() is None
            time.sleep(delay)
        finally:
            child.send_signal(signal.SIGKILL)
            child.communicate()
        saved = checkpoint.load(out)  # verifies the SHA-256 of the data file it names
        assert saved.step >= 1 and saved.meta["marker"] == saved.step
        assert np.all(saved.arrays["position"] == saved.step)


def test_resume_refuses_what_it_cannot_trust(tmp_path, capsys):
    assert cli.main(["resume", str(tmp_path / "nowhere")]) == 2
    empty = tmp_path / "empty"
    empty.mkdir()
    assert cli.main(["resume", str(empty)]) == 2
    assert "no checkpoint" in capsys.readouterr().err
    scene_file = _scene_file(tmp_path)
    out = tmp_path / "out"
    assert _run(scene_file, out, max_steps=2) == 0
    # a changed scene
    scene_xml = out / "scene.xml"
    original = scene_xml.read_text()
    scene_xml.write_text(original.replace('cfl="0.3"', 'cfl="0.25"'))
    assert cli.main(["resume", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "error:" in err and "not the scene" in err and "Traceback" not in err
    scene_xml.write_text(original)
    # a damaged data file
    data = out / "checkpoint" / checkpoint.load(out).meta["data"]
    raw = bytearray(data.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    data.write_bytes(bytes(raw))
    assert cli.main(["resume", str(out), "--quiet"]) == 2
    assert "damaged" in capsys.readouterr().err
    # a checkpoint of revision 1 (format 1: no damage state, bodies welded)
    manifest_path = out / "checkpoint" / checkpoint.MANIFEST
    manifest = json.loads(manifest_path.read_text())
    manifest_path.write_text(json.dumps(dict(manifest, format=1)))
    assert cli.main(["resume", str(out), "--quiet"]) == 2
    assert "before physics.md revision 2" in capsys.readouterr().err
    # a damaged manifest
    (out / "checkpoint" / checkpoint.MANIFEST).write_text("{not json")
    assert cli.main(["resume", str(out), "--quiet"]) == 2
    assert "manifest" in capsys.readouterr().err


def test_resume_refuses_a_checkpoint_written_without_plastic_work(tmp_path, capsys):
    """Format 3 (physics.md revision 3) holds the plastic work and thermal energy of the
    temperature of §1; a format-2 checkpoint has neither, and resume says so (exit 2, no
    traceback) instead of continuing with a temperature and an energy budget from nothing."""
    out = tmp_path / "out"
    assert _run(_scene_file(tmp_path), out, max_steps=2) == 0
    assert checkpoint.FORMAT == 4
    saved = checkpoint.load(out)
    assert {"plastic_work", "thermal_energy"} <= set(saved.arrays)
    assert "energy_history" in saved.meta
    manifest_path = out / "checkpoint" / checkpoint.MANIFEST
    manifest_path.write_text(json.dumps(dict(json.loads(manifest_path.read_text()), format=2)))
    assert cli.main(["resume", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "error:" in err and "Traceback" not in err
    assert "format 2" in err and "without plastic work" in err and "rerun the scene" in err


def test_resume_with_a_later_end_time_extends_the_run(tmp_path, capsys):
    """A finished run extended with `resume --end-time` ends bitwise equal to a run made to that
    time from the start (it continues from the last checkpoint, and the output times after it
    are those of the longer run); OUT/scene.xml takes the new end time, and the checkpoints the
    extension writes belong to it (a plain resume continues an extension stopped half-way)."""
    whole, short = tmp_path / "whole", tmp_path / "short"
    assert _run(_scene_file(tmp_path, end="1 us"), whole) == 0
    (tmp_path / "s").mkdir()
    assert _run(_scene_file(tmp_path / "s", end="0.6 us"), short) == 0
    saved = checkpoint.load(short)
    assert abs(saved.time - 0.3e-6) < 1e-15          # the last scheduled one before 0.6 us
    steps_short = json.loads((short / "summary.json").read_text())["steps"]
    # the end time must lie after the checkpoint; it must be a time
    assert cli.main(["resume", str(short), "--end-time", "0.2 us", "--quiet"]) == 2
    assert "not after the checkpoint" in capsys.readouterr().err
    assert cli.main(["resume", str(short), "--end-time", "5 mm", "--quiet"]) == 2
    assert "--end-time" in capsys.readouterr().err
    # extend, stopped 3 steps past the old end, then finished by a plain resume
    more = steps_short - saved.step + 3
    assert cli.main(["resume", str(short), "--end-time", "1 us", "--quiet",
                     "--max-steps", str(more)]) == 0
    assert checkpoint.load(short).time > 0.6e-6
    assert load_scene(short / "scene.xml", generate=False).solver.end_time == pytest.approx(1e-6)
    assert runner.resume(short, quiet=True) == 0
    _assert_same_end(whole, short)
    assert json.loads((short / "summary.json").read_text())["end_time"] == pytest.approx(1e-6)
    names = {p.name for p in (whole / "particles").glob("*.h5")}
    assert names <= {p.name for p in (short / "particles").glob("*.h5")}
