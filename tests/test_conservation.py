"""Conservation laws of every scheme (theory.md §5) and both integrators (theory.md §8).

Every pair term is antisymmetric (theory.md §5.8: the pair uses h_ik = (h_i + h_k)/2,
beta_ik = (beta_i + beta_k)/2 and quantities symmetric in i and k), so the total linear momentum
sum m u is conserved to round-off by either integrator, each of which moves every particle by
the same dt times its rate. The energy equations make the total energy sum m (u^2/2 + e)
conserved up to the time-integration error (asserted within 1 %).

Two collisions:
- head-on: two equal elastic blocks approaching along z (zero total momentum by symmetry),
  run until the collision is over;
- oblique (conftest.oblique_unequal_collision): two materials, one with von Mises plasticity,
  unequal bodies of unequal lattice spacing, off-centre and oblique, nonzero total momentum.
  A pair term that is not antisymmetric but respects the head-on case's mirror symmetries
  (one that uses i's mass, density or impedance where the pair needs k's or their mean)
  still leaves that total at zero; here it cannot.
"""
import numpy as np
import pytest

from taichi_sph.solver.simulation import Simulation

from conftest import colliding_blocks, oblique_unequal_collision

SCHEMES = ["classic", "riemann", "viscosity", "hybrid"]
INTEGRATORS = ["predictor-corrector", "euler"]

# The oblique collision is followed for 30 us: the contact is fully loaded (a quarter of the
# energy has become internal, the target's momentum has changed by more than its initial value).
OBLIQUE_END_TIME = 3.0e-5
# The seed's Euler scheme is first order: its energy error in the oblique collision is O(dt)
# (classic, measured: 15.7 %, 3.4 %, 0.88 %, 0.58 % at cfl 0.3, 0.1, 0.03, 0.02), so it runs at
# a fifteenth of the default CFL number; momentum does not depend on dt.
EULER_CFL = 0.02


@pytest.mark.parametrize("scheme", SCHEMES)
def test_momentum_and_energy_in_a_collision(scheme):
    speed = 20.0
    sim = Simulation(colliding_blocks(speed=speed, scheme=scheme))
    before = sim.diagnostics()
    contact = 2 * 0.06 / 1290.0  # two wave transits of a block: the collision is over
    sim.advance_to(1.5 * contact)
    after = sim.diagnostics()
    mass = sim.read_state()["mass"].sum()
    momentum_scale = mass * speed
    assert np.all(np.abs(np.subtract(after["momentum"], before["momentum"])) < 1e-12 * momentum_scale)
    assert abs(after["energy"] - before["energy"]) < 0.01 * before["energy"]
    assert after["internal_energy"] > 0.0  # the collision did happen
    assert sim.step_count > 20


def _body_momenta(state):
    """(momentum of the target, momentum of the projectile) [kg m/s]."""
    weighted = state["mass"][:, None] * state["velocity"]
    return [weighted[state["body"] == b].sum(axis=0) for b in (0, 1)]


def _run_oblique(**solver):
    """Run the oblique collision to OBLIQUE_END_TIME; return (simulation, record) where
    record holds the diagnostics and body momenta before and after, the momentum scale
    sum m |u| of the start, and the largest principal tension seen (artificial stress only)."""
    sim = Simulation(oblique_unequal_collision(**solver))
    start = sim.read_state()
    record = {"before": sim.diagnostics(), "bodies_before": _body_momenta(start),
              "momentum_scale": float(np.sum(start["mass"] * np.linalg.norm(start["velocity"], axis=1))),
              "largest_tension": 0.0, "largest_beta": float(start["beta"].max())}

    def watch(s):
        if s.model.adaptive_beta:
            record["largest_beta"] = max(record["largest_beta"], float(s.state.beta.to_numpy().max()))
        if s.model.artificial_stress_on:  # R = -epsilon sigma'_aa / rho^2 in tension (GMS 2001, eq. 28-29)
            r = s.state.artificial_stress.to_numpy()[:s.n]
            density = s.state.density.to_numpy()[:s.n]
            tension = np.abs(r).max(axis=1) * density ** 2 / s.settings.artificial_stress_epsilon
            record["largest_tension"] = max(record["largest_tension"], float(tension.max()))

    sim.advance_to(OBLIQUE_END_TIME, callback=watch if solver.get("artificial_stress")
                   or solver.get("beta_mode") == "adaptive" else None)
    end = sim.read_state()
    record.update(after=sim.diagnostics(), bodies_after=_body_momenta(end),
                  plastic_strain=float(end["plastic_strain"].max()))
    return sim, record


