"""The constitutive update of theory.md §3, §4 and §8.3, through the production Taichi functions of
taichi_sph/solver/materials.py, against the formulas written out by hand:

- radial return (Wilkins): yield when S:S > 2k^2, k = Y/sqrt(3); S <- S sqrt(2k^2 / S:S);
  d eps_p = (sqrt(3/2 S_trial:S_trial) - Y) / (3 mu), accumulated only when asked;
- Johnson-Cook flow stress Y = (A + B eps_p^n)(1 + C ln eps_rate*)(1 - T*^m) with
  eps_rate* = eps_rate / eps_rate0 clamped >= 1, T* = (T - T_room)/(T_melt - T_room) clamped to
  [0, 1] and T = T_room + e / c_v;
- temperature from plastic work (revision 3, <solver temperature="plastic-work">): one plastic
  increment adds w_p += Y d eps_p / rho and dT = chi Y d eps_p / (rho c_v); elastic loading
  heats nothing, where revision 2's T = T_room + e / c_v would; the flow stress and the damage's
  D5 term see that temperature, not e's;
- failure: damage D >= 1 (D += d eps_p / eps_f, eps_f = D1 = failure_strain for a material
  with D2..D5 = 0, physics.md §1.1 revision 2; revision 1 failed at eps_p >= D1) or
  p < -p_spall fails a particle for good; a failed particle has S = 0 and p >= 0 (theory.md
  §4.4). The damage model itself: tests/test_damage.py.

Stresses are in Voigt order (xx, yy, zz, xy, yz, xz); S:S counts each shear component twice.
"""
import math

import numpy as np
import pytest
import taichi as ti

from taichi_sph.solver import materials, runtime
from taichi_sph.scene import presets
from taichi_sph.scene.description import Material

MU = 80.0e9            # shear modulus of the von Mises test steel [Pa]
YIELD = 300.0e6        # its yield stress Y [Pa]
BULK = 160.0e9         # its bulk modulus; Murnaghan n = 1: p = K (rho/rho0 - 1)
RHO0 = 7850.0


def von_mises_steel(**extra):
    return Material(name="vm", density=RHO0, bulk_modulus=BULK, shear_modulus=MU,
                    strength="von-mises", yield_stress=YIELD, **extra)


def preset_material(name, model="johnson-cook"):
    return Material(name=name, **presets.preset_attributes(name, model))


@ti.kernel
def _constitutive(table: ti.types.ndarray(ndim=2), density: ti.types.ndarray(ndim=1),
                  energy: ti.types.ndarray(ndim=1), stress: ti.types.ndarray(ndim=2),
                  plastic: ti.types.ndarray(ndim=1), failed: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  rate: ti.types.ndarray(ndim=1), pressure: ti.types.ndarray(ndim=1),
                  sound: ti.types.ndarray(ndim=1), damage: ti.types.ndarray(ndim=1),
                  increment: ti.types.ndarray(ndim=1), work: ti.types.ndarray(ndim=1),
                  thermal: ti.types.ndarray(ndim=1), accumulate: ti.template(),
                  plastic_heating: ti.template()):
    """In place: stress, plastic, damage, failed, work (w_p) and thermal (e_T) become the
    updated values; increment the step's d eps_p."""
    for i in range(density.shape[0]):
        s = ti.Vector([stress[i, c] for c in ti.static(range(6))])
        p, c, s_new, eps_p, d_eps, w_p, heat, d, is_failed = materials.constitutive_update(
            table, 0, density[i], energy[i], thermal[i], s, plastic[i], work[i], damage[i],
            failed[i], rate[i], accumulate, plastic_heating)
        for c6 in ti.static(range(6)):
            stress[i, c6] = s_new[c6]
        plastic[i] = eps_p
        increment[i] = d_eps
        work[i] = w_p
        thermal[i] = heat
        damage[i] = d
        failed[i] = is_failed
        pressure[i] = p
        sound[i] = c


@ti.kernel
def _yield(table: ti.types.ndarray(ndim=2), plastic: ti.types.ndarray(ndim=1),
           rate: ti.types.ndarray(ndim=1), energy: ti.types.ndarray(ndim=1),
           flow_stress: ti.types.ndarray(ndim=1), temperature: ti.types.ndarray(ndim=1)):
    for i in range(plastic.shape[0]):
        flow_stress[i] = materials.yield_stress(table, 0, plastic[i], rate[i], energy[i])
        temperature[i] = materials.temperature(table, 0, energy[i])


