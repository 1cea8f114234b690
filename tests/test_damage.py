"""Damage and failure of theory.md §4, through the production code
(materials.damage_increment, damage.average / damage.nonlocal_damage, Simulation.step):

- the Johnson & Cook (1985) increment Delta D = Delta eps_p / eps_f,
  eps_f = max(eps_f,min, [D1 + D2 exp(D3 sigma*)][1 + D4 ln eps_rate*][1 + D5 T*]), against the
  formula evaluated by hand at uniaxial tension (sigma* = 1/3), pure shear (sigma* = 0) and
  compression below the cut-off (no damage; with the cut-off off, *MAT_015, damage);
- the nonlocal average (Pijaudier-Cabot & Bazant 1987) of a slab of plastic flow on a lattice
  against the slab's analytic convolution with the (normalised) kernel of smoothing length l/2,
  and the strain a band narrower than l must reach before it fails (the factor 1/average);
- failed particles neither contribute nor accumulate;
- the seed's constants with l = 0 and the cut-off off reproduce revision 1's rule (fail when
  eps_p >= D1) step by step;
- a run with nonlocal damage active resumes bitwise.
"""
import json
import math
import h5py
import numpy as np
import pytest
import taichi as ti

from conftest import box_lattice, scene
from taichi_sph.output import checkpoint
from taichi_sph.solver import damage, kernel, materials, runtime
from taichi_sph.scene import presets
from taichi_sph.runs import runner
from taichi_sph.scene.description import Body, Material
from taichi_sph.output.files import PARTICLE_FIELDS
from taichi_sph.scene.reader import load_scene
from taichi_sph.solver.simulation import Simulation


# --- the increment ---------------------------------------------------------------------------

@ti.kernel
def _increment(table: ti.types.ndarray(ndim=2), pressure: ti.types.ndarray(ndim=1),
               stress: ti.types.ndarray(ndim=2), plastic: ti.types.ndarray(ndim=1),
               rate: ti.types.ndarray(ndim=1), energy: ti.types.ndarray(ndim=1),
               out: ti.types.ndarray(ndim=1)):
    for i in range(pressure.shape[0]):
        s = ti.Vector([stress[i, c] for c in ti.static(range(6))])
        out[i] = materials.damage_increment(table, 0, pressure[i], s, plastic[i], rate[i],
                                            energy[i])


def _array(values, dtype=ti.f64):
    values = np.ascontiguousarray(values)
    array = runtime.ndarray(dtype, values.shape)
    array.from_numpy(values)
    return array


def increments(material, pressure, stress, plastic, rate, energy):
    runtime.init("cpu", "f64")
    n = len(pressure)
    out = _array(np.zeros(n))
    _increment(_array(materials.material_table([material])), _array(np.asarray(pressure, float)),
               _array(np.asarray(stress, float)), _array(np.full(n, plastic)),
               _array(np.full(n, rate)), _array(np.full(n, energy)), out)
    return out.to_numpy()


def test_increment_at_tension_shear_and_compression_against_hand_values():
    """4340 steel, D1..D5 of Johnson & Cook (1985): eps_f by hand at sigma* = 1/3 (uniaxial
    tension, p = -sigma/3), 0 (pure shear), -1 (compression: below the cut-off -1/3, no damage;
    with the cut-off at -inf, LS-DYNA *MAT_015, damage at the compressive eps_f)."""
    attributes = presets.preset_attributes("steel4340", "johnson-cook")
    steel = Material(name="s4340", **attributes)
    d1, d2, d3, d4, d5 = 0.05, 3.44, -2.12, 0.002, 0.61
    rate, t_star = 1.0e3, 0.2                             # eps_rate* = 1e3, T* = 0.2
    energy = attributes["specific_heat"] * t_star * (attributes["melt_temperature"] - 293.0)
    sigma, d_eps = 500.0e6, 0.01
    tension = sigma * np.array([2 / 3, -1 / 3, -1 / 3, 0, 0, 0])
    shear = np.array([0, 0, 0, sigma / math.sqrt(3.0), 0, 0])     # sigma_eq = sigma
    stresses = [tension, shear, tension]
    pressures = [-sigma / 3.0, 0.0, sigma]                        # sigma* = 1/3, 0, -1
    got = increments(steel, pressures, stresses, d_eps, rate, energy)

    def hand(triaxiality):
        return d_eps / ((d1 + d2 * math.exp(d3 * triaxiality)) * (1 + d4 * math.log(rate))
                        * (1 + d5 * t_star))
    assert got[0] == pytest.approx(hand(1 / 3), rel=1e-12)
    assert got[1] == pytest.approx(hand(0.0), rel=1e-12)
    assert got[2] == 0.0
    mat015 = Material(name="mat015", **dict(attributes, failure_triaxiality_cutoff=-math.inf))
    assert increments(mat015, pressures[2:], stresses[2:], d_eps, rate, energy)[0] == \
        pytest.approx(hand(-1.0), rel=1e-12)


