"""The material library: named presets for <material preset="...">. SI units.

Each preset holds the constants of two models (theory.md §3):
- model "seed" (default): Murnaghan EOS (bulk_modulus K, exponent n) + von Mises strength with
  constant yield_stress (= Johnson-Cook A for the metals), as in the seed thesis;
- model "johnson-cook": Mie-Grueneisen EOS (c0, S1, gamma0) + Johnson-Cook strength, as in the
  seed's LS-DYNA comparison.
Both models keep the failure strain (the seed's "destroyed" flag, theory.md §3: the particle
fails at plastic strain >= D1), the thermal constants (the Taylor-Quinney coefficient 0.9 of
theory.md §3 included) and the shear modulus. Every number and
its source is listed in docs/materials.md; the short notes below only name the source.

Conventions used throughout (see docs/materials.md):
- where a Hugoniot fit Us = c0 + S1 up is known and not distorted by a phase transition,
  K = rho0 c0^2 and Murnaghan n = 4 S1 - 1 (the usual link between K'0 and the Hugoniot slope);
- for iron and the low-carbon steels, whose Us-up fits span the alpha-epsilon transition, K
  comes from Young's modulus and Poisson's ratio and n = 4 * 1.58 - 1 = 5.3 (the seed's S1);
- damage (theory.md §4): failure_strain is D1 and failure_d2..failure_d5 are D2..D5 of
  Johnson & Cook (1985) (4340, OFHC copper, Armco iron, 2024-T351) or Lesuer et al. (2001)
  (6061-T6); the seed's steels and the polymers have D1 only (D2..D5 = 0, eps_f = D1);
- failure_length l = 1.6 mm for the steels (steel 20, 09G2S, 4340, Armco iron: theory.md §4,
  an assumption, not a fit); 0 (the local rule) for the other presets;
- the polymers' Johnson-Cook model is perfectly plastic (B = C = 0) with thermal softening up
  to the glass transition (amorphous) or melting (polyethylene) temperature.
"""
from __future__ import annotations

from taichi_sph.scene import defaults

MODELS = ("seed", "johnson-cook", "tillotson")
MODEL_SETTINGS = {
    "seed": {"eos": "murnaghan", "strength": "von-mises"},
    "johnson-cook": {"eos": "mie-gruneisen", "strength": "johnson-cook"},
    # hypervelocity: Tillotson EOS (its expanded and vapour branches) + Johnson-Cook strength
    "tillotson": {"eos": "tillotson", "strength": "johnson-cook"},
}

# Tillotson constants (a, b, A, B, E0, E_iv, E_cv, alpha, beta), SI units
_TILLOTSON_ALUMINIUM = (0.5, 1.63, 75.2e9, 65.0e9, 5.0e6, 3.0e6, 13.9e6, 5.0, 5.0)  # Melosh 1989
_TILLOTSON_IRON = (0.5, 1.5, 128.0e9, 105.0e9, 9.5e6, 2.4e6, 8.67e6, 5.0, 5.0)      # Melosh 1989
_TILLOTSON_BASALT = (0.5, 1.5, 26.7e9, 26.7e9, 487.0e6, 4.72e6, 18.2e6, 5.0, 5.0)   # Benz & Asphaug 1999
_TILLOTSON_KEYS = ("tillotson_a", "tillotson_b", "tillotson_A", "tillotson_B", "tillotson_E0",
                   "tillotson_Eiv", "tillotson_Ecv", "tillotson_alpha", "tillotson_beta")


def _with_tillotson(preset, constants):
    preset = dict(preset)
    preset.update(zip(_TILLOTSON_KEYS, constants))
    return preset

_GPA, _MPA = 1e9, 1e6
_STEEL_FAILURE_LENGTH = 1.6e-3  # l [m] of every steel preset (theory.md §4)
_DAMAGE_KEYS = ("failure_strain", "failure_d2", "failure_d3", "failure_d4", "failure_d5")


def _with_damage(preset, constants, length=0.0):
    """Preset with Johnson-Cook (1985) damage constants (D1, D2, D3, D4, D5) and failure
    length l [m] (theory.md §4)."""
    preset = dict(preset)
    preset.update(zip(_DAMAGE_KEYS, constants))
    preset["failure_length"] = length
    return preset


def _steel_like(density, young, poisson, yield_a, jc, gruneisen, melt, heat, failure, n=5.3):
    """Preset of an iron-based metal: K and mu from E and nu, Murnaghan n = 4 S1 - 1."""
    shear = round(young / (2.0 * (1.0 + poisson)), -6)       # to 1 MPa
    bulk = round(young / (3.0 * (1.0 - 2.0 * poisson)), -6)
    return _preset(density, bulk, n, shear, yield_a, jc, gruneisen, melt, heat, failure)


