"""Contact between bodies and pairs with a failed particle (theory.md §4.4, §6,
§5).

- A failed layer between two intact blocks under tension (and pulled apart) transmits no force,
  in every scheme: theory.md §4.4 makes such pairs pressure-only, and the failed particles'
  pressure is 0 in tension. The same layer intact transmits the tension (the check has teeth).
- Two elastic blocks that collide head-on (touching lattices, equal and opposite velocities)
  separate again under contact="sliding", since the interface can carry no tension once the
  compression wave has come back (about 2 L / C_l after impact, 93 us here); welded, the
  interface holds the tension and the blocks stay one (revision 1's behaviour).
- The pair terms of contact pairs (revision 3: classic and Riemann forms, friction, no
  dissipation before touching) are tested one pair at a time in tests/test_contact_pairs.py.
- Conservation (§3): the oblique collision of unequal bodies with sliding, frictional contact
  keeps momentum to round-off and energy within 1 %.
- Scene input: contact is one of two words, contact_friction a finite number >= 0, friction
  without sliding is an error; the resolved scene lists them.
"""
import numpy as np
import pytest

from taichi_sph.solver import schemes
from taichi_sph.scene.description import Body, Boundary
from taichi_sph.errors import InputError
from taichi_sph.solver.kernel import kernel_derivative_np
from taichi_sph.scene.reader import load_scene_string
from taichi_sph.solver.simulation import Simulation

from conftest import box_lattice, elastic_material, scene
from test_conservation import _assert_conserved_in_a_real_collision, _run_oblique

SCHEMES = ["classic", "riemann", "viscosity", "hybrid"]
DX = 0.01


# ----------------------------------------------------------------- failed layer (§1.1)
def _failed_layer_simulation(scheme, failed_layer):
    """One elastic body 6 x 6 x 9 dx: block A (z < -1.5 dx), a layer of 3 particle rows
    (|z| < 1.5 dx, failed when `failed_layer`), block B (z > 1.5 dx). The layer is wider than
    the support 2h = 2.6 dx, so A and B have no pair. Every particle is stretched (density
    0.99 rho0: tension 10 MPa in the intact ones, 0 in the failed), the intact ones carry a
    shear stress too, and A and B move apart at 5 m/s each."""
    m = elastic_material(bulk=1.0e9, shear=5.0e8)
    x = box_lattice([0, 0, 0], [6 * DX, 6 * DX, 9 * DX], DX)
    sim = Simulation(scene([Body("bar", m.name, x, DX)], [m], scheme=scheme))
    state = sim.read_state()
    z = state["position"][:, 2]
    layer = np.abs(z) < 1.5 * DX
    velocity = np.zeros_like(state["velocity"])
    velocity[z < -1.5 * DX, 2] = -5.0
    velocity[z > 1.5 * DX, 2] = 5.0
    stress = np.zeros_like(state["deviatoric_stress"])
    stress[:, 5] = 3.0e6                                  # S_xz
    if failed_layer:
        stress[layer] = 0.0
    sim.write_state({"density": 0.99 * state["density"], "velocity": velocity,
                     "deviatoric_stress": stress, "failed": (layer & failed_layer).astype(np.int32)})
    sim.refresh()
    return sim, z > 1.5 * DX


@pytest.mark.parametrize("scheme", SCHEMES)
def test_a_failed_layer_transmits_no_tension(scheme):
    """Total force on block B = the force across the layer (B's own pairs cancel): exactly zero
    when the layer has failed (pressure-only pairs, p = 0 in the failed particles, theory.md
    §4.4), while the intact layer pulls B towards A with the bar's tension."""
    forces = {}
    for failed in (False, True):
        sim, block_b = _failed_layer_simulation(scheme, failed)
        state = sim.read_state()
        forces[failed] = (state["mass"][:, None] * state["acceleration"])[block_b].sum(axis=0)
    area = (6 * DX) ** 2
    assert forces[False][2] < -0.3 * 1.0e7 * area        # intact: tension pulls B back
    assert np.all(np.abs(forces[True]) <= 1e-9 * abs(forces[False][2])), forces[True]


# ----------------------------------------------------------------- rebound (§1.2)
def _colliding_touching_blocks(**solver):
    """Two elastic blocks 6 x 6 x 6 dx whose lattices touch (layers dx apart across the
    interface, as inside one body), approaching at 10 m/s each along z."""
    m = elastic_material()
    size = np.array([6, 6, 6]) * DX
    lower = Body("lower", m.name, box_lattice([0, 0, -3 * DX], size, DX), DX, velocity=(0, 0, 10.0))
    upper = Body("upper", m.name, box_lattice([0, 0, 3 * DX], size, DX), DX, velocity=(0, 0, -10.0))
    return scene([lower, upper], [m], **solver)


