"""Run the validation cases and compare them with their reference data.

    python validation/run.py [--case NAME] [--resolution coarse|fine|both|reduced] [--arch cpu]
                             [--results DIR] [--scheme NAME] [--particles-across-radius N]
                             [--set NAME.ATTRIBUTE=VALUE ...]

Cases (each in validation/<name>/ with its reference.json):
  taylor_bar            OFHC copper rod on a rigid anvil at 190 m/s vs the measured final length
                        and footprint diameter (Johnson & Cook 1983, as in Zerilli & Armstrong 1987)
  taylor_bar_aluminium  6061-T6 aluminium rod on a rigid anvil at 373 m/s, the same measurement
                        (Wilkins & Guinan 1973)
  elastic_plastic_wave  uniaxial-strain flyer-plate impact vs its analytic solution (precursor at
                        the Hugoniot elastic limit, plastic wave, final state)
  borvik_blunt          blunt steel projectile through 12 mm Weldox 460E at 1.1 and 1.5 x the
                        measured ballistic limit 184.5 m/s (Borvik et al. 2002): residual
                        velocity and plug (its V50: ballistic-limit, docs/validation.md)

Prints measured vs reference with the relative error and the verdict against the tolerance
(the tolerances are in each reference.json and explained in docs/validation.md), writes
validation/results/<case>_<resolution>.json (with the commit it ran on and whether tracked files
had uncommitted changes: "run_on"; the Taylor bars' final particle arrays go to
out/validation/<case>_<label>_final.npz, their interpolated outline to the JSON's "outline"),
and exits with status 1 if any quantity misses its
tolerance (2 if a run failed numerically). Cost on the 2-vCPU machine of docs/validation.md:
coarse about 0.5 (Taylor bar) + 1 (wave) minutes, fine about 5 + 1.5 minutes. --resolution
reduced runs only the wave, at the shorter level tests/test_validation_reduced.py asserts.

Diagnostics (not the validation itself): --scheme replaces the solver scheme of both cases
(default: the scenes' own, hybrid with beta = 0.5), --particles-across-radius sets the Taylor
bar's resolution directly, --set passes a scene override to the Taylor bars (their scenes are
XML files; `--set copper.jc_c=0`, `--set anvil.friction=0.1` as with the command line's --set)
and solver.NAME=VALUE to the wave. Their results go to <case>_<resolution>_<variant>.json, so they never
overwrite the results of the validation runs.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
STATE_DIR = ROOT / "out" / "validation"   # final particle states (not tracked: out/ is ignored)
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from validation.borvik_blunt import case as borvik_case  # noqa: E402
from validation.elastic_plastic_wave import case as wave_case  # noqa: E402
from validation.taylor_bar import case as taylor_case  # noqa: E402
from validation.taylor_bar_aluminium import case as taylor_aluminium_case  # noqa: E402

CASES = {"taylor_bar": taylor_case, "taylor_bar_aluminium": taylor_aluminium_case,
         "elastic_plastic_wave": wave_case, "borvik_blunt": borvik_case}
TAYLOR_CASES = ("taylor_bar", "taylor_bar_aluminium")   # --particles-across-radius
XML_CASES = TAYLOR_CASES + ("borvik_blunt",)          # scenes in XML: --set scene overrides
# cases a plain `--case all` leaves out: too long for it (the plate runs take hours on 2 cores)
NOT_IN_ALL = ("borvik_blunt",)
# how each quantity is printed: (scale, unit)
DISPLAY = {
    "final_length": (1e3, "mm"), "footprint_diameter": (1e3, "mm"),
    "precursor_speed": (1.0, "m/s"), "plastic_speed": (1.0, "m/s"),
    "hel_particle_velocity": (1.0, "m/s"), "final_particle_velocity": (1.0, "m/s"),
    "hel_stress": (1e-9, "GPa"), "final_stress": (1e-9, "GPa"),
    "residual_velocity_1.1": (1.0, "m/s"), "residual_velocity_1.5": (1.0, "m/s"),
}


def compare(measured: dict, reference: dict) -> list:
    """One row per toleranced quantity: value, reference, relative error, tolerance, verdict."""
    rows = []
    for name, tolerance in reference["tolerances"].items():
        value, expected = measured.get(name, float("nan")), reference["values"][name]
        error = (value - expected) / expected
        rows.append({"quantity": name, "measured": value, "reference": expected,
                     "relative_error": error, "tolerance": tolerance,
                     "passed": bool(math.isfinite(error) and abs(error) <= tolerance)})
    return rows


def machine() -> dict:
    """The machine record of the validation files (the keys they have always had), from
    taichi_sph.output.provenance."""
    from taichi_sph.output.provenance import machine_description, taichi_version
    info = machine_description()
    return {"cpu": info["cpu_model"], "cpus": info["cpus"], "platform": info["platform"],
            "python": info["python"], "taichi": taichi_version() or "unknown"}


def solver_options(overrides) -> dict:
    """The elastic-plastic wave's --set: only solver.NAME=VALUE (its scene is built in Python),
    the value converted to the type of the SolverSettings default."""
    import dataclasses
    from taichi_sph.scene.description import SolverSettings
    defaults_by_name = {f.name: f.default for f in dataclasses.fields(SolverSettings)}
    options = {}
    for override in overrides:
        name, _, value = override.partition("=")
        element, _, attribute = name.partition(".")
        if element != "solver" or attribute not in defaults_by_name:
            raise SystemExit(f"--set {override}: the elastic-plastic wave takes solver.NAME=VALUE "
                             f"with NAME one of {', '.join(defaults_by_name)}")
        default = defaults_by_name[attribute]
        options[attribute] = float(value) if isinstance(default, float) else value
    return options


def code_version(root: Path = ROOT) -> dict:
    """The commit the working tree is on and whether tracked files differ from it (git):
    taichi_sph.output.provenance.code_version of this checkout."""
    from taichi_sph.output.provenance import code_version as version_of
    return version_of(root)


def print_table(case: str, resolution: str, rows: list, wall_s: float):
    print(f"\n{case} / {resolution}  (wall {wall_s:.0f} s)")
    print(f"  {'quantity':24s} {'measured':>12s} {'reference':>12s} {'unit':5s} "
          f"{'rel. error':>10s} {'tolerance':>9s}  verdict")
    for row in rows:
        scale, unit = DISPLAY.get(row["quantity"], (1.0, ""))
        print(f"  {row['quantity']:24s} {row['measured'] * scale:12.4f} "
              f"{row['reference'] * scale:12.4f} {unit:5s} {row['relative_error']:+10.2%} "
              f"{row['tolerance']:9.0%}  {'pass' if row['passed'] else 'FAIL'}")


def save_final_state(arrays: dict, case: str, label: str, folder: Path = STATE_DIR) -> Path:
    """The run's final particle arrays as out/validation/<case>_<label>_final.npz (written
    atomically: output.files.atomic_write), so a new measure can be taken without a rerun."""
    from taichi_sph.output.files import atomic_write

    def write(temporary):
        with open(temporary, "wb") as handle:   # a handle: np.savez adds no suffix to it
            np.savez_compressed(handle, **arrays)
    path = folder / f"{case}_{label}_final.npz"
    atomic_write(path, write)
    return path


def case_options(name: str, args) -> tuple:
    """(keyword options of the case's run(), the words of its variant label) from the
    diagnostic flags --scheme, --set and --particles-across-radius."""
    options, variant = {}, []
    if args.scheme:
        variant.append(args.scheme)
        if name in XML_CASES:
            options["overrides"] = [f"solver.scheme={args.scheme}"]
        else:
            options["scheme"] = args.scheme
    if args.set and name in XML_CASES:
        options.setdefault("overrides", []).extend(args.set)
    elif args.set:
        options["solver_options"] = solver_options(args.set)
    if args.set:
        variant.extend("set-" + "".join(c if c.isalnum() or c in ".-" else "-" for c in o)
                       for o in args.set)
    if args.particles_across_radius and name in TAYLOR_CASES:
        variant.insert(0, f"n{args.particles_across_radius}")
        options["per_radius"] = args.particles_across_radius
    return options, variant


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", choices=sorted(CASES) + ["all"], default="all",
                        help="all: every case but " + ", ".join(NOT_IN_ALL))
    parser.add_argument("--resolution", choices=("coarse", "fine", "both", "reduced"),
                        default="coarse", help="reduced: the elastic-plastic wave's test-suite "
                        "level (docs/validation.md); the Taylor bar has none")
    parser.add_argument("--arch", default="cpu")
    parser.add_argument("--results", default=str(ROOT / "validation" / "results"),
                        help="folder for <case>_<resolution>.json (default validation/results)")
    parser.add_argument("--scheme", choices=("classic", "riemann", "viscosity", "hybrid"),
                        help="diagnostic: replace the solver scheme of every case")
    parser.add_argument("--particles-across-radius", type=int, metavar="N",
                        help="diagnostic: the Taylor bar's resolution (its --resolution is ignored)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME.ATTRIBUTE=VALUE",
                        help="diagnostic: a scene override for the Taylor bar; for the "
                             "elastic-plastic wave only solver.NAME=VALUE (repeatable)")
    args = parser.parse_args(argv)
    from taichi_sph.errors import NumericalFailure
    from taichi_sph.output.files import write_text

    cases = sorted(set(CASES) - set(NOT_IN_ALL)) if args.case == "all" else [args.case]
    levels = ("coarse", "fine") if args.resolution == "both" else (args.resolution,)
    if args.resolution == "reduced":
        cases = [name for name in cases if name == "elastic_plastic_wave"]
    out = Path(args.results)
    out.mkdir(parents=True, exist_ok=True)
    command = "python validation/run.py " + " ".join(argv if argv is not None else sys.argv[1:])
    summary, status = [], 0
    for name in cases:
        module = CASES[name]
        reference = module.load_reference()
        options, variant = case_options(name, args)
        for level in levels:
            if "per_radius" in options and level != levels[0]:
                continue   # one explicit resolution: run it once
            label = "_".join([level] + variant)
            if "per_radius" in options:
                label = "_".join(variant)
            print(f"running {name} / {label} ...", flush=True)
            code = code_version()   # before the run: what it ran on
            started, cpu_started = time.time(), time.process_time()
            try:
                result = module.run(level, arch=args.arch,
                                    log=lambda line: print(line, flush=True), **options)
            except NumericalFailure as failure:
                print(f"{name} / {label}: numerical failure: {failure}")
                summary.append((name, label, "numerical failure"))
                status = max(status, 2)
                continue
            wall_s, cpu_s = time.time() - started, time.process_time() - cpu_started
            final_state = result.pop("final_state", None)
            rows = compare(result["measured"], reference)
            passed = all(r["passed"] for r in rows) and not result.get("notes")
            record = {"case": name, "resolution": level if label == level else "custom",
                      "variant": label, "passed": passed, "comparison": rows,
                      "command": command, "wall_s": wall_s, "cpu_s": cpu_s,
                      "load_average": os.getloadavg(), "machine": machine(),
                      "date": datetime.datetime.now(datetime.timezone.utc).isoformat(
                          timespec="seconds"),
                      "run_on": code,
                      "reference_source": reference["source"], **result}
            path = out / f"{name}_{label}.json"
            write_text(path, json.dumps(record, indent=1, default=float) + "\n")
            print_table(name, label, rows, wall_s)
            for quantity, value in result.get("outline", {}).items():
                print(f"  outline (diagnostic): {quantity:18s} {value * 1e3:12.4f} mm")
            if final_state is not None:
                print(f"  wrote {save_final_state(final_state, name, label)}")
            for note in result.get("notes", []):
                print(f"  note: {note}")
            print(f"  wrote {path}")
            summary.append((name, label, "pass" if passed else "FAIL"))
            if not passed:
                status = max(status, 1)
    print("\nsummary: " + ", ".join(f"{c}/{r}: {v}" for c, r, v in summary))
    return status


if __name__ == "__main__":
    sys.exit(main())
