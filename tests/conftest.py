"""Shared helpers: particle lattices and small scenes built from Python (no XML)."""
import numpy as np
import pytest

from taichi_sph.scene.description import Body, Boundary, Material, SceneDescription, SolverSettings


# a 4 mm steel fragment at 500 m/s on an 8 mm plate (1 mm lattice, 320 particles): the body of
# the small XML scenes of the CLI and output tests
TINY_IMPACT = """  <material name="steel" density="7850 kg/m3" eos="murnaghan" bulk_modulus="160 GPa"
            murnaghan_n="4" shear_modulus="80 GPa" strength="von-mises" yield_stress="1 GPa"/>
  <body name="plate" material="steel" dx="1 mm" role="target">
    <box center="0 0 -2 mm" size="8 8 4 mm"/>
  </body>
  <body name="fragment" material="steel" dx="1 mm" velocity="0 0 -500 m/s" role="projectile">
    <box center="0 0 2.01 mm" size="4 4 4 mm"/>
  </body>
"""


def tool_module(name):
    """The module tools/NAME.py or tools/studies/NAME.py (tools/ is not a package), loaded once
    per call."""
    import importlib.util
    from pathlib import Path
    tools = Path(__file__).resolve().parents[1] / "tools"
    path = tools / f"{name}.py"
    if not path.exists():
        path = tools / "studies" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def box_lattice(center, size, dx):
    """Cubic lattice filling a box: points at centre + (i + 1/2 - n/2) dx."""
    counts = np.maximum(np.round(np.asarray(size, dtype=float) / dx).astype(int), 1)
    axes = [(np.arange(k) + 0.5 - k / 2.0) * dx for k in counts]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid + np.asarray(center, dtype=float)


def elastic_material(name="elastic", density=1000.0, bulk=1.0e9, shear=5.0e8, **extra):
    return Material(name=name, density=density, bulk_modulus=bulk, shear_modulus=shear, **extra)


def scene(bodies, materials, boundaries=(), **solver):
    solver.setdefault("precision", "f64")
    return SceneDescription(name="test", solver=SolverSettings(**solver),
                            materials={m.name: m for m in materials}, bodies=list(bodies),
                            boundaries=list(boundaries))


def colliding_blocks(dx=0.01, speed=10.0, **solver):
    """Two elastic blocks 8 x 8 x 6 dx approaching head-on along z."""
    m = elastic_material()
    size = np.array([8, 8, 6]) * dx
    a = Body("lower", m.name, box_lattice([0, 0, -3.5 * dx], size, dx), dx, velocity=(0, 0, speed))
    b = Body("upper", m.name, box_lattice([0, 0, 3.5 * dx], size, dx), dx, velocity=(0, 0, -speed))
    return scene([a, b], [m], **solver)


@pytest.fixture
def make_scene():
    return scene


# ----------------------------------------------------------------------- tools a test needs
# A test that needs a system tool (a Vulkan driver, Xvfb, xdotool, MPI, matplotlib) is skipped
# where the tool is missing, except in CI (environment variable CI set), where it fails: .ci/run
# installs every one of them, so a missing tool there is a broken set-up, not a skip to ignore.
import functools  # noqa: E402
import importlib  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402


def tool_missing(reason):
    """Stop the running test because a tool is missing: a skip, or in CI a failure. `reason`
    names the tool and the package that provides it (apt-get or pip)."""
    if os.environ.get("CI"):
        pytest.fail(f"{reason}; CI is set, and .ci/run should have installed it", pytrace=False)
    pytest.skip(reason)


def needs_tool(available, reason):
    """Mark for a test that needs a tool: where `available` is false, the test is skipped (a
    skipif mark), or in CI fails before its fixtures are set up (pytest_runtest_setup below)."""
    if not os.environ.get("CI"):
        return pytest.mark.skipif(not available, reason=reason)
    return pytest.mark.needs_tool(available=bool(available), reason=reason)


def importable(module) -> bool:
    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


VULKAN_MISSING = "no Vulkan driver (apt-get install mesa-vulkan-drivers)"
MATPLOTLIB_MISSING = "matplotlib is not installed (pip install -e '.[tools]')"


@functools.lru_cache(maxsize=None)
def vulkan_available() -> bool:
    """Whether a child process can make an offscreen GGUI window (once per test session)."""
    probe = "import taichi as ti; ti.init(arch=ti.cpu); ti.ui.Window('p', (8, 8), show_window=False)"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True).returncode == 0


def pytest_configure(config):
    config.addinivalue_line("markers", "needs_tool(available, reason): skipped when the tool is "
                            "missing, failed when it is missing in CI (conftest.needs_tool)")


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    for mark in item.iter_markers("needs_tool"):
        if not mark.kwargs["available"]:
            tool_missing(mark.kwargs["reason"])


def oblique_unequal_collision(**solver):
    """An asymmetric impact with no symmetry that could hide a non-antisymmetric pair term.

    A heavy elastic projectile (8000 kg/m3, K = 16 GPa, mu = 8 GPa; dx = 6 mm, 6 x 7 x 5 = 210
    particles) strikes a lighter von Mises target (2500 kg/m3, K = 5 GPa, mu = 2.5 GPa,
    Y = 100 MPa; dx = 10 mm, 10 x 8 x 4 = 320 particles) off-centre, obliquely: neither velocity
    lies along a lattice axis and the total momentum is nonzero in every component. The two
    lattices touch at z = 0 (nearest layers (dx_p + dx_t)/2 apart); the acoustic impedances
    (1.1e7 and 3.5e6 Pa s/m), particle masses (1.7 and 2.5 g), smoothing lengths and densities
    of the two bodies all differ."""
    heavy = elastic_material("heavy", density=8000.0, bulk=1.6e10, shear=8.0e9)
    soft = elastic_material("soft", density=2500.0, bulk=5.0e9, shear=2.5e9,
                            strength="von-mises", yield_stress=1.0e8)
    dx_target, dx_projectile = 0.010, 0.006
    target = Body("target", soft.name, box_lattice([0.003, -0.002, -0.020], [0.10, 0.08, 0.04],
                                                   dx_target), dx_target, velocity=(-5.0, 3.0, 10.0))
    projectile = Body("projectile", heavy.name,
                      box_lattice([0.017, 0.011, 0.015], [0.036, 0.042, 0.030], dx_projectile),
                      dx_projectile, velocity=(30.0, -20.0, -100.0))
    return scene([target, projectile], [heavy, soft], **solver)
