#!/usr/bin/env python
"""Rerun the seed's four experiments (theory.md §9.3) over schemes, material models and two
resolutions, tabulate the outcomes, and regenerate the table and figures of docs/results.md.

    python tools/reproduce_seed.py                      # everything: 4 x 3 x 2 x 2 = 48 runs
    python tools/reproduce_seed.py --default-only       # hybrid + seed model, both levels (8 runs)
    python tools/reproduce_seed.py --scene cube --level coarse --scheme riemann
    python tools/reproduce_seed.py --table-only         # rebuild table and figures from OUT
    python tools/reproduce_seed.py --committed --docs   # docs/results.md's table, from the
                                                        # committed summaries; runs nothing
    python tools/reproduce_seed.py --scene cube tile --level third --default-only   # cube ~1 h on 2 threads; tile GPU-sized
    python tools/reproduce_seed.py --scene tile --level third --default-only --arch cuda

Each run is `python -m taichi_sph SCENE --dx DX --out OUT/SCENE/LEVEL_SCHEME_MODEL --quiet
--set solver.scheme=SCHEME [--set MATERIAL.model=johnson-cook ...]`; its summary.json (with
`perforation`, docs/analysis.md) is the record. A run whose summary.json says it finished is not
run again unless --force, and one that stopped part-way goes on from its last checkpoint
(`--continue`), so an interrupted campaign resumes where it stopped. The records go to
OUT/runs.json; the table (markdown, one row per run, with the command of each row) goes to
OUT/table.md and, with --docs, replaces the block between the markers in docs/results.md;
figures (section-view frames at the seed's figure times, line-slice profiles along the impact
axis) go to OUT/figures/ and, with --docs, to docs/results/. With --committed nothing is run and
OUT is not read: the table is made from the summaries committed under docs/results/ (COMMITTED
in seed_experiments.py), each row's command the one that made it with OUT as its folder.

Long: on the 2-vCPU machine of docs/performance.md the 8 default runs take about an hour and
the whole table about five; not part of the test suite. Needs matplotlib (taichi_sph[tools]).
"""
from __future__ import annotations

import argparse
import datetime
import json
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
from taichi_sph.output import files as output  # noqa: E402  (atomic JSON writes, as for the run outputs)
from validation.run import machine  # noqa: E402  (the machine record of the validation files)
from taichi_sph.scene.defaults import ARCH_CHOICES, RUNTIME  # noqa: E402  (the CLI's --arch values, default)
TOOLS = ROOT / "tools"
if str(TOOLS) not in sys.path:  # the experiments and tables beside this script
    sys.path.insert(0, str(TOOLS))
from seed_experiments import (ALL_LEVELS, COMMITTED, DEFAULT, EXPERIMENTS, LEVELS,  # noqa: E402,F401
                              MODELS, SCHEMES, Experiment)
from seed_tables import (disagreement_gallery, last_figure_table, replace_block,  # noqa: E402,F401
                         table)


def overrides(name: str, scheme: str, model: str) -> list:
    """The --set values of one run."""
    sets = [f"solver.scheme={scheme}"]
    if model != "seed":
        sets += [f"{material}.model={model}" for material in EXPERIMENTS[name].materials]
    return sets


def command(name: str, level: str, scheme: str, model: str, out: Path,
            arch: str = RUNTIME["arch"]) -> list:
    """The run's argv; `--arch` only where it is not the CLI's default (cpu, docs/performance.md)."""
    experiment = EXPERIMENTS[name]
    argv = [sys.executable, "-m", "taichi_sph", experiment.scene, "--dx", experiment.levels[level],
            "--out", str(out), "--quiet"]
    if arch != RUNTIME["arch"]:
        argv += ["--arch", arch]
    for value in overrides(name, scheme, model):
        argv += ["--set", value]
    return argv


def shown(argv: list) -> str:
    """The command as a user types it (python -m ..., repository-relative paths)."""
    words = ["python"] + [str(a) for a in argv[1:]]
    return " ".join(shlex.quote(w) for w in words)


def run_dir(out: Path, name: str, level: str, scheme: str, model: str) -> Path:
    return out / name / f"{level}_{scheme}_{model}"


def finished(folder: Path) -> dict | None:
    path = folder / "summary.json"
    if not path.exists():
        return None
    summary = json.loads(path.read_text())
    return summary if summary.get("exit") == "done" else None


