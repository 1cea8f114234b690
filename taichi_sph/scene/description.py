"""Host-side scene description: what the scene reader (or a Python script) builds, what the
solver's set-up consumes. Plain dataclasses and NumPy arrays, no Taichi, all SI units.

scene description (this module, host) -> model (constant per run: materials table, sizes)
-> state (changes every step: Taichi arrays in `state.py`).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from taichi_sph.scene import defaults

SCHEMES = ("classic", "riemann", "viscosity", "hybrid")
INTEGRATORS = ("predictor-corrector", "euler")
RECONSTRUCTIONS = ("linear", "linear-stress", "none")
GRADIENT_CORRECTIONS = ("off", "on")
SMOOTHING_LENGTHS = ("constant", "adaptive")
FAILED_DRAWINGS = ("grey", "field")   # <frames failed="...">: how failed particles are drawn
FRAME_RENDERERS = ("splat", "ggui")   # <frames renderer="...">: Taichi kernels | GGUI on Vulkan
BETA_MODES = ("constant", "adaptive")
CONTACTS = ("sliding", "welded")
PRECISIONS = ("f32", "f64")
EOS_MODELS = ("murnaghan", "mie-gruneisen", "tillotson")
STRENGTH_MODELS = ("none", "von-mises", "johnson-cook")
# the strain-rate term of Johnson-Cook strength and damage (theory.md §3.4, §4.1): Johnson &
# Cook's (1983) 1 + C ln(rate*), or Borvik et al.'s (2001) (1 + rate*)^C, rate* = rate / rate0
JC_RATE_FORMS = ("log", "power")
ROLES = ("projectile", "target", "other")
BOUNDARY_TYPES = ("symmetry", "wall")
# how a rigid wall's image pairs act (theory.md §7.3): "contact", every wall-image pair a contact
# pair (the specification's rule); "mirror", a pair compressed along its line is the mirror
# problem's ordinary pair (a symmetry plane's), any other a contact pair
WALL_RULES = ("contact", "mirror")
ENERGY_SPLITS = ("half", "own-stress")   # <solver energy_split> (theory.md §5.1)
TEMPERATURE_MODELS = ("plastic-work", "internal-energy")   # <solver temperature> (theory.md §3.6)


@dataclass
class Material:
    """Constitutive constants of one material (theory.md §3). SI units."""

    name: str
    density: float                     # reference density rho0 [kg/m3]
    bulk_modulus: float                # K [Pa] (Murnaghan)
    eos: str = defaults.MATERIAL["eos"]
    murnaghan_n: float = defaults.MATERIAL["murnaghan_n"]
    gruneisen_c0: float = 0.0          # bulk sound speed c0 of Mie-Grueneisen [m/s]
    gruneisen_s1: float = 0.0          # slope S1 of the Us-up relation
    gruneisen_gamma0: float = 0.0      # Grueneisen gamma0
    tillotson_a: float = defaults.MATERIAL["tillotson_a"]   # Tillotson a
    tillotson_b: float = defaults.MATERIAL["tillotson_b"]   # Tillotson b
    tillotson_A: float = 0.0           # Tillotson A (linear bulk term) [Pa]
    tillotson_B: float = 0.0           # Tillotson B (quadratic term) [Pa]
    tillotson_E0: float = 0.0          # Tillotson E0 [J/kg]
    tillotson_Eiv: float = 0.0         # specific energy of incipient vaporisation [J/kg]
    tillotson_Ecv: float = 0.0         # specific energy of complete vaporisation [J/kg]
    tillotson_alpha: float = defaults.MATERIAL["tillotson_alpha"]  # expanded-state alpha
    tillotson_beta: float = defaults.MATERIAL["tillotson_beta"]    # expanded-state beta
    shear_modulus: float = defaults.MATERIAL["shear_modulus"]
    strength: str = defaults.MATERIAL["strength"]
    yield_stress: float = defaults.MATERIAL["yield_stress"]
    jc_a: float = 0.0                  # Johnson-Cook A [Pa]
    jc_b: float = 0.0                  # Johnson-Cook B [Pa]
    jc_n: float = 1.0                  # Johnson-Cook n
    jc_c: float = 0.0                  # Johnson-Cook C
    jc_m: float = 1.0                  # Johnson-Cook m
    jc_strain_rate_ref: float = defaults.MATERIAL["jc_strain_rate_ref"]
    jc_rate_form: str = defaults.MATERIAL["jc_rate_form"]   # JC_RATE_FORMS: the rate term's form
    melt_temperature: float = defaults.MATERIAL["melt_temperature"]
    room_temperature: float = defaults.MATERIAL["room_temperature"]
    specific_heat: float = defaults.MATERIAL["specific_heat"]
    taylor_quinney: float = defaults.MATERIAL["taylor_quinney"]   # chi of theory.md §3.6
    failure_strain: float = defaults.MATERIAL["failure_strain"]
    spall_pressure: float = defaults.MATERIAL["spall_pressure"]
    # Johnson-Cook (1985) damage of theory.md §4 (failure_strain is D1)
    failure_d2: float = defaults.MATERIAL["failure_d2"]
    failure_d3: float = defaults.MATERIAL["failure_d3"]
    failure_d4: float = defaults.MATERIAL["failure_d4"]
    failure_d5: float = defaults.MATERIAL["failure_d5"]
    failure_strain_min: float = defaults.MATERIAL["failure_strain_min"]
    failure_triaxiality_cutoff: float = defaults.MATERIAL["failure_triaxiality_cutoff"]
    failure_length: float = defaults.MATERIAL["failure_length"]   # l [m]; 0: local damage
    critical_damage: float = defaults.MATERIAL["critical_damage"]  # D_c: fails at damage >= D_c

    def reference_sound_speed(self) -> float:
        """Bulk sound speed at rho0 [m/s]: sqrt(K/rho0) (Murnaghan), c0 (Mie-Grueneisen),
        sqrt(A/rho0) (Tillotson, at e = 0)."""
        if self.eos == "mie-gruneisen":
            return self.gruneisen_c0
        if self.eos == "tillotson":
            return math.sqrt(self.tillotson_A / self.density)
        return math.sqrt(self.bulk_modulus / self.density)

    def longitudinal_sound_speed(self) -> float:
        """C_l = sqrt(c^2 + 4 mu / (3 rho0)) at the reference state (theory.md §3.3)."""
        c = self.reference_sound_speed()
        return math.sqrt(c * c + 4.0 * self.shear_modulus / (3.0 * self.density))


@dataclass
class Body:
    """One body: particles of one material on a lattice of spacing dx."""

    name: str
    material: str                      # key into SceneDescription.materials
    positions: np.ndarray              # (N, 3) float64 particle centres [m]
    dx: float                          # lattice spacing [m]; mass = rho0 dx^3
    velocity: tuple = (0.0, 0.0, 0.0)  # initial velocity [m/s]
    role: str = "other"                # projectile | target | other
    temperature: Optional[float] = None  # initial temperature [K]; None = material room temperature
    velocities: Optional[np.ndarray] = None  # optional (N, 3) per-particle initial velocity
    deviatoric_stress: Optional[np.ndarray] = None  # optional (N, 6) initial S, order xx yy zz xy yz xz
    fixed: Optional[np.ndarray] = None  # optional (N,) bool: particles held at rest (<... fixed="true">)


@dataclass
class Boundary:
    """A plane boundary (physics: mirror ghosts). `normal` points into the simulated side."""

    type: str                          # symmetry | wall
    point: tuple
    normal: tuple
    friction: float = 0.0              # a wall's Coulomb coefficient (0: frictionless)
    rule: str = "contact"              # a wall's WALL_RULES entry


@dataclass
class SolverSettings:
    scheme: str = defaults.SOLVER["scheme"]
    beta: float = defaults.SOLVER["beta"]
    beta_mode: str = defaults.SOLVER["beta_mode"]
    beta_min: float = defaults.SOLVER["beta_min"]
    beta_max: float = defaults.SOLVER["beta_max"]
    beta_decay: float = defaults.SOLVER["beta_decay"]
    beta_gain: float = defaults.SOLVER["beta_gain"]
    end_time: float = defaults.SOLVER["end_time"]
    cfl: float = defaults.SOLVER["cfl"]
    h_factor: float = defaults.SOLVER["h_factor"]
    integrator: str = defaults.SOLVER["integrator"]
    precision: str = defaults.SOLVER["precision"]
    artificial_stress: bool = defaults.SOLVER["artificial_stress"]
    artificial_stress_epsilon: float = defaults.SOLVER["artificial_stress_epsilon"]
    contact_shear_limit: bool = defaults.SOLVER["contact_shear_limit"]
    reconstruction: str = defaults.SOLVER["reconstruction"]
    gradient_correction: str = defaults.SOLVER["gradient_correction"]
    smoothing_length: str = defaults.SOLVER["smoothing_length"]
    h_min_factor: float = defaults.SOLVER["h_min_factor"]
    h_max_factor: float = defaults.SOLVER["h_max_factor"]
    contact: str = defaults.SOLVER["contact"]
    contact_friction: float = defaults.SOLVER["contact_friction"]
    artificial_stress_exponent: float = defaults.SOLVER["artificial_stress_exponent"]
    av_alpha: float = defaults.SOLVER["av_alpha"]
    av_beta: float = defaults.SOLVER["av_beta"]
    fixed_dt: Optional[float] = defaults.SOLVER["fixed_dt"]
    max_steps: Optional[int] = defaults.SOLVER["max_steps"]
    damage_interval: int = defaults.SOLVER["damage_interval"]
    dt_collapse_ratio: float = defaults.SOLVER["dt_collapse_ratio"]
    debris_density_ratio: float = defaults.SOLVER["debris_density_ratio"]
    energy_split: str = defaults.SOLVER["energy_split"]   # ENERGY_SPLITS (theory.md §5.1)
    temperature: str = defaults.SOLVER["temperature"]   # TEMPERATURE_MODELS (theory.md §3.6)


@dataclass
class SceneDescription:
    """Everything needed to set up a run. `output` is the parsed <output> element (or None)."""

    name: str
    solver: SolverSettings
    materials: dict                    # name -> Material
    bodies: list                       # [Body]
    boundaries: list = field(default_factory=list)  # [Boundary]
    output: object = None
    source: Optional[str] = None       # path of the scene file, if any
    resolved_xml: Optional[str] = None  # the scene as resolved (presets expanded, overrides applied)
    warnings: list = field(default_factory=list)  # [str] non-fatal remarks of the scene reader

    def particle_count(self) -> int:
        return int(sum(len(b.positions) for b in self.bodies))

    def replace_solver(self, **changes) -> "SceneDescription":
        return dataclasses.replace(self, solver=dataclasses.replace(self.solver, **changes))


# ---------------------------------------------------------------- output settings (<output>)

SLICE_TYPES = ("line", "plane", "box")
SLICE_POINT_COUNTS = {"line": 2, "plane": 3, "box": 4}   # corners that define each slice type
# the fields a slice may store -> physical dimension (units.py); all but "velocity" are scalars
FIELD_DIMENSIONS = {
    "density": "density", "pressure": "pressure",
    "velocity": "velocity", "velocity_x": "velocity", "velocity_y": "velocity",
    "velocity_z": "velocity", "velocity_magnitude": "velocity",
    "stress_xx": "pressure", "stress_yy": "pressure", "stress_zz": "pressure",
    "stress_xy": "pressure", "stress_yz": "pressure", "stress_xz": "pressure",
    "von_mises_stress": "pressure", "internal_energy": "specific_energy",
    "temperature": "temperature", "plastic_strain": "dimensionless", "failed": "dimensionless",
    "damage": "dimensionless",
    "beta": "dimensionless", "process": "dimensionless", "body": "dimensionless",
    "smoothing_length": "length",
}
SLICE_FIELDS = tuple(FIELD_DIMENSIONS)
SCALAR_FIELDS = tuple(f for f in FIELD_DIMENSIONS if f != "velocity")


@dataclass
class ParticleOutput:
    """<particles>: write every particle's state every `every` seconds."""

    every: float


