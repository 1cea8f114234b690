"""Nonlocal damage inside `Simulation.step` and its schedule (theory.md §4.3):

- a step's damage is the nonlocal average of its plastic increments over l (Pijaudier-Cabot &
  Bazant 1987) divided by eps_f of the end-of-step state, recomputed here on the host by brute
  force over all pairs, on a plastic band narrower than l where the local rule (and local plus
  nonlocal) give measurably different damage;
- the default triaxiality cut-off is -1/3 (Bao & Wierzbicki 2005), as a scene without the
  attribute gets it in the model table;
- `<solver damage_interval="n_D">`: the average every n_D steps, over the increments summed
  since the last one, with eps_f of the state at that step; no damage in between; the sums
  restart after each average; n_D = 1 is the average of every step's own increment; a resumed
  run keeps the schedule (the sums and the step count are checkpointed);
- a bad damage_interval is an error at its file and line.
(Kept apart from test_damage.py, which is at the ~400-line limit of a module.)
"""
import json
import math

import h5py
import numpy as np
import pytest
import taichi as ti

from conftest import box_lattice, scene
from test_damage import RESUME_SCENE as BASE_RESUME_SCENE
from taichi_sph.runs import runner
from taichi_sph.errors import InputError
from taichi_sph.output import checkpoint
from taichi_sph.output.files import PARTICLE_FIELDS
from taichi_sph.scene import defaults
from taichi_sph.scene.description import Body, Material, SolverSettings
from taichi_sph.scene.reader import load_scene, load_scene_string
from taichi_sph.solver import kernel, materials, runtime
from taichi_sph.solver.simulation import Simulation

DX = 0.4e-3
CELLS = (14, 10, 10)
LENGTH = 1.6e-3                  # l = 4 dx >= 2h = 2.6 dx: no warning
WIDTH = 0.8e-3                   # the plastic band |x| < WIDTH / 2: two planes, l/2 wide
YIELD, SHEAR, BULK, RHO0 = 1.0e9, 80.0e9, 160.0e9, 7850.0
D1, D2, D3 = 0.3, 0.2, -1.5      # eps_f = D1 + D2 exp(D3 sigma*): depends on the stress state


def band_material(cutoff=defaults.MATERIAL["failure_triaxiality_cutoff"]):
    return Material(name="m", density=RHO0, bulk_modulus=BULK, shear_modulus=SHEAR,
                    strength="von-mises", yield_stress=YIELD, failure_strain=D1,
                    failure_d2=D2, failure_d3=D3, failure_length=LENGTH,
                    failure_triaxiality_cutoff=cutoff)


def band_simulation(material, **solver):
    """A block at rest (p = 0, S = 0) and the mask of the band |x| < WIDTH/2."""
    body = Body("block", "m", box_lattice([0, 0, 0], np.asarray(CELLS) * DX, DX), DX)
    sim = Simulation(scene([body], [material], h_factor=1.3, **solver), arch="cpu")
    band = np.abs(sim.read_state()["position"][:, 0]) < WIDTH / 2
    return sim, band


def shear_above_yield(n, band, plastic):
    """Deviatoric stresses: pure shear S_xy in the band whose radial return gives the plastic
    increment `plastic`, (sqrt(3/2 S:S) - Y) / (3 mu) (materials.constitutive_update); 0
    elsewhere."""
    stress = np.zeros((n, 6))
    stress[band, 3] = (YIELD + 3.0 * SHEAR * plastic) / math.sqrt(3.0)
    return stress


def host_damage_increment(state, material):
    """The damage increment of theory.md §4.2 on the host from a state: the average of
    plastic_strain_increment over the intact particles of the own body within l, weights
    V_k W(r, l/2), over all pairs (brute force), divided by eps_f of the particle's own stress
    state; 0 below the triaxiality cut-off, for failed particles and where the average is 0."""
    x, body = state["position"], state["body"]
    intact = state["failed"] == 0
    volume = state["mass"] / state["density"]
    increment = state["plastic_strain_increment"]
    average = np.zeros(len(x))
    for i in np.flatnonzero(intact):
        r = np.linalg.norm(x - x[i], axis=1)
        k = intact & (body == body[i]) & (r < LENGTH)
        w = volume[k] * kernel.kernel_value_np(r[k], LENGTH / 2)
        average[i] = np.sum(w * increment[k]) / np.sum(w)
    eps_f, triaxiality = host_fracture_strain(state, material)
    adds = intact & (average > 0.0) & (triaxiality >= material.failure_triaxiality_cutoff)
    return np.where(adds, average / eps_f, 0.0)


