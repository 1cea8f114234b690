"""The scene file format (taichi_sph/scene/reader.py and friends, docs/scene-format.md).

Proves: the four seed scenes load with the parameters of theory.md §9.3 (masses, plate
thicknesses, speeds, quarter models, output with an axis slice, a section view and particle
dumps); every class of bad input gives its message with the right file and line number, and
all of them are reported together; overlapping bodies give a warning, not an error; overrides
("NAME.ATTRIBUTE=VALUE"), dx and out_dir are applied, and an override naming nothing is an
error; presets expand under both models and attributes override them; symmetry planes keep
the side their normal points to; resolved_xml reads back to the same description; every
element and attribute of the schema is documented.
"""
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from taichi_sph.errors import InputError
from taichi_sph.scene.reader import load_scene, load_scene_string
from taichi_sph.scene.schema import ELEMENTS
from taichi_sph.solver import model
from taichi_sph.solver.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"


def line_of(text: str, marker: str) -> int:
    return next(i + 1 for i, line in enumerate(text.splitlines()) if marker in line)


def errors_of(text: str, **options) -> list:
    with pytest.raises(InputError) as caught:
        load_scene_string(text, "t.xml", **options)
    return caught.value.messages


def assert_error(text: str, marker: str, *fragments, **options):
    """Some message is on the line holding `marker` and contains every fragment."""
    messages = errors_of(text, **options)
    prefix = f"t.xml:{line_of(text, marker)}:"
    assert any(m.startswith(prefix) and all(f in m for f in fragments) for m in messages), \
        "\n".join(messages)
    return messages


def scene_with(body: str = '<box center="0 0 0" size="10 10 10 mm"/>', extra: str = "",
               material: str = '<material name="steel" preset="steel20"/>') -> str:
    return f"""<scene name="t">
  <solver end_time="10 us"/>
  {material}
  <body name="b" material="steel" dx="1 mm">
    {body}
  </body>
  {extra}
</scene>
"""


# ---------------------------------------------------------------- the four seed scenes

def test_cube_scene():
    scene = load_scene(SCENES / "cube.xml")
    plate, fragment = scene.bodies
    dx = fragment.dx
    assert dx <= 6.2e-3 / 16
    assert fragment.velocity == (0.0, 0.0, -1150.0) and fragment.role == "projectile"
    # quarter model: 4 x particles x dx^3 x rho0 is the fragment's mass, 1.5 g
    mass = 4 * len(fragment.positions) * dx ** 3 * scene.materials["steel20"].density
    assert mass == pytest.approx(1.5e-3, rel=0.01)
    assert len(fragment.positions) == 8 * 8 * 16 and len(plate.positions) == 56 * 56 * 17
    assert plate.positions[:, 0].min() > 0 and plate.positions[:, 1].min() > 0
    assert scene.solver.end_time == pytest.approx(101e-6) and scene.warnings == []


def test_tile_scene():
    scene = load_scene(SCENES / "tile.xml")
    plate, fragment = scene.bodies
    # quarter model: the outermost layer is half a spacing inside the tile's face
    assert 2 * fragment.positions[:, :2].max(axis=0) + fragment.dx == pytest.approx([8.4e-3] * 2)
    assert np.ptp(fragment.positions[:, 2]) + fragment.dx == pytest.approx(2.7e-3)
    mass = 4 * len(fragment.positions) * fragment.dx ** 3 * 7850.0
    assert mass == pytest.approx(1.5e-3, rel=0.01)
    assert fragment.velocity[2] == -1200.0
    assert np.ptp(plate.positions[:, 2]) + plate.dx == pytest.approx(6.2e-3, rel=0.02)


def test_sphere_scene():
    scene = load_scene(SCENES / "sphere.xml")
    plate, fragment = scene.bodies
    mass = 4 * len(fragment.positions) * fragment.dx ** 3 * 7850.0
    assert mass == pytest.approx(1.5e-3, rel=0.01)
    assert np.ptp(plate.positions[:, 2]) + plate.dx == pytest.approx(6.0e-3)
    assert fragment.velocity[2] == -925.0 and scene.solver.end_time == pytest.approx(102e-6)


