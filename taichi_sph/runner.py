"""A whole run: set up the simulation, step to the end time, write the scheduled outputs and
summary.json, and turn failures and interruptions into a clean stop with outputs intact."""
from __future__ import annotations

import signal
import sys
import threading
import time as clock
from pathlib import Path

import h5py
import numpy as np

from . import analysis, checkpoint, output
from .errors import EXIT_DONE, EXIT_NUMERICAL_FAILURE, InputError, NumericalFailure
from .simulation import Simulation

EXIT_INTERRUPTED = 130


class _Interrupted(Exception):
    pass


class Progress:
    """One progress line: rewritten in place on a terminal, plain lines (every 10 s) otherwise."""

    def __init__(self, sim, end_time, quiet):
        self.sim, self.end_time, self.quiet = sim, end_time, quiet
        self.tty = sys.stderr.isatty()
        self.start = clock.perf_counter()
        self.last = 0.0
        self.first_step, self.first_time = sim.step_count, sim.time  # not 0 when resumed

    def __call__(self, sim, force=False):
        now = clock.perf_counter()
        if self.quiet or (not force and now - self.last < (0.5 if self.tty else 10.0)):
            return
        self.last = now
        elapsed = now - self.start
        fraction = sim.time / self.end_time if self.end_time else 1.0
        rate = sim.total_particles * (sim.step_count - self.first_step) / elapsed if elapsed > 0 else 0.0
        done = sim.time - self.first_time
        eta = elapsed * (self.end_time - sim.time) / done if done > 0 else float("nan")
        line = (f"step {sim.step_count}  t = {sim.time:.4e} s ({100 * fraction:5.1f}%)  "
                f"{rate:.3g} particle-steps/s  ETA {eta:.0f} s")
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n", file=sys.stderr,
              flush=True)

    def close(self):
        if self.tty and not self.quiet:
            print(file=sys.stderr)


def schedule(every, end_time):
    """Output times every `every` up to end_time (always including the end)."""
    if not every:
        return [end_time]
    count = int(np.floor(end_time / every + 1e-9))
    times = [every * k for k in range(1, count + 1)]
    if not times or times[-1] < end_time * (1 - 1e-9):
        times.append(end_time)
    return times


class Snapshot:
    """The state at one output stop, copied to the host at most once and shared by the tasks
    that need host arrays (particle dumps, frames); slices sample on the device instead."""

    def __init__(self, sim):
        self.sim = sim
        self._state = None

    def state(self) -> dict:
        if self._state is None:
            self._state = self.sim.read_state()
        return self._state


class OutputTask:
    """One kind of scheduled output. The runner calls `write` at each of `times()` (also at
    t = 0 when `at_start`), `finish` once at the end, and `resume(time)` before continuing a run
    from a checkpoint taken at `time` (drop whatever was written after it)."""

    name = "output"
    at_start = True

    def times(self, end_time) -> list:
        raise NotImplementedError

    def write(self, sim, snapshot: Snapshot):
        raise NotImplementedError

    def finish(self, sim):
        pass

    def resume(self, time):
        pass


class ParticleDumps(OutputTask):
    """OUT/particles/particles_STEP.h5 every <particles every> (or only at start and end)."""

    name = "particles"

    def __init__(self, settings, out_dir):
        self.every = settings.particles.every if settings is not None and settings.particles else None
        self.out_dir = out_dir

    def times(self, end_time):
        return schedule(self.every, end_time)

    def write(self, sim, snapshot):
        output.write_particles(output.particle_dump_path(self.out_dir, sim.step_count),
                               snapshot.state(), sim.time, sim.step_count, sim.body_names)

    def resume(self, time):
        for path in sorted((Path(self.out_dir) / "particles").glob("particles_*.h5")):
            try:
                with h5py.File(path, "r") as f:
                    later = float(f.attrs["time"]) > time
            except (OSError, KeyError):
                later = True  # unreadable: rewritten if its time comes again
            if later:
                path.unlink()


def output_tasks(scene, sim, out_dir) -> list:
    """Every scheduled output of `scene`, in the order they are written at a stop."""
    from . import frames, slices  # here, not at the top: they subclass OutputTask of this module
    tasks = [ParticleDumps(scene.output, out_dir), *slices.tasks(scene, sim, out_dir),
             *frames.tasks(scene, sim, out_dir)]
    return tasks


def _reached(time, target) -> bool:
    """Whether `time` is at `target` (the tolerance of Simulation.advance_to)."""
    return time >= target * (1.0 - 1e-12)


