"""Wall time per phase (solver/phases.py; summary.json's wall_seconds_by_phase):
nested phases are exclusive, and a run's phases and outputs add up to its wall time."""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from taichi_sph.solver.phases import SOLVER_PHASES, PhaseTimes

from conftest import TINY_IMPACT

ROOT = Path(__file__).resolve().parents[1]


def test_nested_phases_count_once():
    """An inner phase's time is not also its parent's: the sum is the wall time of the outer."""
    phases = PhaseTimes()
    start = time.perf_counter()
    with phases.phase("rates"):
        time.sleep(0.02)
        with phases.phase("grid"):
            time.sleep(0.03)
        time.sleep(0.01)
    elapsed = time.perf_counter() - start
    assert 0.03 <= phases.seconds["grid"] < 0.03 + 0.02
    assert 0.03 <= phases.seconds["rates"] < elapsed - 0.03 + 1e-9
    assert abs(phases.seconds["grid"] + phases.seconds["rates"] - elapsed) < 1e-3
    split = phases.summary(elapsed + 0.5)
    assert set(split) == {"solver", "outputs", "other"} and abs(split["other"] - 0.5) < 1e-3


def test_a_run_reports_where_its_time_went(tmp_path):
    xml = tmp_path / "tiny.xml"
    xml.write_text(f"""<scene name="tiny">
  <solver scheme="hybrid" end_time="2 us" precision="f32"/>
{TINY_IMPACT}  <output checkpoint_every="1 us"><particles every="1 us"/>
    <slice name="mid" type="plane" points="-5 0 -5 mm; 5 0 -5 mm; -5 0 5 mm" resolution="9 9"
           every="1 us" fields="density"/>
  </output>
</scene>""")
    result = subprocess.run([sys.executable, "-m", "taichi_sph", str(xml), "--out",
                             str(tmp_path / "out"), "--quiet"], capture_output=True, text=True,
                            cwd=ROOT, timeout=600)
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    split = summary["wall_seconds_by_phase"]
    for phase in ("grid", "rates", "integration", "constitutive", "health"):
        assert split["solver"][phase] > 0.0, phase
    assert set(split["solver"]) <= set(SOLVER_PHASES)
    assert {"particles", "slices", "checkpoint"} <= set(split["outputs"])
    total = sum(split["solver"].values()) + sum(split["outputs"].values()) + split["other"]
    assert abs(total - summary["wall_seconds"]) < 1e-6 * summary["wall_seconds"] + 1e-9
    assert "since_resume" not in summary   # only a resumed run has a part since its resume
    # what made it (output/provenance.py): this checkout's commit, this Taichi, this machine
    run_on = summary["run_on"]
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True)
    expected = head.stdout.strip() if head.returncode == 0 else None
    assert run_on["commit"] == expected and run_on["from_step"] == 0
    assert run_on["taichi"] == "1.7.4" and run_on["cpus"] == os.cpu_count()
    assert "run_on_earlier" not in summary
