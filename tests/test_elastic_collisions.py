"""Elastic collisions in 3D, every scheme (theory.md §6, §5.5): two steel cubes
head-on, the same cubes oblique with Coulomb friction mu_f = 0.3, one cube onto a rigid wall
(tools/studies/elastic_collisions.py, 0.5 mm: 6 particles across, 15 us). Nothing in the physics
dissipates or creates energy there (yield far above the contact stress), so:

- the kinetic energy never exceeds its initial value by more than 1e-3 (revision 2's classic
  contact created energy: 1.033 KE0 for the cubes at 0.3 mm, tools/studies/elastic_collisions.py),
  restitution <= 1, and momentum is kept to round-off;
- |dE|/E0 <= 1e-3, and two stricter targets, which not every scheme meets yet: restitution
  >= 0.9 for the flat-faced blocks (physics.md §3.5) and min particle e >= -1e-6 v0^2 (e >= 0
  up to the time-integration error, theory.md §6.6). Where a scheme is measured to miss one,
  its case is a strict xfail naming the measured value (theory.md §6.7,
  docs/studies/numerics_elastic_collisions.md): it fails the suite the day the scheme starts to
  meet it.
"""
import functools

import pytest

from conftest import tool_module

SCHEMES = ["classic", "riemann", "viscosity", "hybrid"]
CASES = ["cube", "oblique", "wall", "wall-mirror"]
SPEED = 10.0


@functools.lru_cache(maxsize=None)
def collision(shape, scheme, energy_split=None):
    """The tool's row of one collision (energy_split: None for the default, own-stress)."""
    tool = tool_module("elastic_collisions")
    options = ("solver.contact_friction=0.3",)
    if energy_split is not None:
        options += (f"solver.energy_split={energy_split}",)
    return tool.run(shape, 0.5e-3, SPEED, scheme, 15.0e-6, 15, options)


def _miss(reason):
    return pytest.mark.xfail(strict=True, reason=reason)


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("shape", CASES)
def test_no_energy_is_created_and_momentum_is_kept(shape, scheme):
    row = collision(shape, scheme)
    assert row["kinetic_max"] <= 1.0 + 1.0e-3, row
    assert row["restitution"] <= 1.0, row
    if row["momentum_error"] is not None:                  # two bodies (a wall takes momentum)
        assert row["momentum_error"] <= 1.0e-12, row


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("shape", CASES)
def test_total_energy_is_conserved(shape, scheme):
    """|dE|/E0 <= 1e-3 (nothing dissipates here); the classic scheme misses it on the head-on
    cubes and the wall, either rule (measured 1.2e-3 and 1.3e-3 at 0.5 mm; 5.5e-3 for the cubes
    at 0.3 mm)."""
    met = abs(collision(shape, scheme)["energy_error"]) <= 1.0e-3
    if scheme == "classic" and shape in ("cube", "wall", "wall-mirror"):   # a strict xfail
        assert not met, "the classic scheme meets the target now: drop this exception"
        pytest.xfail("measured |dE|/E0 = 1.2e-3 (cube), 1.3e-3 (wall, both rules)")
    assert met


FLAT_MISSES = {"riemann": "measured restitution -0.06: the cubes stop before touching",
               "viscosity": "measured restitution 0.77",
               "hybrid": "measured restitution -0.04: the cubes stop before touching"}


@pytest.mark.parametrize("scheme", [
    pytest.param(s, marks=_miss(FLAT_MISSES[s])) if s in FLAT_MISSES else s for s in SCHEMES])
def test_flat_faced_blocks_rebound(scheme):
    """physics.md §3.5's target: restitution >= 0.9 for flat-faced blocks (10 particles across
    there; 6 here, which the classic scheme meets)."""
    row = collision("cube", scheme)
    assert 0.9 <= row["restitution"] <= 1.0, row


E_MISSES = {"classic": "measured min e / v0^2 = -8.7e-4 (its |dE|/E0 is 1.2e-3: the time "
                       "integration's error)"}


@pytest.mark.parametrize("scheme", [
    pytest.param(s, marks=_miss(E_MISSES[s])) if s in E_MISSES else s for s in SCHEMES])
def test_no_particle_energy_goes_negative(scheme):
    """min particle e >= -1e-6 v0^2 over the head-on collision: each particle's e takes the work
    of its own stress (the Riemann form's stress power plus a heat >= 0; the classic form under
    the default energy_split="own-stress", theory.md §5.1), so the reversible elastic
    compression of the collision leaves no particle below zero."""
    assert collision("cube", scheme)["e_min_over_v2"] >= -1.0e-6


@pytest.mark.parametrize("scheme", ["classic", "viscosity", "hybrid"])
def test_the_half_split_moves_energy_between_particles_and_nothing_else(scheme):
    """energy_split="half" (physics.md §3.1's form) gives each particle half of each pair's
    work: the same totals as the default (energy error and kinetic energy kept), but interior
    particles whose neighbours carry more stress lose energy they never had (theory.md §6.6:
    measured min e / v0^2 = -0.25, -0.24, -0.21 for classic, viscosity, hybrid)."""
    own, half = collision("cube", scheme), collision("cube", scheme, "half")
    assert abs(own["energy_error"] - half["energy_error"]) <= 1.0e-6, (own, half)
    assert abs(own["kinetic_kept"] - half["kinetic_kept"]) <= 1.0e-6, (own, half)
    assert half["e_min_over_v2"] < -0.1 < own["e_min_over_v2"], (own, half)


def test_the_godunov_reference_of_the_elastic_step_loses_less_with_order_and_resolution():
    """tools/studies/elastic_step.py's 1D finite-volume reference (linear acoustics, the acoustic Riemann
    solver of theory.md §5.2, free ends): a Godunov scheme's loss on a step falls with the
    resolution and the second-order (minmod) one keeps more than the first-order one; neither
    creates energy."""
    tool = tool_module("elastic_step")
    kept = {(order, n): tool.fv_column(n, order) for order in (1, 2) for n in (10, 40)}
    for n in (10, 40):
        assert kept[1, n] < kept[2, n] <= 1.0
    for order in (1, 2):
        assert kept[order, 10] < kept[order, 40]
