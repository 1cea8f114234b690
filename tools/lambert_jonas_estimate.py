"""The ballistic limit that one perforating run implies, on a measured Lambert-Jonas curve.

    python tools/lambert_jonas_estimate.py --fit BASELINE/ballistic_limit.json --speed '1200 m/s' \
        SUMMARY.json [SUMMARY.json ...]

Lambert & Jonas (1976): v_r = a (v^p - v_bl^p)^(1/p) (taichi_sph.jobs.ballistic.lambert_jonas).
Keeping the baseline search's a and p (its `fit`), one perforating run at speed v with residual
velocity v_r (a summary.json's perforation of the target) gives

    v_bl = (v^p - (v_r / a)^p)^(1/p),

the limit a changed setting would have if the change only shifted the baseline's curve along v.
It is an estimate, not a search: a `ballistic-limit` search of the same setting tests it (its
bracket should hold the estimate, as the baseline's holds its own fitted v_bl). Prints one line
per summary: its residual velocity, v_bl, and the shift from the baseline's v_bl.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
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


def main(argv=None) -> int:
    from taichi_sph.scene.units import parse_quantity
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fit", type=Path, required=True,
                        help="the baseline search's ballistic_limit.json (its 'fit': a, p, v_bl)")
    parser.add_argument("--speed", required=True, help="the runs' impact speed, e.g. '1200 m/s'")
    parser.add_argument("--target", default="plate", help="the target body of perforation")
    parser.add_argument("summaries", type=Path, nargs="+", help="summary.json files of runs at --speed")
    args = parser.parse_args(argv)
    fit = json.loads(args.fit.read_text())["fit"]
    speed = parse_quantity(args.speed, "velocity")
    a, p, baseline = fit["a"], fit["p"], fit["v_bl"]
    print(f"baseline {args.fit}: a = {a:.4g}, p = {p:.4g}, v_bl = {baseline:.1f} m/s; runs at {speed:g} m/s")
    for path in args.summaries:
        outcome = json.loads(path.read_text())["perforation"][args.target]
        if not outcome["perforated"]:
            print(f"{path}: not perforated at {speed:g} m/s: no estimate (its limit is above)")
            continue
        v_r = outcome["residual_velocity"]
        limit = implied_limit(speed, v_r, a, p)
        print(f"{path}: v_r = {v_r:.1f} m/s -> v_bl = {limit:.1f} m/s ({limit - baseline:+.1f} m/s, "
              f"{(limit - baseline) / baseline:+.1%})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
