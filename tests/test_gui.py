"""The interactive window (`--gui`): without a display it says so and exits 2 before any work;
under Xvfb it runs, draws and stops cleanly with outputs intact when closed; the keys' effects.
GGUI windows live in child processes (one window per process)."""
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from taichi_sph import gui

from conftest import TINY_IMPACT, needs_tool, tool_missing

ROOT = Path(__file__).resolve().parents[1]

SCENE = """<scene name="tiny">
  <solver scheme="hybrid" end_time="{end}" precision="f32"/>
""" + TINY_IMPACT + """  <output every="0.2 us">
    <particles every="0.2 us"/>
    <frames every="0.2 us" field="velocity_magnitude" range="0 500 m/s" width="320" height="180"
            section="0 1 0"/>
    <frames name="g" every="0.2 us" field="pressure" width="160" height="90" renderer="ggui"/>
  </output>
</scene>
"""


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def _cli(args, env, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", "taichi_sph", *map(str, args)], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def _scene(tmp_path, end="0.4 us"):
    path = tmp_path / "tiny.xml"
    path.write_text(SCENE.format(end=end))
    return path


def test_gui_without_a_display_exits_2_before_any_work(tmp_path):
    out = tmp_path / "out"
    result = _cli([_scene(tmp_path), "--gui", "--out", out], _env(), tmp_path)
    assert result.returncode == 2
    assert "--gui needs a display" in result.stderr and "Traceback" not in result.stderr
    assert not out.exists()


def test_gui_with_an_unreachable_display_exits_2(tmp_path):
    out = tmp_path / "out"
    result = _cli([_scene(tmp_path), "--gui", "--out", out], _env(DISPLAY=":4711"), tmp_path)
    assert result.returncode == 2
    assert "cannot open a window on display ':4711'" in result.stderr
    assert not out.exists()


def test_keys():
    c = gui.Controls("velocity_magnitude", has_section=True, fixed_range=(0, 1),
                     fixed_field="velocity_magnitude")
    assert not c.paused and c.value_range() == (0, 1)
    c.key(" ")
    assert c.paused
    c.key(" ")
    assert not c.paused
    c.key("n")
    assert c.paused and c.step_requested
    c.key("f")
    assert c.field == "stress_xx" and c.value_range() is None  # the fixed range is for its field
    c.key("b")
    c.key("b")
    assert c.field == "velocity_z"
    section = c.section
    c.key("s")
    assert c.section != section
    c.key("a")
    c.key("f")
    assert c.automatic and c.value_range() is None
    c.key("m")
    assert not c.mirror
    assert c.grey_failed
    c.key("g")
    assert not c.grey_failed
    assert not gui.Controls("failed", has_section=False, grey_failed=False).grey_failed
    c.key("Escape")
    assert c.close


@pytest.fixture(scope="module")
def xvfb():
    if shutil.which("Xvfb") is None:
        tool_missing("Xvfb is not installed (apt-get install xvfb)")
    read, write = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1600x1000x24",
                               "-nolisten", "tcp"], pass_fds=(write,), stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    os.close(write)
    number = b""
    with os.fdopen(read, "rb") as pipe:
        while not number.endswith(b"\n"):
            chunk = pipe.read(1)
            if not chunk:
                break
            number += chunk
    if not number.strip():
        server.kill()
        tool_missing("Xvfb did not start (apt-get install xvfb)")
    yield f":{number.decode().strip()}"
    server.terminate()
    server.wait(timeout=10)


def test_gui_runs_and_stops_cleanly_when_closed(tmp_path, xvfb):
    out = tmp_path / "out"
    result = _cli([_scene(tmp_path, end="5 us"), "--gui", "--out", out],
                  _env(DISPLAY=xvfb, **{gui.CLOSE_AFTER_ENV: "4"}), tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit"] == "interrupted" and summary["message"] == gui.CLOSED
    assert summary["steps"] == 4
    dumps = sorted((out / "particles").glob("particles_*.h5"))
    assert [p.name for p in dumps] == ["particles_000000.h5", "particles_000004.h5"]
    assert (out / "checkpoint").is_dir()
    # the splat view is written beside the live window; the GGUI view cannot be (one window
    # per process) and the run says so
    frames = sorted(p.name for p in (out / "frames").glob("frame_*.png"))
    assert frames == ["frame_000000.png", "frame_000004.png"]
    assert "not written while the interactive window is open" in result.stderr
    assert not (out / "frames" / "g").exists()


@needs_tool(shutil.which("xdotool") is not None,
            "xdotool is not installed (apt-get install xdotool): key presses not tested")
def test_gui_keys_pause_step_and_close(tmp_path, xvfb):
    """Real key presses (xdotool): space pauses, n steps once, Escape closes."""
    out = tmp_path / "out"
    log = tmp_path / "stderr.txt"
    env = _env(DISPLAY=xvfb)
    with open(log, "w") as err:
        child = subprocess.Popen([sys.executable, "-m", "taichi_sph", _scene(tmp_path, end="50 us"),
                                  "--gui", "--out", out], env=env, cwd=tmp_path, stderr=err,
                                 stdout=subprocess.DEVNULL)
    try:
        def wait_for(text, count=1, timeout=90):
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                if log.read_text().count(text) >= count:
                    return
                assert child.poll() is None, log.read_text()
                time.sleep(0.1)
            raise AssertionError(f"'{text}' not seen: {log.read_text()}")

        def key(name):
            window = subprocess.run(["xdotool", "search", "--sync", "--name", "taichi_sph: tiny"],
                                    env=env, capture_output=True, text=True, timeout=60)
            wid = window.stdout.split()[0]
            subprocess.run(["xdotool", "key", "--window", wid, name], env=env, check=True,
                           timeout=30)
        wait_for("particles on")
        time.sleep(1.0)
        key("space")
        wait_for("paused at step")
        first = int(log.read_text().split("paused at step ")[-1].split(",")[0])
        key("n")
        wait_for("paused at step", 2)
        second = int(log.read_text().split("paused at step ")[-1].split(",")[0])
        assert second == first + 1
        key("Escape")
        assert child.wait(timeout=120) == 0, log.read_text()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit"] == "interrupted" and summary["steps"] == second