def _gaps_and_velocity(contact, scheme, times=(3.0e-4, 3.5e-4, 4.0e-4)):
    """Gap between the blocks' facing layers at `times`, and the upper block's mean velocity at
    the last one."""
    sim = Simulation(_colliding_touching_blocks(scheme=scheme, contact=contact))
    gaps = []
    for t in times:
        sim.advance_to(t)
        s = sim.read_state()
        upper = s["body"] == 1
        gaps.append(s["position"][upper, 2].min() - s["position"][~upper, 2].max())
    velocity = np.average(s["velocity"][upper, 2], weights=s["mass"][upper])
    return np.array(gaps), velocity


@pytest.mark.parametrize("scheme", SCHEMES)
def test_sliding_bodies_separate_after_an_elastic_collision(scheme):
    """Contact (theory.md §6): no tension across the interface, so after the compression wave
    has returned (~93 us) the blocks rebound: 300-400 us after impact the gap has opened beyond
    the lattice spacing and grows, and the upper block moves up (measured 4.6-8.8 m/s of the
    10 m/s it came with; the schemes' dissipation differs)."""
    gaps, velocity = _gaps_and_velocity("sliding", scheme)
    assert gaps[-1] > 1.1 * DX and np.all(np.diff(gaps) > 0.0), gaps
    assert velocity > 3.0, velocity


@pytest.mark.parametrize("scheme", ["classic", "hybrid"])
def test_welded_bodies_stick_together(scheme):
    """contact="welded" (revision 1): the interface carries tension, the blocks stay one body
    that vibrates: the gap stays at the lattice spacing (within 5 %)."""
    gaps, _ = _gaps_and_velocity("welded", scheme)
    assert np.all(np.abs(gaps - DX) < 0.05 * DX), gaps


def test_an_elastic_block_rebounds_from_a_rigid_wall_and_leaves_it():
    """theory.md §7.3: a rigid wall is a contact (no tension, friction 0): an elastic block
    thrown at a wall (its nearest layer dx/2 from it) at 10 m/s rebounds and leaves it: 350-400 us
    later it moves away (mean velocity up, at most the 10 m/s: the wall does no work) and its
    nearest layer, beyond where it started, moves off the wall; the tangential 3 m/s is kept to
    round-off (no friction; note that the mirror ghosts move with the body along the wall, so
    there is no slip across the mirror to resist even without the normal projection)."""
    m = elastic_material()
    x = box_lattice([0, 0, 3 * DX], [6 * DX, 6 * DX, 6 * DX], DX)
    wall = Boundary("wall", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    sim = Simulation(scene([Body("block", m.name, x, DX, velocity=(3.0, 0.0, -10.0))], [m], [wall],
                           scheme="hybrid"))
    nearest = []
    for t in (3.5e-4, 4.0e-4):
        sim.advance_to(t)
        s = sim.read_state()
        nearest.append(s["position"][:, 2].min())
    velocity = np.average(s["velocity"], axis=0, weights=s["mass"])
    # rebounds, restitution <= 1: measured 4.9 m/s (revision 2's wall, the body's own mirror
    # half with its full stresses, 6.7 m/s); the hybrid's loss is that of theory.md §6.7
    # (the pre-touch contact lasts several round trips of the wave)
    assert 0.0 < velocity[2] <= 10.0, velocity
    assert nearest[1] > nearest[0] > 0.5 * DX, nearest   # leaving the wall
    assert abs(velocity[0] - 3.0) < 1e-9 * 3.0


def _sliding_impact(friction, speed_along=30.0):
    m = elastic_material()
    x = box_lattice([0, 0, 3 * DX], [6 * DX, 6 * DX, 6 * DX], DX)
    wall = Boundary("wall", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), friction)
    sim = Simulation(scene([Body("block", m.name, x, DX, velocity=(speed_along, 0.0, -10.0))],
                           [m], [wall], scheme="hybrid"))
    before = sim.diagnostics()
    sim.advance_to(4.0e-4)                     # rebounded and left the wall (test above)
    s = sim.read_state()
    return np.average(s["velocity"], axis=0, weights=s["mass"]), before, sim.diagnostics()


