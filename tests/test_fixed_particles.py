"""Particles held at rest (<primitive ... fixed="true">, theory.md §7.6): a clamp. The fixed
primitives select particles of the body and shape nothing; the selected particles never move
while the rest of the body is loaded through them; the support takes momentum (it is a
reaction) and no energy (a force on a particle at rest does no work); bad input names the line."""
import numpy as np
import pytest

from taichi_sph.errors import InputError
from taichi_sph.scene.reader import load_scene_string
from taichi_sph.solver.simulation import Simulation

SCENE = """<scene name="clamped">
  <solver end_time="20 us" scheme="{scheme}"/>
  <material name="steel" density="7850 kg/m3" bulk_modulus="160 GPa" shear_modulus="80 GPa"
            strength="von-mises" yield_stress="1 GPa"/>
  <body name="bar" material="steel" dx="1 mm" velocity="0 0 -20 m/s">
    <box center="0 0 0" size="4 4 12 mm"/>
    {fixed}
  </body>
</scene>"""
CLAMP = '<box center="0 0 -5 mm" size="6 6 2 mm" fixed="true"/>'   # the two lowest layers


def _scene(fixed=CLAMP, scheme="hybrid"):
    return load_scene_string(SCENE.format(fixed=fixed, scheme=scheme), source_name="clamped.xml")


def test_fixed_primitives_select_particles_and_shape_nothing():
    clamped, free = _scene(), _scene(fixed="")
    bar = clamped.bodies[0]
    assert np.array_equal(bar.positions, free.bodies[0].positions)   # the same lattice
    assert free.bodies[0].fixed is None
    assert bar.fixed.sum() == 2 * 16                                  # two layers of 4 x 4
    assert (bar.positions[bar.fixed, 2] < -4e-3).all()


def _run(scheme, cfl=0.3, precision="f32", end=5e-6):
    text = SCENE.format(fixed=CLAMP, scheme=scheme).replace(
        '<solver end_time="20 us"', f'<solver end_time="20 us" cfl="{cfl}" precision="{precision}"')
    sim = Simulation(load_scene_string(text, source_name="clamped.xml"), arch="cpu")
    start, before = sim.read_state(), sim.diagnostics()
    sim.advance_to(end)
    return sim, start, before, sim.read_state(), sim.diagnostics()


@pytest.mark.parametrize("scheme", ["classic", "hybrid"])
def test_a_clamped_bar_stops_on_its_clamp_which_never_moves(scheme):
    """A bar thrown at 20 m/s against its own clamped lowest layers: the clamp stays where it
    was (positions and velocities exactly), the bar above decelerates (the clamp's reaction:
    momentum is not kept) and is loaded."""
    sim, start, before, state, after = _run(scheme)
    order0 = np.argsort(start["particle_id"])
    order = np.argsort(state["particle_id"])
    fixed = sim.scene.bodies[0].fixed
    assert np.array_equal(state["position"][order][fixed], start["position"][order0][fixed])
    assert np.all(state["velocity"][order][fixed] == 0.0)
    assert after["momentum"][2] > 0.5 * before["momentum"][2]          # the bar slows
    assert np.abs(state["pressure"]).max() > 1e7                        # it was loaded


@pytest.mark.parametrize("scheme", ["classic", "hybrid"])
def test_the_clamp_takes_no_energy_its_error_falls_with_the_time_step(scheme):
    """The total energy's change over the impact (f64) is time-integration error, not work of
    the clamp: it falls by more than 3x with each halving of the CFL number, 0.3 -> 0.15 ->
    0.075 (measured 6.6x, 5.4x classic; 14x, 14x hybrid); a clamp that did work would leave a
    part that does not fall."""
    errors = []
    for cfl in (0.3, 0.15, 0.075):
        _, _, before, _, after = _run(scheme, cfl, "f64")
        errors.append(abs(after["energy"] - before["energy"]) / before["energy"])
    assert errors[0] < 3e-3, errors
    assert errors[0] > 3 * errors[1] and errors[1] > 3 * errors[2], errors


@pytest.mark.parametrize("primitive, attribute", [
    ('<box center="0 0 -5 mm" size="6 6 2 mm" fixed="true" subtract="true"/>', "fixed"),
    ('<box center="0 0 50 mm" size="6 6 2 mm" fixed="true"/>', None),
])
def test_bad_fixed_primitives_are_errors_naming_the_line(primitive, attribute):
    with pytest.raises(InputError, match=r"clamped.xml:\d+.*(fixed|no particle)"):
        _scene(fixed=primitive)


def test_the_first_primitive_cannot_be_fixed():
    text = SCENE.replace('<box center="0 0 0" size="4 4 12 mm"/>',
                         '<box center="0 0 0" size="4 4 12 mm" fixed="true"/>')
    with pytest.raises(InputError, match=r"clamped.xml:6.*first primitive.*fixed"):
        load_scene_string(text.format(fixed="", scheme="hybrid"), source_name="clamped.xml")
