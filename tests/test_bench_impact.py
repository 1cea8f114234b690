"""The impact case of the benchmark (taichi_sph/bench/impact.py): a checkpoint after impact is
written, resumed and timed, and the row says the physics was active in the timed window.

Kept small: the cube at 2 mm (303 particles), checkpoint at 8 us, 1 warm-up and 2 timed steps.
At that spacing no particle fails by 8 us with the presets' failure strains (D1 = 0.8 / 0.7),
so the test lowers D1 to 0.05: what is tested is that failed and plastic particles are counted
and reported at the start of the timed window, not the failure model."""
import json

import numpy as np
import pytest

from taichi_sph.bench import impact, shells

LOW_FAILURE_STRAIN = ["steel20.failure_strain=0.05", "steel09g2s.failure_strain=0.05"]
pytestmark = pytest.mark.filterwarnings("ignore:.*failure_length.*:UserWarning")  # 2 mm < l
ARGS = ["--case", "impact", "--dx", "2 mm", "--start-time", "8 us", "--steps", "2",
        "--warmup", "1", "--profile-calls", "0", "--no-isolate"]
ROW_KEYS = {"case", "scheme", "h_factor", "precision", "arch", "dx", "particles", "steps",
            "seconds", "particle_steps_per_s", "device_bytes_per_particle", "failed_fraction",
            "plastic_fraction", "max_plastic_strain", "start_time_s", "start_step",
            "checkpoint_s", "setup_s", "overrides"}


def test_impact_case_times_an_active_perforation(tmp_path, capsys):
    out = tmp_path / "impact.json"
    overrides = [arg for o in LOW_FAILURE_STRAIN for arg in ("--set", o)]
    assert shells.main(ARGS + overrides + ["--json", str(out)]) == 0
    printed = capsys.readouterr().out
    record = json.loads(out.read_text())
    (row,) = record["rows"]
    assert ROW_KEYS <= set(row), ROW_KEYS - set(row)
    assert row["case"] == "impact" and row["scheme"] == "hybrid" and row["h_factor"] == 1.3
    assert row["particles"] == 303 and row["steps"] == 2
    assert row["particle_steps_per_s"] > 0 and row["device_bytes_per_particle"] > 0
    assert row["start_time_s"] >= 8e-6 and row["start_step"] > 0    # resumed, not from t = 0
    assert 0 < row["failed_fraction"] < 1 and 0 < row["plastic_fraction"] <= 1
    assert row["non_finite_values"] == 0
    assert row["overrides"] == LOW_FAILURE_STRAIN
    assert "at the start of the timed window:" in printed and "impact" in printed


def test_checkpoint_resumes_to_the_state_it_was_taken_from(tmp_path):
    scene = impact.load_impact_scene(impact.DEFAULT_SCENE, 2e-3)
    made = impact.write_impact_checkpoint(scene, tmp_path, 2e-6)
    assert (tmp_path / "scene.xml").is_file() and (tmp_path / "checkpoint").is_dir()
    sim = impact.resume_impact_checkpoint(tmp_path)
    assert sim.n == made["particles"] and sim.step_count == made["steps"]
    assert sim.time == pytest.approx(2e-6, rel=1e-9)
    state = sim.read_state()
    assert np.max(np.abs(state["velocity"][:, 2])) > 100.0   # the fragment is still moving


def test_physics_activity_counts_failed_and_plastic_particles():
    state = {"failed": np.array([0, 1, 0, 0], np.int32),
             "plastic_strain": np.array([0.0, 0.4, 0.1, 0.0], np.float32)}
    activity = impact.physics_activity(state)
    assert activity["failed_fraction"] == 0.25
    assert activity["plastic_fraction"] == 0.5
    assert activity["max_plastic_strain"] == pytest.approx(0.4)


def test_shell_rows_keep_their_keys_and_gain_the_case(tmp_path):
    out = tmp_path / "shells.json"
    assert shells.main(["--schemes", "classic", "--h-factors", "1.5", "--dx", "0.008",
                       "--steps", "2", "--warmup", "1", "--profile-calls", "0", "--no-isolate",
                       "--json", str(out)]) == 0
    (row,) = json.loads(out.read_text())["rows"]
    assert row["case"] == "shells" and row["dx"] == 0.008
    assert {"particle_steps_per_s", "device_bytes_per_particle", "relative_energy_change",
            "peak_rss_bytes_per_particle"} <= set(row)


def test_set_is_refused_for_the_shell_case(capsys):
    assert shells.main(["--set", "solver.cfl=0.2", "--steps", "1"]) == 2
    assert "--case impact only" in capsys.readouterr().err


def test_quantity_arguments_take_units_or_si_numbers():
    assert impact.length_argument("1 mm") == pytest.approx(1e-3)
    assert impact.length_argument("0.002") == 0.002
    assert impact.time_argument("30 us") == pytest.approx(30e-6)
