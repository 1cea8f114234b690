"""Control of a run in progress (runner.Run.loop): the progress line, stop requests by signal or
by a caller (the window), honoured at step boundaries, and the --checkpoint-wall option (the
interval of the wall-clock checkpoints, runner.Run.checkpoint_wall_due)."""
from __future__ import annotations

import signal
import sys
import threading
import time as clock

from taichi_sph.scene import defaults


class Interrupted(Exception):
    """Raised inside the time loop when a stop was requested (StopRequest)."""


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
                f"{rate:.3g} particle-steps/s  ETA {eta:.0f} s  [{sim.phases.shares(elapsed)}]")
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n", file=sys.stderr,
              flush=True)

    def close(self):
        if self.tty and not self.quiet:
            print(file=sys.stderr)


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


def add_checkpoint_wall_option(parser):
    """--checkpoint-wall DURATION of the commands that run (a scene, `run`, `resume`)."""
    default = defaults.RUNTIME["checkpoint_wall"]
    parser.add_argument("--checkpoint-wall", default=None, metavar="DURATION",
                        help="also write a checkpoint whenever this much wall time has passed since "
                             f"the last one, e.g. '10 min' (default {default / 60:g} min; 'off': "
                             "only the scene's checkpoint_every)")


def checkpoint_wall_seconds(args):
    """--checkpoint-wall in seconds (None: off; the default when not given); InputError when it
    is not a positive time."""
    from taichi_sph.errors import InputError
    from taichi_sph.scene.units import parse_quantity
    text = getattr(args, "checkpoint_wall", None)
    if text is None:
        return defaults.RUNTIME["checkpoint_wall"]
    if text.strip().lower() in ("off", "none", "0"):
        return None
    try:
        seconds = parse_quantity(text, "time")
    except ValueError as error:
        raise InputError([f"--checkpoint-wall {text!r}: {error}"]) from None
    if not seconds > 0:
        raise InputError([f"--checkpoint-wall {text!r}: expected a positive time, or 'off'"])
    return seconds
