"""Is the batched CPU pair loop vectorised? python tools/studies/pair_loop_ir.py SCHEME [OUT_DIR]

Builds two colliding elastic blocks (tests/conftest.colliding_blocks, f32) with the scheme,
compiles the solver's kernels with Taichi's print_kernel_llvm_ir_optimized (offline cache off,
so every kernel is compiled), and prints, for the optimised LLVM IR file of compute_rates, how
often each float vector type occurs: `<8 x float>` (AVX 8-wide) means the loop is vectorised,
only `<2 x float>` that it is scalar (docs/studies/performance_avx2_vectorisation.md). The IR
files go to OUT_DIR (default: a temporary folder)."""
import collections
import os
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        raise SystemExit(__doc__)
    scheme = argv[0]
    out = Path(argv[1] if len(argv) > 1 else tempfile.mkdtemp(prefix="pair_loop_ir_"))
    out.mkdir(parents=True, exist_ok=True)
    os.chdir(out)                      # Taichi writes the .ll files into the working folder
    sys.path.insert(0, str(ROOT / "tests"))
    import taichi as ti
    original = ti.init

    def init(*args, **kwargs):
        kwargs.update(print_kernel_llvm_ir_optimized=True, offline_cache=False)
        return original(*args, **kwargs)
    ti.init = init
    from conftest import colliding_blocks
    from taichi_sph.solver.simulation import Simulation
    Simulation(colliding_blocks(scheme=scheme, precision="f32"), arch="cpu")
    for path in sorted(out.glob("*.ll")):
        text = path.read_text()
        if "define void @compute_rates" in text:
            counts = collections.Counter(re.findall(r"<\d+ x float>", text))
            print(f"{path}: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))


if __name__ == "__main__":
    main()
