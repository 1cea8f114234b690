"""The variable smoothing length of theory.md §2.5 (solver smoothing_length="adaptive").

Analytic relation: h_i = h_factor dx_i (rho0_i / rho_i)^(1/3), the integral of
dh_i/dt = -(h_i / 3 rho_i) drho_i/dt, clamped to [h_min_factor, h_max_factor] h_factor dx_i.
A block under a uniform compression (u = -a (x - c)) and one under a uniform expansion
(u = +a (x - c)) must follow it at every particle to round-off of the integration (the density
is the integrated quantity; h adds no error of its own), with the clamp acting exactly where
the relation leaves the bounds. The neighbour search with per-particle h is checked against
brute force in test_pair_loop_paths.py, conservation in test_conservation.py, resume in
test_checkpoint.py, two MPI processes in test_parallel.py."""
import numpy as np
import pytest

from taichi_sph.errors import InputError
from taichi_sph.scene.description import Body
from taichi_sph.scene.reader import load_scene_string
from taichi_sph.solver.simulation import Simulation

from conftest import box_lattice, elastic_material, scene

DX = 0.01
H_FACTOR = 1.3


def _uniform_flow(rate, steps, **solver):
    """A 10 x 10 x 10 elastic block with u = rate (x - c), stepped `steps` times."""
    m = elastic_material(bulk=1.0e8, shear=0.0)   # soft: the flow outruns the pressure it builds
    x = box_lattice([0, 0, 0], [10 * DX, 10 * DX, 10 * DX], DX)
    block = Body("block", m.name, x, DX, velocities=rate * x)
    sim = Simulation(scene([block], [m], h_factor=H_FACTOR, smoothing_length="adaptive", **solver))
    for _ in range(steps):
        sim.step()
    return sim, sim.read_state()


@pytest.mark.parametrize("rate", [-2000.0, 2000.0], ids=["compressed", "expanding"])
def test_h_follows_the_density(rate):
    sim, state = _uniform_flow(rate, 40)
    ratio = state["density"] / 1000.0
    assert (ratio.max() > 1.15) if rate < 0 else (ratio.min() < 0.8)   # the block did deform
    h0 = H_FACTOR * DX
    expected = h0 * ratio ** (-1.0 / 3.0)
    assert np.allclose(state["smoothing_length"], expected, rtol=1e-13, atol=0.0)
    assert sim.max_smoothing_length == pytest.approx(expected.max(), rel=1e-13)


def test_h_is_clamped_to_its_bounds():
    """Expanding by more than h_max_factor allows: the particles beyond it stay at the bound,
    the others follow the density."""
    _, state = _uniform_flow(2000.0, 40, h_max_factor=1.03)
    h0 = H_FACTOR * DX
    free = h0 * (state["density"] / 1000.0) ** (-1.0 / 3.0)
    clamped = free > 1.03 * h0
    assert 0 < clamped.sum() < len(free)
    assert np.allclose(state["smoothing_length"][clamped], 1.03 * h0, rtol=1e-15, atol=0.0)
    assert np.allclose(state["smoothing_length"][~clamped], free[~clamped], rtol=1e-13, atol=0.0)


def test_constant_h_stays_put():
    m = elastic_material(bulk=1.0e8, shear=0.0)
    x = box_lattice([0, 0, 0], [6 * DX, 6 * DX, 6 * DX], DX)
    sim = Simulation(scene([Body("block", m.name, x, DX, velocities=-2000.0 * x)], [m]))
    for _ in range(20):
        sim.step()
    assert np.all(sim.read_state()["smoothing_length"] == H_FACTOR * DX)


SOLVER_ATTRIBUTES = [
    ('smoothing_length="variable"', "smoothing_length"),
    ('h_min_factor="0.5"', "has no effect unless smoothing_length='adaptive'"),
    ('smoothing_length="adaptive" h_min_factor="1.5"', "expected a factor <= 1"),
    ('smoothing_length="adaptive" h_max_factor="0.8"', "expected a factor >= 1"),
    ('smoothing_length="adaptive" h_max_factor="-2"', "h_max_factor"),
]


@pytest.mark.parametrize("attributes, message", SOLVER_ATTRIBUTES)
def test_bad_smoothing_length_attributes_name_file_line_and_attribute(attributes, message):
    text = f"""<scene name="bad">
  <solver end_time="1 us" {attributes}/>
  <material name="steel" density="7850 kg/m3" bulk_modulus="160 GPa"/>
  <body name="block" material="steel" dx="1 mm"><box center="0 0 0" size="4 4 4 mm"/></body>
</scene>"""
    with pytest.raises(InputError) as error:
        load_scene_string(text, source_name="bad.xml")
    assert "bad.xml:2" in str(error.value) and "<solver>" in str(error.value)
    assert message in str(error.value)
