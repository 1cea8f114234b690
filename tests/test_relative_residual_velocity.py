"""The residual velocity relative to the plate (theory.md §9.3) carried through what
consumes the analysis: the `analyze` line, the sweep's rows, the ballistic-limit summary and its
Lambert-Jonas fit (of the relative velocity: a free plate's drift is no part of what came
through), and the tools that print or fit residual velocities. Results made before the
relative velocity existed keep working with their absolute one, and say so."""
import argparse
import json

import numpy as np
import pytest

from taichi_sph.jobs import ballistic, sweep
from taichi_sph.runs.analysis import perforation

from conftest import MATPLOTLIB_MISSING, importable, needs_tool, tool_module
from test_analysis import geometry, perforated_state
from test_sweep import TINY
from test_through_judgement import DRIFT, TIME, drifted

RELATIVE = (96 * 300 + 216 * 250) / (96 + 216)   # the plug and fragment of perforated_state


def drifting_perforation() -> dict:
    """The analysis of the plug and fragment through a plate drifting at 30 m/s along n."""
    return perforation(drifted(perforated_state(), DRIFT), geometry(), TIME)["plate"]


def test_analyze_line_shows_the_residual_velocity_relative_and_absolute():
    from taichi_sph.cli import _analysis_line
    result = drifting_perforation()
    line = _analysis_line("plate", result)
    assert (f"residual velocity {RELATIVE:.1f} m/s relative to the plate "
            f"({RELATIVE + DRIFT:.1f} m/s absolute)") in line
    old = {k: v for k, v in result.items() if k not in ("residual_velocity_relative", "rear_face_shift")}
    assert f"PERFORATED, residual velocity {RELATIVE + DRIFT:.1f} m/s of" in _analysis_line("plate", old)


def _row(speed, analysis):
    case = sweep.Case(overrides=(), values={"fragment.velocity": f"{speed:g} m/s"},
                      folder=f"f{speed:g}")
    summary = {"bodies": {"fragment": {"velocity": [0.0, 0.0, -speed / 4], "role": "projectile"},
                          "plate": {"velocity": [0.0, 0.0, -DRIFT], "role": "target"}},
               "perforation": {"plate": analysis}}
    return sweep.flatten(case, {"status": "done", "summary": summary})


def test_sweep_rows_carry_the_relative_residual_velocity_and_the_rear_face_shift():
    row = _row(900.0, drifting_perforation())
    assert row["plate.residual_velocity"] == pytest.approx(RELATIVE + DRIFT)
    assert row["plate.residual_velocity_relative"] == pytest.approx(RELATIVE)
    assert row["plate.rear_face_shift"] == pytest.approx(DRIFT * TIME)


def _summarized(tmp_path, rows):
    scene = tmp_path / "tiny.xml"
    scene.write_text(TINY)
    args = argparse.Namespace(scene=str(scene), vary="fragment.velocity", overrides=[],
                              tolerance="25 m/s")
    found = {"v50": 650.0, "low": 600.0, "high": 700.0, "rounds": 3, "non_monotone": []}
    return ballistic.summarize(found, rows, "plate", args)


SPEEDS = (600.0, 700.0, 850.0, 1000.0, 1200.0, 1500.0)


def _lambert_jonas_rows(with_relative=True, drift=25.0):
    """Runs whose residual velocities relative to the plate lie on a = 0.9, p = 2.4,
    v_bl = 640 m/s exactly; the plates drift at `drift` m/s along n, so the absolute ones are
    that much faster (the 600 m/s run held)."""
    rows = {}
    for v in SPEEDS:
        relative = float(ballistic.lambert_jonas(v, 0.9, 2.4, 640.0))
        analysis = {"perforated": relative > 0, "residual_velocity": relative + drift if relative else 0.0,
                    "bulge_velocity": None, "penetration_velocity": None}
        if with_relative:
            analysis["residual_velocity_relative"] = relative
        rows[v] = _row(v, analysis)
    return rows