def test_power_rate_form_reaches_the_fracture_strain_as_borviks_d4_term():
    """Weldox 460E (jc_rate_form="power"): eps_f = [D1 + D2 exp(D3 sigma*)] (1 + rate/rate0)^D4
    [1 + D5 T*] (Borvik et al. 2001, eq. 5; D1..D5 = 0.0705, 1.732, -0.54, -0.015, 0) at pure
    shear (sigma* = 0) and 10^3 /s, by hand; and the log form's 1 + D4 ln(rate/rate0)."""
    attributes = presets.preset_attributes("weldox460e", "johnson-cook")
    weldox = Material(name="weldox", **attributes)
    rate, d_eps, sigma = 1.0e3, 0.01, 500.0e6
    shear = [[0, 0, 0, sigma / math.sqrt(3.0), 0, 0]]
    got = increments(weldox, [0.0], shear, d_eps, rate, 0.0)[0]
    assert got == pytest.approx(d_eps / ((0.0705 + 1.732) * (1 + rate / 5.0e-4) ** -0.015),
                                rel=1e-12)
    log_form = Material(name="log", **dict(attributes, jc_rate_form="log"))
    assert increments(log_form, [0.0], shear, d_eps, rate, 0.0)[0] == pytest.approx(
        d_eps / ((0.0705 + 1.732) * (1 - 0.015 * math.log(rate / 5.0e-4))), rel=1e-12)


def test_fracture_strain_floor_and_disabled_failure():
    """eps_f >= eps_f,min (0.01 by default): Armco's D1 = -2.20 with D2 = 0 leaves the floor;
    failure_strain = inf (failure disabled) accrues no damage."""
    s = [[0, 0, 0, 1e8, 0, 0]]
    floor = Material(name="f", density=7850.0, bulk_modulus=1e11, failure_strain=-2.2)
    assert increments(floor, [0.0], s, 1e-3, 0.0, 0.0)[0] == pytest.approx(0.1, rel=1e-12)
    off = Material(name="o", density=7850.0, bulk_modulus=1e11)
    assert increments(off, [0.0], s, 1e-3, 0.0, 0.0)[0] == 0.0


# --- the nonlocal average --------------------------------------------------------------------

DX = 0.4e-3
LENGTH = 1.6e-3                  # l = 4 dx: smoothing length l/2 = 2 dx
D1 = 0.3
WIDTH = 0.8e-3                   # the band: |x| < WIDTH / 2


def band_simulation(dx=DX, cells=(16, 12, 12)):
    """A lattice at rest (p = 0, S = 0: sigma* = 0, eps_f = D1) with plastic increment 1 in the
    band |x| < WIDTH/2 (two planes at DX: width l/2), 0 elsewhere."""
    material = Material(name="m", density=7850.0, bulk_modulus=160e9, shear_modulus=80e9,
                        strength="von-mises", yield_stress=1e9, failure_strain=D1,
                        failure_length=LENGTH)
    body = Body("block", "m", box_lattice([0, 0, 0], np.asarray(cells) * dx, dx), dx)
    sim = Simulation(scene([body], [material], h_factor=1.3), arch="cpu")  # l >= 2h: no warning
    # mirrored (x -> -x: the same lattice, every particle elsewhere), so that the slots' cell
    # order is not that of the current positions, as after a step (damage.average's own grid)
    x = sim.read_state()["position"] * np.array([-1.0, 1.0, 1.0])
    band = np.abs(x[:, 0]) < WIDTH / 2
    sim.write_state({"position": x, "plastic_strain_increment": band.astype(np.float64)})
    return sim, x, band


