"""Kernel-gradient correction of the velocity gradient (theory.md §2.4; Randles & Libersky
1996, Bonet & Lok 1999): L_i <- L_i B_i, B_i = [sum_k V_k (x_k - x_i) (x) grad_i W_ik]^-1.

Analytic check: for a linear velocity field u = A x the corrected L is A at every particle,
on the free faces, edges and corners of a block too (the uncorrected one is tens of per cent
off there); where the moment matrix is ill-conditioned (a line of particles: rank 1) B = I,
so the correction changes nothing. Conservation with the option: tests/test_conservation.py."""
import numpy as np
import pytest

from taichi_sph.scene import defaults
from taichi_sph.scene.description import Body, Material
from taichi_sph.solver.simulation import Simulation

from conftest import box_lattice, scene

DX = 1.0e-3
# a general velocity gradient: stretch, shear and spin, no symmetry [1/s]
A = np.array([[120.0, -35.0, 60.0], [48.0, -90.0, 25.0], [-70.0, 15.0, 40.0]])


def _block(correction, scheme, positions=None):
    steel = Material(name="steel", density=7850.0, bulk_modulus=160e9, shear_modulus=80e9)
    points = box_lattice([0, 0, 0], [8 * DX, 7 * DX, 6 * DX], DX) if positions is None else positions
    description = scene([Body("block", "steel", points, DX)], [steel], scheme=scheme,
                        gradient_correction=correction)
    return Simulation(description)


def _velocity_gradient_under(sim, a):
    """L of every particle (ordered by id) after u = a x is written and the rates evaluated
    (the hybrid's L: the Riemann half with equal impedances and no stress reproduces the
    midpoint velocity, so it is exact as the classic half)."""
    state = sim.read_state()
    sim.write_state({"velocity": state["position"] @ a.T})
    sim.refresh()
    return sim.read_state()["slopes_new"][:, :3, :]   # L: rows 0-2 of the slopes (slopes.py)


def _surface(positions):
    """Particles within one spacing of the block's faces."""
    low, high = positions.min(axis=0), positions.max(axis=0)
    return np.any((positions - low < 0.6 * DX) | (high - positions < 0.6 * DX), axis=1)


@pytest.mark.parametrize("batch", ["cpu", 0])
def test_corrected_gradient_is_exact_for_a_linear_field_everywhere(batch, monkeypatch):
    """Both pair loops: the CPU's batched one and the unbatched one GPUs run (batch 0)."""
    if batch == 0:
        monkeypatch.setitem(defaults.NEIGHBOURS, "cpu_pair_batch", 0)
    sim = _block("on", "hybrid")
    assert sim.model.pair_batch[0] == (0 if batch == 0 else defaults.NEIGHBOURS["cpu_pair_batch"])
    gradient = _velocity_gradient_under(sim, A)
    error = np.abs(gradient - A).max(axis=(1, 2)) / np.abs(A).max()
    assert error.max() < 1e-9, f"largest relative error {error.max():.2e}"
    positions = sim.read_state()["position"]
    corners = np.sum(np.isclose(positions, positions.min(axis=0)) |
                     np.isclose(positions, positions.max(axis=0)), axis=1) == 3
    assert corners.sum() == 8 and error[corners].max() < 1e-9   # corners included


def test_without_correction_the_surface_gradient_is_off():
    """The reason for the option: the uncorrected L at the faces misses the absent neighbours."""
    sim = _block("off", "hybrid")
    gradient = _velocity_gradient_under(sim, A)
    positions = sim.read_state()["position"]
    error = np.abs(gradient - A).max(axis=(1, 2)) / np.abs(A).max()
    surface = _surface(positions)
    assert error[surface].max() > 0.2
    assert error[surface].mean() > 2 * error[~surface].mean()   # worst on the faces


@pytest.mark.parametrize("scheme", ["classic", "viscosity", "riemann"])
def test_the_stress_rate_sees_the_corrected_gradient_in_every_scheme(scheme):
    """dS/dt = 2 mu dev(sym L) with S = 0 (theory.md §3.1): exact for u = A x with the option."""
    sim = _block("on", scheme)
    state = sim.read_state()
    sim.write_state({"velocity": state["position"] @ A.T})
    sim.refresh()
    rate = sim.read_state()["deviatoric_stress_rate"]
    strain = 0.5 * (A + A.T)
    expected = 2 * 80e9 * (strain - np.trace(strain) / 3 * np.eye(3))
    expected = np.array([expected[0, 0], expected[1, 1], expected[2, 2], expected[0, 1],
                         expected[1, 2], expected[0, 2]])
    error = np.abs(rate - expected).max() / np.abs(expected).max()
    assert error < 1e-9, f"{scheme}: largest relative error {error:.2e}"


def test_an_ill_conditioned_moment_leaves_the_gradient_uncorrected():
    """A single line of particles: its moment matrix has rank 1 (det 0 below the threshold),
    so B = I and L is bitwise the uncorrected one."""
    line = np.column_stack([np.arange(12) * DX, np.zeros(12), np.zeros(12)])
    corrected = _velocity_gradient_under(_block("on", "hybrid", line), A)
    plain = _velocity_gradient_under(_block("off", "hybrid", line), A)
    assert np.array_equal(corrected, plain)
    assert np.abs(plain).max() > 0.0
