"""Parameter sweeps on Dask (taichi_sph/jobs/sweep.py) and the ballistic-limit search and fit
(taichi_sph/jobs/ballistic.py): the case expansion, a real sweep of tiny cases on a LocalCluster of 2
workers (rows, a bad case failing alone, resuming), the Lambert-Jonas fit on synthetic data with
known constants, and the bracketing search on a synthetic monotone outcome."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_sph.jobs import ballistic, sweep
from taichi_sph.errors import InputError

from conftest import MATPLOTLIB_MISSING, TINY_IMPACT, importable, needs_tool, tool_module

ROOT = Path(__file__).resolve().parents[1]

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
    # each row says which code made it (summary.json's run_on: output/provenance.py)
    from taichi_sph.output.provenance import code_version
    assert all(r["commit"] == code_version()["commit"] for r in done)
    # the docs' table of the runs, read from the cases' summaries (tools/ballistic_limit_table.py)
    table = subprocess.run([sys.executable, str(ROOT / "tools" / "ballistic_limit_table.py"),
                            str(out)], capture_output=True, text=True, timeout=120)
    assert table.returncode == 0, table.stderr
    lines = [line for line in table.stdout.splitlines() if line.startswith("| ")]
    assert [line.split(" | ")[0] for line in lines[1:]] == ["| 100", "| 300"]
    steps = {r["fragment.velocity"]: r["steps"] for r in done}
    for line, speed in zip(lines[1:], ("100 m/s", "300 m/s")):
        cells = line.strip("| ").split(" | ")
        assert len(cells) == 12 and cells[1].startswith("not perforated (penetration ")
        assert cells[8] == str(steps[speed])
    # the plate's flow, damage and heating in each case (tools/studies/compare_levels.py); the energy
    # the plate took up is part of the fragment's initial kinetic energy (energy conservation)
    folders = {r["fragment.velocity"]: out / r["folder"] for r in done}
    compared = subprocess.run([sys.executable, str(ROOT / "tools" / "studies" / "compare_levels.py"),
                               "--time", "0.3 us", "--layers", "2"]
                              + [f"v{speed[:3]}={folders[speed]}" for speed in ("100 m/s", "300 m/s")],
                              capture_output=True, text=True, timeout=120)
    assert compared.returncode == 0, compared.stderr
    tables = compared.stdout.split("\n\n")
    rows_out = [line.strip("| ").split(" | ") for line in tables[0].splitlines()[2:]]
    assert [cells[0] for cells in rows_out] == ["v100", "v300"]
    absorbed = [float(cells[-3]) for cells in rows_out]
    assert all(0.0 < value < 1.0 for value in absorbed), absorbed
    # the plastic work (constant yield stress) is part of the internal energy: the rest >= 0
    for cells in rows_out:
        internal, work, other = (float(v) for v in cells[-3:])
        assert 0.0 <= work <= internal and other == pytest.approx(internal - work, abs=1.5e-3)
    # the heat by layer from the impact faces: target and projectile, layers + rest = all, and
    # the target's "all" is the first table's other heat
    layered = [line.strip("| ").split(" | ") for line in tables[-1].splitlines()
               if line.startswith("| v")]
    assert [(cells[0], cells[1]) for cells in layered] == [
        ("v100", "plate"), ("v100", "fragment"), ("v300", "plate"), ("v300", "fragment")]
    for cells in layered:
        assert cells[3] == "other heat"
        parts = [float(v) for v in cells[4:7]]
        assert sum(parts) == pytest.approx(float(cells[7]), abs=3e-4)
    assert [float(c[7]) for c in layered if c[1] == "plate"] == pytest.approx(
        [float(c[-1]) for c in rows_out], abs=1.5e-3)


def test_plastic_work_of_a_constant_yield_stress_by_hand():
    """tools/compare_levels.plastic_work: sum m Y eps_p / rho0 (two particles, by hand)."""
    module = tool_module("compare_levels")
    # 2 g at eps_p 0.5 and 1 g at 0.2, Y = 300 MPa, rho0 = 7500 kg/m3:
    # (2e-3 * 0.5 + 1e-3 * 0.2) * 3e8 / 7500 = 1.2e-3 * 4e4 = 48 J
    work = module.plastic_work([2e-3, 1e-3], [0.5, 0.2], 3.0e8, 7500.0)
    assert work.tolist() == pytest.approx([40.0, 8.0]) and work.sum() == pytest.approx(48.0)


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


def test_one_point_limit_inverts_the_lambert_jonas_curve():
    """tools/lambert_jonas_estimate.implied_limit: a point of a known curve gives back its v_bl
    (a = 0.9, p = 2.4, v_bl = 640 m/s); a residual velocity the curve cannot have is refused."""
    module = tool_module("lambert_jonas_estimate")
    for speed in (700.0, 1000.0, 1500.0):
        v_r = float(ballistic.lambert_jonas(speed, 0.9, 2.4, 640.0))
        assert module.implied_limit(speed, v_r, 0.9, 2.4) == pytest.approx(640.0, rel=1e-9)
    # a slower residual velocity at the same speed: a higher limit
    assert module.implied_limit(1000.0, 200.0, 0.9, 2.4) > 640.0
    with pytest.raises(ValueError, match="beyond the curve"):
        module.implied_limit(1000.0, 0.95 * 1000.0, 0.9, 2.4)



def test_curve_through_runs_at_several_speeds_keeps_p():
    """tools/lambert_jonas_estimate.limit_through: points of a known curve (a = 0.9, p = 2.4,
    v_bl = 640 m/s) give back its a and v_bl, through two points and by least squares through
    four; one speed, or residual velocities falling with the speed, are refused."""
    module = tool_module("lambert_jonas_estimate")
    speeds = [700.0, 850.0, 1000.0, 1500.0]
    residual = [float(ballistic.lambert_jonas(v, 0.9, 2.4, 640.0)) for v in speeds]
    for count in (2, 4):
        a, v_bl = module.limit_through(speeds[:count], residual[:count], 2.4)
        assert a == pytest.approx(0.9, rel=1e-9) and v_bl == pytest.approx(640.0, rel=1e-9)
    with pytest.raises(ValueError, match="two or more speeds"):
        module.limit_through([1000.0, 1000.0], [200.0, 210.0], 2.4)
    with pytest.raises(ValueError, match="do not fall on"):
        module.limit_through([1000.0, 1200.0], [200.0, 100.0], 2.4)

@needs_tool(importable("matplotlib"), MATPLOTLIB_MISSING)
def test_plot_of_several_searches_overlays_them(tmp_path):
    """tools/plot_ballistic_limit.py LABEL=DIR LABEL=DIR --dest PNG: one figure of both searches
    (here two hand-made ballistic_limit.json); several folders without --dest are refused."""
    module = tool_module("plot_ballistic_limit")
    folders = []
    for name, low in (("a", 900.0), ("b", 1000.0)):
        runs = [{"speed": low, "perforated": False, "residual_velocity": 0.0},
                {"speed": low + 25.0, "perforated": True, "residual_velocity": 40.0},
                {"speed": low + 100.0, "perforated": True, "residual_velocity": 90.0}]
        result = {"scene": "scenes/tile.xml", "target": "plate", "v50": low + 12.5, "rounds": 2,
                  "bracket": [low, low + 25.0], "runs": runs,
                  "fit": {"a": 0.2, "p": 2.2, "v_bl": low + 10.0}}
        (tmp_path / name).mkdir()
        (tmp_path / name / ballistic.RESULT).write_text(json.dumps(result))
        folders.append(f"label {name}={tmp_path / name}")
    dest = tmp_path / "both.png"
    assert module.main(folders + ["--dest", str(dest)]) == 0
    assert dest.stat().st_size > 1000
    with pytest.raises(SystemExit):
        module.main(folders)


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


@pytest.mark.parametrize("parallel", [1, 2])
@pytest.mark.parametrize("low, high, threshold", [(700.0, 900.0, 612.4),    # both ends perforate
                                                  (300.0, 500.0, 873.3),    # neither perforates
                                                  (100.0, 400.0, 37.0)])    # down towards 0 m/s
def test_widening_finds_a_threshold_outside_the_range(low, high, threshold, parallel):
    """--widen N: the side that lacks its outcome is extended, doubling the width each round,
    until the ends bracket the threshold; then the bisection goes on to the tolerance."""
    calls = []

    def evaluate(speeds):
        calls.append(list(speeds))
        assert all(v > 0 for v in speeds) and len(speeds) <= max(2, parallel)
        return [v >= threshold for v in speeds]

    found = ballistic.bracket_search(evaluate, low, high, 10.0, parallel, widen=6)
    assert found["low"] < threshold <= found["high"] and found["high"] - found["low"] <= 10.0
    assert 1 <= found["widened"] <= 6 and found["non_monotone"] == []
    # a widening round evaluates only speeds outside what was evaluated before
    for round_speeds in calls[1:1 + found["widened"]]:
        assert all(v < low or v > high for v in round_speeds)
    # too few rounds: the error says how far it got and how to go on
    with pytest.raises(InputError, match=r"nor after 1 widening rounds.*--widen N"):
        ballistic.bracket_search(lambda s: [v >= 5000.0 for v in s], low, high, 10.0, parallel,
                                 widen=1)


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


def _summarize_undecided(tmp_path, rows: dict) -> list:
    """The speeds that ballistic.summarize calls undecided, for rows of the TINY scene
    (impact direction -z; 5 % of the 500 m/s impact speed is 25 m/s)."""
    import argparse
    scene = tmp_path / "tiny.xml"
    scene.write_text(TINY)
    args = argparse.Namespace(scene=str(scene), vary="fragment.velocity", overrides=[],
                              tolerance="25 m/s")
    found = {"v50": 750.0, "low": 500.0, "high": 1000.0, "rounds": 1, "non_monotone": []}
    return ballistic.summarize(found, rows, "plate", args)["undecided"]


def _row_of(speed, bodies, analysis):
    summary = {"bodies": bodies, "perforation": {"plate": analysis}}
    case = sweep.Case(overrides=(), values={"fragment.velocity": f"{speed:g} m/s"},
                      folder=f"f{speed:g}")
    return sweep.flatten(case, {"status": "done", "summary": summary})


def test_undecided_rule_judges_speeds_relative_to_the_plate(tmp_path):
    """Rows as sweep.flatten makes them from run summaries. (a) A free plate drifting at 40 m/s
    along the impact with the fragment lodged in it: the absolute apex and leading-face speeds
    (40 m/s) are above 5 % of 500 m/s, the relative ones are 0: decided. (b) A plate recoiling
    at 30 m/s whose apex moves on at +5 m/s: absolute 5 m/s, relative 35 m/s: undecided.
    (c) The fragment moving into a plate at rest at 100 m/s, while the target body's mean
    velocity (failed crater lining moving with the fragment included) is close to the
    fragment's: relative to the plate, undecided."""
    drifting = _row_of(500.0, {"fragment": {"velocity": [0, 0, -40.0], "role": "projectile"},
                               "plate": {"velocity": [0, 0, -40.0], "role": "target"}},
                       {"perforated": False, "bulge_velocity": 40.0, "penetration_velocity": 40.0,
                        "bulge_velocity_relative": 0.0, "penetration_velocity_relative": 0.0,
                        "plate_centre_of_mass_velocity": [0.0, 0.0, -40.0]})
    recoiling = _row_of(501.0, {"fragment": {"velocity": [0, 0, 30.0], "role": "projectile"},
                                "plate": {"velocity": [0, 0, 30.0], "role": "target"}},
                        {"perforated": False, "bulge_velocity": 5.0, "penetration_velocity": -30.0,
                         "bulge_velocity_relative": 35.0, "penetration_velocity_relative": 0.0,
                         "plate_centre_of_mass_velocity": [0.0, 0.0, 30.0]})
    pushing = _row_of(502.0, {"fragment": {"velocity": [0, 0, -100.0], "role": "projectile"},
                              "plate": {"velocity": [0, 0, -90.0], "role": "target"}},
                      {"perforated": False, "bulge_velocity": 0.0, "penetration_velocity": 0.0,
                       "bulge_velocity_relative": 0.0, "penetration_velocity_relative": 0.0,
                       "plate_centre_of_mass_velocity": [0.0, 0.0, 0.0]})
    assert drifting["plate.bulge_velocity_relative"] == 0.0      # the column is in the row
    assert drifting["plate.plate_centre_of_mass_velocity"] == [0.0, 0.0, -40.0]
    rows = {500.0: drifting, 501.0: recoiling, 502.0: pushing}
    assert _summarize_undecided(tmp_path, rows) == [501.0, 502.0]