def test_ballistic_limit_fits_the_residual_velocity_relative_to_the_plate(tmp_path):
    """The fit is of the relative velocities: it gives back the constants of the curve they lie
    on (a = 0.9, p = 2.4, v_bl = 640 m/s); the runs list both velocities and the result names
    the one fitted. The absolute ones, 25 m/s of drift above the curve, give other constants
    (p about 2.54): the frame is part of the fit."""
    result = _summarized(tmp_path, _lambert_jonas_rows())
    assert result["fit_velocity"] == "residual_velocity_relative"
    fit = result["fit"]
    assert fit["v_bl"] == pytest.approx(640.0, abs=0.1) and fit["rms"] < 0.01
    assert fit["a"] == pytest.approx(0.9, rel=1e-4) and fit["p"] == pytest.approx(2.4, abs=0.01)
    hits = [r for r in result["runs"] if r["perforated"]]
    assert all(r["residual_velocity"] == pytest.approx(r["residual_velocity_relative"] + 25.0)
               for r in hits)
    absolute = ballistic.fit_lambert_jonas(SPEEDS, [r["residual_velocity"] for r in result["runs"]],
                                           v_bl_bounds=(600.0, 700.0))
    assert abs(absolute["p"] - 2.4) > 0.1


def test_rows_analysed_before_the_relative_velocity_are_fitted_with_the_absolute_one(tmp_path):
    """A search that reuses runs analysed before revision 3 (no relative velocity in some rows)
    fits the absolute velocities of all its runs, never a mix of the two frames, and says so."""
    rows = _lambert_jonas_rows(with_relative=False, drift=0.0)
    rows.update({v: r for v, r in _lambert_jonas_rows().items() if v >= 1200.0})
    result = _summarized(tmp_path, rows)
    assert result["fit_velocity"] == "residual_velocity"
    assert [r["residual_velocity_relative"] for r in result["runs"]][:2] == [0.0, None]


def test_ballistic_limit_table_prints_both_residual_velocities(tmp_path):
    table = tool_module("ballistic_limit_table")
    summary = {"perforation": {"plate": drifting_perforation()}, "bodies": {}, "steps": 10}
    row = table.row_of(900.0, summary, "plate")
    assert f"| {RELATIVE:.1f} ({RELATIVE + DRIFT:.1f}) |" in row
    assert "relative to the plate (absolute)" in table.HEADER
    old = {"perforation": {"plate": {"perforated": True, "residual_velocity": 80.0}}, "steps": 1}
    assert "| 80.0 |" in table.row_of(900.0, old, "plate")
    (tmp_path / ballistic.RESULT).write_text(json.dumps(
        {"v50": 650.0, "bracket": [600.0, 700.0], "runs": [], "fit_velocity": "residual_velocity_relative",
         "fit": {"a": 0.9, "p": 2.4, "v_bl": 640.0, "rms": 0.1}}))
    assert "relative to the plate" in table.verdict(tmp_path)[1]


def test_seed_table_and_record_carry_the_relative_residual_velocity(tmp_path):
    reproduce_seed = tool_module("reproduce_seed")
    summary = {"perforation": {"plate": drifting_perforation()}, "energy": {}, "bodies": {},
               "particles": 1, "steps": 1, "time": TIME}
    record = reproduce_seed.record("cube", "coarse", "hybrid", "seed", tmp_path, ["x"], summary,
                                   1.0, 0)
    assert record["residual_velocity_relative"] == pytest.approx(RELATIVE)
    record.update(energy_drift=None, wall_s=1.0)
    text = reproduce_seed.table([record])
    assert f"| {RELATIVE:.0f} ({RELATIVE + DRIFT:.0f}) |" in text
    assert f"| {RELATIVE + DRIFT:.0f} |" in reproduce_seed.table(
        [{**record, "residual_velocity_relative": None}])      # a record made before it existed


def test_one_point_limit_takes_the_residual_velocity_the_baseline_was_fitted_to(capsys):
    estimate = tool_module("lambert_jonas_estimate")
    outcome = drifting_perforation()
    assert estimate.residual_of(outcome, "residual_velocity_relative", "s.json") == \
        pytest.approx(RELATIVE)
    assert estimate.residual_of(outcome, "residual_velocity", "s.json") == \
        pytest.approx(RELATIVE + DRIFT)
    old = {"residual_velocity": 80.0}
    assert estimate.residual_of(old, "residual_velocity_relative", "s.json") == 80.0
    assert "analysed before it existed" in capsys.readouterr().out


@needs_tool(importable("matplotlib"), MATPLOTLIB_MISSING)
def test_plot_draws_the_residual_velocity_that_was_fitted():
    plot = tool_module("plot_ballistic_limit")
    runs = [{"speed": 700.0, "perforated": True, "residual_velocity": 90.0,
             "residual_velocity_relative": 60.0}]
    _, relative, _ = plot._runs({"runs": runs, "fit_velocity": "residual_velocity_relative"})
    _, absolute, _ = plot._runs({"runs": runs})           # a search made before it existed
    assert relative.tolist() == [60.0] and absolute.tolist() == [90.0]
    assert np.all(np.isfinite(relative))
