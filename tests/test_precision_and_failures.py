"""Every scheme runs on the CPU in f32 and f64 and agrees between the two; a run that goes wrong
stops with NumericalFailure naming the step, time, particle, body and quantity."""
import gc

import numpy as np
import pytest

from taichi_sph.errors import EXIT_NUMERICAL_FAILURE, NumericalFailure
from taichi_sph.solver.simulation import Simulation

from conftest import colliding_blocks

SCHEMES = ["classic", "riemann", "viscosity", "hybrid"]


@pytest.mark.parametrize("scheme", SCHEMES)
def test_f32_and_f64_agree(scheme):
    results = {}
    for precision in ("f64", "f32"):
        sim = Simulation(colliding_blocks(scheme=scheme, precision=precision, fixed_dt=2e-6))
        sim.advance_to(6e-5)
        state = sim.read_state()
        assert state["velocity"].dtype == (np.float32 if precision == "f32" else np.float64)
        results[precision] = state["velocity"]
    scale = np.abs(results["f64"]).max()
    assert np.abs(results["f32"] - results["f64"]).max() < 1e-3 * scale


def test_nan_stops_the_run_with_where_and_what():
    sim = Simulation(colliding_blocks(scheme="hybrid"))
    sim.step()
    energy = sim.read_state()["internal_energy"]
    energy[17] = np.nan
    sim.write_state({"internal_energy": energy})
    with pytest.raises(NumericalFailure) as failure:
        sim.step()
    message = str(failure.value)
    assert "step 2" in message and "particle 17 " in message and "body 'lower'" in message
    assert failure.value.exit_code == EXIT_NUMERICAL_FAILURE
    assert "not finite" in message


def test_time_step_collapse_is_reported():
    scene = colliding_blocks(scheme="classic", speed=50.0)
    scene.solver.dt_collapse_ratio = 0.999  # any shrinking of the step counts as a collapse
    sim = Simulation(scene)
    with pytest.raises(NumericalFailure, match="time step collapsed"):
        sim.advance_to(2e-4)


def test_switching_precision_repeatedly_keeps_arrays_valid():
    """Taichi 1.7.4 frees ndarrays of a torn-down program through the new one (see
    runtime._detach_live_ndarrays); without the guard this fails within a few switches."""
    previous = None
    for precision in ("f64", "f32") * 4:
        sim = Simulation(colliding_blocks(scheme="classic", precision=precision, fixed_dt=2e-6))
        del previous  # the old program's arrays die after the new program exists
        gc.collect()
        sim.advance_to(4e-6)
        assert np.isfinite(sim.read_state()["velocity"]).all()
        previous = sim


def test_debris_density_floor_applies_to_failed_particles_only():
    """theory.md §4.5: a failed particle's density is kept >= debris_density_ratio x rho0 (so an
    isolated fragment cannot drive the CFL step to zero); intact particles are left alone."""
    sim = Simulation(colliding_blocks(scheme="hybrid", debris_density_ratio=0.05))
    state = sim.read_state()
    n = sim.n
    failed = np.zeros(n, dtype=np.int32)
    failed[: n // 2] = 1
    density = np.full(n, 1.0)  # far below 0.05 x 1000 kg/m3
    sim.write_state({"failed": failed, "density": density})
    sim.refresh()
    after = sim.read_state()
    assert np.all(after["density"][failed == 1] == 50.0)
    assert np.all(after["density"][failed == 0] == 1.0)
    assert after["mass"].sum() == state["mass"].sum()
