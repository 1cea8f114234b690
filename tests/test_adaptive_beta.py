"""The adaptive hybrid coefficient (theory.md §5.4, solver beta_mode="adaptive"): the shock
sensor of Morris & Monaghan (1997) applied to beta (integrate.adapt_beta).

What is proved: the step is the exact solution of the sensor's linear equation for frozen
coefficients (analytic solution, and one step equals a hundred substeps); a body at rest relaxes
to beta_min with tau = h / (decay C_l) (analytic); in a collision beta rises where the material
is compressed, stays at beta_min where nothing moves relative to its neighbours, never leaves
[beta_min, beta_max], and momentum is still conserved to round-off (pair terms antisymmetric with
beta_ik = (beta_i + beta_k)/2); and the scene format's checks and round trip."""
import math

import numpy as np
import pytest
import taichi as ti

from taichi_sph.solver import integrate, materials, runtime
from taichi_sph.errors import InputError
from taichi_sph.scene.description import Body
from taichi_sph.scene.reader import load_scene_string
from taichi_sph.solver.simulation import Simulation

from conftest import box_lattice, colliding_blocks, elastic_material, scene

BETA_MIN, BETA_MAX, DECAY, GAIN = 0.1, 1.0, 0.1, 1.0


def _arrays(values, dtype):
    array = runtime.ndarray(dtype, len(values))
    array.from_numpy(np.asarray(values))
    return array


def _adapt(beta0, density_rate, dt, steps, rho=1000.0, c=1000.0, h=0.013, shear=5.0e8,
           failed=None):
    """Run integrate.adapt_beta `steps` times with step dt on hand-made particles."""
    runtime.init("cpu", "f64")
    n = len(beta0)
    table = runtime.ndarray(ti.f64, materials.material_table([elastic_material(shear=shear)]).shape)
    table.from_numpy(materials.material_table([elastic_material(shear=shear)]))
    failed = np.zeros(n, np.int32) if failed is None else np.asarray(failed, np.int32)
    args = [_arrays(np.zeros(n, np.int32), ti.i32), _arrays(failed, ti.i32),
            _arrays(np.full(n, rho), ti.f64), _arrays(density_rate, ti.f64),
            _arrays(np.full(n, c), ti.f64), _arrays(np.full(n, h), ti.f64)]
    beta = _arrays(np.asarray(beta0, dtype=float), ti.f64)
    for _ in range(steps):
        integrate.adapt_beta(n, dt, BETA_MIN, BETA_MAX, DECAY, GAIN, table, *args, beta)
    return beta.to_numpy()


def _exact(beta0, source, relax, t):
    """Analytic solution of d beta/dt = -(beta - beta_min) relax + source (beta_max - beta)."""
    b = relax + source
    equilibrium = (BETA_MIN * relax + source * BETA_MAX) / b
    return equilibrium + (beta0 - equilibrium) * np.exp(-b * t)


def test_one_step_is_the_exact_solution_of_the_sensor_equation():
    rho, c, h, shear = 1000.0, 1000.0, 0.013, 5.0e8
    c_l = math.sqrt(c * c + 4 * shear / (3 * rho))
    relax = DECAY * c_l / h
    # density rates: none, compression (d rho/dt > 0, div u < 0), expansion (no source)
    rate = np.array([0.0, 2.0e4 * rho, -2.0e4 * rho, 3.0e5 * rho])
    beta0 = np.array([0.9, 0.1, 0.6, 0.3])
    dt = 3.0e-5                                 # b dt up to 10: explicit Euler would overshoot
    one = _adapt(beta0, rate, dt, 1)
    source = np.maximum(rate / rho, 0.0)
    np.testing.assert_allclose(one, _exact(beta0, source, relax, dt), rtol=1e-12)
    hundred = _adapt(beta0, rate, dt / 100, 100)
    np.testing.assert_allclose(hundred, one, rtol=1e-11)
    assert np.all((one >= BETA_MIN) & (one <= BETA_MAX))
    # a failed particle has no shear modulus: C_l = c
    failed = _adapt([0.9], [0.0], dt, 1, failed=[1])
    np.testing.assert_allclose(failed, _exact(0.9, 0.0, DECAY * c / h, dt), rtol=1e-12)


def test_a_body_at_rest_relaxes_to_beta_min_with_tau_h_over_decay_c_l():
    m = elastic_material()
    dx = 0.01
    block = Body("block", m.name, box_lattice([0, 0, 0], np.array([6, 6, 6]) * dx, dx), dx)
    sim = Simulation(scene([block], [m], scheme="hybrid", beta_mode="adaptive",
                           fixed_dt=2.0e-6))
    sim.state.beta.from_numpy(np.full(sim.state.beta.shape[0], 1.0))
    sim.advance_to(2.0e-4)
    data = sim.read_state()
    c_l = math.sqrt(1.0e9 / 1000.0 + 4 * 5.0e8 / (3 * 1000.0))
    tau = 1.3 * dx / (DECAY * c_l)
    expected = BETA_MIN + (1.0 - BETA_MIN) * math.exp(-sim.time / tau)
    np.testing.assert_allclose(data["beta"], expected, rtol=1e-10)
    assert np.max(np.abs(data["velocity"])) == 0.0   # nothing moved: no source


