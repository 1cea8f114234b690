"""The Python API: build a simulation from a scene description, step it, read the state back.

    from taichi_sph.solver import runtime
    from taichi_sph import Simulation
    sim = Simulation(scene, arch="cpu")       # initialises Taichi, uploads the particles
    sim.advance_to(1e-6)                      # steps, the last one clipped to land on t
    state = sim.read_state()                  # dict of NumPy arrays, ordered by particle id

Host side only: every per-particle computation happens in the kernels of `schemes`,
`pair_loop`, `integrate`, `damage`, `neighbours` and `boundaries`. Inside the time loop the
host reads back two scalars per step (the next time step and the health flag).
"""
from __future__ import annotations


import numpy as np
import taichi as ti

from taichi_sph.scene.description import SceneDescription
from taichi_sph.solver import boundaries, damage, integrate, model, runtime, schemes
from taichi_sph.solver import pair_loop
from taichi_sph.solver.communicator import SingleProcess
from taichi_sph.solver.phases import PhaseTimes, timed
from taichi_sph.solver.collapse import collapse_failure
from taichi_sph.errors import InputError, NumericalFailure
from taichi_sph.solver.neighbours import NeighbourGrid
from taichi_sph.solver.state import ParticleState, initial_arrays, slope_rows
from taichi_sph.solver.state_io import StateIO


