#!/usr/bin/env python
"""Plot a plane slice (OUT/slices/NAME.h5) as a heat map per chosen time, in the plane's own
coordinates (distance from the first corner along the first edge, and normal to it within the
plane, so a slanted parallelogram is drawn with its true shape). A box slice is drawn one layer
at a time (--layer, default the middle one along its third edge).

    python tools/plot_plane_slice.py OUT section --field pressure --times 2us 10us

Writes OUT/plots/NAME_FIELD_000123.png per sample (the number is the sample's step), or into
--dest. The colour range is shared by all times (or --range LOW HIGH). Needs matplotlib
(pip install taichi_sph[tools]); runs headless (Agg).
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


def plane_coordinates(points):
    """(X, Y) in mm of (N, M, 3) points: X along the first edge, Y normal to it in the plane."""
    origin = points[0, 0]
    first = points[-1, 0] - origin
    second = points[0, -1] - origin
    e1 = first / np.linalg.norm(first) if np.linalg.norm(first) > 0 else np.array([1.0, 0, 0])
    rest = second - second.dot(e1) * e1
    if np.linalg.norm(rest) > 0:
        e2 = rest / np.linalg.norm(rest)
    else:
        e2 = np.cross(e1, [0, 0, 1.0]) if abs(e1[2]) < 0.9 else np.cross(e1, [1.0, 0, 0])
        e2 /= np.linalg.norm(e2)
    relative = points - origin
    return relative @ e1 * 1e3, relative @ e2 * 1e3, e1, e2


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="tools/plot_plane_slice.py",
        description="Heat maps of a plane slice (or a layer of a box slice) at chosen times.")
    add_common_arguments(parser)
    parser.add_argument("--layer", type=int, help="box slices: index along the third edge "
                                                  "(default: the middle layer)")
    args = parser.parse_args(argv)
    data, path = load_slice(args.out, args.name, parser)
    kind = data["attrs"]["type"]
    if kind not in ("plane", "box"):
        parser.error(f"{path} is a {kind} slice: use tools/plot_line_slice.py")
    field, values, unit = field_values(data, args.field, parser)
    points = data["points"]
    suffix = ""
    if kind == "box":
        layers = points.shape[2]
        layer = layers // 2 if args.layer is None else args.layer
        if not 0 <= layer < layers:
            parser.error(f"--layer: expected 0 to {layers - 1}, got {layer}")
        points, values, suffix = points[:, :, layer], values[:, :, :, layer], f"_layer{layer}"
    x, y, e1, e2 = plane_coordinates(points)
    times, steps = data["time"], data["step"]
    samples = chosen_samples(times, args.times, parser, default_count=6)
    if args.range:
        low, high = args.range
    else:
        chosen = values[samples]
        finite = chosen[np.isfinite(chosen)]
        low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        if high <= low:
            high = low + (abs(low) * 1e-6 or 1.0)
    folder = output_folder(args)
    axis_names = [" ".join(f"{c:+.2g}{n}" for c, n in zip(e, "xyz") if abs(c) > 1e-9)
                  for e in (e1, e2)]
    written = []
    for index in samples:
        fig, ax = plt.subplots(figsize=(7, 6), dpi=args.dpi)
        mesh = ax.pcolormesh(x, y, np.ma.masked_invalid(values[index]), shading="nearest",
                             cmap=args.cmap, vmin=low, vmax=high)
        fig.colorbar(mesh, ax=ax, label=label(field, unit))
        ax.set_aspect("equal")
        ax.set_xlabel(f"along {axis_names[0]} [mm]")
        ax.set_ylabel(f"along {axis_names[1]} [mm]")
        ax.set_title(f"slice '{args.name}'{suffix.replace('_', ' ')}: {field}, "
                     f"t = {times[index] * 1e6:.4g} us")
        fig.tight_layout()
        name = os.path.join(folder, f"{args.name}{suffix}_{field}_{int(steps[index]):06d}.png")
        save_figure(fig, name, dpi=fig.dpi)
        plt.close(fig)
        written.append(name)
    print("\n".join(written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
