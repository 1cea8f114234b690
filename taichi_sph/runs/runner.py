"""A whole run: set up the simulation, step to the end time, write the scheduled outputs and
summary.json, and turn failures and interruptions into a clean stop with outputs intact."""
from __future__ import annotations

import sys
import time as clock
from pathlib import Path

from taichi_sph.runs import analysis
from taichi_sph.scene import defaults
from taichi_sph.output import checkpoint, files as output, frames, provenance, slices
from taichi_sph.output.bodies import EnergyHistory, body_totals
from taichi_sph.output.tasks import ParticleDumps
from taichi_sph.parallel.process_output import ProcessDumps
from taichi_sph.solver import footprint
from taichi_sph.errors import (EXIT_DONE, EXIT_INTERRUPTED, EXIT_NUMERICAL_FAILURE, InputError,
                               NumericalFailure)
from taichi_sph.runs.control import Interrupted, Progress, StopRequest
from taichi_sph.solver.simulation import Simulation

def output_tasks(scene, sim, out_dir) -> list:
    """Every scheduled output of `scene`, in the order they are written at a stop."""
    tasks = [ParticleDumps(scene.output, out_dir, sim.processes.is_root), *slices.tasks(scene, sim, out_dir),
             *frames.tasks(scene, sim, out_dir)]
    if sim.processes.decomposed:
        tasks.append(ProcessDumps(scene.output, out_dir, sim))
    return tasks


def reached(time, target) -> bool:
    """Whether `time` is at `target` (the tolerance of Simulation.advance_to)."""
    return time >= target * (1.0 - 1e-12)