def test_a_plate_in_rigid_drift_analysed_and_judged_is_decided(tmp_path):
    """From particles to the verdict: a plate and the fragment lodged in it, every particle
    moving at 40 m/s along the impact, analysed (analysis.perforation), flattened into a sweep
    row and judged: not undecided. The same plate at rest whose apex layer moves out at 40 m/s
    is undecided."""
    from conftest import box_lattice
    from taichi_sph.runs.analysis import ImpactGeometry, perforation
    from taichi_sph.scene.description import Body
    dx = 1e-3
    plate = box_lattice([0, 0, -3 * dx], [30 * dx, 30 * dx, 6 * dx], dx)
    r = np.hypot(plate[:, 0], plate[:, 1])
    fragment = box_lattice([0, 0, 1 * dx], [6 * dx, 6 * dx, 6 * dx], dx)
    bodies = [Body("plate", "steel", np.zeros((0, 3)), dx, role="target"),
              Body("fragment", "steel", np.zeros((0, 3)), dx, role="projectile")]

    def state(plate_points, velocity):
        n = len(plate_points) + len(fragment)
        return {"position": np.concatenate([plate_points, fragment]), "velocity": velocity,
                "mass": np.full(n, 7850 * dx ** 3), "failed": np.zeros(n, dtype=np.uint8),
                "body": np.array([0] * len(plate_points) + [1] * len(fragment), dtype=np.int32)}

    initial_velocity = np.zeros((len(plate) + len(fragment), 3))
    initial_velocity[len(plate):] = (0, 0, -500.0)
    geometry = ImpactGeometry.from_initial(state(plate, initial_velocity), bodies)
    dome = plate.copy()
    dome[:, 2] -= 3 * dx * np.clip(1 - r / (10 * dx), 0, 1)
    drifting = np.tile([0, 0, -40.0], (len(plate) + len(fragment), 1))
    bulging = np.zeros_like(drifting)
    bulging[np.nonzero(-dome[:, 2] >= (-dome[:, 2]).max() - dx)[0]] = (0, 0, -40.0)
    rows = {}
    for speed, velocity in ((500.0, drifting), (501.0, bulging)):
        analysis = perforation(state(dome, velocity), geometry, 1e-4)["plate"]
        bodies_summary = {"fragment": {"velocity": list(velocity[len(plate):].mean(axis=0)),
                                       "role": "projectile"},
                          "plate": {"velocity": list(velocity[:len(plate)].mean(axis=0)),
                                    "role": "target"}}
        rows[speed] = _row_of(speed, bodies_summary, analysis)
    assert rows[500.0]["plate.bulge_velocity"] == pytest.approx(40.0)   # absolute: it moves
    assert _summarize_undecided(tmp_path, rows) == [501.0]


def test_ballistic_limit_refuses_a_negative_widen(tmp_path, capsys):
    """--widen N counts rounds: a negative count is bad input (exit 2), found before any run."""
    scene = tmp_path / "tiny.xml"
    scene.write_text(TINY)
    code = ballistic.main([str(scene), "--vary", "fragment.velocity", "--range", "100:300 m/s",
                           "--tolerance", "10 m/s", "--out", str(tmp_path / "out"),
                           "--widen", "-1"])
    assert code == 2 and "--widen -1: expected a number of rounds >= 0" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
