"""The validation suite's fast parts (validation/, docs/validation.md): each case's scene builds,
its reference data are complete and cited, and its measurement functions give the right answer
on constructed particle states. The long runs themselves are `python validation/run.py`, not
part of the test suite."""
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from validation import run as validation_run  # noqa: E402
from validation.borvik_blunt import case as borvik  # noqa: E402
from validation.elastic_plastic_wave import case as wave  # noqa: E402
from validation.elastic_plastic_wave import reference as wave_reference  # noqa: E402
from validation.taylor_bar import case as taylor  # noqa: E402
from validation.taylor_bar_aluminium import case as taylor_aluminium  # noqa: E402

CASES = {"taylor_bar": taylor, "taylor_bar_aluminium": taylor_aluminium,
         "elastic_plastic_wave": wave, "borvik_blunt": borvik}


# ------------------------------------------------------------------ reference data

@pytest.mark.parametrize("name", sorted(CASES))
def test_reference_has_values_units_tolerances_and_a_source(name):
    data = CASES[name].load_reference()
    assert data["case"] == name
    assert data["values"] and all(math.isfinite(v) and v != 0 for v in data["values"].values())
    assert set(data["tolerances"]) <= set(data["values"])
    assert all(0 < t < 1 for t in data["tolerances"].values())
    assert all(key in data["units"] for key in data["values"])
    source = data["source"]
    assert source["kind"] in ("measurement", "analytic")
    assert any(len(str(v)) > 40 for v in source.values())  # a full citation, not a label


def test_tolerances_are_the_ones_documented():
    """docs/validation.md states each case's tolerances; the JSON the script uses must agree."""
    text = (ROOT / "docs" / "validation.md").read_text()
    for name, module in CASES.items():
        assert f"`{name}`" in text
        for quantity, tolerance in module.load_reference()["tolerances"].items():
            row = [line for line in text.splitlines()
                   if line.startswith("|") and f"`{quantity}`" in line and "±" in line]
            assert row, (name, quantity)
            assert any(f"±{tolerance * 100:g} %" in line for line in row), (quantity, row)


def test_wave_reference_json_is_what_reference_py_computes():
    stored = wave.load_reference()
    fresh = wave_reference.reference()
    assert stored["values"].keys() == fresh["values"].keys()
    for key, value in fresh["values"].items():
        assert stored["values"][key] == pytest.approx(value, rel=1e-12), key
    assert stored["tolerances"] == fresh["tolerances"]


def test_wave_reference_satisfies_the_eulerian_jump_conditions_across_both_waves():
    """Rankine-Hugoniot mass and momentum balances (Meyers 1994, ch. 4) in their Eulerian form,
    rho_a (D - u_a) = rho_b (D - u_b) and rho_a (D - u_a) (u_b - u_a) = sigma_b - sigma_a, with
    the front's lab-frame speed D = u_a + U rho0 / rho_a, checked on the solution's states
    (densities, particle velocities, stresses); the stresses are recomputed here from each
    state's density with the constitutive law of theory.md §3 (linear EOS, S_zz = -2Y/3
    in plastic flow, S_zz = (4/3) mu ln(rho0/rho) while elastic), not taken from solve()."""
    exact = wave_reference.solve()["exact"]
    rho0, bulk, shear, yield_stress = (wave_reference.DENSITY, wave_reference.BULK,
                                       wave_reference.SHEAR, wave_reference.YIELD)

    def compressive_stress(rho, plastic):
        deviator = 2 * yield_stress / 3 if plastic else 4 / 3 * shear * math.log(rho / rho0)
        return bulk * (rho / rho0 - 1) + deviator

    rho_hel = rho0 / exact["hel_stretch"]
    states = [(rho0, 0.0, 0.0),                       # (density, particle velocity, stress)
              (rho_hel, exact["hel_particle_velocity"], exact["hel_stress"]),
              (exact["final_density"], exact["final_particle_velocity"], exact["final_stress"])]
    # each stated stress is the constitutive law's at its stated density (the HEL state is on
    # the yield surface: both branches agree there)
    assert exact["hel_stress"] == pytest.approx(compressive_stress(rho_hel, False), rel=1e-9)
    assert exact["hel_stress"] == pytest.approx(compressive_stress(rho_hel, True), rel=1e-9)
    assert exact["final_stress"] == pytest.approx(
        compressive_stress(exact["final_density"], True), rel=1e-9)
    assert exact["final_pressure"] == pytest.approx(
        bulk * (exact["final_density"] / rho0 - 1), rel=1e-9)
    for (rho_a, u_a, s_a), (rho_b, u_b, s_b), lagrangian_speed in (
            (states[0], states[1], exact["precursor_speed"]),
            (states[1], states[2], exact["plastic_speed"])):
        front = u_a + lagrangian_speed * rho0 / rho_a          # lab-frame front speed D
        mass_flux = rho_a * (front - u_a)
        assert mass_flux == pytest.approx(rho_b * (front - u_b), rel=1e-9)
        assert mass_flux * (u_b - u_a) == pytest.approx(s_b - s_a, rel=1e-9)
    # impedance match of identical flyer and target: the interface (and the target behind the
    # plastic wave) moves at half the impact speed
    assert exact["final_particle_velocity"] == pytest.approx(wave_reference.V_IMPACT / 2,
                                                             rel=1e-12)
    # two waves: the plastic shock is slower than the precursor, and it compresses further
    assert exact["plastic_speed"] < exact["precursor_speed"]
    assert exact["final_density"] > rho_hel > rho0


