"""The constant part of a run (warp.sim's builder -> model -> state): built once from the scene
description, on the device of the run, and never changed by a step. The particle arrays that
change every step are state.ParticleState; `Simulation` holds both, the grid and the clock."""
import numpy as np

from taichi_sph.errors import InputError
from taichi_sph.scene import defaults
from taichi_sph.scene.description import (GRADIENT_CORRECTIONS, INTEGRATORS, RECONSTRUCTIONS,
                                         SCHEMES, SMOOTHING_LENGTHS, TEMPERATURE_MODELS)
from taichi_sph.solver import boundaries, damage, materials, runtime, schemes
from taichi_sph.solver.state import reference_smoothing_length

# reconstruction (scene) -> the pair loop's `reconstruct` level (schemes.pair_rates)
RECONSTRUCTION_LEVELS = {"none": 0, "linear": 1, "linear-stress": 2}


def validate(scene):
    """Raise InputError listing every problem of `scene` that no run can start with."""
    settings = scene.solver
    problems = []
    if settings.scheme not in SCHEMES:
        problems.append(f"solver scheme: expected one of {', '.join(SCHEMES)}, got '{settings.scheme}'")
    if settings.integrator not in INTEGRATORS:
        problems.append(f"solver integrator: expected one of {', '.join(INTEGRATORS)}, "
                        f"got '{settings.integrator}'")
    if settings.gradient_correction not in GRADIENT_CORRECTIONS:
        problems.append(f"solver gradient_correction: expected one of "
                        f"{', '.join(GRADIENT_CORRECTIONS)}, got '{settings.gradient_correction}'")
    if settings.smoothing_length not in SMOOTHING_LENGTHS:
        problems.append(f"solver smoothing_length: expected one of {', '.join(SMOOTHING_LENGTHS)}, "
                        f"got '{settings.smoothing_length}'")
    elif settings.smoothing_length == "adaptive" and not (
            0.0 < settings.h_min_factor <= 1.0 <= settings.h_max_factor):
        problems.append(f"solver h_min_factor, h_max_factor: expected 0 < h_min_factor <= 1 <= "
                        f"h_max_factor, got {settings.h_min_factor:g}, {settings.h_max_factor:g}")
    if settings.temperature not in TEMPERATURE_MODELS:
        problems.append(f"solver temperature: expected one of {', '.join(TEMPERATURE_MODELS)}, "
                        f"got '{settings.temperature}'")
    interval = settings.damage_interval
    if isinstance(interval, bool) or not isinstance(interval, (int, np.integer)) or interval < 1:
        problems.append(f"solver damage_interval: expected an integer >= 1, got {interval!r}")
    if settings.reconstruction not in RECONSTRUCTIONS:
        problems.append(f"solver reconstruction: expected one of {', '.join(RECONSTRUCTIONS)}, "
                        f"got '{settings.reconstruction}'")
    if not scene.bodies or scene.particle_count() == 0:
        problems.append("the scene has no particles")
    for material in scene.materials.values():
        if not 0.0 <= material.taylor_quinney <= 1.0:   # theory.md §3.6: a share of the work
            problems.append(f"material '{material.name}' taylor_quinney: expected 0..1, got "
                            f"{material.taylor_quinney:g}")
    for body in scene.bodies:
        if body.material not in scene.materials:
            problems.append(f"body '{body.name}': unknown material '{body.material}'")
    problems += boundaries.validate(scene.boundaries)
    if problems:
        raise InputError(problems)
    if settings.beta_mode == "adaptive" and settings.scheme != "hybrid":
        raise ValueError(f"beta_mode 'adaptive' needs scheme 'hybrid', not '{settings.scheme}'")


