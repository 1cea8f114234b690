#!/usr/bin/env python
"""Plot a ballistic-limit search (DIR/ballistic_limit.json of `python -m taichi_sph
ballistic-limit`): residual velocity against impact speed for every run, the Lambert-Jonas fit,
and V50 with its bracket. The residual velocity drawn is the one the fit was made of (the
result's `fit_velocity`: relative to the plate's centre of mass, theory.md §9.3; the
absolute one for a search made before that existed).

    python tools/plot_ballistic_limit.py DIR [--dest PNG]
    python tools/plot_ballistic_limit.py LABEL=DIR LABEL=DIR ... --dest PNG   # overlaid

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


def _read(parser, folder):
    path = Path(folder) / RESULT
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as error:
        parser.error(f"cannot read {path}: {error}")


def _runs(result):
    runs = result["runs"]
    speed = np.array([r["speed"] for r in runs])
    key = result.get("fit_velocity", "residual_velocity")
    residual = np.array([r.get(key) or 0.0 for r in runs])
    hit = np.array([r["perforated"] for r in runs])
    return speed, residual, hit


def plot_one(ax, result):
    """One search: its runs, bracket, V50 and fit."""
    speed, residual, hit = _runs(result)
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
    ax.set_title(f"{Path(result['scene']).name}: {len(result['runs'])} runs, {result['rounds']} rounds")
    return {}


def plot_many(ax, labelled):
    """Several searches on one axis, a colour each: perforating runs filled, holding runs open
    (at 0 m/s), V50 a dashed line, each fit drawn over its own runs' speeds."""
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for (label, result), colour in zip(labelled, colours * 4):
        speed, residual, hit = _runs(result)
        ax.plot(speed[hit], residual[hit], "o", color=colour)
        ax.plot(speed[~hit], residual[~hit], "o", mfc="none", color=colour)
        ax.axvline(result["v50"], color=colour, lw=1, ls="--",
                   label=f"{label}: V50 = {result['v50']:.1f} m/s")
        fit = result.get("fit")
        if fit:
            grid = np.linspace(fit["v_bl"], speed.max(), 200)
            ax.plot(grid, lambert_jonas(grid, fit["a"], fit["p"], fit["v_bl"]), "-", color=colour, lw=1)
    ax.set_title(f"{Path(labelled[0][1]['scene']).name}: {len(labelled)} searches "
                 "(filled: perforated, open: held)")
    return {"loc": "upper center", "bbox_to_anchor": (0.5, -0.15), "ncol": 2}   # below the axes


def main(argv=None):
    parser = argparse.ArgumentParser(prog="tools/plot_ballistic_limit.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("dirs", metavar="DIR", nargs="+",
                        help="ballistic-limit output folder(s); LABEL=DIR (split at the last =) names one in the legend "
                             "(several: overlaid, --dest needed)")
    parser.add_argument("--dest", help="PNG to write (default DIR/ballistic_limit.png)")
    args = parser.parse_args(argv)
    labelled = []
    for entry in args.dirs:
        label, _, folder = ("", "", entry) if Path(entry).exists() else entry.rpartition("=")
        labelled.append((label or Path(folder).name, _read(parser, folder)))
    if len(labelled) > 1 and not args.dest:
        parser.error("several folders need --dest")
    figure, ax = plt.subplots(figsize=(7, 4.5 if len(labelled) == 1 else 5.5))
    legend = plot_one(ax, labelled[0][1]) if len(labelled) == 1 else plot_many(ax, labelled)
    ax.set_xlabel("impact speed [m/s]")
    frame = ("relative to the plate" if labelled[0][1].get("fit_velocity") ==
             "residual_velocity_relative" else "absolute")
    ax.set_ylabel(f"residual velocity behind {labelled[0][1]['target']}, {frame} [m/s]")
    ax.legend(fontsize=8, **legend)
    ax.grid(alpha=0.3)
    figure.tight_layout()
    dest = Path(args.dest) if args.dest else Path(args.dirs[0]) / "ballistic_limit.png"
    save_figure(figure, dest, dpi=120)
    print(f"wrote {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
