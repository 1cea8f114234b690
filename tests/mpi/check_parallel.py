"""Checks of a decomposed run, run under MPI by tests/test_parallel.py:

    mpirun -n 2 python tests/mpi/check_parallel.py f64 [constant|adaptive|nonlocal|interval|corrected]
    mpirun -n 2 python tests/mpi/check_parallel.py f32

(adaptive: the hybrid's adaptive beta, which is state and travels in the halo, and the adaptive
smoothing length of theory.md §2.5, whose largest h sets the halo width and the global grid
of every process; nonlocal: damage
with a failure length of 3 mm, wider than the kernel support, averaged over a halo exchanged
again after each step's last constitutive update; interval: the same with the average every
third step (damage_interval 3, over the plastic increments summed since the last one, which
migrate with their particles); corrected: the kernel-gradient correction of
theory.md §2.4, whose moment matrix sums over the halo and the mirror images.)

Every process steps a DistributedSimulation and, beside it, a single-process Simulation of
the same scene, and asserts after every step that its own particles are bitwise equal to the
same particles of the single-process run (every array of state.LAYOUT, neighbour counts
included: the halo exchange found every pair the single-process search finds), with the same
global time step; that particles migrated between processes (with all their fields: equality
covers them) and the boxes were re-cut on the way; that the conserved totals agree to
round-off of the summation order; that the merged state on process 0 is the single-process
state (gathered whole, and one array at a time as the particle dumps and checkpoints are
written); that the merged outputs are the single-process ones: slices to the round-off of
their reordered sums, frames the same particles (each drawn once, with the same value), the
per-body totals of summary.json; and that the generator's per-process files cover every
particle once and load back.
Prints "parallel checks passed" on process 0."""
import sys
import tempfile

import numpy as np
from mpi4py import MPI

sys.path.insert(0, __file__.rsplit("/", 2)[0])  # tests/ for conftest's helpers
from conftest import box_lattice, elastic_material, scene  # noqa: E402

from taichi_sph.output import frames, files as output, slices  # noqa: E402
from taichi_sph.parallel import distributed as parallel, process_output as parallel_output
from taichi_sph.runs import runner
from taichi_sph.scene.description import Body, Boundary, Material  # noqa: E402
from taichi_sph.solver.simulation import Simulation  # noqa: E402
from taichi_sph.solver.state import LAYOUT  # noqa: E402

comm = MPI.COMM_WORLD
precision = sys.argv[1] if len(sys.argv) > 1 else "f64"
mode = sys.argv[2] if len(sys.argv) > 2 else "constant"
beta_mode = "adaptive" if mode == "adaptive" else "constant"
failure_length = 3.0e-3 if mode in ("nonlocal", "interval") else 0.0   # l > 2h = 2.6 mm: its own halo
STEPS = 60


def impact_scene():
    """A steel-like block at 1.5 km/s on a plate, half model (symmetry plane x = 0), elastic-
    plastic with failure, hybrid scheme with reconstruction: every code path of the pair loop."""
    dx = 1.0e-3
    steel = Material(name="steel", density=7850.0, eos="murnaghan", bulk_modulus=160e9,
                     murnaghan_n=4.0, shear_modulus=80e9, strength="von-mises",
                     yield_stress=1.0e9, failure_strain=0.05 if failure_length else 0.3,
                     failure_length=failure_length)
    plate = Body("plate", "steel", box_lattice([3e-3, 0, -3e-3], [6e-3, 10e-3, 6e-3], dx), dx,
                 role="target")
    fragment = Body("fragment", "steel", box_lattice([1.5e-3, 0, 2.1e-3], [3e-3, 4e-3, 4e-3], dx),
                    dx, velocity=(0.0, 0.0, -1500.0), role="projectile")
    return scene([plate, fragment], [steel],
                 boundaries=[Boundary(type="symmetry", point=(0, 0, 0), normal=(1, 0, 0))],
                 precision=precision, scheme="hybrid", end_time=1e-3, beta_mode=beta_mode,
                 gradient_correction="on" if mode == "corrected" else "off",
                 smoothing_length="adaptive" if mode == "adaptive" else "constant",
                 damage_interval=3 if mode == "interval" else 1,
                 **({"beta_gain": 20.0} if beta_mode == "adaptive" else {}))


