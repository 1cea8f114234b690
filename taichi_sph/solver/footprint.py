"""How big a run will be, known before any particle exists: the particle count
estimated from the geometry and dx, the host and device memory that count needs, what this
machine has, and the refusal (exit 2) when it does not fit or cannot be indexed.

    estimate = scene_footprint(load_scene(path, ..., generate=False), stage="run", arch="cpu")
    admit(estimate, allow_large=False)     # InputError when it does not fit / cannot be indexed
    print(describe(estimate))              # the one line printed on start

A body's volume is measured by testing stratified random points of its bounding box (clipped
by the symmetry planes that cut it) against the body itself (geometry.inside_body, so unions,
subtractions, intersections and every primitive kind count as the lattice fill does). The cost
is fixed (defaults.FOOTPRINT["volume_samples"] points per body) whatever dx is. Particles =
volume / dx^3; the lattice's rounding at surfaces makes the real count differ by a fraction
of one layer per face.
"""
from __future__ import annotations

import math
import os
import subprocess
from dataclasses import dataclass, field

import numpy as np

from taichi_sph.scene import defaults, geometry
from taichi_sph.errors import InputError

GIB = float(1 << 30)
INT32_INDICES = 2 ** 31  # Taichi indexes ndarrays with int32 (taichi-notes.md): elements < 2^31


@dataclass
class Footprint:
    """The size of a run: particles per body and the memory they need [bytes]."""

    source: str                   # the scene file (or case) named in the messages
    spacings: list                # the bodies' dx [m]
    body_particles: dict          # body name -> particle count (estimated, or exact for a case)
    stage: str                    # "run", "preview" or "generate"
    arch: str                     # the --arch asked for
    host_bytes: float             # host memory beside the particle arrays
    device_bytes: float           # the particle and grid arrays (Simulation.memory_bytes())
    exact: bool = False           # counts read from a generated case, not estimated
    available_host: float | None = None      # MemAvailable (None: not known)
    available_device: float | None = None    # GPU memory (None: not known, or the CPU's = host)
    notes: list = field(default_factory=list)
    slope_rows: int = 3           # rows of each particle's slopes (state.slope_rows)

    @property
    def particles(self) -> float:
        return float(sum(self.body_particles.values()))

    @property
    def on_cpu(self) -> bool:
        return self.arch == "cpu"

    @property
    def needs_device(self) -> bool:
        return self.stage != "generate"      # generate writes particles, allocates no arrays

    @property
    def host_total(self) -> float:
        """Host memory needed: on the CPU the particle arrays live in host memory too."""
        return self.host_bytes + (self.device_bytes if self.on_cpu and self.needs_device else 0.0)


# ---------------------------------------------------------------- particles from the geometry

def keep_planes(scene) -> list:
    """The symmetry planes of a scene description as geometry.Planes (the kept half-spaces)."""
    return [geometry.Plane(np.asarray(b.point, float), np.asarray(b.normal, float))
            for b in scene.boundaries if b.type == "symmetry"]


def _clipped_bounds(primitives, planes) -> tuple:
    """The body's world bounding box, cut by the planes normal to a world axis."""
    low, high = (np.array(v, dtype=float) for v in geometry.body_bounds(primitives))
    for plane in planes:
        axis = int(np.argmax(np.abs(plane.normal)))
        if abs(plane.normal[axis]) > 1.0 - 1e-9:
            if plane.normal[axis] > 0:
                low[axis] = max(low[axis], plane.point[axis])
            else:
                high[axis] = min(high[axis], plane.point[axis])
    return low, high