def _table(material):
    runtime.init("cpu", "f64")
    table = runtime.ndarray(ti.f64, (1, materials.N_COLUMNS))
    table.from_numpy(materials.material_table([material]))
    return table


def _arrays(values, dtype=ti.f64):
    values = np.ascontiguousarray(values)
    array = runtime.ndarray(dtype, values.shape)
    array.from_numpy(values)
    return array


def constitutive(material, stress, plastic=0.0, density=RHO0, energy=0.0, failed=0, rate=0.0,
                 accumulate=True, damage=0.0, work=0.0, thermal=None, plastic_heating=False):
    """Run the production constitutive_update on n states; scalars broadcast over n. `thermal`
    (e_T, default `energy`) and `plastic_heating` (<solver temperature="plastic-work">): the
    temperature of theory.md §3.6; the default is revision 2's T from e."""
    stress = np.atleast_2d(np.asarray(stress, dtype=np.float64))
    n = len(stress)
    table = _table(material)

    def column(x, dtype=np.float64):
        return np.broadcast_to(np.asarray(x, dtype=dtype), (n,)).copy()

    arrays = dict(density=_arrays(column(density)), energy=_arrays(column(energy)),
                  stress=_arrays(stress), plastic=_arrays(column(plastic)),
                  failed=_arrays(column(failed, np.int32), ti.i32), rate=_arrays(column(rate)),
                  pressure=_arrays(np.zeros(n)), sound=_arrays(np.zeros(n)),
                  damage=_arrays(column(damage)), increment=_arrays(np.zeros(n)),
                  work=_arrays(column(work)),
                  thermal=_arrays(column(energy if thermal is None else thermal)))
    _constitutive(table, *arrays.values(), accumulate, plastic_heating)
    return {k: a.to_numpy() for k, a in arrays.items()}


def flow_stress(material, plastic, rate, energy):
    plastic, rate, energy = (np.asarray(x, dtype=np.float64) for x in (plastic, rate, energy))
    table = _table(material)
    out = [_arrays(np.zeros(len(plastic))) for _ in range(2)]
    _yield(table, _arrays(plastic), _arrays(rate), _arrays(energy), *out)
    return out[0].to_numpy(), out[1].to_numpy()


def contraction(s):
    """S:S in Voigt order (shear components twice)."""
    s = np.atleast_2d(s)
    return (s[:, :3] ** 2).sum(axis=1) + 2.0 * (s[:, 3:] ** 2).sum(axis=1)


def deviators_of_equivalent_stress(equivalent, seed=3):
    """Random traceless S, one per entry of `equivalent`, scaled to sqrt(3/2 S:S) = equivalent."""
    rng = np.random.default_rng(seed)
    s = rng.normal(size=(len(equivalent), 6))
    s[:, :3] -= s[:, :3].mean(axis=1, keepdims=True)
    return s * (np.asarray(equivalent) / np.sqrt(1.5 * contraction(s)))[:, None]


# --- radial return ------------------------------------------------------------------------

def test_radial_return_puts_a_trial_stress_beyond_yield_on_the_yield_surface():
    """S:S = 2k^2 = 2Y^2/3 after the return, S keeps its direction (S_new = lambda S_trial,
    0 < lambda < 1) and d eps_p = (sqrt(3/2 S_trial:S_trial) - Y)/(3 mu) (theory.md §3.5)."""
    equivalent = YIELD * np.array([1.001, 1.5, 3.0, 10.0])
    trial = deviators_of_equivalent_stress(equivalent)
    out = constitutive(von_mises_steel(), trial, plastic=0.05)
    assert np.allclose(contraction(out["stress"]), 2.0 * (YIELD / math.sqrt(3.0)) ** 2, rtol=1e-12)
    # S_new = S_trial sqrt(2k^2/S_trial:S_trial) = S_trial Y / sqrt(3/2 S_trial:S_trial)
    scale = YIELD / equivalent
    assert np.allclose(out["stress"], trial * scale[:, None], rtol=1e-12, atol=1e-12 * YIELD)
    assert np.allclose(out["plastic"], 0.05 + (equivalent - YIELD) / (3.0 * MU), rtol=1e-12)
    assert np.all(out["failed"] == 0)


