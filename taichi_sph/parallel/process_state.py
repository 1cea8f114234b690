"""State I/O of a decomposed run (parallel/distributed.py), and the collective operations the merged outputs
are written with.

`ProcessState` is a mixin of `parallel.DistributedSimulation`: the state I/O of this process's
own particles (the halo copies left out); the collectives are the run's communicator's
(parallel/communicator.py, `sim.processes`), which `Simulation.collect` and the outputs call.
No process holds a copy of the whole state:

- particle dumps and checkpoints are gathered on process 0 one array at a time (`collect`:
  MPI Gatherv of the owned particles' values, reordered by id), and written as they arrive;
- slices are kernel sums over particles: each process sums over its own particles
  (slices.py), and the sums are added on process 0 (`sum_on_root`, MPI Reduce) before the
  Shepard normalisation;
- frames: each process marks its own visible particles on its device, and process 0 draws the
  visible ones of every process (`gather_on_root`; frames.py);
- summary.json's totals are sums over the processes.

Host memory on process 0 at an output: one array of every particle (plus the ids and their
order), or the visible particles of a frame; device memory: its own part and the frame buffers.
"""
import numpy as np

from taichi_sph.solver.state import LAYOUT


class ProcessState:
    """Collective state I/O of `parallel.DistributedSimulation` (needs `processes`, `rank`,
    `state`, `n`, `n_owned`, `global_count`)."""

    # ------------------------------------------------------------- this process's particles
    def _owned_mask(self) -> np.ndarray:
        return self.state.process.to_numpy()[:self.n] == self.rank

    def owned_slots(self):
        return np.flatnonzero(self._owned_mask())

    def read_state(self, order_by_id: bool = True) -> dict:
        """This process's own particles (not the halo copies)."""
        owned = self._owned_mask()
        data = {name: getattr(self.state, name).to_numpy()[:self.n][owned] for name in LAYOUT}
        return self._finish_state(data, order_by_id)

    def gather_state(self):
        """All particles' arrays (ordered by id) on process 0, None on the others (collective;
        every array at once: for tests and small runs, the outputs use `collect`)."""
        parts = self.processes.gather_on_root(self.read_state(order_by_id=False))
        if self.rank != 0:
            return None
        merged = {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}
        order = np.argsort(merged["particle_id"], kind="stable")
        return {name: array[order] for name, array in merged.items()}

    def write_state(self, values: dict, time=None, step=None, dt=None):
        """Overwrite per-particle arrays given for *all* particles, ordered by id (as
        `gather_state` gives them): each process takes the values of its own particles."""
        owned = np.flatnonzero(self._owned_mask())
        ids = self.state.particle_id.to_numpy()[owned]
        for name, array in values.items():
            if name not in LAYOUT:
                continue
            if len(array) != self.global_count:
                raise ValueError(f"write_state: '{name}' has {len(array)} values, the run "
                                 f"{self.global_count} particles")
            target = getattr(self.state, name)
            full = target.to_numpy()
            full[owned] = np.asarray(array)[ids]
            target.from_numpy(full)
        self._set_clock(time, step, dt)

    @property
    def total_particles(self) -> int:
        return self.global_count

    def owned_counts(self) -> list:
        """Particles owned by each process (collective)."""
        return self.processes.allgather(self.n_owned)
