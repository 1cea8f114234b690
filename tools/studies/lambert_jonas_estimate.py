"""The ballistic limit that one perforating run implies, on a measured Lambert-Jonas curve.

    python tools/studies/lambert_jonas_estimate.py --fit BASELINE/ballistic_limit.json --speed '1200 m/s' \
        SUMMARY.json [SUMMARY.json ...]
    python tools/studies/lambert_jonas_estimate.py --fit BASELINE/ballistic_limit.json \
        --run '1066 m/s' SUMMARY.json --run '1200 m/s' SUMMARY.json

Lambert & Jonas (1976): v_r = a (v^p - v_bl^p)^(1/p) (taichi_sph.jobs.ballistic.lambert_jonas).
Keeping the baseline search's a and p (its `fit`), one perforating run at speed v with residual
velocity v_r (a summary.json's perforation of the target: the residual velocity the baseline was
fitted to, its `fit_velocity`, relative to the plate's centre of mass for a search made since
theory.md §9.3, else the absolute one) gives

    v_bl = (v^p - (v_r / a)^p)^(1/p),

the limit a changed setting would have if the change only shifted the baseline's curve along v.
It is an estimate, not a search: a `ballistic-limit` search of the same setting tests it (its
bracket should hold the estimate, as the baseline's holds its own fitted v_bl). Prints one line
per summary: its residual velocity, v_bl, and the shift from the baseline's v_bl.

With perforating runs at two or more speeds (--run SPEED SUMMARY, repeated) only the baseline's
exponent p is kept: v_r^p = a^p v^p - a^p v_bl^p is linear in v^p, so a least-squares line
through the points (v^p, v_r^p) gives a and v_bl of the changed setting (exact through two
points). An a close to the baseline's says the change shifted the curve and kept its slope.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def implied_limit(speed: float, residual_velocity: float, a: float, p: float) -> float:
    """v_bl of the Lambert-Jonas curve of exponent p and factor a through (speed, residual
    velocity); raises ValueError where the residual velocity exceeds what the curve allows."""
    excess = speed ** p - (residual_velocity / a) ** p
    if not (residual_velocity >= 0.0 and excess > 0.0):
        raise ValueError(f"residual velocity {residual_velocity:g} m/s at {speed:g} m/s is beyond "
                         f"the curve a = {a:g}, p = {p:g} (it needs v_bl <= 0)")
    return excess ** (1.0 / p)


def limit_through(speeds, residual_velocities, p: float) -> tuple:
    """(a, v_bl) of the Lambert-Jonas curve of exponent p through perforating runs at two or more
    speeds (least squares in v^p, v_r^p); raises ValueError for fewer than two distinct speeds or
    points that do not rise with the speed."""
    import numpy as np
    v, v_r = np.asarray(speeds, dtype=float), np.asarray(residual_velocities, dtype=float)
    if np.unique(v).size < 2:
        raise ValueError("a curve through the runs needs perforating runs at two or more speeds")
    slope, intercept = np.polyfit(v ** p, v_r ** p, 1)
    if not (slope > 0.0 and intercept < 0.0):
        raise ValueError(f"the residual velocities {list(v_r)} at {list(v)} m/s do not fall on a "
                         f"Lambert-Jonas curve of p = {p:g} with v_bl > 0")
    return float(slope ** (1.0 / p)), float((-intercept / slope) ** (1.0 / p))


def residual_of(outcome: dict, key: str, path) -> float:
    """The residual velocity `key` of a summary's perforation (the one the baseline was fitted
    to); the absolute one, said so, for a summary analysed before the relative one existed."""
    if outcome.get(key) is None:
        print(f"{path}: no {key} (analysed before it existed): its residual_velocity is used")
        return outcome["residual_velocity"]
    return outcome[key]


def _refit(runs: list, target: str, a: float, p: float, baseline: float, key: str):
    """The --run mode: the one-point limit of each run, then the curve through all of them."""
    from taichi_sph.scene.units import parse_quantity
    speeds, residuals = [], []
    for speed_text, path in runs:
        speed = parse_quantity(speed_text, "velocity")
        outcome = json.loads(Path(path).read_text())["perforation"][target]
        if not outcome["perforated"]:
            print(f"{path}: not perforated at {speed:g} m/s: left out of the curve")
            continue
        speeds.append(speed)
        residuals.append(residual_of(outcome, key, path))
        print(f"{path}: {speed:g} m/s, v_r = {residuals[-1]:.1f} m/s -> one-point v_bl = "
              f"{implied_limit(speed, residuals[-1], a, p):.1f} m/s")
    new_a, limit = limit_through(speeds, residuals, p)
    print(f"through {len(speeds)} runs, p = {p:.4g} kept: a = {new_a:.4g} (baseline {a:.4g}), "
          f"v_bl = {limit:.1f} m/s ({limit - baseline:+.1f} m/s, {(limit - baseline) / baseline:+.1%})")


def main(argv=None) -> int:
    from taichi_sph.scene.units import parse_quantity
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fit", type=Path, required=True,
                        help="the baseline search's ballistic_limit.json (its 'fit': a, p, v_bl)")
    parser.add_argument("--speed", help="the runs' impact speed, e.g. '1200 m/s'")
    parser.add_argument("--run", nargs=2, action="append", metavar=("SPEED", "SUMMARY"),
                        help="a run at its own speed (repeated): the curve through them, p kept")
    parser.add_argument("--target", default="plate", help="the target body of perforation")
    parser.add_argument("summaries", type=Path, nargs="*", help="summary.json files of runs at --speed")
    args = parser.parse_args(argv)
    if bool(args.run) == bool(args.speed or args.summaries):
        parser.error("give either --speed SPEED SUMMARY... or --run SPEED SUMMARY (repeated)")
    search = json.loads(args.fit.read_text())
    fit, key = search["fit"], search.get("fit_velocity", "residual_velocity")
    a, p, baseline = fit["a"], fit["p"], fit["v_bl"]
    if args.run:
        print(f"baseline {args.fit}: a = {a:.4g}, p = {p:.4g}, v_bl = {baseline:.1f} m/s, of {key}")
        try:
            _refit(args.run, args.target, a, p, baseline, key)
        except ValueError as error:   # fewer than two perforating speeds, or no such curve
            print(f"error: {error}", file=sys.stderr)
            return 2
        return 0
    if not (args.speed and args.summaries):
        parser.error("--speed needs summaries, and summaries need --speed")
    speed = parse_quantity(args.speed, "velocity")
    print(f"baseline {args.fit}: a = {a:.4g}, p = {p:.4g}, v_bl = {baseline:.1f} m/s, of {key}; "
          f"runs at {speed:g} m/s")
    for path in args.summaries:
        outcome = json.loads(path.read_text())["perforation"][args.target]
        if not outcome["perforated"]:
            print(f"{path}: not perforated at {speed:g} m/s: no estimate (its limit is above)")
            continue
        v_r = residual_of(outcome, key, path)
        limit = implied_limit(speed, v_r, a, p)
        print(f"{path}: v_r = {v_r:.1f} m/s -> v_bl = {limit:.1f} m/s ({limit - baseline:+.1f} m/s, "
              f"{(limit - baseline) / baseline:+.1%})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
