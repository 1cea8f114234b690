"""The report of a collapsed time step (theory.md §8.5): which particle
limits the CFL step of theory.md §8.4, where it is, and what drives it (its density and signal
speed). Host side, run once, when the step has fallen below dt_collapse_ratio x the first."""
import numpy as np

from taichi_sph.errors import NumericalFailure
from taichi_sph.solver import integrate, runtime


def collapse_failure(sim) -> NumericalFailure:
    """The NumericalFailure that stops `sim` (a Simulation, or one process of a decomposed run:
    its own particles) whose step collapsed: integrate.cfl_steps of every particle, the smallest
    named with its step, time, particle id and body."""
    st, settings = sim.state, sim.settings
    if sim.step_report is None or sim.step_report[0].shape[0] < sim.n:
        sim.step_report = (runtime.ndarray(float, sim.n), runtime.ndarray(float, sim.n))
    local, signal = sim.step_report
    integrate.cfl_steps(sim.n, settings.cfl, sim.model.table, st.material, st.failed,
                        st.velocity, st.density, st.sound_speed, st.smoothing_length,
                        st.density_rate, settings.debris_density_ratio, local, signal)
    data = sim.read_state(order_by_id=False)    # this process's own particles
    slots = sim.owned_slots()
    local, signal = (a.to_numpy()[:sim.n] for a in (local, signal))
    if slots is not None:
        local, signal = local[slots], signal[slots]
    slot = int(np.argmin(local))
    where = (f"step {sim.step_count}, t = {sim.time:.6e} s: particle "
             f"{int(data['particle_id'][slot])} of body '{sim.model.body_names[int(data['body'][slot])]}'")
    return NumericalFailure(
        where + f": time step collapsed to {sim.dt:.3e} s (< "
        f"{settings.dt_collapse_ratio:g} x initial {sim.initial_dt:.3e} s); this particle "
        f"limits it (density {data['density'][slot]:.4g} kg/m3, speed {signal[slot]:.4g} m/s)")
