"""tools/reproduce_seed.py without running anything: its experiments match the bundled scenes
(files, material names, the seed's outcome in physics.md §6), its commands switch the model of
exactly those materials, its table shows finished and missing runs, and the table of
docs/results.md is the one it makes from the committed summaries."""
import json
import os
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import reproduce_seed  # noqa: E402
from taichi_sph.scene.reader import load_scene  # noqa: E402
from taichi_sph.scene.units import parse_quantity  # noqa: E402


@pytest.mark.parametrize("name", sorted(reproduce_seed.EXPERIMENTS))
def test_experiment_matches_its_scene(name):
    experiment = reproduce_seed.EXPERIMENTS[name]
    scene = load_scene(ROOT / experiment.scene, dx=parse_quantity(experiment.levels["coarse"], "length"))
    assert set(experiment.materials) <= set(scene.materials)
    assert experiment.target in {b.name for b in scene.bodies}
    assert max(experiment.figure_times_us) * 1e-6 <= scene.solver.end_time
    coarse, fine = (parse_quantity(experiment.levels[k], "length") for k in ("coarse", "fine"))
    assert coarse >= 1.5 * fine * (1 - 1e-9)          # fine at least 1.5x finer than coarse


# the authoritative spec lives in shared/ beside the clone (CI has it; a user's clone may not)
PHYSICS_MD = Path(__file__).resolve().parents[2] / "shared/docs/physics.md"


def seed_outcomes_of_physics_md(text):
    """{scene: perforated} from the table of physics.md §6 (its last column, "result"): "no
    perforation" or "not ..." is False, any other "perforat..." True."""
    section = text.split("\n## 6.", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("|")]
    header = [cell.strip() for cell in rows[0].strip("|").split("|")]
    assert header[0] == "scene" and header[-1].startswith("result"), header
    outcomes = {}
    for row in rows[2:]:                                  # after the |---| separator line
        cells = [cell.strip() for cell in row.strip("|").split("|")]
        result = cells[-1].lower()
        assert "perforat" in result, f"physics.md §6: no outcome in '{cells[-1]}'"
        outcomes[cells[0]] = re.search(r"\b(no|not)\b", result) is None
    return outcomes


def test_seed_outcomes_are_those_of_physics_md():
    """Each experiment's `perforated` is the result column of the table in physics.md §6."""
    if not PHYSICS_MD.is_file():
        message = f"physics.md not found at {PHYSICS_MD} (shared/ is not beside the clone)"
        if os.environ.get("CI"):
            pytest.fail(message + "; CI must provide it")
        pytest.skip(message)
    expected = seed_outcomes_of_physics_md(PHYSICS_MD.read_text(encoding="utf-8"))
    outcomes = {n: e.perforated for n, e in reproduce_seed.EXPERIMENTS.items()}
    assert outcomes == expected


def test_command_switches_the_model_of_the_experiment_materials(tmp_path):
    argv = reproduce_seed.command("satellite", "fine", "riemann", "johnson-cook", tmp_path)
    text = " ".join(argv)
    assert "--dx 20 mm" in text and "solver.scheme=riemann" in text
    assert "iron.model=johnson-cook" in text and "plastic.model=johnson-cook" in text
    seed = " ".join(reproduce_seed.command("cube", "coarse", "hybrid", "seed", tmp_path))
    assert ".model=" not in seed


def test_command_names_the_backend_only_off_the_cpu(tmp_path):
    """The CPU runs' commands stay as the docs quote them; a GPU run says its backend."""
    cpu = reproduce_seed.command("tile", "third", "hybrid", "seed", tmp_path)
    cuda = reproduce_seed.command("tile", "third", "hybrid", "seed", tmp_path, "cuda")
    assert "--arch" not in cpu
    at = cuda.index("--arch")
    assert cuda[at + 1] == "cuda" and cuda[:at] + cuda[at + 2:] == cpu


