"""Perforation analysis of an impact from the particle state (definitions in docs/analysis.md).

Host-side NumPy on a particle dump (or `Simulation.read_state()`), once per analysis; nothing
here runs in the time loop. All results are for the full model: a quarter model is unfolded
across its symmetry planes first, so masses and hole diameters are those of the whole plate.

    geometry = ImpactGeometry.from_initial(initial_state, scene)   # at t = 0
    result = perforation(state, geometry, time)                    # at any later time

Outline, for each target body:
1. the impact axis: the line through the projectile's initial centre of mass along its
   initial velocity; the target's thickness direction n (its thinnest principal axis, oriented
   along the impact); its front and rear faces near the axis at t = 0;
2. the target's intact particles now (failed material carries no tension: it holds nothing
   together), grouped into connected pieces on a voxel grid of edge LINK_FACTOR x dx
   (26-connectivity); the heaviest piece is the plate, the other pieces and the failed
   particles are detached target material (plug, spall, fragments);
3. the plate projected along n onto its mid-plane and rasterised: the empty region around the
   point where the axis crosses the rear face is the hole, when it is closed (it does not reach
   the raster's edge);
4. perforated = a hole exists and projectile or detached target material is through:
   beyond the intact plate's rear face as it is now (its rear face at t = 0 moved by as much
   as the median of the plate's rear surface, pieces.rear_surface) and moving away from the
   plate (velocity relative to the plate's centre of mass, along n, > 0): theory.md §9.3,
   revision 3; the residual velocity absolute and relative to the plate;
5. the bulge's and the projectile's leading speeds, absolute and relative to the plate's centre
   of mass (theory.md §9.3: a free plate takes up momentum and drifts; its rigid motion is not
   a bulge that still grows).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taichi_sph.runs.pieces import (LINK_FACTOR, connected_pieces, hole_diameter, rear_surface,
                                    unfold)

LOCAL_RADIUS_FACTOR = 1.5  # faces are measured within this x projectile radius of the axis


# ----------------------------------------------------------------------------- geometry
@dataclass
class TargetGeometry:
    """A target body at t = 0, near the impact axis."""

    name: str
    index: int           # body index in the dump
    dx: float
    normal: np.ndarray   # thickness direction, oriented along the impact
    front: float         # x . normal of the front face near the axis [m]
    rear: float          # x . normal of the rear face near the axis [m]
    crossing: np.ndarray  # where the impact axis crosses the rear face [m]
    rear_surface: float  # pieces.rear_surface of the whole body [m]: the reference of its motion


@dataclass
class ImpactGeometry:
    """What the analysis needs from t = 0: the impact axis and the targets' faces."""

    direction: np.ndarray
    axis_point: np.ndarray
    projectiles: list      # body indices
    targets: list          # [TargetGeometry]
    boundaries: list

    @classmethod
    def from_initial(cls, state: dict, bodies: list, boundaries=()):
        """`state`: dump arrays at t = 0 (position, velocity, mass, body); `bodies`:
        description.Body list (name, role, dx), in the dump's body order."""
        position, velocity, arrays = unfold(state["position"].astype(float),
                                            state["velocity"].astype(float),
                                            {"mass": state["mass"].astype(float),
                                             "body": state["body"]}, boundaries)
        mass, body = arrays["mass"], arrays["body"]
        roles = [b.role for b in bodies]
        projectiles = [i for i, role in enumerate(roles) if role == "projectile"]
        targets = [i for i, role in enumerate(roles) if role == "target"]
        if not projectiles or not targets:
            raise ValueError("perforation analysis needs a body with role='projectile' and one "
                             "with role='target'")
        moving = np.isin(body, projectiles)
        m = mass[moving]
        axis_point = (m[:, None] * position[moving]).sum(axis=0) / m.sum()
        momentum = (m[:, None] * velocity[moving]).sum(axis=0)
        if np.linalg.norm(momentum) == 0:
            raise ValueError("the projectile has no initial velocity: no impact axis")
        direction = momentum / np.linalg.norm(momentum)
        lateral = position[moving] - axis_point
        lateral -= np.outer(lateral @ direction, direction)
        radius = float(np.sqrt((lateral ** 2).sum(axis=1)).max()) + bodies[projectiles[0]].dx / 2
        geometry = []
        for index in targets:
            dx = bodies[index].dx
            x = position[body == index]
            normal = _thickness_direction(x, direction)
            # faces near the axis, where the axis crosses the target
            t = (x - axis_point) @ direction
            offset = x - axis_point - np.outer(t, direction)
            near = np.sqrt((offset ** 2).sum(axis=1)) <= max(LOCAL_RADIUS_FACTOR * radius, 3 * dx)
            s = x[near if near.any() else slice(None)] @ normal
            front, rear = float(s.min() - dx / 2), float(s.max() + dx / 2)
            # the axis crosses the rear plane x . n = rear at
            along = (rear - axis_point @ normal) / (direction @ normal)
            geometry.append(TargetGeometry(bodies[index].name, index, dx, normal, front, rear,
                                           axis_point + along * direction,
                                           rear_surface(x, normal, dx)))
        return cls(direction, axis_point, projectiles, geometry, list(boundaries))


