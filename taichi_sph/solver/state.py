"""Particle state: Taichi ndarrays sized from the scene at set-up.

Ndarrays (not fields) are passed to kernels as arguments, so a scene of another size reuses the
compiled kernels. Arrays are grouped as in SWIFT: the hot set read by the pair loop, the rest of
the per-particle state, the start-of-step copy used by the integrator, the rates the pair loop
writes, and scratch space for reordering particles into cell order. A sort gathers each array
into the scratch array of its kind and swaps the two, so the attribute names always give the
current arrays (look them up at use; do not keep a reference across steps). Between a sort and
the next one the scratch arrays hold the pair loop's per-particle inputs (`pair_inputs`).
"""

import math

import numpy as np
import taichi as ti

from taichi_sph.solver import materials, runtime

# Vector element types are made at allocation time: a type made at import would keep the
# precision Taichi had then. Kernels annotate vector arrays without dtype for the same reason.

# name -> (kind, group); kind: 'f' float, 'i' int32, 'v3', 'v6' vectors, 'slopes' a matrix of
# slope_rows x 3 (slope_rows below)
LAYOUT = {
    # hot: read by the pair loop for neighbours
    "position": ("v3", "hot"),
    "velocity": ("v3", "hot"),
    "density": ("f", "hot"),
    "mass": ("f", "hot"),
    "pressure": ("f", "hot"),
    "deviatoric_stress": ("v6", "hot"),
    "sound_speed": ("f", "hot"),          # bulk sound speed c
    "smoothing_length": ("f", "hot"),
    "material": ("i", "hot"),
    "failed": ("i", "hot"),
    "beta": ("f", "hot"),                 # hybrid blending coefficient (per particle)
    # the slopes of the Riemann term's linear reconstruction (theory.md §5.5, slopes.py) from the
    # last rate evaluation: the velocity gradient L (L[a, b] = dU_a/dx_b) on rows 0-2 and, when
    # the tractions are reconstructed too, the stress components' gradients on rows 3-8 (a 9x3
    # matrix; else 3x3). One array, not several: compute_rates must stay under the Vulkan limit
    # on array arguments (docs/taichi-notes.md)
    "slopes": ("slopes", "hot"),
    # cold: the rest of the state
    "internal_energy": ("f", "cold"),
    "plastic_strain": ("f", "cold"),
    # damage D of theory.md §4 (0 at the start, never decreasing; failure at D >= 1)
    "damage": ("f", "cold"),
    # the plastic increments d eps_p summed since the last nonlocal damage average (every step's
    # with damage_interval 1, damage.py): the average reads it for neighbours, halo copies
    # included, so it travels with the particles
    "plastic_strain_increment": ("f", "cold"),
    "body": ("i", "cold"),
    "particle_id": ("i", "cold"),
    "process": ("i", "cold"),             # owner process (parallel/distributed.py); 0 in a single-process run
    # equivalent strain rate sqrt(2/3 e':e') for Johnson-Cook, written by the pair loop and read
    # by the constitutive update and by the next evaluation's pair_inputs (after the sort): so
    # it follows the particles when they are sorted
    "strain_rate": ("f", "cold"),
    # specific plastic work w_p = int sigma_eq d eps_p / rho [J/kg] (theory.md §3.5, §9.2: the
    # energy budget's plastic work, sum m w_p), and the thermal energy e_T = c_v (T - T_room)
    # [J/kg] the temperature is made of (materials.temperature: c_v (T0 - T_room) + chi w_p under
    # <solver temperature="plastic-work">, e under "internal-energy")
    "plastic_work": ("f", "cold"),
    "thermal_energy": ("f", "cold"),
    # start of step (predictor-corrector)
    "position_start": ("v3", "start"),
    "velocity_start": ("v3", "start"),
    "density_start": ("f", "start"),
    "internal_energy_start": ("f", "start"),
    "deviatoric_stress_start": ("v6", "start"),
    # rates written by the pair loop
    "density_rate": ("f", "rate"),
    "acceleration": ("v3", "rate"),
    "internal_energy_rate": ("f", "rate"),
    "deviatoric_stress_rate": ("v6", "rate"),
    # nonlocal average of plastic_strain_increment (damage.py), written and read in one step
    "plastic_strain_increment_average": ("f", "rate"),
    "neighbour_count": ("i", "rate"),
    # the slopes of this evaluation, copied to slopes once every particle's pairs are done
    "slopes_new": ("slopes", "rate"),
}
# the array each kind is gathered into by a sort. The one 'slopes' array that is sorted uses the
# 'slopes' rate array: rates are recomputed after a sort, so it is free then (and no scratch
# array of 9 or 27 floats per particle is allocated for it)
SCRATCH = {"f": "scratch_f", "i": "scratch_i", "v3": "scratch_v3", "v6": "scratch_v6",
           "slopes": "slopes_new"}