def check(condition, message):
    if not condition:
        print(f"process {comm.Get_rank()}: FAILED: {message}", file=sys.stderr, flush=True)
        comm.Abort(1)


description = impact_scene()
# re-cut often (at any imbalance); no spare particle slots, so that the halo and every arrival
# of migrants grow the arrays
distributed = parallel.DistributedSimulation(description, comm, settings={
    "rebalance_every": 7, "rebalance_imbalance": 1.0, "capacity_factor": 1.0,
    "capacity_extra": 0})
reference = Simulation(description)
first_owner = {int(i): comm.Get_rank() for i in distributed.read_state()["particle_id"]}
for step in range(STEPS + 1):
    if step:
        distributed.step()
        reference.step()
    check(distributed.dt == reference.dt, f"step {step}: dt {distributed.dt} != {reference.dt}")
    mine = distributed.read_state()
    full = reference.read_state()
    ids = mine["particle_id"]
    for name in LAYOUT:
        if name == "process":
            continue
        check(np.array_equal(mine[name], full[name][ids]), f"step {step}: {name} differs")
    check(np.all(mine["neighbour_count"] > 0), "an owned particle without neighbours")
counts = comm.allgather(len(mine["particle_id"]))
check(sum(counts) == reference.n, f"owned counts {counts} do not add up to {reference.n}")
every_id = np.concatenate(comm.allgather(mine["particle_id"]))
check(np.array_equal(np.sort(every_id), np.arange(reference.n)), "a particle owned twice or never")
moved = sum(comm.allgather(sum(first_owner.get(int(i), -1) != comm.Get_rank() for i in ids)))
check(moved > 0, "no particle migrated: the check does not exercise migration")
check(distributed.rebalances > 0, "the boxes were never re-cut")
if beta_mode == "adaptive":
    check(max(comm.allgather(float(mine["beta"].max()))) > 0.2, "adaptive beta never rose")
    check(distributed.max_smoothing_length == reference.max_smoothing_length > 1.3e-3 * 1.001,
          "the largest h did not grow (or differs from the single process's)")
if mode == "corrected":
    check(distributed.model.gradient_correction and reference.model.gradient_correction,
          "the gradient correction is not on")
if failure_length:
    # damage on both processes (the plate and fragment are cut across the impact zone), and
    # the averages needed other processes' particles (the refreshed halo was not empty)
    damaged = comm.allgather(int(np.count_nonzero(mine["damage"] > 0)))
    check(min(damaged) > 0, f"damaged particles per process {damaged}: the average is not tested "
          "across the process boundary")
    check(distributed.average_halo_particles > 0, "the halo of the nonlocal average was empty")
    check(max(comm.allgather(int(np.count_nonzero(mine["failed"])))) > 0, "nothing failed")
# the arrays started with exactly the initially owned particles; the halo needed more
check(distributed.capacity > len(first_owner), "the particle arrays never grew")
total, single = distributed.diagnostics(), reference.diagnostics()
for key in ("kinetic_energy", "internal_energy", "energy"):
    check(abs(total[key] - single[key]) <= 1e-12 * abs(single["energy"]), f"{key} differs")
check(np.allclose(total["momentum"], single["momentum"], rtol=0, atol=1e-12 * np.linalg.norm(
    single["momentum"])), "momentum differs")
merged = distributed.gather_state()
if comm.Get_rank() == 0:
    full = reference.read_state()
    for name in LAYOUT:
        if name != "process":
            check(np.array_equal(merged[name], full[name]), f"merged {name} differs")
    check(set(np.unique(merged["process"])) == set(range(comm.Get_size())), "process field")
# the merged outputs: collective on every process, compared on process 0
collected = dict(distributed.collect(output.PARTICLE_FIELDS))
probes = slices.probe_points(type("Spec", (), {"points": [[-1e-3, 0, -7e-3], [7e-3, 0, -7e-3],
                                                          [-1e-3, 0, 7e-3]], "type": "plane",
                                               "resolution": (17, 23)})())
fields = ("density", "velocity", "von_mises_stress", "temperature", "plastic_strain",
          "smoothing_length")
