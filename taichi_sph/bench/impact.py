"""Benchmark of a perforation in progress: the cube scene resumed from a checkpoint after impact.

    python -m taichi_sph bench --case impact [--dx '0.5 mm'] [--steps N] [--start-time '30 us']
                                             [--arch cpu] [--set NAME.ATTRIBUTE=VALUE ...]

The elastic-shell case of `bench` times two shells that are just touching: no plasticity, no
failure. This case times the state a real run spends its time in: the cube fragment of
scenes/cube.xml well inside the plate, with plasticity, failure, contact and debris active.

A run (one per scheme and h factor, each in a fresh child process like the shell case):

1. **Checkpoint:** the scene at `dx` is run with the Python API from t = 0 to `start_time`
   (default 30 us: at 1 mm the first particles fail at about 20 us; the fragment reaches the
   plate at about 0.9 us) and written with `checkpoint.write` into a temporary folder, with the
   resolved scene beside it (OUT/scene.xml, OUT/checkpoint/: `python -m taichi_sph resume` reads
   the same folder). Its wall time is reported as `checkpoint_s`, outside the figures.
2. **Resume:** `checkpoint.load`, `prepare_scene`, a new `Simulation`, `checkpoint.restore` (what
   `runner.resume` does), then `warmup` untimed steps.
3. **Timed:** `steps` steps between two `ti.sync()`; particle-steps/s = particles x steps / s.

The failed and plastic fractions at the start of the timed window are printed so that a reader
sees the physics is active in what was timed.
"""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

DEFAULT_SCENE = str(Path(__file__).resolve().parents[2] / "scenes" / "cube.xml")
DEFAULT_DX = 0.5e-3          # m: the README's coarse cube
DEFAULT_START_TIME = 30e-6   # s: failure has started at 1 mm and 0.5 mm (see the docstring)

HEADER = """\
taichi_sph benchmark, case impact: a perforation in progress. The scene is run from t = 0 to the
start time and checkpointed (OUT/checkpoint in a temporary folder), then resumed from that
checkpoint; after the warm-up steps, the timed steps run between two ti.sync() calls.
particle-steps/s = particles * timed steps / seconds (checkpoint, set-up and warm-up excluded).
failed / plastic = fraction of particles failed / with plastic strain > 0 at the start of the
timed window; dev B/p = sim.memory_bytes() / particles."""

IMPACT_COLUMNS = [  # (title, width, formatter): the lines under the common table
    ("scheme", 9, lambda r: r["scheme"]),
    ("h/dx", 4, lambda r: f"{r['h_factor']:g}"),
    ("dx mm", 6, lambda r: f"{1e3 * r['dx']:g}"),
    ("start us", 8, lambda r: f"{1e6 * r['start_time_s']:.2f}"),
    ("start step", 10, lambda r: f"{r['start_step']:d}"),
    ("failed", 7, lambda r: f"{r['failed_fraction']:.4f}"),
    ("plastic", 7, lambda r: f"{r['plastic_fraction']:.4f}"),
    ("max eps_p", 9, lambda r: f"{r['max_plastic_strain']:.3f}"),
    ("checkpoint s", 12, lambda r: f"{r['checkpoint_s']:.1f}"),
]


def load_impact_scene(scene_path: str, dx: float, overrides=()):
    """The scene at spacing dx with the overrides applied (InputError on a bad one)."""
    from taichi_sph.scene.reader import load_scene
    return load_scene(scene_path, list(overrides), dx=dx)


def write_impact_checkpoint(scene, out_dir, start_time: float, arch: str = "cpu",
                            precision: str | None = None) -> dict:
    """Run `scene` from t = 0 to `start_time` and write OUT/scene.xml and OUT/checkpoint there
    (the folder `resume_impact_checkpoint` and `python -m taichi_sph resume` read).
    Returns {particles, steps, seconds} of that run."""
    from taichi_sph.output import checkpoint, files as output
    from taichi_sph.solver.simulation import Simulation

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    sim = Simulation(scene, arch=arch, precision=precision)
    initial = sim.diagnostics()
    sim.advance_to(start_time)
    output.write_text(out_dir / "scene.xml", scene.resolved_xml)
    checkpoint.write(out_dir, sim, checkpoint.run_meta(scene, initial, None,
                                                       time.perf_counter() - start, arch))
    return {"particles": sim.n, "steps": sim.step_count, "seconds": time.perf_counter() - start}


def resume_impact_checkpoint(out_dir, arch: str = "cpu"):
    """A Simulation holding the checkpoint in OUT (as `runner.resume` builds it)."""
    from taichi_sph.output import checkpoint
    from taichi_sph.scene.reader import load_scene_string
    from taichi_sph.solver.simulation import Simulation

    saved = checkpoint.load(out_dir)
    scene_file = Path(out_dir) / "scene.xml"
    scene = load_scene_string(scene_file.read_bytes(), str(scene_file), generate=False)
    checkpoint.prepare_scene(scene, saved)
    sim = Simulation(scene, arch=arch, precision=saved.meta["precision"], check_neighbours=False)
    checkpoint.restore(sim, saved)
    return sim


def physics_activity(state: dict) -> dict:
    """Fractions of failed particles and of particles with plastic strain > 0, max plastic strain."""
    failed = state["failed"] != 0
    plastic = np.asarray(state["plastic_strain"], dtype=np.float64)
    return {"failed_fraction": float(np.mean(failed)),
            "plastic_fraction": float(np.mean(plastic > 0.0)),
            "max_plastic_strain": float(np.max(plastic)) if len(plastic) else 0.0}