def test_wave_reference_agrees_with_the_small_strain_closed_forms():
    """The textbook small-strain values (Meyers 1994, ch. 7), computed here from the material
    constants: sigma_HEL = Y (K + 4 mu/3)/(2 mu), the longitudinal elastic speed
    C_l = sqrt((K + 4 mu/3)/rho0), u_HEL = sigma_HEL/(rho0 C_l). The exact (finite-strain)
    values must exceed them by the second-order term of the convex stress-stretch law: at the
    HEL, eps = Y/(2 mu), sigma_exact - sigma_small = K (exp(eps) - 1 - eps), between
    K eps^2/2 and K eps^2/2 exp(eps)."""
    ref = wave_reference.solve()
    exact, acoustic = ref["exact"], ref["acoustic"]
    rho0, bulk, shear, yield_stress = (wave_reference.DENSITY, wave_reference.BULK,
                                       wave_reference.SHEAR, wave_reference.YIELD)
    modulus = bulk + 4 * shear / 3
    hel_closed_form = yield_stress * modulus / (2 * shear)
    c_l = math.sqrt(modulus / rho0)
    assert acoustic["hel_stress"] == pytest.approx(hel_closed_form, rel=1e-12)
    assert acoustic["precursor_speed"] == pytest.approx(c_l, rel=1e-12)
    assert acoustic["plastic_speed"] == pytest.approx(math.sqrt(bulk / rho0), rel=1e-12)
    assert acoustic["hel_particle_velocity"] == pytest.approx(
        hel_closed_form / (rho0 * c_l), rel=1e-12)
    eps = yield_stress / (2 * shear)
    excess = exact["hel_stress"] - hel_closed_form
    assert bulk * eps ** 2 / 2 <= excess <= bulk * eps ** 2 / 2 * math.exp(eps)
    # a shock on a law that stiffens with compression is faster than the acoustic wave; at
    # 0.5 % strain by well under 1 %
    assert c_l < exact["precursor_speed"] < 1.01 * c_l
    # Poisson's form of the same HEL: Y (1 - nu)/(1 - 2 nu), nu from K and mu
    nu = (3 * bulk - 2 * shear) / (2 * (3 * bulk + shear))
    assert hel_closed_form == pytest.approx(yield_stress * (1 - nu) / (1 - 2 * nu), rel=1e-12)
    # on the plastic branch sigma = K (1/F - 1) + 2Y/3 the Rayleigh line from F_a to F_b has
    # the slope K / (F_a F_b): the plastic shock's Lagrangian speed in closed form, F = rho0/rho
    f_a, f_b = exact["hel_stretch"], rho0 / exact["final_density"]
    assert exact["plastic_speed"] == pytest.approx(math.sqrt(bulk / (rho0 * f_a * f_b)),
                                                   rel=1e-9)
    assert exact["plastic_speed"] > math.sqrt(bulk / rho0)


@pytest.mark.parametrize("module, rel", [(taylor, 1e-4), (taylor_aluminium, 1e-3)],
                         ids=["copper", "aluminium"])
