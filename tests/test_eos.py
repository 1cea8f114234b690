"""Equations of state (theory.md §3.2) against NumPy references written from the formulas, and
the thermodynamic sound speed c^2 = dp/drho|_e + (p/rho^2) dp/de|_rho against finite
differences of the pressure. Tillotson (1962) with the aluminium constants of Melosh (1989);
Murnaghan; Mie-Grueneisen as corrected in physics.md revision 2, its compression branch
included, with the seed's steel constants."""
import numpy as np
import pytest
import taichi as ti

from taichi_sph.solver import materials, runtime
from taichi_sph.scene.description import Material

ALUMINIUM = dict(density=2700.0, tillotson_a=0.5, tillotson_b=1.63, tillotson_A=75.2e9,
                 tillotson_B=65.0e9, tillotson_E0=5.0e6, tillotson_Eiv=3.0e6,
                 tillotson_Ecv=13.9e6, tillotson_alpha=5.0, tillotson_beta=5.0)


def tillotson_reference(rho, e, c):
    """Tillotson pressure, written out from Tillotson (1962) / Melosh (1989) in NumPy."""
    eta = rho / c["density"]
    mu = eta - 1.0
    w = e / (c["tillotson_E0"] * eta ** 2) + 1.0
    a, b = c["tillotson_a"], c["tillotson_b"]
    p_c = (a + b / w) * rho * e + c["tillotson_A"] * mu + c["tillotson_B"] * mu ** 2
    z = c["density"] / rho - 1.0
    p_e = a * rho * e + (b * rho * e / w + c["tillotson_A"] * mu * np.exp(-c["tillotson_beta"] * z)) \
        * np.exp(-c["tillotson_alpha"] * z ** 2)
    e_iv, e_cv = c["tillotson_Eiv"], c["tillotson_Ecv"]
    mixed = ((e - e_iv) * p_e + (e_cv - e) * p_c) / (e_cv - e_iv)
    expanded = rho < c["density"]
    return np.where(~expanded | (e <= e_iv), p_c, np.where(e >= e_cv, p_e, mixed))


@ti.kernel
def _evaluate(table: ti.types.ndarray(ndim=2), density: ti.types.ndarray(ndim=1),
              energy: ti.types.ndarray(ndim=1), pressure: ti.types.ndarray(ndim=1),
              sound2: ti.types.ndarray(ndim=1)):
    for i in range(density.shape[0]):
        p, c2 = materials.equation_of_state(table, 0, density[i], energy[i])
        pressure[i] = p
        sound2[i] = c2


def evaluate(material, density, energy):
    runtime.init("cpu", "f64")
    table = runtime.ndarray(ti.f64, (1, materials.N_COLUMNS))
    table.from_numpy(materials.material_table([material]))
    arrays = [runtime.ndarray(ti.f64, len(density)) for _ in range(4)]
    arrays[0].from_numpy(np.asarray(density, dtype=np.float64))
    arrays[1].from_numpy(np.asarray(energy, dtype=np.float64))
    _evaluate(table, *arrays)
    return arrays[2].to_numpy(), arrays[3].to_numpy()


def aluminium():
    return Material(name="al", bulk_modulus=ALUMINIUM["tillotson_A"], eos="tillotson",
                    **ALUMINIUM)


# states covering every branch: compressed, cold expanded, blended, hot expanded
RHO = np.array([3500.0, 2900.0, 2700.0, 2600.0, 2400.0, 2400.0, 2400.0, 2000.0, 1200.0, 2650.0])
ENERGY = np.array([2.0e6, 1.0e5, 1.0e6, 1.0e6, 2.0e6, 8.0e6, 2.0e7, 1.0e7, 3.0e7, 1.35e7])


def test_tillotson_pressure_matches_the_formulas_in_every_branch():
    p, _ = evaluate(aluminium(), RHO, ENERGY)
    assert np.allclose(p, tillotson_reference(RHO, ENERGY, ALUMINIUM), rtol=1e-12, atol=1e-3)


