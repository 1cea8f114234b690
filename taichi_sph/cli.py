"""Command line: `python -m taichi_sph SCENE.xml` generates and runs a scene; sub-commands
`generate`, `run`, `resume`, `export`, `analyze`, `preview`, `bench`, `sweep` (sweep.py) and
`ballistic-limit` (ballistic.py). Bad input prints one message per
problem and exits 2 (never a traceback); numerical failure exits 3; interruption 130."""
from __future__ import annotations

import argparse
import signal
import sys
import warnings
from pathlib import Path

from taichi_sph.errors import EXIT_BAD_INPUT, InputError, TaichiSphError
from taichi_sph.runs.control import add_checkpoint_wall_option, checkpoint_wall_seconds
from taichi_sph.scene import defaults
from taichi_sph.scene.units import parse_length_option

COMMANDS = ("generate", "run", "resume", "export", "analyze", "preview", "bench")


def _common(parser, scene=True):
    if scene:
        parser.add_argument("--set", dest="overrides", action="append", default=[],
                            metavar="NAME.ATTRIBUTE=VALUE",
                            help="override an attribute of solver, output, or a named body/material "
                                 "(repeatable), e.g. --set fragment.velocity='0 0 -900 m/s'")
        parser.add_argument("--dx", help="lattice spacing of every body, e.g. '0.5 mm'")
    parser.add_argument("--out", help="output folder (replaces <output dir>)")
    parser.add_argument("--quiet", action="store_true", help="print only errors")
    parser.add_argument("--allow-large", action="store_true",
                        help="go on when the particles' estimated memory exceeds what this "
                             "machine has (never past what Taichi's int32 indices reach)")


def _runtime(parser):
    parser.add_argument("--arch", default=defaults.RUNTIME["arch"], choices=defaults.ARCH_CHOICES,
                        help="Taichi backend (default cpu); an unavailable one is an error")
    parser.add_argument("--precision", choices=["f32", "f64"],
                        help="floating point precision (default: the scene's <solver precision>)")
    parser.add_argument("--max-steps", type=int, help="stop after this many steps")
    add_checkpoint_wall_option(parser)
    parser.add_argument("--gui", action="store_true",
                        help="show the run in a live window (orbit: left drag, zoom: right drag, "
                             "space: pause, n: step, f/b: field, s: section); needs a display")


def _check_gui(args):
    """--gui without a usable display is bad input, found before any work is done."""
    if getattr(args, "gui", False):
        from taichi_sph import gui
        problem = gui.display_problem()
        if problem:
            raise InputError([problem])


def _runner(args):
    """runner.run, or gui.run with --gui (same arguments)."""
    if getattr(args, "gui", False):
        from taichi_sph import gui
        return gui.run
    from taichi_sph.runs import runner
    return runner.run



def _check_footprint(args, scene, stage, arch="cpu", counts=None):
    """Estimate the particles and memory of `scene` (read without particles, or with the exact
    `counts` of a generated case); refuse (exit 2) when it does not fit; say it unless quiet."""
    from taichi_sph.solver import footprint
    estimate = footprint.scene_footprint(scene, stage, arch, getattr(args, "precision", None),
                                         counts)
    footprint.admit(estimate, allow_large=args.allow_large)
    if not args.quiet:
        print(footprint.describe(estimate), file=sys.stderr)
        shortfall = footprint.memory_shortfall(estimate)
        if shortfall:  # waived by --allow-large
            print(f"warning: {footprint.headline(estimate)}, {shortfall}; going on "
                  "(--allow-large)", file=sys.stderr)


def _load(args, stage="run", arch="cpu"):
    """The scene of `args`: checked and sized (_check_footprint) before its particles are made."""
    from taichi_sph.scene.reader import load_scene
    dx = parse_length_option(args.dx, "--dx")
    sized = load_scene(args.scene, overrides=args.overrides, dx=dx, out_dir=args.out,
                       generate=False)
    _check_footprint(args, sized, stage, arch)
    scene = load_scene(args.scene, overrides=args.overrides, dx=dx, out_dir=args.out)
    if not args.quiet:
        for warning in scene.warnings:
            print(f"warning: {warning}", file=sys.stderr)
    return scene


def _output_dir(scene, args):
    if args.out:
        return Path(args.out)
    if scene.output is not None and getattr(scene.output, "dir", None):
        return Path(scene.output.dir)
    return Path("out") / scene.name


def cmd_scene(args):
    _check_gui(args)
    if args.continue_run:
        code = _continue(args)
        if code is not None:
            return code
    scene = _load(args, "run", args.arch)
    return _runner(args)(scene, _output_dir(scene, args), arch=args.arch, precision=args.precision,
                         quiet=args.quiet, max_steps=args.max_steps,
                         checkpoint_wall=checkpoint_wall_seconds(args))


