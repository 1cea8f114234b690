#!/usr/bin/env python
"""Agreement of a GPU (or any arch) run with a CPU reference run of the same small case.

    python tools/gpu_agreement.py [--arch cuda] [--dx '1 mm'] [--steps 50] [--scheme hybrid]
                                  [--precision f32] [--set NAME.ATTRIBUTE=VALUE ...]
                                  [--candidate-unbatched] [--json FILE]

Runs the scene (scenes/cube.xml by default: the fragment hits the plate at ~0.9 us, so 50 steps
at 1 mm, ~3 us, include contact and plasticity) for the same number of steps on `--arch` (the
candidate) and on `--reference-arch` (default cpu), each in its own subprocess, and compares
the states particle by particle (ordered by id): for positions, velocities, density, pressure
and deviatoric stress, max |candidate - reference| divided by the quantity's scale, the largest
magnitude of it in the reference (max |x|, max |v|, max rho, max |p|, max |s|).

Why not bitwise: the CPU's pair loop collects accepted neighbours into batches and sums them in
a vectorised loop, a GPU sums each neighbour as it is found, one thread per particle; the sums of
the rates then differ by round-off, and the time step (computed from the state) differs with
them. Agreement is to f32 round-off growth over the steps: the verdict compares each relative
difference with BOUND_FACTOR x steps x eps (eps = 2^-23 for f32, 2^-52 for f64), i.e. a
round-off per step that accumulates linearly, with a factor BOUND_FACTOR = 10 for the sums over
~50 neighbours with partial cancellation. A difference past that bound points at a real defect
(a wrong neighbour set, a race, a kernel that differs by arch), not at summation order.
A particle that failed in one run and not in the other is reported as well (a flag flip is no
round-off and fails the check).

`--candidate-unbatched` runs the candidate with the CPU's pair batch off
(defaults.NEIGHBOURS["cpu_pair_batch"] = 0), i.e. the pair loop that GPUs take, on the CPU:
the check that a machine without GPU can make of the GPU path's arithmetic.

Exit status: 0 agreement within the bound, 1 not within it, 2 a run could not be made (arch not
available, the scene failed at start: the message is printed).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
QUANTITIES = (("position", "position"), ("velocity", "velocity"), ("density", "density"),
              ("pressure", "pressure"), ("deviatoric_stress", "deviatoric stress"))
BOUND_FACTOR = 10.0
EPSILON = {"f32": 2.0 ** -23, "f64": 2.0 ** -52}


def child(config: dict, result_path: str) -> int:
    """One run (in a subprocess): `steps` steps of the case on `arch`; the state into an .npz."""
    sys.path.insert(0, REPO)
    from taichi_sph.scene import defaults
    from taichi_sph.solver import runtime
    from taichi_sph.errors import BackendError, TaichiSphError
    from taichi_sph.scene.reader import load_scene
    from taichi_sph.solver.simulation import Simulation

    if config["unbatched"]:
        defaults.NEIGHBOURS["cpu_pair_batch"] = 0
    try:
        scene = load_scene(config["scene"], [f"solver.scheme={config['scheme']}"]
                           + config["overrides"], dx=config["dx"])
        sim = Simulation(scene, arch=config["arch"], precision=config["precision"])
        for _ in range(config["steps"]):
            sim.step()
        state = sim.read_state()
    except (BackendError, TaichiSphError) as error:
        print(f"{config['arch']}: {type(error).__name__}: {error}", file=sys.stderr)
        return 3
    arrays = {name: state[name] for name, _ in QUANTITIES}
    arrays.update(failed=state["failed"], id=state["id"])
    np.savez(result_path, time=sim.time, steps=sim.step_count, particles=sim.n,
             arch=runtime.obtained_arch(), **arrays)
    return 0


def run_child(config: dict, folder: str, label: str):
    """Run `child` in a fresh interpreter; (npz data, None) or (None, message)."""
    config_path = os.path.join(folder, f"{label}.json")
    result_path = os.path.join(folder, f"{label}.npz")
    with open(config_path, "w") as f:
        json.dump(config, f)
    done = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", config_path,
                           result_path], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True)
    if done.returncode != 0 or not os.path.exists(result_path):
        tail = "\n".join(line for line in done.stdout.strip().splitlines()[-8:])
        return None, f"{label} run ({config['arch']}) exited with status {done.returncode}:\n{tail}"
    return dict(np.load(result_path)), None


def compare(reference: dict, candidate: dict, steps: int, precision: str) -> dict:
    """Per quantity: max |delta|, its scale, the ratio; the bound and the verdict."""
    if not np.array_equal(reference["id"], candidate["id"]):
        raise ValueError("the two runs hold different particles")
    bound = BOUND_FACTOR * steps * EPSILON[precision]
    result = {"bound": bound, "bound_rule": f"{BOUND_FACTOR:g} x steps x eps({precision})",
              "quantities": {}}
    for name, _ in QUANTITIES:
        ref = np.asarray(reference[name], dtype=np.float64)
        cand = np.asarray(candidate[name], dtype=np.float64)
        scale = float(np.max(np.abs(ref))) or 1.0
        delta = np.abs(cand - ref)
        worst = int(np.argmax(delta.reshape(len(ref), -1).max(axis=1)))
        result["quantities"][name] = {"max_abs_delta": float(delta.max()), "scale": scale,
                                      "relative": float(delta.max()) / scale,
                                      "worst_particle_id": int(reference["id"][worst])}
    result["failed_flag_flips"] = int(np.count_nonzero(
        (reference["failed"] != 0) != (candidate["failed"] != 0)))
    result["time_relative_delta"] = abs(float(candidate["time"]) - float(reference["time"])) / \
        float(reference["time"])
    result["within_bound"] = (result["failed_flag_flips"] == 0 and all(
        q["relative"] <= bound for q in result["quantities"].values()))
    return result


def report(result: dict, reference: dict, candidate: dict, args) -> str:
    lines = [f"case: {os.path.relpath(args.scene, REPO)} at dx = {1e3 * args.dx:g} mm, "
             f"{int(reference['particles'])} particles, scheme {args.scheme}, {args.precision}, "
             f"{args.steps} steps (t = {float(reference['time']):.4e} s on the reference)",
             f"reference: {reference['arch']}; candidate: {candidate['arch']}"
             + (" with the unbatched pair loop (the GPU path)" if args.candidate_unbatched else ""),
             f"{'quantity':>18}  {'max |delta|':>11}  {'scale':>11}  {'relative':>9}  "
             f"{'/ bound':>7}  worst id"]
    for name, title in QUANTITIES:
        q = result["quantities"][name]
        lines.append(f"{title:>18}  {q['max_abs_delta']:11.3e}  {q['scale']:11.3e}  "
                     f"{q['relative']:9.2e}  {q['relative'] / result['bound']:7.2f}  "
                     f"{q['worst_particle_id']}")
    lines.append(f"time after {args.steps} steps: relative difference "
                 f"{result['time_relative_delta']:.2e}; failed flags that differ: "
                 f"{result['failed_flag_flips']}")
    verdict = "AGREE" if result["within_bound"] else "DISAGREE"
    lines.append(f"verdict: {verdict} to f32 round-off growth: bound {result['bound']:.2e} "
                 f"= {result['bound_rule']} (summation order differs between the CPU's batched "
                 "pair loop and the GPU's, so not bitwise)")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    sys.path.insert(0, REPO)
    from taichi_sph.bench.impact import length_argument
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] + " (see the source)")
    parser.add_argument("--arch", default="cuda", help="candidate arch (cuda, vulkan, cpu, ...)")
    parser.add_argument("--reference-arch", default="cpu", help="reference arch")
    parser.add_argument("--scene", default=os.path.join(REPO, "scenes", "cube.xml"))
    parser.add_argument("--dx", type=length_argument, default=1e-3, help="spacing ('1 mm')")
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--scheme", default="hybrid")
    parser.add_argument("--precision", choices=tuple(EPSILON), default="f32")
    parser.add_argument("--set", action="append", default=[], metavar="NAME.ATTRIBUTE=VALUE",
                        help="scene override for both runs (repeatable)")
    parser.add_argument("--candidate-unbatched", action="store_true",
                        help="candidate with the CPU pair batch off (the GPUs' pair loop)")
    parser.add_argument("--json", metavar="FILE", help="also write the comparison as JSON")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.steps < 1:
        print("error: --steps must be >= 1", file=sys.stderr)
        return 2
    common = {"scene": os.path.abspath(args.scene), "dx": args.dx, "steps": args.steps,
              "scheme": args.scheme, "precision": args.precision, "overrides": args.set}
    with tempfile.TemporaryDirectory(prefix="gpu_agreement_") as folder:
        candidate, problem = run_child(dict(common, arch=args.arch,
                                            unbatched=args.candidate_unbatched), folder, "candidate")
        if problem:
            print(problem, file=sys.stderr)
            return 2
        reference, problem = run_child(dict(common, arch=args.reference_arch, unbatched=False),
                                       folder, "reference")
        if problem:
            print(problem, file=sys.stderr)
            return 2
    result = compare(reference, candidate, args.steps, args.precision)
    print(report(result, reference, candidate, args))
    if args.json:
        record = dict(result, settings=vars(args), reference_arch=str(reference["arch"]),
                      candidate_arch=str(candidate["arch"]))
        with open(args.json, "w") as f:
            json.dump(record, f, indent=1)
    return 0 if result["within_bound"] else 1


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--child":
        with open(sys.argv[2]) as f:
            sys.exit(child(json.load(f), sys.argv[3]))
    sys.exit(main())
