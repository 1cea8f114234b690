"""taichi_sph and PySPH 1.0b2 side by side on the same collision of two elastic balls.

    python tools/studies/side_by_side_pysph.py --pysph-python /path/to/venv/bin/python \
        [--schemes classic,riemann,viscosity,hybrid] [--dx 0.002] [--start '2 us'] [--end '20 us']
        [--threads 2] [--json FILE]

The case is the benchmark's (taichi_sph/bench/shells.py, docs/performance.md "The problem"): the 3D
version of PySPH's colliding elastic balls (pysph/examples/solid_mech/rings.py): two shells,
inner radius 0.03 m, outer 0.04 m, on a cubic lattice of spacing dx through each centre
(38,808 particles at dx = 0.002 m), rho0 = 1, E = 1e7 Pa, nu = 0.3975, each moving at
0.059 c0 = 237.9 m/s towards the other, h = 1.5 dx. Both codes get the same particles with the
same masses, smoothing lengths and velocities. What is timed is the window from `start` to
`end` of simulated time (default 2 to 20 us: the shells touch at about 8 us), without outputs,
after everything before `start` (set-up, compilation, the first steps) has run:

- taichi_sph, for each scheme: f32, the default predictor-corrector integrator and CFL 0.3
  (its own time step); the window's steps and wall time between two ti.sync();
- PySPH 1.0b2's ElasticSolidsScheme (Gray, Monaghan & Swift 2001: momentum with stress,
  Monaghan's artificial viscosity and artificial stress, XSPH; the scheme rings.py uses), in
  double precision (PySPH's default), OpenMP on `--threads` threads, with a fixed time step
  equal to the mean step of taichi_sph's hybrid run in the window (so both take about the same
  number of steps), output off; the window's steps and wall time from the solver's post-step
  callback. It runs in the Python that has PySPH (`--pysph-python`: PySPH 1.0b2 needs Cython
  and a C compiler; `python -m pip install pysph==1.0b2` in a venv of its own).

Prints one row per code and scheme: particles, steps in the window, seconds, particle-steps/s,
and each taichi_sph scheme's ratio to PySPH. Nothing here is a test: a benchmark that prints
its figures (the machine must be otherwise idle for them to mean anything).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

H_FACTOR = 1.5       # h = 1.5 dx, as rings.py
POISSON = 0.3975     # rings.py's nu (shells.py's shear modulus is E / (2 (1 + nu)))
YOUNG = 1e7          # Pa, rings.py's E


def case_arrays(dx):
    """positions (N, 3), velocities (N, 3), mass, h of the benchmark's two shells."""
    from taichi_sph.bench import shells
    scene = shells.sphere_collision_scene(dx=dx, h_factor=H_FACTOR)
    positions = np.concatenate([np.asarray(b.positions, dtype=np.float64) for b in scene.bodies])
    velocities = np.concatenate([np.tile(np.asarray(b.velocity, dtype=np.float64),
                                         (len(b.positions), 1)) for b in scene.bodies])
    mass = np.full(len(positions), shells.DENSITY * dx ** 3)
    return positions, velocities, mass, np.full(len(positions), H_FACTOR * dx)


def run_taichi_sph(scheme, dx, start, end, threads):
    import taichi as ti
    from taichi_sph.bench import shells
    from taichi_sph.solver import runtime
    from taichi_sph.solver.simulation import Simulation
    runtime.init("cpu", "f32", cpu_threads=threads)
    sim = Simulation(shells.sphere_collision_scene(dx=dx, scheme=scheme, h_factor=H_FACTOR),
                     arch="cpu")
    while sim.time < start:
        sim.step()
    ti.sync()
    first_step, first_time, started = sim.step_count, sim.time, time.perf_counter()
    while sim.time < end:
        sim.step()
    ti.sync()
    seconds = time.perf_counter() - started
    steps = sim.step_count - first_step
    return {"code": "taichi_sph", "scheme": scheme, "precision": "f32", "particles": sim.n,
            "steps": steps, "seconds": seconds, "particle_steps_per_second": sim.n * steps / seconds,
            "mean_dt": (sim.time - first_time) / steps}