class Run:
    """A run between set-up and its end: the loop, the checkpoints and summary.json; shared by
    `run` (fresh start) and `resume` (state from OUT/checkpoint)."""

    def __init__(self, scene, out_dir, sim, stop, quiet=False, max_steps=None, initial=None,
                 initial_bodies=None, wall_before=0.0, arch_request="cpu", phases_before=None,
                 run_on_earlier=None, checkpoint_wall=defaults.RUNTIME["checkpoint_wall"],
                 energy_history=()):
        """`sim`: a Simulation, or in a decomposed run this process's DistributedSimulation
        (parallel/distributed.py): then every process makes the same Run, the collective steps (outputs,
        checkpoints, summary) run on all of them and process 0 writes the merged files."""
        self.scene, self.out_dir, self.sim, self.stop = scene, Path(out_dir), sim, stop
        self.distributed = sim.processes.decomposed
        self.root = sim.processes.is_root
        self.quiet, self.max_steps = quiet or not self.root, max_steps
        self.initial = initial if initial is not None else sim.diagnostics()
        if initial_bodies is None:
            initial_bodies = body_totals(sim)  # collective; None off process 0
        self.initial_bodies = initial_bodies
        self.wall_before, self.arch_request = wall_before, arch_request
        self.phases_before = phases_before or {}   # a resumed run's wall seconds per phase
        # the code and machine of this part (process 0), then of the parts before a resume
        self.run_on = dict(provenance.run_on(), from_step=sim.step_count) if self.root else None
        self.run_on_earlier = list(run_on_earlier or [])
        # a checkpoint at the first step boundary this many wall seconds after the last one
        # (of either kind), besides the scene's checkpoint_every (None or 0: none)
        self.checkpoint_wall = checkpoint_wall or None
        self.last_checkpoint_wall = None   # the loop's start, then each checkpoint's time
        self.tasks = output_tasks(scene, sim, self.out_dir)
        # summary.json's energy_history (theory.md §9.2; a resumed run's from its checkpoint)
        self.energy_history = EnergyHistory(scene.output, initial_bodies, energy_history)
        self.tasks.append(self.energy_history)
        self.started = clock.perf_counter()
        self.checkpoint_step = None  # step of the last checkpoint this process wrote
        self.resumed_at = None  # (step, time) of the checkpoint a resumed run started from
        self.on_step = None  # on_step(sim, stop) after every step (the interactive window)

    def wall_seconds(self) -> float:
        return self.wall_before + clock.perf_counter() - self.started

    def summary(self, exit_name, message=None) -> dict:
        sim, scene = self.sim, self.scene
        wall = self.wall_seconds()
        final = sim.diagnostics() if exit_name != "numerical-failure" else None
        bodies = body_totals(sim, self.initial_bodies)  # collective, as the next two
        parallel = None
        if self.distributed:
            from taichi_sph.parallel.process_output import parallel_summary
            parallel = parallel_summary(sim)
        if not self.root:
            return None
        summary = {
            "scene": scene.name, "scheme": scene.solver.scheme, "arch": sim.arch,
            "precision": sim.precision, "particles": sim.total_particles, "steps": sim.step_count,
            "time": sim.time, "end_time": scene.solver.end_time, "wall_seconds": wall,
            "particle_steps_per_second": sim.total_particles * sim.step_count / wall
            if wall > 0 else 0.0,
            "momentum": {"initial": self.initial["momentum"],
                         "final": final["momentum"] if final else None},
            "energy": {"initial": self.initial["energy"], "final": final["energy"] if final else None},
            "bodies": bodies,   # with each body's energy budget (output/bodies.py)
            "energy_history": self.energy_history.samples,
            # where the wall time went (solver/phases.py; process 0's in a decomposed run)
            "wall_seconds_by_phase": sim.phases.summary(wall),
            "exit": exit_name,
            "run_on": self.run_on,   # the code and machine of this part (output/provenance.py)
        }
        if self.run_on_earlier:
            summary["run_on_earlier"] = self.run_on_earlier
        if self.resumed_at is not None:
            summary["since_resume"] = self.since_resume(wall)
        if parallel is not None:
            summary["parallel"] = parallel
        if message:
            summary["message"] = message
        return summary

    def since_resume(self, wall: float) -> dict:
        """The part of a resumed run made in this process, from its checkpoint on: its steps,
        wall seconds, particle-steps/s and phases (the rest of summary.json counts from step 0,
        over every earlier part too, which may have run on other machines or threads)."""
        sim = self.sim
        step, time = self.resumed_at
        seconds = wall - self.wall_before
        steps = sim.step_count - step
        return {"from_step": step, "from_time": time, "steps": steps, "wall_seconds": seconds,
                "particle_steps_per_second": sim.total_particles * steps / seconds
                if seconds > 0 else 0.0,
                "wall_seconds_by_phase": sim.phases.summary(seconds, self.phases_before)}

    def write_checkpoint(self):
        """OUT/checkpoint at the current step, then summary.json as of it (exit "interrupted":
        what the folder is if the process dies now; the end of the run rewrites it)."""
        sim = self.sim
        if self.checkpoint_step == sim.step_count:
            return
        with sim.phases.phase("output:checkpoint"):
            checkpoint.write(self.out_dir, sim, checkpoint.run_meta(  # collective when decomposed
                self.scene, self.initial, self.initial_bodies, self.wall_seconds(),
                self.arch_request, sim.phases.seconds, self.run_on_earlier + [self.run_on],
                self.energy_history.samples))
        self.checkpoint_step = sim.step_count
        self.last_checkpoint_wall = clock.perf_counter()
        summary = self.summary(  # collective in a decomposed run; None off process 0
            "interrupted", f"running: summary as of the checkpoint at step {sim.step_count}, "
            f"t = {sim.time:.6e} s (if the run was killed: python -m taichi_sph resume "
            f"{self.out_dir})")
        if summary is not None:
            output.write_json(self.out_dir / "summary.json", summary)

    def checkpoint_wall_due(self) -> bool:
        """Whether --checkpoint-wall seconds have passed on this process's clock since the last
        checkpoint (in a decomposed run the processes agree in the step's one collective: any
        process's clock makes it due for all; the checkpoint is collective). Writing one reads
        the state and changes nothing in it, nor the time steps: a run with wall checkpoints
        is bitwise the run without them."""
        return (self.checkpoint_wall is not None
                and clock.perf_counter() - self.last_checkpoint_wall >= self.checkpoint_wall)

    def loop(self) -> int:
        """Step from the current state to the end time writing what is due; returns the exit code."""
        sim, scene, stop = self.sim, self.scene, self.stop
        end_time = scene.solver.end_time
        start = sim.time
        due = {}  # stop time -> tasks to write then (only those after the current time)
        for task in self.tasks:
            for when in task.times(end_time):
                if not reached(start, when):
                    due.setdefault(when, []).append(task)
        checkpoints = [t for t in checkpoint.checkpoint_times(scene.output, end_time)
                       if not reached(start, t)]
        for when in checkpoints + [end_time]:
            if not reached(start, when):
                due.setdefault(when, [])
        stops = sorted(due)  # the same on every process of a decomposed run: the same tasks
        progress = Progress(sim, end_time, self.quiet)
        exit_name, message, code = "done", None, EXIT_DONE
        self.started = self.last_checkpoint_wall = clock.perf_counter()
        sim.phases.reset(self.phases_before)   # the set-up's kernels are not the run's phases
        target = [end_time]

        def after_step(sim):
            progress(sim)
            if self.on_step is not None:
                self.on_step(sim, stop)  # may wait (paused) or call stop.request(reason)
            stopping, wall_due = bool(stop.reason), self.checkpoint_wall_due()
            if self.distributed:  # every process stops (and checkpoints) at the same step
                stopping, wall_due = (bool(flag) for flag in
                                      sim.processes.sum_everywhere([stopping, wall_due]) > 0)
                if stopping and not stop.reason:
                    stop.reason = "another process was interrupted"
            if stopping and not reached(sim.time, target[0]):
                raise Interrupted(stop.reason)  # at a step boundary: the state is consistent
            if wall_due:
                self.write_checkpoint()         # at a step boundary, between scheduled stops
        try:
            for target[0] in stops:
                if stop.reason:
                    raise Interrupted(stop.reason)
                remaining = None if self.max_steps is None else self.max_steps - sim.step_count
                sim.advance_to(target[0], max_steps=remaining, callback=after_step)
                if reached(sim.time, target[0]):
                    for task in due[target[0]]:
                        with sim.phases.phase(f"output:{task.kind}"):
                            task.write(sim)
                    if target[0] in checkpoints:
                        self.write_checkpoint()
                if self.max_steps is not None and sim.step_count >= self.max_steps:
                    exit_name, message = "done", f"stopped at max_steps = {self.max_steps}"
                    break
        except NumericalFailure as failure:
            exit_name, message, code = "numerical-failure", str(failure), EXIT_NUMERICAL_FAILURE
            print(f"\nnumerical failure: {failure}", file=sys.stderr)
        except Interrupted as reason:
            exit_name, message, code = "interrupted", str(reason), EXIT_INTERRUPTED
            print(f"\ninterrupted ({reason}) at step {sim.step_count}; writing a checkpoint and the "
                  "outputs so far", file=sys.stderr, flush=True)
        finally:
            progress(sim, force=True)
            progress.close()
        if exit_name != "numerical-failure" and not reached(sim.time, end_time):
            self.write_stopped_state()
        for task in self.tasks:
            with sim.phases.phase(f"output:{task.kind}"):
                task.finish(sim)
        summary = self.summary(exit_name, message)
        perforation = self.perforation() if exit_name != "numerical-failure" else None
        if summary is None:
            return code
        if perforation is not None:
            summary["perforation"] = perforation
        output.write_json(self.out_dir / "summary.json", summary)
        return code

    def write_stopped_state(self):
        """A run stopped early: the state where it stopped (a particle dump, unless one of this
        step is there) and a checkpoint to resume from (collective in a decomposed run). The
        energy history gets no sample here (summary.json's bodies hold this state's budget):
        resumed, the run's history is the uninterrupted run's."""
        sim = self.sim
        dumped = output.particle_dump_path(self.out_dir, sim.step_count).exists()
        if not sim.processes.broadcast(dumped):  # process 0's file system decides
            with sim.phases.phase("output:particles"):
                ParticleDumps(self.scene.output, self.out_dir, self.root).write(sim)
        self.write_checkpoint()

    def perforation(self):
        """summary.json's `perforation` per target body (analysis.py, docs/analysis.md) for the
        current state, or None when the scene has no projectile and target (or off process 0;
        collective in a decomposed run)."""
        if not analysis.applicable(self.scene.bodies):
            return None
        state = dict(self.sim.collect(analysis.STATE_FIELDS))
        if not self.root:
            return None
        try:
            geometry = analysis.geometry_of_output(self.out_dir, self.scene)
        except (ValueError, InputError) as error:
            print(f"warning: no perforation analysis: {error}", file=sys.stderr)
            return None
        return analysis.perforation(state, geometry, self.sim.time)


