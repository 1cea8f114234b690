"""Frames, with both renderers (splat: Taichi kernels; ggui: offscreen GGUI on Vulkan, lavapipe
without a GPU): a frame of a known scene shows the map's colours where the bodies are, grey for
failed particles, background elsewhere, the colour bar and the caption; a run with <frames>
writes frames/frame_STEP.png and frames/VIEW/... at the scheduled steps, without Vulkan unless a
view asks for GGUI; the field extraction on the device equals the host formulas; the contact
sheet tool. The splat rasteriser's geometry is tested in test_rasterise.py."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_sph.output import fields, frames, render
from taichi_sph.runs import runner
from taichi_sph.scene.description import Body, FrameSpec

from conftest import (MATPLOTLIB_MISSING, TINY_IMPACT, VULKAN_MISSING, box_lattice,
                      elastic_material, importable, needs_tool, scene, vulkan_available)

ROOT = Path(__file__).resolve().parents[1]

needs_vulkan = needs_tool(vulkan_available(), VULKAN_MISSING)
needs_matplotlib = needs_tool(importable("matplotlib"), MATPLOTLIB_MISSING)  # tools/contact_sheet.py
RENDERERS = [pytest.param("splat"), pytest.param("ggui", marks=needs_vulkan)]
renderers = pytest.mark.parametrize("renderer", RENDERERS)
# one GGUI window per process (two crash it at exit): big enough for every view of these tests
# and for test_preview's (400 x 300), whichever renders first
render.reserve(400, 300)
W, H = 360, 240


def _three_blocks():
    """Blocks of 8 mm at x = -15, 0, 15 mm: at rest, at 200 m/s, and (set later) failed."""
    m = elastic_material()
    dx = 1e-3
    bodies = [Body(name, m.name, box_lattice([x, 0, 0], [0.008] * 3, dx), dx,
                   velocity=(0.0, 0.0, v))
              for name, x, v in (("rest", -0.015, 0.0), ("fast", 0.0, -200.0),
                                 ("broken", 0.015, -100.0))]
    return scene(bodies, [m], precision="f32")


def _sim(sc):
    from taichi_sph.solver.simulation import Simulation
    sim = Simulation(sc, arch="cpu")
    state = sim.read_state()
    failed = (state["body"] == 2).astype(np.int32)
    sim.write_state({"failed": failed})
    return sim


def _spec(**changes):
    values = dict(name="side", every=1e-7, field="velocity_magnitude", range=(0.0, 200.0),
                  width=W, height=H, camera=(0.0, -0.09, 0.0), look_at=(0.0, 0.0, 0.0),
                  up=(0.0, 0.0, 1.0), fov=np.radians(40.0))
    values.update(changes)
    return FrameSpec(**values)


def _columns_of_block(x):
    """Image columns of a block centred at x (8 mm wide, front face 86 mm from the camera)."""
    half_width = 0.086 * np.tan(np.radians(20.0)) * W / H  # metres seen at the front face
    centre = W / 2 + x / half_width * (W / 2)
    half = 0.004 / half_width * (W / 2)
    return int(centre - 0.6 * half), int(centre + 0.6 * half)


@renderers
def test_frame_shows_field_colours_where_the_bodies_are(renderer):
    sc = _three_blocks()
    sim = _sim(sc)
    task = frames.FrameTask(_spec(renderer=renderer), sc, "unused", frames.ParticleRenderer(sim))
    image, drawn = task.render(sim)
    assert image.shape == (H, W, 3) and image.dtype == np.uint8
    assert (drawn.low, drawn.high, drawn.automatic) == (0.0, 200.0, False)
    rows = slice(H // 2 - 8, H // 2 + 8)
    box = frames.layout(W, H)

    def block(x):
        c0, c1 = _columns_of_block(x)
        return image[rows, c0:c1].reshape(-1, 3).astype(float)

    def close_to_map(pixels, t):
        """Every pixel is the map's colour at t times a lighting factor in [0.6, 1.1]."""
        colour = frames.map_colours([t], 0.0, 1.0, frames.VIRIDIS)[0] * 255
        k = (pixels @ colour) / (colour @ colour)
        assert np.all((k > 0.6) & (k < 1.1)), k
        assert np.abs(pixels - k[:, None] * colour).max() < 20
    close_to_map(block(-0.015), 0.0)   # at rest: the low end (dark purple)
    close_to_map(block(0.0), 1.0)      # 200 m/s: the high end (yellow)
    grey = block(0.015)                # failed: grey whatever its speed
    assert np.abs(grey - grey.mean(axis=1, keepdims=True)).max() < 3 and 60 < grey.mean() < 140
    # background between and around the blocks (away from caption and colour bar)
    gap = sum(_columns_of_block(-0.0075)) // 2  # between the resting and the fast block
    between = image[rows, gap - 2:gap + 2]
    assert np.all(between == 255)
    assert np.all(image[box["caption"][3] + 5:box["bar"][1] - 30, W - 20:] == 255)
    # colour bar: the map from its low end (left) to its high end (right)
    bx0, by0, bx1, by1 = box["bar"]
    bar = image[(by0 + by1) // 2, bx0:bx1].astype(float)
    expected = frames.map_colours(np.linspace(0, 1, bx1 - bx0), 0, 1, frames.VIRIDIS) * 255
    assert np.abs(bar - expected).max() <= 1.0
    # caption: dark text on a light backdrop
    x0, y0, _, y1 = box["caption"]
    caption = image[y0:y1, x0:x0 + 200]
    assert (caption.max(axis=2) < 80).mean() > 0.03


@renderers
def test_section_cuts_away_the_near_side_and_automatic_range(renderer):
    sc = _three_blocks()
    sim = _sim(sc)
    # keep x >= -4 mm: the resting block at x = -15 mm is cut away, the others stay
    spec = _spec(section=(1.0, 0.0, 0.0), section_point=(-0.004, 0.0, 0.0), range=None,
                 field="velocity_z", renderer=renderer)
    task = frames.FrameTask(spec, sc, "unused", frames.ParticleRenderer(sim))
    image, drawn = task.render(sim)
    rows = slice(H // 2 - 8, H // 2 + 8)
    c0, c1 = _columns_of_block(-0.015)
    assert np.all(image[rows, c0:c1] == 255)
    c0, c1 = _columns_of_block(0.0)
    assert np.any(image[rows, c0:c1] < 250)
    # automatic, symmetric about 0 for a signed field; the failed block is not in the range
    assert drawn.automatic and drawn.low == -drawn.high and abs(drawn.high - 200.0) < 1e-3
    assert frames.ParticleRenderer(sim).prepare("velocity_z", task.view, cull=False).count == 2 * 512


@renderers
def test_particles_inside_the_bodies_are_skipped_without_changing_the_picture(renderer):
    sc = _three_blocks()
    sim = _sim(sc)
    particles = frames.ParticleRenderer(sim)
    view = frames.resolve_view(_spec(camera=(0.03, -0.07, 0.04)), sc)
    culled, drawn = particles.image("velocity_magnitude", view, W, H, (0.0, 200.0), renderer=renderer)
    assert drawn.count < 0.75 * sim.n  # 8^3 blocks: 6^3 inside
    everything, all_drawn = particles.image("velocity_magnitude", view, W, H, (0.0, 200.0),
                                            cull=False, renderer=renderer)
    assert all_drawn.count == sim.n
    assert (np.abs(culled.astype(int) - everything).max(axis=2) > 10).mean() < 1e-3


def test_device_fields_equal_host_formulas():
    sc = _three_blocks()
    sim = _sim(sc)
    rng = np.random.default_rng(3)
    n = sim.n
    sim.write_state({"deviatoric_stress": rng.normal(size=(n, 6)) * 1e8,
                     "pressure": rng.normal(size=n) * 1e9, "internal_energy": rng.random(n) * 1e5,
                     "velocity": rng.normal(size=(n, 3)) * 100, "plastic_strain": rng.random(n)})
    state = sim.read_state()
    renderer = frames.ParticleRenderer(sim)
    view = frames.resolve_view(_spec(), sc)
    for field in fields.FIELDS:
        drawn = renderer.prepare(field, view, (0.0, 1.0), cull=False)
        assert drawn.count == n
        device = renderer.value.to_numpy()  # packed in an arbitrary order: compare as sets
        host = fields.host_scalar(field, state)
        scale = max(np.abs(host).max(), 1e-30)
        assert np.allclose(np.sort(device), np.sort(host), rtol=1e-5, atol=1e-6 * scale), field


def _tiny_run_scene(tmp_path, cut_renderer="splat"):
    text = """<scene name="tiny">
  <solver scheme="hybrid" end_time="0.4 us" precision="f32"/>
""" + TINY_IMPACT + """  <output every="0.2 us">
    <particles every="0.2 us"/>
    <frames every="0.2 us" field="velocity_magnitude" range="0 500 m/s" width="320" height="180"/>
    <frames name="cut" every="0.4 us" field="pressure" width="240" height="180" section="0 1 0"
            renderer="RENDERER"/>
  </output>
</scene>
""".replace("RENDERER", cut_renderer)
    path = tmp_path / "tiny.xml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def tiny_output(tmp_path_factory):
    from taichi_sph.scene.reader import load_scene
    tmp = tmp_path_factory.mktemp("frames_run")
    out = tmp / "out"
    code = runner.run(load_scene(_tiny_run_scene(tmp)), out, quiet=True)
    assert code == 0
    return out


def _run_without_vulkan(scene_path, out, tmp_path):
    """The run in a child process whose Vulkan loader points at no driver."""
    import os
    env = dict(os.environ, VK_ICD_FILENAMES=str(tmp_path / "none.json"),
               VK_DRIVER_FILES=str(tmp_path / "none.json"),
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "taichi_sph", scene_path, "--out", out],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)


def test_splat_frames_need_no_vulkan(tmp_path):
    """The default renderer draws with Taichi kernels: with no Vulkan driver at all the run
    writes every frame."""
    out = tmp_path / "out"
    result = _run_without_vulkan(_tiny_run_scene(tmp_path), out, tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    assert len(list((out / "frames").glob("frame_*.png"))) == 3
    assert len(list((out / "frames" / "cut").glob("frame_*.png"))) == 2


def test_a_run_whose_frames_cannot_be_rendered_exits_2_before_any_work(tmp_path):
    """A view drawn with renderer="ggui" and no Vulkan driver (the loader pointed at none): the
    run says why and stops with exit 2 before t = 0, never a run that ends well with its frames
    missing."""
    out = tmp_path / "out"
    result = _run_without_vulkan(_tiny_run_scene(tmp_path, cut_renderer="ggui"), out, tmp_path)
    assert result.returncode == 2, result.stdout + result.stderr
    assert "needs Vulkan" in result.stderr and "mesa-vulkan-drivers" in result.stderr
    assert "'cut'" in result.stderr and 'renderer="splat"' in result.stderr
    assert "Traceback" not in result.stderr
    assert not (out / "frames").exists() and not list(out.glob("particles/*.h5"))
    summary = out / "summary.json"
    assert not summary.exists() or json.loads(summary.read_text())["exit"] != "done"


@needs_matplotlib
def test_run_writes_frames_at_the_scheduled_steps(tiny_output):
    import h5py
    out = tiny_output
    dumps = {}
    for path in (out / "particles").glob("particles_*.h5"):
        with h5py.File(path) as f:
            dumps[round(float(f.attrs["time"]) * 1e9)] = int(f.attrs["step"])  # ns -> step
    assert sorted(dumps) == [0, 200, 400]
    main = sorted(p.name for p in (out / "frames").glob("frame_*.png"))
    assert main == [f"frame_{dumps[t]:06d}.png" for t in (0, 200, 400)]
    cut = sorted(p.name for p in (out / "frames" / "cut").glob("frame_*.png"))
    assert cut == [f"frame_{dumps[t]:06d}.png" for t in (0, 400)]
    text = render.read_png_text(out / "frames" / main[1])
    assert abs(float(text["time"]) - 0.2e-6) < 1e-15 and int(text["step"]) == dumps[200]
    assert text["field"] == "velocity_magnitude" and text["range_kind"] == "fixed"
    cut_text = render.read_png_text(out / "frames" / "cut" / cut[1])
    assert cut_text["range_kind"] == "automatic"
    # the PNG is a valid 8-bit RGB image of the requested size
    import matplotlib.image
    image = matplotlib.image.imread(out / "frames" / "cut" / cut[1])
    assert image.shape == (180, 240, 3)
    assert json.loads((out / "summary.json").read_text())["exit"] == "done"


def test_resume_drops_frames_after_the_checkpoint(tiny_output, tmp_path):
    import shutil
    from taichi_sph.scene.reader import load_scene
    out = tmp_path / "copy"
    shutil.copytree(tiny_output, out)
    sc = load_scene(out / "scene.xml")
    spec = sc.output.frames[0]
    task = frames.FrameTask.__new__(frames.FrameTask)
    task.spec, task.out_dir = spec, out
    task.resume(0.2e-6)
    times = sorted(float(render.read_png_text(p)["time"]) for p in (out / "frames").glob("*.png"))
    assert len(times) == 2 and times[-1] == pytest.approx(0.2e-6)


@needs_matplotlib
def test_contact_sheet_tool(tiny_output, tmp_path):
    tool = ROOT / "tools" / "contact_sheet.py"
    assert "--columns" in subprocess.run([sys.executable, tool, "--help"], capture_output=True,
                                         text=True, check=True).stdout
    sheet = tmp_path / "sheet.png"
    result = subprocess.run([sys.executable, tool, tiny_output, "--view", "cut", "--columns", "2",
                             "--dest", sheet], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    import matplotlib.image
    image = matplotlib.image.imread(sheet)
    assert image.shape[0] > 100 and image.shape[1] > 200
    # default destination, main view
    result = subprocess.run([sys.executable, tool, tiny_output], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert (tiny_output / "plots" / "contact_sheet.png").is_file()
    # a view without frames is an error with a message
    result = subprocess.run([sys.executable, tool, tiny_output, "--view", "nope"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "nope" in result.stderr


@needs_matplotlib
def test_contact_sheet_picks_the_frames_nearest_to_requested_times(tiny_output):
    """--times: the main view has frames at 0, 0.2 and 0.4 us."""
    sys.path.insert(0, str(ROOT / "tools"))
    import contact_sheet
    _, files = contact_sheet.frame_files(tiny_output, None)
    chosen = contact_sheet.nearest_in_time(files, [0.12e-6, 1.0, 0.0], parser=None)
    times = [float(render.read_png_text(p)["time"]) for p in chosen]
    assert times == pytest.approx([0.2e-6, 0.4e-6, 0.0], abs=1e-15)
    result = subprocess.run([sys.executable, ROOT / "tools" / "contact_sheet.py", tiny_output,
                             "--times", "0.1us", "0.4us", "--dest", tiny_output / "t.png"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and (tiny_output / "t.png").is_file(), result.stderr


def test_colour_helpers():
    assert np.allclose(frames.map_colours([0.0, 1.0], 0, 1, frames.VIRIDIS),
                       frames.VIRIDIS[[0, -1]])
    assert frames.widen(-3.0, 5.0, signed=True) == (-5.0, 5.0)
    assert frames.widen(0.0, 0.0, signed=False) == (0.0, 1.0)
    assert frames.display_unit("pressure", 0.0, 4.6e9) == ("GPa", 1e9)
    assert frames.display_unit("density", 7000.0, 9000.0) == ("kg/m³", 1.0)
    lines = frames.caption_lines("cube", "side", 12e-6, 345, "pressure", -1e9, 1e9, True)
    assert "t = 12.000 µs" in lines[0] and "[GPa]" in lines[1] and "auto" in lines[1]
    assert frames.frame_path("OUT", "frames", 123) == Path("OUT/frames/frame_000123.png")
    assert frames.frame_path("OUT", "side", 7) == Path("OUT/frames/side/frame_000007.png")


@renderers
def test_quarter_model_is_drawn_whole_with_mirrored_velocity(renderer):
    """A block in x > 0 moving +x with a symmetry plane x = 0: its image fills x < 0, moving -x."""
    from taichi_sph.scene.description import Boundary
    from taichi_sph.solver.simulation import Simulation
    m = elastic_material()
    dx = 1e-3
    block = Body("half", m.name, box_lattice([0.004, 0, 0], [0.008] * 3, dx), dx,
                 velocity=(50.0, 0.0, 0.0))
    sc = scene([block], [m], [Boundary("symmetry", (0, 0, 0), (1, 0, 0))], precision="f32")
    sim = Simulation(sc, arch="cpu")
    spec = _spec(field="velocity_x", range=(-50.0, 50.0), renderer=renderer)
    task = frames.FrameTask(spec, sc, "unused", frames.ParticleRenderer(sim))
    image, drawn = task.render(sim)
    assert frames.ParticleRenderer(sim).prepare("velocity_x", task.view, cull=False).count == 2 * sim.n
    rows = slice(H // 2 - 8, H // 2 + 8)
    left = image[rows, _columns_of_block(-0.004)[0]:_columns_of_block(-0.004)[1]].reshape(-1, 3)
    right = image[rows, _columns_of_block(0.004)[0]:_columns_of_block(0.004)[1]].reshape(-1, 3)
    assert np.all(left[:, 2].astype(int) > left[:, 0] + 60)    # -50 m/s: blue end of cool-warm
    assert np.all(right[:, 0].astype(int) > right[:, 2] + 60)  # +50 m/s: red end
    # without the images only the real half is drawn
    assert frames.ParticleRenderer(sim).prepare("velocity_x", task.view, mirror=False,
                                                cull=False).count == sim.n


@renderers
def test_failed_field_colours_failed_particles_like_the_others(renderer):
    """<frames failed="field">: the failed block (100 m/s, range 0-200 m/s) is drawn in the
    map's colour at its speed, not grey; with the default it is grey (the test above)."""
    sc = _three_blocks()
    sim = _sim(sc)
    task = frames.FrameTask(_spec(failed="field", renderer=renderer), sc, "unused", frames.ParticleRenderer(sim))
    image, drawn = task.render(sim)
    rows = slice(H // 2 - 8, H // 2 + 8)
    c0, c1 = _columns_of_block(0.015)
    pixels = image[rows, c0:c1].reshape(-1, 3).astype(float)
    colour = frames.map_colours([0.5], 0.0, 1.0, frames.VIRIDIS)[0] * 255
    k = (pixels @ colour) / (colour @ colour)
    assert np.all((k > 0.6) & (k < 1.1)) and np.abs(pixels - k[:, None] * colour).max() < 20
    # the automatic range counts the failed particles then: with the failed block the fastest
    # (400 m/s) it reaches 400 m/s; grey, the intact blocks' 0-200 m/s
    state = sim.read_state()
    velocity = state["velocity"].copy()
    velocity[state["body"] == 2] = (0.0, 0.0, -400.0)
    sim.write_state({"velocity": velocity})
    field = frames.ParticleRenderer(sim).prepare("velocity_magnitude", task.view, cull=False,
                                                 grey_failed=False)
    grey = frames.ParticleRenderer(sim).prepare("velocity_magnitude", task.view, cull=False)
    assert abs(field.high - 400.0) < 1.0 and abs(grey.high - 200.0) < 1.0


BLOCK_WITH_FRAMES = """<scene name="f">
  <solver end_time="1 us"/>
  <material name="steel" density="7850 kg/m3" bulk_modulus="160 GPa"/>
  <body name="block" material="steel" dx="1 mm"><box center="0 0 0" size="4 4 4 mm"/></body>
  <output every="1 us">
    <frames name="a" field="density"/>
    <frames name="b" field="density" ATTRIBUTE/>
  </output>
</scene>"""


@pytest.mark.parametrize("attribute, default, chosen", [("failed", "grey", "field"),
                                                        ("renderer", "splat", "ggui")])
def test_frames_attribute_reaches_the_spec_and_the_resolved_scene(attribute, default, chosen):
    """The scene reader passes <frames failed> and <frames renderer>, and the resolved scene
    lists each only when it is not the default (a scene of before keeps its resolved text, and
    its checkpoints' hash); a value out of the choices is an input error naming the file's
    line, the element, the attribute and the choices."""
    from taichi_sph.errors import InputError
    from taichi_sph.scene.reader import load_scene_string
    sc = load_scene_string(BLOCK_WITH_FRAMES.replace("ATTRIBUTE", f'{attribute}="{chosen}"'),
                           source_name="f.xml")
    assert [getattr(f, attribute) for f in sc.output.frames] == [default, chosen]
    assert sc.resolved_xml.count(f'{attribute}="{chosen}"') == 1
    assert f'{attribute}="{default}"' not in sc.resolved_xml
    with pytest.raises(InputError) as error:
        load_scene_string(BLOCK_WITH_FRAMES.replace("ATTRIBUTE", f'{attribute}="vulkan"'),
                          source_name="f.xml")
    message = str(error.value)
    assert "f.xml:7" in message and "<frames name=\"b\">" in message and attribute in message
    assert default in message and chosen in message
