"""The Taylor bars' footprint measured again from final particle states, without a rerun.

    python tools/taylor_outline.py out/validation/taylor_bar_*_final.npz [--json FILE]

Each state is an .npz that `validation/run.py` writes for a Taylor-bar run
(out/validation/<case>_<label>_final.npz). For each it prints the validation's measures
(validation/taylor_bar/case.py: final length, footprint = 2 max r + dx of the face layer) and
the interpolated outline's (validation/taylor_bar/outline.py: the face's and the foot's
largest area-equivalent diameter), each with its error against the case's reference.json,
and (in the JSON) the outline's diameters at fixed heights above the anvil (HEIGHTS), which
compare levels at the same place.
States written before dx was stored in them take it from `--dx LABEL=METRES` or from the
validation result JSON of the same label in `--results` (default validation/results)."""
from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from validation.taylor_bar import case, outline  # noqa: E402

HEIGHTS = (0.5e-3, 1.0e-3, 1.5e-3, 2.0e-3, 3.0e-3)   # m above the wall: sections at fixed heights


def parse_name(path: Path) -> tuple[str, str]:
    """(case, label) of out/validation/<case>_<label>_final.npz."""
    stem = path.name.removesuffix("_final.npz")
    for name in ("taylor_bar_aluminium", "taylor_bar"):
        if stem.startswith(name + "_"):
            return name, stem[len(name) + 1:]
    raise SystemExit(f"{path}: not a Taylor-bar state (<case>_<label>_final.npz)")


def spacing(path: Path, state, label: str, name: str, given: dict, results: Path) -> float:
    if "dx" in state:
        return float(state["dx"])
    if label in given:
        return given[label]
    record = results / f"{name}_{label}.json"
    if record.exists():
        return float(json.loads(record.read_text())["run"]["dx"])
    raise SystemExit(f"{path}: no dx in the state; pass --dx {label}=METRES or --results DIR "
                     f"holding {record.name}")


def remeasure(path: Path, given: dict, results: Path) -> dict:
    name, label = parse_name(path)
    state = np.load(path)
    dx = spacing(path, state, label, name, given, results)
    wall_z = float(state["wall_z"]) if "wall_z" in state else case.WALL_Z
    reference = case.load_reference(ROOT / "validation" / name / "reference.json")["values"]
    lattice = case.measure(state["position"], dx, wall_z)
    shape = outline.measure(state["position"], state["mass"] / state["density"],
                            state["smoothing_length"], dx, wall_z)
    at = outline.section_diameters(state["position"], state["mass"] / state["density"],
                                   state["smoothing_length"], dx, wall_z, np.array(HEIGHTS))
    row = {"case": name, "label": label, "dx": dx, "particles": int(len(state["position"])),
           "state": str(path), **lattice, **shape,
           "section_diameters": {f"{z * 1e3:g} mm": float(d) for z, d in zip(HEIGHTS, at)}}
    for quantity, against in (("final_length", "final_length"),
                              ("footprint_diameter", "footprint_diameter"),
                              ("face_diameter", "footprint_diameter"),
                              ("largest_diameter", "footprint_diameter")):
        row[quantity + "_error"] = row[quantity] / reference[against] - 1.0
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("states", nargs="+", type=Path)
    parser.add_argument("--dx", action="append", default=[], metavar="LABEL=METRES")
    parser.add_argument("--results", type=Path, default=ROOT / "validation" / "results")
    parser.add_argument("--json", type=Path, help="write the rows here")
    args = parser.parse_args(argv)
    given = {}
    for item in args.dx:
        label, _, value = item.partition("=")
        given[label] = float(value)
    rows = [remeasure(path, given, args.results) for path in args.states]
    print(f"{'case':22s} {'label':28s} {'dx mm':>7s} {'L_f mm':>8s} {'err':>7s} "
          f"{'D_f mm':>8s} {'err':>7s} {'face mm':>8s} {'err':>7s} {'largest':>8s} {'err':>7s}")
    for r in rows:
        print(f"{r['case']:22s} {r['label']:28s} {r['dx'] * 1e3:7.4f} "
              f"{r['final_length'] * 1e3:8.3f} {r['final_length_error']:+7.2%} "
              f"{r['footprint_diameter'] * 1e3:8.3f} {r['footprint_diameter_error']:+7.2%} "
              f"{r['face_diameter'] * 1e3:8.3f} {r['face_diameter_error']:+7.2%} "
              f"{r['largest_diameter'] * 1e3:8.3f} {r['largest_diameter_error']:+7.2%}")
    if args.json:
        from validation.run import code_version
        args.json.write_text(json.dumps({
            "command": "python tools/taylor_outline.py "
                       + " ".join(argv if argv is not None else sys.argv[1:]),
            "run_on": code_version(),        # the measuring code's commit (the states' runs differ)
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
