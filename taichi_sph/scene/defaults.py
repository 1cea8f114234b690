"""Every default of taichi_sph in one place, one comment per key.

Units are SI throughout (m, s, kg, Pa, K, J/kg). The scene reader, the Python API and the CLI
all take their defaults from here, so a default changes in exactly one place.
"""

SOLVER = {
    "scheme": "hybrid",            # classic | riemann | viscosity | hybrid (theory.md §5)
    "beta": 0.5,                   # hybrid blending (1-beta)*classic + beta*Riemann; the seed found 0.5 best
    "beta_mode": "constant",       # constant (beta everywhere, the seed's) | adaptive (shock sensor, theory.md §5.4)
    "beta_min": 0.1,               # adaptive: floor and start value of beta (alpha_min as used with Morris & Monaghan 1997)
    "beta_max": 1.0,               # adaptive: ceiling of beta (alpha_max as used with Morris & Monaghan 1997)
    "beta_decay": 0.1,             # adaptive: l of the decay time tau = h / (l C_l) (Morris & Monaghan 1997)
    "beta_gain": 1.0,              # adaptive: g, source g max(-div u, 0); 1 is Morris & Monaghan's (ours, not theirs)
    "end_time": 1.0e-5,            # simulated time to reach [s]
    "cfl": 0.3,                    # alpha of the time-step formula, theory.md §8.4 (seed range 0.2-0.4)
    "h_factor": 1.3,               # smoothing length h = h_factor * dx (theory.md §2.2)
    "integrator": "predictor-corrector",  # predictor-corrector (2nd order, default) | euler (the seed's)
    "precision": "f32",            # f32 | f64 floating point for all particle data
    "artificial_stress": False,    # Monaghan-Gray artificial stress against tensile instability
    "artificial_stress_epsilon": 0.3,  # epsilon of Gray, Monaghan & Swift (2001), eq. (30)
    "artificial_stress_exponent": 4.0,  # n of Gray, Monaghan & Swift (2001), f = (W(r)/W(dx))^n
    "av_alpha": 1.0,               # Monaghan artificial viscosity linear coefficient a (theory.md §5.3)
    "av_beta": 2.0,                # Monaghan artificial viscosity quadratic coefficient b
    "fixed_dt": None,              # if set [s], overrides the CFL step (convergence studies)
    "max_steps": None,             # optional cap on the number of steps
    "damage_interval": 1,          # n_D: the nonlocal damage average every n_D steps, over the plastic
                                   # increments since the last one (theory.md §4); 1: every step.
                                   # A larger default needs a measurement that it changes no seed
                                   # outcome and no V50 by more than its bracket (theory.md §4)
    "dt_collapse_ratio": 1.0e-6,   # stop when dt < ratio * initial dt (numerical failure)
    "debris_density_ratio": 0.01,  # a failed particle's density stays >= this x rho0 (debris)
    "reconstruction": "linear",    # Riemann states: linear | linear-stress | none (first order, P&M 2002);
                                   # linear: MUSCL-type velocities, slopes from the last L; linear-stress:
                                   # the tractions too (theory.md §5.5, measured there)
    "contact_shear_limit": True,   # Riemann contact: |shear traction t*_t| <= min(k_i, k_k), k = Y/sqrt(3)
                                   # (theory.md §5.6); False gives the plain acoustic solution
    "contact": "sliding",          # bodies meet through a contact: no tension, shear <= friction (theory.md §6);
                                   # welded: bonded, every pair an ordinary pair (revision 1)
    "contact_friction": 0.0,       # Coulomb coefficient mu_f of contacts between bodies (theory.md §6 default 0)
    "gradient_correction": "off",  # on: L <- L B, B = [sum_k V_k (x_k - x_i) (x) grad_i W_ik]^-1 (theory.md §2.4)
    # B = I unless 4 det M / (tr M)^2, a lower bound of the smallest eigenvalue of the
    # (symmetric, positive semi-definite) moment matrix M, reaches this: then |B| <= 20. A lattice
    # particle (h = 1.3 dx) has 0.44 in the bulk, >= 0.17 on a face, 0.12 on an edge and at a
    # corner; a line or plane of particles (debris) 0 (theory.md §2.4)
    "gradient_correction_min_eigenvalue": 0.05,
    "smoothing_length": "constant",  # adaptive: h_i = h_factor dx_i (rho0_i/rho_i)^(1/3), clamped (theory.md §2.5);
                                     # constant: h_i = h_factor dx_i for the whole run (revision 1)
    "h_min_factor": 0.5,           # adaptive h >= h_min_factor h_factor dx_i (theory.md §2.5 default)
    "h_max_factor": 3.0,           # adaptive h <= h_max_factor h_factor dx_i (theory.md §2.5 default)
    "energy_split": "own-stress",  # how an ordinary pair's stress work divides between its particles in the
                                   # classic form (classic, viscosity, hybrid's classic half): own-stress: each
                                   # the work of its own stress, de_i = -m_k (u_i - u_k).(sigma_i/rho_i^2) grad W
                                   # (the form of the continuity equation: Monaghan 1992 eq. 2.23; Gray,
                                   # Monaghan & Swift 2001), which keeps e of a reversible elastic cycle >= 0;
                                   # half: each half of it (physics.md §3.1), which leaves interior particles
                                   # below e = 0. Same totals, same seed outcomes (theory.md §5.1)
    "temperature": "plastic-work",  # T of Johnson-Cook strength and damage (theory.md §3.6):
                                    # plastic-work: T = T0 + taylor_quinney/c_v int sigma_eq d eps_p / rho;
                                    # internal-energy: revision 2's T = T_room + (e - e0)/c_v
}