def test_tillotson_sound_speed_is_the_thermodynamic_derivative():
    """c^2 = dp/drho|_e + (p/rho^2) dp/de|_rho, by central differences of the reference p."""
    rho = RHO[RHO != 2700.0]  # away from the kink at rho0, where the branches meet
    e = ENERGY[RHO != 2700.0]
    p, c2 = evaluate(aluminium(), rho, e)
    d_rho, d_e = rho * 1e-6, np.maximum(e, 1e5) * 1e-6
    dp_drho = (tillotson_reference(rho + d_rho, e, ALUMINIUM)
               - tillotson_reference(rho - d_rho, e, ALUMINIUM)) / (2 * d_rho)
    dp_de = (tillotson_reference(rho, e + d_e, ALUMINIUM)
             - tillotson_reference(rho, e - d_e, ALUMINIUM)) / (2 * d_e)
    expected = dp_drho + p / rho ** 2 * dp_de
    floor = (0.01 ** 2) * ALUMINIUM["tillotson_A"] / ALUMINIUM["density"]
    assert np.allclose(c2, np.maximum(expected, floor), rtol=1e-5)


def test_tillotson_is_continuous_across_rho0_and_the_vaporisation_energies():
    """p_c = p_e at rho = rho0, and the blend meets p_c at E_iv and p_e at E_cv."""
    eps = 1e-9
    for e in (1.0e6, 5.0e6, 2.0e7):
        p, _ = evaluate(aluminium(), np.array([2700.0 * (1 - eps), 2700.0 * (1 + eps)]),
                        np.array([e, e]))
        assert p[0] == pytest.approx(p[1], rel=1e-6, abs=1e3)
    for e in (3.0e6, 13.9e6):
        p, _ = evaluate(aluminium(), np.array([2400.0, 2400.0]), np.array([e * (1 - eps), e * (1 + eps)]))
        assert p[0] == pytest.approx(p[1], rel=1e-6)


def test_tillotson_reference_state_and_small_compression():
    """At rho0, e = 0: p = 0 and c^2 = A/rho0; for small mu, p = A mu + O(mu^2) at e = 0."""
    p, c2 = evaluate(aluminium(), np.array([2700.0, 2700.0 * 1.001]), np.array([0.0, 0.0]))
    assert p[0] == 0.0
    assert c2[0] == pytest.approx(ALUMINIUM["tillotson_A"] / 2700.0, rel=1e-12)
    assert p[1] == pytest.approx(ALUMINIUM["tillotson_A"] * 1e-3 + ALUMINIUM["tillotson_B"] * 1e-6,
                                 rel=1e-12)


def test_murnaghan_against_the_formulas():
    """Murnaghan p = (K/n)((rho/rho0)^n - 1), c^2 = (K/rho0)(rho/rho0)^(n-1) (theory.md §3.2),
    in tension, at rho0 and in compression."""
    murnaghan = Material(name="m", density=7850.0, bulk_modulus=160e9, murnaghan_n=5.3)
    rho = np.array([7000.0, 7850.0, 9000.0])
    p, c2 = evaluate(murnaghan, rho, np.zeros(3))
    assert np.allclose(p, 160e9 / 5.3 * ((rho / 7850.0) ** 5.3 - 1), rtol=1e-12)
    assert np.allclose(c2, 160e9 / 7850.0 * (rho / 7850.0) ** 4.3, rtol=1e-12)


# the seed's steels (physics.md §1): rho0 7850 kg/m3, c0 = 3.8 km/s, S1 = 1.58, gamma0 = 1.7
MG_RHO0, MG_C0, MG_S1, MG_GAMMA0 = 7850.0, 3800.0, 1.58, 1.7


def mie_gruneisen():
    return Material(name="g", density=MG_RHO0, bulk_modulus=1.0, eos="mie-gruneisen",
                    gruneisen_c0=MG_C0, gruneisen_s1=MG_S1, gruneisen_gamma0=MG_GAMMA0)