def slab_average(x0, width, h):
    """The slab |x| < width/2 convolved with the normalised 3D kernel W(r, h): the integral
    over the slab of the kernel's 1D marginal W1(x) = 2 pi int_|x|^2h W(r) r dr (int W1 = 1),
    by the trapezoidal rule on fine grids (error < 1e-6)."""
    r = np.linspace(0.0, 2.0 * h, 20001)
    w_r = kernel.kernel_value_np(r, h) * r
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (w_r[1:] + w_r[:-1]) * np.diff(r))])
    xs = np.linspace(-width / 2, width / 2, 4001)
    marginal = 2.0 * np.pi * (cumulative[-1] - np.interp(np.abs(xs - x0), r, cumulative))
    return float(np.sum(0.5 * (marginal[1:] + marginal[:-1]) * np.diff(xs)))


def interior(x, dx=DX, cells=(16, 12, 12)):
    """Particles at least l from every face (whose average sees the whole kernel)."""
    half = np.asarray(cells) * dx / 2 - LENGTH + 1e-9
    return np.all(np.abs(x) <= half, axis=1)


def test_average_of_a_band_is_its_convolution_with_the_kernel():
    """Delta eps_bar_i = sum V_k Delta eps_k W(r, l/2) / sum V_k W (theory.md §4.2): equal to the
    same sums done on the host (round-off), and converging to the slab's analytic convolution
    with the normalised kernel of smoothing length l/2: the lattice sum is a midpoint rule, so
    the largest (absolute) error over the planes within w/2 + l/2 of the band's centre falls by
    about 4 when dx is halved (second order; measured 0.0128 at l = 4 dx, 0.0036 at l = 8 dx),
    and is below 0.01 (of an average between 0 and 1) at l = 8 dx."""
    errors = []
    for dx, cells in ((DX, (16, 12, 12)), (DX / 2, (28, 18, 18))):
        sim, x, band = band_simulation(dx, cells)
        damage.average(sim)
        got = sim.read_state()["plastic_strain_increment_average"]
        inside = interior(x, dx, cells)
        for i in np.flatnonzero(inside)[::97]:
            r = np.linalg.norm(x - x[i], axis=1)
            w = kernel.kernel_value_np(r, LENGTH / 2) * (r < LENGTH)
            assert got[i] == pytest.approx(np.sum(w * band) / np.sum(w), rel=1e-12, abs=1e-15)
        near = inside & (np.abs(x[:, 0]) < WIDTH / 2 + LENGTH / 2)
        expected = np.array([slab_average(x0, WIDTH, LENGTH / 2) for x0 in x[near, 0]])
        errors.append(np.abs(got[near] - expected).max())
        assert np.all(got[inside & (np.abs(x[:, 0]) > WIDTH / 2 + LENGTH)] == 0.0)
    assert errors[1] < 0.01
    assert errors[0] > 3.0 * errors[1], errors


def test_narrow_band_reaches_a_larger_strain_before_it_fails_and_failed_ones_stop():
    """A band of width l/2 straining by delta per step fails when its averaged increments sum
    to eps_f = D1: after ceil(D1 / (delta f)) steps, f its average (~0.59 here: the previous
    test checks it against the analytic convolution), i.e. at a local strain D1 / f > D1, where
    the local rule fails it at D1. Once the band
    has failed it contributes nothing (its increments stay set) and nothing accumulates: every
    particle's D is frozen."""
    sim, x, band = band_simulation()
    delta = 0.01
    damage.average(sim)
    f = float(sim.read_state()["plastic_strain_increment_average"][band & interior(x)].min())
    expected_steps = math.ceil(D1 / (delta * f))
    assert abs(D1 / (delta * f) - round(D1 / (delta * f))) > 0.05   # not at a rounding edge
    sim.write_state({"plastic_strain_increment": band * delta})
    centre = band & interior(x)
    failed_at = np.full(len(x), -1)
    for step in range(1, expected_steps + 40):
        damage.nonlocal_damage(sim)
        state = sim.read_state()
        failed_at[(state["failed"] != 0) & (failed_at < 0)] = step
        if np.all(state["failed"][band] != 0):
            break
    assert np.all(failed_at[centre] == expected_steps)
    assert expected_steps * delta > 1.6 * D1          # the local strain at failure, > D1
    assert np.all(failed_at[~band] == -1)             # nothing outside the band fails
    frozen = sim.read_state()["damage"]
    assert frozen[~band].max() > 0.1                  # the neighbours did accumulate before
    for _ in range(3):
        damage.nonlocal_damage(sim)
    assert np.array_equal(sim.read_state()["damage"], frozen)


