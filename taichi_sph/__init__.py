"""taichi_sph: SPH simulation of high-velocity impact on solids, on Taichi.

The pipeline is the layout, each level importing only from those before it: `scene/` (the scene
file and the host-side description built from it), `solver/` (the Taichi state, the SPH schemes
and the time loop), `output/` (files, checkpoints, slices, frames), `runs/` (one run: its
outputs on schedule, its control and its perforation analysis; beside it `parallel/`, a run
decomposed over MPI, and `bench/`, the benchmark), `jobs/` (campaigns of runs: sweeps, the
ballistic limit), and on top the front ends `cli` (the command line) and `gui` (the live
window); `errors` is shared by all (tests/test_architecture.py checks the order). The Python
API is importable from here:

    from taichi_sph import load_scene, Simulation
    sim = Simulation(load_scene("scenes/cube.xml"), arch="cpu")
    sim.advance_to(1e-6)
    state = sim.read_state()

Importing the package does not initialise Taichi; `Simulation` (or `solver.runtime.init`) does.
"""
__version__ = "0.1.0"

# public name -> the module that defines it (imported on first use: `import taichi_sph` stays
# cheap and Taichi-free)
_API = {
    "Simulation": "taichi_sph.solver.simulation",
    "load_scene": "taichi_sph.scene.reader",
    "load_scene_string": "taichi_sph.scene.reader",
    "SceneDescription": "taichi_sph.scene.description",
    "SolverSettings": "taichi_sph.scene.description",
    "Body": "taichi_sph.scene.description",
    "Material": "taichi_sph.scene.description",
    "Boundary": "taichi_sph.scene.description",
    "InputError": "taichi_sph.errors",
    "NumericalFailure": "taichi_sph.errors",
    "run": "taichi_sph.runs.runner",
    "resume": "taichi_sph.runs.runner",
}
__all__ = sorted(_API)


def __getattr__(name):
    if name in _API:
        import importlib
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'taichi_sph' has no attribute '{name}'")