def host_fracture_strain(state, material):
    """(eps_f, sigma*) of Johnson & Cook (1985) with D4 = D5 = 0 (materials.fracture_strain)."""
    s = state["deviatoric_stress"]
    equivalent = np.sqrt(1.5 * (np.sum(s[:, :3] ** 2, axis=1) + 2.0 * np.sum(s[:, 3:] ** 2, axis=1)))
    triaxiality = np.divide(-state["pressure"], equivalent, out=np.zeros(len(s)),
                            where=equivalent > 0.0)
    stress_state = material.failure_strain + material.failure_d2 * np.exp(
        np.minimum(material.failure_d3 * triaxiality, 60.0))
    return np.maximum(material.failure_strain_min, stress_state), triaxiality


# --- (a) the nonlocal average inside Simulation.step ----------------------------------------

def test_a_steps_damage_is_the_nonlocal_average_of_a_band_narrower_than_l():
    """From rest with the band's stress above yield, one step's only plastic flow is the band's
    radial return (and the little the step's strain rates change it). The step's damage
    is the host's nonlocal formula on the end-of-step state (round-off), which differs from
    the local rule's d eps_p / eps_f by more than 30 % of its largest value (inside the band the
    average is ~0.6 d eps_p; beside it the local rule gives 0), and so from local + nonlocal."""
    material = band_material()
    sim, band = band_simulation(material)
    plastic = 2.0e-3
    sim.write_state({"deviatoric_stress": shear_above_yield(sim.n, band, plastic)})
    sim.step()
    state = sim.read_state()
    increment = state["plastic_strain_increment"]
    assert np.all(increment[~band] == 0.0)
    np.testing.assert_allclose(increment[band], plastic, rtol=0.2)   # (the step's strain rates)
    expected = host_damage_increment(state, material)
    local = increment / host_fracture_strain(state, material)[0]
    assert np.count_nonzero(expected[~band]) > 0.2 * sim.n          # spread over l
    assert np.abs(local - expected).max() > 0.3 * expected.max()    # the test can tell them apart
    np.testing.assert_allclose(state["damage"], expected, rtol=1e-12, atol=1e-16)
    assert not np.any(state["failed"])


# --- (b) the default triaxiality cut-off -----------------------------------------------------

SHEAR_AT_YIELD = YIELD / math.sqrt(3.0)    # S_xy of pure shear at sigma_eq = Y


@ti.kernel
def _increments(table: ti.types.ndarray(ndim=2), pressure: ti.types.ndarray(ndim=1),
                out: ti.types.ndarray(ndim=1)):
    for i in range(pressure.shape[0]):
        s = ti.Vector([0.0, 0.0, 0.0, SHEAR_AT_YIELD, 0.0, 0.0])   # sigma_eq = Y
        out[i] = materials.damage_increment(table, 0, pressure[i], s, 0.01, 0.0, 0.0)


def test_b_default_triaxiality_cutoff_is_minus_one_third_in_the_model_table():
    """defaults, the description's default and the model table of a scene that does not set
    the attribute (an explicit material and a preset) all hold -1/3; with it, sigma* = -0.34
    adds no damage and sigma* = -0.32 does."""
    assert defaults.MATERIAL["failure_triaxiality_cutoff"] == -1.0 / 3.0
    assert Material(name="m", density=1.0, bulk_modulus=1.0).failure_triaxiality_cutoff == -1.0 / 3.0
    text = """<scene name="t">
  <solver end_time="1 us" precision="f64"/>
  <material name="plain" density="7850 kg/m3" bulk_modulus="160 GPa" shear_modulus="80 GPa"
            strength="von-mises" yield_stress="1 GPa" failure_strain="0.3"/>
  <material name="steel" preset="steel09g2s"/>
  <body name="a" material="plain" dx="0.5 mm"><box center="0 0 0" size="2 2 2 mm"/></body>
  <body name="b" material="steel" dx="0.5 mm"><box center="10 0 0 mm" size="2 2 2 mm"/></body>
</scene>
"""
    sim = Simulation(load_scene_string(text, "t.xml"), arch="cpu")
    column = materials.FAIL_TRIAXIALITY_CUTOFF
    assert sim.model.table_np[:, column].tolist() == [-1.0 / 3.0] * 2
    assert sim.model.table.to_numpy()[:, column].tolist() == [-1.0 / 3.0] * 2
    pressure = runtime.ndarray(float, 2)
    pressure.from_numpy(np.array([0.34, 0.32]) * YIELD)              # sigma* = -p / sigma_eq
    out = runtime.ndarray(float, 2)
    _increments(sim.model.table, pressure, out)
    below, above = out.to_numpy()
    assert below == 0.0 and above > 0.0


