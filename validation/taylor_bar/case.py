"""Taylor bar: OFHC copper rod on a rigid anvil against the measured final length and footprint.

The scene is `scene.xml` beside this file; the measured values and their sources are in
`reference.json`; docs/validation.md explains the case, the measurement and the tolerances.

Measurement (from the particle state, no picture; the anvil is the plane z = z_wall):
- final length L_f = extent of the rod along its axis: from its bottom to z_max + dx/2 (the
  particles are the centres of cells of size dx, so the material reaches dx/2 beyond the
  outermost centres). The bottom is the anvil while the rod touches it (z_min - dx/2 <= z_wall)
  and z_min - dx/2 once it has lifted off: a particle pressed closer to the wall than the rest
  of its layer does not lengthen the rod;
- footprint diameter D_f = diameter of the impact face: the particles within dx of the anvil
  (z < z_wall + dx; once lifted off, within dx/2 of the lowest particle), which is the lowest
  layer, D_f = 2 max r + dx with r the distance from the rod's axis (x = y = 0). The model is a
  quarter (x > 0, y > 0), so r covers a full radius.
Both are taken at `measure_at_us` of reference.json, a time at which the rod has come to rest
(the run checks that its kinetic energy is below `stop_kinetic_fraction` of the initial one).
Beside them, not toleranced: the footprint of the interpolated outline (outline.py: the face's
and the foot's largest area-equivalent diameter), a measure that does not jump with the lattice.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from validation.taylor_bar import outline

HERE = Path(__file__).resolve().parent
SCENE = HERE / "scene.xml"
REFERENCE = HERE / "reference.json"

RADIUS = 3.81e-3                        # m, rod radius (D0 = 7.62 mm)
RESOLUTIONS = {"coarse": 9, "fine": 18}  # particles across the radius


def load_reference(path: Path = REFERENCE) -> dict:
    return json.loads(Path(path).read_text())


def spacing(resolution: str, per_radius: int | None = None, radius: float = RADIUS,
            resolutions: dict = RESOLUTIONS) -> float:
    """Lattice spacing of a resolution level (or of `per_radius` particles across the radius)."""
    return radius / (per_radius or resolutions[resolution])


WALL_Z = 0.0                            # m, the anvil plane of scene.xml
# the final particle arrays kept for re-measuring without a rerun (run.py: out/validation/*.npz)
FINAL_STATE_ARRAYS = ("position", "velocity", "mass", "density", "smoothing_length",
                      "plastic_strain", "temperature")


def footprint_layer(position: np.ndarray, dx: float, wall_z: float = WALL_Z) -> np.ndarray:
    """Boolean mask of the impact-face layer: within dx of the anvil (within dx/2 of the lowest
    particle if the rod has lifted off)."""
    z = position[:, 2]
    return z < max(wall_z + dx, z.min() + 0.5 * dx)


def final_length(position: np.ndarray, dx: float, wall_z: float = WALL_Z) -> float:
    """Extent of the rod along z, particle cells included: from the anvil (or, lifted off, from
    z_min - dx/2) to z_max + dx/2 [m]."""
    z = position[:, 2]
    bottom = max(wall_z, z.min() - 0.5 * dx)
    return float(z.max() + 0.5 * dx - bottom)


def footprint_diameter(position: np.ndarray, dx: float, wall_z: float = WALL_Z) -> float:
    """Diameter of the impact face: 2 max r + dx over the face layer, r from the z axis [m]."""
    face = footprint_layer(position, dx, wall_z)
    r = np.hypot(position[face, 0], position[face, 1])
    return float(2.0 * r.max() + dx)


def measure(position: np.ndarray, dx: float, wall_z: float = WALL_Z) -> dict:
    return {"final_length": final_length(position, dx, wall_z),
            "footprint_diameter": footprint_diameter(position, dx, wall_z)}


def build(resolution: str, overrides=(), per_radius: int | None = None, scene_path: Path = SCENE,
          radius: float = RADIUS, resolutions: dict = RESOLUTIONS):
    """The scene description at a resolution level (dx from RESOLUTIONS, or per_radius); the
    other Taylor tests (validation/taylor_bar_aluminium) pass their scene, radius and levels."""
    from taichi_sph.scene import load_scene
    return load_scene(scene_path, overrides=list(overrides),
                      dx=spacing(resolution, per_radius, radius, resolutions))


def anvil_plane(scene) -> float:
    """z of the anvil: the boundary normal to the rod's axis (z). It is the scene's rigid wall,
    or, for the mirror check of docs/studies/validation_taylor_anvil.md
    (`--set anvil.type=symmetry`), a symmetry plane: the rod then hits its own mirror image,
    which is the ideal frictionless rigid anvil with no contact rule at all."""
    anvils = [b for b in scene.boundaries if tuple(b.normal) == (0.0, 0.0, 1.0)]
    if len(anvils) != 1:
        raise ValueError(f"the Taylor scene needs exactly one boundary normal to z (the anvil), "
                         f"found {len(anvils)}")
    return float(anvils[0].point[2])


def run(resolution: str, arch: str = "cpu", overrides=(), log=print,
        per_radius: int | None = None, scene_path: Path = SCENE, reference_path: Path = REFERENCE,
        resolutions: dict = RESOLUTIONS) -> dict:
    """Run the case at one level and return the measured values and the run's record.
    `overrides` are scene overrides ("solver.scheme=classic"); `per_radius` replaces the
    level's particles across the radius (for convergence studies); scene_path, reference_path
    and resolutions: another Taylor test's (the rod's radius is its reference's D0 / 2)."""
    from taichi_sph.solver.simulation import Simulation

    reference = load_reference(reference_path)
    settings = reference["run"]
    radius = 0.5 * reference["test"]["initial_diameter"]
    scene = build(resolution, overrides, per_radius, scene_path, radius, resolutions)
    dx = scene.bodies[0].dx
    wall_z = anvil_plane(scene)
    started = time.time()
    sim = Simulation(scene, arch=arch)
    setup_s = time.time() - started
    kinetic0 = sim.diagnostics()["kinetic_energy"]
    every = settings["history_every_us"] * 1e-6
    end = settings["measure_at_us"] * 1e-6
    history = []
    t = 0.0
    while t < end * (1.0 - 1e-9):
        t = min(t + every, end)
        sim.advance_to(t)
        state = sim.read_state()
        values = measure(state["position"], dx, wall_z)
        fraction = sim.diagnostics()["kinetic_energy"] / kinetic0
        history.append({"time": sim.time, "kinetic_fraction": fraction, **values,
                        "z_min": float(state["position"][:, 2].min()),
                        "max_plastic_strain": float(state["plastic_strain"].max()),
                        "max_temperature": float(state["temperature"].max())})
        log(f"  t = {sim.time * 1e6:6.1f} us  step {sim.step_count:6d}  KE/KE0 = {fraction:6.3f}  "
            f"L = {values['final_length'] * 1e3:6.3f} mm  D = {values['footprint_diameter'] * 1e3:6.3f} mm")
    wall_s = time.time() - started
    final = history[-1]
    state = sim.read_state()
    final_state = {"dx": np.float64(dx), "wall_z": np.float64(wall_z),
                   **{name: state[name] for name in FINAL_STATE_ARRAYS}}
    interpolated = outline.measure(state["position"], state["mass"] / state["density"],
                                   state["smoothing_length"], dx, wall_z)
    window = [h for h in history if h["time"] >= end - settings["settling_window_us"] * 1e-6]
    settled = final["kinetic_fraction"] <= settings["stop_kinetic_fraction"]
    return {
        "measured": {"final_length": final["final_length"],
                     "footprint_diameter": final["footprint_diameter"]},
        "settling_range": {k: [min(h[k] for h in window), max(h[k] for h in window)]
                           for k in ("final_length", "footprint_diameter")},
        "outline": interpolated,   # diagnostics, not toleranced (outline.py)
        "settled": settled,
        "notes": [] if settled else [
            f"kinetic energy still {final['kinetic_fraction']:.3f} of the initial at "
            f"{end * 1e6:.0f} us (> {settings['stop_kinetic_fraction']}): the rod has not "
            "come to rest; the measurement is not final"],
        "run": {"particles": sim.n, "dx": dx, "particles_across_radius": per_radius or resolutions[resolution],
                "steps": sim.step_count, "end_time": sim.time, "setup_s": setup_s,
                "wall_s": wall_s, "arch": sim.arch,
                "initial_mass_quarter": float(np.sum(sim.read_state()["mass"])),
                "overrides": list(overrides)},
        "history": history,
        "final_state": final_state,   # arrays: run.py writes them to an .npz, not the JSON
    }
