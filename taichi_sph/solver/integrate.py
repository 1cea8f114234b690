"""Time integration (theory.md §8): the CFL step, the seed's scheme and the default
second-order predictor-corrector, the constitutive update after each stress update, and the
health check that stops a run on NaN/inf.

Predictor-corrector (Monaghan 1989, one rate evaluation per step): with R^{n-1/2} the rates of the
previous evaluation,
    y^{n+1/2} = y^n + dt/2 R^{n-1/2},   R^{n+1/2} = R(y^{n+1/2}),   y^{n+1} = y^n + dt R^{n+1/2},
and positions drift with the mid-step velocity, x^{n+1} = x^n + dt u^{n+1/2}. The predictor's
rate is O(dt) off, which makes y^{n+1/2} O(dt^2) off and the step second-order accurate.
Seed scheme (first order): x += dt (u + dt/2 du/dt), all other quantities forward Euler.
"""

import taichi as ti

from taichi_sph.solver import materials as mat

# health codes: which quantity of a particle was found not finite
BAD_POSITION, BAD_VELOCITY, BAD_DENSITY, BAD_ENERGY, BAD_PRESSURE, BAD_STRESS = range(1, 7)
QUANTITY_NAMES = {BAD_POSITION: "position", BAD_VELOCITY: "velocity", BAD_DENSITY: "density",
                  BAD_ENERGY: "internal_energy", BAD_PRESSURE: "pressure",
                  BAD_STRESS: "deviatoric_stress"}
NO_PROBLEM = 2 ** 31 - 1
FINITE_LIMIT = 1.0e37  # larger than any physical value in SI, below the f32 maximum


@ti.kernel
def save_start(n: ti.i32, position: ti.types.ndarray(ndim=1),
               velocity: ti.types.ndarray(ndim=1),
               density: ti.types.ndarray(dtype=float, ndim=1),
               internal_energy: ti.types.ndarray(dtype=float, ndim=1),
               deviatoric_stress: ti.types.ndarray(ndim=1),
               position_start: ti.types.ndarray(ndim=1),
               velocity_start: ti.types.ndarray(ndim=1),
               density_start: ti.types.ndarray(dtype=float, ndim=1),
               internal_energy_start: ti.types.ndarray(dtype=float, ndim=1),
               deviatoric_stress_start: ti.types.ndarray(ndim=1)):
    for i in range(n):
        position_start[i] = position[i]
        velocity_start[i] = velocity[i]
        density_start[i] = density[i]
        internal_energy_start[i] = internal_energy[i]
        deviatoric_stress_start[i] = deviatoric_stress[i]


@ti.kernel
def advance_from_start(n: ti.i32, step: float,
                       position_start: ti.types.ndarray(ndim=1),
                       velocity_start: ti.types.ndarray(ndim=1),
                       density_start: ti.types.ndarray(dtype=float, ndim=1),
                       internal_energy_start: ti.types.ndarray(dtype=float, ndim=1),
                       deviatoric_stress_start: ti.types.ndarray(ndim=1),
                       position: ti.types.ndarray(ndim=1),
                       velocity: ti.types.ndarray(ndim=1),
                       density: ti.types.ndarray(dtype=float, ndim=1),
                       internal_energy: ti.types.ndarray(dtype=float, ndim=1),
                       deviatoric_stress: ti.types.ndarray(ndim=1),
                       acceleration: ti.types.ndarray(ndim=1),
                       density_rate: ti.types.ndarray(dtype=float, ndim=1),
                       internal_energy_rate: ti.types.ndarray(dtype=float, ndim=1),
                       deviatoric_stress_rate: ti.types.ndarray(ndim=1)):
    """y = y_start + step * R; positions drift with the current (predicted) velocity."""
    for i in range(n):
        position[i] = position_start[i] + step * velocity[i]
        velocity[i] = velocity_start[i] + step * acceleration[i]
        density[i] = density_start[i] + step * density_rate[i]
        internal_energy[i] = internal_energy_start[i] + step * internal_energy_rate[i]
        deviatoric_stress[i] = deviatoric_stress_start[i] + step * deviatoric_stress_rate[i]


@ti.kernel
def hold_fixed(n: ti.i32, table: ti.types.ndarray(dtype=float, ndim=2),
               material: ti.types.ndarray(dtype=ti.i32, ndim=1),
               velocity: ti.types.ndarray(ndim=1), acceleration: ti.types.ndarray(ndim=1)):
    """Particles held at rest (a material row with materials.FIXED, <... fixed="true">): zero
    velocity and acceleration after every rate evaluation, so that neither integrator moves
    them; they keep their density, stress and energy rates (a clamped support deforms with
    the body's stresses, it does not move). Their pairs' energy terms still balance: the work
    of a force on a particle at rest is zero (theory.md §7.6)."""
    for i in range(n):
        if table[material[i], mat.FIXED] > 0.5:
            velocity[i] = ti.Vector([0.0, 0.0, 0.0])
            acceleration[i] = ti.Vector([0.0, 0.0, 0.0])


