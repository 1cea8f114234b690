"""tools/v50_campaign.py without running a search: every search reads (scene, overrides,
spacing), each fine search has a coarse counterpart with the same settings at a coarser spacing,
and the table reads a search's ballistic_limit.json."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from taichi_sph.scene.reader import load_scene
from taichi_sph.scene.units import parse_quantity

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import v50_campaign  # noqa: E402


@pytest.mark.parametrize("name", sorted(v50_campaign.SEARCHES))
def test_every_search_reads(name):
    search = v50_campaign.SEARCHES[name]
    overrides = [value for flag, value in zip(search.sets[::2], search.sets[1::2])]
    assert all(flag == "--set" for flag in search.sets[::2])
    scene = load_scene(ROOT / search.scene, overrides=overrides, generate=False,
                       dx=parse_quantity(search.dx, "length"))
    assert any(b.role == "projectile" for b in scene.bodies)
    low, high = (parse_quantity(f"{v} m/s", "velocity") for v in search.range.split()[0].split(":"))
    assert 0 < low < high
    if search.coarse:
        coarse = v50_campaign.SEARCHES[search.coarse]
        assert coarse.sets == search.sets and coarse.scene == search.scene
        assert parse_quantity(coarse.dx, "length") >= 1.5 * parse_quantity(search.dx, "length")


def test_list_and_table(tmp_path):
    listed = subprocess.run([sys.executable, str(ROOT / "tools" / "v50_campaign.py"), "--list",
                             "--out", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert listed.returncode == 0, listed.stderr
    assert listed.stdout.count("ballistic-limit") == len(v50_campaign.SEARCHES)
    assert "--widen 3" in listed.stdout
    for name, v50 in (("cube_jc_coarse", 1378.1), ("cube_jc_fine", 1247.2)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "ballistic_limit.json").write_text(json.dumps(
            {"v50": v50, "bracket": [v50 - 9, v50 + 9], "runs": [{}] * 6}))
    text = v50_campaign.table(tmp_path)
    fine = [line for line in text.splitlines() if line.startswith("| cube_jc_fine ")]
    assert fine and "| 1247.2 |" in fine[0] and "| -9.5 % |" in fine[0]
    assert "| tile_seed_coarse | 0.45 mm | the scene's | – |" in text
