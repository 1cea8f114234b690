"""Material model (theory.md §3): equations of state, strength, radial return, failure.

The host packs every `description.Material` into one row of a float table (`material_table`);
Taichi functions read constants by the column indices below. All functions are pure: they take
the particle's state and return the updated quantities.
"""

import itertools
import math

import numpy as np
import taichi as ti

from taichi_sph.scene import defaults
from taichi_sph.scene.description import EOS_MODELS, JC_RATE_FORMS, STRENGTH_MODELS

# Columns of the material table, in order (one line per column; N_COLUMNS follows)
_column = itertools.count()
RHO0 = next(_column)                      # reference density rho0 [kg/m3]
BULK = next(_column)                      # bulk modulus K [Pa] (Murnaghan)
MURNAGHAN_N = next(_column)               # Murnaghan exponent n
GR_C0 = next(_column)                     # Mie-Grueneisen bulk sound speed c0 [m/s]
GR_S1 = next(_column)                     # Mie-Grueneisen Hugoniot slope s1
GR_GAMMA0 = next(_column)                 # Grueneisen gamma0
SHEAR = next(_column)                     # shear modulus mu [Pa]
EOS = next(_column)                       # EOS_* code
STRENGTH = next(_column)                  # STRENGTH_* code
YIELD = next(_column)                     # von Mises yield stress Y [Pa]
JC_A = next(_column)                      # Johnson-Cook A [Pa]
JC_B = next(_column)                      # Johnson-Cook B [Pa]
JC_N = next(_column)                      # Johnson-Cook n
JC_C = next(_column)                      # Johnson-Cook C
JC_M = next(_column)                      # Johnson-Cook m
JC_RATE0 = next(_column)                  # reference strain rate eps_rate0 [1/s]
JC_RATE_FORM = next(_column)              # RATE_FORM_*: the rate term's form (JC_RATE_FORMS)
T_ROOM = next(_column)                    # room temperature [K]
T_MELT = next(_column)                    # melt temperature [K]
CV = next(_column)                        # specific heat c_v [J/kg/K]
TAYLOR_QUINNEY = next(_column)            # Taylor-Quinney chi: share of plastic work that heats
FAIL_STRAIN = next(_column)               # failure strain, Johnson-Cook D1
SPALL = next(_column)                     # spall pressure [Pa]
TL_SMALL_A = next(_column)                # Tillotson a
TL_SMALL_B = next(_column)                # Tillotson b
TL_A = next(_column)                      # Tillotson A [Pa]
TL_B = next(_column)                      # Tillotson B [Pa]
TL_E0 = next(_column)                     # Tillotson E0 [J/kg]
TL_EIV = next(_column)                    # Tillotson E_iv [J/kg]
TL_ECV = next(_column)                    # Tillotson E_cv [J/kg]
TL_ALPHA = next(_column)                  # Tillotson alpha
TL_BETA = next(_column)                   # Tillotson beta
FAIL_D2 = next(_column)                   # Johnson-Cook D2
FAIL_D3 = next(_column)                   # Johnson-Cook D3
FAIL_D4 = next(_column)                   # Johnson-Cook D4
FAIL_D5 = next(_column)                   # Johnson-Cook D5
FAIL_STRAIN_MIN = next(_column)           # floor of the failure strain
FAIL_TRIAXIALITY_CUTOFF = next(_column)   # triaxiality below which no damage grows
FAIL_LENGTH = next(_column)               # failure length l [m] of the nonlocal average
FAIL_DAMAGE = next(_column)               # critical damage D_c: failure at damage >= D_c
FIXED = next(_column)                     # 1: a row of particles held at rest (model.fixed_rows)
N_COLUMNS = next(_column)

EOS_MURNAGHAN, EOS_MIE_GRUNEISEN, EOS_TILLOTSON = 0, 1, 2
STRENGTH_NONE, STRENGTH_VON_MISES, STRENGTH_JOHNSON_COOK = 0, 1, 2
RATE_FORM_LOG, RATE_FORM_POWER = JC_RATE_FORMS.index("log"), JC_RATE_FORMS.index("power")
TILLOTSON_SOUND_FLOOR = defaults.MATERIAL["tillotson_sound_floor"]
HUGE = 1.0e30  # stands in for "infinite" (no yield, no failure) so that f32 never sees inf


