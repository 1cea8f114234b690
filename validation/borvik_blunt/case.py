"""Borvik et al. (2002): a blunt projectile perforating a 12 mm Weldox 460E plate.

The scene is `scene.xml` beside this file, the reference values and their sources are in
`reference.json`; docs/validation.md ("borvik_blunt") explains the case and the tolerances.

One level runs the scene at the speeds of reference.json's `speeds_over_ballistic_limit` (1.1
and 1.5 times the measured ballistic limit), each to the scene's end time in its own output
folder under out/validation/, and measures, from the run's summary.json (the judgement of
theory.md §9.3 at the end time), the residual velocity of the material through the plate
relative to the plate (`residual_velocity_relative`, 0 when not perforated), the plug's mass and
the hole. From the particle dumps (`analyze --history`) it checks that the relative residual
velocity has settled: the last two dumps agree within the `run` tolerances of reference.json.
The V50 is a search over many runs: `ballistic-limit` (docs/validation.md gives the command).
"""
from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCENE = HERE / "scene.xml"
REFERENCE = HERE / "reference.json"
ROOT = HERE.parents[1]
OUT = ROOT / "out" / "validation"
PLATE_THICKNESS = 12e-3                       # m
RESOLUTIONS = {"coarse": 12, "fine": 20}      # particles through the plate's thickness
TARGET = "plate"


def load_reference(path: Path = REFERENCE) -> dict:
    return json.loads(Path(path).read_text())


def spacing(resolution: str, through_thickness: int | None = None) -> float:
    """Lattice spacing of a level (or of `through_thickness` particles through the plate)."""
    return PLATE_THICKNESS / (through_thickness or RESOLUTIONS[resolution])


def build(resolution: str, speed: float, overrides=(), through_thickness: int | None = None,
          scene_path: Path = SCENE):
    """The scene at a level, the projectile at `speed` [m/s] along -z."""
    from taichi_sph.scene import load_scene
    return load_scene(scene_path, dx=spacing(resolution, through_thickness),
                      overrides=[f"projectile.velocity=0 0 {-speed:.6g} m/s", *overrides])


def settled(history: list, change: float, fraction: float) -> bool:
    """Whether the relative residual velocity of the last two dumps agrees within
    max(change, fraction x the last value) (two dumps at least, both decided alike)."""
    if len(history) < 2:
        return False
    last, before = history[-1], history[-2]
    if bool(last["perforated"]) != bool(before["perforated"]):
        return False
    v_last = last.get("residual_velocity_relative") or 0.0
    v_before = before.get("residual_velocity_relative") or 0.0
    return abs(v_last - v_before) <= max(change, fraction * abs(v_last))


def measure(out_dir: Path, reference: dict) -> dict:
    """The judgement of one finished run (summary.json) and its settling (the dumps)."""
    from taichi_sph.runs.analysis import analyze_history
    summary = json.loads((Path(out_dir) / "summary.json").read_text())
    judged = summary["perforation"][TARGET]
    history = analyze_history(out_dir).get(TARGET, [])
    run = reference["run"]
    return {"perforated": bool(judged["perforated"]),
            "residual_velocity_relative": float(judged.get("residual_velocity_relative") or 0.0),
            "residual_velocity": float(judged.get("residual_velocity") or 0.0),
            "plug_mass": judged.get("plug_mass"), "hole_diameter": judged.get("hole_diameter"),
            "penetration_depth": judged.get("penetration_depth"),
            "time": float(judged["time"]),
            "settled": settled(history, run["settled_change_m_s"], run["settled_change_fraction"]),
            "history": [{"time": h["time"], "perforated": bool(h["perforated"]),
                         "residual_velocity_relative": h.get("residual_velocity_relative")}
                        for h in history],
            "steps": summary["steps"], "wall_seconds": summary["wall_seconds"],
            "energy_error": (summary["energy"]["final"] - summary["energy"]["initial"])
            / summary["energy"]["initial"]}


def run(resolution: str, arch: str = "cpu", overrides=(), log=print,
        through_thickness: int | None = None, out: Path = OUT) -> dict:
    """Run the level's speeds and return the measured values (run.py's record)."""
    from taichi_sph.runs import runner
    reference = load_reference()
    v_bl = reference["test"]["ballistic_limit"]
    label = resolution if through_thickness is None else f"n{through_thickness}"
    measured, runs, notes = {}, {}, []
    for factor in reference["speeds_over_ballistic_limit"]:
        speed = factor * v_bl
        scene = build(resolution, speed, overrides, through_thickness)
        folder = Path(out) / f"borvik_blunt_{label}_{factor:g}"
        log(f"  {speed:.2f} m/s ({factor:g} x the measured limit), dx = "
            f"{scene.bodies[0].dx * 1e3:.3f} mm, {scene.particle_count()} particles -> {folder}")
        code = runner.run(scene, folder, arch=arch, quiet=True)
        if code != 0:
            raise RuntimeError(f"the run in {folder} ended with exit code {code}")
        result = measure(folder, reference)
        runs[f"{factor:g}"] = {"speed": speed, "folder": str(folder), **result}
        measured[f"residual_velocity_{factor:g}"] = result["residual_velocity_relative"]
        if not result["settled"]:
            notes.append(f"{speed:.1f} m/s: the relative residual velocity had not settled at "
                         f"{result['time'] * 1e6:.0f} us (docs/validation.md)")
        log(f"    perforated {result['perforated']}, residual velocity relative to the plate "
            f"{result['residual_velocity_relative']:.1f} m/s, plug "
            f"{(result['plug_mass'] or 0.0) * 1e3:.1f} g, settled {result['settled']}")
    return {"measured": measured, "runs": runs, "notes": notes}