def slope_rows(settings) -> int:
    """Rows of each particle's slopes (slopes.py): 9, the velocity gradient and the stress
    gradient, when the Riemann term reconstructs the tractions (solver reconstruction=
    "linear-stress" in the riemann or hybrid scheme, theory.md §5.5); else 3, the velocity
    gradient alone."""
    stress = settings.reconstruction == "linear-stress" and settings.scheme in ("riemann", "hybrid")
    return 9 if stress else 3


def element_type(kind, rows: int = 3):
    """Element type of an array kind under the current Taichi precision (`rows`: of a 'slopes'
    matrix, slope_rows)."""
    fp = ti.lang.impl.get_runtime().default_fp
    return {"f": fp, "i": ti.i32, "v3": ti.types.vector(3, fp), "v6": ti.types.vector(6, fp),
            "slopes": ti.types.matrix(rows, 3, fp)}[kind]


class ParticleState:
    """All per-particle arrays of one run (`n` particles)."""

    def __init__(self, n: int, artificial_stress: bool = False, rows: int = 3):
        if n <= 0:
            raise ValueError("a simulation needs at least one particle")
        self.n = n
        self.slope_rows = rows                # of the slopes (slope_rows)
        for name, (kind, _) in LAYOUT.items():
            setattr(self, name, runtime.ndarray(element_type(kind, rows), n))
        for kind, name in SCRATCH.items():
            if name not in LAYOUT:
                setattr(self, name, runtime.ndarray(element_type(kind, rows), n))
        # shear yield stress k of the pair loop (schemes.pair_inputs), recomputed after each sort
        self.shear_strength = runtime.ndarray(element_type("f"), n)
        # particle size d = (m/rho)^(1/3) of the touching test (theory.md §6), likewise
        self.particle_size = runtime.ndarray(element_type("f"), n)
        # artificial stress tensor R_i (Gray, Monaghan & Swift 2001): only allocated when used
        self.artificial_stress = runtime.ndarray(element_type("v6"), n if artificial_stress else 1)

    def reordered(self):
        """(name, scratch name) of the arrays that follow the particles when they are sorted by
        cell. Rates are recomputed after the sort, so they are not moved."""
        for name, (kind, group) in LAYOUT.items():
            if group != "rate":
                yield name, SCRATCH[kind]

    def swap(self, name: str, scratch_name: str):
        """Exchange an array with the scratch array of its kind (after gathering into it)."""
        array = getattr(self, name)
        setattr(self, name, getattr(self, scratch_name))
        setattr(self, scratch_name, array)

    def pair_inputs(self):
        """Per-particle values of the pair loop (schemes.pair_inputs) live in the scratch arrays,
        which are free between the sort of one rate evaluation and the next:
        (Cauchy stress sigma as v6, (Z_l, Z_t, V = m/rho) as v3, 1/rho^2)."""
        return self.scratch_v6, self.scratch_v3, self.scratch_f

    def nbytes(self) -> int:
        """Bytes held by all arrays (state, rates, scratch)."""
        return state_bytes(self.n, np.dtype(runtime.float_dtype()).itemsize,
                           bool(self.artificial_stress.shape[0] == self.n), self.slope_rows)


SHAPES = {"f": (), "i": (), "v3": (3,), "v6": (6,), "slopes": (3, 3)}   # per particle, NumPy's
COMPONENTS = {kind: int(np.prod(shape)) for kind, shape in SHAPES.items()}   # scalars per particle


def particle_argpack(names):
    """A ti.types.argpack of the ParticleState arrays `names` (LAYOUT keys), each member an
    ndarray annotated from its LAYOUT kind: scalar float, i32, or a vector or matrix element
    (left unannotated: its type is made at allocation, in the run's precision). The kernels'
    argument packs of particle arrays are built here, so a member's type has one home."""
    members = {}
    for name in names:
        kind = LAYOUT[name][0]
        if kind == "f":
            members[name] = ti.types.ndarray(dtype=float, ndim=1)
        elif kind == "i":
            members[name] = ti.types.ndarray(dtype=ti.i32, ndim=1)
        else:
            members[name] = ti.types.ndarray(ndim=1)
    return ti.types.argpack(**members)


