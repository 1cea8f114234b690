#!/usr/bin/env python
"""Plot a ballistic-limit search (DIR/ballistic_limit.json of `python -m taichi_sph
ballistic-limit`): residual velocity against impact speed for every run, the Lambert-Jonas fit,
and V50 with its bracket.

    python tools/plot_ballistic_limit.py DIR [--dest PNG]

Writes DIR/ballistic_limit.png (or --dest). Needs matplotlib (pip install taichi_sph[tools]);
runs headless (Agg).
"""
import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
sys.path.insert(0, str(Path(__file__).resolve().parent))  # tools/: figure_output
from figure_output import save_figure  # noqa: E402  (palette PNGs: docs stay small)
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from taichi_sph.jobs.ballistic import RESULT, lambert_jonas  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(prog="tools/plot_ballistic_limit.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("dir", metavar="DIR", help="the ballistic-limit output folder")
    parser.add_argument("--dest", help="PNG to write (default DIR/ballistic_limit.png)")
    args = parser.parse_args(argv)
    path = Path(args.dir) / RESULT
    try:
        result = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        parser.error(f"cannot read {path}: {error}")
    runs = result["runs"]
    speed = np.array([r["speed"] for r in runs])
    residual = np.array([r["residual_velocity"] for r in runs])
    hit = np.array([r["perforated"] for r in runs])
    figure, ax = plt.subplots(figsize=(7, 4.5))
    low, high = result["bracket"]
    ax.axvspan(low, high, color="0.85", label=f"bracket {low:.0f}-{high:.0f} m/s")
    ax.axvline(result["v50"], color="k", lw=1, label=f"V50 = {result['v50']:.0f} m/s")
    ax.plot(speed[hit], residual[hit], "o", color="tab:red", label="perforated")
    ax.plot(speed[~hit], residual[~hit], "s", color="tab:blue", label="not perforated")
    fit = result.get("fit")
    if fit:
        grid = np.linspace(speed.min(), speed.max(), 300)
        ax.plot(grid, lambert_jonas(grid, fit["a"], fit["p"], fit["v_bl"]), "-", color="tab:red",
                lw=1, label=f"Lambert-Jonas a={fit['a']:.2f}, p={fit['p']:.2f}, v_bl={fit['v_bl']:.0f}")
    ax.set_xlabel("impact speed [m/s]")
    ax.set_ylabel(f"residual velocity behind {result['target']} [m/s]")
    ax.set_title(f"{Path(result['scene']).name}: {len(runs)} runs, {result['rounds']} rounds")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    figure.tight_layout()
    dest = Path(args.dest) if args.dest else Path(args.dir) / "ballistic_limit.png"
    save_figure(figure, dest, dpi=120)
    print(f"wrote {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