def continuable(name: str, level: str, scheme: str, model: str, folder: Path) -> bool:
    """Whether that run stopped in `folder` with a checkpoint of exactly its scene: then it goes
    on from there (`python -m taichi_sph ... --continue`) instead of from step 0."""
    from taichi_sph.output import checkpoint
    from taichi_sph.scene.reader import load_scene
    from taichi_sph.scene.units import parse_length_option
    from taichi_sph.errors import InputError
    experiment = EXPERIMENTS[name]
    try:
        scene = load_scene(ROOT / experiment.scene, overrides=overrides(name, scheme, model),
                           dx=parse_length_option(experiment.levels[level], "--dx"),
                           out_dir=str(folder), generate=False)
    except InputError:
        return False  # the run itself reports what is wrong
    saved, _ = checkpoint.resumable(folder, scene.resolved_xml)
    return saved is not None


def load_records(path: Path) -> dict:
    """OUT/runs.json as it is now ({} before the first run)."""
    return json.loads(path.read_text()) if path.exists() else {}


def save_records(path: Path, updates: dict) -> dict:
    """Merge `updates` into the records in `path` as they are now and write them back, under an
    exclusive lock: campaigns running side by side into one OUT (say one per core) each add
    their runs instead of overwriting the others'. Returns the merged records."""
    import fcntl
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_name(path.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        merged = load_records(path)
        merged.update(updates)
        output.write_json(path, merged)
    return merged


def record(name: str, level: str, scheme: str, model: str, folder: Path, argv: list,
           summary: dict | None, wall_s: float | None, returncode: int | None,
           cache: dict | None = None) -> dict:
    experiment = EXPERIMENTS[name]
    processes = ((summary or {}).get("parallel") or {}).get("processes")
    launcher = f"mpirun -n {processes} " if processes else ""  # a decomposed run (docs/parallel.md)
    row = {"scene": name, "level": level, "dx": experiment.levels[level], "scheme": scheme,
           "model": model, "command": launcher + shown(argv), "folder": str(folder),
           "returncode": returncode, "expected_perforated": experiment.perforated,
           "processes": processes or 1}
    if summary is None:
        row["status"] = "failed" if returncode not in (None, 0) else "not run"
        return row
    perforation = (summary.get("perforation") or {}).get(experiment.target, {})
    energy = summary.get("energy", {})
    e0, e1 = energy.get("initial"), energy.get("final")
    row.update({
        "status": "done", "particles": summary.get("particles"), "steps": summary.get("steps"),
        "time": summary.get("time"), "wall_s": summary.get("wall_seconds", wall_s),
        "particle_steps_per_second": summary.get("particle_steps_per_second"),
        "energy_drift": (e1 - e0) / e0 if e0 else None,
        "perforated": perforation.get("perforated"),
        "residual_velocity": perforation.get("residual_velocity"),
        "residual_velocity_relative": perforation.get("residual_velocity_relative"),
        "hole_diameter": perforation.get("hole_diameter"),
        "penetration_depth": perforation.get("penetration_depth"),
        "bulge_height": perforation.get("bulge_height"),
        "plug_mass": perforation.get("plug_mass"),
        # the apex's speed at the end (the summary's own analysis; a timeline from the dumps,
        # below, replaces it with the last dump's)
        "final_bulge_velocity": perforation.get("bulge_velocity"),
        "final_bulge_velocity_relative": perforation.get("bulge_velocity_relative"),
        "failed_fraction": {b: v.get("failed_fraction") for b, v in summary.get("bodies", {}).items()},
    })
    row["agrees_with_seed"] = row["perforated"] == experiment.perforated
    if cache is not None and (folder / "particles").is_dir():
        row.update(timeline(name, folder, row["steps"], cache))
    return row


def timeline(name: str, folder: Path, steps: int, cache: dict) -> dict:
    """From the run's dumps (`analyze --history`, docs/analysis.md): the time of the first
    perforated dump of the target, and its state in the last dump at or before the seed's last
    figure time (what a run stopped where the seed's figures stop would conclude), and how fast
    the bulge's apex still moves in the last dump (a plate not perforated at the end but still
    bulging has not settled): `final_bulge_velocity` absolute, `final_bulge_velocity_relative`
    relative to the plate's centre of mass (theory.md §9.3: the one that judges; a free plate
    drifts). `cache` (OUT/timelines.json, by folder) keeps it for a run of the same number of
    steps; entries without `final_bulge_velocity_relative` (written before it was added) are
    recomputed."""
    cached = cache.get(str(folder))
    if (cached and cached.get("steps") == steps
            and "final_bulge_velocity_relative" in cached["timeline"]):
        return cached["timeline"]
    from taichi_sph.runs import analysis
    experiment = EXPERIMENTS[name]
    history = analysis.analyze_history(folder).get(experiment.target, [])
    first = analysis.first_perforated(history)
    last_figure = experiment.figure_times_us[-1] * 1e-6
    before = [r for r in history if r["time"] <= last_figure * (1 + 1e-6)]
    at = before[-1] if before else None
    final = history[-1] if history else {}
    result = {"first_perforated_time": None if first is None else first["time"],
              "final_bulge_velocity": final.get("bulge_velocity"),
              "final_bulge_velocity_relative": final.get("bulge_velocity_relative"),
              "at_last_figure": None if at is None else
              {k: at[k] for k in ("time", "perforated", "penetration_depth", "bulge_height",
                                  "plug_mass")}}
    cache[str(folder)] = {"steps": steps, "timeline": result}
    return result


def figures(name: str, level: str, scheme: str, model: str, folder: Path, dest: Path,
            full: bool = True, end_time: float | None = None) -> list:
    """Contact sheets of the section views at the seed's figure times and the axis profiles
    (not `full`: only the sheet of the plastic-strain or failed view, at 8 times from 0 to
    `end_time` [s], the end of the run, when given: the whole run, not only the seed's window)."""
    experiment = EXPERIMENTS[name]
    times = [f"{t}us" for t in experiment.figure_times_us]
    if not full and end_time:
        times = [f"{end_time * 1e6 * k / 7:.1f}us" for k in range(8)]
    stem = f"{name}_{level}_{scheme}_{model}"
    made = []
    for view in ("side", "plastic", "failed") if full else ("plastic", "failed"):
        if (folder / "frames" / view).is_dir():
            target = dest / f"{stem}_{view}.png"
            subprocess.run([sys.executable, str(TOOLS / "contact_sheet.py"), str(folder), "--view", view,
                            "--times", *times, "--width", "3", "--dest", str(target)], check=True,
                           stdout=subprocess.DEVNULL)
            made.append(target)
    if full and (folder / "slices" / "axis.h5").exists():
        for field in ("velocity_z", "pressure"):
            subprocess.run([sys.executable, str(TOOLS / "plot_line_slice.py"), str(folder), "axis",
                            "--field", field, "--times", *times, "--dest", str(dest / stem)],
                           check=True, stdout=subprocess.DEVNULL)
        made += sorted((dest / stem).glob("*_profiles.png"))
    return made


def write_figures(rows: list, dest: Path, docs: bool):
    """The figures of every finished run into `dest`; for docs/ (`docs`) everything of the
    default runs and one sheet of each run that disagrees with the seed."""
    dest.mkdir(parents=True, exist_ok=True)
    for r in rows:
        if r["status"] != "done":
            continue
        default = (r["scheme"], r["model"]) == DEFAULT
        if default or not docs or not r.get("agrees_with_seed", True):
            full = default or not docs
            for path in figures(r["scene"], r["level"], r["scheme"], r["model"],
                                Path(r["folder"]), dest, full, r.get("time")):
                print(f"figure {path}")


def committed_rows(combos: list, out: Path) -> list:
    """The records of the committed summaries (COMMITTED) of `combos` [(scene, level, scheme,
    model)], in that order: from the files alone (no dumps, so no timeline); each row's command
    is its run's with OUT/SCENE/LEVEL_SCHEME_MODEL as the folder, as `--out OUT` runs it, and
    `summary` names the committed file."""
    rows = []
    for name, level, scheme, model in combos:
        path = COMMITTED.get(f"{name}/{level}/{scheme}/{model}")
        if path is None:
            continue
        summary = json.loads((ROOT / path).read_text())
        folder = run_dir(out, name, level, scheme, model)
        argv = command(name, level, scheme, model, folder)
        rows.append({**record(name, level, scheme, model, folder, argv, summary, None, 0),
                     "summary": path})
    return rows


def committed_block(rows: list) -> str:
    """The table of committed rows and the file behind each row."""
    files = "\n".join(f"- [{i}] [`{r['summary']}`]({Path(r['summary']).relative_to('docs')})"
                       for i, r in enumerate(rows, 1))
    return (table(rows) + "\nEach row's summary.json (its `run_on` says the commit and machine "
            "that made it):\n\n" + files + "\n")


def arguments() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tools/reproduce_seed.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--scene", nargs="+", choices=sorted(EXPERIMENTS), default=list(EXPERIMENTS))
    parser.add_argument("--level", nargs="+", choices=ALL_LEVELS,
                        help="default coarse fine (with --committed: all three); third (cube, "
                             "tile only): the tile's is GPU-sized")
    parser.add_argument("--scheme", nargs="+", choices=SCHEMES, default=list(SCHEMES))
    parser.add_argument("--model", nargs="+", choices=MODELS, default=list(MODELS))
    parser.add_argument("--default-only", action="store_true", help="only hybrid + seed model")
    parser.add_argument("--out", default="out/seed", help="campaign folder (default out/seed)")
    parser.add_argument("--force", action="store_true", help="rerun finished runs too")
    parser.add_argument("--processes", type=int, default=1,
                        help="run each case under mpirun -n P, 1 thread per process on the CPU "
                             "(docs/parallel.md; default 1: no MPI)")
    parser.add_argument("--arch", default=RUNTIME["arch"], choices=ARCH_CHOICES,
                        help="the runs' Taichi backend (default cpu; the tile's third level wants cuda)")
    parser.add_argument("--table-only", action="store_true", help="run nothing; tabulate what is there")
    parser.add_argument("--committed", action="store_true",
                        help="run nothing, read no OUT: tabulate the summaries committed under "
                             "docs/results/ (seed_experiments.COMMITTED); with --docs, into "
                             "docs/results.md")
    parser.add_argument("--no-figures", action="store_true")
    parser.add_argument("--docs", action="store_true",
                        help="also write the table into docs/results.md and the figures to docs/results/")
    return parser


def main(argv=None) -> int:
    parser = arguments()
    args = parser.parse_args(argv)
    out = Path(args.out)
    args.level = args.level or list(ALL_LEVELS if args.committed else LEVELS)
    lacking = [f"{s} has no level '{lv}'" for s in args.scene for lv in args.level
               if lv not in EXPERIMENTS[s].levels]
    if lacking and len(args.scene) == 1:
        parser.error("; ".join(lacking) + f" (its levels: {', '.join(EXPERIMENTS[args.scene[0]].levels)})")
    combos = [(s, lv, sc, m) for s in args.scene for lv in args.level if lv in EXPERIMENTS[s].levels
              for sc in (["hybrid"] if args.default_only else args.scheme)
              for m in (["seed"] if args.default_only else args.model)]
    if args.committed:
        block = committed_block(committed_rows(combos, out))
        print(block)
        if args.docs:
            replace_block(ROOT / "docs" / "results.md", block)
            print("updated docs/results.md")
        return 0
    out.mkdir(parents=True, exist_ok=True)
    records_path = out / "runs.json"
    touched = {}  # the records of this invocation's runs (merged into runs.json: save_records)
    cache_path = out / "timelines.json"
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    for name, level, scheme, model in combos:
        folder = run_dir(out, name, level, scheme, model)
        argv_run = command(name, level, scheme, model, folder, args.arch)
        summary = finished(folder)
        key = f"{name}/{level}/{scheme}/{model}"
        if args.table_only or (summary is not None and not args.force):
            known = load_records(records_path).get(key)
            if known is None or summary is not None:
                touched[key] = {**(known or {}), **record(
                    name, level, scheme, model, folder, argv_run, summary, None, None, cache)}
            continue
        print(f"[{datetime.datetime.now():%H:%M:%S}] {key}: {shown(argv_run)}", flush=True)
        resume = not args.force and continuable(name, level, scheme, model, folder)
        if folder.exists() and not resume:
            shutil.rmtree(folder)  # a run from step 0 starts in an empty folder
        started = time.time()
        launcher = ["mpirun", "-n", str(args.processes)] if args.processes > 1 else []
        result = subprocess.run(launcher + argv_run + (["--continue"] if resume else []), cwd=ROOT)
        wall = time.time() - started
        summary = finished(folder)
        r = touched[key] = record(name, level, scheme, model, folder, argv_run, summary, wall,
                                  result.returncode, cache)
        r.update({"machine": machine(), "date": datetime.datetime.now(datetime.timezone.utc)
                  .isoformat(timespec="seconds")})
        print(f"    {r['status']}: perforated={r.get('perforated')} residual (relative to the "
              f"plate)={r.get('residual_velocity_relative')} (absolute {r.get('residual_velocity')}) "
              f"wall={wall:.0f} s", flush=True)
        save_records(records_path, {key: r})
    order = {k: i for i, k in enumerate(
        f"{s}/{lv}/{sc}/{m}" for s in EXPERIMENTS for lv in ALL_LEVELS for sc in SCHEMES for m in MODELS)}
    records = save_records(records_path, touched)
    rows = [records[k] for k in sorted(records, key=lambda k: order.get(k, 1 << 30))]
    output.write_json(cache_path, cache)
    block = (table(rows) + "\nThe target in the last particle dump at or before the seed's last "
             "figure time (`python -m taichi_sph analyze FOLDER --history`):\n\n" +
             last_figure_table(rows))
    (out / "table.md").write_text(block)
    print(block)
    if not args.no_figures:
        write_figures(rows, ROOT / "docs" / "results" if args.docs else out / "figures", args.docs)
    if args.docs:
        block += disagreement_gallery(rows, ROOT / "docs" / "results")
        replace_block(ROOT / "docs" / "results.md", block)
        print("updated docs/results.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
