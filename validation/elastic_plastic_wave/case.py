"""Elastic-plastic wave: uniaxial-strain flyer-plate impact against its analytic solution.

A flyer column (z < 0, 150 mm long) moving at +300 m/s hits a target column (z > 0, 300 mm
long) of the same material at rest. Both are 3 x 3 particles wide, between four lateral symmetry
planes
(x = 0, x = W, y = 0, y = W), so every particle is in uniaxial strain: a slice of an infinite
plate impact. The material is the steel4340 preset's seed model (von Mises, Y = 792 MPa) with a
linear EOS (murnaghan_n = 1). reference.py beside this file gives the analytic solution (and
writes reference.json); docs/validation.md discusses the tolerances.

The scene is built here in Python, not read from an XML file. The scene format accepts the
same confinement (two pairs of facing symmetry planes at least 2h apart: docs/scene-format.md,
"The symmetry cut"), which the solver's mirror images (taichi_sph/solver/boundaries.py) make
exact.

Measurement (target only; speeds are Lagrangian: positions are the particles' initial z):
- every `snapshot_every_us` up to `end_us` the cross-section mean of u_z and sigma_zz of each
  particle layer of the target is recorded, as a profile against the layer's initial z;
- plateaus (at the last snapshot): the precursor state is the median over the middle half of
  the region between the plastic front and the precursor front, the final state the median over
  0.3..0.8 of the way from the interface to the plastic front. The regions are placed with the
  acoustic speeds sqrt(K/rho0) and C_l (within 2 % of the fronts): they only choose where to
  look; the levels and the fronts are measured;
- fronts: at each snapshot, the largest initial z where u_z still exceeds half the precursor
  plateau (precursor front) or the midpoint between precursor and final plateaus (plastic
  front), interpolated between layers; the speeds are the least-squares slopes of the front
  positions against time over fit_from_us..end_us.

Levels: "coarse" and "fine" are the validation's (LEVELS below); "reduced" is the coarse spacing
with shorter columns and a shorter time, the version tests/test_validation_reduced.py runs in
the test suite (docs/validation.md, "Reduced level").
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REFERENCE = HERE / "reference.json"

FLYER_LENGTH = 0.15     # m: its rear-face release reaches the impact face only at ~51 us
TARGET_LENGTH = 0.30    # m: the precursor's toe is still ~25 mm short of the far end at end_us
# particles across the column: 3 dx > 2h = 2.6 dx, so the two images of each pair of parallel
# planes (taichi_sph/solver/boundaries.py) are all the images the kernel reaches, and the
# confinement is exact
WIDTH_CELLS = 3
RESOLUTIONS = {"coarse": 0.5e-3, "fine": 0.5e-3 / 1.5, "reduced": 0.5e-3}  # dx [m]
# The hybrid scheme smears each front over ~15 mm at dx = 0.5 mm by 15 us, growing like
# sqrt(t), while the fronts separate linearly (~1.2 mm/us): 45 us leaves a clean precursor plateau.
SETTINGS = {"end_us": 45.0, "snapshot_every_us": 1.0, "fit_from_us": 10.0}
# The reduced level: 25 us, so the columns can be shorter in proportion (the flyer's release
# reaches the impact face at 2 x 85 mm / C_l = 29 us; the precursor is at 146 mm of the 175 mm
# target at 25 us). The fronts are then 2.6 standard deviations of their smearing away from
# the middle of the precursor window instead of 3.5 (docs/validation.md, "Reduced level").
REDUCED = {"flyer_length": 0.085, "target_length": 0.175, "end_us": 25.0}


def level_settings(resolution: str) -> dict:
    """dx, column lengths [m] and times [us] of one level."""
    settings = {"dx": RESOLUTIONS[resolution], "flyer_length": FLYER_LENGTH,
                "target_length": TARGET_LENGTH, **SETTINGS}
    if resolution == "reduced":
        settings.update(REDUCED)
    return settings


def load_reference() -> dict:
    return json.loads(REFERENCE.read_text())


def _lattice(z_low: float, length: float, dx: float) -> np.ndarray:
    """Cell centres of a column of WIDTH_CELLS^2 x length/dx cells starting at z_low."""
    n_z = int(round(length / dx))
    i = (np.arange(WIDTH_CELLS) + 0.5) * dx
    k = z_low + (np.arange(n_z) + 0.5) * dx
    x, y, z = np.meshgrid(i, i, k, indexing="ij")
    return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)


def build(resolution: str, scheme: str = "hybrid", precision: str = "f32", solver_options=None,
          level: dict | None = None):
    """The SceneDescription at one resolution level (solver defaults otherwise; `solver_options`:
    SolverSettings fields to change, a diagnostic: name -> value; `level`: the level_settings-
    style dict to use instead of `resolution`'s, for studies at other spacings and lengths such
    as tools/studies/face_heating.py)."""
    from taichi_sph.scene.description import Body, Boundary, Material, SceneDescription, SolverSettings
    from taichi_sph.scene.presets import preset_attributes

    level = level or level_settings(resolution)
    dx = level["dx"]
    reference = load_reference()
    attributes = preset_attributes(reference["material"]["preset"], reference["material"]["model"])
    attributes["murnaghan_n"] = reference["material"]["murnaghan_n"]
    material = Material(name="steel", **attributes)
    speed = reference["impact_speed"]
    width = WIDTH_CELLS * dx
    flyer, target = level["flyer_length"], level["target_length"]
    bodies = [Body("flyer", "steel", _lattice(-flyer, flyer, dx), dx, velocity=(0.0, 0.0, speed),
                   role="projectile"),
              Body("target", "steel", _lattice(0.0, target, dx), dx, role="target")]
    planes = [Boundary("symmetry", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
              Boundary("symmetry", (width, 0.0, 0.0), (-1.0, 0.0, 0.0)),
              Boundary("symmetry", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
              Boundary("symmetry", (0.0, width, 0.0), (0.0, -1.0, 0.0))]
    solver = SolverSettings(scheme=scheme, precision=precision,
                            end_time=level["end_us"] * 1e-6, **(solver_options or {}))
    return SceneDescription(name="elastic_plastic_wave", solver=solver,
                            materials={"steel": material}, bodies=bodies, boundaries=planes)


def layer_profiles(initial_z: np.ndarray, values: dict, dx: float) -> tuple:
    """Cross-section means per layer: (layer initial z sorted, {name: mean per layer})."""
    layer = np.round(initial_z / dx - 0.5).astype(np.int64)
    keys, inverse = np.unique(layer, return_inverse=True)
    counts = np.bincount(inverse)
    means = {name: np.bincount(inverse, weights=v) / counts for name, v in values.items()}
    return (keys + 0.5) * dx, means


def front_position(z: np.ndarray, u: np.ndarray, level: float) -> float:
    """Largest z where u >= level, interpolated with the next layer (u falls through level).

    z ascending. NaN if u never reaches the level; the last z if it never falls below it."""
    above = np.flatnonzero(u >= level)
    if not len(above):
        return float("nan")
    j = above[-1]
    if j + 1 >= len(z):
        return float(z[-1])
    return float(z[j] + (u[j] - level) / (u[j] - u[j + 1]) * (z[j + 1] - z[j]))


def plateau(z: np.ndarray, values: np.ndarray, low: float, high: float) -> float:
    """Median of `values` over low <= z <= high."""
    inside = (z >= low) & (z <= high)
    if not np.any(inside):
        return float("nan")
    return float(np.median(values[inside]))


def acoustic_speeds(material: dict) -> tuple:
    """(C_l, sqrt(K/rho0)) of the reference material: where to look for the fronts."""
    rho, k, mu = material["density"], material["bulk_modulus"], material["shear_modulus"]
    return np.sqrt((k + 4.0 * mu / 3.0) / rho), np.sqrt(k / rho)


def analyse(times, profiles, material: dict,
            fit_from_us: float = SETTINGS["fit_from_us"]) -> dict:
    """Measured values from the target's layer profiles [(z, {"u": .., "stress": ..}), ...]
    at `times` (stress as the compressive magnitude -sigma_zz); the front speeds are fitted
    from fit_from_us on."""
    c_l, c_p = acoustic_speeds(material)
    t_end = times[-1]
    z, last = profiles[-1]
    plastic_guess, elastic_guess = c_p * t_end, c_l * t_end
    gap = elastic_guess - plastic_guess
    lo, hi = plastic_guess + 0.25 * gap, elastic_guess - 0.25 * gap
    u_hel = plateau(z, last["u"], lo, hi)
    s_hel = plateau(z, last["stress"], lo, hi)
    u_final = plateau(z, last["u"], 0.3 * plastic_guess, 0.8 * plastic_guess)
    s_final = plateau(z, last["stress"], 0.3 * plastic_guess, 0.8 * plastic_guess)
    fit = [i for i, t in enumerate(times) if t >= fit_from_us * 1e-6 - 1e-12]
    t_fit = np.array([times[i] for i in fit])
    elastic_front = np.array([front_position(profiles[i][0], profiles[i][1]["u"], 0.5 * u_hel)
                              for i in fit])
    plastic_front = np.array([front_position(profiles[i][0], profiles[i][1]["u"],
                                             0.5 * (u_hel + u_final)) for i in fit])
    return {
        "measured": {
            "precursor_speed": float(np.polyfit(t_fit, elastic_front, 1)[0]),
            "hel_particle_velocity": u_hel,
            "hel_stress": s_hel,
            "plastic_speed": float(np.polyfit(t_fit, plastic_front, 1)[0]),
            "final_particle_velocity": u_final,
            "final_stress": s_final,
        },
        "fronts": {"time": t_fit.tolist(), "precursor": elastic_front.tolist(),
                   "plastic": plastic_front.tolist()},
        "windows": {"hel": [lo, hi], "final": [0.3 * plastic_guess, 0.8 * plastic_guess]},
    }


def run(resolution: str, arch: str = "cpu", scheme: str = "hybrid", log=print,
        solver_options=None) -> dict:
    """Run the case at one level and return the measured values and the run's record
    (`solver_options`: see `build`)."""
    from taichi_sph.solver.simulation import Simulation

    reference = load_reference()
    scene = build(resolution, scheme=scheme, solver_options=solver_options)
    level = level_settings(resolution)
    dx = level["dx"]
    started = time.time()
    sim = Simulation(scene, arch=arch)
    setup_s = time.time() - started
    state = sim.read_state()
    in_target = state["body"] == 1          # bodies in scene order: flyer 0, target 1
    initial_z = state["position"][in_target, 2]
    times, profiles = [], []
    every = level["snapshot_every_us"] * 1e-6
    n_snap = int(round(level["end_us"] / level["snapshot_every_us"]))
    for k in range(1, n_snap + 1):
        sim.advance_to(k * every)
        state = sim.read_state()
        stress = state["pressure"][in_target] - state["deviatoric_stress"][in_target, 2]
        z, means = layer_profiles(initial_z, {"u": state["velocity"][in_target, 2],
                                              "stress": stress}, dx)
        times.append(sim.time)
        profiles.append((z, means))
        if k % 5 == 0:
            log(f"  t = {sim.time * 1e6:5.1f} us  step {sim.step_count:5d}  "
                f"max u_z in target {means['u'].max():7.2f} m/s")
    wall_s = time.time() - started
    result = analyse(times, profiles, reference["material"], level["fit_from_us"])
    z, last = profiles[-1]
    result["final_profile"] = {"z": z.tolist(), "u": last["u"].tolist(),
                               "stress": last["stress"].tolist(), "time": times[-1]}
    result["run"] = {"particles": sim.n, "dx": dx, "steps": sim.step_count, "end_time": sim.time,
                     "setup_s": setup_s, "wall_s": wall_s, "arch": sim.arch, "scheme": scheme,
                     "solver_options": dict(solver_options or {}),
                     "flyer_length": level["flyer_length"],
                     "target_length": level["target_length"]}
    return result