class Simulation(StateIO):
    """One run: model (constant tables) + state (Taichi arrays) + clock."""

    # Host-side values the next step depends on besides the particle arrays: a checkpoint saves
    # and restores them (taichi_sph/output/checkpoint.py; add any new one here, plain bool/int/float).
    RESUME_ATTRIBUTES = ("time", "step_count", "dt", "initial_dt", "_rates_current",
                         "max_smoothing_length")

    def __init__(self, scene: SceneDescription, arch: str = "cpu", precision: str | None = None,
                 check_neighbours: bool = True, processes=None, cpu_threads: int | None = None):
        """`processes`: the run's communicator (default SingleProcess: one process holds every
        particle; parallel/distributed.py passes its MPIProcesses); `cpu_threads`: Taichi's
        CPU threads (default: every core)."""
        model.validate(scene)
        self.scene = scene
        self.settings = scene.solver           # the model's settings (Model.settings)
        self.precision = precision or self.settings.precision
        self.processes = processes or SingleProcess()
        self.rank = self.processes.rank
        self.arch = runtime.init(arch, self.precision, cpu_threads=cpu_threads)
        self.phases = PhaseTimes(None if self.arch in ("x64", "arm64") else ti.sync)
        self.model = model.Model(scene, self.arch)
        self.damage_grid = None            # cell lists of the nonlocal average (damage.average)
        self.damage_plastic_cells = None   # its marked-cell prefix sums
        self.step_report = None            # (step, signal) per particle when the step collapses
        self._packs = {}                   # compute_rates' argument packs (_state_pack)
        self.n = scene.particle_count()
        self._allocate(self.n)
        self.status_real = runtime.ndarray(float, 1)
        self.status_int = runtime.ndarray(ti.i32, 1)
        self.status_largest_h = runtime.ndarray(float, 1)   # follow_density's largest h
        self.time = 0.0
        self.step_count = 0
        self._upload_initial_state()
        self.max_smoothing_length = self._max_smoothing_length()
        self._constitutive(accumulate=False)
        self.evaluate_rates()
        if check_neighbours:
            self._check_initial_neighbours()
        self.dt = self._health_check()
        self.initial_dt = self.dt
        self._rates_current = True  # rates belong to the current state (the seed's scheme needs it)

    # ----------------------------------------------------------------- set-up
    def _upload_initial_state(self):
        self._write_arrays(self._initial_arrays())

    def _initial_arrays(self, keep: np.ndarray | None = None) -> dict:
        """Set-up hook: state.initial_arrays of the scene (a decomposed run keeps its own)."""
        return initial_arrays(self.scene, self.model.material_names, keep, self.model.fixed_rows)

    def _check_initial_neighbours(self):
        counts = self.state.neighbour_count.to_numpy()[:self.n]
        owned = self.state.process.to_numpy()[:self.n] == self.rank
        lonely = np.flatnonzero((counts == 0) & owned)
        if len(lonely):
            body = self.state.body.to_numpy()
            names = sorted({self.model.body_names[b] for b in body[lonely]})
            raise InputError(f"{len(lonely)} particle(s) of body {', '.join(names)} have no neighbour "
                             f"within 2h at the start: h_factor {self.settings.h_factor} is too small "
                             "or the body is thinner than its dx")

    def _allocate(self, capacity: int):
        """Set-up hook: the arrays of the run's particles (a decomposed run sizes its own)."""
        self.allocate_particle_arrays(capacity)

    def allocate_particle_arrays(self, capacity: int):
        """New (zeroed) particle state and neighbour grid for `capacity` particles."""
        self.state = ParticleState(capacity, self.model.artificial_stress_on,
                                   slope_rows(self.settings))
        self.grid = NeighbourGrid(capacity)

    def _max_smoothing_length(self) -> float:
        return float(self.state.smoothing_length.to_numpy().max())

    # ----------------------------------------------------------------- kernels
    @timed("constitutive")
    def _constitutive(self, accumulate: bool):
        """The stress update's EOS, radial return and local damage; when `accumulate` (the
        step's last update) and the step ends a damage interval, the nonlocal average of the
        plastic increments summed since the last one, then damage and failure (theory.md §4,
        `<solver damage_interval>` n_D: steps n_D, 2 n_D, ... of the run's step count, which a
        checkpoint keeps, as it keeps the sums)."""
        s = self.state
        interval = self.settings.damage_interval
        integrate.constitutive(accumulate, self.model.plastic_heating, self.n, self.model.table,
                               s.material, s.density, s.internal_energy, s.thermal_energy,
                               s.deviatoric_stress, s.plastic_strain, s.plastic_strain_increment,
                               s.plastic_work, s.damage, s.failed,
                               s.strain_rate, s.pressure, s.sound_speed,
                               self.settings.debris_density_ratio,
                               int(self.step_count % interval == 0))
        if self.model.adaptive_smoothing:
            self._follow_density()
        if accumulate and self.model.nonlocal_damage:
            if (self.step_count + 1) % interval == 0:
                with self.phases.phase("damage"):
                    damage.nonlocal_damage(self)  # theory.md §4: average -> damage -> failure
            else:   # no average: 0 (its slots do not follow the particles when they are sorted)
                s.plastic_strain_increment_average.fill(0.0)

    def _follow_density(self):
        """h of every particle from its density (theory.md §2.5, integrate.follow_density),
        and the largest h over every process, for which the next neighbour grid is built (the
        grid follows h as it grows or shrinks: it is built at every rate evaluation)."""
        s, cfg = self.state, self.settings
        integrate.follow_density(self.n, cfg.h_min_factor, cfg.h_max_factor, self.model.table,
                                 s.material, s.body, self.model.reference_smoothing_length,
                                 s.density, s.smoothing_length, s.process, self.rank,
                                 self.status_largest_h)
        self.max_smoothing_length = float(
            self.processes.allreduce(float(self.status_largest_h[0]), "max"))

    def _adapt_beta(self, dt: float):
        s, cfg = self.state, self.settings
        integrate.adapt_beta(self.n, dt, cfg.beta_min, cfg.beta_max, cfg.beta_decay, cfg.beta_gain,
                             self.model.table, s.material, s.failed, s.density, s.density_rate,
                             s.sound_speed, s.smoothing_length, s.beta)

    @timed("rates")
    def evaluate_rates(self, reorder: bool = True):
        """Sort into cell order, then the pair loop's per-particle inputs, then the pair loop."""
        s = self.state
        self._build_grid(reorder)
        g = self.grid
        stress, impedance_volume, inverse_density_squared = s.pair_inputs()
        # failed + 2 body, for the contact rules of theory.md §4.4, §6, in the int scratch array
        # (free between a sort and the next): compute_rates reads it in place of the failed flags,
        # so that it takes no further array argument (the Vulkan limit: docs/taichi-notes.md)
        pair_tag = s.scratch_i
        # the contact's shear strength k = Y/sqrt(3) sees the temperature of theory.md §3.6, through
        # the thermal energy e_T of the temperature model (materials.temperature)
        pairs = {"pair_tag": pair_tag, "artificial_stress_tensor": s.artificial_stress,
                 "stress": stress, "impedance_volume": impedance_volume,
                 "inverse_density_squared": inverse_density_squared,
                 "shear_strength": s.shear_strength, "particle_size": s.particle_size}
        pair_inputs = self._pack(schemes.PairInputs, pairs)
        schemes.pair_inputs(self.model.artificial_stress_on, bool(self.settings.contact_shear_limit),
                            self.n, self._pack(schemes.PairSources,
                                               {k: getattr(s, k) for k in schemes.PAIR_SOURCES}),
                            int(self.settings.contact == "sliding"), self.model.table,
                            self.settings.artificial_stress_epsilon, pair_inputs)
        reconstruct = self.model.reconstruct
        pair_loop.compute_rates(
            self.model.scheme_id, self.model.artificial_stress_on, reconstruct,
            self.model.gradient_correction, self.model.image_level, *self.model.pair_batch,
            self.n, self._pack(pair_loop.HotInputs, {k: getattr(s, k) for k in pair_loop.HOT_INPUTS}),
            pair_inputs, self.model.params,
            self._pack(pair_loop.GridArrays, {k: getattr(g, k) for k in pair_loop.GRID_ARRAYS}),
            self.model.images, self.model.n_images,
            self._pack(pair_loop.Rates, {k: getattr(s, k) for k in pair_loop.RATES}),
            s.slopes, s.slopes_new, s.process, self.rank)
        if reconstruct:
            pair_loop.store_slopes(self.n, s.slopes, s.slopes_new)
        if self.model.has_fixed:     # particles held at rest (<... fixed="true">)
            integrate.hold_fixed(self.n, self.model.table, s.material, s.velocity, s.acceleration)

    def _pack(self, pack_type, arrays: dict):
        """An argument pack of compute_rates or pair_inputs (pair_loop.HotInputs, GridArrays,
        Rates; schemes.PairInputs, PairSources) holding `arrays`, made once per pack type and its members set again at each call
        (a sort swaps the state's arrays with the scratch arrays, a grown state or grid replaces
        them): building a pack costs ~0.3 ms of host time, setting its members ~0.04 ms
        (docs/studies/performance_kernel_arguments.md)."""
        pack = self._packs.get(pack_type)
        if pack is None:
            pack = self._packs[pack_type] = pack_type(**arrays)
        for name, array in arrays.items():
            pack[name] = array
        return pack

    @timed("grid")
    def _build_grid(self, reorder: bool):
        self.bin(self.grid, reorder)

    def bin(self, grid, reorder: bool):
        """Build `grid` (a neighbours.NeighbourGrid) over the current positions of the n
        particles, permuting them into its cell order when `reorder`."""
        grid.build(self.state, self.max_smoothing_length, reorder=reorder, n=self.n)

    def refresh_halo_for_average(self) -> bool:
        """Make every neighbour the nonlocal damage average reads current (damage.average): a
        single process holds them all; a decomposed run exchanges its halo again, or returns
        False when no particle of any process flowed plastically (every average is 0 then)."""
        return True

    @timed("health")
    def _health_check(self) -> float:
        """Run the time-step/health kernel; raise NumericalFailure on a non-finite particle."""
        s = self.state
        integrate.time_step_and_health(self.n, self.settings.cfl, self.model.table, s.material, s.failed,
                                       s.position, s.velocity, s.density, s.internal_energy,
                                       s.pressure, s.deviatoric_stress, s.sound_speed,
                                       s.smoothing_length, s.density_rate, self.status_real,
                                       self.status_int, self.settings.debris_density_ratio,
                                       s.process, self.rank)
        flag = int(self.status_int[0])
        if flag != integrate.NO_PROBLEM:
            slot, code = divmod(flag, 8)
            raise NumericalFailure(self._where(slot) + f": {integrate.QUANTITY_NAMES[code]} is not "
                                   "finite (NaN or inf)")
        if self.settings.fixed_dt:
            return float(self.settings.fixed_dt)
        return float(self.status_real[0])

    def _where(self, slot: int) -> str:
        pid = int(self.state.particle_id[slot])
        body = self.model.body_names[int(self.state.body[slot])]
        return (f"step {self.step_count}, t = {self.time:.6e} s: particle {pid} of body '{body}'")

    def _advance(self, step):
        s = self.state
        integrate.advance_from_start(self.n, step, s.position_start, s.velocity_start, s.density_start,
                                     s.internal_energy_start, s.deviatoric_stress_start, s.position,
                                     s.velocity, s.density, s.internal_energy, s.deviatoric_stress,
                                     s.acceleration, s.density_rate, s.internal_energy_rate,
                                     s.deviatoric_stress_rate)

    def _keep_inside(self):
        if self.model.n_planes:
            boundaries.keep_inside(self.n, self.state.position, self.state.velocity, self.model.planes,
                                   self.model.n_planes)

    # ----------------------------------------------------------------- stepping
    def step(self, max_dt: float | None = None) -> float:
        """Advance one step (the CFL step, or `max_dt` if smaller) and return the step taken."""
        s = self.state
        with self.phases.phase("integration"):   # the integrator's kernels: what the nested phases leave
            if self.settings.integrator == "euler":
                if not self._rates_current:
                    self.evaluate_rates()
                    self.dt = self._health_check()
                dt = self.dt if max_dt is None else min(self.dt, max_dt)
                integrate.euler_step(self.n, dt, s.position, s.velocity, s.density, s.internal_energy,
                                     s.deviatoric_stress, s.acceleration, s.density_rate,
                                     s.internal_energy_rate, s.deviatoric_stress_rate)
                self._keep_inside()
                self._constitutive(accumulate=True)
            else:
                dt = self.dt if max_dt is None else min(self.dt, max_dt)
                integrate.save_start(self.n, s.position, s.velocity, s.density, s.internal_energy,
                                     s.deviatoric_stress, s.position_start, s.velocity_start,
                                     s.density_start, s.internal_energy_start, s.deviatoric_stress_start)
                self._advance(0.5 * dt)
                self._keep_inside()
                self._constitutive(accumulate=False)
                self.evaluate_rates()
                self._advance(dt)
                self._keep_inside()
                self._constitutive(accumulate=True)
            if self.model.adaptive_beta:
                self._adapt_beta(dt)
            self.time += dt
            self.step_count += 1
            self._rates_current = False
            if self.settings.integrator != "euler":
                self.dt = self._health_check()
            self._check_time_step()
        return dt

    def _check_time_step(self):
        if self.dt < self.settings.dt_collapse_ratio * self.initial_dt:
            raise collapse_failure(self)

    def advance_to(self, target_time: float, max_steps: int | None = None, callback=None) -> int:
        """Step until `target_time` (the last step clipped to land on it). Returns steps taken."""
        taken = 0
        while self.time < target_time * (1.0 - 1e-12):
            if max_steps is not None and taken >= max_steps:
                break
            self.step(max_dt=target_time - self.time)
            taken += 1
            if callback is not None:
                callback(self)
        return taken

    def refresh(self):
        """Recompute pressures and rates after `write_state` changed the primary state."""
        self._constitutive(accumulate=False)
        self.evaluate_rates()
        self.dt = self._health_check()
        self._rates_current = True

    def diagnostics(self) -> dict:
        """Total momentum and energies of every process's own particles (float64 sums on the
        host, then over the processes: collective; for scheduled output only)."""
        slots = self.owned_slots()
        m, u, e = (self.owned_field(name, slots).astype(np.float64)
                   for name in ("mass", "velocity", "internal_energy"))
        local = np.concatenate([(m[:, None] * u).sum(axis=0),
                                [0.5 * float(np.sum(m * np.sum(u * u, axis=1))), float(np.sum(m * e))]])
        total = self.processes.sum_everywhere(local)
        return {"momentum": total[:3].tolist(), "kinetic_energy": float(total[3]),
                "internal_energy": float(total[4]), "energy": float(total[3] + total[4])}

    @property
    def total_particles(self) -> int:
        """Particles of the whole run (a decomposed run's processes hold parts of them)."""
        return self.n

    def memory_bytes(self) -> int:
        """Bytes of device memory held by particle and grid arrays, the nonlocal average's
        included where a material has a failure length (allocated at its first call: counted
        from the start, damage.average_bytes)."""
        total = self.state.nbytes() + self.grid.nbytes()
        if self.model.nonlocal_damage:
            total += damage.average_bytes(self.state.n, self.damage_grid, self.damage_plastic_cells)
        return total
