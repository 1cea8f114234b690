"""The neighbour traversal's levers, measured on the benchmark's shells (docs/studies/
performance_traversal.md): candidates per accepted pair and the cost of the pair loop's
floor over (a) the dense grid of the solver (cells of edge 2h / cells_per_support, the row
stencil of neighbours.py) and (b) a cached neighbour list (Verlet list) of radius
2h_max (1 + skin), built from that grid and read in the grid's order.

    python tools/studies/traversal_levers.py [--dx 0.002] [--h-factor 1.3] [--calls 10]
        [--skins 0.05,0.1,0.2] [--cells-per-support 1,2]
    python tools/studies/traversal_levers.py --schedule scenes/cube.xml --dx 1e-3 \
        --end-time 60e-6 [--skins ...]

The second form measures how often a list would have to be rebuilt in a real run: it runs the
scene and, for each skin, replays the rebuild rule of a Verlet list (rebuild when some particle
has moved more than half the skin, 2h_max s / 2, since the last build; LAMMPS' "neigh_modify
check yes") on the particles' positions after each step, and prints the steps per build; with
the bodies' mean displacements taken out too (a looser rule that holds for pairs of one body).

The floor is one kernel-derivative term per accepted pair (the continuity sum of theory.md §3.1
with unit velocities, summed into one value per particle), the same in both traversals, so the
difference between the two timings is the traversal alone; both sums are checked to agree.
Serial loops over a particle's candidates, one thread per particle, as the GPU path of
pair_loop._visit (the CPU path batches the accepted pairs, which both traversals could do)."""
import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import taichi as ti

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from taichi_sph.solver import runtime  # noqa: E402


from taichi_sph.bench.timing import traversal_counts  # noqa: E402
from taichi_sph.solver.kernel import kernel_derivative  # noqa: E402
from taichi_sph.solver.neighbours import (NeighbourGrid, continuous_cell_coordinates,  # noqa: E402
                                         row_slots, row_slots_within, search_radius_cells,
                                         stencil_rows, stencil_rows_within)


@ti.func
def _rows_within(x, radius, grid_real: ti.template(), grid_int: ti.template()):
    """Cell coordinates of x, the search radius in cells and the stencil rows for `radius` [m]."""
    t = continuous_cell_coordinates(x, grid_real)
    cells = search_radius_cells(radius, grid_real, grid_int)
    y0, y1, z0, z1 = stencil_rows_within(t, cells, grid_int)
    return t, cells, y0, y1, z0, z1


@ti.kernel
def grid_floor(n: ti.i32, position: ti.types.ndarray(ndim=1),
               smoothing_length: ti.types.ndarray(ndim=1), grid_real: ti.types.ndarray(ndim=1),
               grid_int: ti.types.ndarray(ndim=1), cell_start: ti.types.ndarray(ndim=1),
               out: ti.types.ndarray(ndim=1)):
    """The floor over the solver's grid traversal (its candidates are counted by the bench's
    census, bench/timing.traversal_counts)."""
    for i in range(n):
        x = position[i]
        h_i = smoothing_length[i]
        t = continuous_cell_coordinates(x, grid_real)
        y0, y1, z0, z1 = stencil_rows(t, grid_real, grid_int)
        total = 0.0
        for cz in range(z0, z1 + 1):
            for cy in range(y0, y1 + 1):
                begin, end = row_slots(t, cy, cz, grid_real, grid_int, cell_start)
                for k in range(begin, end):
                    offset = position[k] - x
                    r2 = offset.dot(offset)
                    support = h_i + smoothing_length[k]
                    if r2 > 0.0 and r2 < support * support:
                        total += -kernel_derivative(ti.sqrt(r2), 0.5 * support)
        out[i] = total


@ti.kernel
def list_fill(n: ti.i32, radius: float, position: ti.types.ndarray(ndim=1),
              grid_real: ti.types.ndarray(ndim=1), grid_int: ti.types.ndarray(ndim=1),
              cell_start: ti.types.ndarray(ndim=1), start: ti.types.ndarray(ndim=1),
              entries: ti.types.ndarray(ndim=1), fill: ti.i32):
    """The list of radius `radius` in the grid's order: its lengths into start[i] (fill 0), or
    (fill 1) its entries from start[i] on."""
    for i in range(n):
        x = position[i]
        t, cells, y0, y1, z0, z1 = _rows_within(x, radius, grid_real, grid_int)
        m = 0
        if fill != 0:
            m = start[i]
        for cz in range(z0, z1 + 1):
            for cy in range(y0, y1 + 1):
                begin, end = row_slots_within(t, cells, cy, cz, grid_int, cell_start)
                for k in range(begin, end):
                    offset = position[k] - x
                    r2 = offset.dot(offset)
                    if r2 > 0.0 and r2 < radius * radius:
                        if fill != 0:
                            entries[m] = k
                        m += 1
        if fill == 0:
            start[i] = m