def test_taylor_reference_values_are_the_cited_ratios(module, rel):
    """The values are the tabulated ratios times the initial size (to the ratios' digits)."""
    data = module.load_reference()
    test, values, ratios = data["test"], data["values"], data["ratios"]
    assert values["final_length"] == pytest.approx(ratios["final_length_over_L0"]
                                                   * test["initial_length"], rel=rel)
    assert values["footprint_diameter"] == pytest.approx(ratios["footprint_diameter_over_D0"]
                                                         * test["initial_diameter"], rel=rel)
    assert test["initial_diameter"] == pytest.approx(2 * module.RADIUS)


# ------------------------------------------------------------------ scenes

@pytest.mark.parametrize("module, length_rel", [(taylor, 1e-6), (taylor_aluminium, 1e-3)],
                         ids=["copper", "aluminium"])
@pytest.mark.parametrize("resolution", ["coarse", "fine"])
def test_taylor_scene_loads_as_a_quarter_rod_on_a_wall(resolution, module, length_rel):
    """Each Taylor case's levels hold whole layers of its rod (the copper's exactly, the
    aluminium's 23.47 mm to 0.1 %: validation/taylor_bar_aluminium/case.py), mass within 1 %."""
    scene = module.build(resolution)
    assert not scene.warnings
    (rod,) = scene.bodies
    x = rod.positions
    dx = module.spacing(resolution)
    assert rod.dx == pytest.approx(dx)
    assert np.all(x[:, 0] > 0) and np.all(x[:, 1] > 0)
    ref = module.load_reference()
    assert rod.velocity == pytest.approx((0, 0, -ref["test"]["impact_speed"]))
    assert [b.type for b in scene.boundaries] == ["symmetry", "symmetry", "wall"]
    # the lattice rod: as long as the test's, mass within 1 % of the cylinder's
    assert taylor.final_length(x, dx) == pytest.approx(ref["test"]["initial_length"], rel=length_rel)
    material = scene.materials[rod.material]
    mass = 4 * len(x) * material.density * dx ** 3
    nominal = material.density * math.pi * module.RADIUS ** 2 * ref["test"]["initial_length"]
    assert mass == pytest.approx(nominal, rel=0.01)
    assert material.strength == "johnson-cook" and material.eos == "mie-gruneisen"
    assert material.failure_strain == math.inf
    assert scene.solver.scheme == "hybrid"


@pytest.mark.parametrize("resolution", ["coarse", "fine"])
def test_wave_scene_is_a_confined_flyer_and_target(resolution):
    scene = wave.build(resolution)
    flyer, target = scene.bodies
    dx = wave.RESOLUTIONS[resolution]
    assert flyer.positions[:, 2].max() == pytest.approx(-dx / 2)
    assert target.positions[:, 2].min() == pytest.approx(dx / 2)
    assert flyer.velocity[2] == wave_reference.V_IMPACT and target.velocity == (0, 0, 0)
    width = wave.WIDTH_CELLS * dx
    # 2h smaller than the column width: the parallel planes' single images are all it needs
    assert 2 * scene.solver.h_factor * dx < width
    for body in (flyer, target):
        assert np.all((body.positions[:, :2] > 0) & (body.positions[:, :2] < width))
    m = scene.materials["steel"]
    assert (m.density, m.bulk_modulus, m.shear_modulus, m.yield_stress, m.murnaghan_n) == (
        wave_reference.DENSITY, wave_reference.BULK, wave_reference.SHEAR, wave_reference.YIELD, 1.0)
    assert m.eos == "murnaghan" and m.strength == "von-mises"


# ------------------------------------------------------------------ measurement functions

def _quarter_cylinder(radius, length, dx, z0=0.0):
    i = (np.arange(int(np.ceil(radius / dx))) + 0.5) * dx
    k = z0 + (np.arange(int(round(length / dx))) + 0.5) * dx
    x, y, z = np.meshgrid(i, i, k, indexing="ij")
    points = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    return points[np.hypot(points[:, 0], points[:, 1]) < radius]


