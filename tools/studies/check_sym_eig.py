"""Reproduce docs/taichi-notes.md's figure for ti.sym_eig (Taichi 1.7.4) on repeated and
nearly repeated eigenvalues, next to taichi_sph.solver.linalg.symmetric_eigen.

    python tools/studies/check_sym_eig.py

Prints, per matrix, max |Q diag(w) Q^T - A| for both."""
import argparse

import numpy as np
import taichi as ti

from taichi_sph.solver import runtime
from taichi_sph.solver.linalg import symmetric_eigen


@ti.kernel
def _both(a: ti.types.ndarray(ndim=2), out: ti.types.ndarray(ndim=3)):
    for _ in range(1):
        m = ti.Matrix([[a[i, j] for j in ti.static(range(3))] for i in ti.static(range(3))])
        w0, q0 = ti.sym_eig(m)
        w1, q1 = symmetric_eigen(m)
        r0 = q0 @ ti.Matrix([[w0[0], 0, 0], [0, w0[1], 0], [0, 0, w0[2]]]) @ q0.transpose()
        r1 = q1 @ ti.Matrix([[w1[0], 0, 0], [0, w1[1], 0], [0, 0, w1[2]]]) @ q1.transpose()
        for i in ti.static(range(3)):
            for j in ti.static(range(3)):
                out[0, i, j] = r0[i, j]
                out[1, i, j] = r1[i, j]


def main():
    argparse.ArgumentParser(description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    runtime.init("cpu", "f64")
    rng = np.random.default_rng(0)
    cases = {"hydrostatic 5e4 I": np.eye(3) * 5e4,
             "uniaxial diag(1,1,2) 5e4": np.diag([1.0, 1.0, 2.0]) * 5e4,
             "5e4 I + 1e-6 noise": np.eye(3) * 5e4 + 1e-6 * rng.random((3, 3)),
             "random": rng.random((3, 3))}
    a_nd = runtime.ndarray(ti.f64, (3, 3))
    out = runtime.ndarray(ti.f64, (2, 3, 3))
    print(f"{'matrix':28s} {'ti.sym_eig':>12s} {'symmetric_eigen':>16s}")
    for name, a in cases.items():
        a = (a + a.T) / 2
        a_nd.from_numpy(a)
        _both(a_nd, out)
        r = out.to_numpy()
        print(f"{name:28s} {np.abs(r[0] - a).max():12.3g} {np.abs(r[1] - a).max():16.3g}")


if __name__ == "__main__":
    main()