# --- (c) damage_interval ---------------------------------------------------------------------

COMPRESSION = (0.5e-3, 1.5e-3, 2.0e-3, 0.8e-3, 1.2e-3)   # rho / rho0 - 1 before each step
PLASTIC = (1.0e-3, 2.0e-3, 1.5e-3, 1.0e-3, 1.5e-3)        # the band's increment of each step


def schedule_run(interval: int, steps: int):
    """(states after each step, band, material) of `steps` steps with damage_interval
    `interval`: before each step the band's stress is set above yield again (so that it flows
    in every step) and the density to a uniform compression (so that sigma* = -p / Y, and so
    eps_f, differ from step to step; cut-off off: every intact particle accumulates)."""
    material = band_material(cutoff=-math.inf)
    sim, band = band_simulation(material, damage_interval=interval)
    states = []
    for step in range(steps):
        sim.write_state({"deviatoric_stress": shear_above_yield(sim.n, band, PLASTIC[step]),
                         "density": np.full(sim.n, RHO0 * (1.0 + COMPRESSION[step]))})
        sim.step()
        states.append(sim.read_state())
    return states, band, material


def test_c_damage_interval_averages_the_increments_summed_since_the_last_average():
    """n_D = 3: after steps 1 and 2 no damage, plastic_strain_increment the sum of the
    increments so far (bitwise the plastic strain, which started at 0); after step 3 the damage
    is the host's average of that sum over l, divided by eps_f of step 3's state (which differs
    from step 1's by > 10 % in the band); after steps 4 and 5 the sum restarted (the increments
    since step 3) and the damage is unchanged. plastic_strain_increment_average is 0 after the
    steps without an average (not left from the last one: its slots are not sorted with the
    particles)."""
    states, band, material = schedule_run(3, 5)
    for k in range(3):
        assert np.array_equal(states[k]["plastic_strain_increment"], states[k]["plastic_strain"])
    assert np.all(np.diff([s["plastic_strain"][band].min() for s in states]) > 0)  # flows each step
    assert np.all(states[0]["damage"] == 0.0) and np.all(states[1]["damage"] == 0.0)
    average = [s["plastic_strain_increment_average"] for s in states]
    assert all(np.all(average[k] == 0.0) for k in (0, 1, 3, 4)) and average[2][band].min() > 0.0
    expected = host_damage_increment(states[2], material)
    assert expected[band].min() > 0.0
    np.testing.assert_allclose(states[2]["damage"], expected, rtol=1e-12, atol=1e-16)
    eps_f_first, eps_f_third = (host_fracture_strain(states[k], material)[0][band] for k in (0, 2))
    assert np.all(np.abs(eps_f_third / eps_f_first - 1.0) > 0.1)
    for k in (3, 4):
        since = states[k]["plastic_strain"] - states[2]["plastic_strain"]
        np.testing.assert_allclose(states[k]["plastic_strain_increment"], since, rtol=1e-9,
                                   atol=1e-15)
        assert np.array_equal(states[k]["damage"], states[2]["damage"])


