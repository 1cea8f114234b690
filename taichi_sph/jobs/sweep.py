"""Parameter sweeps: a cartesian product of scene overrides, each case one `python -m taichi_sph`
process run as a Dask task (`dask.distributed`), with one results table for the whole sweep.

    python -m taichi_sph sweep SCENE.xml --vary fragment.velocity="600:1400:9 m/s" --out SWEEPDIR
        [--vary NAME.ATTRIBUTE=SPEC ...] [--set NAME.ATTRIBUTE=VALUE ...] [--dx DX]
        [--scheduler tcp://HOST:8786] [--workers N] [--threads-per-case T] [--arch cpu|cuda|...]
        [--force] [--quiet]

SPEC: `start:stop:count [unit]` (count values evenly from start to stop, both included) or an
explicit list `a;b;c` (each a whole attribute value, e.g. "40 40 6 mm; 40 40 8 mm"), or
`a,b,c [unit]` for numbers. A scalar given for a vector attribute (a body's velocity) is a speed
along the scene's own direction of that vector. Layout, case naming, resuming and the cluster
options: docs/sweeps.md.
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import io
import itertools
import json
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from taichi_sph.errors import EXIT_BAD_INPUT, InputError
from taichi_sph.output.files import write_text
from taichi_sph.scene import defaults

RESULTS_JSON = "results.json"
RESULTS_CSV = "results.csv"
STATUS_DONE, STATUS_FAILED = "done", "failed"
STDERR_TAIL = 2000          # characters of a failed case's stderr kept in its row


# ---------------------------------------------------------------- the cases

@dataclass
class Case:
    overrides: tuple                     # the varied "NAME.ATTRIBUTE=VALUE" of this case
    values: dict                         # NAME.ATTRIBUTE -> the value as given in --vary
    folder: str = ""                     # SWEEPDIR-relative output folder
    scene_hash: str = ""                 # sha1 of the resolved scene (empty: it did not load)
    error: str = ""                      # why the case could not be set up


def numbers_and_unit(text: str):
    from taichi_sph.scene.units import split_unit
    numbers, unit = split_unit(text)
    return [float(n) for n in numbers], unit


def parse_spec(target: str, spec: str) -> list:
    """The values of one --vary, as attribute texts (unit kept). Raises InputError."""
    where = f"--vary {target}='{spec}'"
    text = spec.strip()
    if ":" in text:
        head, _, unit = text.partition(" ")
        parts = head.split(":")
        try:
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        except (ValueError, IndexError):
            raise InputError([f"{where}: expected start:stop:count [unit], e.g. '600:1400:9 m/s'"])
        if len(parts) != 3 or count < 1 or (count == 1 and start != stop):
            raise InputError([f"{where}: expected start:stop:count with count >= 1 "
                              "(count 1 only with start = stop)"])
        step = 0.0 if count == 1 else (stop - start) / (count - 1)
        return [f"{start + i * step:.10g} {unit}".strip() for i in range(count)]
    if ";" in text:
        values = [v.strip() for v in text.split(";") if v.strip()]
    elif "," in text:
        head, _, unit = text.partition(" ")
        values = [f"{v.strip()} {unit}".strip() for v in head.split(",") if v.strip()]
    else:
        values = [text]
    if not values:
        raise InputError([f"{where}: no values"])
    return values


def along_scene_vector(target: str, value: str, current: str | None) -> str:
    """A scalar value for a vector attribute: that magnitude along the scene's vector."""
    try:
        numbers, unit = numbers_and_unit(value)
        vector, _ = numbers_and_unit(current) if current is not None else ([], None)
    except ValueError:
        return value            # not numbers: reading the scene reports it with its context
    if len(numbers) != 1:
        return value
    if len(vector) < 2:
        return value
    norm = sum(c * c for c in vector) ** 0.5
    if norm == 0.0:
        raise InputError([f"--vary {target}: the scene's {target} is zero, so a speed has no "
                          "direction; give whole vectors instead ('0 0 -600 m/s; 0 0 -800 m/s')"])
    return " ".join(f"{numbers[0] * c / norm:.10g}" for c in vector) + (f" {unit}" if unit else "")


def folder_name(values: dict, scene_hash: str) -> str:
    """e.g. 'fragment.velocity=800m_s__3f2a9c1d' (readable part, then the scene's hash)."""
    parts = []
    for target, value in values.items():
        clean = re.sub(r"[^A-Za-z0-9.+-]+", "_", value.replace("/", "_")).strip("_")
        parts.append(f"{target}={clean}")
    readable = ",".join(parts)[:120]
    return f"{readable}__{scene_hash[:8]}" if readable else scene_hash[:8]


