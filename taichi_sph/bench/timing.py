"""Timing of a benchmark run, shared by the benchmark's cases (shells.py: the colliding shells;
impact.py: a perforation in progress): timed steps between two syncs, the profile of one
step's parts, and the peak resident memory."""
import functools
import time

import numpy as np


def rss_kib() -> int:
    import resource
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)  # KiB on Linux


def _timed(function, calls: int) -> float:
    """Mean seconds of `function()` over `calls` calls, synchronised before and after."""
    import taichi as ti
    ti.sync()
    start = time.perf_counter()
    for _ in range(calls):
        function()
    ti.sync()
    return (time.perf_counter() - start) / calls


@functools.lru_cache(maxsize=None)
def _census_kernel():
    """The traversal census kernel, made once when first needed (this module imports Taichi
    late)."""
    import taichi as ti
    from taichi_sph.solver.neighbours import continuous_cell_coordinates, row_slots, stencil_rows

    @ti.kernel
    def traversal_census(n: ti.i32, position: ti.types.ndarray(ndim=1),
                         smoothing_length: ti.types.ndarray(ndim=1),
                         grid_real: ti.types.ndarray(dtype=float, ndim=1),
                         grid_int: ti.types.ndarray(dtype=ti.i32, ndim=1),
                         cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                         counts: ti.types.ndarray(dtype=ti.i64, ndim=1)):
        """counts = (candidates, accepted pairs): the slots the pair loop's traversal of the
        real particles visits (the rows of `stencil_rows`, each row's `row_slots`:
        pair_loop._visit; mirror images not included) and those within the support 2 h_ik,
        summed over the n particles of a grid built with reordering."""
        counts[0] = 0
        counts[1] = 0
        for i in range(n):
            x = position[i]
            h_i = smoothing_length[i]
            t = continuous_cell_coordinates(x, grid_real)
            y0, y1, z0, z1 = stencil_rows(t, grid_real, grid_int)
            seen = 0
            accepted = 0
            for cz in range(z0, z1 + 1):
                for cy in range(y0, y1 + 1):
                    begin, end = row_slots(t, cy, cz, grid_real, grid_int, cell_start)
                    seen += end - begin
                    for k in range(begin, end):
                        offset = position[k] - x
                        r2 = offset.dot(offset)
                        support = h_i + smoothing_length[k]
                        accepted += ti.cast(r2 > 0.0, ti.i32) & \
                            ti.cast(r2 < support * support, ti.i32)
            ti.atomic_add(counts[0], ti.cast(seen, ti.i64))
            ti.atomic_add(counts[1], ti.cast(accepted, ti.i64))

    return traversal_census


def traversal_counts(sim, grid=None) -> dict:
    """The pair loop's traversal of the real particles on `grid` (default the run's current one,
    sim.grid; either built with reordering; the census kernel above): candidates visited, pairs
    accepted (within 2 h_ik), their ratio."""
    from taichi_sph.solver import runtime
    import taichi as ti
    grid, s = grid or sim.grid, sim.state
    counts = runtime.ndarray(ti.i64, 2)
    _census_kernel()(sim.n, s.position, s.smoothing_length, grid.grid_real,
                                grid.grid_int, grid.cell_start, counts)
    candidates, pairs = (int(v) for v in counts.to_numpy())
    return {"candidates": candidates, "pairs": pairs,
            "candidates_per_pair": candidates / pairs if pairs else float("nan")}


def _profile(sim, calls: int) -> dict:
    """Seconds per call of: grid build (no reorder / with reorder), compute_rates alone, the
    pair loop's floor (compute_rates with the continuity term alone: the same neighbours, the
    same traversal and batching, schemes.DENSITY_ONLY), one step; the traversal's candidates
    per accepted pair, and the rates' and the floor's nanoseconds per accepted pair (every
    pair the loop sums: neighbour_count, mirror images' included)."""
    grid = sim.grid
    build_plain = _timed(lambda: grid.build(sim.state, sim.max_smoothing_length, reorder=False), calls)
    build_reorder = _timed(lambda: grid.build(sim.state, sim.max_smoothing_length, reorder=True), calls)
    # evaluate_rates() = grid.build + pair_loop.compute_rates (with the solver's own argument list);
    # with build masked (the grid is current: just built above) it times compute_rates alone.
    grid.build = lambda *args, **kwargs: None
    try:
        rates = _timed(sim.evaluate_rates, calls)
        from taichi_sph.solver.schemes import DENSITY_ONLY
        scheme_id = sim.model.scheme_id
        sim.model.scheme_id = DENSITY_ONLY           # the floor: the same loop, continuity only
        try:
            sim.evaluate_rates()                     # compiles the floor's kernel
            floor = _timed(sim.evaluate_rates, calls)
        finally:
            sim.model.scheme_id = scheme_id
    finally:
        del grid.build                               # back to the class's method
    sim.evaluate_rates()                             # the scheme's own rates again
    census = traversal_counts(sim)                   # on the grid of that evaluation
    pairs = int(sim.state.neighbour_count.to_numpy()[:sim.n].sum())
    step = _timed(sim.step, calls)
    return {"build_s": build_plain, "build_reorder_s": build_reorder, "rates_s": rates,
            "rates_floor_s": floor, "step_s": step, "other_s": step - build_reorder - rates,
            "candidates_per_pair": census["candidates_per_pair"], "pairs": pairs,
            "rates_ns_per_pair": 1e9 * rates / pairs if pairs else float("nan"),
            "floor_ns_per_pair": 1e9 * floor / pairs if pairs else float("nan")}


def time_steps(sim, steps: int, profile_calls: int, base_kib: float, before: dict | None = None,
               time_origin: float = 0.0):
    """Time `steps` steps of `sim` between two syncs (then profile `profile_calls` calls when
    > 0): (the measured columns of a row, for every case; the final state, ordered by slot). `before` is the diagnostics the energy
    change is measured from (default: taken now); simulated time counts from `time_origin`."""
    import taichi as ti

    before = sim.diagnostics() if before is None else before
    start = time.perf_counter()
    cpu_start = time.process_time()
    for _ in range(steps):
        sim.step()
    ti.sync()
    seconds = time.perf_counter() - start
    cpu_seconds = time.process_time() - cpu_start
    after = sim.diagnostics()
    state = sim.read_state(order_by_id=False)
    n = sim.n
    row = {
        "particles": n, "seconds": seconds, "cpu_seconds": cpu_seconds,
        "cores_busy": cpu_seconds / seconds if seconds > 0 else float("nan"),
        "particle_steps_per_s": n * steps / seconds if seconds > 0 else float("nan"),
        "mean_neighbours": float(np.mean(state["neighbour_count"])),
        "min_neighbours": int(np.min(state["neighbour_count"])),
        "device_bytes_per_particle": sim.memory_bytes() / n,
        "base_rss_mib": base_kib / 1024.0,
        "simulated_time_s": sim.time - time_origin, "last_dt_s": sim.dt,
        "energy_start_J": before["energy"], "energy_end_J": after["energy"],
        "relative_energy_change": (after["energy"] - before["energy"]) / before["energy"],
        "internal_energy_end_J": after["internal_energy"],
        "momentum_end": after["momentum"],
        "non_finite_values": int(sum(int(np.count_nonzero(~np.isfinite(v)))
                                     for v in state.values() if v.dtype.kind == "f")),
    }
    if profile_calls > 0:
        row["profile"] = _profile(sim, profile_calls)
    row["peak_rss_bytes_per_particle"] = rss_kib() * 1024.0 / n
    row["peak_rss_mib"] = rss_kib() / 1024.0
    return row, state