def _finite(value: float) -> float:
    return HUGE if not math.isfinite(value) else float(value)


def material_table(materials, fixed=None) -> np.ndarray:
    """Pack a list of `description.Material` into an (n_materials, N_COLUMNS) float64 table;
    `fixed` (a bool per row, default none) marks the rows of particles held at rest."""
    table = np.zeros((len(materials), N_COLUMNS), dtype=np.float64)
    table[:, FIXED] = np.asarray(fixed if fixed is not None else [False] * len(materials), float)
    for row, m in enumerate(materials):
        table[row, RHO0] = m.density
        table[row, BULK] = m.bulk_modulus
        table[row, MURNAGHAN_N] = m.murnaghan_n
        table[row, GR_C0] = m.gruneisen_c0
        table[row, GR_S1] = m.gruneisen_s1
        table[row, GR_GAMMA0] = m.gruneisen_gamma0
        table[row, SHEAR] = m.shear_modulus
        table[row, EOS] = EOS_MODELS.index(m.eos)
        table[row, STRENGTH] = STRENGTH_MODELS.index(m.strength)
        table[row, YIELD] = _finite(m.yield_stress)
        table[row, JC_A] = m.jc_a
        table[row, JC_B] = m.jc_b
        table[row, JC_N] = m.jc_n
        table[row, JC_C] = m.jc_c
        table[row, JC_M] = m.jc_m
        table[row, JC_RATE0] = m.jc_strain_rate_ref
        table[row, JC_RATE_FORM] = JC_RATE_FORMS.index(m.jc_rate_form)
        table[row, T_ROOM] = m.room_temperature
        table[row, T_MELT] = _finite(m.melt_temperature)
        table[row, CV] = _finite(m.specific_heat)
        table[row, TAYLOR_QUINNEY] = m.taylor_quinney
        table[row, FAIL_STRAIN] = _finite(m.failure_strain)
        table[row, SPALL] = _finite(m.spall_pressure)
        table[row, TL_SMALL_A] = m.tillotson_a
        table[row, TL_SMALL_B] = m.tillotson_b
        table[row, TL_A] = m.tillotson_A
        table[row, TL_B] = m.tillotson_B
        table[row, TL_E0] = m.tillotson_E0 if m.tillotson_E0 > 0 else 1.0
        table[row, TL_EIV] = m.tillotson_Eiv
        table[row, TL_ECV] = m.tillotson_Ecv
        table[row, TL_ALPHA] = m.tillotson_alpha
        table[row, TL_BETA] = m.tillotson_beta
        table[row, FAIL_D2:FAIL_D5 + 1] = (m.failure_d2, m.failure_d3, m.failure_d4, m.failure_d5)
        table[row, FAIL_STRAIN_MIN] = m.failure_strain_min
        cutoff = m.failure_triaxiality_cutoff
        table[row, FAIL_TRIAXIALITY_CUTOFF] = -HUGE if cutoff == -math.inf else _finite(cutoff)
        table[row, FAIL_LENGTH] = m.failure_length
        table[row, FAIL_DAMAGE] = m.critical_damage
    return table