# Johnson-Cook and thermal defaults applied when a material does not set them
MATERIAL = {
    "eos": "murnaghan",            # murnaghan | mie-gruneisen | tillotson
    "murnaghan_n": 1.0,            # Murnaghan exponent n; 1 gives a linear p = K (rho/rho0 - 1)
    "shear_modulus": 0.0,          # mu [Pa]; 0 makes a fluid-like material
    "strength": "none",            # none (elastic, no yield) | von-mises | johnson-cook
    "yield_stress": float("inf"),  # Y [Pa] of the von Mises model
    "jc_strain_rate_ref": 1.0,     # reference strain rate of Johnson-Cook [1/s]
    "jc_rate_form": "log",         # log: 1 + C ln(rate/rate0), rate >= rate0 (Johnson & Cook 1983);
                                   # power: (1 + rate/rate0)^C (Borvik et al. 2001); damage's D4 alike
    "room_temperature": 293.0,     # T_room [K], theory.md §3.6
    "melt_temperature": float("inf"),  # T_melt [K]; inf disables thermal softening
    "specific_heat": float("inf"), # c_v [J/kg/K]; inf keeps T = T_room
    "taylor_quinney": 0.9,         # chi: share of the plastic work that heats, 0..1 (theory.md §3.6;
                                   # Taylor & Quinney 1934)
    "failure_strain": float("inf"),  # D1: fail when plastic strain >= D1; inf disables
    "spall_pressure": float("inf"),  # fail when p < -spall_pressure; inf disables
    # Johnson-Cook (1985) damage, theory.md §4: eps_f = max(eps_f,min, [D1 + D2 exp(D3 s*)]
    # [1 + D4 ln rate*] [1 + D5 T*]); D1 is failure_strain. 0 for D2..D5 gives eps_f = D1 (the seed)
    "failure_d2": 0.0,             # D2 (multiplies exp(D3 sigma*))
    "failure_d3": 0.0,             # D3 (triaxiality exponent; negative for metals)
    "failure_d4": 0.0,             # D4 (strain-rate term)
    "failure_d5": 0.0,             # D5 (temperature term)
    "failure_strain_min": 0.01,    # eps_f,min: the floor of eps_f (theory.md §4)
    "failure_triaxiality_cutoff": -1.0 / 3.0,  # sigma*_c: no damage where sigma* < this
                                   # (Bao & Wierzbicki 2005); -inf reproduces LS-DYNA *MAT_015
    "failure_length": 0.0,         # l [m]: nonlocal averaging length of the damage drive; 0 = local rule
    "critical_damage": 1.0,        # D_c: a particle fails when its damage reaches it (JC 1985: 1)
    "tillotson_a": 0.5,            # Tillotson a: 0.5 for every material of Tillotson (1962)
    "tillotson_b": 1.5,            # Tillotson b (1.63 aluminium, 1.5 iron and basalt)
    "tillotson_alpha": 5.0,        # Tillotson alpha of the expanded states (5 for metals, rock)
    "tillotson_beta": 5.0,         # Tillotson beta of the expanded states
    "tillotson_sound_floor": 0.01,  # c >= this x sqrt(A/rho0) in expanded states (c^2 > 0)
}

NEIGHBOURS = {
    "cells_per_support": 1,        # cell edge = 2 h_max / this (the search reaches this many cells each way);
                                   # 1 measured fastest on CPU (2 gives fewer candidates, more row overhead)
    "max_cells_per_particle": 1,   # cap of grid cells per particle; past it the cells grow (slower, still exact)
    "min_cell_capacity": 1 << 12,  # grid cells allocated at least
    "scan_block": 1024,            # block size of the two-level prefix sum over cells
    "reduce_block": 256,           # particles per block of the bounding-box min/max (one atomic per block)
    "cpu_pair_batch": 128,         # CPU pair loop: accepted neighbours collected per batch, then evaluated
                                   # in one vectorised loop (0: evaluate each at once, as on GPUs)
    "cpu_pair_pad": 32,            # batches are padded with zero-weight pairs to a multiple of this
                                   # (LLVM's vector width x interleave for this loop, 8 x 4)
}

