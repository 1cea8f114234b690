#!/usr/bin/env python
"""The ballistic limits (V50) of docs/studies/v50_searches.md and docs/studies/sensitivity.md, as
one resumable campaign: the tile and the cube with each material model at the coarse and fine
levels (do the two levels agree within 5 %?), and the coarse tile's V50 with the failure length,
the triaxiality cut-off and contact friction changed one at a time. Each search is `python -m taichi_sph ballistic-limit` with
`--widen`, so a first guess of the range that misses is extended, not rerun by hand.

    python tools/v50_campaign.py --list                       # the searches and their commands
    python tools/v50_campaign.py --only tile_seed_coarse      # run some (names as --list shows)
    python tools/v50_campaign.py --table-only                 # V50s of what OUT holds

Each search writes OUT/NAME (its cases, results.csv, ballistic_limit.json); finished cases are
reused, interrupted ones continue from their checkpoints. The table gives each V50, its bracket,
and for a fine search the change from its coarse counterpart. Long: a coarse tile case takes
about 30 min on one thread of the 2-vCPU machine of docs/performance.md, a fine tile about
1.4 h on both; each search 4 to 8 cases. Not part of the test suite.
"""
from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
JOHNSON_COOK = ("--set", "steel20.model=johnson-cook", "--set", "steel09g2s.model=johnson-cook")


def _both_steels(attribute: str, value: str) -> tuple:
    return ("--set", f"steel20.{attribute}={value}", "--set", f"steel09g2s.{attribute}={value}")


@dataclass(frozen=True)
class Search:
    scene: str                  # scene file, relative to the repository root
    dx: str                     # the level's lattice spacing
    range: str                  # first guess of the bracket (--widen extends it)
    sets: tuple = field(default=())
    coarse: str | None = None   # the coarse search a fine one is compared with
    note: str = ""


# ranges: from the runs of docs/studies/v50_searches.md (the coarse Johnson-Cook cube's: that of
# its revision-3 search; the fine seed-model tile perforates at 1200 m/s; the fine Johnson-Cook
# tile's: around its coarse V50 less the cube's 9.5 % fall with refinement, ...); each note:
# the V50 the search gave, and under which revision of the physics
SEARCHES = {
    "cube_jc_coarse": Search("scenes/cube.xml", "0.576 mm", "1300:1450 m/s", JOHNSON_COOK,
                             note="revision 3: 1437.5 m/s"),
    "cube_jc_fine": Search("scenes/cube.xml", "0.36 mm", "1150:1309 m/s", JOHNSON_COOK,
                           coarse="cube_jc_coarse", note="revision 2: 1247.2 m/s"),
    "tile_seed_coarse": Search("scenes/tile.xml", "0.45 mm", "1000:1200 m/s",
                               note="revision 2: 1122.2 m/s"),
    "tile_seed_fine": Search("scenes/tile.xml", "0.3 mm", "1000:1066 m/s", coarse="tile_seed_coarse",
                             note="revision 2: 1033.0 m/s (975, 1000 held first)"),
    "tile_jc_coarse": Search("scenes/tile.xml", "0.45 mm", "1500:1800 m/s", JOHNSON_COOK,
                             note="revision 2: 1762.5 m/s"),
    "tile_jc_fine": Search("scenes/tile.xml", "0.3 mm", "1575:1650 m/s", JOHNSON_COOK,
                           coarse="tile_jc_coarse",
                           note="first guess: 1762.5 x 0.905-0.921 (the cube's and seed tile's fine/coarse); "
                                "revision 2: 1659.4 m/s (1575, 1650 held; 1668.75, 1687.5, 1725 perforated)"),
    # the sensitivity searches' ranges (docs/studies/sensitivity.md): first guesses from the
    # 1200 m/s runs by tools/studies/lambert_jonas_estimate.py (the cut-off's widened once, to 910)
    "tile_seed_coarse_l0.8": Search("scenes/tile.xml", "0.45 mm", "1088.89:1111.11 m/s",
                                    _both_steels("failure_length", "0.8 mm"),
                                    note="revision 2: 1100.0 m/s"),
    "tile_seed_coarse_l2.4": Search("scenes/tile.xml", "0.45 mm", "1125:1175 m/s",
                                    _both_steels("failure_length", "2.4 mm"),
                                    note="revision 2: 1162.5 m/s"),
    "tile_seed_coarse_no_cutoff": Search("scenes/tile.xml", "0.45 mm", "960:1010 m/s",
                                         _both_steels("failure_triaxiality_cutoff", "-inf"),
                                         note="revision 2: 947.5 m/s"),
    "tile_seed_coarse_friction0.1": Search("scenes/tile.xml", "0.45 mm", "1111.11:1133.33 m/s",
                                           ("--set", "solver.contact_friction=0.1"),
                                           note="revision 2: 1122.2 m/s"),
}


