"""Wave propagation against analytic solutions of uniaxial strain.

A column moving at -v into a symmetry plane z = 0 (equivalent to the symmetric impact of two
columns at ±v), confined laterally by symmetry planes on all four sides, so that it is in
uniaxial strain everywhere (a slice of an infinite plate impact).
- elastic: the front travels at C_l = sqrt((K + 4μ/3)/ρ) (asserted within 3%);
- elastic-perfectly plastic (von Mises, yield Y): an elastic precursor at the Hugoniot elastic
  limit, particle velocity jump u_HEL = σ_HEL/(ρ C_l) with σ_HEL = (K + 4μ/3) Y / (2μ), running at
  C_l, then the plastic wave at the bulk speed sqrt(K/ρ) (asserted within 10%).
"""
import numpy as np
import pytest

from taichi_sph.scene.description import Body, Boundary
from taichi_sph.solver.simulation import Simulation

from conftest import box_lattice, elastic_material, scene, tool_module

DX = 1.0e-3
K, MU, RHO = 160.0e9, 80.0e9, 7850.0
C_L = np.sqrt((K + 4 * MU / 3) / RHO)
C_BULK = np.sqrt(K / RHO)


def _column(width_cells, length_cells, speed, **material):
    m = elastic_material(density=RHO, bulk=K, shear=MU, **material)
    size = np.array([width_cells, width_cells, length_cells]) * DX
    x = box_lattice(size / 2, size, DX)
    width = width_cells * DX
    planes = [Boundary("symmetry", (0, 0, 0), (1, 0, 0)), Boundary("symmetry", (0, 0, 0), (0, 1, 0)),
              Boundary("symmetry", (width, 0, 0), (-1, 0, 0)),
              Boundary("symmetry", (0, width, 0), (0, -1, 0)),
              Boundary("symmetry", (0, 0, 0), (0, 0, 1))]
    return scene([Body("column", m.name, x, DX, velocity=(0, 0, -speed))], [m], planes,
                 scheme="hybrid")


def _axis(state):
    """Particles of the column's centre line, ordered by height."""
    x = state["position"]
    line = np.flatnonzero((x[:, 0] < DX) & (x[:, 1] < DX))
    return line[np.argsort(x[line, 2])]


def _crossing_time(times, values, level):
    """First time the series rises through `level` (linear interpolation)."""
    values = np.asarray(values)
    above = np.flatnonzero(values >= level)
    j = above[0]
    return times[j - 1] + (level - values[j - 1]) / (values[j] - values[j - 1]) * (times[j] - times[j - 1])


def test_elastic_wave_travels_at_the_longitudinal_speed():
    speed = 1.0
    sim = Simulation(_column(4, 50, speed))
    line = _axis(sim.read_state())
    heights = sim.read_state()["position"][line, 2]
    stations = [line[np.argmin(np.abs(heights - z))] for z in (12.5 * DX, 37.5 * DX)]
    times, histories = [0.0], [[-speed, -speed]]
    while sim.time < 45 * DX / C_L:
        sim.step()
        u = sim.read_state()["velocity"][stations, 2]
        times.append(sim.time)
        histories.append(list(u))
    histories = np.array(histories)
    arrivals = [_crossing_time(times, histories[:, s], -speed / 2) for s in range(2)]
    measured = 25 * DX / (arrivals[1] - arrivals[0])
    assert abs(measured / C_L - 1.0) < 0.03, (measured, C_L)


def _first_crossing_height(z, u, level):
    """Height where u first falls through `level` going up the column (linear interpolation)."""
    j = np.flatnonzero(u <= level)[0]
    return z[j - 1] + (level - u[j - 1]) / (u[j] - u[j - 1]) * (z[j] - z[j - 1])


def test_elastic_plastic_impact_has_precursor_and_plastic_wave():
    yield_stress = 1.0e9
    sigma_hel = (K + 4 * MU / 3) * yield_stress / (2 * MU)
    u_hel = sigma_hel / (RHO * C_L)
    speed = 150.0
    sim = Simulation(_column(4, 100, speed, strength="von-mises", yield_stress=yield_stress))
    line = _axis(sim.read_state())
    plateaus, plastic_fronts, times = [], [], (10.0e-6, 15.0e-6)
    for t in times:
        sim.advance_to(t)
        state = sim.read_state()
        z, u = state["position"][line, 2], state["velocity"][line, 2]
        lo, hi = C_BULK * t, C_L * t  # plastic and elastic fronts
        between = (z > lo + 0.3 * (hi - lo)) & (z < hi - 0.3 * (hi - lo))
        plateaus.append(np.median(u[between]) + speed)
        # halfway up the plastic jump, from -v + u_HEL (precursor) to 0 (at rest behind it)
        plastic_fronts.append(_first_crossing_height(z, u, -speed + 0.5 * (u_hel + speed)))
    for plateau in plateaus:
        assert abs(plateau / u_hel - 1.0) < 0.10, (plateau, u_hel)
    plastic_speed = (plastic_fronts[1] - plastic_fronts[0]) / (times[1] - times[0])
    assert abs(plastic_speed / C_BULK - 1.0) < 0.10, (plastic_speed, C_BULK)


def test_internal_energy_behind_the_plastic_wave_converges_to_the_rankine_hugoniot_value():
    """The flyer-plate impact of validation/elastic_plastic_wave (steel columns at 300 m/s,
    linear EOS, von Mises) with tools/studies/face_heating.py: behind the plastic wave the internal
    energy is the Lagrangian jump conditions' e_final = e_HEL + (σ_HEL + σ_final)(F_HEL −
    F_final)/(2ρ₀) (analytic, Meyers 1994 ch. 4; 12.17 kJ/kg), and the plastic strain radial
    return's 2/3 |ln F_final − ln F_HEL|. The plateau's energy error must fall with the spacing
    (the smeared fronts and the face's start-up heating both shrink with dx) and be within 5 % at
    1 mm; the plastic strain within 2 % (it depends only on the final stretch)."""
    face_heating = tool_module("face_heating")
    from validation.elastic_plastic_wave import case
    reference = case.load_reference()
    exact = face_heating.exact_state(reference)
    assert exact["e_final"] == pytest.approx(12167.0, rel=1e-3)      # the number by hand
    errors = []
    for dx in (1.0e-3, 0.5e-3):
        row = face_heating.run_level(dx, "hybrid", 8.0e-6, 9.0e-3, reference)
        errors.append(row["e_plateau"] / exact["e_final"] - 1.0)
        assert row["plastic_strain_plateau"] == pytest.approx(exact["plastic_strain"], rel=0.02)
        assert row["face_excess"] > 0.0          # the face layers are hotter than the plateau
    assert abs(errors[0]) < 0.05 and abs(errors[1]) < abs(errors[0]), errors