ARCH_CHOICES = ("cpu", "gpu", "cuda", "vulkan", "metal")  # every --arch value (solver/runtime.ARCHES)

RUNTIME = {
    "arch": "cpu",                 # one of ARCH_CHOICES
    "precision": "f32",            # default floating point precision
    "checkpoint_wall": 1800.0,     # wall seconds between the checkpoints a run writes besides the
                                   # scene's (--checkpoint-wall; None: none): a killed run loses less
}

# <output> of a scene file (scene/reader.py)
OUTPUT = {
    "dir": "out/{scene}",          # output directory; {scene} is replaced by the scene name
    "every_fraction": 0.01,        # default <output every> = this fraction of solver end_time
    "checkpoint_every": None,      # period of restart checkpoints [s]; None = none
}

# <frames> of <output>: rendered images
FRAMES = {
    "field": "velocity_magnitude",  # scalar field that colours the particles
    "width": 1280,                 # image width [pixels]
    "height": 720,                 # image height [pixels]
    "up": (0.0, 0.0, 1.0),         # camera up direction
    "fov": 0.6981317007977318,     # vertical field of view [rad] (40 degrees)
    "failed": "grey",              # failed particles: grey (dark grey, out of the automatic range)
                                   # | field (coloured by the field like the others: a debris cloud)
    "renderer": "splat",           # splat (Taichi kernels on the run's device: output/rasterise.py;
                                   # 4x faster than GGUI on software Vulkan,
                                   # docs/studies/performance_frame_renderers.md)
                                   # | ggui (GGUI on Vulkan: the same picture)
}

# the scene reader's checks (scene/reader.py)
SCENE = {
    "max_symmetry_planes": 3,      # at most three mutually perpendicular symmetry planes
    "perpendicular_tolerance": 1e-6,  # |n1 . n2| below this counts as perpendicular
    "overlap_warning_particles": 1,  # warn when at least this many particles of a body lie in another
}

# Domain-decomposed runs over MPI (parallel/distributed.py)
PARALLEL = {
    "capacity_factor": 1.5,        # particle slots per process = this x its own particles + extra
    "capacity_extra": 4096,        # (room for the halo copies and arriving migrants; grows if short)
    "halo_margin": 1.0e-3,         # halo width = 2 h_max (1 + this): round-off of the pair distance test
    "rebalance_every": 50,         # steps between checks of the load balance (0: never rebalance)
    "rebalance_imbalance": 1.10,   # cut the boxes again when max/mean particles per process exceeds this
    "rebalance_sample": 200_000,   # positions gathered (over all processes) to cut the new boxes
}

# The size of a run, estimated before any particle is made (footprint.py). Measured with
# ru_maxrss (python3 3.11, Taichi 1.7.4, x64, f32) on scenes/cube.xml at dx 0.2 and 0.1 mm
# (316 000 and 2 530 000 particles): after ti.init the process held 112 MiB; generation
# (load_scene) peaked 86 and 70 B/particle above that; generation + Simulation set-up peaked
# 627 and 587 B/particle, a line of 582 B/particle + 14 MB, of which memory_bytes() = 348.
FOOTPRINT = {
    "volume_samples": 1 << 16,     # points per body for its volume (std. error < 1.3 % for a
                                   # body filling >= 1 % of its bounding box); any dx, same cost
    "sample_seed": 15,             # seed of those points: a scene always gets the same estimate
    "host_bytes_per_particle_generation": 90,  # host peak of generating (load_scene): 86, 70
                                               # measured
    "host_bytes_per_particle_setup": 240,      # host peak of generation + set-up beside the device
                                   # arrays: 582 - 348 = 234 measured (the float64 initial arrays)
    "host_fixed_bytes": 128 << 20, # Python + Taichi after ti.init (112 MiB measured) + the 14 MB
    "gpu_fixed_bytes": 1 << 30,    # device memory of Taichi's GPU runtime besides the arrays
                                   # (CUDA preallocates ti.init's device_memory_GB, 1 GB by default)
    "gpu_memory_bytes": None,      # free memory assumed for a GPU that reports none (not CUDA
                                   # with nvidia-smi: vulkan, metal); None: device not checked
    "nvidia_smi_timeout": 10.0,    # [s] to wait for nvidia-smi's answer about the GPU's free memory
}