def command(name: str, out: Path, workers: int, threads: int, widen: int, tolerance: str) -> list:
    search = SEARCHES[name]
    return [sys.executable, "-m", "taichi_sph", "ballistic-limit", search.scene, "--dx", search.dx,
            "--vary", "fragment.velocity", "--range", search.range, "--tolerance", tolerance,
            "--widen", str(widen), "--out", str(out / name), "--workers", str(workers),
            "--threads-per-case", str(threads), *search.sets]


def result_of(out: Path, name: str) -> dict | None:
    try:
        return json.loads((out / name / "ballistic_limit.json").read_text())
    except (OSError, ValueError):
        return None


def table(out: Path) -> str:
    lines = ["| search | level (dx) | settings | V50 [m/s] | bracket [m/s] | runs | vs coarse |",
             "|---|---|---|---|---|---|---|"]
    for name, search in SEARCHES.items():
        result = result_of(out, name)
        settings = " ".join(a for a in search.sets if a != "--set") or "the scene's"
        if result is None:
            lines.append(f"| {name} | {search.dx} | {settings} | – | – | – | – |")
            continue
        low, high = result["bracket"]
        versus = "–"
        coarse = result_of(out, search.coarse) if search.coarse else None
        if coarse is not None:
            versus = f"{100.0 * (result['v50'] / coarse['v50'] - 1.0):+.1f} %"
        lines.append(f"| {name} | {search.dx} | {settings} | {result['v50']:.1f} | {low:g}–{high:g} "
                     f"| {len(result['runs'])} | {versus} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="tools/v50_campaign.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("out/v50"), help="campaign folder (default out/v50)")
    parser.add_argument("--only", nargs="+", choices=sorted(SEARCHES), help="run only these searches")
    parser.add_argument("--list", action="store_true", help="print each search's command and stop")
    parser.add_argument("--table-only", action="store_true", help="run nothing; tabulate OUT")
    parser.add_argument("--workers", type=int, default=2, help="cases at once (default 2)")
    parser.add_argument("--threads-per-case", type=int, default=1, help="threads of each case (default 1)")
    parser.add_argument("--widen", type=int, default=3, help="widening rounds allowed (default 3)")
    parser.add_argument("--tolerance", default="25 m/s", help="final bracket width (default 25 m/s)")
    args = parser.parse_args(argv)
    names = args.only or list(SEARCHES)
    if args.list:
        for name in names:
            note = f"  # {SEARCHES[name].note}" if SEARCHES[name].note else ""
            print(shlex.join(command(name, args.out, args.workers, args.threads_per_case,
                                     args.widen, args.tolerance)[1:]) + note)
        return 0
    failed = []
    if not args.table_only:
        for name in names:
            argv_search = command(name, args.out, args.workers, args.threads_per_case, args.widen,
                                  args.tolerance)
            print(f"{name}: {shlex.join(argv_search[1:])}", flush=True)
            if subprocess.run(argv_search, cwd=ROOT).returncode != 0:
                failed.append(name)
    text = table(args.out)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "table.md").write_text(text)
    print(text)
    if failed:
        print(f"failed: {', '.join(failed)} (their messages above)", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
