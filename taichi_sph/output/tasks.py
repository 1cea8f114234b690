"""Scheduled outputs of a run: the `OutputTask` interface the runner drives (runner.Run.loop),
the schedule of output times, and the particle dumps. Slices (slices.py), frames (frames.py)
and a decomposed run's per-process dumps (parallel/process_output.py) are tasks too."""
from pathlib import Path

import h5py
import numpy as np

from taichi_sph.output import files as output


def schedule(every, end_time):
    """Output times every `every` up to end_time (always including the end)."""
    if not every:
        return [end_time]
    count = int(np.floor(end_time / every + 1e-9))
    times = [every * k for k in range(1, count + 1)]
    if not times or times[-1] < end_time * (1 - 1e-9):
        times.append(end_time)
    return times


class OutputTask:
    """One kind of scheduled output. The runner calls `write` at each of `times()` (also at
    t = 0 when `at_start`), `finish` once at the end, and `resume(time)` before continuing a run
    from a checkpoint taken at `time` (drop whatever was written after it). In a decomposed run
    (parallel/distributed.py) every process holds the same tasks and calls `write` at the same stops: the
    merged outputs are collective (Simulation.collect, sum_on_root, ...) and written by process 0."""

    name = "output"
    kind = "output"   # summary.json's wall_seconds_by_phase.outputs groups the tasks by kind
    at_start = True

    def times(self, end_time) -> list:
        raise NotImplementedError

    def write(self, sim):
        raise NotImplementedError

    def finish(self, sim):
        pass

    def resume(self, time):
        pass


class ParticleDumps(OutputTask):
    """OUT/particles/particles_STEP.h5 every <particles every> (or only at start and end)."""

    name = kind = "particles"

    def __init__(self, settings, out_dir, root=True):
        self.every = settings.particles.every if settings is not None and settings.particles else None
        self.out_dir, self.root = out_dir, root

    def times(self, end_time):
        return schedule(self.every, end_time)

    def write(self, sim):
        fields = sim.collect_on_root(output.PARTICLE_FIELDS)  # one array at a time (collective)
        if fields is None:
            return
        output.write_particle_fields(output.particle_dump_path(self.out_dir, sim.step_count),
                                     fields, sim.time, sim.step_count, sim.model.body_names)

    def resume(self, time):
        if not self.root:
            return
        for path in sorted((Path(self.out_dir) / "particles").glob("particles_*.h5")):
            try:
                with h5py.File(path, "r") as f:
                    later = float(f.attrs["time"]) > time
            except (OSError, KeyError):
                later = True  # unreadable: rewritten if its time comes again
            if later:
                path.unlink()
