"""Analytic solution of the elastic-plastic flyer-plate impact of validation/elastic_plastic_wave.

    python validation/elastic_plastic_wave/reference.py     # (re)writes reference.json beside it

The problem (case.py builds it): a flyer column moving at +v_impact hits a target column of the
same material at rest, face-on, both confined laterally by symmetry planes, so that every
particle is in uniaxial strain (a slice of an infinite plate impact). The material is
elastic-perfectly plastic: von Mises yield Y, shear modulus mu, and the linear EOS
p = K (rho/rho0 - 1) (Murnaghan with n = 1).

What the solver integrates, in uniaxial strain along z with stretch F = dz/dZ = rho0/rho
(theory.md §3): p = K (1/F - 1); the hypo-elastic law gives S_zz = (4/3) mu ln F while elastic
(the Jaumann rate reduces to d/dt, the rate of strain is d ln F/dt), and the radial return
holds |S_zz| = 2Y/3 once S:S = (3/2) S_zz^2 reaches 2Y^2/3. So, in compression (F <= 1),

    sigma_zz(F) = -K (1/F - 1) + (4/3) mu ln F      elastic,  F >= F_HEL = exp(-Y / (2 mu))
    sigma_zz(F) = -K (1/F - 1) - (2/3) Y            plastic,  F <  F_HEL

Both branches are convex in compression, so each compressive wave is a shock that obeys the
Lagrangian jump conditions (Z = reference coordinate, U = dZ/dt of the front):
rho0 U^2 = [sigma]/[F] and [u] = -U [F]. By symmetry the flyer-target interface moves at
v_impact/2 and the target behind the plastic wave is at rest relative to it; the impedance
match is therefore u_final = v_impact / 2 (the two identical impedances), and the state behind
the plastic shock follows from u_final - u_HEL = U_p (F_HEL - F_final) with U_p from the
Rayleigh line between the HEL state and the final state.

The same quantities in the small-strain (acoustic) approximation are written beside the exact
ones for comparison: sigma_HEL = Y (1 - nu)/(1 - 2 nu) = (K + 4 mu/3) Y / (2 mu),
C_l = sqrt((K + 4 mu/3)/rho0), u_HEL = sigma_HEL/(rho0 C_l), C_plastic = sqrt(K/rho0),
sigma_final = sigma_HEL + rho0 C_plastic (u_final - u_HEL).

Sign convention of the reference values: stresses are given as compressive magnitudes
(-sigma_zz > 0), particle velocities along +z (the impact direction), speeds are Lagrangian
(distance in the undeformed target per unit time), which is what case.py measures.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

HERE = Path(__file__).resolve().parent

# The material: the steel4340 preset (taichi_sph/presets.py: rho0, K = rho0 c0^2, mu, and
# Y = its Johnson-Cook A) with the seed model (von Mises, constant Y) and murnaghan_n = 1.
DENSITY = 7830.0          # kg/m3
BULK = 164.102e9          # Pa  (164.102 GPa = 7830 * 4578^2, rounded to 1 MPa as in the preset)
SHEAR = 77.0e9            # Pa
YIELD = 792.0e6           # Pa
V_IMPACT = 300.0          # m/s, flyer speed; the target is at rest


def stress_magnitude(F: float) -> float:
    """-sigma_zz(F) in uniaxial compression (F <= 1) for the model above [Pa]."""
    f_hel = math.exp(-YIELD / (2.0 * SHEAR))
    deviator = (4.0 / 3.0) * SHEAR * math.log(F) if F >= f_hel else -(2.0 / 3.0) * YIELD
    return BULK * (1.0 / F - 1.0) - deviator


def solve() -> dict:
    """Every reference value (SI units), exact jump conditions and acoustic approximation."""
    f_hel = math.exp(-YIELD / (2.0 * SHEAR))
    s_hel = stress_magnitude(f_hel)
    u_e = math.sqrt(s_hel / (DENSITY * (1.0 - f_hel)))           # Lagrangian precursor speed
    u_hel = u_e * (1.0 - f_hel)                                    # particle velocity behind it
    u_final = 0.5 * V_IMPACT

    def plastic_jump(f):
        """(particle velocity jump across the plastic shock to F = f, its speed)."""
        ds = stress_magnitude(f) - s_hel
        df = f_hel - f
        return math.sqrt(ds * df / DENSITY), math.sqrt(ds / (DENSITY * df))

    lo, hi = 0.5, f_hel * (1.0 - 1e-12)   # the jump grows monotonically as f decreases
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if plastic_jump(mid)[0] > u_final - u_hel:
            lo = mid
        else:
            hi = mid
    f_final = 0.5 * (lo + hi)
    _, u_p = plastic_jump(f_final)
    if not u_p < u_e:
        raise ValueError("overdriven: the plastic shock outruns the precursor; lower V_IMPACT")
    s_final = stress_magnitude(f_final)
    # small-strain (acoustic) values
    modulus = BULK + 4.0 * SHEAR / 3.0
    c_l = math.sqrt(modulus / DENSITY)
    c_p = math.sqrt(BULK / DENSITY)
    s_hel_ac = modulus * YIELD / (2.0 * SHEAR)
    u_hel_ac = s_hel_ac / (DENSITY * c_l)
    s_final_ac = s_hel_ac + DENSITY * c_p * (u_final - u_hel_ac)
    poisson = (3.0 * BULK - 2.0 * SHEAR) / (2.0 * (3.0 * BULK + SHEAR))
    return {
        "exact": {
            "precursor_speed": u_e, "hel_stress": s_hel, "hel_particle_velocity": u_hel,
            "hel_stretch": f_hel, "plastic_speed": u_p, "final_particle_velocity": u_final,
            "final_stress": s_final, "final_density": DENSITY / f_final,
            "final_stretch": f_final, "final_pressure": BULK * (1.0 / f_final - 1.0),
        },
        "acoustic": {
            "precursor_speed": c_l, "hel_stress": s_hel_ac, "hel_particle_velocity": u_hel_ac,
            "plastic_speed": c_p, "final_particle_velocity": u_final,
            "final_stress": s_final_ac, "poisson_ratio": poisson,
            "hel_stress_from_poisson": YIELD * (1.0 - poisson) / (1.0 - 2.0 * poisson),
        },
    }


UNITS = {"precursor_speed": "m/s", "hel_stress": "Pa", "hel_particle_velocity": "m/s",
         "plastic_speed": "m/s", "final_particle_velocity": "m/s", "final_stress": "Pa",
         "final_density": "kg/m3", "final_pressure": "Pa", "hel_stretch": "1",
         "final_stretch": "1", "poisson_ratio": "1", "hel_stress_from_poisson": "Pa"}

# measured quantity -> (reference value key, relative tolerance); docs/validation.md says why
TOLERANCES = {
    "precursor_speed": 0.03,
    "hel_particle_velocity": 0.10,
    "hel_stress": 0.10,
    "plastic_speed": 0.05,
    "final_particle_velocity": 0.02,
    "final_stress": 0.03,
}


def reference() -> dict:
    values = solve()
    return {
        "case": "elastic_plastic_wave",
        "description": ("uniaxial-strain flyer-plate impact of identical elastic-perfectly "
                        "plastic columns (linear EOS): elastic precursor at the Hugoniot elastic "
                        "limit, then the plastic shock; analytic solution of the model the solver "
                        "integrates (exact Lagrangian jump conditions)"),
        "material": {"preset": "steel4340", "model": "seed", "murnaghan_n": 1.0,
                     "density": DENSITY, "bulk_modulus": BULK, "shear_modulus": SHEAR,
                     "yield_stress": YIELD},
        "impact_speed": V_IMPACT,
        "values": {k: v for k, v in values["exact"].items()},
        "acoustic_approximation": values["acoustic"],
        "units": UNITS,
        "sign_convention": ("stresses are compressive magnitudes (-sigma_zz); velocities along "
                            "+z, the flyer's direction; speeds are Lagrangian (undeformed target "
                            "length per unit time)"),
        "tolerances": TOLERANCES,
        "tolerances_explained_in": "docs/validation.md",
        "source": {
            "kind": "analytic",
            "generated_by": "validation/elastic_plastic_wave/reference.py",
            "citation": ("Uniaxial-strain elastic-plastic wave theory: M. A. Meyers, Dynamic "
                         "Behavior of Materials, Wiley, 1994, ch. 7 (elastic-plastic waves, "
                         "Hugoniot elastic limit sigma_HEL = Y (1 - nu)/(1 - 2 nu), two-wave "
                         "structure) and ch. 4 (Rankine-Hugoniot jump conditions); the finite-"
                         "strain stress-stretch relation is that of theory.md §3 as "
                         "implemented (hypo-elastic Jaumann law, radial return, Murnaghan n = 1)."),
        },
    }


def main():
    data = reference()
    path = HERE / "reference.json"
    path.write_text(json.dumps(data, indent=1) + "\n")
    exact, acoustic = data["values"], data["acoustic_approximation"]
    print(f"wrote {path}")
    for key in ("precursor_speed", "hel_stress", "hel_particle_velocity", "plastic_speed",
                "final_particle_velocity", "final_stress"):
        print(f"  {key:24s} exact {exact[key]:12.5g}   acoustic {acoustic[key]:12.5g}")


if __name__ == "__main__":
    main()
