"""theory.md §9.3: a plate run ends no earlier than 100 us after impact. For each
bundled scene that judges a plate outcome, the impact time is the gap between the projectile's
leading face and the target's front face along the impact axis, over the initial speed (the
particles at a coarse spacing; each face half a spacing beyond its outermost particle centres).
For the satellite's inner shell that free-flight time is a lower bound (the ball slows in the
outer shell), so the check is necessary there, not sufficient. scenes/hypervelocity.xml is left
out on purpose: a debris-cloud scene whose plate is through within 1 us (its comment says why)."""
from pathlib import Path

import numpy as np
import pytest

from taichi_sph.scene.reader import load_scene

SCENES = Path(__file__).resolve().parents[1] / "scenes"
JUDGED_AFTER_IMPACT = 100e-6   # [s]
COARSE = {"cube": 0.576e-3, "tile": 0.45e-3, "sphere": 0.6e-3, "satellite": 0.03,
          "ballistic_demo": 0.5e-3}


def impact_times(scene) -> dict:
    """{target body: free-flight time [s] from t = 0 until the projectile's leading face reaches
    the target's front face, along the projectile's velocity}."""
    (projectile,) = [b for b in scene.bodies if b.role == "projectile"]
    velocity = np.asarray(projectile.velocity, float)
    speed = np.linalg.norm(velocity)
    direction = velocity / speed
    centre = projectile.positions.mean(axis=0)
    centre -= (centre @ direction) * direction     # a quarter model's axis: through x = y = 0
    lateral = projectile.positions - np.outer(projectile.positions @ direction, direction)
    radius = np.linalg.norm(lateral - centre, axis=1).max() + projectile.dx / 2
    leading = (projectile.positions @ direction).max() + projectile.dx / 2
    times = {}
    for target in (b for b in scene.bodies if b.role == "target"):
        s = target.positions @ direction
        offset = target.positions - np.outer(s, direction) - centre
        near = np.linalg.norm(offset, axis=1) <= radius
        front = s[near].min() - target.dx / 2
        times[target.name] = (front - leading) / speed
    return times


@pytest.mark.parametrize("name", sorted(COARSE))
def test_plate_scene_ends_at_least_100_us_after_impact(name):
    scene = load_scene(SCENES / f"{name}.xml", dx=COARSE[name])
    times = impact_times(scene)
    assert times and all(t > 0 for t in times.values()), times
    for target, impact in times.items():
        assert scene.solver.end_time >= impact + JUDGED_AFTER_IMPACT, (target, impact)


def test_impact_time_of_the_cube_scene_is_its_gap_over_its_speed():
    """The measurement itself: the cube starts 1 mm above the plate at 1150 m/s; the lattice
    puts a body's face within half a spacing of the scene's."""
    times = impact_times(load_scene(SCENES / "cube.xml", dx=COARSE["cube"]))
    assert times["plate"] == pytest.approx(1e-3 / 1150, abs=COARSE["cube"] / 2 / 1150)
