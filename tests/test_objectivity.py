"""Objectivity of the Jaumann stress rate (theory.md §3.1): a pre-stressed block in rigid rotation
keeps its stress fixed in the body frame, S(t) = Q(t) S0 Q(t)^T. This decides the sign of the
spin terms: with the seed's sign the stress would turn the other way."""
import numpy as np

from taichi_sph.scene.description import Body
from taichi_sph.solver.simulation import Simulation

from conftest import box_lattice, elastic_material, scene


def _rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_prestressed_block_in_rigid_rotation():
    dx, omega = 0.01, 100.0
    x0 = box_lattice([0, 0, 0], [0.12, 0.12, 0.12], dx)
    s0 = np.array([[2.0e6, 1.0e6, 0.0], [1.0e6, -1.0e6, 0.0], [0.0, 0.0, -1.0e6]])
    s0_voigt = np.tile([s0[0, 0], s0[1, 1], s0[2, 2], s0[0, 1], s0[1, 2], s0[0, 2]], (len(x0), 1))
    spin = np.array([[0.0, -omega, 0.0], [omega, 0.0, 0.0], [0.0, 0.0, 0.0]])  # u = W x
    # kinematics are imposed; a huge density makes the free-surface tractions of the prestressed
    # block accelerate nothing (a = div(sigma)/rho), so the predictor's velocities stay rigid too
    material = elastic_material(density=1.0e9, bulk=1.0e3, shear=1.0e3)
    body = Body("block", material.name, x0, dx, velocities=x0 @ spin.T, deviatoric_stress=s0_voigt)
    angle_end = np.pi / 2
    steps = 300
    sim = Simulation(scene([body], [material], scheme="classic", fixed_dt=angle_end / omega / steps))
    rho0 = np.full(len(x0), material.density)
    interior = np.all(np.abs(x0) < 0.03, axis=1)
    assert interior.sum() > 20
    for step in range(1, steps + 1):
        sim.step()
        q = _rotation(omega * sim.time)
        x = x0 @ q.T
        sim.write_state({"position": x, "velocity": x @ spin.T, "density": rho0})  # impose the motion
        if step in (steps // 2, steps):  # at 45 and 90 degrees
            s = sim.read_state()["deviatoric_stress"][interior]
            expected = q @ s0 @ q.T
            want = [expected[0, 0], expected[1, 1], expected[2, 2], expected[0, 1], expected[1, 2],
                    expected[0, 2]]
            assert np.allclose(s, want, atol=0.02 * np.abs(s0).max()), f"step {step}"
    # at 45 degrees the opposite spin sign would have given Q^T S0 Q, far from Q S0 Q^T
    q = _rotation(np.pi / 4)
    assert abs((q.T @ s0 @ q)[0, 1] - (q @ s0 @ q.T)[0, 1]) > 0.5 * np.abs(s0).max()