def _continue(args):
    """--continue: resume OUT from its checkpoint when OUT holds an unfinished run of exactly
    this scene (the same resolved scene: file, --set, --dx, --out; the same precision), say
    "finished already" when its summary.json says it ended at the end time, and return None (a
    fresh run) otherwise: no checkpoint, a damaged one, or one of another scene. --max-steps
    counts from step 0, as in a fresh run. Campaigns (sweep, ballistic-limit,
    tools/reproduce_seed.py) run every case with it, so an interrupted campaign loses at most
    the steps since each case's last checkpoint."""
    import json
    from taichi_sph.runs import runner
    from taichi_sph.output import checkpoint
    from taichi_sph.scene.reader import load_scene
    if getattr(args, "gui", False):
        raise InputError(["--continue: not with --gui (resume the run, then watch its outputs)"])
    scene = load_scene(args.scene, overrides=args.overrides, dx=parse_length_option(args.dx, "--dx"),
                       out_dir=args.out, generate=False)
    out = _output_dir(scene, args)
    saved, why_not = checkpoint.resumable(out, scene.resolved_xml, args.precision)
    if saved is None:
        if not args.quiet:
            print(f"--continue: {out}: {why_not}; starting afresh", file=sys.stderr)
        return None
    try:
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        summary = {}
    if summary.get("exit") == "done" and runner.reached(float(summary.get("time", 0.0)),
                                                         scene.solver.end_time):
        if not args.quiet:
            print(f"--continue: {out}: finished already (summary.json); nothing to do",
                  file=sys.stderr)
        return 0
    more = None if args.max_steps is None else args.max_steps - saved.step
    if more is not None and more <= 0:
        if not args.quiet:
            print(f"--continue: {out}: the checkpoint is at step {saved.step}, at or past "
                  f"--max-steps {args.max_steps}; nothing to do", file=sys.stderr)
        return 0
    return runner.resume(out, arch=args.arch, quiet=args.quiet, max_steps=more,
                         checkpoint_wall=checkpoint_wall_seconds(args))


def cmd_generate(args):
    from taichi_sph.output import files as output
    if not args.out:
        raise InputError(["generate: --out DIR is required"])
    scene = _load(args, "generate")
    output.write_case(args.out, scene)
    if args.processes is not None:
        from taichi_sph.parallel.process_output import write_process_files
        if not 1 <= args.processes <= scene.particle_count():
            raise InputError([f"generate --processes: expected 1 to {scene.particle_count()} "
                              f"(the scene's particles), got {args.processes}"])
        write_process_files(args.out, scene, args.processes)
    if not args.quiet:
        counts = ", ".join(f"{b.name} {len(b.positions)}" for b in scene.bodies)
        print(f"wrote {args.out}: {scene.particle_count()} particles ({counts})")
        if args.processes is not None:
            print(f"wrote {args.out}/process_0 .. process_{args.processes - 1}: metadata.json "
                  "and particles.h5 of each process (recursive coordinate bisection)")
    return 0


def cmd_preview(args):
    from taichi_sph.output import render
    from taichi_sph.solver import runtime
    from taichi_sph.solver.simulation import Simulation
    scene = _load(args, "preview")
    out = Path(args.out or "preview.png")
    runtime.init("cpu", scene.solver.precision)
    sim = Simulation(scene, arch="cpu")  # for the time-step estimate (and a neighbour check)
    render.preview(scene, out)
    if not args.quiet:
        for body in scene.bodies:
            print(f"{body.name}: {len(body.positions)} particles (dx = {body.dx:g} m)")
        print(f"total {scene.particle_count()} particles; estimated time step {sim.dt:.3e} s; "
              f"about {scene.solver.end_time / sim.dt:.0f} steps to {scene.solver.end_time:g} s")
        print(f"wrote {out}")
    return 0


def cmd_run(args):
    from taichi_sph.solver import footprint
    from taichi_sph.output import files as output
    from taichi_sph.scene.reader import load_scene
    _check_gui(args)
    case = Path(args.case)
    if not (case / "scene.xml").is_file() or not (case / "particles.h5").is_file():
        raise InputError([f"{case}: not a generated case (expected scene.xml and particles.h5; "
                          "make one with 'python -m taichi_sph generate SCENE.xml --out DIR')"])
    scene = load_scene(case / "scene.xml", generate=False)
    _check_footprint(args, scene, "run", args.arch, counts=footprint.case_counts(case))
    positions = output.read_case_positions(case)
    missing = [b.name for b in scene.bodies if b.name not in positions]
    if missing:
        raise InputError([f"{case / 'particles.h5'}: no particles for body {', '.join(missing)}"])
    for body in scene.bodies:
        body.positions = positions[body.name]
    out = Path(args.out) if args.out else _output_dir(scene, args)
    return _runner(args)(scene, out, arch=args.arch, precision=args.precision, quiet=args.quiet,
                         max_steps=args.max_steps, checkpoint_wall=checkpoint_wall_seconds(args))