class StopRequest:
    """A request to stop at the next step boundary: SIGINT/SIGTERM (or a caller, e.g. a window
    being closed, through `request`) only set the reason; the loop checks it after every step and
    at every output stop, so the state is never left between kernels. Further signals while the
    run writes its checkpoint and outputs only print a note."""

    keep_after_run = False  # the CLI sets it: the process ends after the run, and a signal
    # arriving between restoring the handlers and the exit would kill it (or print a traceback)

    def __init__(self):
        self.reason = None
        self._previous = {}

    def request(self, reason: str):
        if self.reason is None:
            self.reason = reason

    def _handler(self, signum, frame):
        name = signal.Signals(signum).name
        if self.reason is not None:
            print(f"\n{name}: already stopping (writing the checkpoint and outputs)",
                  file=sys.stderr, flush=True)
        self.request(f"stopped by {name}")

    def install(self):
        if threading.current_thread() is not threading.main_thread():
            return
        for s in (signal.SIGINT, signal.SIGTERM):
            self._previous[s] = signal.signal(s, self._handler)

    def uninstall(self):
        if self.keep_after_run:
            return
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}


class Run:
    """A run between set-up and its end: the loop, the checkpoints and summary.json; shared by
    `run` (fresh start) and `resume` (state from OUT/checkpoint)."""

    def __init__(self, scene, out_dir, sim, stop, quiet=False, max_steps=None, initial=None,
                 initial_bodies=None, wall_before=0.0, arch_request="cpu", view=None):
        """`view`: for a decomposed run (parallel.py), process 0's MergedView of all particles,
        which the outputs read (None on the other processes, which write only their own
        particle dumps); a single-process run's outputs read `sim` itself."""
        self.scene, self.out_dir, self.sim, self.stop = scene, Path(out_dir), sim, stop
        self.distributed = hasattr(sim, "comm")
        self.view = view if self.distributed else sim
        self.root = self.view is not None
        self.quiet, self.max_steps = quiet or not self.root, max_steps
        self.initial = initial if initial is not None else sim.diagnostics()
        if initial_bodies is None and self.root:
            initial_bodies = _bodies(self.view)
        self.initial_bodies = initial_bodies
        self.wall_before, self.arch_request = wall_before, arch_request
        self.tasks = output_tasks(scene, self.view, self.out_dir) if self.root else []
        if self.distributed:
            from .parallel_output import ProcessDumps
            self.tasks.append(ProcessDumps(scene.output, self.out_dir, sim))
        self.scene_hash = checkpoint.scene_hash(scene.resolved_xml)
        self.started = clock.perf_counter()
        self.checkpoint_step = None  # step of the last checkpoint this process wrote
        self.on_step = None  # on_step(sim, stop) after every step (the interactive window)

    def wall_seconds(self) -> float:
        return self.wall_before + clock.perf_counter() - self.started

    def summary(self, exit_name, message=None) -> dict:
        sim, scene = self.sim, self.scene
        wall = self.wall_seconds()
        final = sim.diagnostics() if exit_name != "numerical-failure" else None
        parallel = None
        if self.distributed:  # collective
            from .parallel_output import parallel_summary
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
            "bodies": _bodies(self.view, self.initial_bodies),
            "exit": exit_name,
        }
        if parallel is not None:
            summary["parallel"] = parallel
        if message:
            summary["message"] = message
        return summary

    def write_checkpoint(self):
        """OUT/checkpoint at the current step, then summary.json as of it (exit "interrupted":
        what the folder is if the process dies now; the end of the run rewrites it)."""
        sim = self.sim
        if self.checkpoint_step == sim.step_count:
            return
        self.synchronise()
        if self.root:
            checkpoint.write(self.out_dir, self.view, {
                "scene": self.scene.name, "scene_hash": self.scene_hash, "initial": self.initial,
                "initial_bodies": self.initial_bodies, "wall_seconds": self.wall_seconds(),
                "arch_request": self.arch_request})
        self.checkpoint_step = sim.step_count
        summary = self.summary(  # collective in a decomposed run; None off process 0
            "interrupted", f"running: summary as of the checkpoint at step {sim.step_count}, "
            f"t = {sim.time:.6e} s (if the run was killed: python -m taichi_sph resume "
            f"{self.out_dir})")
        if summary is not None:
            output.write_json(self.out_dir / "summary.json", summary)

    def loop(self) -> int:
        """Step from the current state to the end time writing what is due; returns the exit code."""
        sim, scene, stop = self.sim, self.scene, self.stop
        end_time = scene.solver.end_time
        start = sim.time
        due = {}  # stop time -> tasks to write then (only those after the current time)
        for task in self.tasks:
            for when in task.times(end_time):
                if not _reached(start, when):
                    due.setdefault(when, []).append(task)
        checkpoints = [t for t in checkpoint.checkpoint_times(scene.output, end_time)
                       if not _reached(start, t)]
        for when in checkpoints + [end_time]:
            if not _reached(start, when):
                due.setdefault(when, [])
        view_due = {when: any(task in self.tasks[:self.own_tasks] for task in tasks)
                    for when, tasks in due.items()}
        if self.distributed:  # the same stops, and the same merged-view refreshes, everywhere
            view_due = sim.comm.bcast(view_due if self.root else None, root=0)
            for when in view_due:
                due.setdefault(when, [])
        stops = sorted(due)
        progress = Progress(sim, end_time, self.quiet)
        exit_name, message, code = "done", None, EXIT_DONE
        self.started = clock.perf_counter()
        target = [end_time]

        def after_step(sim):
            progress(sim)
            if self.on_step is not None:
                self.on_step(sim, stop)  # may wait (paused) or call stop.request(reason)
            stopping = bool(stop.reason)
            if self.distributed:  # every process stops at the same step
                stopping = sim.agree(stopping)
                if stopping and not stop.reason:
                    stop.reason = "another process was interrupted"
            if stopping and not _reached(sim.time, target[0]):
                raise _Interrupted(stop.reason)  # at a step boundary: the state is consistent
        try:
            for target[0] in stops:
                if stop.reason:
                    raise _Interrupted(stop.reason)
                remaining = None if self.max_steps is None else self.max_steps - sim.step_count
                sim.advance_to(target[0], max_steps=remaining, callback=after_step)
                if _reached(sim.time, target[0]):
                    if view_due.get(target[0]):
                        self.synchronise()
                    snapshot = Snapshot(self.view) if self.root else None
                    for task in due[target[0]]:
                        task.write(self.view if task in self.tasks[:self.own_tasks] else sim,
                                   snapshot)
                    if target[0] in checkpoints:
                        self.write_checkpoint()
                if self.max_steps is not None and sim.step_count >= self.max_steps:
                    exit_name, message = "done", f"stopped at max_steps = {self.max_steps}"
                    break
        except NumericalFailure as failure:
            exit_name, message, code = "numerical-failure", str(failure), EXIT_NUMERICAL_FAILURE
            print(f"\nnumerical failure: {failure}", file=sys.stderr)
        except _Interrupted as reason:
            exit_name, message, code = "interrupted", str(reason), EXIT_INTERRUPTED
            print(f"\ninterrupted ({reason}) at step {sim.step_count}; writing a checkpoint and the "
                  "outputs so far", file=sys.stderr, flush=True)
        finally:
            progress(sim, force=True)
            progress.close()
        if exit_name != "numerical-failure" and not _reached(sim.time, end_time):
            # stopped early: the state where the run stopped, and a checkpoint to resume from
            self.synchronise()
            if self.root and not output.particle_dump_path(self.out_dir, sim.step_count).exists():
                ParticleDumps(scene.output, self.out_dir).write(self.view, Snapshot(self.view))
            self.write_checkpoint()
        for task in self.tasks:
            task.finish(sim)
        if exit_name != "numerical-failure":
            self.synchronise()
        summary = self.summary(exit_name, message)
        if summary is None:
            return code
        if exit_name != "numerical-failure":
            perforation = self.perforation()
            if perforation is not None:
                summary["perforation"] = perforation
        output.write_json(self.out_dir / "summary.json", summary)
        return code

    def perforation(self):
        """summary.json's `perforation` per target body (analysis.py, docs/analysis.md) for the
        current state, or None when the scene has no projectile and target."""
        if not analysis.applicable(self.scene.bodies):
            return None
        try:
            geometry = analysis.geometry_of_output(self.out_dir, self.scene)
        except (ValueError, InputError) as error:
            print(f"warning: no perforation analysis: {error}", file=sys.stderr)
            return None
        return analysis.perforation(Snapshot(self.view).state(), geometry, self.sim.time)

    @property
    def own_tasks(self) -> int:
        """The first tasks read the merged view (or the single-process sim); a decomposed run
        appends one that reads this process's own particles."""
        return len(self.tasks) - 1 if self.distributed else len(self.tasks)

    def synchronise(self):
        """A decomposed run: refresh process 0's merged view from every process (collective;
        nothing for a single-process run or when the view is current)."""
        if not self.distributed or getattr(self, "_synchronised_step", None) == self.sim.step_count:
            return
        merged = self.sim.gather_state()
        if self.root:
            self.view.update(merged)
        self._synchronised_step = self.sim.step_count