def test_satellite_scene_fits_one_gpu():
    scene = load_scene(SCENES / "satellite.xml")
    outer, inner, ball = scene.bodies
    assert scene.particle_count() <= 3_000_000
    assert scene.materials["iron"].density == pytest.approx(7890.0)
    r_outer, r_inner = (np.linalg.norm(b.positions, axis=1) for b in (outer, inner))
    assert 2.1 <= r_outer.min() and r_outer.max() < 2.5
    assert 1.5 <= r_inner.min() and r_inner.max() < 1.7
    assert ball.velocity == (0.0, 0.0, -2000.0)
    assert scene.solver.end_time == pytest.approx(1.6e-3)


@pytest.mark.parametrize("name", ["cube", "tile", "sphere", "satellite"])
def test_every_scene_has_the_required_output(name):
    scene = load_scene(SCENES / f"{name}.xml", generate=False)
    output = scene.output
    assert output.particles is not None
    assert any(f.section is not None for f in output.frames)
    axis = [s for s in output.slices if s.type == "line"][0]
    start, end = np.array(axis.points)
    assert np.allclose(start[:2], 0) and np.allclose(end[:2], 0)     # along the impact axis
    assert [b.type for b in scene.boundaries] == ["symmetry", "symmetry"]


# ---------------------------------------------------------------- errors, with their lines

def test_malformed_xml_gives_its_line():
    text = '<scene name="t">\n  <body name="b">\n  </bodyy>\n</scene>\n'
    [message] = errors_of(text)
    assert message.startswith("t.xml:3: malformed XML")


def test_unknown_element_suggests_the_closest():
    text = scene_with('<bxo center="0 0 0" size="1 1 1 mm"/>')
    assert_error(text, "<bxo", "unknown element", "did you mean 'box'")


def test_unknown_attribute_is_not_ignored():
    text = scene_with('<box center="0 0 0" sise="10 10 10 mm"/>')
    messages = assert_error(text, "sise", "unknown attribute 'sise'", "did you mean 'size'")
    assert any("missing required attribute 'size'" in m for m in messages)


def test_missing_required_attribute():
    assert_error(scene_with('<sphere center="0 0 0"/>'), "<sphere",
                 "element <body name=\"b\">: missing required attribute 'radius' (in <sphere>)")


def test_bad_number():
    assert_error(scene_with('<sphere center="0 0 0" radius="five mm"/>'), "<sphere",
                 "attribute 'radius'", "'five' is not a number")


def test_unknown_unit():
    assert_error(scene_with('<sphere center="0 0 0" radius="5 inch"/>'), "<sphere",
                 "attribute 'radius'", "unknown unit 'inch'")


def test_unit_of_the_wrong_dimension():
    text = scene_with('<spherical_shell center="0 0 0" outer_radius="5 mm" thickness="6.2 kg"/>')
    assert_error(text, "<spherical_shell", "element <body name=\"b\">: attribute 'thickness': "
                 "expected a length, got '6.2 kg'", "(in <spherical_shell>)")


def test_unknown_preset():
    text = scene_with(material='<material name="steel" preset="steel21"/>')
    assert_error(text, "steel21", "unknown value 'steel21'", "did you mean 'steel20'")


def test_body_referring_to_a_missing_material():
    text = scene_with(material='<material name="steal" preset="steel20"/>')
    assert_error(text, '<body name="b"', "attribute 'material'", "unknown material 'steel'")


def test_incomplete_material_definition():
    text = scene_with(material='<material name="steel" density="7850 kg/m3" '
                               'strength="von-mises" shear_modulus="80 GPa"/>')
    messages = assert_error(text, '<material', "missing required attribute 'bulk_modulus'")
    assert any("missing required attribute 'yield_stress'" in m for m in messages)


def test_non_positive_size():
    assert_error(scene_with('<box center="0 0 0" size="10 -10 10 mm"/>'), "<box",
                 "attribute 'size'", "positive")
    assert_error(scene_with('<sphere center="0 0 0" radius="0 mm"/>'), "<sphere",
                 "attribute 'radius'", "must be positive")