@ti.func
def equation_of_state(table: ti.template(), m, density, internal_energy):
    """Pressure p and squared bulk sound speed c^2 from (rho, e).

    Murnaghan: p = (K/n)((rho/rho0)^n - 1), c^2 = (K/rho0)(rho/rho0)^(n-1).
    Mie-Grueneisen (theory.md §3.2), eta = rho/rho0 - 1:
      eta > 0: p = rho0 c0^2 eta [1 + (1 - gamma0/2) eta] / [1 - (S1-1) eta]^2 + gamma0 rho0 e
               (revision 2: p_H + gamma0 rho0 (e - e_H), the Hugoniot energy counted once)
      eta <= 0: p = rho0 c0^2 eta + gamma0 rho0 e
      c^2 = dp/drho|_e + (p/rho^2) dp/de|_rho, with dp/de = gamma0 rho0 and, for eta > 0,
      dp/drho|_e = c0^2 {[1 + 2 a eta] D + 2 (S1-1) eta (1 + a eta)} / D^3,
      a = 1 - gamma0/2, D = 1 - (S1-1) eta.
    """
    rho0 = table[m, RHO0]
    p = 0.0
    c2 = 0.0
    if table[m, EOS] == EOS_MURNAGHAN:
        n = table[m, MURNAGHAN_N]
        ratio = density / rho0
        k = table[m, BULK]
        p = k / n * (ti.pow(ratio, n) - 1.0)
        c2 = k / rho0 * ti.pow(ratio, n - 1.0)
    elif table[m, EOS] == EOS_TILLOTSON:
        p, c2 = tillotson(table, m, density, internal_energy)
    else:
        c0 = table[m, GR_C0]
        s1 = table[m, GR_S1]
        gamma0 = table[m, GR_GAMMA0]
        eta = density / rho0 - 1.0
        dpdrho = 0.0
        if eta > 0.0:
            denominator = 1.0 - (s1 - 1.0) * eta
            denominator = ti.max(denominator, 1.0e-3)  # beyond the Hugoniot's asymptote
            a = 1.0 - 0.5 * gamma0
            p = rho0 * c0 * c0 * eta * (1.0 + a * eta) / (denominator * denominator)
            dpdrho = c0 * c0 * ((1.0 + 2.0 * a * eta) * denominator
                                + 2.0 * (s1 - 1.0) * eta * (1.0 + a * eta)) / (denominator ** 3)
        else:
            p = rho0 * c0 * c0 * eta
            dpdrho = c0 * c0
        p += gamma0 * rho0 * internal_energy
        c2 = dpdrho + p * gamma0 * rho0 / (density * density)
    c2 = ti.max(c2, 1.0e-4 * table[m, BULK] / rho0)  # keep a sound speed in deep tension
    return p, c2


@ti.func
def _tillotson_compressed(a, b, big_a, big_b, e0, rho0, density, e):
    """p_c of the compressed (and cold expanded) states and its partial derivatives:
    p_c = (a + b/w) rho e + A mu + B mu^2, w = 1 + e/(e0 eta^2), eta = rho/rho0, mu = eta - 1.
    Returns (p, dp/drho at e, dp/de at rho)."""
    eta = density / rho0
    mu = eta - 1.0
    w = 1.0 + e / (e0 * eta * eta)
    p = (a + b / w) * density * e + big_a * mu + big_b * mu * mu
    dp_drho = (a + b / w) * e + 2.0 * b * e * e / (w * w * e0 * eta * eta) \
        + (big_a + 2.0 * big_b * mu) / rho0
    dp_de = density * (a + b / (w * w))
    return p, dp_drho, dp_de


@ti.func
def _tillotson_expanded(a, b, big_a, e0, alpha, beta, rho0, density, e):
    """p_e of the hot expanded states and its partial derivatives, z = rho0/rho - 1:
    p_e = a rho e + [b rho e / w + A mu exp(-beta z)] exp(-alpha z^2)."""
    eta = density / rho0
    mu = eta - 1.0
    z = 1.0 / eta - 1.0
    w = 1.0 + e / (e0 * eta * eta)
    decay = ti.exp(-alpha * z * z)
    cold = big_a * mu * ti.exp(-beta * z)
    bracket = b * density * e / w + cold
    p = a * density * e + bracket * decay
    dz_drho = -rho0 / (density * density)
    dbracket_drho = b * e / w + 2.0 * b * e * e / (w * w * e0 * eta * eta) \
        + big_a / rho0 * ti.exp(-beta * z) - beta * cold * dz_drho
    dp_drho = a * e + decay * dbracket_drho - 2.0 * alpha * z * dz_drho * bracket * decay
    dp_de = a * density + decay * density * b / (w * w)
    return p, dp_drho, dp_de