def _hugoniot_based(density, gruneisen, shear, yield_a, jc, melt, heat, failure):
    """Preset whose K = rho0 c0^2 and n = 4 S1 - 1 come from its Hugoniot fit."""
    c0, s1, _ = gruneisen
    return _preset(density, round(density * c0 * c0, -6), round(4.0 * s1 - 1.0, 2), shear,
                   yield_a, jc, gruneisen, melt, heat, failure)


def _preset(density, bulk, n, shear, yield_stress, jc, gruneisen, melt, heat, failure):
    a, b, jc_n, c, m = jc
    c0, s1, gamma0 = gruneisen
    return {
        "density": density, "bulk_modulus": bulk, "murnaghan_n": n, "shear_modulus": shear,
        "yield_stress": yield_stress,
        "gruneisen_c0": c0, "gruneisen_s1": s1, "gruneisen_gamma0": gamma0,
        "jc_a": a, "jc_b": b, "jc_n": jc_n, "jc_c": c, "jc_m": m, "jc_strain_rate_ref": 1.0,
        "melt_temperature": melt, "room_temperature": 293.0, "specific_heat": heat,
        # chi of the adiabatic heating by plastic work (theory.md §3.6): 0.9 for every preset
        "taylor_quinney": defaults.MATERIAL["taylor_quinney"],
        "failure_strain": failure, "spall_pressure": float("inf"),
        "failure_d2": 0.0, "failure_d3": 0.0, "failure_d4": 0.0, "failure_d5": 0.0,
        "failure_length": 0.0,
    }