def run(scene, out_dir, arch="cpu", precision=None, quiet=False, max_steps=None,
        on_step=None, checkpoint_wall=defaults.RUNTIME["checkpoint_wall"]) -> int:
    """Run `scene` to its end time writing into `out_dir`; returns the process exit code.
    `on_step(sim, stop)` is called after every step (gui.py: draws, waits while paused, and
    asks the run to stop through `stop.request(reason)`)."""
    from taichi_sph.parallel import mpi_world
    out_dir = Path(out_dir)
    comm = mpi_world.world()  # None: a single process (no MPI needed)
    root = comm is None or comm.Get_rank() == 0
    if root:
        out_dir.mkdir(parents=True, exist_ok=True)
    stop = StopRequest()
    stop.install()  # from here on a signal stops the run at a step boundary, never mid-step
    try:
        if scene.resolved_xml and root:
            output.write_text(out_dir / "scene.xml", scene.resolved_xml)
        if comm is not None and on_step is not None:
            raise InputError(["--gui: not with several MPI processes"])
        footprint.admit_indices(scene)  # past int32 indices the set-up would crash
        sim = _simulation(scene, comm, arch, precision)
        max_steps = max_steps if max_steps is not None else scene.solver.max_steps
        the_run = Run(scene, out_dir, sim, stop, quiet=quiet, max_steps=max_steps, arch_request=arch,
                      checkpoint_wall=checkpoint_wall)
        the_run.on_step = on_step
        if not the_run.quiet:
            processes = f" in {comm.Get_size()} processes" if comm is not None else ""
            print(f"{scene.name}: {sim.total_particles} particles{processes} on {sim.arch} "
                  f"({sim.precision}), scheme {scene.solver.scheme}, dt0 = {sim.dt:.3e} s, end "
                  f"{scene.solver.end_time:.3e} s", file=sys.stderr)
        for task in the_run.tasks:
            if task.at_start:
                task.write(sim)
        return the_run.loop()
    finally:
        stop.uninstall()


