"""The markdown of tools/reproduce_seed.py: the outcome table (one row per run, with its
command), the target at the seed's last figure time, the gallery of runs that disagree with
the seed, and the replacement of the marked block in docs/results.md."""
from __future__ import annotations

from pathlib import Path

from seed_experiments import ALL_LEVELS, EXPERIMENTS, MODELS, SCHEMES

MARK_BEGIN = "<!-- reproduce_seed: table begin -->"
MARK_END = "<!-- reproduce_seed: table end -->"


def fmt(value, scale=1.0, digits=1, unit=""):
    if value is None:
        return "–"
    return f"{value * scale:.{digits}f}{unit}"


def apex_speed(row: dict) -> str:
    """" (+68)": the bulge apex's speed along the plate normal in the last dump [m/s], relative
    to the plate's centre of mass (absolute for a record made before that existed); empty for
    a curved shell (its "bulge" is the cap itself, docs/analysis.md) or when unknown."""
    speed = row.get("final_bulge_velocity_relative")
    if speed is None:
        speed = row.get("final_bulge_velocity")
    if speed is None or EXPERIMENTS[row["scene"]].target != "plate":
        return ""
    return f" ({speed:+.0f})"


def residual(row: dict) -> str:
    """"153 (176)": the residual velocity relative to the plate (absolute) [m/s], theory.md §9.3
    revision 3; the absolute one alone for a record made before the relative one existed."""
    relative = row.get("residual_velocity_relative")
    absolute = fmt(row["residual_velocity"], 1.0, 0)
    return absolute if relative is None else f"{fmt(relative, 1.0, 0)} ({absolute})"


def table(rows: list) -> str:
    lines = ["| scene | level (dx) | scheme | model | outcome | seed | "
             "residual velocity relative to the plate (absolute) [m/s] | "
             "hole [mm] | penetration [mm] | bulge [mm] (apex speed [m/s]) | first perforated [µs] | "
             "particles | steps | wall [s] | dE/E₀ |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    commands = []
    for i, r in enumerate(rows, 1):
        seed = "perforated" if r["expected_perforated"] else "not perforated"
        if r["status"] != "done":
            outcome = r["status"]
            cells = ["–"] * 9
        else:
            outcome = ("**perforated**" if r["perforated"] else "**not perforated**")
            outcome += "" if r["agrees_with_seed"] else " ✗"
            cells = [residual(r) if r["perforated"] else "–",
                     fmt(r["hole_diameter"], 1e3, 1) if r["perforated"] else "–",
                     "–" if r["perforated"] else fmt(r["penetration_depth"], 1e3, 2),
                     fmt(r["bulge_height"], 1e3, 2) + apex_speed(r),
                     fmt(r.get("first_perforated_time"), 1e6, 0), str(r["particles"]), str(r["steps"]),
                     fmt(r["wall_s"], 1.0, 0) + (f" ({r['processes']} MPI processes)"
                                                 if r.get("processes", 1) > 1 else ""),
                     fmt(r["energy_drift"], 1.0, 6) if r["energy_drift"] is not None else "–"]
        lines.append(f"| {r['scene']} | {r['level']} ({r['dx']}) | {r['scheme']} | {r['model']} | "
                     f"{outcome} [{i}] | {seed} | " + " | ".join(cells) + " |")
        commands.append(f"[{i}] `{r['command']}`")
    note = ("Commands (then `python -m taichi_sph analyze FOLDER`, which the run's summary.json "
            "already holds; \"first perforated\" is the time of the first particle dump (every "
            "5 µs; satellite 50 µs) that `python -m taichi_sph analyze FOLDER --history` finds "
            "perforated):")
    return "\n".join(lines) + "\n\n" + note + "\n\n" + "\n".join(f"- {c}" for c in commands) + "\n"


def last_figure_table(rows: list) -> str:
    """Each run's target in the last dump at or before the seed's last figure time: what a run
    stopped there would conclude (the seed's tile figures stop at 20.8 µs, the cube's at 51.8)."""
    combos = [(sc, m) for sc in SCHEMES for m in MODELS]
    head = ("| scene | level | seed's last figure | " +
            " | ".join(f"{sc} + {m}" for sc, m in combos) + " |")
    lines = [head, "|" + "---|" * (3 + len(combos))]
    by_key = {(r["scene"], r["level"], r["scheme"], r["model"]): r for r in rows}
    for name, experiment in EXPERIMENTS.items():
        for level in ALL_LEVELS:
            cells = []
            for sc, m in combos:
                at = (by_key.get((name, level, sc, m)) or {}).get("at_last_figure")
                if not at:
                    cells.append("–")
                elif at["perforated"]:
                    cells.append(f"perforated ({at['time'] * 1e6:.0f} µs)")
                elif experiment.target != "plate":  # a curved shell: no flat-plate bulge
                    cells.append(f"not ({at['time'] * 1e6:.0f} µs)")
                else:
                    cells.append(f"not, bulge {at['bulge_height'] * 1e3:.1f} mm "
                                 f"({at['time'] * 1e6:.0f} µs)")
            if any(c != "–" for c in cells):
                lines.append(f"| {name} | {level} | {experiment.figure_times_us[-1]} µs | " +
                             " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def disagreement_gallery(rows: list, dest: Path) -> str:
    """Markdown for the plastic-strain (or failed) sheet of every run whose outcome is not the
    seed's (8 frames over the whole run), for those sheets that exist in `dest` (docs/results)."""
    entries = []
    for i, r in enumerate(rows, 1):
        if r["status"] != "done" or r.get("agrees_with_seed", True):
            continue
        for view in ("plastic", "failed"):
            sheet = dest / f"{r['scene']}_{r['level']}_{r['scheme']}_{r['model']}_{view}.png"
            if sheet.exists():
                outcome = "perforated" if r["perforated"] else "not perforated"
                entries.append(f"[{i}] {r['scene']}, {r['level']}, {r['scheme']} + {r['model']}: "
                               f"{outcome} (seed: the opposite), {view}, 8 frames from 0 to "
                               "the end of the run"
                               f"\n\n![{r['scene']} {r['level']} {r['scheme']} {r['model']}]"
                               f"(results/{sheet.name})\n")
                break
    if not entries:
        return ""
    return ("\nRuns whose outcome is not the seed's (section y = 0; grey: failed; made with the "
            "table by `python tools/reproduce_seed.py --table-only --docs`):\n\n" +
            "\n".join(entries))


def replace_block(path: Path, block: str):
    text = path.read_text()
    if MARK_BEGIN not in text or MARK_END not in text:
        raise SystemExit(f"{path}: the markers {MARK_BEGIN!r} and {MARK_END!r} are missing")
    head, rest = text.split(MARK_BEGIN, 1)
    _, tail = rest.split(MARK_END, 1)
    path.write_text(head + MARK_BEGIN + "\n" + block + MARK_END + tail)