@ti.kernel
def euler_step(n: ti.i32, dt: float,
               position: ti.types.ndarray(ndim=1),
               velocity: ti.types.ndarray(ndim=1),
               density: ti.types.ndarray(dtype=float, ndim=1),
               internal_energy: ti.types.ndarray(dtype=float, ndim=1),
               deviatoric_stress: ti.types.ndarray(ndim=1),
               acceleration: ti.types.ndarray(ndim=1),
               density_rate: ti.types.ndarray(dtype=float, ndim=1),
               internal_energy_rate: ti.types.ndarray(dtype=float, ndim=1),
               deviatoric_stress_rate: ti.types.ndarray(ndim=1)):
    """The seed's scheme: x += dt (u + dt/2 a); u, rho, e, S forward Euler."""
    for i in range(n):
        a = acceleration[i]
        position[i] += dt * (velocity[i] + 0.5 * dt * a)
        velocity[i] += dt * a
        density[i] += dt * density_rate[i]
        internal_energy[i] += dt * internal_energy_rate[i]
        deviatoric_stress[i] += dt * deviatoric_stress_rate[i]


@ti.kernel
def constitutive(accumulate: ti.template(), plastic_heating: ti.template(), n: ti.i32,
                 table: ti.types.ndarray(dtype=float, ndim=2),
                 material: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 density: ti.types.ndarray(dtype=float, ndim=1),
                 internal_energy: ti.types.ndarray(dtype=float, ndim=1),
                 thermal_energy: ti.types.ndarray(dtype=float, ndim=1),
                 deviatoric_stress: ti.types.ndarray(ndim=1),
                 plastic_strain: ti.types.ndarray(dtype=float, ndim=1),
                 plastic_strain_increment: ti.types.ndarray(dtype=float, ndim=1),
                 plastic_work: ti.types.ndarray(dtype=float, ndim=1),
                 damage: ti.types.ndarray(dtype=float, ndim=1),
                 failed: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 strain_rate: ti.types.ndarray(dtype=float, ndim=1),
                 pressure: ti.types.ndarray(dtype=float, ndim=1),
                 sound_speed: ti.types.ndarray(dtype=float, ndim=1),
                 debris_density_ratio: float, restart_increments: ti.i32):
    """EOS, radial return, damage, failure (materials.constitutive_update) for every particle;
    the plastic increments d eps_p are summed for the nonlocal damage average (damage.py):
    when `accumulate`, plastic_strain_increment = d eps_p if `restart_increments` (the first step
    after an average: its sum is the increments since the last one), += d eps_p otherwise; a
    stress update that does not accumulate (the predictor's) leaves it. With an average every
    step (damage_interval 1) it is the step's d eps_p, as before damage_interval. The specific
    plastic work w_p and the thermal energy e_T of the temperature (theory.md §3.6:
    `plastic_heating` under <solver temperature="plastic-work">, else e_T = e) are updated. The
    pair loop's sigma = -p I + S (and the artificial stress) follow in schemes.pair_inputs.

    Debris floor (not in the specification; theory.md §4.5): a failed particle carries no tension,
    so nothing stops its continuity density from falling when its neighbours fly apart, and
    d rho/dt = sum m_k u_ik . grad W does not shrink with rho: an isolated piece of debris
    drives rho -> 0 and the CFL term h (d rho/dt) / rho collapses the time step. Its density
    is kept >= debris_density_ratio x rho0 (its mass, momentum and energy are untouched)."""
    for i in range(n):
        m = material[i]
        if failed[i] != 0:
            density[i] = ti.max(density[i], debris_density_ratio * table[m, mat.RHO0])
        p, c, s, eps_p, d_eps, w_p, heat, d, is_failed = mat.constitutive_update(
            table, m, density[i], internal_energy[i], thermal_energy[i], deviatoric_stress[i],
            plastic_strain[i], plastic_work[i], damage[i], failed[i], strain_rate[i], accumulate,
            plastic_heating)
        pressure[i] = p
        sound_speed[i] = c
        deviatoric_stress[i] = s
        plastic_strain[i] = eps_p
        if ti.static(accumulate):
            if restart_increments != 0:
                plastic_strain_increment[i] = d_eps
            else:
                plastic_strain_increment[i] += d_eps
        plastic_work[i] = w_p
        thermal_energy[i] = heat
        damage[i] = d
        failed[i] = is_failed