@dataclass
class FrameSpec:
    """<frames>: a rendered image of the particles coloured by `field`, every `every` seconds.

    `range` = (low, high) of the colour map in SI units of the field, None = automatic.
    `camera`/`look_at` [m]: None = chosen by the renderer from the scene's extent.
    `section`: normal of a cutting plane through `section_point` (default `look_at`); only
    particles on the side the normal points to are drawn (as for symmetry planes: the normal
    points into the kept side), so a camera on the other side sees the cut. None = no cut.
    `failed`: "grey" draws failed particles dark grey and leaves them out of the automatic
    range; "field" colours them by the field like the others (a debris cloud, where every
    particle has failed).
    `renderer`: "splat" draws the particles with Taichi kernels on the simulation's device
    (output/rasterise.py; no Vulkan needed), "ggui" with GGUI on Vulkan (software Vulkan
    without a GPU); the same picture."""

    name: str
    every: float
    field: str = defaults.FRAMES["field"]
    range: Optional[tuple] = None
    width: int = defaults.FRAMES["width"]
    height: int = defaults.FRAMES["height"]
    camera: Optional[tuple] = None
    look_at: Optional[tuple] = None
    up: tuple = defaults.FRAMES["up"]
    fov: float = defaults.FRAMES["fov"]
    section: Optional[tuple] = None
    section_point: Optional[tuple] = None
    failed: str = defaults.FRAMES["failed"]   # grey | field (FAILED_DRAWINGS)
    renderer: str = defaults.FRAMES["renderer"]   # splat | ggui (FRAME_RENDERERS)


@dataclass
class SliceSpec:
    """<slice>: fields interpolated onto probe points (theory.md §9.1) every `every` seconds.

    line: points = (start, end), resolution = (N,); plane: three corners (origin, end of
    the first edge, end of the second edge), (N, M); box: four corners (origin and the ends of
    three edges), (N, M, L). Points in metres."""

    name: str
    type: str
    points: tuple
    resolution: tuple
    fields: tuple
    every: float


@dataclass
class OutputSettings:
    """<output>: where and how often to write. `every` is the default period of the children."""

    dir: str
    every: float
    checkpoint_every: Optional[float] = None
    particles: Optional[ParticleOutput] = None
    frames: list = field(default_factory=list)    # [FrameSpec]
    slices: list = field(default_factory=list)    # [SliceSpec]
