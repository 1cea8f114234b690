"""The cubic-spline kernel (theory.md §2.2): normalisation, gradient consistency, and that the
Taichi functions equal their NumPy twins."""
import math

import numpy as np
import taichi as ti

from taichi_sph.solver import runtime
from taichi_sph.solver.kernel import (kernel_derivative, kernel_derivative_np, kernel_value,
                               kernel_value_np)


def test_kernel_integrates_to_one():
    """∫ W dV = 4π ∫_0^{2h} W(r) r² dr = 1 (analytic normalisation 1/(π h³))."""
    h = 0.37
    r = np.linspace(0.0, 2.0 * h, 200001)
    integrand = 4.0 * math.pi * r**2 * kernel_value_np(r, h)
    assert abs(np.trapezoid(integrand, r) - 1.0) < 1e-8


def test_derivative_is_the_derivative():
    """W' is the derivative of W (central differences) and is never positive."""
    h = 1.0
    r = np.linspace(0.01, 2.1, 500)
    eps = 1e-6
    numeric = (kernel_value_np(r + eps, h) - kernel_value_np(r - eps, h)) / (2 * eps)
    assert np.allclose(kernel_derivative_np(r, h), numeric, atol=1e-6)
    assert np.all(kernel_derivative_np(r, h) <= 0.0)


def _lattice(dx, n):
    axis = (np.arange(n) - n // 2) * dx
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)


def test_lattice_partition_of_unity_and_gradient_consistency():
    """On the initial cubic lattice (h = 1.3 dx), interior sums reproduce the continuous
    identities: Σ V_k W_ik ≈ 1 and Σ V_k (x_k - x_i) ⊗ ∇_i W_ik ≈ I (the SPH gradient of x)."""
    dx, h = 1.0, 1.3
    points = _lattice(dx, 9)
    centre = np.zeros(3)
    offsets = points - centre
    r = np.linalg.norm(offsets, axis=1)
    volume = dx**3
    assert abs(np.sum(volume * kernel_value_np(r, h)) - 1.0) < 0.02
    mask = r > 0
    grad = (-kernel_derivative_np(r[mask], h))[:, None] * offsets[mask] / r[mask, None]  # |W'| e_R
    tensor = volume * np.einsum("ka,kb->ab", offsets[mask], grad)
    assert np.allclose(tensor, np.eye(3), atol=0.02)


def test_taichi_kernel_matches_numpy():
    runtime.init("cpu", "f64")
    h = 0.5
    radii = np.linspace(0.0, 1.2, 97)
    values = runtime.ndarray(float, len(radii))
    derivatives = runtime.ndarray(float, len(radii))
    source = runtime.ndarray(float, len(radii))
    source.from_numpy(radii)
    _evaluate(source, values, derivatives, h)
    assert np.allclose(values.to_numpy(), kernel_value_np(radii, h), rtol=1e-12, atol=1e-12)
    assert np.allclose(derivatives.to_numpy(), kernel_derivative_np(radii, h), rtol=1e-12, atol=1e-12)


@ti.kernel
def _evaluate(r: ti.types.ndarray(dtype=float, ndim=1), w: ti.types.ndarray(dtype=float, ndim=1),
              dw: ti.types.ndarray(dtype=float, ndim=1), h: float):
    for i in range(r.shape[0]):
        w[i] = kernel_value(r[i], h)
        dw[i] = kernel_derivative(r[i], h)
