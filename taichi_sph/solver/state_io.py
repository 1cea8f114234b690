"""Reading and writing a single-process run's particle arrays on the host: the state as NumPy
(`read_state`, `write_state`, `restore_arrays` from a checkpoint) and the per-array reads the
merged outputs are written with (`owned_field`, `collect`).

`StateIO` is a mixin of `solver.Simulation` (it needs `state`, `n`, `precision`, `model`,
`processes`); a decomposed run overrides the per-process parts with
`parallel.process_state.ProcessState`, which comes first in its method order. These run only at
scheduled outputs, checkpoints and set-up, never inside the time loop.
"""
from __future__ import annotations

import numpy as np

from taichi_sph.solver import materials, runtime
from taichi_sph.solver.state import LAYOUT


class StateIO:
    """Host-side state I/O of `Simulation` (the particle arrays <-> NumPy)."""

    # ----------------------------------------------------------------- state I/O
    def _write_arrays(self, values: dict):
        for name, array in values.items():
            target = getattr(self.state, name)
            kind = LAYOUT[name][0]
            dtype = np.int32 if kind == "i" else runtime.float_dtype(self.precision)
            target.from_numpy(np.ascontiguousarray(array, dtype=dtype))

    def restore_arrays(self, values):
        """Write every per-particle array of a checkpoint (`values`: a mapping with every
        state.LAYOUT name; all particles, slot order; one written by a decomposed run too: this
        process owns them all)."""
        values = {name: values[name] for name in LAYOUT if name != "process"}
        values["process"] = np.zeros(len(values["particle_id"]), dtype=np.int32)
        self._write_arrays(values)

    def read_state(self, order_by_id: bool = True) -> dict:
        """Every per-particle array as NumPy (ordered by original particle id), plus temperature."""
        data = {name: getattr(self.state, name).to_numpy() for name in LAYOUT}
        return self._finish_state(data, order_by_id)

    def _finish_state(self, data: dict, order_by_id: bool) -> dict:
        """Order per-particle arrays by id (when asked) and add temperature and id."""
        if order_by_id:
            order = np.argsort(data["particle_id"], kind="stable")
            data = {name: array[order] for name, array in data.items()}
        table = self.model.table_np
        m = data["material"]
        # T of theory.md §3.6 under either <solver temperature> (materials.temperature)
        data["temperature"] = materials.temperature_np(table, m, data["thermal_energy"])
        data["id"] = data["particle_id"]
        return data

    def write_state(self, values: dict, time: float | None = None, step: int | None = None,
                    dt: float | None = None):
        """Overwrite per-particle arrays (ordered by particle id, as `read_state` gives them).
        Rates are part of the state (the predictor uses them)."""
        current = self.state.particle_id.to_numpy()
        order = np.argsort(current, kind="stable")
        slot_of_id = np.empty_like(order)
        slot_of_id[current[order]] = order  # slot of each id
        for name, array in values.items():
            if name not in LAYOUT:
                continue
            full = getattr(self.state, name).to_numpy()
            full[slot_of_id[np.arange(len(array))]] = array
            self._write_arrays({name: full})
        self._set_clock(time, step, dt)

    def _set_clock(self, time=None, step=None, dt=None):
        if time is not None:
            self.time = float(time)
        if step is not None:
            self.step_count = int(step)
        if dt is not None:
            self.dt = float(dt)

    # ----------------------------------------------------------------- merged outputs
    # The output tasks call these on every process of a decomposed run, where they are
    # collective (self.processes); in a single process they reduce to reading the arrays.

    def owned_slots(self):
        """Slots of the particles this process owns (None: all of its first n)."""
        return None

    def owned_field(self, name: str, slots=None) -> np.ndarray:
        """Host copy of one per-particle array (a state.LAYOUT name, `id` or `temperature`)
        of this process's own particles (`slots`, from `owned_slots`), in slot order."""
        if name == "id":
            name = "particle_id"
        if name == "temperature":
            material = self.owned_field("material", slots)
            energy = self.owned_field("thermal_energy", slots)
            return materials.temperature_np(self.model.table_np, material, energy)
        data = getattr(self.state, name).to_numpy()[:self.n]
        return data if slots is None else data[slots]

    def collect(self, names):
        """Yield (name, array of every particle of the run, ordered by id) for each of `names`
        in turn, on process 0 ((name, None) on the others), so that a merged output holds one
        array of all particles at a time, never the whole state. Collective: every process
        iterates over the same names."""
        slots = self.owned_slots()
        ids = self.processes.concatenate_on_root(self.owned_field("particle_id", slots))
        order = None if ids is None else np.argsort(ids, kind="stable")
        for name in names:
            part = self.processes.concatenate_on_root(self.owned_field(name, slots))
            yield name, None if part is None else part[order]

    def collect_on_root(self, names):
        """`collect(names)` on process 0; elsewhere the collective is run through and None
        returned (the caller writes only on process 0)."""
        fields = self.collect(names)
        if self.processes.is_root:
            return fields
        for _ in fields:
            pass
        return None