PRESETS = {
    # steel 20 (GOST 1050, ~AISI 1020): JC, D1, Tm, Grueneisen from the seed; E=210 GPa, nu=0.3
    "steel20": _with_damage(_with_tillotson(_steel_like(7850.0, 210 * _GPA, 0.3, 250 * _MPA,
                           (250 * _MPA, 635 * _MPA, 0.32, 0.06, 1.0), (3800.0, 1.58, 1.7),
                           1811.0, 452.0, 0.8), _TILLOTSON_IRON), (0.8,), _STEEL_FAILURE_LENGTH),
    # steel 09G2S (GOST 19281, low-alloy): JC, D1, Tm, Grueneisen from the seed
    "steel09g2s": _with_damage(_with_tillotson(_steel_like(7850.0, 210 * _GPA, 0.3, 325 * _MPA,
                              (325 * _MPA, 582 * _MPA, 0.36, 0.022, 1.0), (3800.0, 1.58, 1.7),
                              1780.0, 452.0, 0.7), _TILLOTSON_IRON), (0.7,), _STEEL_FAILURE_LENGTH),
    # Armco iron: JC 1983 strength, JC 1985 fracture (D1..D5), Hugoniot of iron (Meyers 1994)
    "armco_iron": _with_damage(_with_tillotson(_steel_like(7890.0, 211 * _GPA, 0.29, 175 * _MPA,
                              (175 * _MPA, 380 * _MPA, 0.32, 0.06, 0.55), (3574.0, 1.92, 1.69),
                              1811.0, 452.0, -2.20), _TILLOTSON_IRON),
                               (-2.20, 5.43, -0.47, 0.016, 0.63), _STEEL_FAILURE_LENGTH),
    # OFHC copper: JC 1983 / 1985; Hugoniot and shear modulus from Steinberg 1996
    "copper_ofhc": _with_damage(_hugoniot_based(8960.0, (3940.0, 1.489, 2.02), 47.7 * _GPA,
                                                90 * _MPA, (90 * _MPA, 292 * _MPA, 0.31, 0.025, 1.09),
                                                1356.0, 383.0, 0.54),
                                (0.54, 4.89, -3.03, 0.014, 1.12)),
    # 4340 steel: JC 1983 / 1985; Hugoniot and shear modulus from Steinberg 1996
    "steel4340": _with_damage(_with_tillotson(_hugoniot_based(
        7830.0, (4578.0, 1.33, 1.67), 77.0 * _GPA, 792 * _MPA,
        (792 * _MPA, 510 * _MPA, 0.26, 0.014, 1.03), 1793.0, 477.0, 0.05), _TILLOTSON_IRON),
        (0.05, 3.44, -2.12, 0.002, 0.61), _STEEL_FAILURE_LENGTH),
    # 6061-T6 aluminium: JC strength and fracture from Lesuer et al. 2001; Hugoniot, mu, rho0
    # from Steinberg 1996
    "al6061_t6": _with_damage(_with_tillotson(_hugoniot_based(
        2703.0, (5240.0, 1.40, 1.97), 27.6 * _GPA, 324 * _MPA,
        (324 * _MPA, 114 * _MPA, 0.42, 0.002, 1.34), 925.0, 896.0, -0.77), _TILLOTSON_ALUMINIUM),
        (-0.77, 1.45, -0.47, 0.0, 1.60)),
    # 2024-T351 aluminium: JC 1983 / 1985; Hugoniot and mu from Steinberg 1996 (2024)
    "al2024": _with_damage(_with_tillotson(_hugoniot_based(
        2770.0, (5328.0, 1.338, 2.0), 28.6 * _GPA, 265 * _MPA,
        (265 * _MPA, 426 * _MPA, 0.34, 0.015, 1.0), 775.0, 875.0, 0.13), _TILLOTSON_ALUMINIUM),
        (0.13, 0.13, -1.5, 0.011, 0.0)),
    # polycarbonate (Lexan): Hugoniot Carter & Marsh 1995; E=2.35 GPa, nu=0.37; yield 65 MPa
    "polycarbonate": _hugoniot_based(1193.0, (2330.0, 1.57, 0.61), 0.86 * _GPA, 65 * _MPA,
                                     (65 * _MPA, 0.0, 1.0, 0.0, 1.0), 423.0, 1200.0, 0.74),
    # PMMA: Hugoniot Carter & Marsh 1995; E=3.2 GPa, nu=0.35; yield 70 MPa; brittle
    "pmma": _hugoniot_based(1186.0, (2598.0, 1.516, 0.97), 1.19 * _GPA, 70 * _MPA,
                            (70 * _MPA, 0.0, 1.0, 0.0, 1.0), 378.0, 1470.0, 0.04),
    # high-density polyethylene: Hugoniot Carter & Marsh 1995; E=1.0 GPa, nu=0.42; yield 25 MPa
    "polyethylene": _hugoniot_based(954.0, (2901.0, 1.481, 1.64), 0.35 * _GPA, 25 * _MPA,
                                    (25 * _MPA, 0.0, 1.0, 0.0, 1.0), 403.0, 1900.0, 2.0),
    # Weldox 460E structural steel (the Borvik et al. 2002 perforation tests): E = 200 GPa,
    # nu = 0.33, modified Johnson-Cook strength (rate term (1 + rate/rate0)^C, rate0 = 5e-4 /s)
    # and fracture (D1..D5) of Borvik, Hopperstad, Berstad & Langseth 2001 (their Table 2);
    # Grueneisen: 4340 steel's (Steinberg 1996); docs/materials.md
    "weldox460e": dict(_with_damage(_steel_like(7850.0, 200 * _GPA, 0.33, 490 * _MPA,
                       (490 * _MPA, 807 * _MPA, 0.73, 0.0114, 0.94), (4578.0, 1.33, 1.67),
                       1800.0, 452.0, 0.0705, n=4.32), (0.0705, 1.732, -0.54, -0.015, 0.0),
                       _STEEL_FAILURE_LENGTH), jc_strain_rate_ref=5.0e-4, jc_rate_form="power"),
    # Arne tool steel hardened to HRC 53 (the Borvik et al. 2002 projectiles): bilinear
    # elastic-plastic, yield 1900 MPa, tangent modulus 15 GPa, E = 204 GPa, nu = 0.33 (Borvik
    # et al. 2002, Part II); as Johnson-Cook n = 1, B = E E_t / (E - E_t) = 16.2 GPa, no rate or
    # thermal softening; no failure (the projectiles did not fracture)
    "arne_hrc53": _steel_like(7850.0, 204 * _GPA, 0.33, 1900 * _MPA,
                              (1900 * _MPA, 16.2 * _GPA, 1.0, 0.0, 1.0), (4578.0, 1.33, 1.67),
                              float("inf"), 452.0, float("inf"), n=4.32),
    # basalt (hypervelocity targets and meteorites): Tillotson of Benz & Asphaug 1999, their
    # mu = 22.7 GPa and Y = 3.5 GPa; Johnson-Cook perfectly plastic at Y; K = A, n = 1 + 2B/A
    "basalt": _with_tillotson(
        _preset(2700.0, 26.7e9, 3.0, 22.7e9, 3.5e9, (3.5e9, 0.0, 1.0, 0.0, 1.0), (0.0, 0.0, 0.0),
                1500.0, 840.0, float("inf")), _TILLOTSON_BASALT),
}
# models a preset cannot give (no Hugoniot fit for basalt's Mie-Grueneisen here)
UNSUPPORTED = {"basalt": ("johnson-cook",)}


def supported_models(name: str) -> tuple:
    """The models preset `name` has constants for ("tillotson" only where it has them)."""
    preset = PRESETS[name]
    return tuple(m for m in MODELS if m not in UNSUPPORTED.get(name, ())
                 and (m != "tillotson" or "tillotson_A" in preset))


def preset_attributes(name: str, model: str = "seed") -> dict:
    """The Material fields (name excluded) of preset `name` under `model`.

    Raises KeyError for an unknown preset or model."""
    if model not in supported_models(name):
        raise KeyError(model)
    values = dict(PRESETS[name])
    values.update(MODEL_SETTINGS[model])
    return values