def mie_gruneisen_revision_2(rho, e):
    """physics.md revision 2 §1, eta = rho/rho0 - 1: eta > 0:
    p = rho0 c0^2 eta [1 + (1 - gamma0/2) eta] / [1 - (S1 - 1) eta]^2 + gamma0 rho0 e;
    eta <= 0: p = rho0 c0^2 eta + gamma0 rho0 e."""
    eta = rho / MG_RHO0 - 1.0
    compressed = MG_RHO0 * MG_C0 ** 2 * eta * (1.0 + (1.0 - MG_GAMMA0 / 2.0) * eta) \
        / (1.0 - (MG_S1 - 1.0) * eta) ** 2
    return np.where(eta > 0, compressed, MG_RHO0 * MG_C0 ** 2 * eta) + MG_GAMMA0 * MG_RHO0 * e


MG_COMPRESSED_RHO = np.array([7900.0, 8500.0, 9500.0, 10500.0])   # eta from 0.006 to 0.34
MG_COMPRESSED_E = np.array([0.0, 1.0e5, 3.0e5, 6.0e5])


def test_mie_gruneisen_tension_branch_against_the_formula():
    """eta <= 0: p = rho0 c0^2 eta + gamma0 rho0 e and c^2 = dp/drho|_e + (p/rho^2) dp/de|_rho
    = c0^2 + p gamma0 rho0 / rho^2 (the same in revisions 1 and 2 of physics.md §1)."""
    rho = np.array([7000.0, 7500.0, 7800.0, MG_RHO0])
    e = np.array([1.0e5, 0.0, 2.0e5, 3.0e4])
    p, c2 = evaluate(mie_gruneisen(), rho, e)
    expected = MG_RHO0 * MG_C0 ** 2 * (rho / MG_RHO0 - 1.0) + MG_GAMMA0 * MG_RHO0 * e
    assert np.allclose(p, expected, rtol=1e-12)
    assert p[3] == pytest.approx(MG_GAMMA0 * MG_RHO0 * 3.0e4, rel=1e-12)   # eta = 0
    assert np.allclose(c2, MG_C0 ** 2 + expected * MG_GAMMA0 * MG_RHO0 / rho ** 2, rtol=1e-12)


def test_mie_gruneisen_compression_branch_is_that_of_revision_2():
    """eta > 0: p = rho0 c0^2 eta [1 + (1 - gamma0/2) eta] / [1 - (S1-1) eta]^2 + gamma0 rho0 e
    (physics.md revision 2 §1; revision 1's numerator (1 + eta) counted the Hugoniot energy
    twice)."""
    p, _ = evaluate(mie_gruneisen(), MG_COMPRESSED_RHO, MG_COMPRESSED_E)
    assert np.allclose(p, mie_gruneisen_revision_2(MG_COMPRESSED_RHO, MG_COMPRESSED_E),
                       rtol=1e-12)


def test_mie_gruneisen_on_its_hugoniot_gives_the_hugoniot_pressure():
    """Rankine-Hugoniot with the linear fit U_s = c0 + S1 u_p (the meaning of c0, S1): behind a
    shock of particle speed u_p, rho = rho0 U_s/(U_s - u_p), e = u_p^2/2, p = rho0 U_s u_p. The
    EOS referenced to that Hugoniot (physics.md revision 2 §1) must return p there."""
    particle_speed = np.array([50.0, 300.0, 600.0, 1200.0])    # up to the seed's 1.2 km/s impact
    shock_speed = MG_C0 + MG_S1 * particle_speed
    rho = MG_RHO0 * shock_speed / (shock_speed - particle_speed)
    p, _ = evaluate(mie_gruneisen(), rho, particle_speed ** 2 / 2.0)
    assert np.allclose(p, MG_RHO0 * shock_speed * particle_speed, rtol=1e-10)