def test_radial_return_without_accumulation_keeps_the_plastic_strain():
    """accumulate=False (a predictor stage) returns S to the yield surface all the same but
    leaves eps_p as it was."""
    equivalent = YIELD * np.array([1.5, 4.0])
    trial = deviators_of_equivalent_stress(equivalent, seed=5)
    out = constitutive(von_mises_steel(), trial, plastic=0.05, accumulate=False)
    assert np.all(out["plastic"] == 0.05)
    assert np.allclose(out["stress"], trial * (YIELD / equivalent)[:, None], rtol=1e-12,
                       atol=1e-12 * YIELD)


def test_stress_below_yield_or_without_strength_is_unchanged():
    """S:S <= 2k^2: no return and no plastic strain; strength="none": never a return."""
    below = deviators_of_equivalent_stress(YIELD * np.array([0.2, 0.9, 0.999]), seed=7)
    out = constitutive(von_mises_steel(), below, plastic=0.01)
    assert np.array_equal(out["stress"], below)
    assert np.all(out["plastic"] == 0.01)
    elastic = Material(name="el", density=RHO0, bulk_modulus=BULK, shear_modulus=MU)
    far_beyond = deviators_of_equivalent_stress(YIELD * np.array([50.0]), seed=8)
    out = constitutive(elastic, far_beyond)
    assert np.array_equal(out["stress"], far_beyond) and out["plastic"][0] == 0.0


def test_radial_return_uses_the_johnson_cook_flow_stress_of_the_state():
    """With Johnson-Cook strength, sqrt(3/2 S:S) after the return equals Y(eps_p, rate, e) of the
    state before the update, the hand formula of steel 20 (A 250 MPa, B 635 MPa, n 0.32,
    C 0.06, m 1, T_melt 1811 K, c_v 452 J/kg/K)."""
    steel = preset_material("steel20")
    eps_p, rate, energy = 0.1, 1.0e4, 1.0e5
    t_star = (energy / 452.0) / (1811.0 - 293.0)
    y = (250e6 + 635e6 * eps_p ** 0.32) * (1.0 + 0.06 * math.log(rate)) * (1.0 - t_star)
    trial = deviators_of_equivalent_stress([3.0 * y], seed=9)
    out = constitutive(steel, trial, plastic=eps_p, rate=rate, energy=energy)
    assert math.sqrt(1.5 * contraction(out["stress"])[0]) == pytest.approx(y, rel=1e-12)
    assert out["plastic"][0] == pytest.approx(eps_p + 2.0 * y / (3.0 * steel.shear_modulus),
                                              rel=1e-12)


# --- Johnson-Cook flow stress and temperature ---------------------------------------------

def johnson_cook(eps_p, rate, energy, a, b, n, c, m, t_melt, heat, rate0=1.0, t_room=293.0):
    """Y = (A + B eps_p^n)(1 + C ln eps_rate*)(1 - T*^m), theory.md §3.4, with its clamps."""
    rate_star = max(rate / rate0, 1.0)
    t_star = min(max((energy / heat) / (t_melt - t_room), 0.0), 1.0)
    return (a + b * eps_p ** n) * (1.0 + c * math.log(rate_star)) * (1.0 - t_star ** m)


# (eps_p, strain rate [1/s], e [J/kg]): hardening only; rate below eps_rate0 (clamped to 1);
# a high rate; warm; below room temperature (T* clamped to 0); above melt (T* clamped to 1)
JC_STATES = [(0.0, 1.0, 0.0), (0.1, 0.01, 0.0), (0.0, 0.0, 0.0), (0.25, 1.0e5, 0.0),
             (0.2, 0.5, 1.0e5), (0.05, 1.0e3, -5.0e4), (0.3, 1.0e2, 1.0e6), (0.4, 2.0e4, 4.0e5)]