def expand(scene_path: str, varies: list, sets: list, dx: str | None) -> list:
    """The cartesian product of the --vary values, each case checked by reading the scene with
    its overrides (no particles are made). A case that does not read carries its error."""
    from taichi_sph.scene.overrides import current_value, scene_tree
    from taichi_sph.scene.reader import load_scene
    from taichi_sph.scene.units import parse_length_option
    root = scene_tree(scene_path)
    axes = []
    for item in varies:
        target, equals, spec = item.partition("=")
        if not equals or "." not in target:
            raise InputError([f"--vary '{item}': expected NAME.ATTRIBUTE=SPEC"])
        target = target.strip()
        current = current_value(root, target)
        values = parse_spec(target, spec)
        axes.append([(target, v, along_scene_vector(target, v, current)) for v in values])
    cases = []
    spacing = parse_length_option(dx, "--dx")
    for combination in itertools.product(*axes):
        overrides = tuple(f"{t}={resolved}" for t, _, resolved in combination)
        case = Case(overrides=overrides, values={t: v for t, v, _ in combination})
        try:
            scene = load_scene(scene_path, overrides=list(sets) + list(overrides), dx=spacing,
                               generate=False)
            case.scene_hash = hashlib.sha1(scene.resolved_xml.encode()).hexdigest()
        except InputError as error:
            case.error = "; ".join(error.messages)
            case.scene_hash = hashlib.sha1("\n".join(overrides).encode()).hexdigest()
        case.folder = folder_name(case.values, case.scene_hash)
        cases.append(case)
    return cases


# ---------------------------------------------------------------- one case (a Dask task)

def case_command(scene_path: str, case: Case, sets: list, dx: str | None, out: Path,
                 arch: str, resume: bool = True) -> list:
    """The case's run; `resume`: with --continue (an interrupted case goes on from its checkpoint)."""
    argv = [sys.executable, "-m", "taichi_sph", str(scene_path), "--out", str(out), "--quiet",
            "--arch", arch] + (["--continue"] if resume else [])
    if dx:
        argv += ["--dx", dx]
    for override in list(sets) + list(case.overrides):
        argv += ["--set", override]
    return argv


def finished_summary(out: Path) -> dict | None:
    try:
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    return summary if summary.get("exit") == "done" else None


def made_by_other_code(folder: str, summary: dict) -> list:
    """[a warning] when the finished case `folder` was made by other code than this checkout's
    (provenance.code_differs), else []: a reused case keeps the physics of the code that ran it."""
    from taichi_sph.output.provenance import code_differs
    why = code_differs(summary.get("run_on"))
    return [f"{folder}: reused; {why} (--force reruns it)"] if why else []


def run_case(argv: list, out: str, threads: int, gpu_from_worker: bool) -> dict:
    """Run one case in its own process (its own Taichi runtime); never raises for a failed run.
    On a LocalCluster with GPUs, worker number g runs its cases on GPU g."""
    env = dict(os.environ)
    if threads:
        env["TI_CPU_MAX_NUM_THREADS"] = str(threads)
    if gpu_from_worker:
        try:
            from distributed import get_worker
            env["CUDA_VISIBLE_DEVICES"] = str(int(get_worker().name))
        except (ImportError, ValueError, TypeError):
            pass
    started = time.time()
    try:
        result = subprocess.run(argv, capture_output=True, text=True, env=env)
        code, stderr = result.returncode, result.stderr
    except OSError as error:
        code, stderr = -1, str(error)
    wall = time.time() - started
    summary = finished_summary(Path(out))
    row = {"status": STATUS_DONE if code == 0 and summary else STATUS_FAILED,
           "returncode": code, "wall_s": wall}
    if row["status"] == STATUS_FAILED:
        row["error"] = (stderr.strip() or f"exit status {code}")[-STDERR_TAIL:]
    if summary:
        row["summary"] = {k: summary.get(k) for k in ("particles", "steps", "time", "perforation",
                                                      "bodies", "particle_steps_per_second", "exit",
                                                      "run_on")}
    return row


# ---------------------------------------------------------------- results