def test_taylor_measure_of_a_cylinder_gives_its_length_and_diameter():
    dx = 0.25e-3
    rod = _quarter_cylinder(4.0e-3, 20.0e-3, dx)
    # the outermost centres are within dx/2 of the radius: the diameter is right to dx
    assert taylor.final_length(rod, dx) == pytest.approx(20.0e-3, rel=1e-9)
    assert abs(taylor.footprint_diameter(rod, dx) - 8.0e-3) <= dx
    # lifted off the anvil: the extent is still the rod's own length, the face its lowest layer
    lifted = rod + [0, 0, 3e-3]
    assert taylor.final_length(lifted, dx) == pytest.approx(20.0e-3, rel=1e-9)
    assert taylor.footprint_diameter(lifted, dx) == taylor.footprint_diameter(rod, dx)


def test_taylor_measure_ignores_a_particle_pressed_against_the_anvil():
    """A disordered face: one particle of the lowest layer sits almost on the wall. The rod
    does not get longer and the face is still the whole lowest layer."""
    dx = 0.25e-3
    rod = _quarter_cylinder(4.0e-3, 20.0e-3, dx)
    pressed = rod.copy()
    pressed[np.argmin(np.hypot(rod[:, 0], rod[:, 1]) + rod[:, 2]), 2] = 0.05 * dx
    assert taylor.final_length(pressed, dx) == pytest.approx(20.0e-3, rel=1e-9)
    assert taylor.footprint_diameter(pressed, dx) == taylor.footprint_diameter(rod, dx)


def test_taylor_footprint_is_the_impact_face_not_the_widest_section():
    """A mushroom whose face is 12 mm wide on a 7.6 mm shank, and a barrel-shaped rod whose
    widest section is above the face: the footprint is the lowest layer's diameter."""
    dx = 0.2e-3
    face = _quarter_cylinder(6.0e-3, 2 * dx, dx)
    shank = _quarter_cylinder(3.8e-3, 14.0e-3, dx, z0=2 * dx)
    mushroom = np.concatenate([face, shank])
    values = taylor.measure(mushroom, dx)
    assert values["final_length"] == pytest.approx(14.0e-3 + 2 * dx, rel=1e-9)
    assert abs(values["footprint_diameter"] - 12.0e-3) <= dx
    barrel = np.concatenate([_quarter_cylinder(3.0e-3, 1.0e-3, dx),
                             _quarter_cylinder(5.0e-3, 5.0e-3, dx, z0=1.0e-3)])
    assert abs(taylor.footprint_diameter(barrel, dx) - 6.0e-3) <= dx


def test_wave_front_and_plateau_on_a_constructed_two_wave_profile():
    """A staircase 150 -> 30 -> 0 with linear ramps: fronts at the half levels, plateaus."""
    z = (np.arange(600) + 0.5) * 0.5e-3
    plastic, elastic, width = 0.100, 0.130, 0.004

    def ramp(z, at):
        return np.clip(0.5 - (z - at) / width, 0.0, 1.0)

    u = 30.0 * ramp(z, elastic) + 120.0 * ramp(z, plastic)
    assert wave.front_position(z, u, 15.0) == pytest.approx(elastic, abs=1e-9)
    assert wave.front_position(z, u, 90.0) == pytest.approx(plastic, abs=1e-9)
    assert wave.plateau(z, u, 0.107, 0.123) == pytest.approx(30.0)
    assert wave.plateau(z, u, 0.02, 0.09) == pytest.approx(150.0)
    assert math.isnan(wave.front_position(z, u, 200.0))


def test_wave_analysis_recovers_speeds_and_levels_of_moving_fronts():
    ref = wave.load_reference()
    c_l, c_p = wave.acoustic_speeds(ref["material"])
    u_e, u_p = 0.99 * c_l, 1.01 * c_p   # fronts near, not at, the window guesses
    z = (np.arange(1200) + 0.5) * 0.25e-3
    times, profiles = [], []
    for t in np.arange(1, 46) * 1e-6:
        u = 30.0 * (z < u_e * t) + 120.0 * (z < u_p * t)
        stress = 1.4e9 * (z < u_e * t) + 4.3e9 * (z < u_p * t)
        times.append(t)
        profiles.append((z, {"u": u.astype(float), "stress": stress.astype(float)}))
    measured = wave.analyse(times, profiles, ref["material"])["measured"]
    assert measured["precursor_speed"] == pytest.approx(u_e, rel=2e-3)
    assert measured["plastic_speed"] == pytest.approx(u_p, rel=2e-3)
    assert measured["hel_particle_velocity"] == pytest.approx(30.0)
    assert measured["final_particle_velocity"] == pytest.approx(150.0)
    assert measured["hel_stress"] == pytest.approx(1.4e9)
    assert measured["final_stress"] == pytest.approx(5.7e9)


