"""The rigid wall's two rules (<boundary type="wall" rule="contact|mirror">, theory.md §7.3,
docs/studies/numerics_wall_rule.md):
- rule="mirror" is the mirror problem while the body presses on the wall: a block thrown at a
  mirror-rule wall moves, during the impact, as the same block at a symmetry plane (the exact
  mirror solution), while the contact rule (the specification's) departs from it;
- the body still leaves a mirror-rule wall: it rebounds, never faster than it came (the wall does
  no work), and is not held back (a symmetry plane would hold it: the mirror pairs in tension);
- the attribute's errors name the file, line and attribute."""
import numpy as np
import pytest

from taichi_sph.errors import InputError
from taichi_sph.scene.description import Body, Boundary
from taichi_sph.scene.reader import load_scene_string
from taichi_sph.solver.simulation import Simulation

from conftest import box_lattice, elastic_material, scene

DX = 0.01
SPEED = 10.0


def _block_at(boundary, end, scheme="hybrid"):
    """The elastic block of tests/test_contact.py (6 x 6 x 6 particles, its nearest layer dx/2
    from the plane z = 0) thrown at the plane at 10 m/s with 3 m/s along it; its state at `end`."""
    m = elastic_material()
    x = box_lattice([0, 0, 3 * DX], [6 * DX, 6 * DX, 6 * DX], DX)
    sim = Simulation(scene([Body("block", m.name, x, DX, velocity=(3.0, 0.0, -SPEED))], [m],
                           [boundary], scheme=scheme))
    start = sim.diagnostics()
    sim.advance_to(end)
    return sim.read_state(), start, sim.diagnostics()


def _sorted(state):
    order = np.argsort(state["particle_id"], kind="stable")
    return {k: v[order] for k, v in state.items()}


@pytest.mark.parametrize("scheme", ["classic", "hybrid"])
def test_a_block_pressed_on_a_mirror_wall_moves_as_at_a_symmetry_plane(scheme):
    """20 us into the impact (the block is compressed against the plane: its mean normal
    velocity has fallen from -10 to a few m/s), positions and velocities at a mirror-rule wall
    equal those at a symmetry plane to round-off; at a contact-rule wall they do not."""
    end = 2.0e-5
    mirror = _sorted(_block_at(Boundary("wall", (0, 0, 0), (0, 0, 1.0), 0.0, "mirror"), end,
                               scheme)[0])
    symmetry = _sorted(_block_at(Boundary("symmetry", (0, 0, 0), (0, 0, 1.0)), end, scheme)[0])
    contact = _sorted(_block_at(Boundary("wall", (0, 0, 0), (0, 0, 1.0)), end, scheme)[0])
    pressed = np.average(mirror["velocity"][:, 2], weights=mirror["mass"])
    assert -SPEED < pressed < 0.0                               # mid-impact, still pressing
    assert mirror["pressure"].max() > 1e6                       # the block is compressed
    difference = np.abs(mirror["velocity"] - symmetry["velocity"]).max()
    assert difference < 1e-6 * SPEED, difference
    assert np.abs(mirror["position"] - symmetry["position"]).max() < 1e-9
    assert np.abs(contact["velocity"] - symmetry["velocity"]).max() > 1e-3 * SPEED


def test_a_block_leaves_a_mirror_wall_no_faster_than_it_came():
    """400 us later the block moves away from the mirror-rule wall (mean normal velocity > 0,
    at most 10 m/s: no work by the wall), its nearest layer beyond where it started, its
    tangential 3 m/s kept (no friction); at a symmetry plane the same block is held. (The
    energy bounds of a wall impact, either rule: tests/test_elastic_collisions.py.)"""
    state, _, _ = _block_at(Boundary("wall", (0, 0, 0), (0, 0, 1.0), 0.0, "mirror"), 4.0e-4)
    velocity = np.average(state["velocity"], axis=0, weights=state["mass"])
    assert 0.0 < velocity[2] <= SPEED, velocity
    assert state["position"][:, 2].min() > 0.5 * DX
    assert abs(velocity[0] - 3.0) < 1e-9 * 3.0
    held, _, _ = _block_at(Boundary("symmetry", (0, 0, 0), (0, 0, 1.0)), 4.0e-4)
    assert held["position"][:, 2].min() < 0.5 * DX + 1e-3 * DX   # mirrored: never leaves


@pytest.mark.parametrize("boundary, attribute", [
    ('<boundary type="symmetry" point="0 0 0" normal="0 0 1" rule="mirror"/>', "rule"),
    ('<boundary type="wall" point="0 0 0" normal="0 0 1" rule="mirror" friction="0.1"/>',
     "friction"),
    ('<boundary type="wall" point="0 0 0" normal="0 0 1" rule="sticky"/>', "rule"),
])
def test_wall_rule_errors_name_the_line_and_attribute(boundary, attribute):
    text = f"""<scene name="bad">
  <solver end_time="1 us"/>
  <material name="steel" density="7850 kg/m3" bulk_modulus="160 GPa"/>
  <body name="block" material="steel" dx="1 mm"><box center="0 0 3 mm" size="4 4 4 mm"/></body>
  {boundary}
</scene>"""
    with pytest.raises(InputError, match=rf"bad.xml:5.*<boundary>.*{attribute}"):
        load_scene_string(text, source_name="bad.xml")


def test_the_mirror_rule_is_refused_off_the_cpu():
    """Vulkan miscompiled a kernel holding the mirror rule's test (theory.md §7.3,
    docs/studies/numerics_wall_rule.md): a scene with such a wall is refused there, with the
    reason, before any kernel runs; on the CPU it is accepted."""
    from taichi_sph.solver import model, runtime
    from taichi_sph.solver.pair_contact import MIRROR_RULE_WALLS
    m = elastic_material()
    block = Body("block", m.name, box_lattice([0, 0, 3 * DX], [2 * DX] * 3, DX), DX)
    sc = scene([block], [m], [Boundary("wall", (0, 0, 0), (0, 0, 1.0), 0.0, "mirror")])
    runtime.init("cpu", "f32")
    assert model.Model(sc, "x64").image_level == MIRROR_RULE_WALLS
    with pytest.raises(InputError, match="rule='mirror'.*CPU only"):
        model.Model(sc, "vulkan")
