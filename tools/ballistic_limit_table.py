#!/usr/bin/env python
"""The runs of a sweep or ballistic-limit folder as the Markdown table
docs/studies/v50_searches.md shows: one row per finished case, by impact speed, read from each
case's summary.json (so nothing is copied by hand), then V50, its bracket and the Lambert-Jonas
fit when DIR/ballistic_limit.json exists.

    python tools/ballistic_limit_table.py DIR [--target plate] [--vary fragment.velocity]

Columns: speed, outcome at the end time, residual velocity relative to the plate's centre of
mass with the absolute one in brackets (theory.md §9.3; the absolute one alone for a
run analysed before the relative one existed), hole, plug, bulge (its apex speed relative to
the plate's centre of mass), the plate's drift (its centre of mass velocity along the impact),
failed fractions (target / projectile), steps, wall seconds, dE/E0 and the commit that made
the run (summary.json's run_on; "-" before it existed). The fit line says which residual
velocity it was fitted to (ballistic_limit.json's `fit_velocity`).
"""
import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from taichi_sph.jobs.ballistic import FIT_VELOCITY_WORDS, RESULT  # noqa: E402
from taichi_sph.jobs.sweep import RESULTS_JSON  # noqa: E402

HEADER = ("| speed [m/s] | outcome | residual velocity relative to the plate (absolute) [m/s] | "
          "hole [mm] | plug [g] | "
          "bulge [mm] (apex relative to the plate [m/s]) | plate drift [m/s] | "
          "failed (target / projectile) | steps | wall [s] | dE/E₀ | commit |")


def _number(value, scale=1.0, digits=1, empty="–"):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return empty
    return f"{value * scale:.{digits}f}"


def speed_of(text: str) -> float:
    """The magnitude of a varied velocity as the sweep stores it ('1256 m/s', '0 0 -1256 m/s')."""
    numbers = [float(part) for part in str(text).split() if part not in ("m/s", "km/s")]
    scale = 1000.0 if "km/s" in str(text) else 1.0
    return scale * math.sqrt(sum(n * n for n in numbers))


def residual_cell(analysis: dict) -> str:
    """"153.2 (175.9)": the residual velocity relative to the plate (absolute) [m/s]; the
    absolute one alone for an analysis made before the relative one existed."""
    absolute, relative = analysis.get("residual_velocity"), analysis.get("residual_velocity_relative")
    return _number(absolute) if relative is None else f"{_number(relative)} ({_number(absolute)})"


def row_of(speed: float, summary: dict, target: str) -> str:
    """One table row of a finished case's summary.json."""
    analysis = (summary.get("perforation") or {}).get(target) or {}
    bodies = summary.get("bodies") or {}
    projectiles = [b for b, v in bodies.items() if v.get("role") == "projectile"]
    perforated = analysis.get("perforated")
    if perforated:
        outcome = "perforated"
    elif analysis.get("penetration_depth") is not None:
        outcome = f"not perforated (penetration {_number(analysis['penetration_depth'], 1e3, 2)} mm)"
    else:
        outcome = "not perforated"
    bulge = (f"{_number(analysis.get('bulge_height'), 1e3, 2)} "
             f"({_number(analysis.get('bulge_velocity_relative'), 1.0, 2)})")
    drift = (analysis.get("plate_centre_of_mass_velocity") or [None] * 3)[2]
    failed = (f"{_number((bodies.get(target) or {}).get('failed_fraction'), 100.0, 2)} % / "
              + ", ".join(f"{_number(bodies[p].get('failed_fraction'), 100.0, 1)} %"
                          for p in projectiles))
    energy = summary.get("energy") or {}
    initial, final = energy.get("initial"), energy.get("final")
    drift_energy = f"{(final - initial) / initial:+.1e}" if initial and final is not None else "–"
    commit = ((summary.get("run_on") or {}).get("commit") or "-")[:7]
    cells = [f"{speed:g}", outcome,
             residual_cell(analysis) if perforated else "–",
             _number(analysis.get("hole_diameter"), 1e3) if perforated else "–",
             _number(analysis.get("plug_mass"), 1e3, 2) if perforated else "–",
             bulge, _number(drift), failed, str(summary.get("steps")),
             _number(summary.get("wall_seconds"), 1.0, 0), drift_energy, commit]
    return "| " + " | ".join(cells) + " |"


def table(folder: Path, target: str, vary: str) -> list:
    """The table's lines for the finished cases of `folder` (a sweep's rows, results.json)."""
    try:
        rows = json.loads((folder / RESULTS_JSON).read_text())
    except (OSError, ValueError) as error:
        raise SystemExit(f"tools/ballistic_limit_table.py: cannot read {folder / RESULTS_JSON}: "
                         f"{error}")
    lines = []
    finished = [r for r in rows if r.get("status") == "done" and vary in r]
    for row in sorted(finished, key=lambda r: speed_of(r[vary])):
        try:
            summary = json.loads((folder / row["folder"] / "summary.json").read_text())
        except (OSError, ValueError):
            continue
        lines.append(row_of(speed_of(row[vary]), summary, target))
    return [HEADER, "|" + "---|" * HEADER.count(" | ") + "---|"] + lines


def verdict(folder: Path) -> list:
    """V50, bracket and fit of DIR/ballistic_limit.json (nothing when it is absent)."""
    try:
        result = json.loads((folder / RESULT).read_text())
    except (OSError, ValueError):
        return []
    lines = [f"V50 = {result['v50']:.1f} m/s, bracket {result['bracket'][0]:g}–"
             f"{result['bracket'][1]:g} m/s, {len(result.get('runs', []))} runs"]
    fit = result.get("fit") or {}
    if fit:
        lines.append(f"Lambert–Jonas: a = {fit['a']:.3f}, p = {fit['p']:.2f}, "
                     f"v_bl = {fit['v_bl']:.1f} m/s, rms {fit['rms']:.1f} m/s, of "
                     + FIT_VELOCITY_WORDS.get(result.get("fit_velocity"),
                                              "the absolute residual velocity"))
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="tools/ballistic_limit_table.py",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("dir", metavar="DIR", help="a sweep or ballistic-limit output folder")
    parser.add_argument("--target", default="plate", help="the target body (default plate)")
    parser.add_argument("--vary", default="fragment.velocity",
                        help="the varied value that is the impact speed (default fragment.velocity)")
    args = parser.parse_args(argv)
    folder = Path(args.dir)
    print("\n".join(table(folder, args.target, args.vary) + [""] + verdict(folder)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
