"""The seed's four experiments (theory.md §9.3) as tools/reproduce_seed.py runs them: each
scene's levels, the materials whose model a run switches, the seed's figure times and outcome.
Definitions only; the campaign is tools/reproduce_seed.py, its tables tools/seed_tables.py."""
from __future__ import annotations

from dataclasses import dataclass

SCHEMES = ("hybrid", "riemann", "viscosity")
MODELS = ("seed", "johnson-cook")
LEVELS = ("coarse", "fine")        # what a campaign runs unless --level says otherwise
ALL_LEVELS = LEVELS + ("third",)   # third: finer than fine (cube ~1 h on 2 threads; tile GPU-sized)
DEFAULT = ("hybrid", "seed")


@dataclass(frozen=True)
class Experiment:
    scene: str                 # scene file, relative to the repository root
    perforated: bool           # the seed's outcome (LS-DYNA, the experiment, the seed's SPH)
    levels: dict               # level -> lattice spacing (the --dx of the run)
    materials: tuple           # material names whose model is switched
    figure_times_us: tuple     # the times of the seed's figures
    seed_section: str
    target: str = "plate"      # the body whose perforation decides the outcome


# Levels: `fine` is the scene's own spacing for the plate experiments (16 fragment layers,
# docs/scene-format.md), `coarse` 1.5-1.6x coarser, chosen so that the fragment or the plate
# keeps whole layers. The satellite's own spacing (8.5 mm, 2.7 million particles) needs a GPU:
# both of its levels here are coarser. `third` is 1.5x (cube: 24 layers, 0.24 mm, about 183,000
# particles) and 2x (tile: 56 x 56 x 18 layers, 0.15 mm, about 1.34 million) finer than `fine`,
# the spacings the scenes' comments name; the cube's took 3,282 s on 2 CPU threads, the tile's
# is a GPU run (docs/studies/levels.md).
EXPERIMENTS = {
    "cube": Experiment("scenes/cube.xml", True, {"coarse": "0.576 mm", "fine": "0.36 mm",
                                                 "third": "0.24 mm"},
                       ("steel20", "steel09g2s"),
                       (1.7, 12.9, 19.3, 25.8, 32.3, 38.8, 45.3, 51.8), "5.1"),
    "tile": Experiment("scenes/tile.xml", False, {"coarse": "0.45 mm", "fine": "0.3 mm",
                                                  "third": "0.15 mm"},
                       ("steel20", "steel09g2s"),
                       (0.59, 3.9, 7.8, 10.4, 13.0, 15.6, 18.2, 20.8), "5.2"),
    "sphere": Experiment("scenes/sphere.xml", True, {"coarse": "0.6 mm", "fine": "0.375 mm"},
                         ("steel20", "steel09g2s"),
                         (0.0, 11.7, 13.0, 24.7, 37.6, 44.1, 55.9, 65.0), "5.3"),
    "satellite": Experiment("scenes/satellite.xml", True, {"coarse": "30 mm", "fine": "20 mm"},
                            ("iron", "plastic"), (417.0, 814.0), "5.4", target="inner_shell"),
}

# The committed summaries of the current physics revision (theory.md §9.3), by run
# (scene/level/scheme/model): each is the summary.json of `tools/reproduce_seed.py`'s run of
# that key, copied into docs/results/. `tools/reproduce_seed.py --committed` tabulates them
# without running anything; that table is docs/results.md's. A rerun replaces the file and
# its line here.
COMMITTED = {
    "cube/coarse/hybrid/seed": "docs/results/cube_coarse_rev3/summary.json",
    "tile/coarse/hybrid/seed": "docs/results/tile_coarse_rev3/summary.json",
    "sphere/coarse/hybrid/seed": "docs/results/sphere_coarse_rev3/summary.json",
    "satellite/coarse/hybrid/seed": "docs/results/satellite_coarse_rev3/summary.json",
    "cube/fine/hybrid/seed": "docs/results/cube_fine_rev3/summary.json",
    "sphere/fine/hybrid/seed": "docs/results/sphere_fine_rev3/summary.json",
    "satellite/fine/hybrid/seed": "docs/results/satellite_fine_rev3/summary.json",
}