def resume(out_dir, arch=None, quiet=False, max_steps=None, end_time=None,
           checkpoint_wall=defaults.RUNTIME["checkpoint_wall"]) -> int:
    """Continue the run in `out_dir` from OUT/checkpoint with OUT/scene.xml (InputError when
    either is missing, damaged or they do not belong together). `max_steps`: at most this many
    more steps. `end_time` [s]: run to this time instead of the scene's end time (it must be
    after the checkpoint; OUT/scene.xml is rewritten with it, so that the outputs, summary.json
    and a later resume follow it). Returns the process exit code."""
    from taichi_sph.parallel import mpi_world
    from taichi_sph.scene.reader import load_scene_string
    from taichi_sph.scene.units import format_quantity
    out_dir = Path(out_dir)
    comm = mpi_world.world()  # a checkpoint holds every particle: any number of processes
    saved = checkpoint.load(out_dir)
    scene_file = out_dir / "scene.xml"
    if not scene_file.is_file():
        raise InputError([f"{out_dir}: no scene.xml to resume with"])
    text = scene_file.read_bytes()
    scene = load_scene_string(text, str(scene_file), generate=False)
    if not _belongs(scene, saved):
        raise InputError([f"{scene_file}: not the scene the checkpoint in {saved.folder} was "
                          "written with (the file was changed, or the folder mixes two runs)"])
    if end_time is not None:
        if end_time <= saved.time * (1 + 1e-12):
            raise InputError([f"--end-time {format_quantity(end_time, 'time')}: not after the "
                              f"checkpoint in {saved.folder} (t = {saved.time:.6g} s)"])
        scene = load_scene_string(text, str(scene_file), [f"solver.end_time={end_time!r} s"],
                                  generate=False)
        if comm is not None:
            comm.Barrier()  # every process has read the old scene.xml before it is replaced
        if comm is None or comm.Get_rank() == 0:
            output.write_text(scene_file, scene.resolved_xml)
    end_time = scene.solver.end_time
    if reached(saved.time, end_time):
        if not quiet:
            print(f"{out_dir}: the checkpoint is at the end time already; nothing to do",
                  file=sys.stderr)
        return EXIT_DONE
    checkpoint.prepare_scene(scene, saved)
    meta = saved.meta
    stop = StopRequest()
    stop.install()
    try:
        arch = arch or meta.get("arch_request", "cpu")
        sim = _simulation(scene, comm, arch, meta["precision"], check_neighbours=False)
        checkpoint.restore(sim, saved)
        limit = scene.solver.max_steps if max_steps is None else saved.step + max_steps
        the_run = Run(scene, out_dir, sim, stop, quiet=quiet, max_steps=limit,
                      initial=meta["initial"], initial_bodies=meta["initial_bodies"],
                      wall_before=meta["wall_seconds"], arch_request=arch,
                      phases_before=meta.get("phase_seconds"),
                      run_on_earlier=meta.get("run_on_parts"), checkpoint_wall=checkpoint_wall,
                      energy_history=meta.get("energy_history", ()))
        the_run.checkpoint_step = saved.step
        the_run.resumed_at = (saved.step, sim.time)
        for task in the_run.tasks:
            task.resume(sim.time)
        if not the_run.quiet:
            print(f"{scene.name}: resuming at step {sim.step_count}, t = {sim.time:.4e} s: "
                  f"{sim.total_particles} particles on {sim.arch} ({sim.precision}), end "
                  f"{end_time:.3e} s", file=sys.stderr)
        return the_run.loop()
    finally:
        stop.uninstall()


def _belongs(scene, saved) -> bool:
    """Whether `scene` is the one the checkpoint `saved` was written with: the same resolved
    scene, or (checkpoints that record it) the same but for the end time (resume --end-time)."""
    if checkpoint.scene_hash(scene.resolved_xml) == saved.meta.get("scene_hash"):
        return True
    any_end = saved.meta.get("scene_hash_any_end_time")
    return any_end is not None and checkpoint.scene_hash(scene.resolved_xml, True) == any_end


def _simulation(scene, comm, arch, precision, check_neighbours=True):
    """A single process's Simulation, or this process's part of a decomposed run (parallel/distributed.py)."""
    if comm is None:
        return Simulation(scene, arch=arch, precision=precision, check_neighbours=check_neighbours)
    from taichi_sph.parallel import distributed as parallel
    return parallel.DistributedSimulation(scene, comm, arch=arch, precision=precision,
                                          check_neighbours=check_neighbours)
