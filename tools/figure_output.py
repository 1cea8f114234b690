#!/usr/bin/env python
"""PNG figures for the docs, written small: 256-colour palette images (Pillow's fast-octree
quantiser, no dithering; plots, colour maps and rendered particles lose nothing visible).

Why: the GPU machine (tools/gpu_check.sh, docs/performance.md "GPU check") receives the whole
working tree together with taichi's 54 MiB wheel in at most 64 MiB, so every tracked byte
counts; as RGBA the docs' contact sheets were 7.1 MB of the tree's 9.9 MB and left it 0.2 MiB
under the limit. tests/test_tree_size.py keeps the tracked tree within its budget.

    from figure_output import save_figure       # in tools/*.py instead of figure.savefig
    save_figure(figure, "docs/results/x.png", dpi=100)

    python tools/figure_output.py docs/results/*.png    # re-save existing PNGs as palettes
"""
from __future__ import annotations

import io
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
from taichi_sph.output import files as output  # noqa: E402  (atomic writes, as for run outputs)

COLOURS = 256


def palette_png(png: bytes) -> bytes:
    """The PNG `png` as a 256-colour palette PNG (transparency flattened onto white)."""
    from PIL import Image
    image = Image.open(io.BytesIO(png))
    if image.mode in ("RGBA", "LA", "P"):
        rgba = image.convert("RGBA")
        image = Image.new("RGB", rgba.size, (255, 255, 255))
        image.paste(rgba, mask=rgba.getchannel("A"))
    else:
        image = image.convert("RGB")
    quantised = image.quantize(colors=COLOURS, method=Image.Quantize.FASTOCTREE,
                               dither=Image.Dither.NONE)
    buffer = io.BytesIO()
    quantised.save(buffer, format="png", optimize=True)
    return buffer.getvalue()


def save_figure(figure, dest, dpi: int = 100):
    """matplotlib's `figure.savefig(dest, dpi=dpi)`, written (atomically) as a palette PNG."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    output.write_bytes(dest, palette_png(buffer.getvalue()))


def main(argv=None) -> int:
    paths = [Path(p) for p in (sys.argv[1:] if argv is None else argv)]
    if not paths:
        print(__doc__)
        return 2
    before = after = 0
    for path in paths:
        original = path.read_bytes()
        small = palette_png(original)
        before += len(original)
        if len(small) < len(original):
            output.write_bytes(path, small)
        after += min(len(small), len(original))
    print(f"{len(paths)} PNGs: {before} -> {after} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