def shape_of(kind: str, rows: int = 3) -> tuple:
    """SHAPES[kind], a 'slopes' matrix with `rows` rows (slope_rows)."""
    return (rows, 3) if kind == "slopes" else SHAPES[kind]


def state_bytes(n: int, float_bytes: int, artificial_stress: bool, rows: int = 3) -> int:
    """Bytes of a ParticleState of `n` particles (LAYOUT, scratch, shear strength, particle size, artificial
    stress: n or 1 elements) with floats of `float_bytes` (4 for f32, 8 for f64)."""
    components = dict(COMPONENTS, slopes=3 * rows)
    size = {kind: count * (4 if kind == "i" else float_bytes) for kind, count in components.items()}
    total = sum(size[kind] for kind, _ in LAYOUT.values())
    total += sum(size[kind] for kind, name in SCRATCH.items() if name not in LAYOUT)
    total += 2 * size["f"]                                # shear_strength, particle_size
    return total * n + size["v6"] * (n if artificial_stress else 1)


def reference_smoothing_length(settings, body) -> float:
    """h0 = h_factor dx of a body [m] (theory.md §2.2): every particle's initial h, and the
    reference the adaptive h follows (theory.md §2.5)."""
    return settings.h_factor * body.dx


def initial_arrays(scene, material_names, keep: np.ndarray | None = None,
                   fixed_rows: dict | None = None) -> dict:
    """Every per-particle array (LAYOUT) of the initial state of `scene`, host side: all the
    scene's particles, in body order (slot == particle id), or only those where the boolean
    mask `keep` (over particle ids) is true (a decomposed run's process: it never builds the
    arrays of the others). `material_names`: the material of each table row (Model);
    `fixed_rows`: the row of each material's particles held at rest (Model.fixed_rows)."""
    settings = scene.solver
    arrays = {name: [] for name in ("position", "velocity", "mass", "density", "smoothing_length",
                                    "material", "body", "internal_energy", "thermal_energy",
                                    "deviatoric_stress")}
    first = 0
    for index, body in enumerate(scene.bodies):
        total_b = len(body.positions)
        mine = slice(None) if keep is None else keep[first:first + total_b]
        first += total_b
        count = total_b if keep is None else int(np.count_nonzero(mine))
        m = scene.materials[body.material]
        arrays["position"].append(
            np.asarray(body.positions, dtype=np.float64).reshape(total_b, 3)[mine])
        if body.velocities is not None:
            arrays["velocity"].append(
                np.asarray(body.velocities, dtype=np.float64).reshape(total_b, 3)[mine])
        else:
            arrays["velocity"].append(np.tile(np.asarray(body.velocity, dtype=np.float64), (count, 1)))
        if body.fixed is not None:             # held at rest from the start
            arrays["velocity"][-1][np.asarray(body.fixed, dtype=bool)[mine]] = 0.0
        arrays["mass"].append(np.full(count, m.density * body.dx ** 3))
        arrays["density"].append(np.full(count, m.density))
        arrays["smoothing_length"].append(np.full(count, reference_smoothing_length(settings, body)))
        rows = np.full(total_b, material_names.index(body.material), np.int32)
        if body.fixed is not None and fixed_rows:
            rows[np.asarray(body.fixed, dtype=bool)] = fixed_rows[body.material]
        arrays["material"].append(rows[mine])
        arrays["body"].append(np.full(count, index, np.int32))
        energy = 0.0
        if body.temperature is not None and math.isfinite(m.specific_heat):
            energy = materials.energy_at_temperature(m, body.temperature)
        arrays["internal_energy"].append(np.full(count, energy))
        arrays["thermal_energy"].append(np.full(count, energy))   # T0 in either model
        stress = np.zeros((count, 6)) if body.deviatoric_stress is None else \
            np.asarray(body.deviatoric_stress, dtype=np.float64).reshape(total_b, 6)[mine]
        arrays["deviatoric_stress"].append(stress)
    values = {name: np.concatenate(parts) for name, parts in arrays.items()}
    ids = np.arange(scene.particle_count(), dtype=np.int32)
    values["particle_id"] = ids if keep is None else ids[keep]
    total = len(values["particle_id"])
    values["beta"] = np.full(total, settings.beta_min if settings.beta_mode == "adaptive"
                             else settings.beta)
    for name, (kind, _) in LAYOUT.items():
        if name not in values:
            values[name] = np.zeros((total,) + shape_of(kind, slope_rows(settings)),
                                    dtype=np.int32 if kind == "i" else np.float64)
    return values