def run(scene, out_dir, arch="cpu", precision=None, quiet=False, max_steps=None,
        on_step=None) -> int:
    """Run `scene` to its end time writing into `out_dir`; returns the process exit code.
    `on_step(sim, stop)` is called after every step (gui.py: draws, waits while paused, and
    asks the run to stop through `stop.request(reason)`)."""
    from . import parallel
    out_dir = Path(out_dir)
    comm = parallel.world()  # None: a single process (no MPI needed)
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
        sim, view = _simulation(scene, comm, arch, precision)
        max_steps = max_steps if max_steps is not None else scene.solver.max_steps
        the_run = Run(scene, out_dir, sim, stop, quiet=quiet, max_steps=max_steps, arch_request=arch,
                      view=view)
        the_run.on_step = on_step
        if not the_run.quiet:
            processes = f" in {comm.Get_size()} processes" if comm is not None else ""
            print(f"{scene.name}: {sim.total_particles} particles{processes} on {sim.arch} "
                  f"({sim.precision}), scheme {scene.solver.scheme}, dt0 = {sim.dt:.3e} s, end "
                  f"{scene.solver.end_time:.3e} s", file=sys.stderr)
        snapshot = Snapshot(the_run.view) if root else None
        for index, task in enumerate(the_run.tasks):
            if task.at_start:
                task.write(the_run.view if index < the_run.own_tasks else sim, snapshot)
        return the_run.loop()
    finally:
        stop.uninstall()


