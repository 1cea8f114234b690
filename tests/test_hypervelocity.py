"""The hypervelocity scene (scenes/hypervelocity.xml: an aluminium sphere on a thin aluminium
plate at 6.7 km/s, Tillotson EOS) at its coarse resolution: it runs through the impact without
numerical failure, reaches the Tillotson expanded/vapour branch, and conserves what the
equations conserve (total energy within 1 %; z-momentum, which the symmetry planes x = 0 and
y = 0 do not touch, to f32 round-off)."""
from pathlib import Path

import numpy as np

from taichi_sph.scene.reader import load_scene
from taichi_sph.solver.simulation import Simulation

SCENE = Path(__file__).resolve().parent.parent / "scenes" / "hypervelocity.xml"


def test_hypervelocity_scene_runs_through_the_impact():
    scene = load_scene(SCENE, dx=0.55e-3)
    assert all(m.eos == "tillotson" for m in scene.materials.values())
    sim = Simulation(scene)
    before = sim.diagnostics()
    sim.advance_to(3e-6)  # the sphere has crossed the plate's thickness (2.2 mm in 0.5 us)
    after = sim.diagnostics()
    state = sim.read_state()
    assert all(np.isfinite(state[k]).all() for k in ("position", "velocity", "density", "pressure"))
    assert abs(after["energy"] - before["energy"]) < 0.01 * before["energy"]
    assert abs(after["momentum"][2] - before["momentum"][2]) < 1e-5 * abs(before["momentum"][2])
    # some material is expanded and hotter than aluminium's incipient vaporisation (3 MJ/kg)
    rho0 = np.array([scene.materials[sim.model.material_names[m]].density for m in state["material"]])
    assert np.any((state["density"] < rho0) & (state["internal_energy"] > 3.0e6))
    sphere = state["body"] == sim.model.body_names.index("sphere")
    assert state["position"][sphere, 2].min() < -2.2e-3  # sphere material is below the plate
