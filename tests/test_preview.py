"""The preview (drawn by the frames' Taichi kernels, no Vulkan): a non-empty image whose
non-background pixels lie where the bodies are, a legend below the views naming each
body's colour and each slice's outline, and no GGUI window opened on the way."""
import numpy as np

from taichi_sph.output import font, render
from taichi_sph.scene.description import Body, OutputSettings, SliceSpec

import pytest

from conftest import box_lattice, elastic_material, scene

W, H = 400, 300


@pytest.fixture(autouse=True)
def no_ggui(monkeypatch):
    """A machine without Vulkan: opening a GGUI window fails as Taichi's does there."""
    import taichi as ti

    def window(*args, **kwargs):
        raise RuntimeError("Vulkan must be available for GGUI")
    monkeypatch.setattr(ti.ui, "Window", window)


def _two_blocks():
    m = elastic_material()
    # a block centred in view, and a small one off to +x (right in the section view from -y)
    main = Body("main", m.name, box_lattice([0, 0, 0], [0.02, 0.02, 0.02], 0.002), 0.002)
    side = Body("side", m.name, box_lattice([0.03, 0, 0], [0.006, 0.006, 0.006], 0.002), 0.002)
    return scene([main, side], [m])


def _with_slices(sc):
    line = SliceSpec("axis", "line", ((0, 0, 0.02), (0, 0, -0.02)), (11,), ("density",), 1e-6)
    plane = SliceSpec("cut", "plane", ((-0.02, 0, -0.02), (0.02, 0, -0.02), (-0.02, 0, 0.02)),
                      (5, 5), ("density",), 1e-6)
    sc.output = OutputSettings(dir="out", every=1e-6, slices=[line, plane])
    return sc


def _pixels_of(image, colour):
    return np.all(image == (np.asarray(colour) * 255.0 + 0.5).astype(np.uint8), axis=2)


def test_preview_draws_bodies_where_they_are(tmp_path):
    image = render.preview(_two_blocks(), tmp_path / "preview.png", width=W, height=H)
    assert (tmp_path / "preview.png").stat().st_size > 1000
    section = image[:H, W:, :]
    drawn = np.any(section < 250, axis=2)
    assert 0.01 < drawn.mean() < 0.6
    # the main block's colour (body 0) sits left of the side block's (body 1)
    colour0 = (render.BODY_COLOURS[0] * 255).astype(int)
    colour1 = (render.BODY_COLOURS[1] * 255).astype(int)

    def columns_of(colour):
        close = np.all(np.abs(section.astype(int) - colour) < 60, axis=2)
        return np.nonzero(close)[1]
    assert len(columns_of(colour0)) and len(columns_of(colour1))
    assert columns_of(colour0).mean() < columns_of(colour1).mean()
    # nothing drawn in the view's corners (background)
    assert not drawn[:20, :20].any() and not drawn[-20:, -20:].any()


def test_legend_below_the_views_shows_each_body_colour_and_slice_outline(tmp_path):
    sc = _with_slices(_two_blocks())
    image = render.preview(sc, tmp_path / "preview.png", width=W, height=H)
    entries = render.legend_entries(sc)
    titles = ["a", "b"]  # only their number enters the layout
    box = render.legend_layout(titles, entries, W, H)
    assert image.shape == (H + box["height"], 2 * W, 3)
    legend = image[H:]
    assert np.any(legend < 100)  # text was drawn into the strip
    assert [kind for kind, _, _ in entries] == ["body", "body", "line", "outline"]
    colours = [colour for _, _, colour in entries]
    # four different colours: body 0, body 1, the line slice's, the plane slice's
    assert len({tuple(np.round(c, 3)) for c in colours}) == 4
    symbol_h = box["line"] - 2 * box["scale"]
    symbol_w = 2 * font.CELL_WIDTH * box["scale"]
    for (x, y), (kind, label, colour) in zip(box["entries"], entries):
        here = _pixels_of(legend[y:y + symbol_h, x:x + symbol_w], colour)
        elsewhere = _pixels_of(legend, colour).sum() - here.sum()
        assert elsewhere == 0, label  # each colour's symbol is the only one of that colour
        if kind == "body":  # a filled swatch
            assert here.all(), label
        elif kind == "line":  # a horizontal stroke across the symbol, not filled
            assert here.any(axis=0).all() and 0 < here.mean() < 0.5, label
        else:  # a rectangle outline: the border set, the inside empty
            assert here[0].all() and here[-1].all() and here[:, 0].all() and here[:, -1].all()
            assert not here[2 * box["scale"]:-2 * box["scale"], 2 * box["scale"]:-2 * box["scale"]].any()
        # the label is drawn right of the symbol, on the symbol's row
        label_w = font.text_size(label, box["scale"])[0]
        text = legend[y:y + box["line"], x + box["symbol"]:x + box["symbol"] + label_w]
        assert np.any(text < 100), label
    # the bodies are drawn in their legend colours: "main" (centred) left of "side" (at +x) in
    # the section view, and the slices' outlines in theirs
    views = image[:H]
    section = views[:, W:].astype(int)
    columns = [np.nonzero(np.all(np.abs(section - (np.asarray(c) * 255).astype(int)) < 60, axis=2))[1]
               for _, _, c in entries[:2]]
    assert len(columns[0]) > 50 and len(columns[1]) > 5
    assert columns[0].mean() < W / 2 < columns[1].mean()
    for kind, label, colour in entries[2:]:
        near = np.all(np.abs(views.astype(int) - (np.asarray(colour) * 255).astype(int)) < 40, axis=2)
        assert near.sum() > 50, label


def test_legend_rows_wrap_within_the_image_width():
    m = elastic_material()
    bodies = [Body(f"body_with_a_long_name_{k}", m.name, box_lattice([0.01 * k, 0, 0], [0.002] * 3,
                                                                    0.001), 0.001)
              for k in range(8)]
    entries = render.legend_entries(scene(bodies, [m]))
    box = render.legend_layout(["a", "b"], entries, W, H)
    rows = sorted({y for _, y in box["entries"]})
    assert len(rows) > 1
    strip = render.draw_legend(["a", "b"], entries, W, H)
    assert strip.shape[0] == box["height"] and strip.shape[1] == 2 * W
    for (x, y), (_, label, _) in zip(box["entries"], entries):
        assert x + box["symbol"] + font.text_size(label, box["scale"])[0] <= 2 * W, label
        assert y + box["line"] <= box["height"]
    # the body colours cycle: body 6 has body 0's colour
    assert np.array_equal(entries[6][2], entries[0][2])