def _thickness_direction(x, direction):
    """The principal axis of least extent of a body's points, oriented along `direction`;
    `direction` itself when the body has no clear thin axis (ratio of extents < 1.5)."""
    centred = x - x.mean(axis=0)
    values, vectors = np.linalg.eigh(centred.T @ centred / max(len(x), 1))
    if values[1] < 1.5 ** 2 * values[0] or len(x) < 4:
        return direction
    normal = vectors[:, 0]
    return normal if normal @ direction > 0 else -normal


# ----------------------------------------------------------------------------- analysis
# the particle arrays `perforation` reads (Simulation.collect names)
STATE_FIELDS = ("position", "velocity", "mass", "body", "failed")


def perforation(state: dict, geometry: ImpactGeometry, time: float) -> dict:
    """Per target body: perforated, residual_velocity(_relative), residual_mass, hole_diameter,
    penetration_depth, penetration_velocity(_relative), bulge_height, bulge_velocity(_relative),
    plate_centre_of_mass_velocity, rear_face_shift, plug_mass, time (docs/analysis.md;
    "through" and the residual velocity as theory.md §9.3 defines them)."""
    failed = state.get("failed", np.zeros(len(state["mass"]), dtype=np.uint8))
    position, velocity, arrays = unfold(state["position"].astype(float),
                                        state["velocity"].astype(float),
                                        {"mass": state["mass"].astype(float),
                                         "body": state["body"], "failed": failed},
                                        geometry.boundaries)
    projectile = np.isin(arrays["body"], geometry.projectiles)
    return {target.name: _judged(target, geometry.direction, position, velocity, arrays,
                                 projectile, time) for target in geometry.targets}


def _judged(target, direction, position, velocity, arrays, projectile, time) -> dict:
    """The result of `perforation` for one target."""
    mass, body = arrays["mass"], arrays["body"]
    n = target.normal
    holding = (body == target.index) & (arrays["failed"] == 0)  # failed material holds nothing
    labels, count = connected_pieces(position[holding], LINK_FACTOR * target.dx)
    piece_mass = np.bincount(labels, weights=mass[holding], minlength=count)
    plate = np.zeros(len(mass), dtype=bool)
    if count:
        plate[np.nonzero(holding)[0][labels == int(np.argmax(piece_mass))]] = True
    detached = (body == target.index) & ~plate
    s = position @ n
    speed = velocity @ n
    # the plate's rigid drift, taken out of the speeds that judge (theory.md §9.3)
    plate_velocity = centre_of_mass_velocity(velocity, mass, plate)
    drift = float(plate_velocity @ n)
    # the rear face as it is now (revision 3): the face of t = 0 moved with the plate
    shift = (rear_surface(position[plate], n, target.dx) - target.rear_surface
             if plate.any() else 0.0)
    rear = target.rear + shift
    crossing = target.crossing + shift / float(direction @ n) * direction
    hole = hole_diameter(position[plate], n, target.dx, crossing)
    through = (s > rear) & (speed - drift > 0) & (projectile | detached)
    residual_mass = float(mass[through].sum())
    perforated = bool(hole > 0 and residual_mass > 0)
    residual = (float((mass[through] * speed[through]).sum() / residual_mass)
                if perforated else 0.0)
    depth = depth_rate = None
    if not perforated and projectile.any():
        depth = max(0.0, float(s[projectile].max() + target.dx / 2 - target.front))
        depth_rate = _leading_velocity(s, speed, mass, projectile, target.dx)
    bulge = max(0.0, float(s[plate].max() + target.dx / 2 - target.rear)) if plate.any() else 0.0
    bulge_rate = _leading_velocity(s, speed, mass, plate, target.dx) if plate.any() else 0.0
    return {
        "perforated": perforated,
        "residual_velocity": residual,
        "residual_velocity_relative": residual - drift if perforated else 0.0,
        "residual_mass": residual_mass,
        "hole_diameter": hole,
        "penetration_depth": depth,
        "bulge_height": bulge,
        "bulge_velocity": bulge_rate,
        "penetration_velocity": depth_rate,
        "bulge_velocity_relative": bulge_rate - drift if plate.any() else 0.0,
        "penetration_velocity_relative": None if depth_rate is None else depth_rate - drift,
        "plate_centre_of_mass_velocity": [float(c) for c in plate_velocity],
        "rear_face_shift": float(shift),
        "plug_mass": float(mass[detached & (s > target.rear)].sum()),
        "time": float(time),
    }


