"""Strong-scaling figure from the JSON lines of tools/bench_parallel.py (docs/performance.md):

    python tools/plot_scaling.py scaling.txt docs/parallel_scaling.png"""
import json
import sys
from collections import defaultdict

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(source, target):
    runs = defaultdict(dict)
    for line in open(source):
        if line.startswith("{"):
            r = json.loads(line)
            runs[r["particles"]][r["processes"]] = r
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for particles, by_p in sorted(runs.items()):
        ps = sorted(by_p)
        base = by_p[ps[0]]["seconds_per_step"] * ps[0]
        left.plot(ps, [base / by_p[p]["seconds_per_step"] for p in ps], "o-",
                  label=f"{particles} particles")
        right.bar([f"{particles}\nP={p}" for p in ps],
                  [by_p[p]["seconds_per_step"] * 1e3 for p in ps], color="tab:blue")
        right.bar([f"{particles}\nP={p}" for p in ps],
                  [by_p[p]["exchange_seconds_per_step"] * 1e3 for p in ps], color="tab:red")
    left.plot([1, 2], [1, 2], "k--", label="ideal")
    left.set_xlabel("processes")
    left.set_ylabel("speed-up over 1 process")
    left.legend()
    right.set_ylabel("ms per step (red: migration + halo exchange)")
    figure.suptitle("cube scene, 2-core CPU, f32: 1 process x 2 threads vs 2 processes x 1 thread")
    figure.tight_layout()
    figure.savefig(target, dpi=100)


if __name__ == "__main__":
    main(*sys.argv[1:3])
