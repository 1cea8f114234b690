"""Wall time per phase of a run (summary.json's `wall_seconds_by_phase`, the progress line).

Phases nest and the times are exclusive: the grid build inside a rate evaluation counts as
`grid`, not as `rates` too. On the CPU backend Taichi runs each kernel when it is launched, so
a phase's time is its kernels' time; on a GPU the launches are asynchronous and the phase
synchronises the device when it ends (`sync`), which costs a few microseconds per phase (per
step: about ten)."""
import time
from collections import defaultdict
from contextlib import contextmanager

# the solver's phases, in the order the summary lists them
SOLVER_PHASES = ("grid", "rates", "integration", "constitutive", "damage", "health", "exchange")


class PhaseTimes:
    """Exclusive wall seconds per phase name; `phase(name)` times a block."""

    def __init__(self, sync=None):
        """`sync`: called before a phase ends (ti.sync on a GPU; None on the CPU)."""
        self.seconds = defaultdict(float)
        self._stack = []
        self._mark = 0.0
        self._sync = sync

    @contextmanager
    def phase(self, name: str):
        now = time.perf_counter()
        if self._stack:
            self.seconds[self._stack[-1]] += now - self._mark
        self._stack.append(name)
        self._mark = now
        try:
            yield
        finally:
            if self._sync is not None:
                self._sync()
            now = time.perf_counter()
            self.seconds[self._stack.pop()] += now - self._mark
            self._mark = now

    def reset(self, seconds: dict | None = None):
        """Start counting again (from `seconds`, e.g. a resumed run's times so far)."""
        self.seconds = defaultdict(float, seconds or {})

    def summary(self, wall_seconds: float, before: dict | None = None) -> dict:
        """{"solver": {phase: s}, "outputs": {kind: s}, "other": s}: the outputs are the phases
        named "output:KIND"; other = wall - everything timed (host work between phases, the
        progress line, the window). `before`: seconds per phase to leave out (a resumed run's
        times up to its checkpoint, for the resumed part alone; `wall_seconds` is then that
        part's too)."""
        before = before or {}
        seconds = {name: s - before.get(name, 0.0) for name, s in self.seconds.items()}
        solver = {name: seconds[name] for name in SOLVER_PHASES if name in seconds}
        solver.update({name: s for name, s in seconds.items()
                       if name not in solver and not name.startswith("output:")})
        outputs = {name.split(":", 1)[1]: s for name, s in seconds.items()
                   if name.startswith("output:")}
        timed = sum(solver.values()) + sum(outputs.values())
        return {"solver": solver, "outputs": outputs, "other": max(wall_seconds - timed, 0.0)}

    def shares(self, wall_seconds: float, top: int = 3) -> str:
        """'rates 61% grid 7% integration 6% outputs 9%': the largest solver phases and the
        outputs as fractions of `wall_seconds` (the progress line)."""
        if wall_seconds <= 0:
            return ""
        split = self.summary(wall_seconds)
        largest = sorted(split["solver"].items(), key=lambda item: -item[1])[:top]
        parts = [f"{name} {100 * s / wall_seconds:.0f}%" for name, s in largest]
        parts.append(f"outputs {100 * sum(split['outputs'].values()) / wall_seconds:.0f}%")
        return " ".join(parts)


def timed(name: str):
    """Decorator: the method runs as phase `name` of its object's `phases` (a PhaseTimes)."""
    def decorate(method):
        def wrapper(self, *args, **kwargs):
            with self.phases.phase(name):
                return method(self, *args, **kwargs)
        wrapper.__name__, wrapper.__doc__, wrapper.__wrapped__ = method.__name__, method.__doc__, method
        return wrapper
    return decorate
