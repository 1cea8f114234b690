"""Throughput benchmark of the solver core: two hollow elastic spheres colliding head-on.

    python -m taichi_sph.bench [--schemes classic,hybrid] [--h-factors 1.5,1.3] [--steps 50] ...
    python tools/bench.py ...            (the same, from a checkout)

A command that prints figures, not a timed test. The problem is the 3D version of PySPH's
"colliding elastic balls" (pysph/examples/solid_mech/rings.py; Gray, Monaghan & Swift 2001):
two spherical shells, inner radius 0.03 m, outer 0.04 m, particles on a cubic lattice of spacing
dx (inner <= |x - c| <= outer), rho0 = 1, E = 1e7, nu = 0.3975, Murnaghan n = 1, no yield,
each moving at 0.059 c0 (c0 = sqrt(K/rho0)) towards the other along x. The centres are at
x = -+(outer + dx): the nearest particles of the two shells are 2 dx apart, i.e. one empty
lattice site (a 1 dx gap between the particles' dx-cubes), so the shells are just not touching.

Every (scheme, h_factor) run is timed in a fresh child process (unless --no-isolate), so that the
peak RSS it reports is that run's own. Each run: set-up (`Simulation(...)`, which compiles the
set-up kernels), `--warmup` steps (which compile the step kernels; both reported as `setup_s`,
excluded from the throughput), then `--steps` timed steps between two `ti.sync()`. With
`--profile-calls N` > 0 (default 3) it then times, N calls each, one neighbour-grid build without
and with the reordering of the particle arrays, one rate evaluation (`schemes.pair_inputs` +
`pair_loop.compute_rates`) and one full step; `other` = step - build - rates (the integrator, constitutive update
and health-check kernels and the host overhead).
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from taichi_sph.bench.timing import rss_kib, time_steps
from taichi_sph.output.provenance import machine_description
from taichi_sph.scene.description import INTEGRATORS, PRECISIONS, SCHEMES, Body, Material, SceneDescription, \
    SolverSettings

# ---------------------------------------------------------------- the problem
INNER_RADIUS = 0.03          # m
OUTER_RADIUS = 0.04          # m
DENSITY = 1.0                # kg/m3
YOUNG = 1.0e7                # Pa
POISSON = 0.3975
SPEED_FRACTION = 0.059       # impact speed of each sphere / c0
BULK = YOUNG / (3.0 * (1.0 - 2.0 * POISSON))
SHEAR = YOUNG / (2.0 * (1.0 + POISSON))
C0 = math.sqrt(BULK / DENSITY)

# ---------------------------------------------------------------- the targets (docs/performance.md)
PYSPH_REFERENCE = 1.0e5      # particle-steps/s, PySPH 1.0b2 elastic-solid scheme, 2-core CPU, h = 1.5 dx
CPU_TARGETS = {"classic": 5.0e5, "hybrid": 3.0e5}   # particle-steps/s, predictor-corrector, CPU
MEMORY_TARGET = 400.0        # device bytes per particle, f32
GPU_TARGET = ("hybrid", "f32", 3.0e8)  # H100, dx = 0.0005 (~2.5M particles)
TARGET_H_FACTOR = 1.5        # the h of the PySPH reference figure

HEADER = f"""\
taichi_sph benchmark: 3D collision of two hollow elastic spheres (inner 0.03 m, outer 0.04 m,
cubic lattice of spacing dx; rho0 = 1, E = 1e7, nu = 0.3975, Murnaghan n = 1, no yield;
each sphere at 0.059 c0 = {SPEED_FRACTION * C0:.1f} m/s towards the other along x).
Reference and targets (docs/performance.md):
  PySPH 1.0b2 elastic-solid scheme, 2-core CPU, h = 1.5 dx: about {PYSPH_REFERENCE:.1e} particle-steps/s
  CPU, default predictor-corrector integrator: classic >= {CPU_TARGETS['classic']:.0e}, \
hybrid >= {CPU_TARGETS['hybrid']:.0e} particle-steps/s
  memory: <= {MEMORY_TARGET:.0f} device bytes per particle in f32
  GPU (H100, --dx 0.0005, ~2.5M particles): hybrid f32 >= {GPU_TARGET[2]:.0e} particle-steps/s
