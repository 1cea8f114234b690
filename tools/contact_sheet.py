#!/usr/bin/env python
"""A contact sheet of a run's frames: the images of one view side by side in a grid, each
labelled with its time and step, as one PNG.

    python tools/contact_sheet.py OUT                    # OUT/frames/frame_*.png
    python tools/contact_sheet.py OUT --view side --columns 4

Writes OUT/plots/contact_sheet.png (contact_sheet_VIEW.png for a named view) or --dest.
At most --max-frames frames (evenly spaced, first and last included). Reads the time and step
from the frames' PNG text entries (or the step from the file name). Needs matplotlib
(pip install taichi_sph[tools]); runs headless (Agg).
"""
import argparse
import re
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.image  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
sys.path.insert(0, str(Path(__file__).resolve().parent))  # tools/: figure_output
from figure_output import save_figure  # noqa: E402  (palette PNGs: docs stay small)
import numpy as np  # noqa: E402


def frame_files(out, view):
    folder = Path(out) / "frames" if view in (None, "frames") else Path(out) / "frames" / view
    return folder, sorted(folder.glob("frame_*.png"), key=lambda p: int(re.sub(r"\D", "", p.stem) or 0))


def png_text(path):
    """The PNG's text entries (time, step, ...), {} where they cannot be read."""
    try:
        from PIL import Image
        with Image.open(path) as image:
            return dict(getattr(image, "text", {}) or {})
    except Exception:  # noqa: BLE001 - an unreadable entry only loses the label
        return {}


def nearest_in_time(files, times, parser):
    """The frame nearest to each requested time [s] (from the PNG's time entry)."""
    stamped = [(float(png_text(path)["time"]), path) for path in files if "time" in png_text(path)]
    if not stamped:
        parser.error("--times needs frames with a time entry (written by taichi_sph)")
    return [min(stamped, key=lambda item: abs(item[0] - t))[1] for t in times]


def label(path):
    """'t = 12.000 µs  (step 345)' from the PNG's text entries, or the step of the file name."""
    text = png_text(path)
    step = text.get("step") or str(int(re.sub(r"\D", "", path.stem) or 0))
    if "time" in text:
        return f"t = {float(text['time']) * 1e6:.3f} µs  (step {step})"
    return f"step {step}"


def pick(files, count):
    if count is None or len(files) <= count:
        return files
    index = np.unique(np.round(np.linspace(0, len(files) - 1, count)).astype(int))
    return [files[i] for i in index]


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="tools/contact_sheet.py",
        description="Frames of one view of a run (OUT/frames[/VIEW]/frame_STEP.png) in a grid, "
                    "labelled with time and step, as one PNG.")
    parser.add_argument("out", metavar="OUT", help="the run's output folder")
    parser.add_argument("--view", help="a named view (a <frames name=...>); default the unnamed one")
    parser.add_argument("--columns", type=int, default=4, help="thumbnails per row (default 4)")
    parser.add_argument("--max-frames", type=int, default=36,
                        help="at most this many frames, evenly spaced (default 36; 0: all)")
    parser.add_argument("--times", nargs="+", metavar="T",
                        help="the frames nearest to these times, e.g. 1.7us 12.9us (bare numbers "
                             "in seconds); replaces --max-frames")
    parser.add_argument("--width", type=float, default=4.0,
                        help="width of one thumbnail in inches at 100 dpi (default 4)")
    parser.add_argument("--dest", help="PNG to write (default OUT/plots/contact_sheet[_VIEW].png)")
    args = parser.parse_args(argv)
    if args.columns < 1:
        parser.error("--columns must be at least 1")
    folder, files = frame_files(args.out, args.view)
    if not files:
        views = sorted(p.name for p in (Path(args.out) / "frames").glob("*") if p.is_dir())
        hint = f" (views with frames: {', '.join(views)})" if views else ""
        parser.error(f"no frames in {folder}{hint}")
    if args.times:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from slice_common import parse_time
        try:
            times = [parse_time(t) for t in args.times]
        except ValueError as error:
            parser.error(f"--times: {error}")
        files = nearest_in_time(files, times, parser)
    else:
        files = pick(files, args.max_frames or None)
    first = matplotlib.image.imread(files[0])
    aspect = first.shape[0] / first.shape[1]
    columns = min(args.columns, len(files))
    rows = -(-len(files) // columns)
    figure, axes = plt.subplots(rows, columns, squeeze=False,
                                figsize=(args.width * columns, (args.width * aspect + 0.3) * rows))
    for ax in axes.flat:
        ax.axis("off")
    for ax, path in zip(axes.flat, files):
        ax.imshow(matplotlib.image.imread(path), interpolation="antialiased")
        ax.set_title(label(path), fontsize=9)
    title = Path(args.out).name + ("" if args.view in (None, "frames") else f" / {args.view}")
    figure.suptitle(f"{title}: {len(files)} frames", fontsize=11)
    figure.tight_layout()
    suffix = "" if args.view in (None, "frames") else f"_{args.view}"
    dest = Path(args.dest) if args.dest else Path(args.out) / "plots" / f"contact_sheet{suffix}.png"
    dest.parent.mkdir(parents=True, exist_ok=True)
    save_figure(figure, dest, dpi=100)
    plt.close(figure)
    print(f"wrote {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