def test_layer_profiles_average_each_cross_section():
    dx = 1e-3
    z0 = np.repeat((np.arange(5) + 0.5) * dx, 9)
    u = np.repeat(np.arange(5.0), 9) + np.tile(np.linspace(-1, 1, 9), 5)
    z, means = wave.layer_profiles(z0, {"u": u}, dx)
    assert z == pytest.approx((np.arange(5) + 0.5) * dx)
    assert means["u"] == pytest.approx(np.arange(5.0))


def test_compare_flags_a_miss_and_a_nan():
    reference = {"values": {"a": 10.0, "b": 2.0, "c": 1.0},
                 "tolerances": {"a": 0.05, "b": 0.05, "c": 0.1}}
    rows = validation_run.compare({"a": 10.4, "b": 2.2, "c": float("nan")}, reference)
    assert [r["passed"] for r in rows] == [True, False, False]
    assert rows[1]["relative_error"] == pytest.approx(0.1)


def test_results_json_when_present_is_complete():
    """Any result a run wrote records its command, machine, wall time and comparison."""
    for path in sorted((ROOT / "validation" / "results").glob("*.json")):
        data = json.loads(path.read_text())
        assert data["case"] in CASES
        assert data["resolution"] in ("coarse", "fine", "reduced", "custom")
        assert data["command"].startswith("python validation/run.py")
        assert data["wall_s"] > 0 and data["machine"]["cpus"]
        assert {r["quantity"] for r in data["comparison"]} == set(
            CASES[data["case"]].load_reference()["tolerances"])
        assert set(data["run_on"]) >= {"commit", "uncommitted_changes"}, path


def _git(*arguments):
    import subprocess
    return subprocess.run(["git", "-C", str(ROOT), *arguments], capture_output=True, text=True)


@pytest.mark.skipif(_git("rev-parse", "HEAD").returncode != 0, reason="needs the git history")
def test_results_without_a_recorded_commit_name_the_commit_that_holds_their_numbers():
    """A results file written before run.py recorded its commit (run_on.commit null) names the
    commit its numbers were committed in: that commit's version of the file has the same
    comparison and date, and the newest commit before the run is older than the run."""
    import datetime
    for path in sorted((ROOT / "validation" / "results").rglob("*.json")):
        data = json.loads(path.read_text())
        if data["run_on"]["commit"] is not None:
            continue
        relative = path.relative_to(ROOT).as_posix()
        committed = data["results_committed_in"]["commit"]
        shown = _git("show", f"{committed}:{relative}")
        assert shown.returncode == 0, (relative, committed)
        then = json.loads(shown.stdout)
        assert (then["comparison"], then["date"]) == (data["comparison"], data["date"]), relative
        before = data["latest_commit_before_run"]
        commit_date = _git("show", "-s", "--format=%aI", before["commit"]).stdout.strip()
        started = (datetime.datetime.fromisoformat(data["date"])
                   - datetime.timedelta(seconds=data["wall_s"]))
        assert datetime.datetime.fromisoformat(commit_date) <= started, relative


def test_final_state_is_saved_whole_and_read_back(tmp_path):
    """validation/run.py keeps a Taylor run's final arrays (for tools/taylor_outline.py): the
    file holds every array bitwise, under its <case>_<label>_final.npz name, and no temporary
    file is left beside it."""
    import numpy as np
    from validation import run
    arrays = {"dx": np.float64(2.1e-4), "position": np.arange(12.0).reshape(4, 3),
              "mass": np.full(4, 1e-6, np.float32)}
    path = run.save_final_state(arrays, "taylor_bar", "n6", folder=tmp_path)
    assert path == tmp_path / "taylor_bar_n6_final.npz"
    assert [p.name for p in tmp_path.iterdir()] == [path.name]
    saved = np.load(path)
    for name, array in arrays.items():
        assert saved[name].dtype == np.asarray(array).dtype
        assert np.array_equal(saved[name], array)
