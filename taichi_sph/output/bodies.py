"""summary.json's per-body totals (`bodies`) and the energy budget of theory.md §9.2 ("Report
it"): per body, the kinetic and internal energy, the plastic work and the remainder, at the end
(`bodies`) and as a history (`energy_history`, at t = 0 and at every particle dump).

    kinetic_energy   K_b   = sum_b 1/2 m |u|^2                       [J]
    internal_energy  E_b   = sum_b m e                               [J]
    plastic_work     W_b   = sum_b m w_p, w_p = int sigma_eq d eps_p / rho (state.LAYOUT
                             `plastic_work`, accumulated in materials.constitutive_update)  [J]
    energy_remainder R_b   = (E_b - E_b,0) - (W_b - W_b,0)               [J]

(sums over the particles of body b; E_b,0 and W_b,0 at t = 0, W_b,0 = 0 for a run started from
the scene.) The remainder is the part of the internal energy gained since t = 0 that is not
plastic work: the elastic energy stored at that moment (volumetric and deviatoric), the heat of
real shocks, and the numerical dissipation of the Riemann and viscosity terms (theory.md §5.5).
Energy that crosses from one body to another (contact work) is in their kinetic and internal
energies, so only the sum over the bodies of K + E is conserved: its change is the run's
`energy` final - initial of summary.json.

Host-side float64 sums at scheduled outputs only (the particle dump times, the end of the run
and the checkpoints' summaries), never inside the time loop; in a decomposed run each process
sums its own particles and process 0 adds the sums (collective; None off process 0).
"""
from __future__ import annotations

import numpy as np

from taichi_sph.output.tasks import OutputTask, schedule

ENERGY_KEYS = ("kinetic_energy", "internal_energy", "plastic_work", "energy_remainder")


def energy_sums(sim, slots=None):
    """(n_bodies, 3) float64 [kinetic, internal, plastic work] [J] of each body, on process 0
    (None elsewhere; collective in a decomposed run). `slots`: sim.owned_slots() if read."""
    slots = sim.owned_slots() if slots is None else slots
    body = sim.owned_field("body", slots)
    mass = sim.owned_field("mass", slots).astype(np.float64)
    velocity = sim.owned_field("velocity", slots).astype(np.float64)
    energy = sim.owned_field("internal_energy", slots).astype(np.float64)
    work = sim.owned_field("plastic_work", slots).astype(np.float64)
    count = len(sim.scene.bodies)
    sums = np.zeros((count, 3))
    for column, values in enumerate((0.5 * mass * np.sum(velocity * velocity, axis=1),
                                     mass * energy, mass * work)):
        sums[:, column] = np.bincount(body, weights=values, minlength=count)[:count]
    return sim.processes.sum_on_root(sums)


def energy_budget(sums, initial) -> dict:
    """The ENERGY_KEYS of one body from its row of `energy_sums` and its initial values
    (`initial`: a dict with internal_energy and plastic_work, or None at t = 0)."""
    kinetic, internal, work = (float(v) for v in sums)
    internal_0 = internal if initial is None else float(initial["internal_energy"])
    work_0 = work if initial is None else float(initial["plastic_work"])
    return {"kinetic_energy": kinetic, "internal_energy": internal, "plastic_work": work,
            "energy_remainder": (internal - internal_0) - (work - work_0)}