@ti.kernel
def list_floor(n: ti.i32, position: ti.types.ndarray(ndim=1),
               smoothing_length: ti.types.ndarray(ndim=1), start: ti.types.ndarray(ndim=1),
               entries: ti.types.ndarray(ndim=1), out: ti.types.ndarray(ndim=1)):
    """The floor over the list (each entry tested against the current 2 h_ik)."""
    for i in range(n):
        x = position[i]
        h_i = smoothing_length[i]
        total = 0.0
        for j in range(start[i], start[i + 1]):
            k = entries[j]
            offset = position[k] - x
            r2 = offset.dot(offset)
            support = h_i + smoothing_length[k]
            if r2 < support * support:
                total += -kernel_derivative(ti.sqrt(r2), 0.5 * support)
        out[i] = total


def _record() -> dict:
    """The command, the machine and the code a results file was made with."""
    from taichi_sph.output.provenance import machine_description, run_on
    return {"command": "python " + " ".join(sys.argv), "machine": machine_description(),
            "run_on": run_on(), "load_average": list(os.getloadavg())}


def _timed(function, calls):
    function()
    ti.sync()
    begin = time.perf_counter()
    for _ in range(calls):
        function()
    ti.sync()
    return (time.perf_counter() - begin) / calls


def _by_id(state, values, n):
    """values (slot order) in particle-id order: each grid build re-sorts the particles."""
    ordered = np.empty(n)
    ordered[state.particle_id.to_numpy()[:n]] = values.to_numpy()[:n]
    return ordered


def measure_grid(sim, cps, calls):
    """The floor over a grid of cells of 2h/cps: (row, the per-particle sums by id)."""
    n, s = sim.n, sim.state
    grid = NeighbourGrid(n, {"cells_per_support": cps})
    grid.build(s, sim.max_smoothing_length, reorder=True)
    out = runtime.ndarray(float, n)
    seconds = _timed(lambda: grid_floor(n, s.position, s.smoothing_length, grid.grid_real,
                                        grid.grid_int, grid.cell_start, out), calls)
    census = traversal_counts(sim, grid)
    pairs = census["pairs"]
    return {"traversal": f"grid, cells of 2h/{cps}", "candidates_per_pair": census["candidates_per_pair"],
            "pairs": pairs, "ms": 1e3 * seconds, "ns_per_pair": 1e9 * seconds / pairs,
            "bytes_per_particle": 0.0}, _by_id(s, out, n)


