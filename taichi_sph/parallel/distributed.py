"""Domain-decomposed runs over MPI: `mpirun -n P python -m taichi_sph SCENE.xml`.

Each process runs its own Taichi runtime (CPU or GPU) on the particles of its box of a
recursive coordinate bisection (decomposition.py) plus halo copies of the other processes'
particles within the kernel support 2 h_max of its box. Before every rate evaluation (once per
step) it

1. migrates: particles that left its box go, with every non-rate array of state.LAYOUT (the
   arrays a sort moves: the rates are recomputed right after), to the process whose box holds
   them; the old halo copies are dropped;
2. exchanges halos: copies of its particles within 2 h_max of a neighbouring box go to that
   process (a particle may go to several);
3. builds its neighbour grid as the block of the single-process grid over *all* particles that
   covers its own and halo particles (the global bounding box is an allreduce), so the pair loop
   visits each particle's neighbours in exactly the order of a single-process run.

The time step and the health check are global (allgather), the diagnostics are sums over the
processes. Owned particles are those whose `process` equals the rank; halo copies carry their
owner's rank, serve the pair loop as neighbours only (their own rates are not computed), go through
the cheap per-particle kernels with the rest (and are then dropped), and are skipped by the
health check and every output. With (1)-(3) a P-process run computes the same floating-point
operations in the same order as a single-process one: its state is bitwise equal, in f32 and
f64 (tests/test_parallel.py asserts it), so no tolerance has to be argued for.

The boxes are cut again (from a sample of the particle positions) when the largest process
holds more than `defaults.PARALLEL["rebalance_imbalance"]` times the mean, checked every
`rebalance_every` steps. The merged outputs (particle dumps, slices, frames, checkpoints,
summary.json) are written by process 0 from collective operations over every process's own
particles (parallel/process_state.py): no process holds a copy of all particles; each process also
writes its own particle dumps (OUT/process_R/particles/). Host <-> device copies inside the time loop: the migrants and
halo copies only (the data MPI has to move; two packed arrays per message), 6 numbers of
bounding box, the local cell count and a few particle counts.
"""

import os
import time as clock

import numpy as np
import taichi as ti

from taichi_sph.solver import damage, runtime
from taichi_sph.parallel import decomposition
from taichi_sph.scene import defaults
from taichi_sph.parallel.exchange_kernels import (classify, count_plastic, farthest_outside, fill_int,
                               owned_first_key, select_near)
from taichi_sph.errors import InputError, NumericalFailure
from taichi_sph.parallel.messages import Messages, count as _count
from taichi_sph.parallel.communicator import MPIProcesses
from taichi_sph.parallel.mpi_world import mpi, processes_on_this_node
from taichi_sph.solver.neighbours import gather, scatter_by_key
from taichi_sph.parallel.process_state import ProcessState
from taichi_sph.solver.phases import timed
from taichi_sph.solver.simulation import Simulation
from taichi_sph.solver.state import LAYOUT, SCRATCH, element_type


