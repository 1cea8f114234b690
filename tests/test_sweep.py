"""Parameter sweeps on Dask (taichi_sph/sweep.py) and the ballistic-limit search and fit
(taichi_sph/ballistic.py): the case expansion, a real sweep of tiny cases on a LocalCluster of 2
workers (rows, a bad case failing alone, resuming), the Lambert-Jonas fit on synthetic data with
known constants, and the bracketing search on a synthetic monotone outcome."""
import json
import subprocess
import sys

import numpy as np
import pytest

from taichi_sph import ballistic, sweep
from taichi_sph.errors import InputError

from conftest import TINY_IMPACT

TINY = f"""<scene name="tiny">
  <solver scheme="hybrid" end_time="0.3 us" precision="f32"/>
{TINY_IMPACT}  <output every="0.3 us"><particles every="0.3 us"/></output>
</scene>
"""


def test_spec_forms():
    assert sweep.parse_spec("f.velocity", "600:1400:5 m/s") == [
        "600 m/s", "800 m/s", "1000 m/s", "1200 m/s", "1400 m/s"]
    assert sweep.parse_spec("p.size", "40 40 6 mm; 40 40 8 mm") == ["40 40 6 mm", "40 40 8 mm"]
    assert sweep.parse_spec("solver.beta", "0.25,0.5") == ["0.25", "0.5"]
    assert sweep.parse_spec("f.velocity", "700 m/s") == ["700 m/s"]
    for bad in ("600:1400 m/s", "1:2:0", "a:b:3"):
        with pytest.raises(InputError, match="start:stop:count"):
            sweep.parse_spec("f.velocity", bad)


def test_a_speed_follows_the_scene_direction():
    assert sweep.along_scene_vector("f.velocity", "800 m/s", "0 0 -1150 m/s") == "0 0 -800 m/s"
    assert sweep.along_scene_vector("f.velocity", "10", "3 4 0 m/s") == "6 8 0"
    assert sweep.along_scene_vector("f.velocity", "0 0 -5 m/s", "0 0 -1 m/s") == "0 0 -5 m/s"
    with pytest.raises(InputError, match="zero"):
        sweep.along_scene_vector("f.velocity", "800 m/s", "0 0 0 m/s")


def test_expansion_is_the_cartesian_product_with_one_folder_each(tmp_path):
    scene = tmp_path / "tiny.xml"
    scene.write_text(TINY)
    cases = sweep.expand(str(scene), ["fragment.velocity=100:300:3 m/s", "solver.beta=0.25,0.5"],
                         [], None)
    assert len(cases) == 6 and len({c.folder for c in cases}) == 6
    assert all(not c.error for c in cases)
    assert cases[0].overrides == ("fragment.velocity=0 0 -100 m/s", "solver.beta=0.25")
    bad = sweep.expand(str(scene), ["fragment.density=1,2"], [], None)
    assert all("density" in c.error for c in bad)


