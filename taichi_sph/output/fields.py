"""Per-particle scalar fields by name (frames, the interactive window; any host tool).

One place for the names of description.SCALAR_FIELDS, their units, and how each is computed
from the particle state:

    density [kg/m3], pressure [Pa], velocity_x|y|z and velocity_magnitude [m/s],
    stress_xx|yy|zz|xy|yz|xz: Cauchy stress sigma = -p I + S (tension positive; S deviatoric) [Pa],
    von_mises_stress = sqrt(3/2 S:S) [Pa], internal_energy [J/kg],
    temperature = T_room + e_T / c_v of the particle's material [K] (theory.md §3.6: e_T the thermal
    energy, materials.temperature), plastic_strain, failed (0|1),
    beta (hybrid coefficient), process (owner process: 0 in a single-process run), body (index),
    damage (D of theory.md §4: 0 intact, failure at 1), smoothing_length (h [m]; it changes
    only with solver smoothing_length="adaptive", theory.md §2.5).

The device functions take one "strain" array: `strain_array(state, field)` gives the damage
array for the field `damage` and the plastic strain otherwise, and one "energy" array:
`energy_array(state, field)` gives the thermal energy e_T for `temperature` and the internal
energy otherwise (the renderer's kernel takes no further array argument).

`scalar_of` is the device version (a Taichi function of one particle's values), `host_scalar`
the NumPy version over `Simulation.read_state()` / a particle dump.
"""
import numpy as np
import taichi as ti

from taichi_sph.scene import description, units

FIELDS = description.SCALAR_FIELDS
CODES = {name: code for code, name in enumerate(FIELDS)}
# fields whose sign matters: drawn with a diverging colour map, automatic range symmetric about 0
SIGNED = frozenset({"pressure", "velocity_x", "velocity_y", "velocity_z", "stress_xx", "stress_yy",
                    "stress_zz", "stress_xy", "stress_yz", "stress_xz"})
_STRESS_INDEX = {"stress_xx": 0, "stress_yy": 1, "stress_zz": 2, "stress_xy": 3, "stress_yz": 4,
                 "stress_xz": 5}


def dimension(field: str) -> str:
    return description.FIELD_DIMENSIONS[field]


def unit(field: str) -> str:
    """SI unit of a field ('' for dimensionless ones)."""
    return units.SI_UNIT[dimension(field)]


def code(field: str) -> int:
    if field not in CODES:
        raise ValueError(f"unknown field '{field}': expected one of {', '.join(FIELDS)}")
    return CODES[field]


# the codes as compile-time constants of the Taichi function below
(_DENSITY, _PRESSURE, _VX, _VY, _VZ, _VMAG, _SXX, _SYY, _SZZ, _SXY, _SYZ, _SXZ, _VON_MISES,
 _ENERGY, _TEMPERATURE, _PLASTIC, _FAILED, _BETA, _PROCESS, _BODY, _DAMAGE, _SMOOTHING) = [
    CODES[f] for f in (
        "density", "pressure", "velocity_x", "velocity_y", "velocity_z", "velocity_magnitude",
        "stress_xx", "stress_yy", "stress_zz", "stress_xy", "stress_yz", "stress_xz",
        "von_mises_stress", "internal_energy", "temperature", "plastic_strain", "failed", "beta",
        "process", "body", "damage", "smoothing_length")]


def strain_array(state, field: str):
    """The array the device functions read as `eps_p`: state.damage for `damage`, else
    state.plastic_strain (module docstring)."""
    return state.damage if field == "damage" else state.plastic_strain


def energy_array(state, field: str):
    """The array the device functions read as `e` (and the temperature from): state.thermal_energy
    for `temperature` (T = T_room + e_T / c_v, theory.md §3.6), else state.internal_energy."""
    return state.thermal_energy if field == "temperature" else state.internal_energy


@ti.func
def scalar_of(code, u, s, p, rho, e, eps_p, failed, beta, body, temperature, process, h):
    """Field number `code` (CODES) of one particle's values, as f32 (SI units): velocity u,
    deviatoric stress s (xx yy zz xy yz xz), pressure p, density, internal energy, plastic
    strain, failed flag, beta, body index, temperature, owner process, smoothing length h."""
    value = 0.0
    if code == _DENSITY:
        value = rho
    elif code == _PRESSURE:
        value = p
    elif code == _VX or code == _VY or code == _VZ:
        value = u[code - _VX]
    elif code == _VMAG:
        value = u.norm()
    elif code == _SXX or code == _SYY or code == _SZZ:
        value = s[code - _SXX] - p
    elif code == _SXY or code == _SYZ or code == _SXZ:
        value = s[code - _SXX]
    elif code == _VON_MISES:
        ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2] + 2.0 * (s[3] * s[3] + s[4] * s[4] + s[5] * s[5])
        value = ti.sqrt(1.5 * ss)
    elif code == _ENERGY:
        value = e
    elif code == _TEMPERATURE:
        value = temperature
    elif code == _PLASTIC or code == _DAMAGE:
        value = eps_p   # the damage when the caller passed strain_array(state, "damage")
    elif code == _FAILED:
        value = ti.select(failed != 0, 1.0, 0.0)
    elif code == _BETA:
        value = beta
    elif code == _BODY:
        value = ti.cast(body, float)
    elif code == _PROCESS:
        value = ti.cast(process, float)
    elif code == _SMOOTHING:
        value = h
    return ti.cast(value, ti.f32)


def host_scalar(field: str, state: dict) -> np.ndarray:
    """The same on the host, from a dict of per-particle arrays (`Simulation.read_state()`, or a
    particle dump read into a dict: `deviatoric_stress` (N, 6) in the order xx yy zz xy yz xz)."""
    code(field)
    if field in ("velocity_x", "velocity_y", "velocity_z"):
        return np.asarray(state["velocity"])[:, "xyz".index(field[-1])]
    if field == "velocity_magnitude":
        return np.linalg.norm(state["velocity"], axis=1)
    if field in _STRESS_INDEX:
        s = np.asarray(state["deviatoric_stress"])[:, _STRESS_INDEX[field]]
        return s - state["pressure"] if _STRESS_INDEX[field] < 3 else s
    if field == "von_mises_stress":
        s = np.asarray(state["deviatoric_stress"], dtype=np.float64)
        return np.sqrt(1.5 * ((s[:, :3] ** 2).sum(axis=1) + 2 * (s[:, 3:] ** 2).sum(axis=1)))
    if field == "failed":
        return (np.asarray(state["failed"]) != 0).astype(np.float64)
    if field == "process":
        return np.asarray(state.get("process", np.zeros(len(state["density"]))), dtype=np.float64)
    return np.asarray(state[field], dtype=np.float64)
