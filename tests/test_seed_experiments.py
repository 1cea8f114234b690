"""The seed's cube experiment (physics.md §6, scenes/cube.xml) run whole at the coarse level of
tools/reproduce_seed.py: the 1.5 g steel 20 cube at 1150 m/s must perforate the 6.2 mm 09G2S
plate, as in the experiment and LS-DYNA (the seed, section 5.1). The scene file is the bundled
one with its frames and slices removed (they change nothing in the solution) and dx = 0.576 mm
(10 cube layers, 13 725 particles in the quarter model); about 60 s on 2 cores. It runs to
60 us, not to the scene's 101 us (physics.md §6 judges a plate outcome 100 us after impact):
a perforation, once made, is decided; only "not perforated" needs the longer time.

The tile (scenes/tile.xml, must not perforate) is not here: at its coarse level (0.45 mm) the
default scheme perforates it, against the seed (docs/results.md)."""
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _without_frames_and_slices(text: str) -> str:
    text = re.sub(r"<frames\b[^>]*/>", "", text)
    return re.sub(r"<slice\b[^>]*/>", "", text, flags=re.S)


def test_cube_perforates_the_plate_at_the_coarse_level(tmp_path):
    scene = tmp_path / "cube.xml"
    scene.write_text(_without_frames_and_slices((ROOT / "scenes" / "cube.xml").read_text()))
    out = tmp_path / "cube"
    result = subprocess.run([sys.executable, "-m", "taichi_sph", str(scene), "--dx", "0.576 mm",
                             "--out", str(out), "--quiet", "--set", "solver.end_time=60 us"],
                            capture_output=True, text=True,
                            timeout=900)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    plate = summary["perforation"]["plate"]
    assert plate["perforated"] is True
    assert 0 < plate["residual_velocity"] < 1150
    assert plate["hole_diameter"] > 5.76e-3          # at least the cube's edge
    energy = summary["energy"]
    assert abs(energy["final"] - energy["initial"]) < 1e-3 * energy["initial"]   # conservation