def test_average_is_over_the_particles_own_body():
    """Two blocks in contact, plastic increment 1 in one, 0 in the other: the average of every
    particle is that of its own body (1 and 0 exactly, theory.md §4.2), the interface too."""
    material = Material(name="m", density=7850.0, bulk_modulus=160e9, failure_strain=D1,
                        failure_length=LENGTH)
    cells = np.array([6, 8, 8])
    left = Body("left", "m", box_lattice([-3 * DX, 0, 0], cells * DX, DX), DX)
    right = Body("right", "m", box_lattice([3 * DX, 0, 0], cells * DX, DX), DX)
    sim = Simulation(scene([left, right], [material], h_factor=1.3), arch="cpu")
    body = sim.read_state()["body"]
    sim.write_state({"plastic_strain_increment": (body == 0).astype(np.float64)})
    damage.average(sim)
    got = sim.read_state()["plastic_strain_increment_average"]
    assert np.allclose(got[body == 0], 1.0, rtol=1e-12) and np.all(got[body == 1] == 0.0)


def brute_force_average(state):
    """The average of theory.md §4.2 over all pairs, on the host: intact particles of a
    particle's own body within l (every particle of these tests has l = LENGTH)."""
    x, body, intact = state["position"], state["body"], state["failed"] == 0
    volume = state["mass"] / state["density"]
    increment = state["plastic_strain_increment"]
    out = np.zeros(len(x))
    for i in np.flatnonzero(intact):
        r = np.linalg.norm(x - x[i], axis=1)
        k = intact & (body == body[i]) & (r < LENGTH)
        w = volume[k] * kernel.kernel_value_np(r[k], LENGTH / 2)
        out[i] = np.sum(w * increment[k]) / np.sum(w)
    return out


def full_traversal(sim, pair_batch=None):
    """damage.average with every cell marked: the traversal runs for every intact particle (the
    average as it was before the cell marks), on the grid damage.average just built; with the
    run's batching (sim.model.pair_batch) or `pair_batch` = (batch, pad), (0, 1): direct."""
    g = sim.damage_grid
    everything = _array(np.arange(g.capacity + 1, dtype=np.int32), ti.i32)
    s = sim.state
    out = _array(np.full(s.n, np.nan))
    damage.run_average(sim, g, everything, out, pair_batch or sim.model.pair_batch)
    return out.to_numpy()[np.argsort(s.particle_id.to_numpy(), kind="stable")]   # by id


def test_average_skips_only_particles_without_plastic_flow_within_l():
    """The traversal runs only where a marked cell (an intact particle with a nonzero increment)
    lies in the stencil (damage module docstring): on a lattice with a localised plastic spot
    (random increments, a few of its particles failed, and failed particles with increments
    far from it), the average equals the brute-force one over all pairs (round-off), is exactly
    0 for every particle with no plastic intact particle within l, and is bitwise that of the
    traversal run for every particle."""
    sim, x, _ = band_simulation()
    rng = np.random.default_rng(7)
    spot = (np.abs(x[:, 0]) < WIDTH / 2) & (x[:, 1] < -0.8e-3) & (np.abs(x[:, 2]) < 0.8e-3)
    increment = np.where(spot, rng.uniform(0.5, 1.5, len(x)), 0.0)
    failed = np.zeros(len(x), dtype=np.int32)
    failed[np.flatnonzero(spot)[::5]] = 1
    far = np.linalg.norm(x - [2.4e-3, 2.0e-3, 2.0e-3], axis=1) < 0.5e-3   # failed, plastic
    failed[far] = 1
    increment[far] = 2.0
    sim.write_state({"plastic_strain_increment": increment, "failed": failed})
    damage.average(sim)
    state = sim.read_state()
    got = state["plastic_strain_increment_average"]
    expected = brute_force_average(state)
    plastic = (increment != 0.0) & (failed == 0)
    distance = np.array([np.linalg.norm(x[plastic] - p, axis=1).min() for p in x])
    quiet = distance > LENGTH * (1.0 + 1e-9)              # (margins: lattice round-off)
    near = (distance < LENGTH * (1.0 - 1e-9)) & (failed == 0)
    assert 0.3 * len(x) < np.count_nonzero(quiet) < 0.9 * len(x)     # many skipped, many not
    assert np.all(got[quiet] == 0.0) and np.all(expected[quiet] == 0.0)
    assert np.all(got[near] > 0.0)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)
    assert np.array_equal(got, full_traversal(sim))
    # the direct traversal (GPUs) sums the same terms unbatched; a small batch with padding
    # (several batches per particle) sums them in lanes: both the brute-force average
    assert sim.model.pair_batch[0] > 0       # the CPU default, the one tested above
    for pair_batch in ((0, 1), (8, 4)):
        np.testing.assert_allclose(full_traversal(sim, pair_batch), expected, rtol=1e-12,
                                   atol=1e-15)