def flatten(case: Case, result: dict) -> dict:
    """One row: the varied values, the status, and the perforation analysis per target."""
    row = {name: value for name, value in case.values.items()}
    row.update({"folder": case.folder, "scene_hash": case.scene_hash,
                "status": result.get("status"), "wall_s": result.get("wall_s"),
                "error": result.get("error", "")})
    summary = result.get("summary") or {}
    row["particles"] = summary.get("particles")
    row["steps"] = summary.get("steps")
    row["commit"] = (summary.get("run_on") or {}).get("commit")   # the code that made it
    bodies = summary.get("bodies") or {}
    for body, values in bodies.items():
        if values.get("velocity") is not None:
            # mass-weighted, at the end; not "{body}.velocity", the name of a varied value
            row[f"{body}.final_velocity"] = list(values["velocity"])
    row["projectiles"] = ",".join(b for b, v in bodies.items() if v.get("role") == "projectile")
    for body, analysis in (summary.get("perforation") or {}).items():
        for key in ("perforated", "residual_velocity", "residual_velocity_relative",
                    "hole_diameter", "penetration_depth", "penetration_velocity", "bulge_height",
                    "bulge_velocity", "plug_mass", "penetration_velocity_relative",
                    "bulge_velocity_relative", "plate_centre_of_mass_velocity", "rear_face_shift"):
            row[f"{body}.{key}"] = analysis.get(key)
    return row


def write_results(sweep_dir: Path, rows: list):
    rows = sorted(rows, key=lambda r: r["folder"])
    write_text(sweep_dir / RESULTS_JSON, json.dumps(rows, indent=1))
    columns = []
    for row in rows:
        columns += [c for c in row if c not in columns]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: ("" if row.get(c) is None else row.get(c)) for c in columns})
    write_text(sweep_dir / RESULTS_CSV, text.getvalue())


def read_results(sweep_dir: Path) -> dict:
    try:
        return {r["folder"]: r for r in json.loads((sweep_dir / RESULTS_JSON).read_text())}
    except (OSError, ValueError):
        return {}


# ---------------------------------------------------------------- the Dask side