@ti.func
def tillotson(table: ti.template(), m, density, internal_energy):
    """Tillotson (1962) EOS, in the form used by Melosh (1989, appendix II) and Benz & Asphaug (1999):
    compressed (rho >= rho0) or cold (e <= E_iv): p_c; expanded and hot (rho < rho0,
    e >= E_cv): p_e; in between, p = [(e - E_iv) p_e + (E_cv - e) p_c] / (E_cv - E_iv).
    c^2 = dp/drho|_e + (p/rho^2) dp/de|_rho, the derivative of the blend included, floored at
    (tillotson_sound_floor sqrt(A/rho0))^2. Returns (p, c^2)."""
    rho0 = table[m, RHO0]
    a = table[m, TL_SMALL_A]
    b = table[m, TL_SMALL_B]
    big_a = table[m, TL_A]
    big_b = table[m, TL_B]
    e0 = table[m, TL_E0]
    e_iv = table[m, TL_EIV]
    e_cv = table[m, TL_ECV]
    e = internal_energy
    p, dp_drho, dp_de = _tillotson_compressed(a, b, big_a, big_b, e0, rho0, density, e)
    if density < rho0 and e > e_iv:
        p_e, dpe_drho, dpe_de = _tillotson_expanded(a, b, big_a, e0, table[m, TL_ALPHA],
                                                    table[m, TL_BETA], rho0, density, e)
        if e >= e_cv:
            p, dp_drho, dp_de = p_e, dpe_drho, dpe_de
        else:
            weight = (e - e_iv) / (e_cv - e_iv)
            blend_de = (p_e - p) / (e_cv - e_iv)
            p, dp_drho, dp_de = (weight * p_e + (1.0 - weight) * p,
                                 weight * dpe_drho + (1.0 - weight) * dp_drho,
                                 weight * dpe_de + (1.0 - weight) * dp_de + blend_de)
    c2 = dp_drho + p / (density * density) * dp_de
    floor = TILLOTSON_SOUND_FLOOR * TILLOTSON_SOUND_FLOOR * big_a / rho0
    return p, ti.max(c2, floor)


@ti.func
def longitudinal_sound_speed(sound_speed, shear_modulus, density):
    """C_l = sqrt(c^2 + 4 mu / (3 rho)), c the bulk sound speed (theory.md §3.3). Its host
    twin at the reference state: description.Material.longitudinal_sound_speed."""
    return ti.sqrt(sound_speed * sound_speed + 4.0 * shear_modulus / (3.0 * density))


@ti.func
def temperature(table: ti.template(), m, thermal_energy):
    """T = T_room + e_T / c_v (theory.md §3.6), e_T the thermal energy [J/kg] (state.LAYOUT
    `thermal_energy`): e under <solver temperature="internal-energy"> (revision 2); under
    "plastic-work" (revision 3) c_v (T0 - T_room) + chi w_p, T0 the body's initial temperature."""
    return table[m, T_ROOM] + thermal_energy / table[m, CV]


def temperature_np(table_np, m, thermal_energy):
    """temperature() on the host: NumPy arrays of material rows and thermal energies."""
    return table_np[m, T_ROOM] + thermal_energy / table_np[m, CV]


def energy_at_temperature(material, temperature: float) -> float:
    """The inverse of temperature(): e_T = c_v (T - T_room) of a description.Material."""
    return material.specific_heat * (temperature - material.room_temperature)


@ti.func
def log_rate_ratio(table: ti.template(), m, strain_rate):
    """ln eps_rate* of Johnson-Cook, eps_rate* = eps_rate / eps_rate0 clamped >= 1
    (theory.md §3.4; shared by the strength and the damage model, §4)."""
    return ti.log(ti.max(strain_rate / table[m, JC_RATE0], 1.0))


@ti.func
def rate_factor(table: ti.template(), m, strain_rate, exponent):
    """The strain-rate factor of Johnson-Cook strength (exponent C) and damage (D4) in the
    material's form (theory.md §3.4): "log", 1 + exponent ln eps_rate*, eps_rate* >= 1 (Johnson
    & Cook 1983, 1985); "power", (1 + eps_rate/eps_rate0)^exponent (Borvik et al. 2001, eq. 1
    and 5; docs/materials.md)."""
    factor = 1.0 + exponent * log_rate_ratio(table, m, strain_rate)
    if table[m, JC_RATE_FORM] == RATE_FORM_POWER:
        factor = ti.pow(1.0 + ti.max(strain_rate, 0.0) / table[m, JC_RATE0], exponent)
    return factor