def test_average_skips_particles_whose_stress_state_adds_no_damage():
    """Below the triaxiality cut-off no increment adds damage (materials.damage_increment), so
    the average is not computed there (left 0), and the damage is that of the full average: the band in compression (p = 1 GPa, sigma_eq = 0.1 GPa: sigma* = -10 <
    -1/3) on one side of y = 0, in tension (sigma* = +1) on the other; the brute-force average
    over all pairs (which knows nothing of the skip) is the reference."""
    sim, x, band = band_simulation()
    n = len(x)
    compressed = x[:, 1] < 0.0
    deviatoric = np.zeros((n, 6))
    deviatoric[:, 3] = 1e8 / math.sqrt(3.0)        # pure shear S_xy: sigma_eq = sqrt(3) S_xy
    pressure = np.where(compressed, 1e9, -1e8)
    sim.write_state({"pressure": pressure, "deviatoric_stress": deviatoric})
    damage.average(sim)
    state = sim.read_state()
    got = state["plastic_strain_increment_average"]
    expected = brute_force_average(state)          # every intact particle, stress or not
    assert np.all(got[compressed] == 0.0) and np.count_nonzero(expected[compressed]) > 0.1 * n
    assert np.array_equal(got[~compressed], full_traversal(sim)[~compressed])
    np.testing.assert_allclose(got[~compressed], expected[~compressed], rtol=1e-12, atol=1e-15)
    assert np.count_nonzero(got[~compressed]) > 0.1 * n

    def damage_from(average):
        sim.write_state({"damage": np.zeros(n), "plastic_strain_increment_average": average,
                         "pressure": pressure, "deviatoric_stress": deviatoric,
                         "failed": np.zeros(n, dtype=np.int32)})
        s = sim.state
        damage.accumulate_damage(sim.n, sim.model.table, s.material, s.failed, s.pressure,
                                 s.deviatoric_stress, s.strain_rate, s.internal_energy,
                                 s.plastic_strain_increment_average, s.damage)
        return sim.read_state()["damage"]
    skipped, complete = damage_from(got), damage_from(expected)
    assert np.all(skipped[compressed] == 0.0) and np.all(complete[compressed] == 0.0)
    assert skipped[~compressed].max() > 0.0
    np.testing.assert_allclose(skipped, complete, rtol=1e-12, atol=1e-15)


def test_average_without_plastic_flow_is_zero_everywhere():
    """No intact particle with a nonzero increment (before impact, elastic phases: the early
    out, no traversal at all): every average is 0, also over a previous step's nonzero ones,
    and failed particles' increments mark nothing."""
    sim, x, band = band_simulation()
    damage.average(sim)
    assert sim.read_state()["plastic_strain_increment_average"].max() > 0.5
    sim.write_state({"plastic_strain_increment": np.zeros(len(x))})
    damage.average(sim)
    assert np.all(sim.read_state()["plastic_strain_increment_average"] == 0.0)
    sim.write_state({"plastic_strain_increment": band.astype(np.float64),
                     "failed": band.astype(np.int32)})
    damage.average(sim)
    assert np.all(sim.read_state()["plastic_strain_increment_average"] == 0.0)


# --- revision 1 as a special case, warnings, MPI --------------------------------------------

def impact(failure_length=0.0, cutoff=-math.inf, failure=0.05):
    steel = Material(name="steel", density=7850.0, bulk_modulus=160e9, murnaghan_n=4.0,
                     shear_modulus=80e9, strength="von-mises", yield_stress=1e9,
                     failure_strain=failure, failure_triaxiality_cutoff=cutoff,
                     failure_length=failure_length)
    dx = 1e-3
    plate = Body("plate", "steel", box_lattice([0, 0, -2e-3], [8e-3, 8e-3, 4e-3], dx), dx,
                 role="target")
    fragment = Body("fragment", "steel", box_lattice([0, 0, 2.01e-3], [4e-3, 4e-3, 4e-3], dx),
                    dx, velocity=(0.0, 0.0, -1000.0), role="projectile")
    return scene([plate, fragment], [steel], scheme="hybrid")


