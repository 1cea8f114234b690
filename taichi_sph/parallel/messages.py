"""The messages of a decomposed run's exchange (parallel/distributed.py): the particles that migrate or go
as halo copies, packed from every non-rate array of state.LAYOUT (the arrays a sort moves; the
rates are recomputed after the exchange).

A message is two 2-D host arrays, "float" (every float array, vectors and matrices spread over
columns) and "int", so that it costs two device-to-host copies, not one per array."""
import numpy as np
import taichi as ti

from taichi_sph.solver import runtime
from taichi_sph.parallel.exchange_kernels import pack_columns, unpack_columns
from taichi_sph.solver.state import LAYOUT

WIDTHS = {"f": 0, "i": 0, "v3": 3, "v6": 6}   # columns (0: a scalar); slopes: 3 a row, row after row
PARTS = ("float", "int")


def count(message: dict) -> int:
    """The number of particles in a message."""
    return len(message["int"])


def columns(state):
    """(array, width (0: scalar), message part, first column) of each moving array of `state`."""
    used = {"float": 0, "int": 0}
    for name, _ in state.reordered():
        kind = LAYOUT[name][0]
        part = "int" if kind == "i" else "float"
        width = 3 * state.slope_rows if kind == "slopes" else WIDTHS[kind]
        yield getattr(state, name), width, part, used[part]
        used[part] += max(width, 1)


class Messages:
    """Device buffers of one process's messages, grown when short."""

    def __init__(self):
        self._buffers = {}
        self._no_index = None

    def _buffer(self, state, part: str, particles: int):
        existing = self._buffers.get(part)
        if existing is None or existing.shape[0] < particles:
            width = sum(max(w, 1) for _, w, p, _ in columns(state) if p == part)
            dtype = ti.i32 if part == "int" else float
            existing = runtime.ndarray(dtype, (max(particles, int(1.25 * particles) + 64), width))
            self._buffers[part] = existing
        return existing

    def pack(self, state, particles: int, start: int = 0, index=None) -> dict:
        """The particles of slots start .. start + particles, or of index[:particles]."""
        if index is None:
            if self._no_index is None:
                self._no_index = runtime.ndarray(ti.i32, 1)
            index, indexed = self._no_index, 0
        else:
            indexed = 1
        buffers = {part: self._buffer(state, part, particles) for part in PARTS}
        for array, width, part, column in columns(state):
            pack_columns(array, width, index, indexed, start, particles, buffers[part], column)
        return {part: buffer.to_numpy()[:particles].copy() for part, buffer in buffers.items()}

    def unpack(self, state, message: dict, start: int):
        """Write a received message into slots start .. start + count(message) of `state`."""
        particles = count(message)
        buffers = {}
        for part in PARTS:
            buffer = self._buffer(state, part, particles)
            host = np.zeros(buffer.shape, message[part].dtype)
            host[:particles] = message[part]
            buffer.from_numpy(host)
            buffers[part] = buffer
        for array, width, part, column in columns(state):
            unpack_columns(buffers[part], column, particles, array, width, start)
