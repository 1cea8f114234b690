"""Cubic B-spline smoothing kernel with support 2h (Monaghan & Lattanzio 1985; theory.md §2.2).

    W(q, h) = 1/(pi h^3) * { 1 - 1.5 q^2 + 0.75 q^3   0 <= q < 1
                           { 0.25 (2 - q)^3          1 <= q < 2
                           { 0                       q >= 2,        q = r/h

`kernel_derivative` returns dW/dr (<= 0); the gradient with respect to x_i of W(x_i - x_k) is
W'(r) (x_i - x_k)/r = |W'| e_R with e_R the unit vector from i to k.
The Taichi functions are used by every pair loop; the NumPy twins serve tests and set-up.
"""
import math

import numpy as np
import taichi as ti

SUPPORT_RADIUS = 2.0  # support of W in units of h


@ti.func
def kernel_value(r, h):
    """W(r, h) of theory.md §2.2."""
    q = r / h
    sigma = 1.0 / (math.pi * h * h * h)
    w = 0.0
    if q < 1.0:
        w = 1.0 - 1.5 * q * q + 0.75 * q * q * q
    elif q < 2.0:
        t = 2.0 - q
        w = 0.25 * t * t * t
    return sigma * w


@ti.func
def kernel_derivative(r, h):
    """dW/dr (r, h), non-positive."""
    q = r / h
    sigma = 1.0 / (math.pi * h * h * h * h)
    dw = 0.0
    if q < 1.0:
        dw = -3.0 * q + 2.25 * q * q
    elif q < 2.0:
        t = 2.0 - q
        dw = -0.75 * t * t
    return sigma * dw


def kernel_value_np(r, h):
    """NumPy version of `kernel_value`."""
    q = np.asarray(r, dtype=np.float64) / h
    w = np.where(q < 1.0, 1.0 - 1.5 * q**2 + 0.75 * q**3,
                 np.where(q < 2.0, 0.25 * np.clip(2.0 - q, 0.0, None) ** 3, 0.0))
    return w / (math.pi * h**3)


def kernel_derivative_np(r, h):
    """NumPy version of `kernel_derivative`."""
    q = np.asarray(r, dtype=np.float64) / h
    dw = np.where(q < 1.0, -3.0 * q + 2.25 * q**2,
                  np.where(q < 2.0, -0.75 * np.clip(2.0 - q, 0.0, None) ** 2, 0.0))
    return dw / (math.pi * h**4)