def test_seed_constants_with_local_rule_reproduce_revision_1_step_by_step():
    """D2..D5 = 0, l = 0, cut-off -inf: D = eps_p / D1, so the failed set after every step is
    revision 1's {eps_p >= D1} (then the two runs are the same run, by induction)."""
    sim = Simulation(impact(), arch="cpu")
    for _ in range(30):
        sim.step()
        state = sim.read_state()
        assert np.array_equal(state["failed"] != 0, state["plastic_strain"] >= 0.05)
    assert 0 < np.count_nonzero(state["failed"]) < len(state["failed"])


def test_warning_below_the_kernel_support():
    """l < 2h warns, naming body and material."""
    with pytest.warns(UserWarning, match=r"body 'plate', material 'steel'.*l >= 2h"):
        assert damage.check_failure_lengths(impact(failure_length=1.6e-3))
    assert not damage.check_failure_lengths(impact())


RESUME_SCENE = """<scene name="dm">
  <solver scheme="hybrid" end_time="1 us" precision="f64"/>
  <material name="steel" density="7850 kg/m3" eos="murnaghan" bulk_modulus="160 GPa"
            murnaghan_n="4" shear_modulus="80 GPa" strength="von-mises" yield_stress="1 GPa"
            failure_strain="0.05" failure_length="3 mm" failure_triaxiality_cutoff="-inf"/>
  <body name="plate" material="steel" dx="1 mm" role="target">
    <box center="0 0 -2 mm" size="8 8 4 mm"/>
  </body>
  <body name="fragment" material="steel" dx="1 mm" velocity="0 0 -1000 m/s" role="projectile">
    <box center="0 0 2.01 mm" size="4 4 4 mm"/>
  </body>
  <output dir="out" every="0.5 us" checkpoint_every="0.3 us"><particles every="0.5 us"/></output>
</scene>
"""


def _final(out):
    summary = json.loads((out / "summary.json").read_text())
    with h5py.File(out / "particles" / f"particles_{summary['steps']:06d}.h5") as f:
        return summary, {name: f[name][...] for name in PARTICLE_FIELDS}


def test_resume_with_nonlocal_damage_is_bitwise_equal(tmp_path):
    """D and the step's plastic increment are state (state.LAYOUT): stopped after 7 steps and
    resumed, a run with nonlocal damage active ends bitwise equal to an uninterrupted one."""
    path = tmp_path / "dm.xml"
    path.write_text(RESUME_SCENE)
    whole, split = tmp_path / "whole", tmp_path / "split"
    assert runner.run(load_scene(path), whole, quiet=True) == 0
    assert runner.run(load_scene(path), split, quiet=True, max_steps=7) == 0
    assert checkpoint.load(split).step == 7
    assert runner.resume(split, quiet=True) == 0
    summary_a, a = _final(whole)
    summary_b, b = _final(split)
    assert summary_a["steps"] == summary_b["steps"]
    for name in PARTICLE_FIELDS:
        assert np.array_equal(a[name], b[name]), name
    assert a["damage"].max() > 0.0 and np.count_nonzero(a["failed"]) > 0
    plate = summary_a["bodies"]["plate"]
    assert plate["damage_max"] == pytest.approx(float(a["damage"][a["body"] == 0].max()))
    assert summary_a["bodies"] == summary_b["bodies"]


def test_a_particle_fails_at_the_critical_damage():
    """critical_damage D_c (default 1, Johnson & Cook 1985): the failure check fails a particle
    at D >= D_c and not below; with D_c = 0.3 a damage of 0.35 fails it, the default keeps it."""
    import taichi as ti
    from taichi_sph.solver import materials, runtime
    runtime.init("cpu", "f64")

    @ti.kernel
    def check(table: ti.types.ndarray(dtype=float, ndim=2), damage: float) -> ti.i32:
        s = ti.Vector([0.0, 0.0, 0.0, 1e8, 0.0, 0.0])
        _, _, failed = materials.failure_check(table, 0, 0.0, s, damage, 0)
        return failed

    def table_of(**attributes):
        material = Material(name="m", density=7850.0, bulk_modulus=1e11, failure_strain=0.3,
                            **attributes)
        t = runtime.ndarray(ti.f64, (1, materials.N_COLUMNS))
        t.from_numpy(materials.material_table([material]))
        return t
    default, critical = table_of(), table_of(critical_damage=0.3)
    assert check(default, 0.35) == 0 and check(default, 1.0) == 1
    assert check(critical, 0.29) == 0 and check(critical, 0.35) == 1