@ti.func
def homologous_temperature(table: ti.template(), m, thermal_energy):
    """T* = (T - T_room) / (T_melt - T_room), clamped to [0, 1], T = temperature(e_T) (theory.md
    §3.6; shared by the strength and the damage model, §4)."""
    t_room = table[m, T_ROOM]
    homologous = (temperature(table, m, thermal_energy) - t_room) / (table[m, T_MELT] - t_room)
    return ti.min(ti.max(homologous, 0.0), 1.0)


@ti.func
def yield_stress(table: ti.template(), m, plastic_strain, strain_rate, thermal_energy):
    """Von Mises yield stress Y: constant, or Johnson-Cook
    Y = (A + B eps_p^n)(1 + C ln eps_rate*)(1 - T*^m), eps_rate* >= 1 (or the rate term
    (1 + eps_rate*)^C of the "power" form: rate_factor), T from the thermal energy e_T
    (temperature(); theory.md §3.6)."""
    y = table[m, YIELD]
    if table[m, STRENGTH] == STRENGTH_JOHNSON_COOK:
        hardening = table[m, JC_A] + table[m, JC_B] * ti.pow(ti.max(plastic_strain, 0.0), table[m, JC_N])
        rate = rate_factor(table, m, strain_rate, table[m, JC_C])
        thermal = 1.0 - ti.pow(homologous_temperature(table, m, thermal_energy), table[m, JC_M])
        y = hardening * rate * thermal
    return y


@ti.func
def double_contraction(s):
    """S:S of a symmetric tensor stored as (xx, yy, zz, xy, yz, xz)."""
    return s[0] * s[0] + s[1] * s[1] + s[2] * s[2] + 2.0 * (s[3] * s[3] + s[4] * s[4] + s[5] * s[5])


@ti.func
def triaxiality(pressure, deviatoric_stress):
    """sigma* = -p / sigma_eq, sigma_eq = sqrt(3/2 S:S); 0 where sigma_eq = 0 (theory.md §4)."""
    equivalent = ti.sqrt(1.5 * double_contraction(deviatoric_stress))
    result = 0.0
    if equivalent > 0.0:
        result = -pressure / equivalent
    return result


@ti.func
def accumulates_damage(table: ti.template(), m, pressure, deviatoric_stress):
    """Whether a positive plastic increment adds damage in this stress state: failure enabled
    (D1 finite) and sigma* at or above the cut-off (damage_increment; damage.py skips the
    nonlocal average where it does not)."""
    return table[m, FAIL_STRAIN] < HUGE and \
        triaxiality(pressure, deviatoric_stress) >= table[m, FAIL_TRIAXIALITY_CUTOFF]


@ti.func
def fracture_strain(table: ti.template(), m, pressure, deviatoric_stress, strain_rate,
                    thermal_energy):
    """Johnson & Cook (1985) fracture strain and the triaxiality (theory.md §4):
    eps_f = max(eps_f,min, [D1 + D2 exp(D3 sigma*)] [1 + D4 ln eps_rate*] [1 + D5 T*]),
    the rate term (1 + eps_rate*)^D4 in the "power" form (rate_factor),
    sigma* = -p / sigma_eq, sigma_eq = sqrt(3/2 S:S) (sigma* = 0 where sigma_eq = 0).
    The exponent D3 sigma* is capped at 60 (exp stays finite in f32; eps_f is then huge anyway).
    T* from the thermal energy e_T (temperature()). Returns (eps_f, sigma*)."""
    stress_triaxiality = triaxiality(pressure, deviatoric_stress)
    stress_state = table[m, FAIL_STRAIN] + table[m, FAIL_D2] * ti.exp(
        ti.min(table[m, FAIL_D3] * stress_triaxiality, 60.0))
    rate = rate_factor(table, m, strain_rate, table[m, FAIL_D4])
    thermal = 1.0 + table[m, FAIL_D5] * homologous_temperature(table, m, thermal_energy)
    return ti.max(table[m, FAIL_STRAIN_MIN], stress_state * rate * thermal), stress_triaxiality