def body_totals(sim, initial=None):
    """summary.json's `bodies`: mass, mass-weighted velocity, failed fraction (of the particles
    and of the mass), damage statistics (theory.md §4: mean and max of D over the body's
    particles, the fraction of them with D > 0.5), the fraction of its particles held at the
    debris density floor (theory.md §4.5), its smallest and largest h (theory.md §2.5) and
    its energy budget (ENERGY_KEYS, theory.md §9.2; `initial`: the bodies of t = 0, None when
    these are they) of each body (float64 sums; collective in a decomposed run, None off
    process 0)."""
    slots = sim.owned_slots()
    body = sim.owned_field("body", slots)
    mass = sim.owned_field("mass", slots).astype(np.float64)
    velocity = sim.owned_field("velocity", slots).astype(np.float64)
    failed = sim.owned_field("failed", slots) != 0
    damage = sim.owned_field("damage", slots).astype(np.float64)
    density = sim.owned_field("density", slots).astype(np.float64)
    h = sim.owned_field("smoothing_length", slots).astype(np.float64)
    ratio = sim.settings.debris_density_ratio
    # mass, momentum (3), count, failed count, failed mass, sum of D, count with D > 0.5,
    # count at the density floor
    sums = np.zeros((len(sim.scene.bodies), 10))
    extremes = np.zeros((len(sim.scene.bodies), 3))   # largest D, smallest and largest h
    for index, spec in enumerate(sim.scene.bodies):
        mask = body == index
        floor = ratio * sim.scene.materials[spec.material].density * (1.0 + 1.0e-6)
        sums[index, 0] = mass[mask].sum()
        sums[index, 1:4] = (mass[mask, None] * velocity[mask]).sum(axis=0)
        sums[index, 4:6] = mask.sum(), failed[mask].sum()
        sums[index, 6:9] = mass[mask & failed].sum(), damage[mask].sum(), (damage[mask] > 0.5).sum()
        sums[index, 9] = (mask & failed & (density <= floor)).sum()
        extremes[index] = ((damage[mask].max(), h[mask].min(), h[mask].max()) if mask.any()
                           else (0.0, np.inf, 0.0))
    extremes = [[sim.processes.allreduce(float(value), op) for value, op in
                 zip(row, ("max", "min", "max"))] for row in extremes]
    sums = sim.processes.sum_on_root(sums)
    energies = energy_sums(sim, slots)
    if sums is None:
        return None
    result = {}
    for index, body in enumerate(sim.scene.bodies):
        total, count = float(sums[index, 0]), sums[index, 4]
        result[body.name] = {"role": body.role, "mass": total,
                             "velocity": (sums[index, 1:4] / total if total else np.zeros(3)).tolist(),
                             "failed_fraction": float(sums[index, 5] / count) if count else 0.0,
                             "failed_mass_fraction": float(sums[index, 6] / total) if total else 0.0,
                             "damage_mean": float(sums[index, 7] / count) if count else 0.0,
                             "damage_max": float(extremes[index][0]),
                             "damage_above_half_fraction":
                                 float(sums[index, 8] / count) if count else 0.0,
                             "density_floor_fraction": float(sums[index, 9] / count) if count else 0.0,
                             "smoothing_length_min": float(extremes[index][1]),
                             "smoothing_length_max": float(extremes[index][2]),
                             **energy_budget(energies[index],
                                             None if initial is None else initial[body.name])}
    return result


class EnergyHistory(OutputTask):
    """summary.json's `energy_history`: at t = 0 and at every particle dump time (the
    `<particles every>` schedule, or only the end), one sample {time [s], step, energy (the sum
    over the bodies of K + E [J]), bodies: {name: ENERGY_KEYS [J]}} (module docstring).
    `initial_bodies`: summary.json's bodies at t = 0 (the remainder's reference; None off
    process 0); `samples`: the history so far (a resumed run's, from its checkpoint)."""

    name = kind = "energy"

    def __init__(self, settings, initial_bodies, samples=()):
        self.every = settings.particles.every if settings is not None and settings.particles else None
        self.initial_bodies = initial_bodies
        self.samples = [dict(sample) for sample in samples]

    def times(self, end_time):
        return schedule(self.every, end_time)

    def write(self, sim):
        sums = energy_sums(sim)   # collective
        if sums is None:
            return
        bodies = {spec.name: energy_budget(row, None if self.initial_bodies is None
                                           else self.initial_bodies[spec.name])
                  for spec, row in zip(sim.scene.bodies, sums)}
        sample = {"time": float(sim.time), "step": int(sim.step_count),
                  "energy": float(sums[:, 0].sum() + sums[:, 1].sum()), "bodies": bodies}
        if self.samples and self.samples[-1]["step"] == sample["step"]:
            self.samples[-1] = sample             # the same state (a stop at a dump time)
        else:
            self.samples.append(sample)

    def resume(self, time):
        """Drop the samples after `time` (a resumed run continues from a checkpoint there)."""
        self.samples = [s for s in self.samples if s["time"] <= time * (1.0 + 1e-12)]