# ----------------------------------------------------------------------------- the simulation
class DistributedSimulation(ProcessState, Simulation):
    """The part of a run that one MPI process holds (see the module docstring). Same API as
    `Simulation`; `read_state` covers this process's own particles, `diagnostics` and the
    output hooks (`collect`, `sum_on_root`, ...) all of them (parallel/process_state.py)."""

    def __init__(self, scene, comm, arch: str = "cpu", precision: str | None = None,
                 check_neighbours: bool = True, cpu_threads: int | None = None,
                 settings: dict | None = None):
        """`settings`: overrides of defaults.PARALLEL."""
        self.comm = comm
        self.rank = comm.Get_rank()   # set again by Simulation from `processes` (the same)
        self.size = comm.Get_size()
        if cpu_threads is None and arch == "cpu":
            cpu_threads = max(1, (os.cpu_count() or 1) // processes_on_this_node(comm))
        self.cpu_threads = cpu_threads
        unknown = set(settings or {}) - set(defaults.PARALLEL)
        if unknown:
            raise ValueError(f"unknown parallel settings: {', '.join(sorted(unknown))}")
        self.settings_parallel = dict(defaults.PARALLEL, **(settings or {}))
        positions = np.concatenate([np.asarray(b.positions, dtype=np.float64).reshape(-1, 3)
                                    for b in scene.bodies]) if scene.bodies else np.zeros((0, 3))
        self.global_count = len(positions)
        if self.global_count < self.size:
            raise InputError([f"{self.size} processes for {self.global_count} particles: at "
                              "least one particle per process"])
        self.decomposition = decomposition.bisect(positions, self.size)
        self._initial_owner = self.decomposition.owner(positions)
        self.n_owned = int(np.sum(self._initial_owner == self.rank))
        self.exchange_seconds = 0.0   # wall time in migration + halo exchange (all steps)
        self.exchanges = 0
        self.rebalances = 0
        self.average_halo_particles = 0   # halo copies of the last nonlocal damage average
        self._spare_slopes = None             # the permutation target of slopes_new
        self._farthest = None             # farthest_outside's result (refresh_halo_for_average)
        super().__init__(scene, arch=arch, precision=precision, check_neighbours=check_neighbours,
                         processes=MPIProcesses(comm), cpu_threads=cpu_threads)

    # ------------------------------------------------------------- set-up (hooks of Simulation)
    def _allocate(self, capacity: int):
        self.capacity = int(self.n_owned * self.settings_parallel["capacity_factor"]) + \
            self.settings_parallel["capacity_extra"]
        self.n = self.n_owned
        super()._allocate(self.capacity)
        self._allocate_exchange(self.capacity)

    def _allocate_exchange(self, capacity: int):
        self._farthest = runtime.ndarray(float, 1)
        self.group = runtime.ndarray(ti.i32, capacity)  # 1 + destination process, 0: dropped
        self.send_index = runtime.ndarray(ti.i32, capacity)
        self.order = runtime.ndarray(ti.i32, capacity)
        self.counts = runtime.ndarray(ti.i32, self.size + 1)
        self.fill = runtime.ndarray(ti.i32, self.size + 1)
        self.start = runtime.ndarray(ti.i32, self.size + 1)
        self.counter = runtime.ndarray(ti.i32, 1)
        self.boxes = runtime.ndarray(float, (self.size, 6))
        self._upload_boxes()
        self.messages = Messages()

    def _upload_boxes(self):
        boxes = np.ascontiguousarray(self.decomposition.boxes, dtype=runtime.float_dtype())
        self.boxes.from_numpy(boxes)
        self._box_arrays = []
        for box in boxes:
            array = runtime.ndarray(float, 6)
            array.from_numpy(np.ascontiguousarray(box))
            self._box_arrays.append(array)

    def _initial_arrays(self) -> dict:
        values = super()._initial_arrays(keep=self._initial_owner == self.rank)
        values["process"][:] = self.rank
        return values

    def restore_arrays(self, values):
        """Write the arrays of *all* particles (a checkpoint: a mapping with every LAYOUT name,
        any slot order, from a run on any number of processes): the boxes are cut from its
        positions, this process keeps the particles of its box (halo copies dropped; the next
        exchange makes new ones), reading only their rows when `values` can (`rows`)."""
        positions = np.asarray(values["position"], dtype=np.float64)
        self.decomposition = decomposition.bisect(positions, self.size)
        self._upload_boxes()
        mine = self.decomposition.owner(positions) == self.rank
        del positions

        def own(name):
            if hasattr(values, "rows"):
                return values.rows(name, mine)
            return np.asarray(values[name])[mine]
        values = {name: own(name) for name in LAYOUT if name != "process"}
        values["process"] = np.full(int(mine.sum()), self.rank, dtype=np.int32)
        self._ensure_capacity(int(mine.sum()), keep=0)
        self.n_owned = self.n = int(mine.sum())
        self._write_arrays(values)

    def _write_arrays(self, values: dict):
        """Write arrays of this process's own particles into its first slots."""
        for name, array in values.items():
            target = getattr(self.state, name)
            full = target.to_numpy()
            full[:len(array)] = array
            target.from_numpy(full)

    def _max_smoothing_length(self) -> float:
        local = float(self.state.smoothing_length.to_numpy()[:self.n].max()) if self.n else 0.0
        return float(self.comm.allreduce(local, op=mpi().MAX))

    def _check_initial_neighbours(self):
        message = None
        try:
            super()._check_initial_neighbours()
        except InputError as error:
            message = str(error)
        messages = [m for m in self.comm.allgather(message) if m]
        if messages:
            raise InputError(messages)

    # ------------------------------------------------------------- the exchange
    def evaluate_rates(self, reorder: bool = True):
        self._exchange()
        super().evaluate_rates(reorder)

    def bin(self, grid, reorder: bool):
        """Build `grid` over this process's particles (owned and halo) as the block of the
        single-process grid (neighbours.NeighbourGrid.build with the global box)."""
        comm, ops = self.comm, mpi()

        def global_box(local):
            local = np.ascontiguousarray(local, dtype=np.float64)
            lows, highs = np.empty(3), np.empty(3)
            comm.Allreduce(np.ascontiguousarray(local[:3]), lows, op=ops.MIN)
            comm.Allreduce(np.ascontiguousarray(local[3:]), highs, op=ops.MAX)
            return np.concatenate([lows, highs])
        grid.build(self.state, self.max_smoothing_length, reorder=reorder, n=self.n,
                   global_box=global_box, global_count=self.global_count)

    @timed("exchange")
    def refresh_halo_for_average(self) -> bool:
        """Halo copies in their end-of-step state for the nonlocal damage average (damage.py),
        or False when no intact particle of any process flowed plastically since the last
        average (every average is 0 then, damage.average writes it without a traversal).

        The copies of the rate evaluation hold mid-step values (their rates are not computed),
        so they are dropped, the owned particles moved first; copies of the owned particles
        within l_max + e of a neighbouring box come again, e the farthest any owned particle
        has moved out of its own box since the migration (then every intact particle within l
        of an owned one has a copy here); and all particles are sorted into the cell order of
        `grid` binned at their end-of-step positions, so that the slices between steps read a
        grid that matches the slots. Every array of state.LAYOUT moves with its particle in
        both permutations (the rates too: the next step's predictor reads them)."""
        s = self.state
        plastic = int(count_plastic(self.n, self.rank, s.process, s.failed,
                                     s.plastic_strain_increment))
        if not self.comm.allreduce(plastic, op=mpi().MAX):
            return False
        started = clock.perf_counter()
        owned_first_key(self.n, self.rank, s.process, self.group)
        self.start.from_numpy(np.array([0, self.n_owned] + [self.n] * (self.size - 1),
                                       dtype=np.int32))
        self.fill.fill(0)
        scatter_by_key(self.n, self.group, self.start, self.fill, self.order)
        self._permute_every_array(self.order)
        self.n = self.n_owned
        farthest = self._farthest
        farthest_outside(self.n_owned, s.position, self._box_arrays[self.rank], farthest)
        moved = self.comm.allreduce(float(farthest[0]), op=mpi().MAX)
        length = damage.max_failure_length(self.model.table_np)
        self._exchange_halo(length * (1.0 + self.settings_parallel["halo_margin"]) + moved)
        self.average_halo_particles = self.n - self.n_owned
        self.bin(self.grid, reorder=False)
        self._permute_every_array(self.grid.order)
        self.exchange_seconds += clock.perf_counter() - started
        return True

    def _permute_every_array(self, order):
        """Slot s of every array of state.LAYOUT receives the particle of slot order[s] (first
        n slots): the non-rate arrays as a sort moves them, then the rates, the 'slopes' rate
        slopes_new through an array of its own (the sort's 'slopes' scratch is
        slopes_new itself)."""
        s = self.state
        if self._spare_slopes is None or self._spare_slopes.shape[0] != self.capacity:
            self._spare_slopes = runtime.ndarray(element_type("slopes", s.slope_rows), self.capacity)
        gather(s.slopes_new, order, self._spare_slopes, self.n)
        self.grid.apply_order(s, order, self.n)   # overwrites slopes_new (scratch)
        s.slopes_new, self._spare_slopes = self._spare_slopes, s.slopes_new
        for name, (kind, group) in LAYOUT.items():
            if group == "rate" and kind != "slopes":
                scratch_name = SCRATCH[kind]
                gather(getattr(s, name), order, getattr(s, scratch_name), self.n)
                s.swap(name, scratch_name)

    @timed("exchange")
    def _exchange(self):
        started = clock.perf_counter()
        self._maybe_rebalance()
        self._migrate()
        self._exchange_halo()
        self.exchange_seconds += clock.perf_counter() - started
        self.exchanges += 1

    def _migrate(self):
        """Send the owned particles that left this box to their new owners, drop the halo."""
        s, size = self.state, self.size
        self.counts.fill(0)
        classify(self.n, self.rank, s.process, s.position, self.boxes, size, self.group,
                  self.counts)
        counts = self.counts.to_numpy()        # [dropped, to process 0, 1, ...]
        # slot order: staying, then to each other process, then the dropped halo
        groups = [self.rank + 1] + [q + 1 for q in range(size) if q != self.rank] + [0]
        start = np.zeros(size + 1, dtype=np.int32)
        position = 0
        for g in groups:
            start[g] = position
            position += counts[g]
        self.start.from_numpy(start)
        self.fill.fill(0)
        scatter_by_key(self.n, self.group, self.start, self.fill, self.order)
        self.grid.apply_order(s, self.order, self.n)
        staying = int(counts[self.rank + 1])
        outgoing = []
        for q in range(size):
            if q == self.rank or counts[q + 1] == 0:
                outgoing.append(None)
            else:
                outgoing.append(self.messages.pack(self.state, int(counts[q + 1]), start=int(start[q + 1])))
        incoming = self.comm.alltoall(outgoing)
        arriving = sum(_count(message) for message in incoming if message is not None)
        self._ensure_capacity(staying + arriving, keep=staying)
        self.n_owned = staying
        for message in incoming:
            if message is not None:
                count = _count(message)
                self.messages.unpack(self.state, message, self.n_owned)
                fill_int(self.state.process, self.n_owned, count, self.rank)
                self.n_owned += count
        self.n = self.n_owned

    def _exchange_halo(self, width: float | None = None):
        """Copy this process's particles (slots 0 .. n_owned) within `width` (default:
        halo_width()) of a neighbouring box to its owner."""
        width = self.halo_width() if width is None else width
        neighbours = set(self.decomposition.neighbours(self.rank, width))
        outgoing = []
        for q in range(self.size):
            if q not in neighbours:
                outgoing.append(None)
                continue
            box = self._box_arrays[q]
            select_near(self.n_owned, self.state.position, box, width, self.send_index,
                         self.counter)
            count = int(self.counter[0])
            outgoing.append(self.messages.pack(self.state, count, index=self.send_index) if count else None)
        incoming = self.comm.alltoall(outgoing)
        total = self.n_owned + sum(_count(m) for m in incoming if m is not None)
        self._ensure_capacity(total, keep=self.n_owned)
        filled = self.n_owned
        for message in incoming:
            if message is not None:
                self.messages.unpack(self.state, message, filled)
                filled += _count(message)
        self.n = filled

    def halo_width(self) -> float:
        """Distance from a box within which a particle can be a neighbour of one inside it:
        the kernel support 2 h_max (pairs accept r < h_i + h_k <= 2 h_max), with a margin for
        the round-off of the distance test (the nonlocal damage average has its own:
        refresh_halo_for_average)."""
        return 2.0 * self.max_smoothing_length * (1.0 + self.settings_parallel["halo_margin"])

    def _ensure_capacity(self, needed: int, keep: int | None = None):
        """Grow every per-particle array (keeping the first `keep` slots) to hold `needed`."""
        if needed <= self.capacity:
            return
        keep = self.n if keep is None else keep
        saved = {name: getattr(self.state, name).to_numpy()[:keep] for name in LAYOUT}
        self.capacity = int(needed * self.settings_parallel["capacity_factor"]) + \
            self.settings_parallel["capacity_extra"]
        self.allocate_particle_arrays(self.capacity)
        for name, array in saved.items():
            target = getattr(self.state, name)
            full = target.to_numpy()
            full[:keep] = array
            target.from_numpy(full)
        self.group = runtime.ndarray(ti.i32, self.capacity)
        self.send_index = runtime.ndarray(ti.i32, self.capacity)
        self.order = runtime.ndarray(ti.i32, self.capacity)

    def _maybe_rebalance(self):
        every = self.settings_parallel["rebalance_every"]
        if every <= 0 or self.exchanges == 0 or self.exchanges % every:
            return
        counts = self.comm.allgather(self.n_owned)
        if decomposition.imbalance(counts) <= self.settings_parallel["rebalance_imbalance"]:
            return
        self.rebalance()

    def rebalance(self):
        """Cut the boxes again from a sample of every process's particle positions (all
        processes compute the same boxes from the same gathered sample)."""
        limit = max(1, self.settings_parallel["rebalance_sample"] // self.size)
        owned = self._owned_mask()
        positions = self.state.position.to_numpy()[:self.n][owned].astype(np.float64)
        stride = max(1, len(positions) // limit)
        sample = np.concatenate(self.comm.allgather(positions[::stride]))
        self.decomposition = decomposition.bisect(sample, self.size)
        self._upload_boxes()
        self.rebalances += 1

    # ------------------------------------------------------------- global checks
    @timed("health")
    def _health_check(self) -> float:
        message, dt = None, float("inf")
        try:
            dt = super()._health_check()
        except NumericalFailure as failure:
            message = f"process {self.rank}: {failure}"
        results = self.comm.allgather((message, dt))
        failures = [m for m, _ in results if m]
        if failures:
            raise NumericalFailure(failures[0])
        return min(d for _, d in results)

    def _check_time_step(self):
        collapsed = self.dt < self.settings.dt_collapse_ratio * self.initial_dt
        if not collapsed:  # dt and initial_dt are global: every process agrees
            return
        message = None
        try:
            super()._check_time_step()
        except NumericalFailure as failure:
            message = f"process {self.rank}: {failure}"
        messages = [m for m in self.comm.allgather(message) if m]
        raise NumericalFailure(messages[0] if messages else "time step collapsed")