def test_table_rows_for_done_and_missing_runs(tmp_path):
    summary = {"exit": "done", "particles": 100, "steps": 10, "time": 6e-5, "wall_seconds": 12.0,
               "energy": {"initial": 10.0, "final": 10.001},
               "perforation": {"plate": {"perforated": False, "penetration_depth": 0.0051,
                                         "bulge_height": 0.0033}},
               "bodies": {"plate": {"failed_fraction": 0.01}}}
    argv = reproduce_seed.command("tile", "coarse", "hybrid", "seed", tmp_path)
    done = reproduce_seed.record("tile", "coarse", "hybrid", "seed", tmp_path, argv, summary, 12.0, 0)
    missing = reproduce_seed.record("cube", "fine", "riemann", "seed", tmp_path, argv, None, None, None)
    assert done["agrees_with_seed"] and done["energy_drift"] == pytest.approx(1e-4)
    text = reproduce_seed.table([done, missing])
    assert "**not perforated** [1]" in text and "5.10" in text and "not run [2]" in text
    assert "python -m taichi_sph scenes/tile.xml --dx '0.45 mm'" in text
    assert "| 3.30 | –" in text                       # no timeline: no apex speed
    moving = reproduce_seed.table([{**done, "final_bulge_velocity": 68.3}])
    assert "| 3.30 (+68) |" in moving                   # still bulging at the end
    drifting = reproduce_seed.table([{**done, "final_bulge_velocity": 68.3,
                                      "final_bulge_velocity_relative": 2.0}])
    assert "| 3.30 (+2) |" in drifting                  # judged relative to the plate (§6)
    shell = {**done, "scene": "satellite", "final_bulge_velocity": 5.0}
    assert "(+5)" not in reproduce_seed.table([shell])  # a shell's cap is no bulge


def test_timeline_from_cache_and_last_figure_table(tmp_path):
    """A cached timeline of a run with the same number of steps is reused (no dumps needed);
    the last-figure table shows a perforated run, an arrested one with its bulge, and no
    bulge for the satellite's curved shell."""
    cached = {"first_perforated_time": 3e-5, "final_bulge_velocity": 68.0,
              "final_bulge_velocity_relative": 66.0,
              "at_last_figure": {"time": 2e-5, "perforated": False, "penetration_depth": 0.0067,
                                 "bulge_height": 0.0048, "plug_mass": 5.5e-4}}
    cache = {str(tmp_path): {"steps": 3136, "timeline": cached}}
    assert reproduce_seed.timeline("tile", tmp_path, 3136, cache) == cached
    rows = [{"scene": "tile", "level": "fine", "scheme": "hybrid", "model": "seed",
             "at_last_figure": cached["at_last_figure"]},
            {"scene": "cube", "level": "fine", "scheme": "hybrid", "model": "seed",
             "at_last_figure": {"time": 5e-5, "perforated": True, "penetration_depth": None,
                                "bulge_height": 0.003, "plug_mass": 0.002}},
            {"scene": "satellite", "level": "coarse", "scheme": "riemann", "model": "seed",
             "at_last_figure": {"time": 8e-4, "perforated": False, "penetration_depth": 1.0,
                                "bulge_height": 0.93, "plug_mass": 0.0}}]
    text = reproduce_seed.last_figure_table(rows)
    assert "| tile | fine | 20.8 µs | not, bulge 4.8 mm (20 µs) |" in text
    assert "| cube | fine | 51.8 µs | perforated (50 µs) |" in text
    assert "| satellite | coarse | 814.0 µs | – | – | not (800 µs) |" in text
    assert "| sphere |" not in text            # no run of it: no row


def test_disagreement_gallery_lists_existing_sheets_of_disagreeing_runs(tmp_path):
    """Only runs that disagree with the seed and whose sheet exists get an image line."""
    (tmp_path / "tile_fine_riemann_seed_plastic.png").write_bytes(b"png")
    rows = [{"scene": "tile", "level": "fine", "scheme": "riemann", "model": "seed",
             "status": "done", "perforated": True, "agrees_with_seed": False},
            {"scene": "cube", "level": "fine", "scheme": "riemann", "model": "seed",
             "status": "done", "perforated": True, "agrees_with_seed": True},
            {"scene": "sphere", "level": "fine", "scheme": "riemann", "model": "johnson-cook",
             "status": "done", "perforated": False, "agrees_with_seed": False}]
    text = reproduce_seed.disagreement_gallery(rows, tmp_path)
    assert "[1] tile, fine, riemann + seed: perforated" in text
    assert "(results/tile_fine_riemann_seed_plastic.png)" in text
    assert "cube" not in text and "sphere" not in text     # agrees; no sheet
    assert reproduce_seed.disagreement_gallery(rows[1:], tmp_path) == ""