particle-steps/s = particles * timed steps / seconds (set-up and warm-up, hence compile time,
excluded). neigh = mean neighbours per particle at the end; dev B/p = sim.memory_bytes() / n;
RSS B/p = peak process RSS (ru_maxrss) / n, which at small n is dominated by the fixed cost of
Python + Taichi + LLVM (see base MiB); dE/E = relative change of total energy over the run;
cores = process CPU seconds / wall seconds of the timed steps (how many cores the run really
had: on a shared or throttled machine it falls below the thread count and the figures with it);
p-steps/cpu-s = particle-steps per CPU second of the process (per core, less sensitive to sharing)."""


def shell_lattice(centre, inner: float, outer: float, dx: float) -> np.ndarray:
    """Points of the cubic lattice of spacing dx through `centre` with inner <= |x - c| <= outer."""
    k = int(math.floor(outer / dx + 1e-9))
    axis = np.arange(-k, k + 1, dtype=np.float64) * dx
    tol = 1e-9 * dx
    parts = []
    yy, zz = np.meshgrid(axis, axis, indexing="ij")
    yz2 = (yy * yy + zz * zz).ravel()
    for x in axis:                                  # slab by slab: bounded memory at small dx
        r = np.sqrt(x * x + yz2)
        keep = np.flatnonzero((r >= inner - tol) & (r <= outer + tol))
        if len(keep):
            slab = np.empty((len(keep), 3))
            slab[:, 0] = x
            slab[:, 1] = yy.ravel()[keep]
            slab[:, 2] = zz.ravel()[keep]
            parts.append(slab)
    return np.concatenate(parts) + np.asarray(centre, dtype=np.float64)


def sphere_collision_scene(dx: float = 0.002, scheme: str = "hybrid", h_factor: float = 1.5,
                           integrator: str = "predictor-corrector",
                           precision: str = "f32") -> SceneDescription:
    """The benchmark problem as a scene description (two bodies, one material)."""
    material = Material(name="elastic", density=DENSITY, bulk_modulus=BULK, murnaghan_n=1.0,
                        shear_modulus=SHEAR, strength="none", eos="murnaghan")
    offset = OUTER_RADIUS + dx
    speed = SPEED_FRACTION * C0
    left = Body("left", material.name, shell_lattice((-offset, 0.0, 0.0), INNER_RADIUS, OUTER_RADIUS, dx),
                dx, velocity=(speed, 0.0, 0.0), role="projectile")
    right = Body("right", material.name, shell_lattice((offset, 0.0, 0.0), INNER_RADIUS, OUTER_RADIUS, dx),
                 dx, velocity=(-speed, 0.0, 0.0), role="target")
    solver = SolverSettings(scheme=scheme, h_factor=h_factor, integrator=integrator,
                            precision=precision)
    return SceneDescription(name="bench-spheres", solver=solver,
                            materials={material.name: material}, bodies=[left, right])


# ---------------------------------------------------------------- one run (in the child process)
def run_one(config: dict) -> dict:
    """Set up, warm up, time and (optionally) profile one run; returns its row."""
    import taichi as ti

    from taichi_sph.solver import runtime
    from taichi_sph.errors import BackendError, TaichiSphError
    from taichi_sph.solver.simulation import Simulation

    if config.get("case") == "impact":
        from taichi_sph.bench.impact import run_impact
        return run_impact(config)
    row = {"case": "shells", "scheme": config["scheme"], "h_factor": config["h_factor"],
           "precision": config["precision"], "arch_requested": config["arch"],
           "integrator": config["integrator"], "dx": config["dx"], "steps": config["steps"],
           "warmup": config["warmup"]}
    try:
        runtime.init(config["arch"], config["precision"])
        row["arch"] = runtime.obtained_arch()
        row["threads"] = os.cpu_count() if row["arch"] in ("x64", "arm64") else None
        base_kib = rss_kib()
        scene = sphere_collision_scene(config["dx"], config["scheme"], config["h_factor"],
                                       config["integrator"], config["precision"])
        start = time.perf_counter()
        sim = Simulation(scene, arch=config["arch"], precision=config["precision"])
        before = sim.diagnostics()
        for _ in range(config["warmup"]):
            sim.step()
        ti.sync()
        row["setup_s"] = time.perf_counter() - start
        measured, _ = time_steps(sim, config["steps"], config.get("profile_calls", 0), base_kib,
                                 before=before)
        row.update(measured)
    except BackendError as error:
        row["error"] = str(error)
        row["backend_error"] = True
    except TaichiSphError as error:
        row["error"] = f"{type(error).__name__}: {error}"
    return row



def _child_main():
    """Entry of the child process: `python -c ... config.json result.json`."""
    with open(sys.argv[1]) as f:
        config = json.load(f)
    row = run_one(config)
    with open(sys.argv[2], "w") as f:
        json.dump(row, f)


def _run_isolated(config: dict) -> dict:
    package_parent = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = dict(os.environ)
    env["PYTHONPATH"] = package_parent + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    with tempfile.TemporaryDirectory(prefix="taichi_sph_bench_") as tmp:
        config_path = os.path.join(tmp, "config.json")
        result_path = os.path.join(tmp, "result.json")
        with open(config_path, "w") as f:
            json.dump(config, f)
        done = subprocess.run([sys.executable, "-c",
                               "from taichi_sph.bench.shells import _child_main; _child_main()",
                               config_path, result_path],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if done.returncode == 0 and os.path.exists(result_path):
            with open(result_path) as f:
                return json.load(f)
        tail = "\n".join(done.stdout.strip().splitlines()[-15:])
        row = {key: config[key] for key in ("scheme", "h_factor", "precision", "integrator", "dx",
                                            "steps", "warmup")}
        row["arch_requested"], row["case"] = config["arch"], config.get("case", "shells")
        row["error"] = f"child process exited with status {done.returncode}:\n{tail}"
        return row


# ---------------------------------------------------------------- report
COLUMNS = [  # (title, width, formatter)
    ("case", 6, lambda r: r.get("case", "shells")),
    ("scheme", 9, lambda r: r["scheme"]),
    ("h/dx", 4, lambda r: f"{r['h_factor']:g}"),
    ("prec", 4, lambda r: r["precision"]),
    ("arch", 6, lambda r: r.get("arch", "-")),
    ("particles", 9, lambda r: f"{r['particles']:d}"),
    ("steps", 5, lambda r: f"{r['steps']:d}"),
    ("seconds", 8, lambda r: f"{r['seconds']:.3f}"),
    ("p-steps/s", 9, lambda r: f"{r['particle_steps_per_s']:.3e}"),
    ("cores", 5, lambda r: f"{r['cores_busy']:.2f}" if "cores_busy" in r else "-"),
    ("p-steps/cpu-s", 13, lambda r: f"{r['particles'] * r['steps'] / r['cpu_seconds']:.3e}"
     if r.get("cpu_seconds") else "-"),
    ("neigh", 5, lambda r: f"{r['mean_neighbours']:.1f}"),
    ("dev B/p", 7, lambda r: f"{r['device_bytes_per_particle']:.0f}"),
    ("RSS B/p", 7, lambda r: f"{r['peak_rss_bytes_per_particle']:.0f}"),
    ("base MiB", 8, lambda r: f"{r['base_rss_mib']:.0f}"),
    ("setup s", 7, lambda r: f"{r['setup_s']:.1f}"),
    ("dE/E", 9, lambda r: f"{r['relative_energy_change']:+.2e}"),
]
PROFILE_COLUMNS = [("build", "build_s"), ("build+reorder", "build_reorder_s"), ("rates", "rates_s"),
                   ("floor", "rates_floor_s"), ("other", "other_s"), ("step", "step_s")]


def format_table(rows) -> str:
    lines = ["  ".join(title.rjust(width) for title, width, _ in COLUMNS)]
    for row in rows:
        if "error" in row:
            lines.append(f"{row.get('case', 'shells'):>6}  {row['scheme']:>9}  "
                         f"{row['h_factor']:>4g}  {row['precision']:>4}  FAILED: {row['error']}")
            continue
        lines.append("  ".join(fmt(row).rjust(width) for _, width, fmt in COLUMNS))
    return "\n".join(lines)


def format_profile(rows) -> str:
    rows = [r for r in rows if "profile" in r]
    if not rows:
        return ""
    lines = ["profile, ms per call (build without / with reordering the particle arrays; rates = "
             "compute_rates alone; floor = compute_rates with the continuity term alone, the "
             "pair loop's floor; other = step - build+reorder - rates; cand/pair = slots the "
             "traversal visits per pair it accepts; ns/pair = rates or floor per accepted pair):",
             f"{'scheme':>9}  {'h/dx':>4}  " + "  ".join(f"{t:>13}" for t, _ in PROFILE_COLUMNS)
             + "  rates share  rates/floor  cand/pair  rates ns/pair  floor ns/pair"]
    for row in rows:
        p = row["profile"]
        lines.append(f"{row['scheme']:>9}  {row['h_factor']:>4g}  "
                     + "  ".join(f"{1e3 * p[key]:13.2f}" for _, key in PROFILE_COLUMNS)
                     + f"  {100 * p['rates_s'] / p['step_s']:10.0f}%"
                     + f"  {p['rates_s'] / p['rates_floor_s']:11.2f}"
                     + f"  {p['candidates_per_pair']:9.2f}  {p['rates_ns_per_pair']:13.1f}"
                     + f"  {p['floor_ns_per_pair']:13.1f}")
    return "\n".join(lines)


def target_check(rows) -> list:
    """One line per applicable target: met / NOT met."""
    lines = []
    for row in rows:
        if "error" in row:
            continue
        tag = f"{row['scheme']} h={row['h_factor']:g}dx {row['precision']} on {row['arch']}"
        rate = row["particle_steps_per_s"]
        cpu = row["arch"] in ("x64", "arm64")
        if (cpu and row["scheme"] in CPU_TARGETS and row["integrator"] == "predictor-corrector"
                and abs(row["h_factor"] - TARGET_H_FACTOR) < 1e-9):
            goal = CPU_TARGETS[row["scheme"]]
            lines.append(f"  {tag}: {rate:.3e} vs >= {goal:.0e} particle-steps/s: "
                         f"{'met' if rate >= goal else 'NOT met'} "
                         f"({rate / PYSPH_REFERENCE:.1f} x the PySPH reference)")
        if (not cpu and (row["scheme"], row["precision"]) == GPU_TARGET[:2]
                and row["particles"] > 1_000_000):
            goal = GPU_TARGET[2]
            lines.append(f"  {tag}: {rate:.3e} vs >= {goal:.0e} particle-steps/s: "
                         f"{'met' if rate >= goal else 'NOT met'}")
        if row["precision"] == "f32":
            b = row["device_bytes_per_particle"]
            lines.append(f"  {tag}: {b:.0f} device B/particle vs <= {MEMORY_TARGET:.0f}: "
                         f"{'met' if b <= MEMORY_TARGET else 'NOT met'}")
    return lines


# ---------------------------------------------------------------- command line
def _list(kind, allowed=None):
    def parse(text):
        items = [kind(t) for t in text.replace(" ", "").split(",") if t]
        if not items:
            raise argparse.ArgumentTypeError("expected a comma-separated list")
        if allowed is not None:
            bad = [t for t in items if t not in allowed]
            if bad:
                raise argparse.ArgumentTypeError(f"unknown {', '.join(map(str, bad))}; "
                                                 f"expected some of {', '.join(allowed)}")
        return items
    return parse


def build_parser(prog=None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog or "python -m taichi_sph.bench",
        description="Throughput benchmark of the solver core: the 3D collision of two hollow "
                    "elastic spheres (inner radius 0.03 m, outer 0.04 m; ~38,800 particles at "
                    "dx = 0.002) for each scheme and h factor. Prints one row per run: "
                    "particle-steps per second (compile time excluded), mean neighbours, device "
                    "and peak-RSS bytes per particle, and a check against the targets.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    from taichi_sph.bench import impact as bench_impact
    bench_impact.add_case_arguments(parser)
    parser.add_argument("--schemes", type=_list(str, SCHEMES), default=None,
                        help="comma-separated schemes to run (default: all for shells, the "
                             "scene's for impact)")
    parser.add_argument("--h-factors", type=_list(float), default=None,
                        help="comma-separated smoothing-length factors h/dx (default: 1.5,1.3 "
                             "for shells, the scene's for impact)")
    parser.add_argument("--steps", type=int, default=50, help="timed steps per run")
    parser.add_argument("--warmup", type=int, default=5,
                        help="untimed steps before timing (they absorb the compile time)")
    parser.add_argument("--arch", default="cpu",
                        help="Taichi arch: cpu, gpu, cuda, vulkan or metal (a request the machine "
                             "cannot satisfy is an error, not a silent fallback)")
    parser.add_argument("--precision", choices=PRECISIONS, default="f32", help="floating point")
    parser.add_argument("--dx", type=bench_impact.length_argument, default=None,
                        help="lattice spacing, in m or with a unit ('1 mm'); default 0.002 for "
                             "shells (0.0005 gives ~2.5M particles), 0.5 mm for impact")
    parser.add_argument("--integrator", choices=INTEGRATORS, default="predictor-corrector",
                        help="time integrator")
    parser.add_argument("--profile-calls", type=int, default=3,
                        help="after the timed steps, time this many calls each of grid build, "
                             "compute_rates and step (0: no profile)")
    parser.add_argument("--no-isolate", action="store_true",
                        help="run every case in this process (peak RSS then accumulates over runs)")
    parser.add_argument("--json", metavar="FILE",
                        help="also write the rows (with machine and settings) to FILE as JSON")
    return parser


def main(argv=None, prog=None) -> int:
    args = build_parser(prog).parse_args(argv)
    from taichi_sph.bench import impact as bench_impact
    impact = args.case == "impact"
    if not bench_impact.resolve_case_defaults(args, list(SCHEMES), [1.5, 1.3], 0.002):
        return 2
    if args.steps < 1 or args.warmup < 0 or args.dx <= 0 or args.profile_calls < 0:
        print("error: --steps must be >= 1, --warmup and --profile-calls >= 0, --dx > 0",
              file=sys.stderr)
        return 2
    machine = machine_description()
    print(bench_impact.HEADER if impact else HEADER)
    print(f"machine: {machine['cpu_model']}, {machine['cpus']} logical CPUs, {machine['platform']}; "
          f"--arch {args.arch} --precision {args.precision} --dx {args.dx:g} --integrator "
          f"{args.integrator} --steps {args.steps} --warmup {args.warmup}")
    print(flush=True)
    rows = []
    print("  ".join(title.rjust(width) for title, width, _ in COLUMNS), flush=True)
    configs = bench_impact.impact_configs(args) if impact else [
        {"scheme": scheme, "h_factor": h_factor, "precision": args.precision, "arch": args.arch,
         "integrator": args.integrator, "dx": args.dx, "steps": args.steps,
         "warmup": args.warmup, "profile_calls": args.profile_calls}
        for scheme in args.schemes for h_factor in args.h_factors]
    for config in configs:
        row = run_one(config) if args.no_isolate else _run_isolated(config)
        rows.append(row)
        print("\n".join(format_table([row]).splitlines()[1:]), flush=True)
        if row.get("backend_error"):
            print("stopping: the requested arch is not available", file=sys.stderr)
            break
    if impact and bench_impact.format_activity(rows):
        print()
        print(bench_impact.format_activity(rows))
    profile = format_profile(rows)
    if profile:
        print()
        print(profile)
    checks = target_check(rows) if not impact else [  # the speed targets are the shells'
        line for line in target_check(rows) if "device B/particle" in line]
    if checks:
        print()
        print("targets:")
        print("\n".join(checks))
    odd = [r for r in rows if "error" not in r and (r["non_finite_values"] or
                                                   abs(r["relative_energy_change"]) > 0.01)]
    for r in odd:
        print(f"warning: {r['scheme']} h={r['h_factor']:g}: {r['non_finite_values']} non-finite "
              f"values, relative energy change {r['relative_energy_change']:+.2e}")
    if args.json:
        record = {"date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
                  "command": " ".join([prog or "python -m taichi_sph.bench"] + list(
                      sys.argv[1:] if argv is None else argv)),
                  "machine": machine, "settings": vars(args), "targets": {
                      "pysph_reference": PYSPH_REFERENCE, "cpu": CPU_TARGETS,
                      "memory_bytes_per_particle_f32": MEMORY_TARGET,
                      "gpu": {"scheme": GPU_TARGET[0], "precision": GPU_TARGET[1],
                              "particle_steps_per_s": GPU_TARGET[2]}},
                  "rows": rows}
        with open(args.json, "w") as f:
            json.dump(record, f, indent=1)
    return 1 if any("error" in r for r in rows) else 0