def cmd_resume(args):
    from taichi_sph.runs import runner
    end_time = None
    if args.end_time is not None:
        from taichi_sph.scene.units import parse_quantity
        try:
            end_time = parse_quantity(args.end_time, "time")
        except ValueError as error:
            raise InputError([f"--end-time {args.end_time!r}: {error}"]) from None
    return runner.resume(args.out_dir, arch=args.arch, quiet=args.quiet, max_steps=args.max_steps,
                         checkpoint_wall=checkpoint_wall_seconds(args),
                         end_time=end_time)


def cmd_export(args):
    from taichi_sph.output import export
    written = export.export(args.out_dir, args.format, args.out)
    if not args.quiet:
        print(f"wrote {written}")
    return 0


def _analysis_line(name, r) -> str:
    """One line of `analyze` output for target `name` and result `r`; the residual, apex and
    leading-face speeds relative to the plate's centre of mass (theory.md §9.3, docs/analysis.md;
    the residual velocity beside its absolute value), absolute only in results made before the
    relative ones existed."""
    mm = 1e3

    def speed(key):
        relative = r.get(f"{key}_relative")
        return (f"{r[key]:+.1f} m/s" if relative is None
                else f"{relative:+.1f} m/s relative to the plate")
    depth = "-" if r["penetration_depth"] is None else (
        f"{r['penetration_depth'] * mm:.2f} mm (leading face at {speed('penetration_velocity')})")
    residual = (f"{r['residual_velocity']:.1f} m/s" if r.get("residual_velocity_relative") is None
                else f"{r['residual_velocity_relative']:.1f} m/s relative to the plate "
                     f"({r['residual_velocity']:.1f} m/s absolute)")
    outcome = (f"PERFORATED, residual velocity {residual} of {r['residual_mass'] * 1e3:.4g} g"
               if r["perforated"] else f"not perforated, penetration {depth}")
    return (f"{name} at t = {r['time'] * 1e6:.3f} us: {outcome}; hole "
            f"{r['hole_diameter'] * mm:.2f} mm; bulge {r['bulge_height'] * mm:.2f} mm "
            f"(apex at {speed('bulge_velocity')}); plug {r['plug_mass'] * 1e3:.4g} g")


def cmd_analyze(args):
    """Perforation analysis of OUT (docs/analysis.md): print it, store it in summary.json.
    With --history: every dump in time order, and when each target was first perforated."""
    import json

    from taichi_sph.runs import analysis
    from taichi_sph.output import files as output
    if args.history:
        history = analysis.analyze_history(args.out_dir)
        if args.json:
            print(json.dumps(history, indent=2))
            return 0
        for name, results in history.items():
            for r in results:
                print(f"step {r['step']:>7}  " + _analysis_line(name, r))
            first = analysis.first_perforated(results)
            print(f"{name}: " + ("never perforated in the dumps" if first is None else
                                 f"first perforated in the dump at t = {first['time'] * 1e6:.3f} us"
                                 f" (step {first['step']})"))
        return 0
    result = analysis.analyze_output(args.out_dir, step=args.step)
    summary_path = Path(args.out_dir) / "summary.json"
    if summary_path.is_file() and args.step is None:
        try:
            summary = json.loads(summary_path.read_text())
        except ValueError:
            raise InputError([f"{summary_path}: not valid JSON; remove it or rerun"]) from None
        summary["perforation"] = result
        output.write_json(summary_path, summary)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    for name, r in result.items():
        print(_analysis_line(name, r))
    return 0