def test_c_damage_interval_1_averages_every_steps_own_increment():
    """n_D = 1 (the default): after every step plastic_strain_increment is that step's own
    increment and the damage grows by the host's average of it over eps_f of that step's
    state (the behaviour before damage_interval existed)."""
    assert defaults.SOLVER["damage_interval"] == SolverSettings().damage_interval == 1
    states, band, material = schedule_run(1, 3)
    previous_strain, previous_damage = np.zeros(len(band)), np.zeros(len(band))
    for state in states:
        np.testing.assert_allclose(state["plastic_strain_increment"],
                                   state["plastic_strain"] - previous_strain, rtol=1e-9, atol=1e-15)
        expected = previous_damage + host_damage_increment(state, material)
        assert expected[band].min() > previous_damage[band].max()
        np.testing.assert_allclose(state["damage"], expected, rtol=1e-12, atol=1e-16)
        previous_strain, previous_damage = state["plastic_strain"], state["damage"]


# the resume scene of tests/test_damage.py with an average every third step (and the run's
# own checkpoint schedule: the test stops it by hand)
RESUME_SCENE = BASE_RESUME_SCENE.replace('precision="f64"/>', 'precision="f64" damage_interval="3"/>') \
    .replace(' checkpoint_every="0.3 us"', '')


def test_c_resume_inside_a_damage_interval_is_bitwise_equal(tmp_path):
    """Stopped after 7 steps (n_D = 3: the checkpoint holds step 7's increments, summed since
    the average of step 6; step 8 adds to them after the resume and step 9 averages them) and
    resumed, the run ends bitwise equal to an uninterrupted one: the sums (state.LAYOUT) and
    the step count, which gives the schedule's phase, are in the checkpoint."""
    path = tmp_path / "dm.xml"
    path.write_text(RESUME_SCENE)
    whole, split = tmp_path / "whole", tmp_path / "split"
    assert runner.run(load_scene(path), whole, quiet=True) == 0
    assert runner.run(load_scene(path), split, quiet=True, max_steps=7) == 0
    stopped = checkpoint.load(split)
    assert stopped.step == 7 and np.any(stopped.arrays["plastic_strain_increment"] != 0.0)
    assert runner.resume(split, quiet=True) == 0
    finals = []
    for out in (whole, split):
        summary = json.loads((out / "summary.json").read_text())
        with h5py.File(out / "particles" / f"particles_{summary['steps']:06d}.h5") as f:
            finals.append({name: f[name][...] for name in PARTICLE_FIELDS})
    for name in PARTICLE_FIELDS:
        assert np.array_equal(finals[0][name], finals[1][name]), name
    assert finals[0]["damage"].max() > 0.0


# --- (d) the scene attribute -----------------------------------------------------------------

SCENE = """<scene name="t">
  <solver end_time="1 us"{attribute}/>
  <material name="steel" preset="steel20"/>
  <body name="b" material="steel" dx="1 mm"><box center="0 0 0" size="4 4 4 mm"/></body>
</scene>
"""


@pytest.mark.parametrize("value, message", [("0", "must be positive, got '0'"),
                                            ("-3", "must be positive, got '-3'"),
                                            ("2.5", "expected an integer, got '2.5'"),
                                            ("1e1", "expected an integer, got '1e1'"),
                                            ("two", "expected an integer, got 'two'")])
def test_d_bad_damage_interval_is_an_error_at_its_line(value, message):
    with pytest.raises(InputError) as caught:
        load_scene_string(SCENE.format(attribute=f' damage_interval="{value}"'), "t.xml")
    wanted = f"t.xml:2: element <solver>: attribute 'damage_interval': {message}"
    assert wanted in caught.value.messages, caught.value.messages


def test_d_damage_interval_reads_back_and_the_python_api_checks_it():
    """A valid value reads and resolves back; 1 (the default) is left out of the resolved scene
    (a scene resolved before the attribute existed keeps its text, and its checkpoints their
    hash); Simulation refuses a bad value given through the Python API."""
    three = load_scene_string(SCENE.format(attribute=' damage_interval="3"'), "t.xml")
    assert three.solver.damage_interval == 3 and 'damage_interval="3"' in three.resolved_xml
    assert load_scene_string(three.resolved_xml, "r.xml").solver.damage_interval == 3
    default = load_scene_string(SCENE.format(attribute=""), "t.xml")
    assert default.solver.damage_interval == 1 and "damage_interval" not in default.resolved_xml
    for bad in (0, -1, 2.0, True):
        with pytest.raises(InputError, match="damage_interval"):
            Simulation(default.replace_solver(damage_interval=bad), arch="cpu")