def test_mie_gruneisen_weak_compression_is_linear_acoustics():
    """For eta -> 0+ both revisions of physics.md §1 reduce to p = rho0 c0^2 eta (1 + O(eta))
    + gamma0 rho0 e: their first-order coefficients, 2 S1 - 1 and 2 S1 - 1 - gamma0/2, are
    below 3, so |p / (rho0 c0^2 eta) - 1| < 3 eta at e = 0, and e adds gamma0 rho0 e."""
    eta = np.array([1e-5, 1e-4, 1e-3])
    rho = MG_RHO0 * (1.0 + eta)
    p, _ = evaluate(mie_gruneisen(), rho, np.zeros(3))
    assert np.all(np.abs(p / (MG_RHO0 * MG_C0 ** 2 * eta) - 1.0) < 3.0 * eta)
    hot, _ = evaluate(mie_gruneisen(), rho, np.full(3, 2.0e5))
    assert np.allclose(hot - p, MG_GAMMA0 * MG_RHO0 * 2.0e5, rtol=1e-9)


def test_mie_gruneisen_sound_speed_is_the_thermodynamic_derivative_of_its_pressure():
    """c^2 = dp/drho|_e + (p/rho^2) dp/de|_rho, by central differences of the solver's own
    pressure, in compression and tension (whichever revision of the pressure is implemented,
    its sound speed must be its derivative)."""
    rho = np.concatenate([MG_COMPRESSED_RHO, [7000.0, 7600.0]])
    e = np.concatenate([MG_COMPRESSED_E, [1.0e5, 0.0]])
    d_rho, d_e = rho * 1e-6, 1.0e5 * 1e-3
    p, c2 = evaluate(mie_gruneisen(), rho, e)
    p_up, _ = evaluate(mie_gruneisen(), rho + d_rho, e)
    p_down, _ = evaluate(mie_gruneisen(), rho - d_rho, e)
    p_hot, _ = evaluate(mie_gruneisen(), rho, e + d_e)
    p_cold, _ = evaluate(mie_gruneisen(), rho, e - d_e)
    expected = (p_up - p_down) / (2 * d_rho) + p / rho ** 2 * (p_hot - p_cold) / (2 * d_e)
    assert np.allclose(c2, expected, rtol=1e-6)


def _tillotson_state_in(branch, rho, e):
    """Which branch of Tillotson (1962) / Melosh (1989) a state (rho, e) belongs to."""
    rho0, e_iv, e_cv = ALUMINIUM["density"], ALUMINIUM["tillotson_Eiv"], ALUMINIUM["tillotson_Ecv"]
    if rho >= rho0 or e <= e_iv:
        return branch == "compressed or cold"
    return branch == ("expanded and hot" if e >= e_cv else "intermediate")


@pytest.mark.parametrize("branch, rho, e", [
    ("compressed or cold", 3500.0, 2.0e6), ("compressed or cold", 3000.0, 2.0e7),
    ("compressed or cold", 2300.0, 1.0e6), ("intermediate", 2300.0, 8.0e6),
    ("expanded and hot", 2300.0, 2.0e7), ("expanded and hot", 1000.0, 5.0e7)])
def test_tillotson_each_branch_by_hand(branch, rho, e):
    """One state per branch, p written out for that branch alone (aluminium, Melosh 1989):
    p_c = (a + b/w) rho e + A mu + B mu^2, w = 1 + e/(E0 eta^2); p_e = a rho e
    + [b rho e / w + A mu exp(-beta z)] exp(-alpha z^2), z = rho0/rho - 1; in between
    p = [(e - E_iv) p_e + (E_cv - e) p_c] / (E_cv - E_iv)."""
    assert _tillotson_state_in(branch, rho, e)
    eta = rho / 2700.0
    mu, z, w = eta - 1.0, 1.0 / eta - 1.0, 1.0 + e / (5.0e6 * eta ** 2)
    p_c = (0.5 + 1.63 / w) * rho * e + 75.2e9 * mu + 65.0e9 * mu ** 2
    p_e = 0.5 * rho * e + (1.63 * rho * e / w + 75.2e9 * mu * np.exp(-5.0 * z)) * np.exp(-5.0 * z * z)
    expected = {"compressed or cold": p_c, "expanded and hot": p_e,
                "intermediate": ((e - 3.0e6) * p_e + (13.9e6 - e) * p_c) / (13.9e6 - 3.0e6)}[branch]
    p, _ = evaluate(aluminium(), np.array([rho]), np.array([e]))
    assert p[0] == pytest.approx(expected, rel=1e-12)
