"""The Borvik et al. (2002) perforation case's fast parts (validation/borvik_blunt,
docs/validation.md): its reference values are the Recht-Ipson relation it cites, its scene is
the test's projectile and plate at both levels, its first steps run, and the settling check
tells a settled run from one still changing. The runs themselves are `python validation/run.py
--case borvik_blunt`, not part of the suite."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from validation import run as validation_run  # noqa: E402
from validation.borvik_blunt import case as borvik  # noqa: E402


def test_reference_residual_velocities_are_the_rigid_plug_recht_ipson_curve():
    """v_r = a sqrt(v^2 - v_bl^2), a = m_p / (m_p + rho pi R^2 t) (Recht & Ipson 1963) at the
    measured 184.5 m/s; the tolerance is the v_r change of a 10 % V50 error."""
    reference = borvik.load_reference()
    test = reference["test"]
    plug = 7850.0 * math.pi * (test["projectile_diameter"] / 2) ** 2 * test["plate_thickness"]
    a = test["projectile_mass"] / (test["projectile_mass"] + plug)
    v_bl = test["ballistic_limit"]
    assert v_bl == 184.5
    assert reference["values"]["plug_mass"] == pytest.approx(plug, rel=1e-3)
    for factor in reference["speeds_over_ballistic_limit"]:
        v_r = a * v_bl * math.sqrt(factor ** 2 - 1.0)
        assert reference["values"][f"residual_velocity_{factor:g}"] == pytest.approx(v_r, abs=0.01)
        tolerance = 0.1 * v_bl * a * factor / math.sqrt(factor ** 2 - 1.0) / v_r
        assert reference["tolerances"][f"residual_velocity_{factor:g}"] == \
            pytest.approx(tolerance, abs=0.005)


@pytest.mark.parametrize("resolution, layers", [("coarse", 12), ("fine", 20)])
def test_scene_is_the_test_projectile_and_plate_at_each_level(resolution, layers):
    """Quarter model: the projectile's mass within 1 % of 197 g (x 4), the plate `layers`
    particles thick between z = -12 mm and 0, the projectile above it moving at the speed
    asked along -z."""
    scene = borvik.build(resolution, 202.95)
    plate, projectile = scene.bodies
    assert [b.name for b in scene.bodies] == ["plate", "projectile"]
    dx = plate.dx
    assert dx == pytest.approx(12e-3 / layers)
    density = 7850.0
    mass = 4 * len(projectile.positions) * density * dx ** 3
    assert mass == pytest.approx(0.197, rel=0.01)
    z = plate.positions[:, 2]
    assert len(np.unique(np.round(z / dx, 6))) == layers
    assert z.min() - dx / 2 == pytest.approx(-12e-3, abs=1e-9)
    assert z.max() + dx / 2 == pytest.approx(0.0, abs=1e-9)
    gap = projectile.positions[:, 2].min() - z.max()
    assert gap > 2 * scene.solver.h_factor * dx            # no pair across the gap at t = 0
    assert np.allclose(projectile.velocity, (0.0, 0.0, -202.95))
    assert all(b.type == "symmetry" for b in scene.boundaries) and len(scene.boundaries) == 2
    assert (plate.positions[:, :2] > 0).all()       # the quarter x > 0, y > 0


def test_first_steps_run_and_conserve_momentum_and_energy():
    """Twenty steps at 6 particles through the plate (dx = 2 mm, where the bodies are within
    2h at the start, so the contact acts from the first step): no numerical failure, the
    momentum along the axis (no boundary normal to it) and the total energy unchanged (the
    symmetry planes take up the lateral momentum of the quarter)."""
    from taichi_sph.solver.simulation import Simulation
    scene = borvik.build("coarse", 276.75, through_thickness=6)
    sim = Simulation(scene, arch="cpu")
    before = sim.diagnostics()
    for _ in range(20):
        sim.step()
    after = sim.diagnostics()
    state = sim.read_state()
    assert np.isfinite(state["velocity"]).all()
    assert after["momentum"][2] == pytest.approx(before["momentum"][2], rel=1e-5)
    assert after["energy"] <= before["energy"] * (1 + 1e-3)
    assert after["energy"] == pytest.approx(before["energy"], rel=1e-3)
    assert np.abs(state["pressure"]).max() > 1e8     # the impact has begun


@pytest.mark.parametrize("history, expected", [
    ([], False),
    ([{"perforated": True, "residual_velocity_relative": 80.0}], False),
    ([{"perforated": True, "residual_velocity_relative": 79.0},
      {"perforated": True, "residual_velocity_relative": 80.0}], True),
    ([{"perforated": True, "residual_velocity_relative": 70.0},
      {"perforated": True, "residual_velocity_relative": 80.0}], False),
    ([{"perforated": False, "residual_velocity_relative": 0.0},
      {"perforated": True, "residual_velocity_relative": 1.0}], False),
    ([{"perforated": False, "residual_velocity_relative": None},
      {"perforated": False, "residual_velocity_relative": None}], True),
])
def test_settled_needs_two_dumps_that_agree(history, expected):
    assert borvik.settled(history, 2.0, 0.02) is expected


def test_the_case_is_run_by_name_and_left_out_of_all():
    assert validation_run.CASES["borvik_blunt"] is borvik
    assert "borvik_blunt" in validation_run.NOT_IN_ALL