@ti.kernel
def follow_density(n: ti.i32, h_min_factor: float, h_max_factor: float,
                   table: ti.types.ndarray(dtype=float, ndim=2),
                   material: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   body: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   reference_smoothing_length: ti.types.ndarray(dtype=float, ndim=1),
                   density: ti.types.ndarray(dtype=float, ndim=1),
                   smoothing_length: ti.types.ndarray(dtype=float, ndim=1),
                   process: ti.types.ndarray(dtype=ti.i32, ndim=1), rank: ti.i32,
                   largest: ti.types.ndarray(dtype=float, ndim=1)):
    """The variable smoothing length of theory.md §2.5 (solver smoothing_length="adaptive"):
        h_i = clamp(h0_i (rho0_i / rho_i)^(1/3), h_min_factor h0_i, h_max_factor h0_i),
    h0_i = h_factor dx of particle i's body (`reference_smoothing_length[body]`). This is the
    exact integral of dh_i/dt = -(h_i / 3 rho_i) drho_i/dt along the particle's density, so it
    adds no integration error of its own (and the clamp no hysteresis); called after every
    density update (the predictor's and the corrector's, after the debris floor). Grad-h terms
    (Springel & Hernquist 2002) are neglected, as theory.md §2.5 says: they need a summation
    density, and this solver integrates the continuity equation. largest[0] = the largest h of
    the particles owned by process `rank` (the neighbour grid is built for it)."""
    largest[0] = 0.0
    for i in range(n):
        h0 = reference_smoothing_length[body[i]]
        ratio = table[material[i], mat.RHO0] / density[i]
        h = ti.min(ti.max(h0 * ti.pow(ratio, 1.0 / 3.0), h_min_factor * h0), h_max_factor * h0)
        smoothing_length[i] = h
        if process[i] == rank:
            ti.atomic_max(largest[0], h)


@ti.func
def longitudinal_speed(table: ti.template(), material, failed, sound_speed, density):
    """C_l of a particle (materials.longitudinal_sound_speed); mu = 0 once it has failed."""
    mu = table[material, mat.SHEAR] * ti.cast(failed == 0, float)
    return mat.longitudinal_sound_speed(sound_speed, mu, density)


@ti.kernel
def adapt_beta(n: ti.i32, dt: float, beta_min: float, beta_max: float, decay: float, gain: float,
               table: ti.types.ndarray(dtype=float, ndim=2),
               material: ti.types.ndarray(dtype=ti.i32, ndim=1),
               failed: ti.types.ndarray(dtype=ti.i32, ndim=1),
               density: ti.types.ndarray(dtype=float, ndim=1),
               density_rate: ti.types.ndarray(dtype=float, ndim=1),
               sound_speed: ti.types.ndarray(dtype=float, ndim=1),
               smoothing_length: ti.types.ndarray(dtype=float, ndim=1),
               beta: ti.types.ndarray(dtype=float, ndim=1)):
    """The adaptive hybrid coefficient (theory.md §5.4, solver beta_mode="adaptive").

    Shock sensor: the source-decay equation of Morris & Monaghan (1997, J. Comput. Phys. 136,
    41) for the viscosity coefficient alpha, written for beta:
        d beta/dt = -(beta - beta_min) / tau + S (beta_max - beta),
        S = g max(-div u, 0),  tau = h / (decay * C_l),  C_l = sqrt(c^2 + 4 mu / (3 rho)),
    with div u = -(d rho/dt)/rho, the continuity equation's rate of the last evaluation. Beta
    grows where the material is compressed (a shock or a closing contact) and relaxes to
    beta_min over a few h/C_l behind it; isochoric plastic flow (div u = 0) does not raise it.
    The gain g (1 in Morris & Monaghan; ours): the source integrates to g ln(rho/rho_0) over a
    compression, so a shock raises beta by at most about (beta_max - beta) g eta, eta the
    volumetric strain: with g = 1 by ~0.1 in steel on steel at 1 km/s (theory.md §5.4).
    Over one step the coefficients are frozen and the linear equation is integrated exactly,
        beta <- beta_eq + (beta - beta_eq) exp(-b dt),  b = 1/tau + S,
        beta_eq = (beta_min / tau + S beta_max) / b,
    so beta stays in [beta_min, beta_max] for any dt."""
    for i in range(n):
        c_l = longitudinal_speed(table, material[i], failed[i], sound_speed[i], density[i])
        relax = decay * c_l / smoothing_length[i]
        source = gain * ti.max(density_rate[i] / density[i], 0.0)
        b = relax + source
        beta_eq = (beta_min * relax + source * beta_max) / b
        beta[i] = beta_eq + (beta[i] - beta_eq) * ti.exp(-b * dt)


@ti.func
def _finite(x):
    return ti.abs(x) < FINITE_LIMIT  # False for NaN too