@pytest.mark.parametrize("name, constants", [
    ("steel20", (250e6, 635e6, 0.32, 0.06, 1.0, 1811.0, 452.0)),
    ("armco_iron", (175e6, 380e6, 0.32, 0.06, 0.55, 1811.0, 452.0)),
])
def test_johnson_cook_flow_stress_and_its_clamps(name, constants):
    """Y of the preset at states below eps_rate0, below room temperature and above melt against
    the hand formula (constants written out from presets.py's sources, m = 1 and m = 0.55)."""
    eps_p, rate, energy = (np.array(x) for x in zip(*JC_STATES))
    y, temperature = flow_stress(preset_material(name), eps_p, rate, energy)
    expected = [johnson_cook(*state, *constants) for state in JC_STATES]
    assert np.allclose(y, expected, rtol=1e-12, atol=1e-6)
    assert y[0] == constants[0]                           # eps_p = 0, rate* = 1, T* = 0: Y = A
    assert y[1] == pytest.approx(constants[0] + constants[1] * 0.1 ** 0.32, rel=1e-12)
    assert y[5] == pytest.approx((constants[0] + constants[1] * 0.05 ** 0.32)
                                 * (1 + constants[3] * math.log(1e3)), rel=1e-12)
    assert y[6] == 0.0                                     # T above melt: no strength
    assert np.allclose(temperature, 293.0 + energy / constants[6], rtol=1e-14)


def test_johnson_cook_rate_is_measured_in_units_of_the_reference_rate():
    """eps_rate* = eps_rate / eps_rate0: with eps_rate0 = 100 /s a rate of 50 /s is clamped to
    1 and 10^4 /s gives ln 100; and every preset has eps_rate0 = 1 /s (physics.md §1)."""
    material = Material(name="jc", density=RHO0, bulk_modulus=BULK, shear_modulus=MU,
                        strength="johnson-cook", jc_a=200e6, jc_b=0.0, jc_c=0.1,
                        jc_strain_rate_ref=100.0)
    y, _ = flow_stress(material, [0.0, 0.0], [50.0, 1.0e4], [0.0, 0.0])
    assert y[0] == 200e6
    assert y[1] == pytest.approx(200e6 * (1.0 + 0.1 * math.log(100.0)), rel=1e-12)
    rates = {p: presets.PRESETS[p]["jc_strain_rate_ref"] for p in presets.PRESETS}
    assert rates.pop("weldox460e") == 5.0e-4           # Borvik et al. (2001)'s rate0
    assert set(rates.values()) == {1.0}


def test_power_rate_form_is_borviks_and_differs_from_the_log_form_by_a_few_per_cent():
    """jc_rate_form="power": Y = A (1 + rate/rate0)^C (Borvik et al. 2001, eq. 1), 1 at rest
    and no clamp; against the log form 1 + C ln(rate/rate0) of Johnson & Cook (1983) with
    Weldox 460E's C = 0.0114 and rate0 = 5e-4 /s: equal to first order, the power form
    1.6 % higher at 10^4 /s (hand values)."""
    common = dict(name="jc", density=RHO0, bulk_modulus=BULK, shear_modulus=MU,
                  strength="johnson-cook", jc_a=490e6, jc_b=0.0, jc_c=0.0114,
                  jc_strain_rate_ref=5.0e-4)
    rates = [0.0, 2.5e-4, 1.0, 1.0e4]
    power, _ = flow_stress(Material(**common, jc_rate_form="power"), [0.0] * 4, rates, [0.0] * 4)
    log, _ = flow_stress(Material(**common), [0.0] * 4, rates, [0.0] * 4)
    expected_power = [490e6 * (1.0 + r / 5.0e-4) ** 0.0114 for r in rates]
    expected_log = [490e6 * (1.0 + 0.0114 * math.log(max(r / 5.0e-4, 1.0))) for r in rates]
    assert np.allclose(power, expected_power, rtol=1e-12)
    assert np.allclose(log, expected_log, rtol=1e-12)
    assert power[0] == 490e6 and log[1] == 490e6 and power[1] > 490e6
    assert power[3] / log[3] == pytest.approx(1.0164, abs=2e-4)


def test_temperature_is_room_temperature_plus_energy_over_heat_capacity():
    """T = T_room + e/c_v; without a c_v (inf) T stays T_room."""
    steel = Material(name="t", density=RHO0, bulk_modulus=BULK, room_temperature=300.0,
                     specific_heat=500.0)
    energy = np.array([0.0, 1.0e5, -2.0e4, 3.0e6])
    _, temperature = flow_stress(steel, np.zeros(4), np.zeros(4), energy)
    assert np.allclose(temperature, 300.0 + energy / 500.0, rtol=1e-14)
    _, cold = flow_stress(Material(name="c", density=RHO0, bulk_modulus=BULK), np.zeros(4),
                          np.zeros(4), energy)
    assert np.allclose(cold, 293.0, rtol=1e-12)


# --- failure --------------------------------------------------------------------------------

FAIL_STRAIN, SPALL = 0.3, 1.0e9