def _collide(gain, until):
    sim = Simulation(colliding_blocks(speed=50.0, scheme="hybrid", beta_mode="adaptive",
                                      beta_gain=gain))
    before = sim.diagnostics()
    assert np.all(sim.read_state()["beta"] == BETA_MIN)      # adaptive beta starts at beta_min
    sim.advance_to(until)
    return sim, before


def test_collision_raises_beta_at_the_contact_only():
    """Ahead of the wave beta stays at beta_min; at the contact it rises by about what the
    source integrates to. Without decay, a monotone compression to rho gives exactly
    beta_max - beta = (beta_max - beta_min) (rho_0/rho)^g; the decay can only lower the rise."""
    contact = 2 * 0.06 / 1290.0                     # two wave transits of a block
    for gain in (1.0, 20.0):
        sim, _ = _collide(gain, 0.1 * contact)
        data = sim.read_state()
        z = np.abs(data["position"][:, 2])
        near_rise = data["beta"][z < 0.015].max() - BETA_MIN
        far = z > 0.045                              # the wave (+2h) has not reached them yet
        # there only the explicit scheme's numerical precursor (2h per evaluation) has arrived
        assert np.all(data["beta"][far] >= BETA_MIN)
        assert data["beta"][far].max() - BETA_MIN < 0.01 * near_rise
        sim.advance_to(0.5 * contact)
        data = sim.read_state()
        rise = data["beta"].max() - BETA_MIN
        bound = (BETA_MAX - BETA_MIN) * (1.0 - (1000.0 / data["density"].max()) ** gain)
        assert 0.5 * bound < rise <= bound, (gain, rise, bound)


def test_collision_with_adaptive_beta_conserves_momentum_and_energy():
    contact = 2 * 0.06 / 1290.0
    sim, before = _collide(20.0, 1.5 * contact)
    after = sim.diagnostics()
    data = sim.read_state()
    assert data["beta"].max() > BETA_MIN + 0.1 and data["beta"].min() >= BETA_MIN
    assert data["beta"].max() <= BETA_MAX
    momentum_scale = data["mass"].sum() * 50.0
    assert np.all(np.abs(np.subtract(after["momentum"], before["momentum"])) < 1e-12 * momentum_scale)
    assert abs(after["energy"] - before["energy"]) < 0.01 * before["energy"]


SCENE = """<scene name="t">
  <solver {solver} end_time="1 us"/>
  <material name="steel" density="7850 kg/m3" bulk_modulus="160 GPa" shear_modulus="80 GPa"
            strength="von-mises" yield_stress="1 GPa"/>
  <body name="plate" material="steel" dx="1 mm"><box center="0 0 0" size="4 4 4 mm"/></body>
</scene>"""


@pytest.mark.parametrize("solver, attribute, words", [
    ('scheme="riemann" beta_mode="adaptive"', "beta_mode", "needs scheme='hybrid'"),
    ('beta_mode="adaptive" beta_min="0.8" beta_max="0.5"', "beta_min", "must not exceed"),
    ('beta_min="0.2"', "beta_min", "no effect unless beta_mode='adaptive'"),
    ('beta_mode="sometimes"', "beta_mode", "expected one of"),
    ('beta_mode="adaptive" beta_decay="0"', "beta_decay", "positive"),
    ('beta_gain="2"', "beta_gain", "no effect unless beta_mode='adaptive'"),
])
def test_scene_errors_name_the_attribute(solver, attribute, words):
    with pytest.raises(InputError) as error:
        load_scene_string(SCENE.format(solver=solver), "bad.xml", generate=False)
    message = str(error.value)
    assert "bad.xml" in message and "<solver>" in message and attribute in message
    assert words in message


def test_adaptive_scene_round_trips_and_constant_scene_resolves_as_before():
    loaded = load_scene_string(SCENE.format(solver='beta_mode="adaptive" beta_max="0.8"'),
                               "a.xml", generate=False)
    resolved = loaded.resolved_xml
    assert 'beta_mode="adaptive"' in resolved and "beta_max" in resolved and ' beta="' not in resolved
    again = load_scene_string(resolved, "scene.xml", generate=False)
    assert again.resolved_xml == resolved and not again.warnings
    assert again.solver.beta_max == 0.8
    constant = load_scene_string(SCENE.format(solver='beta="0.5"'), "c.xml", generate=False)
    assert "beta_mode" not in constant.resolved_xml and "beta_min" not in constant.resolved_xml
    # beta is ignored, with a warning, when the mode is switched to adaptive by an override
    switched = load_scene_string(SCENE.format(solver='beta="0.5"'), "c.xml",
                                 ["solver.beta_mode=adaptive"], generate=False)
    assert any("ignored" in w for w in switched.warnings)
