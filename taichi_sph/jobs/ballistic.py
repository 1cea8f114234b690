"""The ballistic limit V50 of a fragment and target: bracketing and bisection over the impact
speed, each run a sweep case (sweep.py), then the Lambert-Jonas fit of the residual velocities.

    python -m taichi_sph ballistic-limit SCENE.xml --vary fragment.velocity --range "500:1500 m/s"
        --tolerance "10 m/s" --out DIR [--target plate] [--parallel N] [cluster options of sweep]

Search (`bracket_search`): the two ends of --range must give "not perforated" (low) and
"perforated" (high), else the range does not bracket V50 and the command says so. Each round
then runs N speeds evenly inside the bracket at once (N = --parallel, default the number of
workers; N = 1 is plain bisection) and keeps the interval between the fastest non-perforating
and the slowest perforating run, until it is no wider than --tolerance. V50 is its midpoint.

Fit (`fit_lambert_jonas`): Lambert & Jonas (1976), v_r = a (v^p - v_bl^p)^(1/p) for v > v_bl,
0 below, by least squares over every run (non-perforating ones with v_r = 0); v_bl is searched
within the data's bracket. v_r is the residual velocity relative to the plate's centre of mass
(`residual_velocity_relative`, theory.md §9.3: a free plate drifts, and its drift is
no part of what came through); runs analysed before it existed are fitted with their absolute
`residual_velocity`, all of them then, and the result says which (`fit_velocity`).
Writes DIR/ballistic_limit.json; tools/plot_ballistic_limit.py plots it.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from taichi_sph.jobs import sweep
from taichi_sph.errors import InputError
from taichi_sph.output.files import write_text

RESULT = "ballistic_limit.json"
# a run that has not perforated while its projectile still moves into the target, or the target's
# bulge apex or the projectile's leading face still moves out along the target's normal, faster
# than this fraction of the impact speed ended before its outcome was decided (its end_time is too
# short). Every one of these speeds is relative to the plate's centre of mass (theory.md §9.3): a
# free plate that took up the projectile's momentum drifts, and drifting is not bulging.
UNDECIDED_FRACTION = 0.05
# what the fit's v_r is, by the key of the runs it was taken from (summarize's `fit_velocity`)
FIT_VELOCITY_WORDS = {"residual_velocity_relative": "the residual velocity relative to the plate",
                      "residual_velocity": "the absolute residual velocity: runs analysed "
                                           "before revision 3"}


# ---------------------------------------------------------------- Lambert-Jonas

def lambert_jonas(v, a: float, p: float, v_bl: float):
    """Residual velocity of Lambert & Jonas (1976): a (v^p - v_bl^p)^(1/p), 0 for v <= v_bl."""
    v = np.asarray(v, dtype=float)
    excess = np.clip(v ** p - v_bl ** p, 0.0, None)
    return a * excess ** (1.0 / p)


def _best_a(v, v_r, p, v_bl):
    shape = lambert_jonas(v, 1.0, p, v_bl)
    norm = float(shape @ shape)
    a = float(shape @ v_r) / norm if norm > 0 else 0.0
    residual = v_r - a * shape
    return a, float(residual @ residual)


def fit_lambert_jonas(v, v_r, v_bl_bounds=None, p_bounds=(1.0, 10.0), rounds=6, points=41) -> dict:
    """Least-squares (a, p, v_bl) of the Lambert-Jonas relation. a is solved exactly for each
    (p, v_bl); those two are found on a grid that is refined around its best point `rounds`
    times. v_bl_bounds default: from 0 to the slowest run with v_r > 0."""
    v, v_r = np.asarray(v, dtype=float), np.asarray(v_r, dtype=float)
    if np.count_nonzero(v_r > 0) < 2:
        raise ValueError("the Lambert-Jonas fit needs at least two perforating runs")
    if v_bl_bounds is None:
        v_bl_bounds = (0.0, float(v[v_r > 0].min()))
    (b_lo, b_hi), (p_lo, p_hi) = v_bl_bounds, p_bounds
    best = None
    for _ in range(rounds):
        for p in np.linspace(p_lo, p_hi, points):
            for v_bl in np.linspace(b_lo, b_hi, points):
                a, cost = _best_a(v, v_r, p, v_bl)
                if best is None or cost < best[0]:
                    best = (cost, a, p, v_bl)
        _, _, p_best, b_best = best
        p_span, b_span = (p_hi - p_lo) / (points - 1) * 2, (b_hi - b_lo) / (points - 1) * 2
        p_lo, p_hi = max(p_bounds[0], p_best - p_span), min(p_bounds[1], p_best + p_span)
        b_lo, b_hi = max(v_bl_bounds[0], b_best - b_span), min(v_bl_bounds[1], b_best + b_span)
    cost, a, p, v_bl = best
    fit = {"a": a, "p": p, "v_bl": v_bl, "rms": float(np.sqrt(cost / len(v)))}
    if min(abs(p - p_bounds[0]), abs(p - p_bounds[1])) < 1e-9 * p_bounds[1]:
        fit["note"] = (f"p is at its bound {p:g}: the residual velocities do not follow the "
                       "Lambert-Jonas shape (a jump at v_bl suggests runs that end too early)")
    return fit


# ---------------------------------------------------------------- the search

def _bracket(outcomes: dict):
    """(low, high) of the evaluated speeds: high the slowest perforating one, low the fastest
    non-perforating one below it; either None when there is none."""
    hits = [v for v, hit in outcomes.items() if hit]
    high = min(hits) if hits else None
    misses = [v for v, hit in outcomes.items() if not hit and (high is None or v < high)]
    return (max(misses) if misses else None), high


def _widened_speeds(outcomes: dict, width: float, count: int) -> list:
    """`count` speeds beyond the evaluated ones on the side that lacks its outcome: above the
    fastest (nothing perforated yet) over the next `width`, or below the slowest (it perforated)
    over the previous `width`, or, where that would reach 0 m/s, between 0 and it."""
    low, high = _bracket(outcomes)
    if high is None:
        top = max(outcomes)
        return [top + width * k / count for k in range(1, count + 1)]
    bottom = min(outcomes)
    if bottom - width > 0:
        return [bottom - width * k / count for k in range(1, count + 1)]
    return [bottom * k / (count + 1) for k in range(1, count + 1)]


def bracket_search(evaluate, low: float, high: float, tolerance: float, parallel: int = 1,
                   widen: int = 0) -> dict:
    """Find the speed where `evaluate` (a list of speeds -> a list of bools, perforated) switches
    from False to True, to within `tolerance`. Returns the bracket, V50 = its midpoint, every
    evaluation, and the speeds whose outcome contradicts a monotone threshold.

    When the range's ends do not bracket the limit (the low end perforates, or the high end does
    not), up to `widen` rounds extend it on that side, each over twice the previous width (the
    first: the range's width), with `parallel` speeds a round; 0 stops at once with an error."""
    if not (0 < tolerance) or not (low < high):
        raise ValueError("need low < high and tolerance > 0")
    outcomes = dict(zip((low, high), evaluate([low, high])))
    rounds, widened, width = 1, 0, high - low
    count = max(1, parallel)
    while None in _bracket(outcomes):
        if widened >= widen:
            raise InputError([f"the range {low:g}..{high:g} does not bracket the ballistic limit: "
                              f"{'perforated' if outcomes[low] else 'not perforated'} at {low:g}, "
                              f"{'perforated' if outcomes[high] else 'not perforated'} at {high:g}"
                              + (f" (nor after {widened} widening rounds, to "
                                 f"{min(outcomes):g}..{max(outcomes):g})" if widened else "")
                              + "; widen --range, or pass --widen N"])
        speeds = _widened_speeds(outcomes, width, count)
        outcomes.update(zip(speeds, evaluate(speeds)))
        rounds, widened, width = rounds + 1, widened + 1, 2.0 * width
    low, high = _bracket(outcomes)
    while high - low > tolerance:
        count = max(1, parallel)
        # as few speeds as reach the tolerance this round, at most `count`
        while count > 1 and (high - low) / (count // 2 + 1) <= tolerance:
            count //= 2
        speeds = [low + (high - low) * k / (count + 1) for k in range(1, count + 1)]
        outcomes.update(zip(speeds, evaluate(speeds)))
        rounds += 1
        high = min(v for v, hit in outcomes.items() if hit and v > low)
        low = max(v for v, hit in outcomes.items() if not hit and v < high)
    contradicting = sorted(v for v, hit in outcomes.items() if (hit and v < low) or (not hit and v > high))
    return {"low": low, "high": high, "v50": 0.5 * (low + high), "rounds": rounds,
            "widened": widened, "evaluated": sorted(outcomes.items()),
            "non_monotone": contradicting}


# ---------------------------------------------------------------- the command

def _speeds(text: str, what: str) -> tuple:
    from taichi_sph.scene.units import parse_quantity, split_unit
    numbers, unit = split_unit(text)
    try:
        values = [parse_quantity(f"{n} {unit or 'm/s'}", "velocity") for n in " ".join(numbers).split(":")]
    except Exception as error:  # noqa: BLE001 - the units module's message is readable
        raise InputError([f"{what} '{text}': expected speeds such as '500:1500 m/s' ({error})"])
    return tuple(values)


def main(argv=None, prog="python -m taichi_sph ballistic-limit") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    sweep.add_scene_arguments(parser)
    parser.add_argument("--vary", required=True, metavar="NAME.velocity",
                        help="the speed to search, a body's velocity (along its direction in the scene)")
    parser.add_argument("--range", required=True, help="speeds LOW:HIGH bracketing V50, e.g. '500:1500 m/s'")
    parser.add_argument("--tolerance", required=True, help="width of the final bracket, e.g. '10 m/s'")
    parser.add_argument("--target", help="the target body whose perforation counts "
                                         "(default: the scene's first body with role target)")
    parser.add_argument("--parallel", type=int, help="speeds per round (default: the workers)")
    parser.add_argument("--widen", type=int, default=0, metavar="N",
                        help="when --range does not bracket V50, extend it for up to N rounds on "
                             "the side that lacks its outcome, doubling the width each round "
                             "(default 0: stop and say so)")
    sweep.add_cluster_arguments(parser)
    args = parser.parse_args(argv)
    try:
        bounds = _speeds(args.range, "--range")
        (tolerance,) = _speeds(args.tolerance, "--tolerance")
        if len(bounds) != 2 or not bounds[0] < bounds[1] or tolerance <= 0:
            raise InputError([f"--range '{args.range}' / --tolerance '{args.tolerance}': expected "
                              "LOW:HIGH with LOW < HIGH and a tolerance > 0"])
        if args.widen < 0:
            raise InputError([f"--widen {args.widen}: expected a number of rounds >= 0"])
        target = args.target or _first_target(args)
        sweep_dir = Path(args.out)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        workers, threads, gpu_per_worker = sweep.cluster_plan(args.arch, args.workers, args.threads_per_case)
        runs = {}

        def evaluate(speeds):
            spec = ",".join(f"{v:.6g}" for v in speeds) + " m/s"
            cases = sweep.expand(args.scene, [f"{args.vary}={spec}"], args.overrides, args.dx)
            rows = sweep.execute(args.scene, cases, args.overrides, args.dx, sweep_dir, args.arch,
                                 cluster.client, 0 if args.scheduler else threads,
                                 gpu_per_worker and not args.scheduler, args.force, args.quiet)
            hits = []
            for speed, row in zip(speeds, rows):
                if row["status"] != sweep.STATUS_DONE or f"{target}.perforated" not in row:
                    raise InputError([f"case {row['folder']} at {speed:g} m/s failed: "
                                      f"{row.get('error') or 'no perforation analysis of ' + target}"])
                runs[speed] = row
                hits.append(bool(row[f"{target}.perforated"]))
            return hits

        cluster = sweep.Cluster(args.scheduler, workers, args.quiet)
        try:
            found = bracket_search(evaluate, bounds[0], bounds[1], tolerance, args.parallel or workers,
                                   args.widen)
        finally:
            cluster.close()
    except InputError as error:
        return sweep.report(error)
    result = summarize(found, runs, target, args)
    write_text(sweep_dir / RESULT, json.dumps(result, indent=1))
    if not args.quiet:
        fit = result.get("fit") or {}
        print(f"V50 = {found['v50']:.1f} m/s (bracket {found['low']:.1f}..{found['high']:.1f} m/s, "
              f"{len(runs)} runs, {found['rounds']} rounds)"
              + (f"; Lambert-Jonas a = {fit['a']:.3f}, p = {fit['p']:.2f}, v_bl = {fit['v_bl']:.1f} m/s"
                 f" (of {FIT_VELOCITY_WORDS[result['fit_velocity']]})" if fit else "")
              + f"; wrote {sweep_dir / RESULT}")
        if result["undecided"]:
            print(f"warning: not perforated at the end time but the projectile or the bulge still "
                  f"moves relative to the plate's centre of mass, at "
                  f"{', '.join(f'{v:g}' for v in result['undecided'])} m/s: a longer "
                  "solver.end_time may change these outcomes and V50", file=sys.stderr)
        if (result.get("fit") or {}).get("note"):
            print(f"warning: {result['fit']['note']}", file=sys.stderr)
        if found["non_monotone"]:
            print(f"warning: outcomes not monotone in speed at {found['non_monotone']} m/s", file=sys.stderr)
    return 0


def _run_entry(row: dict, speed: float, target: str) -> dict:
    """One run of ballistic_limit.json: its speed, outcome, residual velocity absolute and
    relative to the plate (0 when it held; the relative one None for a run analysed before it
    existed) and folder."""
    hit = bool(row[f"{target}.perforated"])
    relative = row.get(f"{target}.residual_velocity_relative")
    return {"speed": speed, "perforated": hit,
            "residual_velocity": float(row.get(f"{target}.residual_velocity") or 0.0) if hit else 0.0,
            "residual_velocity_relative": (0.0 if not hit else None if relative is None
                                           else float(relative)),
            "folder": row["folder"]}


def _first_target(args) -> str:
    from taichi_sph.scene.reader import load_scene
    scene = load_scene(args.scene, overrides=args.overrides, generate=False)
    targets = [b.name for b in scene.bodies if getattr(b, "role", None) == "target"]
    if not targets:
        raise InputError([f"{args.scene}: no body has role=\"target\"; name one with --target"])
    return targets[0]


def _impact_direction(args) -> np.ndarray:
    """Unit vector of the varied velocity as the scene gives it (the impact direction)."""
    from taichi_sph.scene.overrides import current_value, scene_tree
    text = current_value(scene_tree(args.scene), args.vary) or ""
    try:
        vector = np.array(sweep.numbers_and_unit(text)[0], dtype=float)
    except ValueError:
        vector = np.zeros(0)
    norm = np.linalg.norm(vector) if vector.size == 3 else 0.0
    return vector / norm if norm > 0 else np.zeros(3)


def speeds_into_target(row: dict, target: str, direction) -> list:
    """The speeds [m/s] of a sweep row that say whether `target` has settled, each relative to
    the plate's centre of mass: every projectile's mean velocity along the impact `direction`,
    and the target's bulge apex and the projectile's leading face along its normal. Rows of runs
    analysed before the relative figures existed fall back to the target body's mean velocity
    and the absolute apex and leading-face speeds."""
    plate = np.asarray(row.get(f"{target}.plate_centre_of_mass_velocity")
                       or row.get(f"{target}.final_velocity") or np.zeros(3), dtype=float)
    forward = [float(np.dot(np.asarray(row[f"{name}.final_velocity"]) - plate, direction))
               for name in (row.get("projectiles") or "").split(",")
               if row.get(f"{name}.final_velocity") is not None]
    # the mean speed of a fragment spread over the crater can be low while its leading face and
    # the bulge ahead of it still move (docs/analysis.md: bulge_velocity_relative,
    # penetration_velocity_relative)
    for key in ("bulge_velocity", "penetration_velocity"):
        value = row.get(f"{target}.{key}_relative")
        if value is None:     # not analysed with the relative figures (or perforated: both None)
            value = row.get(f"{target}.{key}")
        if value is not None:
            forward.append(float(value))
    return forward


def fitted_residuals(rows: list, target: str) -> tuple:
    """(key, values): the residual velocity that the Lambert-Jonas fit takes from sweep rows,
    0 for the runs that did not perforate. The velocity relative to the plate
    (`residual_velocity_relative`, theory.md §9.3) when every perforating row has it; else the
    absolute `residual_velocity` of all of them (rows of runs analysed before revision 3), so
    that one fit never mixes the two frames."""
    hits = [row for row in rows if row[f"{target}.perforated"]]
    key = ("residual_velocity_relative"
           if all(row.get(f"{target}.residual_velocity_relative") is not None for row in hits)
           else "residual_velocity")
    return key, [float(row.get(f"{target}.{key}") or 0.0) if row[f"{target}.perforated"] else 0.0
                 for row in rows]


def summarize(found: dict, runs: dict, target: str, args) -> dict:
    speeds = sorted(runs)
    key, fitted = fitted_residuals([runs[v] for v in speeds], target)
    direction = _impact_direction(args)
    undecided = []
    for v in speeds:
        row = runs[v]
        forward = speeds_into_target(row, target, direction)
        if not row[f"{target}.perforated"] and forward and max(forward) > UNDECIDED_FRACTION * v:
            undecided.append(v)
    result = {"scene": str(args.scene), "vary": args.vary, "target": target,
              "overrides": args.overrides, "tolerance": float(_speeds(args.tolerance, "--tolerance")[0]),
              "v50": found["v50"], "bracket": [found["low"], found["high"]], "rounds": found["rounds"],
              "widened": found.get("widened", 0),
              "non_monotone": found["non_monotone"], "undecided": undecided,
              "fit_velocity": key,
              "runs": [_run_entry(runs[v], v, target) for v in speeds]}
    try:
        result["fit"] = fit_lambert_jonas(speeds, fitted, v_bl_bounds=(found["low"], found["high"]))
    except ValueError as error:
        result["fit"] = None
        result["fit_note"] = str(error)
    return result
