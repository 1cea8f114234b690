"""Shared by the slice plotting tools: read OUT/slices/NAME.h5 (layout: docs/outputs.md)
through taichi_sph.output, which imports h5py and NumPy, not Taichi (the tools start fast)."""
import os

import numpy as np

from taichi_sph.output.files import read_slice  # h5py and NumPy only: the tools never start Taichi

TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}
DERIVED = {"velocity_x": 0, "velocity_y": 1, "velocity_z": 2}


def add_common_arguments(parser):
    parser.add_argument("out", help="the run's output folder (holds slices/NAME.h5)")
    parser.add_argument("name", help="the slice's name")
    parser.add_argument("--field", help="field to plot (default: the slice's first scalar field); "
                                        "from a stored velocity vector also velocity_x|y|z and "
                                        "velocity_norm, the norm of the interpolated vector (not "
                                        "velocity_magnitude, the interpolated particle speed)")
    parser.add_argument("--times", nargs="+", metavar="T",
                        help="times to plot, e.g. 0 2us 4.5us (bare numbers in seconds); the "
                             "nearest sample is taken (default: up to 6 evenly spread samples)")
    parser.add_argument("--range", nargs=2, type=float, metavar=("LOW", "HIGH"),
                        help="colour range in SI units (default: automatic, shared by all times)")
    parser.add_argument("--cmap", default="viridis", help="matplotlib colour map (default viridis)")
    parser.add_argument("--dest", help="folder for the PNG files (default OUT/plots)")
    parser.add_argument("--dpi", type=int, default=120, help="resolution of the PNG files")


def load_slice(out, name, parser):
    path = os.path.join(out, "slices", f"{name}.h5")
    if not os.path.isfile(path):
        folder = os.path.join(out, "slices")
        known = sorted(f[:-3] for f in os.listdir(folder) if f.endswith(".h5")) \
            if os.path.isdir(folder) else []
        parser.error(f"no slice file {path}" + (f" (slices there: {', '.join(known)})" if known
                                                else ""))
    data = read_slice(path)
    if len(data["time"]) == 0:
        parser.error(f"{path} holds no sample yet")
    return data, path


def field_values(data, field, parser):
    """(field name, values (T, ...), SI unit) of a stored or derived scalar field."""
    fields = list(data["attrs"]["fields"])
    units = dict(zip(fields, data["attrs"]["units"]))
    if field is None:
        scalars = [f for f in fields if f != "velocity"]
        field = scalars[0] if scalars else "velocity_norm"
    if field in fields and field != "velocity":
        return field, data[field].astype(np.float64), units[field]
    if "velocity" in fields and (field in DERIVED or field == "velocity_norm"):
        # components of the interpolated vector are the interpolated components (linear)
        vector = data["velocity"].astype(np.float64)
        values = np.linalg.norm(vector, axis=-1) if field == "velocity_norm" \
            else vector[..., DERIVED[field]]
        return field, values, units["velocity"]
    parser.error(f"field '{field}' is not in this slice (it holds: {', '.join(fields)})")


def parse_time(text):
    text = text.strip()
    for unit in sorted(TIME_UNITS, key=len, reverse=True):
        if text.endswith(unit):
            return float(text[: -len(unit)]) * TIME_UNITS[unit]
    return float(text)


def chosen_samples(times, requested, parser, default_count):
    """Indices of the samples nearest to the requested times (default: evenly spread)."""
    if not requested:
        count = min(default_count, len(times))
        return sorted(set(np.linspace(0, len(times) - 1, count).round().astype(int).tolist()))
    indices = []
    for text in requested:
        try:
            wanted = parse_time(text)
        except ValueError:
            parser.error(f"--times: expected a time such as 2us, got '{text}'")
        indices.append(int(np.argmin(np.abs(times - wanted))))
    return sorted(set(indices))


def output_folder(args):
    folder = args.dest or os.path.join(args.out, "plots")
    os.makedirs(folder, exist_ok=True)
    return folder


def label(field, unit):
    return f"{field} [{unit}]" if unit else field