def _assert_conserved_in_a_real_collision(record):
    """Momentum to round-off, energy within 1 %, and the bodies did collide."""
    before, after = record["before"], record["after"]
    scale = record["momentum_scale"]
    assert np.linalg.norm(before["momentum"]) > 0.5 * scale    # nonzero total, not by symmetry
    change = np.abs(np.subtract(after["momentum"], before["momentum"]))
    assert np.all(change < 1e-12 * scale), f"momentum change / (sum m|u|) = {change / scale}"
    energy_error = abs(after["energy"] - before["energy"]) / before["energy"]
    assert energy_error < 0.01, f"relative energy change {energy_error:.4f}"
    # the collision happened: energy became internal, each body's momentum changed, the target yielded
    assert after["internal_energy"] - before["internal_energy"] > 0.1 * before["energy"]
    for b in (0, 1):
        impulse = np.linalg.norm(record["bodies_after"][b] - record["bodies_before"][b])
        assert impulse > 0.1 * scale
    assert record["plastic_strain"] > 0.01


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("scheme", SCHEMES)
def test_momentum_and_energy_in_an_oblique_collision_of_unequal_bodies(scheme, integrator):
    extra = {"cfl": EULER_CFL} if integrator == "euler" else {}
    sim, record = _run_oblique(scheme=scheme, integrator=integrator, **extra)
    _assert_conserved_in_a_real_collision(record)


def test_oblique_collision_conserves_with_artificial_stress_in_tension():
    """Artificial stress (Gray, Monaghan & Swift 2001, eq. 24) adds the pair term
    (R_i + R_k) f^n grad W, antisymmetric like the others; it acts only where a principal
    stress is tensile, so the run must have tension somewhere (here over 100 MPa)."""
    sim, record = _run_oblique(scheme="hybrid", artificial_stress=True)
    assert record["largest_tension"] > 1.0e8
    _assert_conserved_in_a_real_collision(record)


def test_oblique_collision_conserves_with_adaptive_beta():
    """Adaptive beta (theory.md §5.4) makes beta differ between the two particles of a pair;
    the pair's beta_ik = (beta_i + beta_k)/2 keeps the blend antisymmetric."""
    sim, record = _run_oblique(scheme="hybrid", beta_mode="adaptive")
    assert record["largest_beta"] > sim.settings.beta_min + 0.02   # beta did adapt (0.175 measured)
    _assert_conserved_in_a_real_collision(record)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_predictor_corrector_and_seed_integrators_both_conserve_momentum(integrator):
    """Both integrators advance every particle with one dt, so sum m du = dt sum m a = 0."""
    speed = 10.0
    sim = Simulation(colliding_blocks(speed=speed, scheme="hybrid", integrator=integrator))
    before = sim.diagnostics()
    sim.advance_to(5e-5)
    after = sim.diagnostics()
    momentum_scale = sim.read_state()["mass"].sum() * speed
    assert after["internal_energy"] > 0.0  # the blocks met
    assert np.all(np.abs(np.subtract(after["momentum"], before["momentum"])) < 1e-12 * momentum_scale)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_oblique_collision_conserves_with_gradient_correction(scheme):
    """The kernel-gradient correction (theory.md §2.4) changes L only, not the pairwise
    momentum and energy terms: conservation must hold as without it, in every scheme."""
    sim, record = _run_oblique(scheme=scheme, gradient_correction="on")
    _assert_conserved_in_a_real_collision(record)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_oblique_collision_conserves_with_adaptive_smoothing_length(scheme):
    """With h following the density (theory.md §2.5) the pairs use h_ik = (h_i + h_k)/2 in W
    and grad W, so every pair term stays antisymmetric: momentum to round-off; energy within
    the bound of the others (the neglected grad-h terms are part of what that bound allows)."""
    sim, record = _run_oblique(scheme=scheme, smoothing_length="adaptive")
    h = sim.read_state()["smoothing_length"]
    h0 = sim.model.reference_smoothing_length_np[sim.read_state()["body"]]
    assert np.abs(h / h0 - 1.0).max() > 0.005   # h did change with the density in the impact
    _assert_conserved_in_a_real_collision(record)