def failing_steel():
    return von_mises_steel(failure_strain=FAIL_STRAIN, spall_pressure=SPALL)


def test_plastic_strain_reaching_the_failure_strain_fails_the_particle():
    """theory.md §4.1 with D2..D5 = 0: D += d eps_p / D1, failure at D >= 1 (S = 0,
    p, compressive here, kept). A particle that has already accumulated eps_p = 0.29 as
    D = 0.29 / D1 fails when its increment brings D to 1 (revision 1's eps_p >= D1); just short
    of it, or without accumulation, it stays intact with S on the yield surface. (Revision 1's
    test failed a particle on its stored eps_p alone; revision 2 accumulates D instead.)
    The compression here (sigma* = -p/Y = -0.53) is below the default cut-off -1/3, so the
    cut-off is switched off (-inf) as in revision 1."""
    # d eps_p = (sigma_trial - Y)/(3 mu): 3 GPa over yield adds 0.0125, 1 GPa adds 0.00417
    trial = deviators_of_equivalent_stress([YIELD + 3e9, YIELD + 1e9, 0.5 * YIELD], seed=11)
    steel = von_mises_steel(failure_strain=FAIL_STRAIN, spall_pressure=SPALL,
                            failure_triaxiality_cutoff=-math.inf)
    out = constitutive(steel, trial, plastic=[0.29, 0.29, FAIL_STRAIN], density=1.01 * RHO0,
                       damage=[0.29 / FAIL_STRAIN, 0.29 / FAIL_STRAIN, 1.0])
    assert out["failed"].tolist() == [1, 0, 1]             # 0.3025 >= D1, 0.2942 < D1, D = 1
    assert out["damage"][1] == pytest.approx((0.29 + 1e9 / (3 * MU)) / FAIL_STRAIN, rel=1e-9)
    assert np.all(out["stress"][[0, 2]] == 0.0)
    assert np.sqrt(1.5 * contraction(out["stress"][1])) == pytest.approx(YIELD, rel=1e-12)
    assert np.allclose(out["pressure"], BULK * 0.01, rtol=1e-12)
    kept = constitutive(steel, trial[:1], plastic=0.29, density=1.01 * RHO0,
                        accumulate=False, damage=0.29 / FAIL_STRAIN)
    assert kept["failed"][0] == 0 and kept["plastic"][0] == 0.29


def test_spall_pressure_fails_the_particle_and_a_failed_one_carries_no_tension():
    """p < -p_spall fails the particle, which then reports p = 0 (p >= 0) and S = 0; a tension
    below the spall pressure is carried by an intact particle."""
    s = deviators_of_equivalent_stress([0.5 * YIELD, 0.5 * YIELD], seed=13)
    density = RHO0 * np.array([0.99, 0.995])               # p = -1.6 GPa, -0.8 GPa
    out = constitutive(failing_steel(), s, density=density)
    assert out["failed"].tolist() == [1, 0]
    assert out["pressure"][0] == 0.0 and np.all(out["stress"][0] == 0.0)
    assert out["pressure"][1] == pytest.approx(-0.005 * BULK, rel=1e-9)
    assert np.array_equal(out["stress"][1], s[1])


def test_a_failed_particle_stays_failed_without_shear_or_tension():
    """Failure is permanent: a failed particle with eps_p < D1 and p > -p_spall stays failed,
    S = 0, keeps its compression (p = K (rho/rho0 - 1)) and reports p = 0 in tension."""
    s = deviators_of_equivalent_stress([0.5 * YIELD, 2.0 * YIELD, 0.5 * YIELD], seed=17)
    density = RHO0 * np.array([1.02, 1.0, 0.999])
    out = constitutive(failing_steel(), s, plastic=0.0, density=density, failed=1)
    assert out["failed"].tolist() == [1, 1, 1]
    assert np.all(out["stress"] == 0.0) and np.all(out["plastic"] == 0.0)
    assert out["pressure"][0] == pytest.approx(0.02 * BULK, rel=1e-9)
    assert out["pressure"][1] == 0.0 and out["pressure"][2] == 0.0


# --- temperature from plastic work (theory.md §3.6) --------------------------------------------

HEAT, CHI = 452.0, 0.8     # c_v [J/kg/K]; a Taylor-Quinney chi other than the default 0.9


def heated_steel(**extra):
    return von_mises_steel(specific_heat=HEAT, taylor_quinney=CHI, **extra)


