#!/usr/bin/env python
"""Fuzz the scene reader: load N mutated bundled scenes (the strategies of
tests/scene_mutations.py, which the test suite runs 200 of) and count the outcomes.

    python tools/fuzz_scenes.py                 # 10 000 cases, a tenth of them filled
    python tools/fuzz_scenes.py -n 500 --seed 3 --full-share 0.5 --save /tmp/fuzz_failures

Every case must be a valid scene or an InputError whose every message starts with
"file:line: "; any other exception, message or a hang (a case past 10 s) is a failure: it is
printed with the mutations that made it, and the exit status is 1. Needs hypothesis
(taichi_sph[test]).
"""
from __future__ import annotations

import argparse
import collections
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for folder in (ROOT, ROOT / "tests"):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))

from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402

import scene_mutations  # noqa: E402


def run(cases: int, random_seed: int, full_share: float, show: int, save=None) -> int:
    counts = collections.Counter()
    failures = []
    every = round(1.0 / full_share) if full_share > 0 else 0

    @seed(random_seed)
    @settings(max_examples=cases, database=None, deadline=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(case=scene_mutations.scene_cases())
    def one_case(case):
        full = bool(every) and sum(counts.values()) % every == 0     # every n-th case filled
        result, detail = scene_mutations.outcome(case, full=full)
        counts[(("full " if full else "checked ") + result)] += 1
        if result == "other":
            failures.append((case, full, detail))

    start = time.perf_counter()
    one_case()
    seconds = time.perf_counter() - start
    total = sum(counts.values())
    print(f"{total} cases in {seconds:.1f} s (seed {random_seed})")
    for key in sorted(counts):
        print(f"  {key:28s} {counts[key]:6d}")
    for case, full, detail in failures[:show]:
        print(f"\nFAILED ({'full load' if full else 'checked'}): {case!r}\n  {detail}")
    if failures and save is not None:      # the whole files, to replay with load_scene
        save.mkdir(parents=True, exist_ok=True)
        for index, (case, full, detail) in enumerate(failures):
            (save / f"failure_{index}.xml").write_bytes(case.data)
            (save / f"failure_{index}.txt").write_text(
                f"{case.scene} ({'full load' if full else 'checked'})\n"
                + "\n".join(case.steps) + f"\n\n{detail}\n", encoding="utf-8")
        print(f"failing files written to {save}")
    if failures:
        print(f"\n{len(failures)} failures")
    return 1 if failures else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-n", "--cases", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--full-share", type=float, default=0.1,
                        help="share of the cases whose bodies are filled with particles")
    parser.add_argument("--show", type=int, default=20, help="failures printed in full")
    parser.add_argument("--save", type=Path, help="folder to write each failing file into")
    args = parser.parse_args(argv)
    return run(args.cases, args.seed, args.full_share, args.show, args.save)


if __name__ == "__main__":
    sys.exit(main())
