"""Taylor bar, second material: a 6061-T6 aluminium rod on a rigid anvil (Wilkins & Guinan 1973)
against the measured final length and footprint.

The scene is `scene.xml` beside this file, the measured values and their sources
`reference.json`; the measurement and the run are the copper case's
(validation/taylor_bar/case.py: final length and impact-face diameter from the particle
state at `measure_at_us`), with this rod's radius and levels: 12 and 19 particles across the
radius (coarse, fine), at which the lattice rod holds 74 and 117 layers of the 23.47 mm rod
(+0.1 % and -0.03 % in length)."""
from __future__ import annotations

from pathlib import Path

from validation.taylor_bar import case as copper

HERE = Path(__file__).resolve().parent
SCENE = HERE / "scene.xml"
REFERENCE = HERE / "reference.json"


def load_reference() -> dict:
    return copper.load_reference(REFERENCE)


RESOLUTIONS = load_reference()["particles_across_radius"]
RADIUS = 0.5 * load_reference()["test"]["initial_diameter"]


def spacing(resolution: str, per_radius: int | None = None) -> float:
    return copper.spacing(resolution, per_radius, RADIUS, RESOLUTIONS)


def build(resolution: str, overrides=(), per_radius: int | None = None):
    return copper.build(resolution, overrides, per_radius, SCENE, RADIUS, RESOLUTIONS)


def run(resolution: str, arch: str = "cpu", overrides=(), log=print,
        per_radius: int | None = None) -> dict:
    return copper.run(resolution, arch, overrides, log, per_radius, SCENE, REFERENCE, RESOLUTIONS)
