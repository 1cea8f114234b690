"""The slopes of the Riemann term's linear reconstruction (theory.md §5.5): per particle one
matrix, the velocity gradient L on rows 0-2 (L[a, b] = du_a/dx_b) and, where the tractions are
reconstructed too (level RECONSTRUCT_STRESS), the gradients of the Cauchy stress components
(xx yy zz xy yz xz) on rows 3-8: 3x3 or 9x3 (state.slope_rows), summed in the pair loop of the
last rate evaluation (pair_loop.py) and corrected like L (theory.md §2.4). One array, not two:
compute_rates stays under the Vulkan limit on array arguments (docs/taichi-notes.md).
"""

import taichi as ti

from taichi_sph.solver.schemes import RECONSTRUCT_STRESS, symmetric_matrix


def slope_rows(reconstruct: int) -> int:
    """Rows of the slopes the pair loop keeps at reconstruction level `reconstruct` (Python, for
    ti.static): 9 with the stress gradient, else 3 (state.slope_rows, the same from the scene)."""
    return 9 if reconstruct == RECONSTRUCT_STRESS else 3


@ti.func
def increments(slopes, offset):
    """(L d, grad sigma . d) of a particle's slopes for the offset d: `slopes` is 9x3, rows 0-2
    the velocity gradient L, rows 3-8 the gradients of the stress components (xx yy zz xy yz
    xz); returns a 3-vector and a symmetric 3x3 matrix."""
    du = ti.Vector([0.0, 0.0, 0.0])
    ds = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    for a in ti.static(range(3)):
        for b in ti.static(range(3)):
            du[a] += slopes[a, b] * offset[b]
    for c in ti.static(range(6)):
        for b in ti.static(range(3)):
            ds[c] += slopes[3 + c, b] * offset[b]
    return du, symmetric_matrix(ds)


@ti.func
def joined(velocity_part, traction_part):
    """One 6-vector of the pair terms' increments: (L dx, (grad sigma . dx) e_R)."""
    return ti.Vector([velocity_part[0], velocity_part[1], velocity_part[2],
                      traction_part[0], traction_part[1], traction_part[2]])


@ti.func
def stacked(grad_u, stress_gradient):
    """The 9x3 slopes of a pair (or their sum): L on rows 0-2, the stress gradient on 3-8."""
    slopes = ti.Matrix.zero(float, 9, 3)
    for a in ti.static(range(3)):
        for b in ti.static(range(3)):
            slopes[a, b] = grad_u[a, b]
    for c in ti.static(range(6)):
        for b in ti.static(range(3)):
            slopes[3 + c, b] = stress_gradient[c, b]
    return slopes


@ti.func
def velocity_rows(slopes):
    """The velocity gradient L (rows 0-2) of a 9x3 slopes matrix."""
    grad_u = ti.Matrix.zero(float, 3, 3)
    for a in ti.static(range(3)):
        for b in ti.static(range(3)):
            grad_u[a, b] = slopes[a, b]
    return grad_u


@ti.func
def voigt(m):
    """(xx, yy, zz, xy, yz, xz) of a symmetric 3x3 matrix."""
    return ti.Vector([m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[1, 2], m[0, 2]])



@ti.func
def pair_increments(reconstruct: ti.template(), mirrored: ti.template(), gradient: ti.template(),
                    k, slopes_i, dx, offset_k, e, reflection):
    """The two 6-vectors (L dx, (grad sigma . dx) e_R) that schemes.pair_rates reconstructs with
    (zeros unless `reconstruct`): particle i's from its slopes, neighbour k's from gradient[k]
    applied to offset_k = dx in k's own frame, and for an image (`mirrored`) turned back by
    the reflection (a mirror's velocity increment R du, its stress increment R ds R^T)."""
    increment_i = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    increment_k = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    if ti.static(reconstruct == RECONSTRUCT_STRESS):
        du_i, ds_i = increments(slopes_i, dx)
        du_k, ds_k = increments(gradient[k], offset_k)
        if ti.static(mirrored):
            du_k = reflection @ du_k
            ds_k = reflection @ ds_k @ reflection.transpose()
        increment_i = joined(du_i, ds_i @ e)
        increment_k = joined(du_k, ds_k @ e)
    elif ti.static(reconstruct):                      # the velocities only: L is 3x3
        du_k = gradient[k] @ offset_k
        if ti.static(mirrored):
            du_k = reflection @ du_k
        increment_i = joined(slopes_i @ dx, ti.Vector([0.0, 0.0, 0.0]))
        increment_k = joined(du_k, ti.Vector([0.0, 0.0, 0.0]))
    return increment_i, increment_k


@ti.func
def pair_slopes(reconstruct: ti.template(), grad_u, ordinary, volume_k, stress_jump, grad_w):
    """A pair's term of i's slopes: L's term `grad_u`, and under the tractions' reconstruction
    (RECONSTRUCT_STRESS) below it the stress gradient's V_k (sigma_k - sigma_i) (x) grad_i W_ik,
    over ordinary pairs only (a contact pair's stresses belong to two bodies, or to a failed
    particle)."""
    slopes = ti.Matrix.zero(float, ti.static(slope_rows(reconstruct)), 3)
    if ti.static(reconstruct == RECONSTRUCT_STRESS):
        jump = voigt(stress_jump) * (ti.cast(ordinary, float) * volume_k)
        slopes = stacked(grad_u, jump.outer_product(grad_w))
    else:
        slopes = grad_u
    return slopes
