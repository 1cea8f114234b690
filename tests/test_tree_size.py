"""The working tree travels to the GPU machine together with the wheels tools/gpu_check.sh
installs there (docs/performance.md "GPU check"), in at most 64 MiB: the tracked files must
leave room for taichi 1.7.4's cp312 wheel (54 MiB) and meshio and dill (about 0.3 MiB). And the
docs' figures are 256-colour palette PNGs (tools/figure_output.py), which keep them about 5x
smaller than the RGBA that matplotlib writes."""
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MiB = 1 << 20
DEVICE_LIMIT = 64 * MiB      # what one call to the device machine may carry
TAICHI_WHEEL = 54 * MiB      # taichi-1.7.4-cp312 manylinux wheel
OTHER_WHEELS = MiB // 2      # meshio, dill, and a margin
TREE_BUDGET = DEVICE_LIMIT - TAICHI_WHEEL - OTHER_WHEELS


def _tracked() -> list:
    listing = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True)
    return [ROOT / name for name in listing.stdout.decode().split("\0") if name]


def test_tracked_tree_fits_beside_the_wheels():
    total = sum(path.stat().st_size for path in _tracked() if path.is_file())
    assert total <= TREE_BUDGET, (
        f"the tracked files take {total / MiB:.2f} MiB: with the wheels that is over the device "
        f"machine's {DEVICE_LIMIT // MiB} MiB (budget {TREE_BUDGET / MiB:.2f} MiB)")


def test_docs_figures_are_palette_pngs():
    from PIL import Image
    figures = [p for p in _tracked() if p.suffix == ".png" and "docs" in p.relative_to(ROOT).parts]
    assert figures
    wide = [str(p.relative_to(ROOT)) for p in figures if Image.open(p).mode != "P"]
    assert not wide, f"not palette PNGs (save through tools/figure_output.py): {wide}"


def test_tools_save_figures_as_palette_pngs(tmp_path):
    """tools/figure_output.save_figure (what every plotting tool calls) writes a palette PNG of
    the figure's size, smaller than matplotlib's own RGBA file of the same figure."""
    import sys
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image
    sys.path.insert(0, str(ROOT / "tools"))
    import figure_output
    figure, axes = plt.subplots(figsize=(4, 3))
    axes.imshow([[i * j for i in range(64)] for j in range(64)], cmap="viridis")
    figure.savefig(tmp_path / "rgba.png", dpi=100)
    figure_output.save_figure(figure, tmp_path / "small.png", dpi=100)
    plt.close(figure)
    small, rgba = Image.open(tmp_path / "small.png"), Image.open(tmp_path / "rgba.png")
    assert small.mode == "P" and small.size == rgba.size == (400, 300)
    assert (tmp_path / "small.png").stat().st_size < (tmp_path / "rgba.png").stat().st_size
    assert not list(tmp_path.glob(".*.tmp"))   # written atomically: no temporary left