def _add_subcommands(parser):
    """The sub-commands of COMMANDS, each with its arguments."""
    sub = parser.add_subparsers(dest="command")
    gen = sub.add_parser("generate", help="write the initial particles of a scene to a case folder")
    gen.add_argument("scene")
    gen.add_argument("--processes", type=int, metavar="P",
                     help="also write CASE/process_R/{metadata.json,particles.h5} for the P "
                          "processes of a decomposed run (docs/parallel.md)")
    _common(gen)
    run = sub.add_parser("run", help="run a generated case folder")
    run.add_argument("case")
    _common(run, scene=False)
    _runtime(run)
    res = sub.add_parser("resume", help="continue a run from OUT/checkpoint (with OUT/scene.xml)")
    res.add_argument("out_dir", metavar="OUT")
    res.add_argument("--quiet", action="store_true", help="print only errors")
    res.add_argument("--arch", choices=defaults.ARCH_CHOICES,
                     help="Taichi backend (default: the one the run was started with)")
    res.add_argument("--max-steps", type=int, help="stop after this many more steps")
    add_checkpoint_wall_option(res)
    res.add_argument("--end-time", help="run on to this time instead of the scene's end time, "
                                        "e.g. '100 us' (rewrites OUT/scene.xml with it)")
    exp = sub.add_parser("export", help="write the particle dumps of OUT as a ParaView time "
                                        "series (XDMF or VTU + PVD)")
    exp.add_argument("out_dir", metavar="OUT")
    exp.add_argument("--format", choices=["xdmf", "vtu"], default="xdmf",
                     help="xdmf: one .xdmf + .h5 pair; vtu: one .vtu per dump and a .pvd "
                          "collection (default xdmf)")
    exp.add_argument("--out", help="folder to write into (default OUT/paraview)")
    exp.add_argument("--quiet", action="store_true", help="print only errors")
    ana = sub.add_parser("analyze", help="perforation analysis of OUT (docs/analysis.md); "
                                         "also stored in OUT/summary.json")
    ana.add_argument("out_dir", metavar="OUT")
    which = ana.add_mutually_exclusive_group()
    which.add_argument("--step", type=int, help="analyse the dump of this step (default: "
                                                "the last; summary.json is then left alone)")
    which.add_argument("--history", action="store_true",
                       help="analyse every dump in time order and say when each target was "
                            "first perforated (summary.json is left alone)")
    ana.add_argument("--json", action="store_true", help="print the result as JSON")
    prev = sub.add_parser("preview", help="render the particles and slices before a run (PNG)")
    prev.add_argument("scene")
    _common(prev)
    sub.add_parser("bench", help="the performance benchmark (see python -m taichi_sph bench --help)")


def _solver_warnings(quiet, previous):
    """warnings.showwarning for a command: the package's own warnings (a failure length below
    the kernel support, an enlarged frame size) as one line `warning: ...`, like the scene's
    warnings, and none under --quiet; any other warning as Python shows it."""
    package = str(Path(__file__).resolve().parent)

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, UserWarning) and str(Path(filename).resolve()).startswith(package):
            if not quiet:
                print(f"warning: {message}", file=sys.stderr)
            return
        previous(message, category, filename, lineno, file, line)
    return show


def main(argv=None):
    as_program = argv is None  # python -m taichi_sph / taichi-sph: the process ends with the run
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "bench":
        from taichi_sph.bench import shells
        return shells.main(argv[1:], prog="python -m taichi_sph bench")
    if argv and argv[0] == "sweep":
        from taichi_sph.jobs import sweep
        return sweep.main(argv[1:])
    if argv and argv[0] == "ballistic-limit":
        from taichi_sph.jobs import ballistic
        return ballistic.main(argv[1:])
    parser = argparse.ArgumentParser(
        prog="python -m taichi_sph",
        description="SPH simulation of high-velocity impact. 'python -m taichi_sph SCENE.xml' "
                    "generates and runs a scene; see also the sub-commands "
                    + ", ".join(COMMANDS + ("sweep", "ballistic-limit")) + " (each with --help).")
    if argv and argv[0] in COMMANDS:
        _add_subcommands(parser)
    else:
        parser.add_argument("scene", help="scene XML file")
        _common(parser)
        _runtime(parser)
        parser.add_argument("--continue", dest="continue_run", action="store_true",
                            help="resume OUT from its checkpoint when it holds an unfinished run "
                                 "of this same scene; otherwise start afresh")
    args = parser.parse_args(argv)
    command = getattr(args, "command", None)
    previous_show = warnings.showwarning
    warnings.showwarning = _solver_warnings(getattr(args, "quiet", False), previous_show)
    try:
        if as_program and command in (None, "run", "resume"):
            from taichi_sph.runs import runner
            runner.StopRequest.keep_after_run = True  # late signals: a note, not a kill
        handlers = {"generate": cmd_generate, "run": cmd_run, "resume": cmd_resume,
                    "export": cmd_export, "analyze": cmd_analyze, "preview": cmd_preview}
        return handlers.get(command, cmd_scene)(args)
    except InputError as error:
        for message in error.messages:
            print(f"error: {message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except TaichiSphError as error:
        print(f"error: {error}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:  # before a run installs its handler (reading the scene, set-up)
        print("\ninterrupted", file=sys.stderr)
        return 130
    finally:
        warnings.showwarning = previous_show
        if as_program and command in (None, "run", "resume"):
            # the outputs are complete: a late signal must not kill the exit and change its code
            # (the interpreter restores default handlers while it shuts down, except SIG_IGN)
            for late in (signal.SIGINT, signal.SIGTERM):
                signal.signal(late, signal.SIG_IGN)