def test_sweep_on_a_local_cluster_with_a_bad_case_and_a_rerun(tmp_path):
    scene = tmp_path / "tiny.xml"
    scene.write_text(TINY)
    out = tmp_path / "sweep"
    command = [sys.executable, "-m", "taichi_sph", "sweep", str(scene), "--out", str(out),
               "--vary", "fragment.velocity=100 m/s; 300 m/s; 0 0 -fast m/s", "--workers", "2",
               "--threads-per-case", "1"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert result.returncode == 1, result.stderr        # one case failed: the sweep says so
    rows = json.loads((out / "results.json").read_text())
    assert len(rows) == 3
    failed = [r for r in rows if r["status"] == "failed"]
    done = [r for r in rows if r["status"] == "done"]
    assert len(failed) == 1 and "fast" in failed[0]["error"]
    assert len(done) == 2 and all(r["plate.perforated"] is False for r in done)
    assert all(r["particles"] == 320 and r["steps"] > 0 for r in done)
    # the varied value stays in its column (a body's final velocity has its own)
    assert sorted(r["fragment.velocity"] for r in done) == ["100 m/s", "300 m/s"]
    assert all(len(r["fragment.final_velocity"]) == 3 for r in done)
    assert (out / "results.csv").read_text().count("\n") == 4
    assert "3 cases" in result.stdout and "LocalCluster of 2 worker" in result.stdout
    stamps = {r["folder"]: (out / r["folder"] / "summary.json").stat().st_mtime for r in done}
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert "3 cases: 1 with bad input, 2 finished before, 0 to run" in again.stdout, again.stdout
    for folder, stamp in stamps.items():
        assert (out / folder / "summary.json").stat().st_mtime == stamp   # not rerun


def test_lambert_jonas_fit_recovers_known_constants():
    """Synthetic residual velocities of a = 0.9, p = 2.4, v_bl = 640 m/s (with 1 % noise)."""
    rng = np.random.default_rng(4)
    speeds = np.linspace(500, 1500, 15)
    residual = ballistic.lambert_jonas(speeds, 0.9, 2.4, 640.0)
    noisy = residual * (1 + 0.01 * rng.standard_normal(speeds.size))
    fit = ballistic.fit_lambert_jonas(speeds, noisy, v_bl_bounds=(500.0, 700.0))
    assert fit["v_bl"] == pytest.approx(640.0, abs=8.0)
    assert fit["p"] == pytest.approx(2.4, rel=0.1)
    assert fit["a"] == pytest.approx(0.9, rel=0.03)
    exact = ballistic.fit_lambert_jonas(speeds, residual, v_bl_bounds=(500.0, 700.0))
    assert exact["v_bl"] == pytest.approx(640.0, abs=0.5) and exact["rms"] < 0.5


@pytest.mark.parametrize("parallel", [1, 2, 4])
def test_bracketing_search_finds_a_monotone_threshold(parallel):
    threshold, calls = 873.3, []

    def evaluate(speeds):
        calls.append(list(speeds))
        assert len(speeds) <= max(2, parallel)
        return [v >= threshold for v in speeds]

    found = ballistic.bracket_search(evaluate, 500.0, 1500.0, 10.0, parallel)
    assert found["high"] - found["low"] <= 10.0
    assert found["low"] < threshold <= found["high"]
    assert abs(found["v50"] - threshold) <= 5.0 and found["non_monotone"] == []
    if parallel == 1:                     # plain bisection: 1000 -> 10 m/s in 7 halvings
        assert len(calls) == 1 + 7


def test_search_refuses_a_range_that_does_not_bracket():
    with pytest.raises(InputError, match="does not bracket"):
        ballistic.bracket_search(lambda s: [True for _ in s], 500.0, 1500.0, 10.0)


def test_summary_flags_runs_that_ended_before_their_outcome(tmp_path):
    """Not perforated while the fragment still moves into the (free) plate faster than 5 % of the
    impact speed, or the plate's bulge apex still moves out that fast: undecided. A fragment
    moving with the plate, or bouncing back, over a plate at rest, is decided. The rows are made
    by sweep.flatten from run summaries, as the sweep makes them."""
    import argparse
    scene = tmp_path / "tiny.xml"
    scene.write_text(TINY)        # fragment velocity 0 0 -500 m/s: impact direction -z

    def row(speed, perforated, fragment_vz, plate_vz, residual=0.0, bulge_velocity=0.0):
        analysis = {"perforated": perforated, "residual_velocity": residual,
                    "bulge_velocity": None if perforated else bulge_velocity,
                    "penetration_velocity": None if perforated else bulge_velocity}
        summary = {"bodies": {"fragment": {"velocity": [0.0, 0.0, fragment_vz], "role": "projectile"},
                              "plate": {"velocity": [0.0, 0.0, plate_vz], "role": "target"}},
                   "perforation": {"plate": analysis}}
        case = sweep.Case(overrides=(), values={"fragment.velocity": f"{speed:g} m/s"},
                          folder=f"f{speed:g}")
        return sweep.flatten(case, {"status": "done", "summary": summary})

    runs = {100.0: row(100.0, False, -9.7, -5.0), 200.0: row(200.0, False, 30.0, -1.0),
            450.0: row(450.0, False, -10.0, -8.0, bulge_velocity=31.0),
            537.5: row(537.5, False, -112.9, -23.6), 600.0: row(600.0, True, -150.0, -20.0, 140.0),
            900.0: row(900.0, True, -300.0, -20.0, 290.0)}
    assert runs[537.5]["fragment.velocity"] == "537.5 m/s"   # the varied value, not overwritten
    args = argparse.Namespace(scene=str(scene), vary="fragment.velocity", overrides=[],
                              tolerance="25 m/s")
    found = {"v50": 568.75, "low": 537.5, "high": 600.0, "rounds": 4, "non_monotone": []}
    result = ballistic.summarize(found, runs, "plate", args)
    assert result["undecided"] == [450.0, 537.5]
    assert [r["residual_velocity"] for r in result["runs"]] == [0.0, 0.0, 0.0, 0.0, 140.0, 290.0]
    assert 537.5 <= result["fit"]["v_bl"] <= 600.0
