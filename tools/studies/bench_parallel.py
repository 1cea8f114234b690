"""Strong scaling of a decomposed run (docs/parallel.md): time `--steps` steps of a scene on
however many processes this is started with, after `--warmup` steps (compilation, first
exchanges), and print one JSON line: processes, particles, seconds per step (slowest process),
halo-exchange seconds per step (migration + halo + re-cut, slowest process), particle-steps/s.

    python tools/studies/bench_parallel.py scenes/cube.xml --dx '0.576 mm' --steps 40
    mpirun -n 2 python tools/studies/bench_parallel.py scenes/cube.xml --dx '0.576 mm' --steps 40

CPU threads: a single process uses every core; P processes on one node use cores / P each."""
import argparse
import json
import time

from taichi_sph.parallel import mpi_world, distributed as parallel
from taichi_sph.scene import units
from taichi_sph.scene.reader import load_scene
from taichi_sph.solver.simulation import Simulation


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene")
    parser.add_argument("--dx", help="lattice spacing of every body, e.g. '0.576 mm'")
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--arch", default="cpu")
    parser.add_argument("--precision", default=None)
    args = parser.parse_args()
    scene = load_scene(args.scene, dx=units.parse_quantity(args.dx, "length") if args.dx else None)
    comm = mpi_world.world()
    if comm is None:
        sim = Simulation(scene, arch=args.arch, precision=args.precision)
    else:
        sim = parallel.DistributedSimulation(scene, comm, arch=args.arch, precision=args.precision)
    for _ in range(args.warmup):
        sim.step()
    exchange_before = getattr(sim, "exchange_seconds", 0.0)
    if comm is not None:
        comm.Barrier()
    started = time.perf_counter()
    for _ in range(args.steps):
        sim.step()
    if comm is not None:
        comm.Barrier()
    elapsed = time.perf_counter() - started
    exchange = getattr(sim, "exchange_seconds", 0.0) - exchange_before
    processes = 1
    if comm is not None:
        processes = comm.Get_size()
        elapsed = comm.allreduce(elapsed, op=mpi_world.mpi().MAX)
        exchange = comm.allreduce(exchange, op=mpi_world.mpi().MAX)
        owned = sim.owned_counts()
        if comm.Get_rank() != 0:
            return
    else:
        owned = [sim.n]
    print(json.dumps({"scene": scene.name, "processes": processes,
                      "particles": sim.total_particles, "owned": owned, "steps": args.steps,
                      "seconds_per_step": elapsed / args.steps,
                      "exchange_seconds_per_step": exchange / args.steps,
                      "particle_steps_per_second": sim.total_particles * args.steps / elapsed}))


if __name__ == "__main__":
    main()
