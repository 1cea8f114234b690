#!/usr/bin/env python
"""Plot a line slice (OUT/slices/NAME.h5): profiles along the line at chosen times, and an
x-t diagram (distance along the line against time, coloured by the field).

    python tools/plot_line_slice.py OUT axis --field pressure --times 0 2us 4us

Writes OUT/plots/NAME_FIELD_profiles.png and OUT/plots/NAME_FIELD_xt.png (or into --dest).
A velocity component or magnitude can be plotted from a stored `velocity` vector.
Needs matplotlib (pip install taichi_sph[tools]); runs headless (Agg).
"""
import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parent))  # tools/: figure_output
from figure_output import save_figure  # noqa: E402  (palette PNGs: docs stay small)
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from slice_common import (add_common_arguments, chosen_samples, field_values, label,  # noqa: E402
                          load_slice, output_folder)


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="tools/plot_line_slice.py",
        description="Profiles at chosen times and an x-t diagram of a line slice.")
    add_common_arguments(parser)
    args = parser.parse_args(argv)
    data, path = load_slice(args.out, args.name, parser)
    if data["attrs"]["type"] != "line":
        parser.error(f"{path} is a {data['attrs']['type']} slice, not a line")
    field, values, unit = field_values(data, args.field, parser)
    points = data["points"]
    distance = np.linalg.norm(points - points[0], axis=1) * 1e3  # mm along the line
    times = data["time"]
    folder = output_folder(args)
    samples = chosen_samples(times, args.times, parser, default_count=6)

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=args.dpi)
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, len(samples)))
    for colour, index in zip(colours, samples):
        ax.plot(distance, values[index], color=colour, label=f"t = {times[index] * 1e6:.3g} us")
    ax.set_xlabel("distance along the line from its first point [mm]")
    ax.set_ylabel(label(field, unit))
    ax.set_title(f"{data['attrs'].get('scene', '')} slice '{args.name}': {field}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    profiles = os.path.join(folder, f"{args.name}_{field}_profiles.png")
    save_figure(fig, profiles, dpi=fig.dpi)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 5), dpi=args.dpi)
    masked = np.ma.masked_invalid(values)
    low, high = args.range if args.range else (None, None)
    if len(times) > 1:
        mesh = ax.pcolormesh(distance, times * 1e6, masked, shading="nearest", cmap=args.cmap,
                             vmin=low, vmax=high)
    else:  # a single sample: one row
        mesh = ax.pcolormesh(distance, np.array([0.0, 1.0]) * 1e6 * max(times[0], 1e-9),
                             np.ma.vstack([masked, masked]), shading="nearest", cmap=args.cmap,
                             vmin=low, vmax=high)
    fig.colorbar(mesh, ax=ax, label=label(field, unit))
    ax.set_xlabel("distance along the line from its first point [mm]")
    ax.set_ylabel("time [us]")
    ax.set_title(f"slice '{args.name}': {field} (x-t diagram; blank: no material)")
    fig.tight_layout()
    diagram = os.path.join(folder, f"{args.name}_{field}_xt.png")
    save_figure(fig, diagram, dpi=fig.dpi)
    plt.close(fig)
    print(profiles)
    print(diagram)
    return 0


if __name__ == "__main__":
    sys.exit(main())
