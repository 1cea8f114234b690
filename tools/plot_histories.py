#!/usr/bin/env python
"""Time histories of a run from its particle dumps (OUT/particles/particles_*.h5): total energy
(kinetic + internal, and each part), momentum components, the centre-of-mass velocity of each
body, and the maximum pressure (overall and per body).

    python tools/plot_histories.py OUT [--dest DIR] [--dpi 120]

Writes into OUT/plots (or --dest): histories_energy.png, histories_momentum.png,
histories_com_velocity.png, histories_max_pressure.png, and the numbers as histories.csv.
The time resolution is that of the dumps (<particles every="...">). Needs matplotlib
(pip install taichi_sph[tools]); runs headless (Agg), without importing taichi_sph.
"""
import argparse
import glob
import os

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parent))  # tools/: figure_output
from figure_output import save_figure  # noqa: E402  (palette PNGs: docs stay small)
import numpy as np  # noqa: E402


def read_histories(out):
    """Dict of per-dump quantities (arrays over the dumps, ordered by time)."""
    paths = sorted(glob.glob(os.path.join(out, "particles", "particles_*.h5")))
    rows = []
    names = []
    for path in paths:
        with h5py.File(path, "r") as f:
            m = f["mass"][...].astype(np.float64)
            u = f["velocity"][...].astype(np.float64)
            e = f["internal_energy"][...].astype(np.float64)
            p = f["pressure"][...].astype(np.float64)
            body = f["body"][...]
            names = [n.decode() if isinstance(n, bytes) else str(n) for n in f.attrs["body_names"]]
            row = {"time": float(f.attrs["time"]), "step": int(f.attrs["step"]),
                   "kinetic": 0.5 * float(np.sum(m * np.sum(u * u, axis=1))),
                   "internal": float(np.sum(m * e)),
                   "momentum": (m[:, None] * u).sum(axis=0), "max_pressure": float(np.max(p))}
            for index, name in enumerate(names):
                mask = body == index
                mass = m[mask].sum()
                row[f"com_velocity:{name}"] = ((m[mask, None] * u[mask]).sum(axis=0) / mass
                                               if mass > 0 else np.full(3, np.nan))
                row[f"max_pressure:{name}"] = float(np.max(p[mask])) if mask.any() else np.nan
            rows.append(row)
    rows.sort(key=lambda r: (r["time"], r["step"]))
    data = {key: np.array([r[key] for r in rows]) for key in (rows[0] if rows else {})}
    return data, names, len(paths)


def write_csv(path, data, names):
    columns = ["time", "step", "kinetic", "internal", "total"]
    table = [data["time"], data["step"], data["kinetic"], data["internal"],
             data["kinetic"] + data["internal"]]
    for axis, label in enumerate("xyz"):
        columns.append(f"momentum_{label}")
        table.append(data["momentum"][:, axis])
    columns.append("max_pressure")
    table.append(data["max_pressure"])
    for name in names:
        for axis, label in enumerate("xyz"):
            columns.append(f"com_velocity_{label}:{name}")
            table.append(data[f"com_velocity:{name}"][:, axis])
        columns.append(f"max_pressure:{name}")
        table.append(data[f"max_pressure:{name}"])
    np.savetxt(path, np.column_stack(table), delimiter=",", header=",".join(columns), comments="")


def _finish(fig, ax, path, ylabel, title):
    for a in np.atleast_1d(ax):
        a.set_xlabel("time [us]")
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize="small")
    np.atleast_1d(ax)[0].set_ylabel(ylabel)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=fig.dpi)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="tools/plot_histories.py",
        description="Time histories from a run's particle dumps: energies, momentum, "
                    "centre-of-mass velocity per body, maximum pressure (PNG + CSV).")
    parser.add_argument("out", help="the run's output folder (holds particles/particles_*.h5)")
    parser.add_argument("--dest", help="folder for the PNG and CSV files (default OUT/plots)")
    parser.add_argument("--dpi", type=int, default=120, help="resolution of the PNG files")
    args = parser.parse_args(argv)
    data, names, count = read_histories(args.out)
    if count == 0:
        parser.error(f"no particle dumps in {os.path.join(args.out, 'particles')}")
    folder = args.dest or os.path.join(args.out, "plots")
    os.makedirs(folder, exist_ok=True)
    t = data["time"] * 1e6
    title = f"{os.path.basename(os.path.normpath(args.out))}: {count} dumps"
    written = []

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=args.dpi)
    ax.plot(t, data["kinetic"] + data["internal"], "k-o", ms=3, label="total")
    ax.plot(t, data["kinetic"], label="kinetic")
    ax.plot(t, data["internal"], label="internal")
    written.append(os.path.join(folder, "histories_energy.png"))
    _finish(fig, ax, written[-1], "energy [J]", f"{title}: energy")

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=args.dpi)
    for axis, label in enumerate("xyz"):
        ax.plot(t, data["momentum"][:, axis], "-o", ms=3, label=f"p_{label}")
    written.append(os.path.join(folder, "histories_momentum.png"))
    _finish(fig, ax, written[-1], "momentum [kg m/s]", f"{title}: total momentum")

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), dpi=args.dpi, sharex=True)
    for axis, (a, label) in enumerate(zip(axes, "xyz")):
        for name in names:
            a.plot(t, data[f"com_velocity:{name}"][:, axis], "-o", ms=3, label=name)
        a.set_title(f"v_{label}")
    written.append(os.path.join(folder, "histories_com_velocity.png"))
    _finish(fig, axes, written[-1], "centre-of-mass velocity [m/s]",
            f"{title}: centre-of-mass velocity per body")

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=args.dpi)
    ax.plot(t, data["max_pressure"] / 1e9, "k-o", ms=3, label="all bodies")
    for name in names:
        ax.plot(t, data[f"max_pressure:{name}"] / 1e9, label=name)
    written.append(os.path.join(folder, "histories_max_pressure.png"))
    _finish(fig, ax, written[-1], "maximum pressure [GPa]", f"{title}: maximum pressure")

    written.append(os.path.join(folder, "histories.csv"))
    write_csv(written[-1], data, names)
    for path in written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