@ti.kernel
def time_step_and_health(n: ti.i32, cfl: float,
                         table: ti.types.ndarray(dtype=float, ndim=2),
                         material: ti.types.ndarray(dtype=ti.i32, ndim=1),
                         failed: ti.types.ndarray(dtype=ti.i32, ndim=1),
                         position: ti.types.ndarray(ndim=1),
                         velocity: ti.types.ndarray(ndim=1),
                         density: ti.types.ndarray(dtype=float, ndim=1),
                         internal_energy: ti.types.ndarray(dtype=float, ndim=1),
                         pressure: ti.types.ndarray(dtype=float, ndim=1),
                         deviatoric_stress: ti.types.ndarray(ndim=1),
                         sound_speed: ti.types.ndarray(dtype=float, ndim=1),
                         smoothing_length: ti.types.ndarray(dtype=float, ndim=1),
                         density_rate: ti.types.ndarray(dtype=float, ndim=1),
                         status_real: ti.types.ndarray(dtype=float, ndim=1),
                         status_int: ti.types.ndarray(dtype=ti.i32, ndim=1),
                         debris_density_ratio: float,
                         process: ti.types.ndarray(dtype=ti.i32, ndim=1), rank: ti.i32):
    """status_real[0] = CFL step of theory.md §8.4,
        dt = cfl min_i h_i / sqrt(max(C_l,i, |u_i|)^2 + (h_i drho_i/dt / rho_i)^2);
    status_int[0] = 8 * (first particle slot with a non-finite quantity) + quantity code.
    Over the particles owned by process `rank` (all of them in a single-process run; the halo
    copies of a decomposed run are skipped)."""
    status_real[0] = 1.0e30
    status_int[0] = NO_PROBLEM
    for i in range(n):
        if process[i] != rank:
            continue
        rho = density[i]
        u = velocity[i]
        x = position[i]
        s = deviatoric_stress[i]
        code = 0
        if not (_finite(x[0]) and _finite(x[1]) and _finite(x[2])):
            code = BAD_POSITION
        elif not (_finite(u[0]) and _finite(u[1]) and _finite(u[2])):
            code = BAD_VELOCITY
        elif not (_finite(rho) and rho > 0.0):
            code = BAD_DENSITY
        elif not _finite(internal_energy[i]):
            code = BAD_ENERGY
        elif not _finite(pressure[i]):
            code = BAD_PRESSURE
        elif not _finite(mat.double_contraction(s)):
            code = BAD_STRESS
        if code != 0:
            ti.atomic_min(status_int[0], i * 8 + code)
        else:
            step, _ = cfl_step(cfl, table, material[i], failed[i], u, rho, sound_speed[i],
                               smoothing_length[i], density_rate[i], debris_density_ratio)
            ti.atomic_min(status_real[0], step)


@ti.func
def cfl_step(cfl, table: ti.template(), m, failed, u, rho, sound_speed, h, density_rate,
             debris_density_ratio):
    """(The CFL step of one particle, cfl h / sqrt(max(C_l, |u|)^2 + (h drho/dt / rho)^2),
    its signal speed max(C_l, |u|)) (theory.md §8). Debris at its density floor (failed,
    density falling, at debris_density_ratio rho0) has no compression term: its density no
    longer falls."""
    signal = ti.max(longitudinal_speed(table, m, failed, sound_speed, rho), u.norm())
    compression = h * density_rate / rho
    floor = debris_density_ratio * table[m, mat.RHO0]
    if failed != 0 and density_rate < 0.0 and rho <= floor * (1.0 + 1.0e-6):
        compression = 0.0
    return cfl * h / ti.sqrt(signal * signal + compression * compression), signal


@ti.kernel
def cfl_steps(n: ti.i32, cfl: float, table: ti.types.ndarray(dtype=float, ndim=2),
              material: ti.types.ndarray(dtype=ti.i32, ndim=1),
              failed: ti.types.ndarray(dtype=ti.i32, ndim=1),
              velocity: ti.types.ndarray(ndim=1),
              density: ti.types.ndarray(dtype=float, ndim=1),
              sound_speed: ti.types.ndarray(dtype=float, ndim=1),
              smoothing_length: ti.types.ndarray(dtype=float, ndim=1),
              density_rate: ti.types.ndarray(dtype=float, ndim=1), debris_density_ratio: float,
              step: ti.types.ndarray(dtype=float, ndim=1),
              signal: ti.types.ndarray(dtype=float, ndim=1)):
    """step[i], signal[i] = cfl_step of each particle (the report of a collapsed step: which
    particle limits it)."""
    for i in range(n):
        step[i], signal[i] = cfl_step(cfl, table, material[i], failed[i], velocity[i], density[i],
                                      sound_speed[i], smoothing_length[i], density_rate[i],
                                      debris_density_ratio)