def test_shell_thicker_than_its_radius():
    text = scene_with('<spherical_shell center="0 0 0" outer_radius="5 mm" thickness="6 mm"/>')
    assert_error(text, "<spherical_shell", "thicker than its radius")


def test_partitions_that_do_not_fit():
    text = scene_with('<hollow_box center="0 0 0" size="10 10 10 mm" wall_thickness="1 mm" '
                      'partitions="0 0 4" partition_thickness="2 mm"/>')
    assert_error(text, "<hollow_box", "attribute 'partitions'", "do not fit", "along z")
    text = scene_with('<capsule_shell center="0 0 0" radius="5 mm" length="10 mm" '
                      'thickness="1 mm" partitions="5" partition_thickness="2 mm"/>')
    assert_error(text, "<capsule_shell", "attribute 'partitions'", "do not fit")


def test_body_without_particles_at_its_dx():
    text = scene_with('<box center="0 0 0" size="10 10 0.4 mm"/>')
    assert_error(text, '<body name="b"', "no particle at dx")


def test_duplicate_names():
    text = scene_with(extra='<material name="steel" preset="steel4340"/>\n'
                            '  <body name="b" material="steel" dx="1 mm">'
                            '<sphere center="0 0 20 mm" radius="3 mm"/></body>')
    messages = assert_error(text, 'preset="steel4340"', "duplicate material name 'steel'")
    line = len(text.splitlines()) - 1
    assert any(m.startswith(f"t.xml:{line}:") and "duplicate body name 'b'" in m
               for m in messages)


def test_symmetry_planes_must_be_perpendicular_and_normals_nonzero():
    text = scene_with(extra='<boundary type="symmetry" point="0 0 0" normal="1 0 0"/>\n'
                            '  <boundary type="symmetry" point="0 0 0" normal="1 1 0"/>\n'
                            '  <boundary type="wall" point="0 0 0" normal="0 0 0"/>')
    assert_error(text, 'normal="1 1 0"', "neither perpendicular nor parallel", "attribute 'normal'")
    assert_error(text, 'normal="0 0 0"', "zero vector")


def _planes(*pairs):
    return "\n  ".join(f'<boundary type="symmetry" point="{p}" normal="{n}"/>' for p, n in pairs)


def test_parallel_symmetry_planes_must_face_each_other_at_least_2h_apart():
    # 1 mm lattice, h = 1.3 mm: 2h = 2.6 mm
    too_close = scene_with(extra=_planes(("0 0 0", "1 0 0"), ("2 0 0 mm", "-1 0 0")))
    assert_error(too_close, 'point="2 0 0 mm"', "attribute 'point'", "2 mm from the one on line",
                 "less than 2h = 2.6 mm")
    away = scene_with(extra=_planes(("0 0 0", "1 0 0"), ("-3 0 0 mm", "-1 0 0")))
    assert_error(away, 'point="-3 0 0 mm"', "faces away")
    same = scene_with(extra=_planes(("0 0 0", "1 0 0"), ("3 0 0 mm", "1 0 0")))
    assert_error(same, 'point="3 0 0 mm"', "attribute 'normal'", "same normal")


def test_a_laterally_confined_column_is_a_scene_and_stays_in_uniaxial_strain():
    """Four lateral symmetry planes, two facing pairs 3 mm apart (> 2h): the column keeps the
    3 x 3 particles between them, and its particles, mirrored on every side, see a lattice
    infinite across the impact axis, so no lateral velocity arises (to round-off)."""
    text = scene_with(body='<box center="0 0 0" size="10 10 10 mm"/>', extra=_planes(
        ("0 0 0", "1 0 0"), ("3 0 0 mm", "-1 0 0"), ("0 0 0", "0 1 0"), ("0 3 0 mm", "0 -1 0")))
    text = text.replace('dx="1 mm">', 'dx="1 mm" velocity="0 0 -300 m/s">', 1)
    text = text.replace("</scene>", '  <boundary type="wall" point="0 0 -5 mm" normal="0 0 1"/>\n</scene>')
    scene = load_scene_string(text, "t.xml")
    assert scene.particle_count() == 3 * 3 * 10
    sim = Simulation(scene)
    sim.advance_to(2e-6)
    velocity = sim.read_state()["velocity"]
    assert np.abs(velocity[:, 2] + 300.0).max() > 100.0     # the wall has stopped the foot
    assert np.abs(velocity[:, :2]).max() < 1e-6 * 300.0