def measure_list(sim, skin, pairs, calls):
    """The floor over a list of radius 2h_max (1 + skin), and the list's build: (row, sums)."""
    n, s = sim.n, sim.state
    radius = 2.0 * sim.max_smoothing_length * (1.0 + skin)
    grid = NeighbourGrid(n)
    grid.build(s, 0.5 * radius, reorder=True)
    start = runtime.ndarray(ti.i32, n + 1)
    holder = {}

    def build():
        list_fill(n, radius, s.position, grid.grid_real, grid.grid_int, grid.cell_start, start,
                  start, 0)
        offsets = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(start.to_numpy()[:n], out=offsets[1:])
        start.from_numpy(offsets)
        if "entries" not in holder:
            holder["entries"] = runtime.ndarray(ti.i32, max(int(offsets[-1]), 1))
        list_fill(n, radius, s.position, grid.grid_real, grid.grid_int, grid.cell_start, start,
                  holder["entries"], 1)
        return offsets

    build_s = _timed(build, calls)
    offsets = start.to_numpy()
    out = runtime.ndarray(float, n)
    seconds = _timed(lambda: list_floor(n, s.position, s.smoothing_length, start,
                                        holder["entries"], out), calls)
    return {"traversal": f"list, skin {skin:g} x 2h", "candidates_per_pair":
            float(offsets[-1] / pairs), "pairs": pairs, "ms": 1e3 * seconds,
            "ns_per_pair": 1e9 * seconds / pairs, "build_ms": 1e3 * build_s,
            "bytes_per_particle": 4.0 * (offsets[-1] + n + 1) / n + 12.0}, _by_id(s, out, n)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dx", type=float, default=0.002)
    parser.add_argument("--h-factor", type=float, default=1.3)
    parser.add_argument("--calls", type=int, default=10)
    parser.add_argument("--skins", default="0.05,0.1,0.2")
    parser.add_argument("--cells-per-support", default="1,2")
    parser.add_argument("--json")
    parser.add_argument("--schedule", metavar="SCENE")
    parser.add_argument("--end-time", type=float, default=60e-6)
    args = parser.parse_args(argv)
    runtime.init("cpu", "f32")
    if args.schedule:
        return schedule(args)
    from taichi_sph.bench import shells
    from taichi_sph.solver.simulation import Simulation
    sim = Simulation(shells.sphere_collision_scene(args.dx, "classic", args.h_factor))
    rows, reference = [], None
    measured = [measure_grid(sim, int(v), args.calls) for v in args.cells_per_support.split(",")]
    pairs = measured[0][0]["pairs"]
    measured += [measure_list(sim, float(v), pairs, args.calls) for v in args.skins.split(",")]
    for row, sums in measured:
        reference = sums if reference is None else reference
        row["sum_error"] = float(np.abs(sums - reference).max() / np.abs(reference).max())
        rows.append(row)
    print(f"shells, dx {args.dx} m, h = {args.h_factor} dx, {sim.n} particles, "
          f"{pairs / sim.n:.1f} neighbours per particle, ti.cpu ({os.cpu_count()} threads), f32, "
          f"{args.calls} calls each")
    print(f"{'traversal':<24} {'cand/pair':>9} {'ms':>8} {'ns/pair':>8} {'build ms':>9} "
          f"{'B/particle':>10} {'sum err':>8}")
    for row in rows:
        print(f"{row['traversal']:<24} {row['candidates_per_pair']:9.2f} {row['ms']:8.2f} "
              f"{row['ns_per_pair']:8.2f} {row.get('build_ms', float('nan')):9.2f} "
              f"{row['bytes_per_particle']:10.0f} {row['sum_error']:8.1e}")
    if args.json:
        Path(args.json).write_text(json.dumps(dict(_record(), n=sim.n, dx=args.dx,
                                                   h_factor=args.h_factor, threads=os.cpu_count(),
                                                   rows=rows), indent=1))


def schedule(args):
    """Steps per list build in a run of args.schedule (module docstring)."""
    from taichi_sph.scene.reader import load_scene
    from taichi_sph.solver.simulation import Simulation
    scene = load_scene(args.schedule, dx=args.dx)
    sim = Simulation(scene)
    skins = [float(v) for v in args.skins.split(",")]

    def positions():
        order = np.argsort(sim.state.particle_id.to_numpy()[:sim.n])
        return (sim.state.position.to_numpy()[:sim.n][order].astype(np.float64),
                sim.state.body.to_numpy()[:sim.n][order])

    x0, body = positions()
    bodies = np.unique(body)
    built = {(skin, rule): x0.copy() for skin in skins for rule in ("absolute", "per-body")}
    builds = {key: 1 for key in built}
    steps = 0
    while sim.time < args.end_time:
        sim.step()
        steps += 1
        x, _ = positions()
        reach = 2.0 * sim.max_smoothing_length
        for (skin, rule), reference in built.items():
            moved = x - reference
            if rule == "per-body":
                for b in bodies:
                    moved[body == b] -= moved[body == b].mean(axis=0)
            if 2.0 * np.sqrt((moved * moved).sum(axis=1)).max() >= skin * reach:
                built[skin, rule] = x.copy()
                builds[skin, rule] += 1
    print(f"{args.schedule}, dx {args.dx} m, {sim.n} particles, {steps} steps to "
          f"{sim.time * 1e6:.1f} us")
    print(f"{'skin (x 2h)':>11} {'rule':>9} {'builds':>7} {'steps per build':>16}")
    rows = []
    for (skin, rule), count in sorted(builds.items()):
        rows.append({"skin": skin, "rule": rule, "builds": count, "steps": steps,
                     "steps_per_build": steps / count})
        print(f"{skin:11g} {rule:>9} {count:7d} {steps / count:16.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(dict(_record(), scene=args.schedule, dx=args.dx,
                                                   n=sim.n, rows=rows), indent=1))


if __name__ == "__main__":
    main()
