"""Outputs of a decomposed run (parallel/distributed.py) besides the merged view: each process's own
particle dumps, the `parallel` entry of summary.json, and the generator's per-process files.

    OUT/process_R/particles/particles_STEP.h5   process R's own particles at each particle dump
                                                 (the datasets of docs/outputs.md, `process` = R)
    CASE/process_R/metadata.json                 the generator's `--processes P`: which particles
    CASE/process_R/particles.h5                  process R starts with (the seed's two files per
                                                 compute process)
"""
from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from taichi_sph.output import files as output
from taichi_sph.output.tasks import OutputTask, schedule


def process_folder(out_dir, rank: int) -> Path:
    return Path(out_dir) / f"process_{rank}"


class ProcessDumps(OutputTask):
    """OUT/process_R/particles/particles_STEP.h5: this process's own particles, at the times
    of the merged particle dumps."""

    name = kind = "process-particles"

    def __init__(self, settings, out_dir, sim):
        self.every = settings.particles.every if settings is not None and settings.particles else None
        self.folder = process_folder(out_dir, sim.rank)
        self.folder.mkdir(parents=True, exist_ok=True)

    def times(self, end_time):
        return schedule(self.every, end_time)

    def write(self, sim):
        state = sim.read_state()
        output.write_particles(output.particle_dump_path(self.folder, sim.step_count), state,
                               sim.time, sim.step_count, sim.model.body_names)

    def resume(self, time):
        for path in sorted((self.folder / "particles").glob("particles_*.h5")):
            with h5py.File(path, "r") as f:
                later = float(f.attrs["time"]) > time
            if later:
                path.unlink()


def parallel_summary(sim) -> dict:
    """summary.json's `parallel`: processes, owned particles now, halo-exchange cost, and the
    memory of each process: bytes of its particle and grid arrays (on its device) and its peak
    resident host memory (collective: every process calls it)."""
    import resource
    counts = sim.owned_counts()
    seconds = sim.comm.allgather(sim.exchange_seconds)
    device = sim.comm.allgather(int(sim.memory_bytes()))
    host = sim.comm.allgather(1024 * resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    return {"processes": sim.size, "owned_particles": counts,
            "decomposition": "recursive coordinate bisection",
            "boxes": sim.decomposition.boxes.tolist(), "rebalances": sim.rebalances,
            "exchange_seconds": seconds,
            "exchange_seconds_per_step": [s / max(sim.exchanges, 1) for s in seconds],
            "particle_array_bytes": device, "peak_host_bytes": host}


def write_process_files(case_dir, scene, processes: int) -> list:
    """The generator's per-process files: for each process R of a `processes`-way recursive
    coordinate bisection of the scene's initial particles, CASE/process_R/metadata.json (box,
    particle count, ids) and CASE/process_R/particles.h5 (id, body, position of its particles).
    Returns the folders written."""
    from taichi_sph.parallel import decomposition
    positions, bodies = [], []
    for index, body in enumerate(scene.bodies):
        p = np.asarray(body.positions, dtype=np.float64).reshape(-1, 3)
        positions.append(p)
        bodies.append(np.full(len(p), index, dtype=np.int32))
    positions = np.concatenate(positions)
    bodies = np.concatenate(bodies)
    parts = decomposition.bisect(positions, processes)
    owner = parts.owner(positions)
    folders = []
    for rank in range(processes):
        folder = process_folder(case_dir, rank)
        folder.mkdir(parents=True, exist_ok=True)
        mine = np.flatnonzero(owner == rank)

        def write(tmp, mine=mine):
            with h5py.File(tmp, "w") as f:
                f.create_dataset("id", data=mine.astype(np.int32))
                f.create_dataset("body", data=bodies[mine])
                f.create_dataset("position", data=positions[mine])
                f.attrs["process"] = rank
                f.attrs["processes"] = processes
                f.attrs["body_names"] = np.array([b.name for b in scene.bodies],
                                                 dtype=h5py.string_dtype())
        output.atomic_write(folder / "particles.h5", write)
        box = parts.boxes[rank]
        output.write_json(folder / "metadata.json", {
            "process": rank, "processes": processes, "particles": int(len(mine)),
            "decomposition": "recursive coordinate bisection",
            "box": {"low": [float(v) if np.isfinite(v) else None for v in box[:3]],
                    "high": [float(v) if np.isfinite(v) else None for v in box[3:]]},
            "bodies": {b.name: int(np.sum(bodies[mine] == i)) for i, b in enumerate(scene.bodies)},
        })
        folders.append(folder)
    return folders


def read_process_files(case_dir) -> dict:
    """rank -> (metadata dict, {"id", "body", "position"} arrays) of a generated case."""
    import json
    result = {}
    for folder in sorted(Path(case_dir).glob("process_*")):
        meta = json.loads((folder / "metadata.json").read_text())
        with h5py.File(folder / "particles.h5", "r") as f:
            arrays = {name: f[name][()] for name in ("id", "body", "position")}
        result[int(meta["process"])] = (meta, arrays)
    return result