def body_volume(primitives, planes=(), samples: int | None = None,
                seed: int | None = None) -> float:
    """Volume [m^3] of a body (its primitives combined in order) inside the kept half-spaces,
    from stratified random points of its bounding box: one point in each of about `samples`
    near-cubic cells."""
    samples = samples or defaults.FOOTPRINT["volume_samples"]
    seed = defaults.FOOTPRINT["sample_seed"] if seed is None else seed
    low, high = _clipped_bounds(primitives, planes)
    extent = high - low
    if np.any(extent <= 0.0):
        return 0.0
    cell = (float(np.prod(extent)) / samples) ** (1.0 / 3.0)
    counts = np.maximum(1, np.round(extent / cell)).astype(np.int64)
    while int(np.prod(counts)) > 2 * samples:       # a very flat box: keep the cost bounded
        counts = np.maximum(1, counts // 2)
    index = np.indices(counts, dtype=np.float64).reshape(3, -1).T
    points = np.random.default_rng(seed).random(index.shape)
    points += index
    points *= extent / counts
    points += low
    inside = geometry.inside_body(primitives, points)
    for plane in planes:
        inside &= (points - plane.point) @ plane.normal > 0.0
    return float(np.prod(extent)) * float(np.count_nonzero(inside)) / len(points)


def body_primitives(scene) -> list:
    """[(body name, [geometry.Primitive])] of a scene read with load_scene(generate=False),
    rebuilt from its resolved XML (which the reader has checked: every value explicit, SI)."""
    from taichi_sph.scene.elements import build_primitive, check_node
    from taichi_sph.scene.xml_tree import Problems, parse_xml
    root = parse_xml(scene.resolved_xml, scene.source)
    problems = Problems(scene.source)
    bodies = []
    for node in root.children_named("body"):
        primitives = [build_primitive(child, check_node(child, problems), problems, index == 0)
                      for index, child in enumerate(node.children)]
        bodies.append((node.attrib["name"], primitives))
    problems.raise_if_any()
    return bodies


def estimate_particles(scene) -> dict:
    """Body name -> estimated particle count, from the geometry alone (no lattice)."""
    planes = keep_planes(scene)
    dx_of = {body.name: body.dx for body in scene.bodies}
    return {name: _per_cell(body_volume(primitives, planes), dx_of[name])
            for name, primitives in body_primitives(scene)}


def _per_cell(volume: float, dx: float) -> float:
    """volume / dx^3, inf when dx^3 underflows (an absurd dx must not divide by zero)."""
    cell = dx ** 3
    return volume / cell if cell > 0 else (math.inf if volume > 0 else 0.0)


# ---------------------------------------------------------------- bytes per particle

def float_bytes(precision: str) -> int:
    return 8 if precision == "f64" else 4


def device_bytes(particles: float, precision: str, artificial_stress: bool,
                 nonlocal_damage: bool = False, slope_rows: int = 3) -> float:
    """Device memory [bytes] of a single-process Simulation of `particles` particles: what its
    memory_bytes() reports (particle arrays of state.py + the neighbour grid, + the nonlocal
    average's cell lists where a material has a failure length)."""
    from taichi_sph.solver.damage import average_bytes
    from taichi_sph.solver.neighbours import cell_capacity, grid_bytes
    from taichi_sph.solver.state import state_bytes
    if not math.isfinite(particles):
        return math.inf
    n = int(math.ceil(particles))
    return float(state_bytes(n, float_bytes(precision), artificial_stress, slope_rows)
                 + grid_bytes(n, cell_capacity(n)) + (average_bytes(n) if nonlocal_damage else 0))


def host_bytes(particles: float, stage: str) -> float:
    """Peak host memory [bytes] of generation (and, for a run or preview, of the set-up), not
    counting the device arrays (defaults.FOOTPRINT: the measurements)."""
    settings = defaults.FOOTPRINT
    per_particle = settings["host_bytes_per_particle_" + ("generation" if stage == "generate"
                                                          else "setup")]
    return settings["host_fixed_bytes"] + per_particle * particles


def state_slope_rows(settings) -> int:
    """state.slope_rows, imported when needed (this module does not import Taichi)."""
    from taichi_sph.solver.state import slope_rows
    return slope_rows(settings)


def largest_index(particles: float, slope_rows: int = 3) -> float:
    """The largest int32 index space a run of `particles` particles allocates: the scalars of
    its widest per-particle array (the slopes, 3x3 or 9x3 (state.slope_rows); a vector ndarray
    is indexed per scalar, and past 2^31 Taichi 1.7.4 warns and crashes, measured)."""
    from taichi_sph.solver.state import COMPONENTS, LAYOUT
    components = dict(COMPONENTS, slopes=3 * slope_rows)
    widest = max(components[kind] for kind, _ in LAYOUT.values())
    return int(math.ceil(particles)) * widest if math.isfinite(particles) else math.inf


# ---------------------------------------------------------------- what the machine has

def _read_number(path: str) -> float | None:
    try:
        with open(path) as f:
            text = f.read().split()[0]
    except (OSError, IndexError):
        return None
    return None if text == "max" else float(text)


def available_host_bytes() -> float | None:
    """Host memory this process may still take: MemAvailable (/proc/meminfo, else the free
    pages of os.sysconf), less where a control group's limit leaves less."""
    available = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    available = float(line.split()[1]) * 1024.0
    except OSError:
        pass
    if available is None:
        try:
            available = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            return None
    for limit, usage in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                         ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                          "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        cap, used = _read_number(limit), _read_number(usage)
        if cap is not None and used is not None and cap < 1 << 60:
            available = min(available, max(cap - used, 0.0))
    return available


def available_device_bytes(arch: str) -> float | None:
    """Free memory of the GPU a run on `arch` gets: for cuda (and gpu, which takes CUDA first)
    what nvidia-smi reports for the first visible device; else defaults.FOOTPRINT
    ["gpu_memory_bytes"] (None: not known). The CPU's device memory is host memory: None."""
    if arch == "cpu":
        return None
    if arch in ("cuda", "gpu"):
        device = os.environ.get("CUDA_VISIBLE_DEVICES", "0").split(",")[0].strip() or "0"
        try:
            result = subprocess.run(["nvidia-smi", "--query-gpu=memory.free", "-i", device,
                                     "--format=csv,noheader,nounits"], capture_output=True,
                                    text=True, timeout=defaults.FOOTPRINT["nvidia_smi_timeout"])
            if result.returncode == 0:
                return float(result.stdout.split()[0]) * (1 << 20)   # MiB
        except (OSError, subprocess.SubprocessError, ValueError, IndexError):
            pass
    return defaults.FOOTPRINT["gpu_memory_bytes"]


# ---------------------------------------------------------------- the estimate and the verdict

def case_counts(case_dir) -> dict:
    """Body name -> particles of a generated case (CASE/particles.h5), without reading them."""
    import h5py
    from pathlib import Path
    path = Path(case_dir) / "particles.h5"
    try:
        with h5py.File(path, "r") as f:
            return {name: int(f["bodies"][name]["position"].shape[0]) for name in f["bodies"]}
    except (OSError, KeyError) as error:
        raise InputError([f"{path}: not a readable case file ({error})"]) from None


def make_footprint(source: str, spacings, body_particles: dict, stage: str, arch: str,
                   precision: str, artificial_stress: bool, exact: bool = False,
                   nonlocal_damage: bool = False, slope_rows: int = 3) -> Footprint:
    particles = float(sum(body_particles.values()))
    device = device_bytes(particles, precision, artificial_stress, nonlocal_damage, slope_rows)
    if arch != "cpu" and stage != "generate":
        device += defaults.FOOTPRINT["gpu_fixed_bytes"]
    return Footprint(source=source, spacings=list(spacings), body_particles=dict(body_particles),
                     stage=stage, arch=arch, host_bytes=host_bytes(particles, stage),
                     device_bytes=device, exact=exact, available_host=available_host_bytes(),
                     slope_rows=slope_rows,
                     available_device=None if stage == "generate" else available_device_bytes(arch))


def scene_footprint(scene, stage: str = "run", arch: str = "cpu",
                    precision: str | None = None, counts: dict | None = None) -> Footprint:
    """The footprint of a scene read with load_scene(generate=False): its particles estimated
    from the geometry, or `counts` (body name -> particles, exact: a generated case)."""
    body_particles = (estimate_particles(scene) if counts is None
                      else {body.name: counts.get(body.name, 0) for body in scene.bodies})
    return make_footprint(scene.source, [b.dx for b in scene.bodies], body_particles, stage,
                          arch, precision or scene.solver.precision,
                          bool(scene.solver.artificial_stress), exact=counts is not None,
                          nonlocal_damage=any(scene.materials[body.material].failure_length > 0.0
                                              for body in scene.bodies),
                          slope_rows=state_slope_rows(scene.solver))


def headline(estimate: Footprint) -> str:
    """'scenes/cube.xml at dx = 0.01 mm: about 2.5e9 particles'."""
    return (f"{estimate.source} at dx = {_spacing(estimate.spacings)}: "
            f"{'' if estimate.exact else 'about '}{format_count(estimate.particles)} particles")


def index_problem(estimate: Footprint) -> str | None:
    """Why a run of this size cannot be indexed (it would crash), or None."""
    if largest_index(estimate.particles, estimate.slope_rows) < INT32_INDICES:
        return None
    most = (INT32_INDICES - 1) // largest_index(1, estimate.slope_rows)
    return (f"{headline(estimate)}: more than a run can index (Taichi indexes an array with "
            f"int32: its widest per-particle array must stay under 2^31 elements, so at most "
            f"{format_count(most)} particles); use a coarser --dx")


def memory_shortfall(estimate: Footprint) -> str | None:
    """'needs ~A GiB host ...; this machine has C GiB host memory available' when the memory
    needed exceeds what is available (unknown amounts are not checked), else None."""
    short = []
    if estimate.available_host is not None and estimate.host_total > estimate.available_host:
        short.append(f"{gib(estimate.available_host)} GiB host memory available")
    if (estimate.needs_device and estimate.available_device is not None
            and estimate.device_bytes > estimate.available_device):
        short.append(f"{gib(estimate.available_device)} GiB free on the {estimate.arch} device")
    return f"needs {_needs(estimate)}; this machine has {' and '.join(short)}" if short else None


def problems(estimate: Footprint, allow_large: bool = False) -> list:
    """Why the run cannot go on: [message]. Too little memory is waived by `allow_large`;
    an index space past int32 is not (the run would crash)."""
    found = [index_problem(estimate)]
    shortfall = memory_shortfall(estimate)
    if shortfall and not allow_large:
        verb = "generate" if estimate.stage == "generate" else "run"
        found.append(f"{headline(estimate)}, {shortfall}; use a coarser --dx, or --allow-large "
                     f"to {verb} anyway")
    return [message for message in found if message]


def admit_indices(scene):
    """Raise InputError when the particles of `scene` (made already) are more than a run can
    index: the guard of every run, whatever made its particles (runner.run)."""
    counts = {body.name: len(body.positions) for body in scene.bodies}
    problem = index_problem(Footprint(scene.source, [b.dx for b in scene.bodies], counts, "run",
                                      "", 0.0, 0.0, exact=True,
                                      slope_rows=state_slope_rows(scene.solver)))
    if problem:
        raise InputError([problem])


def admit(estimate: Footprint, allow_large: bool = False):
    """Raise InputError (exit 2) unless the run fits this machine (see `problems`)."""
    found = problems(estimate, allow_large)
    if found:
        raise InputError(found)


def describe(estimate: Footprint) -> str:
    """The line printed on start: particles per body, memory needed and available."""
    count = (lambda n: str(int(n))) if estimate.exact else format_count
    bodies = ", ".join(f"{name} {count(n)}" for name, n in estimate.body_particles.items())
    have = [f"{gib(estimate.available_host)} GiB host"] if estimate.available_host else []
    if estimate.needs_device and not estimate.on_cpu:
        have.append(f"{gib(estimate.available_device)} GiB device" if estimate.available_device
                    else "device memory unknown (not checked)")
    return (f"{estimate.source}: {'' if estimate.exact else 'about '}"
            f"{count(estimate.particles)} particles ({bodies}) at dx = "
            f"{_spacing(estimate.spacings)}; needs {_needs(estimate)}"
            f"; available {', '.join(have) or 'unknown'}")


def _needs(estimate: Footprint) -> str:
    if not estimate.needs_device:
        return f"~{gib(estimate.host_total)} GiB host to generate"
    if estimate.on_cpu:
        return (f"~{gib(estimate.host_total)} GiB host (the cpu's ~{gib(estimate.device_bytes)} "
                f"GiB of particle arrays included)")
    return f"~{gib(estimate.host_total)} GiB host / ~{gib(estimate.device_bytes)} GiB device"


def gib(value: float) -> str:
    """Bytes as GiB, 2 significant digits ('0.013', '2.5', '830')."""
    return f"{float(f'{value / GIB:.2g}'):g}"


def format_count(value: float) -> str:
    """A count to 2 significant digits: '320', '55000', '2.5e9' ('inf' past floats)."""
    if not math.isfinite(value):
        return "inf"
    if value < 1e6:
        return str(int(float(f"{value:.2g}"))) if value >= 100 else str(int(round(value)))
    mantissa, exponent = f"{value:.1e}".split("e")
    return f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"


def _spacing(spacings) -> str:
    values = sorted(set(spacings))
    text = [f"{v * 1e3:.4g} mm" if v < 0.1 else f"{v:.4g} m" for v in values]
    return text[0] if len(text) == 1 else f"{text[0]} to {text[-1]}"