def test_empty_scene():
    [message] = errors_of('<scene name="t">\n  <solver end_time="1 us"/>\n</scene>\n')
    assert message.startswith("t.xml:1:") and "no <body>" in message


def test_all_errors_are_collected_in_file_order():
    text = """<scene name="t">
  <solver scheme="hybird" end_time="60 mm"/>
  <material name="steel" preset="steel20" yield_stres="1 GPa"/>
  <body name="b" material="steel" dx="1 kg">
    <box center="0 0" size="1 1 1 mm"/>
    <sphere center="0 0 0" radius="-1 mm"/>
  </body>
  <output><slice name="s" type="line" points="0 0 0" resolution="10" fields="densty"/></output>
</scene>
"""
    messages = errors_of(text)
    assert [int(m.split(":")[1]) for m in messages] == [2, 2, 3, 4, 5, 6, 8, 8]


def test_overlapping_bodies_are_a_warning():
    text = scene_with(extra='<body name="c" material="steel" dx="1 mm">'
                            '<sphere center="4 4 4 mm" radius="3 mm"/></body>')
    scene = load_scene_string(text, "t.xml")
    assert len(scene.warnings) == 1
    assert "overlap" in scene.warnings[0] and "'b'" in scene.warnings[0]


# ---------------------------------------------------------------- overrides, dx, out_dir

def test_overrides_dx_and_out_dir_are_applied():
    scene = load_scene(SCENES / "cube.xml", overrides=[
        "fragment.velocity=0 0 -900 m/s", "solver.scheme=riemann", "steel20.yield_stress=0.3 GPa",
        "axis.resolution=800", "fragment.box.size=4 4 4 mm", "output.every=5 us"],
        dx=0.5e-3, out_dir="/tmp/elsewhere")
    plate, fragment = scene.bodies
    assert fragment.velocity == (0.0, 0.0, -900.0) and scene.solver.scheme == "riemann"
    assert scene.materials["steel20"].yield_stress == 3e8
    assert scene.output.slices[0].resolution == (800,) and scene.output.every == 5e-6
    assert plate.dx == fragment.dx == 0.5e-3 and scene.output.dir == "/tmp/elsewhere"
    assert len(fragment.positions) == 4 * 4 * 8       # 8 layers of 0.5 mm across 4 mm
    assert 'dx="0.0005 m"' in scene.resolved_xml


def test_an_override_creates_a_missing_solver_element():
    scene = load_scene_string(scene_with().replace('<solver end_time="10 us"/>', ""),
                              overrides=["solver.cfl=0.2"])
    assert scene.solver.cfl == 0.2


@pytest.mark.parametrize("override, fragment", [
    ("solver.cfll=0.2", "did you mean 'cfl'"),
    ("nobody.velocity=0 0 1", "no element named 'nobody'"),
    ("b.speed=3", "has no attribute 'speed'"),
    ("b.velocity", "expected NAME.ATTRIBUTE=VALUE"),
])
def test_an_override_naming_nothing_is_an_error(override, fragment):
    messages = errors_of(scene_with(), overrides=[override])
    assert any(m.startswith(f"override '{override}'") and fragment in m for m in messages)


def test_a_bad_override_value_names_the_override():
    messages = errors_of(scene_with(), overrides=["b.dx=1 kg"])
    assert any("set by override 'b.dx=1 kg'" in m and m.startswith("t.xml:4:")
               for m in messages)


# ---------------------------------------------------------------- materials and symmetry