def gpu_count() -> int:
    """GPUs visible to this machine (nvidia-smi), 0 without one."""
    try:
        result = subprocess.run(["nvidia-smi", "-L"], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return 0
    return sum(1 for line in result.stdout.splitlines() if line.startswith("GPU "))


def cluster_plan(arch: str, workers: int | None, threads: int | None) -> tuple:
    """(workers, CPU threads per case, one GPU per worker?) of a LocalCluster: on a GPU arch one
    case per GPU; on the CPU cores // 2 cases at once (at least 1), the cores shared among them."""
    cores = os.cpu_count() or 1
    if arch != "cpu":
        gpus = gpu_count()
        return (workers or max(gpus, 1)), (threads or 0), gpus > 0
    count = workers or max(1, cores // 2)
    return count, (threads or max(1, cores // count)), False


class Cluster:
    """A dask.distributed Client on an existing scheduler, or on a LocalCluster of processes."""

    def __init__(self, scheduler: str | None, workers: int, quiet: bool):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise InputError(["sweep needs Dask: pip install 'dask[distributed]' "
                              "(or taichi_sph[sweep])"])
        self.local = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as error:
                raise InputError([f"--scheduler {scheduler}: cannot connect ({error})"])
        else:
            self.local = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                      dashboard_address=":0", silence_logs=40)
            self.client = Client(self.local)
        if not quiet:
            where = scheduler or f"LocalCluster of {workers} worker(s)"
            link = getattr(self.client, "dashboard_link", None)
            print(f"sweep: {where}" + (f"; dashboard {link}" if link else ""), flush=True)

    def close(self):
        self.client.close()
        if self.local is not None:
            self.local.close()


def execute(scene_path, cases, sets, dx, sweep_dir: Path, arch, client, threads, gpu_per_worker,
            force=False, quiet=False) -> list:
    """Run the cases (skipping finished ones unless `force`), keep SWEEPDIR/results.* current
    after each, and return the rows of these cases."""
    from distributed import as_completed
    known = read_results(sweep_dir)
    rows, futures, unreadable, other_code = {}, {}, 0, []
    for case in cases:
        out = sweep_dir / case.folder
        if case.error:
            rows[case.folder] = flatten(case, {"status": STATUS_FAILED, "error": case.error})
            unreadable += 1
            continue
        summary = finished_summary(out)
        if summary and not force:
            rows[case.folder] = flatten(case, {"status": STATUS_DONE, "summary": summary,
                                               "wall_s": (known.get(case.folder) or {}).get("wall_s")})
            other_code += made_by_other_code(case.folder, summary)
            continue
        argv = case_command(scene_path, case, sets, dx, out, arch, resume=not force)
        future = client.submit(run_case, argv, str(out), threads, gpu_per_worker, pure=False,
                               key=f"case-{case.folder}-{time.time_ns()}")
        futures[future] = case
    known.update(rows)
    write_results(sweep_dir, list(known.values()))
    total, started, failed = len(futures), time.time(), 0
    if not quiet:
        print(f"sweep: {len(cases)} cases: {unreadable} with bad input, "
              f"{len(rows) - unreadable} finished before, {total} to run", flush=True)
        for line in other_code:
            print(f"sweep: warning: {line}", file=sys.stderr, flush=True)
    for done, future in enumerate(as_completed(futures), 1):
        case = futures[future]
        try:
            result = future.result()
        except Exception as error:  # noqa: BLE001 - a lost worker or a killed task: recorded
            result = {"status": STATUS_FAILED, "error": f"{type(error).__name__}: {error}"}
        row = flatten(case, result)
        rows[case.folder] = known[case.folder] = row
        write_results(sweep_dir, list(known.values()))
        failed += row["status"] == STATUS_FAILED
        if not quiet:
            elapsed = time.time() - started
            eta = elapsed / done * (total - done)
            running = min(total - done, len(client.scheduler_info().get("workers", {})) or 1)
            print(f"sweep: {done}/{total} done ({failed} failed, {running} running), "
                  f"ETA {eta:.0f} s - {case.folder}: {row['status']}"
                  + (f" ({row['error'].splitlines()[-1]})" if row["error"] else ""), flush=True)
    return [rows[c.folder] for c in cases]


def report(error: InputError) -> int:
    """Print an InputError's messages as the command line does; the exit status of bad input."""
    for message in error.messages:
        print(f"error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def add_cluster_arguments(parser):
    parser.add_argument("--scheduler", help="address of a running Dask scheduler "
                                            "(tcp://HOST:8786); default: a LocalCluster here")
    parser.add_argument("--workers", type=int, help="LocalCluster workers (default: one per GPU "
                                                    "on a GPU arch, else CPU cores // 2)")
    parser.add_argument("--threads-per-case", type=int,
                        help="CPU threads of each case (default: the cores shared by the workers)")
    parser.add_argument("--arch", default=defaults.RUNTIME["arch"], choices=defaults.ARCH_CHOICES,
                        help="Taichi backend of every case (default cpu)")
    parser.add_argument("--force", action="store_true", help="rerun cases that finished")
    parser.add_argument("--quiet", action="store_true", help="print only errors")


def add_scene_arguments(parser):
    parser.add_argument("scene", help="scene XML file")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="NAME.ATTRIBUTE=VALUE", help="an override for every case (repeatable)")
    parser.add_argument("--dx", help="lattice spacing of every body in every case, e.g. '0.5 mm'")
    parser.add_argument("--out", required=True, metavar="SWEEPDIR", help="folder of the sweep")


def main(argv=None, prog="python -m taichi_sph sweep") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    add_scene_arguments(parser)
    parser.add_argument("--vary", action="append", default=[], metavar="NAME.ATTRIBUTE=SPEC",
                        help="values of an attribute: start:stop:count [unit], 'a; b; c', or "
                             "'a,b,c unit' (repeatable: the cases are the cartesian product)")
    add_cluster_arguments(parser)
    args = parser.parse_args(argv)
    try:
        if not args.vary:
            raise InputError(["sweep: give at least one --vary NAME.ATTRIBUTE=SPEC"])
        cases = expand(args.scene, args.vary, args.overrides, args.dx)
        sweep_dir = Path(args.out)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        workers, threads, gpu_per_worker = cluster_plan(args.arch, args.workers, args.threads_per_case)
        cluster = Cluster(args.scheduler, workers, args.quiet)
        try:
            rows = execute(args.scene, cases, args.overrides, args.dx, sweep_dir, args.arch,
                           cluster.client, 0 if args.scheduler else threads,
                           gpu_per_worker and not args.scheduler, args.force, args.quiet)
        finally:
            cluster.close()
    except InputError as error:
        return report(error)
    failed = sum(r["status"] != STATUS_DONE for r in rows)
    if not args.quiet:
        print(f"sweep: wrote {sweep_dir / RESULTS_CSV} and {RESULTS_JSON}: {len(rows)} cases, "
              f"{failed} failed")
    return 0 if failed == 0 else 1