sampled = slices.Sampler(distributed, probes).sample(distributed, fields)
bodies = runner.body_totals(distributed)
view = frames.View(np.array([-30e-3, -40e-3, 25e-3]), np.zeros(3), np.array([0.0, 0.0, 1.0]), 30.0,
                   np.array([0.0, 1.0, 0.0]), np.zeros(3))


def drawn_particles(renderer, cull):
    """(position, value) of the drawn slots, as rows sorted lexicographically."""
    drawn = renderer.prepare("velocity_z", view, cull=cull)
    if drawn is None:
        return None
    flag = renderer.flag.to_numpy()[:drawn.slots]
    rows = np.column_stack([renderer.position.to_numpy()[:drawn.slots],
                            renderer.value.to_numpy()[:drawn.slots]])[flag >= 0]
    return rows[np.lexsort(rows.T[::-1])], drawn.low, drawn.high


renderer = frames.ParticleRenderer(distributed)
pictures = [drawn_particles(renderer, cull) for cull in (False, True)]
if comm.Get_rank() == 0:
    full = reference.read_state()
    for name, array in collected.items():
        if name != "process":
            check(np.array_equal(array, full[name]), f"collected {name} differs")
    # f64: a reordered f64 sum of <= a few hundred terms (<= ~1e-13 relative); f32: the kernel
    # sums are f32 (a reordered f32 sum: <= ~1e-5 relative), added in f64
    tolerance = 1e-12 if precision == "f64" else 1e-5
    single = slices.Sampler(reference, probes).sample(reference, fields)
    for name in fields:
        a, b = sampled[name], single[name]
        check(np.array_equal(np.isnan(a), np.isnan(b)), f"slice {name}: NaN elsewhere")
        check(np.isfinite(b).sum() > 100, f"slice {name}: the plane misses the bodies")
        scale = np.nanmax(np.abs(b))
        check(np.allclose(a, b, rtol=tolerance, atol=tolerance * scale, equal_nan=True),
              f"slice {name} differs by {np.nanmax(np.abs(a - b)) / scale:.3g} (relative)")
    for name, totals in runner.body_totals(reference).items():
        check(np.isclose(bodies[name]["mass"], totals["mass"], rtol=1e-12), f"{name} mass")
        check(np.allclose(bodies[name]["velocity"], totals["velocity"], rtol=1e-9, atol=1e-9),
              f"{name} velocity")
        check(bodies[name]["failed_fraction"] == totals["failed_fraction"], f"{name} failed")
        for key in ("kinetic_energy", "internal_energy", "plastic_work"):  # theory.md §9.2
            check(np.isclose(bodies[name][key], totals[key], rtol=1e-10, atol=1e-12),
                  f"{name} {key}")
    single_renderer = frames.ParticleRenderer(reference)
    for cull, picture in zip((False, True), pictures):
        rows, low, high = picture
        expected, expected_low, expected_high = drawn_particles(single_renderer, cull)
        check(rows.shape == expected.shape, f"frame (cull={cull}): {len(rows)} drawn, "
              f"single process {len(expected)}")
        check(np.array_equal(rows, expected), f"frame (cull={cull}): other particles drawn")
        check((low, high) == (expected_low, expected_high), f"frame (cull={cull}): range")
    check(len(pictures[1][0]) < len(pictures[0][0]), "the frame culls nothing")
if comm.Get_rank() == 0:
    with tempfile.TemporaryDirectory() as folder:
        parallel_output.write_process_files(folder, description, comm.Get_size())
        files = parallel_output.read_process_files(folder)
        check(sorted(files) == list(range(comm.Get_size())), "per-process files missing")
        ids = np.concatenate([arrays["id"] for _, arrays in files.values()])
        check(np.array_equal(np.sort(ids), np.arange(reference.n)), "generator files: ids")
        positions = np.concatenate([np.asarray(b.positions).reshape(-1, 3)
                                    for b in description.bodies])
        for meta, arrays in files.values():
            check(meta["particles"] == len(arrays["id"]), "metadata count")
            check(np.array_equal(arrays["position"], positions[arrays["id"]]), "positions")
    print(f"parallel checks passed ({precision}, {mode}, {comm.Get_size()} processes, {STEPS} steps, "
          f"{moved} migrated, {distributed.rebalances} re-cuts, owned {counts})", flush=True)