def test_preset_models_and_attribute_overrides():
    text = scene_with(material='<material name="steel" preset="steel20" model="johnson-cook"/>'
                               '\n  <material name="soft" preset="steel20" '
                               'yield_stress="100 MPa"/>')
    scene = load_scene_string(text, generate=False)
    jc, seed = scene.materials["steel"], scene.materials["soft"]
    assert (jc.eos, jc.strength) == ("mie-gruneisen", "johnson-cook")
    assert (jc.gruneisen_c0, jc.gruneisen_s1, jc.gruneisen_gamma0) == (3800.0, 1.58, 1.7)
    assert (jc.jc_a, jc.jc_b, jc.jc_n, jc.jc_c, jc.jc_m) == (250e6, 635e6, 0.32, 0.06, 1.0)
    assert jc.failure_strain == 0.8 and jc.melt_temperature == 1811.0
    assert (seed.eos, seed.strength, seed.yield_stress) == ("murnaghan", "von-mises", 100e6)


def test_the_temperature_model_and_the_taylor_quinney_coefficient():
    """<solver temperature> is plastic-work (theory.md §3.6) or internal-energy and
    defaults to plastic-work; taylor_quinney (chi) is a number in 0..1, 0.9 by default and in
    every preset; both are in the resolved scene. Bad values give file:line: element:
    attribute errors, all of them together."""
    scene = load_scene_string(scene_with(), generate=False)
    assert scene.solver.temperature == "plastic-work"
    assert scene.materials["steel"].taylor_quinney == 0.9
    assert 'temperature="plastic-work"' in scene.resolved_xml
    assert 'taylor_quinney="0.9"' in scene.resolved_xml
    text = scene_with(material='<material name="steel" preset="steel20" taylor_quinney="0.5"/>'
                      ).replace('<solver end_time="10 us"/>',
                                '<solver end_time="10 us" temperature="internal-energy"/>')
    chosen = load_scene_string(text, generate=False)
    assert chosen.solver.temperature == "internal-energy"
    assert chosen.materials["steel"].taylor_quinney == 0.5
    again = load_scene_string(chosen.resolved_xml, "t.xml", generate=False)
    assert (again.solver.temperature, again.materials["steel"].taylor_quinney) == (
        "internal-energy", 0.5)
    bad = scene_with(material='<material name="steel" preset="steel20" taylor_quinney="1.2"/>'
                     '\n  <material name="other" preset="steel20" taylor_quinney="0.9 K"/>'
                     ).replace('<solver end_time="10 us"/>',
                               '<solver end_time="10 us" temperature="plastic"/>')
    messages = assert_error(bad, "<solver", "element <solver>: attribute 'temperature': "
                            "unknown value 'plastic'", "did you mean 'plastic-work'",
                            "expected one of: plastic-work, internal-energy")
    assert_error(bad, 'name="steel"', "element <material name=\"steel\">: attribute "
                 "'taylor_quinney': must lie between 0 and 1, got '1.2'")
    assert_error(bad, 'name="other"', "element <material name=\"other\">: attribute "
                 "'taylor_quinney': expected a number, got '0.9 K'")
    assert len(messages) == 3
    negative = scene_with(material='<material name="steel" preset="steel20" '
                                   'taylor_quinney="-0.1"/>')
    assert_error(negative, "<material", "attribute 'taylor_quinney': must lie between 0 and 1")
    # a description built in Python is checked when the run is set up
    outside = dataclasses.replace(scene.materials["steel"], taylor_quinney=1.5)
    with pytest.raises(InputError, match="material 'steel' taylor_quinney: expected 0..1"):
        model.validate(dataclasses.replace(scene, materials={"steel": outside}))


def test_symmetry_planes_keep_the_side_the_normal_points_to():
    body = '<sphere center="0 0 0" radius="5 mm"/>'
    full = load_scene_string(scene_with(body)).bodies[0].positions
    half = load_scene_string(scene_with(body, '<boundary type="symmetry" point="0 0 0" '
                                              'normal="-1 0 0"/>')).bodies[0].positions
    assert half[:, 0].max() < 0 and 2 * len(half) == len(full)


