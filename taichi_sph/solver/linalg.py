"""Small dense linear algebra for Taichi functions.

Taichi 1.7.4's `ti.sym_eig` for 3x3 matrices returns wrong eigenvectors for (nearly) repeated
eigenvalues: for diag(1, 1, 2) its Q diag(w) Q^T misses the matrix by half its norm. Stress
states are often exactly there (a hydrostatic state, uniaxial strain), so the principal frame
is computed here by cyclic Jacobi rotations, which are exact for any symmetric matrix."""
import taichi as ti

JACOBI_SWEEPS = 6  # cyclic sweeps of the three (p, q) rotations; 3x3 converges in 3-4


@ti.func
def symmetric_eigen(a):
    """Eigenvalues (vector) and eigenvectors (columns of a matrix) of a symmetric 3x3 matrix:
    a = Q diag(w) Q^T, by cyclic Jacobi rotations (Golub & Van Loan, Matrix Computations,
    §8.5: the symmetric Schur decomposition of each 2x2 sub-problem)."""
    d = a
    q = ti.Matrix.identity(float, 3)
    for _sweep in ti.static(range(JACOBI_SWEEPS)):
        for pair in ti.static(((0, 1), (0, 2), (1, 2))):
            i, k = pair[0], pair[1]
            off = d[i, k]
            if off != 0.0:
                theta = (d[k, k] - d[i, i]) / (2.0 * off)
                sign = 1.0 if theta >= 0.0 else -1.0
                t = sign / (ti.abs(theta) + ti.sqrt(theta * theta + 1.0))
                c = 1.0 / ti.sqrt(t * t + 1.0)
                s = t * c
                rotation = ti.Matrix.identity(float, 3)
                rotation[i, i] = c
                rotation[k, k] = c
                rotation[i, k] = s
                rotation[k, i] = -s
                d = rotation.transpose() @ d @ rotation
                q = q @ rotation
    return ti.Vector([d[0, 0], d[1, 1], d[2, 2]]), q