def test_one_plastic_increment_heats_by_chi_sigma_eq_d_eps_p_over_rho_c_v():
    """dT = chi sigma_eq d eps_p / (rho c_v) with the returned sigma_eq = Y, and
    w_p += Y d eps_p / rho (theory.md §3.5), at a density other than rho0, on top of earlier
    plastic work and heat; the internal energy e does not enter (plastic-work model)."""
    equivalent = YIELD * np.array([1.2, 2.0, 5.0])
    trial = deviators_of_equivalent_stress(equivalent, seed=19)
    density = 1.03 * RHO0
    work0, thermal0 = 4.0e3, 2.0e3                  # J/kg: earlier plastic work and e_T
    out = constitutive(heated_steel(), trial, density=density, energy=7.0e5, work=work0,
                       thermal=thermal0, plastic_heating=True)
    d_eps = (equivalent - YIELD) / (3.0 * MU)
    assert np.allclose(out["increment"], d_eps, rtol=1e-12)
    assert np.allclose(out["work"] - work0, YIELD * d_eps / density, rtol=1e-12)
    temperature_rise = (out["thermal"] - thermal0) / HEAT   # T = T_room + e_T / c_v
    assert np.allclose(temperature_rise, CHI * YIELD * d_eps / (density * HEAT), rtol=1e-12)
    # a predictor stage (no accumulation) returns S all the same but adds no work and no heat
    kept = constitutive(heated_steel(), trial, density=density, work=work0, thermal=thermal0,
                        plastic_heating=True, accumulate=False)
    assert np.all(kept["work"] == work0) and np.all(kept["thermal"] == thermal0)


def test_elastic_loading_heats_nothing_by_plastic_work_but_would_by_internal_energy():
    """Below yield there is no plastic increment: w_p and T stay as they were under the
    plastic-work model, whatever e the compression stored; revision 2's model (internal-energy)
    takes T = T_room + e / c_v from that same elastic energy. w_p stays 0 under both."""
    below = deviators_of_equivalent_stress(YIELD * np.array([0.3, 0.95]), seed=23)
    energy = np.array([2.0e4, 5.0e4])                # J/kg stored by an elastic compression
    plastic_work = constitutive(heated_steel(), below, density=1.05 * RHO0, energy=energy,
                                thermal=0.0, plastic_heating=True)
    assert np.all(plastic_work["thermal"] == 0.0) and np.all(plastic_work["work"] == 0.0)
    internal = constitutive(heated_steel(), below, density=1.05 * RHO0, energy=energy)
    assert np.array_equal(internal["thermal"], energy) and np.all(internal["work"] == 0.0)
    assert np.all(293.0 + internal["thermal"] / HEAT > 293.0 + 40.0)


def test_johnson_cook_strength_and_damage_see_the_temperature_of_the_model():
    """Under plastic-work, Y's (1 - T*^m) and eps_f's (1 + D5 T*) take T from e_T, not from e:
    with e above melting (T* = 1 under revision 2: Y = 0) and e_T = 0 the particle keeps the
    flow stress A + B eps_p^n, and the damage increment is d eps_p / (D1 (1 + D5 0));
    under internal-energy it has no strength (S = 0 on the yield surface Y = 0)."""
    steel = Material(name="jc", **dict(presets.preset_attributes("steel20", "johnson-cook"),
                                       failure_strain=0.5, failure_d5=2.0, failure_length=0.0,
                                       failure_triaxiality_cutoff=-math.inf))
    eps_p, hot = 0.1, 452.0 * 2000.0                 # e: 2000 K above room, past T_melt
    flow = (250e6 + 635e6 * eps_p ** 0.32)           # rate 0: rate* clamped to 1
    trial = deviators_of_equivalent_stress([1.5 * flow], seed=29)
    cold = constitutive(steel, trial, plastic=eps_p, energy=hot, thermal=0.0,
                        plastic_heating=True)
    assert math.sqrt(1.5 * contraction(cold["stress"])[0]) == pytest.approx(flow, rel=1e-12)
    d_eps = 0.5 * flow / (3.0 * steel.shear_modulus)
    assert cold["damage"][0] == pytest.approx(d_eps / 0.5, rel=1e-12)
    melted = constitutive(steel, trial, plastic=eps_p, energy=hot)
    assert np.all(melted["stress"] == 0.0)