# ---------------------------------------------------------------- the resolved scene

def assert_same_description(a, b):
    assert (a.name, a.solver, a.materials, a.boundaries, a.output) == \
        (b.name, b.solver, b.materials, b.boundaries, b.output)
    assert len(a.bodies) == len(b.bodies)
    for x, y in zip(a.bodies, b.bodies):
        assert (x.name, x.material, x.dx, x.velocity, x.role, x.temperature) == \
            (y.name, y.material, y.dx, y.velocity, y.role, y.temperature)
        assert np.array_equal(x.positions, y.positions)


@pytest.mark.parametrize("name, dx", [("cube", None), ("sphere", None), ("satellite", 0.04)])
def test_resolved_xml_reads_back_to_the_same_description(name, dx):
    first = load_scene(SCENES / f"{name}.xml", dx=dx, overrides=["solver.beta=0.25"])
    again = load_scene_string(first.resolved_xml, str(SCENES / f"{name}.xml"))
    assert_same_description(first, again)
    assert "preset=" not in first.resolved_xml            # presets are expanded


def test_resolved_xml_of_every_primitive_and_option():
    body = """<box center="0 0 0" size="20 20 4 mm" axis="0 0 1" angle="30 deg"/>
    <sphere center="0 0 5 mm" radius="3 mm"/>
    <cylinder center="0 0 -6 mm" radius="2 mm" length="6 mm" direction="1 1 0"/>
    <spherical_shell center="0 0 0" outer_radius="9 mm" thickness="2 mm"/>
    <capsule_shell center="12 0 0 mm" radius="4 mm" length="6 mm" thickness="1 mm"
                   partitions="1" partition_thickness="1 mm"/>
    <hollow_box center="-14 0 0 mm" size="8 8 8 mm" wall_thickness="1 mm"
                partitions="1 0 1" partition_thickness="1 mm"/>
    <sphere center="0 0 0" radius="1.5 mm" subtract="true"/>
    <box center="0 0 0" size="40 40 40 mm" intersect="yes"/>"""
    extra = """<material name="lexan" density="1193 kg/m3" eos="murnaghan" bulk_modulus="2.95 GPa"
            murnaghan_n="5" shear_modulus="0.84 GPa" strength="von-mises" yield_stress="100 MPa"/>
  <body name="shield" material="lexan" dx="1 mm" velocity="0 0 100 m/s" temperature="300 K">
    <box center="0 0 40 mm" size="10 10 2 mm"/>
  </body>
  <boundary type="wall" point="0 0 -30 mm" normal="0 0 2"/>
  <output dir="out/t" every="1 us">
    <particles/>
    <frames every="2 us" range="0 1 km/s" section="0 1 0"/>
    <frames name="t2" field="pressure" range="-1 1 GPa" camera="1 1 1 m" look_at="0 0 0"/>
    <slice name="p" type="plane" points="0 0 0; 1 0 0 mm; 0 1 0 mm" resolution="4 5"
           fields="density velocity"/>
    <slice name="v" type="box" points="0 0 0; 1 0 0 mm; 0 1 0 mm; 0 0 1 mm"
           resolution="2 3 4" fields="failed" every="3 us"/>
  </output>"""
    first = load_scene_string(scene_with(body, extra), "t.xml")
    assert first.output.frames[0].name == "frames" and first.output.particles.every == 1e-6
    assert first.output.frames[1].range == (-1e9, 1e9)
    assert first.boundaries[0].normal == (0.0, 0.0, 1.0)
    again = load_scene_string(first.resolved_xml, "t.xml")
    assert_same_description(first, again)


# ---------------------------------------------------------------- documentation

def test_every_element_and_attribute_is_documented():
    text = (ROOT / "docs" / "scene-format.md").read_text(encoding="utf-8")
    for tag, spec in ELEMENTS.items():
        assert f"<{tag}" in text, tag
        for attribute in spec.attributes:
            assert re.search(rf"`{attribute}`", text), (tag, attribute)