def test_wall_friction_obeys_coulombs_law_in_a_sliding_impact():
    """<boundary type="wall" friction="0.1">: the block of the test above, thrown at the wall
    with 30 m/s along it, slides through the whole impact (30 m/s against a normal 10 m/s), so
    Coulomb's law of a sliding impact holds for the body's impulses (Routh; the wall's push is
    the only normal force, its friction the only tangential one): |delta u_t| = mu |delta u_n|,
    never more; the rate limit that stops a slow particle at rest (pair_contact.wall_friction_acceleration)
    may only make it less (measured 0.0999). The wall does no work: the total energy keeps
    the frictionless run's (integration error), the lost kinetic energy is heat."""
    mu = 0.1
    frictionless, start, end_free = _sliding_impact(0.0)
    velocity, _, end = _sliding_impact(mu)
    assert frictionless[0] == pytest.approx(30.0, rel=1e-12)
    normal = velocity[2] - (-10.0)
    ratio = (30.0 - velocity[0]) / normal
    assert normal > 15.0 and 0.99 * mu < ratio <= mu * (1 + 1e-9), ratio
    assert abs(end["energy"] - start["energy"]) < 1e-3 * start["energy"]
    heat = end["internal_energy"] - end_free["internal_energy"]
    lost = end_free["kinetic_energy"] - end["kinetic_energy"]
    assert heat > 0.0 and heat == pytest.approx(lost, rel=1e-2)


def test_friction_on_a_symmetry_plane_is_an_error():
    text = """<scene name="bad">
  <solver end_time="1 us"/>
  <material name="steel" density="7850 kg/m3" bulk_modulus="160 GPa"/>
  <body name="block" material="steel" dx="1 mm"><box center="0 0 3 mm" size="4 4 4 mm"/></body>
  <boundary type="symmetry" point="0 0 0" normal="1 0 0" friction="0.2"/>
</scene>"""
    with pytest.raises(InputError, match=r"bad.xml:5.*<boundary>.*friction"):
        load_scene_string(text, source_name="bad.xml")


# ----------------------------------------------------------------- conservation (§3)
def test_oblique_collision_conserves_with_frictional_sliding_contact():
    """Momentum to round-off and energy within 1 % (theory.md §5.8) with the contact rules and
    Coulomb friction mu_f = 0.3 acting between the two unequal bodies (hybrid: both halves)."""
    sim, record = _run_oblique(scheme="hybrid", contact="sliding", contact_friction=0.3)
    assert sim.model.params.to_numpy()[schemes.P_CONTACT_FRICTION] == 0.3   # the setting reached the pairs
    _assert_conserved_in_a_real_collision(record)


# ----------------------------------------------------------------- scene input
SOLVER_SCENE = """<scene name="c">
  <solver {solver}/>
  <material name="m" density="1000 kg/m3" bulk_modulus="1 GPa"/>
  <body name="a" material="m" dx="1 mm"><box center="0 0 0" size="4 4 4 mm"/></body>
</scene>"""


@pytest.mark.parametrize("solver, message", [
    ('contact="glued"', "attribute 'contact': unknown value 'glued'"),
    ('contact_friction="-0.1"', "attribute 'contact_friction': must not be negative"),
    ('contact_friction="inf"', "attribute 'contact_friction': must be finite"),
    ('contact_friction="nan"', "attribute 'contact_friction'"),
    ('contact="welded" contact_friction="0.2"',
     "attribute 'contact_friction': has no effect unless contact='sliding'"),
])
def test_bad_contact_settings_name_file_line_and_attribute(solver, message):
    with pytest.raises(InputError) as error:
        load_scene_string(SOLVER_SCENE.format(solver=solver), "c.xml")
    text = str(error.value)
    assert "c.xml:2:" in text and "<solver>" in text and message in text, text


def test_resolved_scene_lists_the_contact_settings():
    """sliding: contact and its friction; welded: contact only (the friction has no effect);
    each resolved scene reads back to the same settings."""
    for solver, want, absent in (('contact_friction="0.25"', ('contact="sliding"', 'contact_friction="0.25"'), ()),
                                 ('contact="welded"', ('contact="welded"',), ("contact_friction",))):
        resolved = load_scene_string(SOLVER_SCENE.format(solver=solver), "c.xml").resolved_xml
        for word in want:
            assert word in resolved, resolved
        for word in absent:
            assert word not in resolved
        again = load_scene_string(resolved, "scene.xml")
        first = load_scene_string(SOLVER_SCENE.format(solver=solver), "c.xml")
        assert again.solver.contact == first.solver.contact
        assert again.solver.contact_friction == first.solver.contact_friction
