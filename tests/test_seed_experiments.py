"""The seed's cube experiment (theory.md §9.3, scenes/cube.xml) run whole at the coarse level of
tools/reproduce_seed.py: the 1.5 g steel 20 cube at 1150 m/s must perforate the 6.2 mm 09G2S
plate, as in the experiment and LS-DYNA (the seed, section 5.1). The scene file is the bundled
one with its frames and slices removed (they change nothing in the solution) and dx = 0.576 mm
(10 cube layers, 13 725 particles in the quarter model; 460 s on 2 cores shared with other
work). It runs to the scene's end time, 101 us: theory.md §9.3 judges a plate
outcome no earlier than 100 us after impact, and a perforation seen earlier is not the outcome
(the Johnson-Cook cube at 1200 m/s at 0.24 mm was perforated in its 30 and 35 us dumps and held
from 40 us on: docs/studies/v50_searches.md, "Result: revision 2").
At 101 us the through material moves away from the plate (relative to its centre of mass,
revision 3), the plate's drift being no part of its residual velocity.

The tile (scenes/tile.xml, must not perforate) is not here: at its coarse level (0.45 mm) the
default scheme perforates it, against the seed (docs/results.md, "Known disagreements")."""
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _without_frames_and_slices(text: str) -> str:
    text = re.sub(r"<frames\b[^>]*/>", "", text)
    return re.sub(r"<slice\b[^>]*/>", "", text, flags=re.S)


def test_cube_perforates_the_plate_at_the_coarse_level(tmp_path):
    scene = tmp_path / "cube.xml"
    scene.write_text(_without_frames_and_slices((ROOT / "scenes" / "cube.xml").read_text()))
    out = tmp_path / "cube"
    result = subprocess.run([sys.executable, "-m", "taichi_sph", str(scene), "--dx", "0.576 mm",
                             "--out", str(out), "--quiet"],
                            capture_output=True, text=True,
                            timeout=1800)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["time"] >= 100e-6                  # judged when theory.md §9.3 judges
    plate = summary["perforation"]["plate"]
    assert plate["perforated"] is True
    assert 0 < plate["residual_velocity_relative"] < 1150
    drift = -plate["plate_centre_of_mass_velocity"][2]       # along the impact, -z
    assert plate["residual_velocity"] == pytest.approx(plate["residual_velocity_relative"] + drift)
    assert plate["hole_diameter"] > 5.76e-3          # at least the cube's edge
    energy = summary["energy"]
    assert abs(energy["final"] - energy["initial"]) < 1e-3 * energy["initial"]   # conservation