def centre_of_mass_velocity(velocity, mass, selected) -> np.ndarray:
    """Mass-weighted mean velocity of the `selected` particles [m/s]; zero when none are."""
    if not selected.any():
        return np.zeros(3)
    m = mass[selected]
    return (m[:, None] * velocity[selected]).sum(axis=0) / m.sum()


def _leading_velocity(s, speed, mass, selected, dx):
    """Mass-weighted mean of velocity · n over the `selected` particles whose s lies within one
    dx of their largest s: the rate at which that largest s (the bulge's apex, the projectile's
    leading face) moves on [m/s]. Positive: still going deeper; about 0 or negative: arrested."""
    lead = selected & (s >= s[selected].max() - dx)
    return float((mass[lead] * speed[lead]).sum() / mass[lead].sum())


# ----------------------------------------------------------------------------- output folders
def applicable(bodies) -> bool:
    """True when the scene has a projectile and a target (what the analysis needs)."""
    roles = {b.role for b in bodies}
    return "projectile" in roles and "target" in roles


ANALYSED_FIELDS = ("position", "velocity", "mass", "body", "failed")


def geometry_of_output(out_dir, scene) -> ImpactGeometry:
    """The impact geometry of a run from its first particle dump (t = 0)."""
    from taichi_sph.output import files as output
    initial, _ = output.read_particles(output.particle_dump_path(out_dir, 0), ANALYSED_FIELDS)
    return ImpactGeometry.from_initial(initial, scene.bodies, scene.boundaries)


def _prepared(out_dir):
    """(dumps, geometry) of the run in `out_dir`: its particle dumps in step order and the
    impact geometry from the first one. Raises InputError naming what is missing."""
    from pathlib import Path

    from taichi_sph.output import files as output
    from taichi_sph.errors import InputError
    from taichi_sph.scene.reader import load_scene

    out_dir = Path(out_dir)
    scene_file = out_dir / "scene.xml"
    if not scene_file.is_file():
        raise InputError([f"{out_dir}: no scene.xml (not the output folder of a run)"])
    dumps = sorted((out_dir / "particles").glob("particles_*.h5"))
    if not dumps or dumps[0] != output.particle_dump_path(out_dir, 0):
        raise InputError([f"{out_dir / 'particles'}: no particle dump of step 0 to take the "
                          "impact geometry from"])
    scene = load_scene(scene_file, generate=False)
    if not applicable(scene.bodies):
        raise InputError([f"{scene_file}: perforation analysis needs a body with "
                          "role=\"projectile\" and one with role=\"target\""])
    try:
        geometry = geometry_of_output(out_dir, scene)
    except ValueError as error:
        raise InputError([f"{dumps[0]}: {error}"]) from None
    return dumps, geometry


def _analyze_dump(path, geometry) -> dict:
    from taichi_sph.output import files as output
    state, attrs = output.read_particles(path, ANALYSED_FIELDS)
    return perforation(state, geometry, attrs["time"])


def analyze_output(out_dir, step=None) -> dict:
    """Perforation of every target of the run in `out_dir`, from its first particle dump (the
    geometry at t = 0) and its last one (or the dump of `step`). Raises InputError naming what
    is missing."""
    from taichi_sph.output import files as output
    from taichi_sph.errors import InputError

    dumps, geometry = _prepared(out_dir)
    chosen = dumps[-1] if step is None else output.particle_dump_path(out_dir, int(step))
    if not chosen.is_file():
        raise InputError([f"{chosen}: no dump of step {step} (dumps: "
                          f"{', '.join(d.stem.split('_')[-1] for d in dumps)})"])
    return _analyze_dump(chosen, geometry)


def analyze_history(out_dir) -> dict:
    """The analysis of every particle dump of the run in `out_dir`, in time order:
    {target: [result, ...]}, each result as from `analyze_output` with its `step` added. Shows
    when a target was perforated, and what a run stopped earlier would have concluded."""
    dumps, geometry = _prepared(out_dir)
    history = {}
    for path in dumps:
        step = int(path.stem.split("_")[-1])
        for target, result in _analyze_dump(path, geometry).items():
            history.setdefault(target, []).append({"step": step, **result})
    return history


def first_perforated(results) -> dict | None:
    """The first entry of a target's history (`analyze_history`) that is perforated, or None.
    Later entries may be unperforated again only if material came back through the hole."""
    return next((r for r in results if r["perforated"]), None)
