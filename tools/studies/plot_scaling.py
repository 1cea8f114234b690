"""Strong-scaling figure from the JSON lines of tools/studies/bench_parallel.py
(docs/studies/performance_parallel_scaling.md): the median of repeated runs of each
(particles, processes), bars from the fastest to the slowest.

    python tools/studies/plot_scaling.py scaling.jsonl docs/parallel_scaling.png"""
import json
import statistics
import sys
from collections import defaultdict

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tools/: figure_output
from figure_output import save_figure  # noqa: E402  (palette PNGs: docs stay small)


def main(source, target):
    runs = defaultdict(lambda: defaultdict(list))
    for line in open(source):
        if line.startswith("{"):
            r = json.loads(line)
            runs[r["particles"]][r["processes"]].append(r)
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for particles, by_p in sorted(runs.items()):
        ps = sorted(by_p)
        step = {p: [r["seconds_per_step"] for r in by_p[p]] for p in ps}
        median = {p: statistics.median(step[p]) for p in ps}
        base = median[ps[0]] * ps[0]
        left.errorbar(ps, [base / median[p] for p in ps],
                      yerr=[[base / median[p] - base / max(step[p]) for p in ps],
                            [base / min(step[p]) - base / median[p] for p in ps]],
                      fmt="o-", capsize=4, label=f"{particles} particles")
        labels = [f"{particles}\nP={p}" for p in ps]
        right.bar(labels, [median[p] * 1e3 for p in ps], color="tab:blue")
        right.bar(labels, [statistics.median(r["exchange_seconds_per_step"] for r in by_p[p]) * 1e3
                           for p in ps], color="tab:red")
    # both configurations use the same 2 cores: > 1 means the decomposition beats threading
    left.axhline(1.0, color="k", linestyle="--", label="1 process on both cores")
    left.set_xlabel("processes")
    left.set_ylabel("speed-up over 1 process (same cores)")
    left.legend()
    right.set_ylabel("median ms per step (red: exchange, incl. waiting)")
    figure.suptitle("cube scene, 2-core CPU, f32: 1 process x 2 threads vs 2 processes x 1 thread")
    figure.tight_layout()
    save_figure(figure, target, dpi=100)


if __name__ == "__main__":
    main(*sys.argv[1:3])