def run_impact(config: dict) -> dict:
    """One impact run (in the child process): checkpoint, resume, warm up, time; its row."""
    import taichi as ti

    from taichi_sph.solver import runtime
    from taichi_sph.bench.timing import rss_kib, time_steps
    from taichi_sph.errors import BackendError, TaichiSphError

    row = {"case": "impact", "scheme": config["scheme"], "h_factor": config["h_factor"],
           "precision": config["precision"], "arch_requested": config["arch"],
           "integrator": config["integrator"], "dx": config["dx"], "steps": config["steps"],
           "warmup": config["warmup"], "scene": config["scene"],
           "overrides": list(config["overrides"]), "start_time_s": config["start_time"]}
    try:
        runtime.init(config["arch"], config["precision"])
        row["arch"] = runtime.obtained_arch()
        row["threads"] = os.cpu_count() if row["arch"] in ("x64", "arm64") else None
        base_kib = rss_kib()
        overrides = [f"solver.scheme={config['scheme']}", f"solver.h_factor={config['h_factor']!r}",
                     f"solver.integrator={config['integrator']}"] + list(config["overrides"])
        scene = load_impact_scene(config["scene"], config["dx"], overrides)
        with tempfile.TemporaryDirectory(prefix="taichi_sph_impact_") as folder:
            made = write_impact_checkpoint(scene, folder, config["start_time"], config["arch"],
                                           config["precision"])
            row["checkpoint_s"] = made["seconds"]
            start = time.perf_counter()
            sim = resume_impact_checkpoint(folder, config["arch"])
        for _ in range(config["warmup"]):
            sim.step()
        ti.sync()
        row["setup_s"] = time.perf_counter() - start
        state = sim.read_state(order_by_id=False)
        row.update(physics_activity(state))
        row["start_time_s"], row["start_step"] = sim.time, sim.step_count
        measured, state = time_steps(sim, config["steps"], config.get("profile_calls", 0), base_kib,
                                     time_origin=row["start_time_s"])
        row.update(measured)
        row["failed_fraction_end"] = physics_activity(state)["failed_fraction"]
    except BackendError as error:
        row["error"] = str(error)
        row["backend_error"] = True
    except TaichiSphError as error:
        row["error"] = f"{type(error).__name__}: {error}"
    return row


def impact_configs(args) -> list:
    """One config per (scheme, h factor) of the command line; the scene's own when not given."""
    from taichi_sph.scene.reader import load_scene
    described = load_scene(args.scene or DEFAULT_SCENE, list(args.set), generate=False).solver
    schemes = args.schemes or [described.scheme]
    h_factors = args.h_factors or [described.h_factor]
    return [{"case": "impact", "scheme": scheme, "h_factor": h_factor,
             "precision": args.precision, "arch": args.arch, "integrator": args.integrator,
             "dx": args.dx, "steps": args.steps, "warmup": args.warmup,
             "profile_calls": args.profile_calls, "scene": args.scene or DEFAULT_SCENE,
             "overrides": list(args.set), "start_time": args.start_time}
            for scheme in schemes for h_factor in h_factors]


def format_activity(rows) -> str:
    """The physics at the start of each timed window (one line per run that ran)."""
    rows = [r for r in rows if "error" not in r]
    if not rows:
        return ""
    lines = ["at the start of the timed window:",
             "  ".join(title.rjust(width) for title, width, _ in IMPACT_COLUMNS)]
    for row in rows:
        lines.append("  ".join(fmt(row).rjust(width) for _, width, fmt in IMPACT_COLUMNS))
    return "\n".join(lines)


# ---------------------------------------------------------------- bench's command line
def add_case_arguments(parser):
    """The options of `bench` that choose the case and set up the impact case."""
    parser.add_argument("--case", choices=("shells", "impact"), default="shells",
                        help="shells: two elastic shells colliding; impact: scenes/cube.xml "
                             "resumed from a checkpoint after impact (taichi_sph/bench/impact.py)")
    parser.add_argument("--start-time", type=time_argument, default=DEFAULT_START_TIME,
                        help="impact: time [s, or with a unit: '30 us'] of the checkpoint the "
                             "timed steps start from")
    parser.add_argument("--scene", default=None, help="impact: scene file (scenes/cube.xml)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME.ATTRIBUTE=VALUE",
                        help="impact: scene override, as for a run (repeatable)")


def resolve_case_defaults(args, shell_schemes, shell_h_factors, shell_dx) -> bool:
    """Fill the defaults that depend on the case; False (after a message) when options clash."""
    if args.case == "impact":
        args.dx = args.dx if args.dx is not None else DEFAULT_DX
        return True
    args.dx = args.dx if args.dx is not None else shell_dx
    args.schemes = args.schemes or shell_schemes
    args.h_factors = args.h_factors or shell_h_factors
    if args.set or args.scene:
        import sys
        print("error: --set and --scene apply to --case impact only", file=sys.stderr)
        return False
    return True


def _quantity(text: str, dimension: str) -> float:
    import argparse

    from taichi_sph.scene.units import parse_quantity
    try:
        return float(text)                       # a bare number: SI units
    except ValueError:
        pass
    try:
        return parse_quantity(text, dimension)
    except Exception as error:                   # noqa: BLE001 (argparse reports it)
        raise argparse.ArgumentTypeError(f"expected a {dimension}, got '{text}' ({error})")


def length_argument(text: str) -> float:
    return _quantity(text, "length")


def time_argument(text: str) -> float:
    return _quantity(text, "time")