def test_campaigns_side_by_side_keep_each_others_records(tmp_path):
    """Two reproduce_seed.py processes writing one OUT/runs.json (one per core) each merge their
    runs into what is there now: neither overwrites the other's (the bug: the last to finish
    wrote only the records it had read at its start plus its own)."""
    path = tmp_path / "runs.json"
    reproduce_seed.save_records(path, {"cube/fine/hybrid/seed": {"status": "done"}})
    merged = reproduce_seed.save_records(path, {"satellite/fine/hybrid/seed": {"status": "done"}})
    assert set(merged) == {"cube/fine/hybrid/seed", "satellite/fine/hybrid/seed"}
    assert reproduce_seed.load_records(path) == merged
    again = reproduce_seed.save_records(path, {"cube/fine/hybrid/seed": {"status": "failed"}})
    assert again["cube/fine/hybrid/seed"] == {"status": "failed"} and len(again) == 2


@pytest.mark.parametrize("name", [n for n, e in sorted(reproduce_seed.EXPERIMENTS.items())
                                  if "third" in e.levels])
def test_the_third_level_keeps_whole_fragment_layers(name):
    """The third level is at least 1.5x finer than `fine`, and its fragment
    is made of whole layers: the same fragment volume (count x dx^3) as at the fine level."""
    experiment = reproduce_seed.EXPERIMENTS[name]
    volumes = {}
    for level in ("fine", "third"):
        dx = parse_quantity(experiment.levels[level], "length")
        scene = load_scene(ROOT / experiment.scene, dx=dx)
        [fragment] = [b for b in scene.bodies if b.role == "projectile"]
        volumes[level] = len(fragment.positions) * dx ** 3
    fine, third = (parse_quantity(experiment.levels[k], "length") for k in ("fine", "third"))
    assert fine >= 1.5 * third * (1 - 1e-9)
    assert volumes["third"] == pytest.approx(volumes["fine"], rel=1e-9)


@pytest.mark.parametrize("key", sorted(reproduce_seed.COMMITTED))
def test_each_committed_summary_is_a_finished_run_of_its_key(key):
    """A committed summary (seed_experiments.COMMITTED) finished, of the scene and scheme its key
    names, with the target the experiment judges."""
    name, level, scheme, model = key.split("/")
    experiment = reproduce_seed.EXPERIMENTS[name]
    assert level in experiment.levels and model in reproduce_seed.MODELS
    summary = json.loads((ROOT / reproduce_seed.COMMITTED[key]).read_text())
    assert summary["exit"] == "done" and summary["scene"] == name and summary["scheme"] == scheme
    assert experiment.target in summary["perforation"]


def test_the_table_of_results_md_is_the_committed_summaries(capsys):
    """`--committed` runs nothing and reads no OUT; docs/results.md holds exactly its table
    between the markers, so every number of that table is a committed file's (after a rerun:
    `python tools/reproduce_seed.py --committed --docs`)."""
    assert reproduce_seed.main(["--committed", "--out", "/nonexistent/seed"]) == 0
    block = capsys.readouterr().out
    assert block.count("**perforated**") + block.count("**not perforated**") == len(
        reproduce_seed.COMMITTED)
    assert "--out /nonexistent/seed/cube/coarse_hybrid_seed" in block
    assert not Path("/nonexistent").exists()
    reproduce_seed.main(["--committed"])
    block = capsys.readouterr().out
    text = (ROOT / "docs" / "results.md").read_text()
    from seed_tables import MARK_BEGIN, MARK_END
    assert MARK_BEGIN + "\n" + block.rstrip("\n") + "\n" + MARK_END in text, (
        "docs/results.md's table is not the committed summaries': "
        "python tools/reproduce_seed.py --committed --docs")