def resume(out_dir, arch=None, quiet=False, max_steps=None) -> int:
    """Continue the run in `out_dir` from OUT/checkpoint with OUT/scene.xml (InputError when
    either is missing, damaged or they do not belong together). `max_steps`: at most this many
    more steps. Returns the process exit code."""
    from .scene import load_scene
    out_dir = Path(out_dir)
    saved = checkpoint.load(out_dir)
    scene_file = out_dir / "scene.xml"
    if not scene_file.is_file():
        raise InputError([f"{out_dir}: no scene.xml to resume with"])
    scene = load_scene(scene_file, generate=False)
    if checkpoint.scene_hash(scene.resolved_xml) != saved.meta.get("scene_hash"):
        raise InputError([f"{scene_file}: not the scene the checkpoint in {saved.folder} was "
                          "written with (the file was changed, or the folder mixes two runs)"])
    end_time = scene.solver.end_time
    if _reached(saved.time, end_time):
        if not quiet:
            print(f"{out_dir}: the checkpoint is at the end time already; nothing to do",
                  file=sys.stderr)
        return EXIT_DONE
    checkpoint.prepare_scene(scene, saved)
    meta = saved.meta
    stop = StopRequest()
    stop.install()
    try:
        from . import parallel
        arch = arch or meta.get("arch_request", "cpu")
        comm = parallel.world()  # a checkpoint holds every particle: any number of processes
        sim, view = _simulation(scene, comm, arch, meta["precision"], check_neighbours=False)
        checkpoint.restore(sim, saved)
        limit = scene.solver.max_steps if max_steps is None else saved.step + max_steps
        the_run = Run(scene, out_dir, sim, stop, quiet=quiet, max_steps=limit,
                      initial=meta["initial"], initial_bodies=meta["initial_bodies"],
                      wall_before=meta["wall_seconds"], arch_request=arch, view=view)
        the_run.checkpoint_step = saved.step
        for task in the_run.tasks:
            task.resume(sim.time)
        if not the_run.quiet:
            print(f"{scene.name}: resuming at step {sim.step_count}, t = {sim.time:.4e} s: "
                  f"{sim.total_particles} particles on {sim.arch} ({sim.precision}), end "
                  f"{end_time:.3e} s", file=sys.stderr)
        return the_run.loop()
    finally:
        stop.uninstall()


def _simulation(scene, comm, arch, precision, check_neighbours=True):
    """(simulation, merged view): a single process's Simulation and None, or this process's
    part of a decomposed run (parallel.py) and, on process 0, the MergedView its outputs read."""
    if comm is None:
        return Simulation(scene, arch=arch, precision=precision,
                          check_neighbours=check_neighbours), None
    from . import parallel
    sim = parallel.DistributedSimulation(scene, comm, arch=arch, precision=precision,
                                         check_neighbours=check_neighbours)
    view = parallel.MergedView(scene, arch, precision, sim) if comm.Get_rank() == 0 else None
    return sim, view


def _bodies(sim, initial=None):
    state = sim.read_state()
    result = {}
    for index, body in enumerate(sim.scene.bodies):
        mask = state["body"] == index
        mass = state["mass"][mask].astype(np.float64)
        total = float(mass.sum())
        velocity = (mass[:, None] * state["velocity"][mask]).sum(axis=0) / total if total else np.zeros(3)
        result[body.name] = {"role": body.role, "mass": total, "velocity": velocity.tolist(),
                             "failed_fraction": float(np.mean(state["failed"][mask] != 0))
                             if mask.any() else 0.0}
    return result
