"""`python -m taichi_sph SCENE --continue` and the campaigns built on it (sweep, ballistic-limit,
tools/reproduce_seed.py): a run stopped part-way goes on from its checkpoint and ends bitwise
equal to an uninterrupted run; a finished one is left alone; a checkpoint of another scene, or
a damaged one, is never resumed (the run starts afresh and says why)."""
import json
import sys
from pathlib import Path

import pytest

from taichi_sph import cli
from taichi_sph.jobs import sweep
from taichi_sph.output import checkpoint

from test_checkpoint import _assert_same_end, _scene_file

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import reproduce_seed  # noqa: E402


def _main(scene_file, out, *options):
    return cli.main([str(scene_file), "--out", str(out), *options])


def test_continue_resumes_a_stopped_run_bitwise(tmp_path, capsys):
    scene_file = _scene_file(tmp_path)
    whole, split = tmp_path / "whole", tmp_path / "split"
    assert _main(scene_file, whole, "--quiet") == 0
    assert _main(scene_file, split, "--quiet", "--max-steps", "7") == 0
    assert checkpoint.load(split).step == 7
    capsys.readouterr()
    assert _main(scene_file, split, "--continue") == 0
    assert "resuming at step 7" in capsys.readouterr().err
    _assert_same_end(whole, split)
    # finished: nothing is run again, nothing is rewritten
    stamp = (split / "summary.json").stat().st_mtime_ns
    assert _main(scene_file, split, "--continue") == 0
    assert "finished already" in capsys.readouterr().err
    assert (split / "summary.json").stat().st_mtime_ns == stamp


def test_continue_counts_max_steps_from_step_zero(tmp_path, capsys):
    scene_file = _scene_file(tmp_path)
    out = tmp_path / "out"
    assert _main(scene_file, out, "--quiet", "--max-steps", "3") == 0
    assert _main(scene_file, out, "--quiet", "--continue", "--max-steps", "5") == 0
    assert json.loads((out / "summary.json").read_text())["steps"] == 5
    assert _main(scene_file, out, "--continue", "--max-steps", "4") == 0
    assert "at or past --max-steps 4" in capsys.readouterr().err
    assert json.loads((out / "summary.json").read_text())["steps"] == 5


def test_continue_never_resumes_another_scene_or_a_damaged_checkpoint(tmp_path, capsys):
    scene_file = _scene_file(tmp_path)
    fresh, out = tmp_path / "fresh", tmp_path / "out"
    slower = ["--set", "fragment.velocity=0 0 -400 m/s"]
    assert _main(scene_file, fresh, "--quiet", *slower) == 0
    assert _main(scene_file, out, "--quiet", "--max-steps", "4") == 0
    capsys.readouterr()
    # another --set: the checkpoint (of the 500 m/s run) is not this scene's
    assert _main(scene_file, out, "--continue", *slower) == 0
    err = capsys.readouterr().err
    assert "another scene" in err and "starting afresh" in err and "resuming" not in err
    _assert_same_end(fresh, out)
    # another precision
    assert _main(scene_file, tmp_path / "p", "--quiet", "--max-steps", "2") == 0
    saved, why = checkpoint.resumable(tmp_path / "p", _resolved(scene_file, tmp_path / "p"), "f32")
    assert saved is None and "f64, not f32" in why
    # a damaged data file: refused by the checkpoint's SHA-256, the run starts afresh
    damaged = tmp_path / "damaged"
    assert _main(scene_file, damaged, "--quiet", *slower, "--max-steps", "4") == 0
    data = damaged / "checkpoint" / checkpoint.load(damaged).meta["data"]
    raw = bytearray(data.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    data.write_bytes(bytes(raw))
    assert _main(scene_file, damaged, "--continue", *slower) == 0
    err = capsys.readouterr().err
    assert "cannot be resumed" in err and "damaged" in err and "starting afresh" in err
    _assert_same_end(fresh, damaged)
    # no checkpoint at all: a fresh run
    assert _main(scene_file, tmp_path / "new", "--continue", "--max-steps", "1") == 0
    assert "no checkpoint; starting afresh" in capsys.readouterr().err


def _resolved(scene_file, out):
    from taichi_sph.scene.reader import load_scene
    return load_scene(scene_file, out_dir=str(out), generate=False).resolved_xml


def test_continue_with_the_live_window_is_bad_input(tmp_path, capsys, monkeypatch):
    from taichi_sph import gui
    monkeypatch.setattr(gui, "display_problem", lambda: None)
    assert _main(_scene_file(tmp_path), tmp_path / "out", "--continue", "--gui") == 2
    assert "--continue: not with --gui" in capsys.readouterr().err


def test_campaigns_continue_their_cases_unless_forced(tmp_path):
    case = sweep.Case(overrides=("fragment.velocity=0 0 -400 m/s",), values={})
    argv = sweep.case_command("s.xml", case, [], None, tmp_path, "cpu")
    assert "--continue" in argv
    assert "--continue" not in sweep.case_command("s.xml", case, [], None, tmp_path, "cpu",
                                                  resume=False)


def test_reproduce_seed_continues_only_a_run_of_the_same_experiment(tmp_path, monkeypatch):
    """tools/reproduce_seed.py's decision: the stopped run of (scene, level, scheme, model) is
    continued; the same folder asked for with another model is not."""
    scene_file = _scene_file(tmp_path)
    experiment = reproduce_seed.Experiment(str(scene_file), False, {"coarse": "1 mm"}, ("steel",),
                                           (), "none")
    monkeypatch.setitem(reproduce_seed.EXPERIMENTS, "tiny", experiment)
    folder = tmp_path / "tiny" / "coarse_hybrid_seed"
    assert not reproduce_seed.continuable("tiny", "coarse", "hybrid", "seed", folder)
    argv = reproduce_seed.command("tiny", "coarse", "hybrid", "seed", folder)
    assert cli.main([str(a) for a in argv[3:]] + ["--max-steps", "3"]) == 0
    assert reproduce_seed.continuable("tiny", "coarse", "hybrid", "seed", folder)
    assert not reproduce_seed.continuable("tiny", "coarse", "hybrid", "johnson-cook", folder)
    assert not reproduce_seed.continuable("tiny", "coarse", "riemann", "seed", folder)