@ti.func
def damage_increment(table: ti.template(), m, pressure, deviatoric_stress, plastic_increment,
                     strain_rate, thermal_energy):
    """Delta D = Delta eps_p / eps_f (theory.md §4; Johnson & Cook 1985, LS-DYNA *MAT_015),
    0 below the triaxiality cut-off (sigma* < sigma*_c, Bao & Wierzbicki 2005) and 0 when
    failure_strain (D1) is inf (failure disabled). `plastic_increment` is the particle's own
    Delta eps_p (local rule, failure_length = 0) or its nonlocal average (damage.py)."""
    increment = 0.0
    if plastic_increment > 0.0 and accumulates_damage(table, m, pressure, deviatoric_stress):
        eps_f, _ = fracture_strain(table, m, pressure, deviatoric_stress, strain_rate,
                                   thermal_energy)
        increment = plastic_increment / eps_f
    return increment


@ti.func
def failure_check(table: ti.template(), m, pressure, deviatoric_stress, damage, failed):
    """A particle fails for good at D >= D_c (1 unless critical_damage says; theory.md §4.4) or
    p < -p_spall; a failed particle
    carries no deviatoric stress and no tension (S = 0, p >= 0).
    Returns (pressure, deviatoric stress, failed)."""
    p = pressure
    s = deviatoric_stress
    is_failed = failed
    if is_failed == 0:
        if damage >= table[m, FAIL_DAMAGE] or p < -table[m, SPALL]:
            is_failed = 1
    if is_failed != 0:
        s = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        p = ti.max(p, 0.0)
    return p, s, is_failed


@ti.func
def constitutive_update(table: ti.template(), m, density, internal_energy, thermal_energy,
                        deviatoric_stress, plastic_strain, plastic_work, damage, failed,
                        strain_rate, accumulate: ti.template(), plastic_heating: ti.template()):
    """After a stress update (theory.md §8.3): EOS -> pressure, radial return (Wilkins), damage,
    failure.

    Radial return: yield when S:S > 2k^2 with k = Y/sqrt(3); S <- S sqrt(2k^2/S:S);
    d eps_p = (sqrt(3/2 S_trial:S_trial) - Y) / (3 mu) and the specific plastic work
    w_p += Y d eps_p / rho [J/kg] (sigma_eq = Y returned; §9.2), accumulated when `accumulate`.
    Y and the damage's T* see the thermal energy e_T (temperature(), theory.md §3.6):
    with `plastic_heating` (temperature="plastic-work") the particle's own, += chi Y d eps_p / rho
    (dT = chi sigma_eq d eps_p / (rho c_v)); without ("internal-energy", revision 2) e_T = e.
    Damage (theory.md §4): a material with failure_length 0 accumulates D += d eps_p / eps_f
    here (the local rule); one with failure_length > 0 accumulates from the nonlocal average of
    d eps_p (damage.py), after this update; its failure check here sees spall only.
    Returns (pressure, sound speed, deviatoric stress, plastic strain, d eps_p, plastic work,
    thermal energy, damage, failed).
    """
    p, c2 = equation_of_state(table, m, density, internal_energy)
    s = deviatoric_stress
    eps_p = plastic_strain
    d_eps = 0.0
    d_work = 0.0
    heat = internal_energy
    if ti.static(plastic_heating):
        heat = thermal_energy
    d = damage
    if failed == 0 and table[m, STRENGTH] != STRENGTH_NONE:
        y = yield_stress(table, m, eps_p, strain_rate, heat)
        ss = double_contraction(s)
        two_k2 = 2.0 * y * y / 3.0
        if ss > two_k2:
            s = s * ti.sqrt(two_k2 / ss)
            if ti.static(accumulate):
                d_eps = (ti.sqrt(1.5 * ss) - y) / (3.0 * table[m, SHEAR])
                eps_p += d_eps
                d_work = y * d_eps / density
    if failed == 0 and table[m, FAIL_LENGTH] == 0.0:
        d += damage_increment(table, m, p, s, d_eps, strain_rate, heat)
    p, s, is_failed = failure_check(table, m, p, s, d, failed)
    if ti.static(plastic_heating):
        heat += table[m, TAYLOR_QUINNEY] * d_work
    return p, ti.sqrt(c2), s, eps_p, d_eps, plastic_work + d_work, heat, d, is_failed