PYSPH_CHILD = r'''
import json, sys, time
import numpy as np
from pysph.solver.application import Application
from pysph.sph.solid_mech.basic import ElasticSolidsScheme, get_particle_array_elastic_dynamics
from pysph.base.kernels import CubicSpline

arrays, dt, start, end, result_path = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), \
    float(sys.argv[4]), sys.argv[5]
data = np.load(arrays)
marks = {}


class Balls(Application):
    def create_particles(self):
        x, v = data["positions"], data["velocities"]
        h = data["h"]
        kernel = CubicSpline(dim=3)
        pa = get_particle_array_elastic_dynamics(
            name="solid", x=x[:, 0], y=x[:, 1], z=x[:, 2], u=v[:, 0], v=v[:, 1], w=v[:, 2],
            m=data["mass"], rho=np.full(len(x), float(data["rho0"])), h=h,
            constants=dict(wdeltap=kernel.kernel(rij=float(data["dx"]), h=float(h[0])), n=4,
                           rho_ref=float(data["rho0"]), E=float(data["E"]), nu=float(data["nu"])))
        return [pa]

    def create_scheme(self):
        scheme = ElasticSolidsScheme(elastic_solids=["solid"], solids=[], dim=3)
        scheme.configure_solver(dt=dt, tf=end, pfreq=10 ** 9)
        return scheme

    def post_step(self, solver):
        if solver.t >= start and "start" not in marks:
            marks["start"] = (time.perf_counter(), solver.count, solver.t)
        marks["end"] = (time.perf_counter(), solver.count, solver.t)


app = Balls()
# --openmp: an option of compyle's argument parser, which PySPH's Application uses
app.run(["--disable-output", "--quiet"] + (["--openmp"] if "--openmp" in sys.argv else []))
(t0, c0, s0), (t1, c1, s1) = marks["start"], marks["end"]
n = len(data["positions"])
json.dump({"code": "pysph", "scheme": "ElasticSolidsScheme", "precision": "f64", "particles": n,
           "steps": c1 - c0, "seconds": t1 - t0, "particle_steps_per_second": n * (c1 - c0) / (t1 - t0),
           "mean_dt": (s1 - s0) / max(c1 - c0, 1),
           "openmp": bool(__import__("compyle.config").config.get_config().use_openmp)},
          open(result_path, "w"))
'''


def run_pysph(python, dx, start, end, dt, threads):
    from taichi_sph.bench import shells
    positions, velocities, mass, h = case_arrays(dx)
    with tempfile.TemporaryDirectory(prefix="pysph_balls_") as folder:
        arrays = Path(folder) / "case.npz"
        np.savez(arrays, positions=positions, velocities=velocities, mass=mass, h=h, dx=dx,
                 rho0=shells.DENSITY, E=YOUNG, nu=POISSON)
        child = Path(folder) / "balls.py"
        child.write_text(PYSPH_CHILD)
        result = Path(folder) / "result.json"
        env = dict(os.environ, OMP_NUM_THREADS=str(threads))
        command = [python, str(child), str(arrays), repr(dt), repr(start), repr(end), str(result)]
        if threads > 1:
            command.append("--openmp")
        done = subprocess.run(command, cwd=folder, env=env, capture_output=True, text=True)
        if done.returncode != 0 or not result.exists():
            raise SystemExit(f"error: the PySPH run failed (exit {done.returncode}):\n"
                             f"{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
        return json.loads(result.read_text())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pysph-python", required=True,
                        help="the Python interpreter that has PySPH 1.0b2")
    parser.add_argument("--schemes", default="classic,riemann,viscosity,hybrid")
    parser.add_argument("--dx", type=float, default=0.002, help="lattice spacing [m]")
    parser.add_argument("--start", default="2 us")
    parser.add_argument("--end", default="20 us")
    parser.add_argument("--threads", type=int, default=os.cpu_count())
    parser.add_argument("--json", help="also write the rows to this file")
    args = parser.parse_args(argv)
    from taichi_sph.scene.units import parse_quantity
    start, end = parse_quantity(args.start, "time"), parse_quantity(args.end, "time")
    schemes = args.schemes.split(",")
    if "hybrid" not in schemes:
        schemes.append("hybrid")   # its mean step is PySPH's fixed one
    rows = [run_taichi_sph(scheme, args.dx, start, end, args.threads) for scheme in schemes]
    hybrid = next(r for r in rows if r["scheme"] == "hybrid")
    reference = run_pysph(args.pysph_python, args.dx, start, end, hybrid["mean_dt"], args.threads)
    rows.append(reference)
    print(f"two elastic balls, dx = {args.dx} m, h = {H_FACTOR} dx, window {start * 1e6:g} -> "
          f"{end * 1e6:g} us, {args.threads} threads")
    print(f"{'code':>11} {'scheme':>20} {'prec':>5} {'particles':>9} {'steps':>6} {'seconds':>8} "
          f"{'p-steps/s':>10} {'mean dt [s]':>11} {'x PySPH':>8}")
    for row in rows:
        ratio = row["particle_steps_per_second"] / reference["particle_steps_per_second"]
        print(f"{row['code']:>11} {row['scheme']:>20} {row['precision']:>5} {row['particles']:>9} "
              f"{row['steps']:>6} {row['seconds']:>8.2f} {row['particle_steps_per_second']:>10.3e} "
              f"{row['mean_dt']:>11.3e} {ratio:>8.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