class Model:
    """Solver settings, the scheme switches, the material table (materials.py's named
    columns), the boundary planes and mirror images (boundaries.py's named columns) and the
    scheme parameters (schemes.P_*), host and device copies. Needs an initialised runtime."""

    def __init__(self, scene, arch: str):
        validate(scene)
        settings = self.settings = scene.solver
        self.scheme_id = schemes.SCHEME_IDS[settings.scheme]
        self.adaptive_beta = settings.beta_mode == "adaptive"
        self.artificial_stress_on = bool(settings.artificial_stress)
        # the linear reconstruction of the Riemann term (riemann.py, slopes.py): 0 none, 1 the
        # velocities (needs L), 2 the velocities and the tractions (needs L and grad sigma)
        self.reconstruct = RECONSTRUCTION_LEVELS[settings.reconstruction] if self.scheme_id in (
            schemes.RIEMANN, schemes.HYBRID) else 0
        self.gradient_correction = settings.gradient_correction == "on"   # theory.md §2.4
        self.adaptive_smoothing = settings.smoothing_length == "adaptive"  # theory.md §2.5
        # T from the plastic work (theory.md §3.6), else from e (revision 2)
        self.plastic_heating = settings.temperature == "plastic-work"
        self.body_names = [b.name for b in scene.bodies]
        # h0 of each body: the initial h, and the reference of the adaptive one
        self.reference_smoothing_length_np = np.array(
            [reference_smoothing_length(settings, b) for b in scene.bodies], dtype=np.float64)
        self.material_names = sorted({b.material for b in scene.bodies})
        # a row more for each material with particles held at rest (<... fixed="true">): its
        # copy with materials.FIXED set, the row of those particles (state.initial_arrays)
        held = sorted({b.material for b in scene.bodies if b.fixed is not None and b.fixed.any()})
        self.fixed_rows = {name: len(self.material_names) + k for k, name in enumerate(held)}
        self.has_fixed = bool(held)
        self.materials = [scene.materials[name] for name in self.material_names + held]
        self.table_np = materials.material_table(
            self.materials, fixed=[False] * len(self.material_names) + [True] * len(held))
        self.nonlocal_damage = damage.check_failure_lengths(scene)  # warns when l < 2h
        # the batched CPU pair loop (pair_loop.py); 0: the unbatched (GPU) loop
        batch = defaults.NEIGHBOURS["cpu_pair_batch"] if arch in ("x64", "arm64") else 0
        pad = max(1, min(defaults.NEIGHBOURS["cpu_pair_pad"], batch))
        if batch % pad:
            raise ValueError("defaults.NEIGHBOURS: cpu_pair_batch must be a multiple of cpu_pair_pad")
        self.pair_batch = (batch, pad)
        self.table = runtime.upload(self.table_np)
        self.planes = runtime.upload(boundaries.plane_table(scene.boundaries))
        self.n_planes = len(scene.boundaries)
        images, self.n_images = boundaries.image_table(scene.boundaries)
        # pair_loop's image level: none, images, images with a wall of rule "mirror" (which
        # alone compile the mirror rule's test)
        self.image_level = 0 if self.n_images == 0 else 2 if any(
            b.type == "wall" and b.rule == "mirror" for b in scene.boundaries) else 1
        if self.image_level == 2 and arch not in ("x64", "arm64"):
            raise InputError([f"<boundary type='wall' rule='mirror'> runs on the CPU only: on "
                              f"{arch} its pressed-pair test is not verified (on Vulkan a "
                              f"kernel holding it disagreed with the CPU, docs/theory.md "
                              f"§7.3); use rule='contact' or --arch cpu"])
        self.images = runtime.upload(images)
        self.reference_smoothing_length = runtime.upload(self.reference_smoothing_length_np)
        self.params = runtime.upload(self.parameter_table())

    def parameter_table(self) -> np.ndarray:
        """The scheme parameters (schemes.P_*), host side."""
        settings = self.settings
        p = np.zeros(schemes.N_PARAMS)
        p[schemes.P_AV_ALPHA] = settings.av_alpha
        p[schemes.P_AV_BETA] = settings.av_beta
        p[schemes.P_AS_EXPONENT] = settings.artificial_stress_exponent
        p[schemes.P_AS_Q0] = 1.0 / settings.h_factor
        p[schemes.P_CONTACT_FRICTION] = settings.contact_friction
        p[schemes.P_ENERGY_OWN] = float(settings.energy_split == "own-stress")
        return p
