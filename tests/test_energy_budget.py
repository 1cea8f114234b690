"""The energy budget of theory.md §9.2 and the temperature from plastic work of theory.md §3.6
in a whole run (taichi_sph/output/bodies.py, runner.py, summary.json):

- the budget closes: in every sample of `energy_history` and at the end, the bodies' kinetic
  plus internal energies add up to the run's total, which stays within the run's dE/E0 (its
  largest over the history, < 1 %) of the initial one; the remainder is (E - E0) - W_p as
  docs/outputs.md defines it;
- the plastic work is >= 0, grows over the history (never decreases) and is positive in a
  plastic impact; per particle (the dumps' `plastic_work`) it is >= 0, never decreases from
  dump to dump, adds up to the bodies' W_p and is Y eps_p / rho of a constant yield stress (to
  the density's few per cent);
- the dumps' and read_state's `temperature` follow <solver temperature>: T0 + chi w_p / c_v
  under plastic-work (the default; T0 the body's initial temperature), T_room + e / c_v under
  internal-energy.

A 4 mm steel cube at 500 m/s on an 8 mm plate at 400 K (so that its E0 is not 0), 1 mm
spacing (320 particles), von Mises Y = 0.4 GPa, c_v = 452 J/kg/K, chi = 0.8, f64, ~180 steps.
"""
import json

import h5py
import numpy as np
import pytest

from taichi_sph.runs import runner
from taichi_sph.scene.reader import load_scene_string
from taichi_sph.solver.simulation import Simulation

T_ROOM, HEAT, CHI, YIELD, RHO0 = 293.0, 452.0, 0.8, 0.4e9, 7850.0
T_PLATE = 400.0     # the plate's initial temperature T0 [K]: its e0 = c_v (T0 - T_room) > 0

SCENE = """<scene name="budget">
  <solver scheme="hybrid" end_time="{end}" precision="f64"{extra}/>
  <material name="steel" density="7850 kg/m3" eos="murnaghan" bulk_modulus="160 GPa"
            murnaghan_n="4" shear_modulus="80 GPa" strength="von-mises" yield_stress="0.4 GPa"
            specific_heat="452 J/kg/K" taylor_quinney="0.8"/>
  <body name="plate" material="steel" dx="1 mm" role="target" temperature="400 K">
    <box center="0 0 -2 mm" size="8 8 4 mm"/>
  </body>
  <body name="fragment" material="steel" dx="1 mm" velocity="0 0 -500 m/s" role="projectile">
    <box center="0 0 2.01 mm" size="4 4 4 mm"/>
  </body>
  <output dir="out" every="1 us"><particles every="1 us"/></output>
</scene>
"""


def run(tmp_path, end="12 us", extra=""):
    """(summary.json, the particle dumps in time order as dicts ordered by id) of a run."""
    out = tmp_path / "out"
    scene = load_scene_string(SCENE.format(end=end, extra=extra), str(tmp_path / "budget.xml"))
    assert runner.run(scene, out, quiet=True) == 0
    summary = json.loads((out / "summary.json").read_text())
    dumps = []
    for path in sorted((out / "particles").glob("particles_*.h5")):
        with h5py.File(path, "r") as f:
            order = np.argsort(f["id"][...])
            dumps.append({name: f[name][...][order] for name in f})
    return summary, dumps


@pytest.fixture(scope="module")
def plastic_run(tmp_path_factory):
    return run(tmp_path_factory.mktemp("plastic_work"))


def test_the_budget_closes_and_the_remainder_is_what_is_not_plastic_work(plastic_run):
    summary, _ = plastic_run
    assert summary["exit"] == "done" and summary["steps"] >= 150
    initial, final = summary["energy"]["initial"], summary["energy"]["final"]
    history = summary["energy_history"]
    # the run's dE/E0: its largest over the history (the end's is summary.json's energy)
    change = max(abs(s["energy"] - initial) for s in history) / initial
    assert abs(final - initial) / initial <= change < 1e-2
    assert [s["time"] for s in history] == pytest.approx([1e-6 * k for k in range(13)])
    assert history[0]["energy"] == pytest.approx(initial, rel=1e-12)
    assert history[-1]["energy"] == pytest.approx(final, rel=1e-12)
    samples = history + [{"energy": final, "bodies": summary["bodies"]}]
    for sample in samples:
        bodies = sample["bodies"].values()
        total = sum(b["kinetic_energy"] + b["internal_energy"] for b in bodies)
        assert total == pytest.approx(sample["energy"], rel=1e-12)
        assert abs(total - initial) <= change * initial * (1 + 1e-9) + 1e-12 * initial
        for name, body in sample["bodies"].items():
            start = history[0]["bodies"][name]
            assert body["energy_remainder"] == pytest.approx(
                body["internal_energy"] - start["internal_energy"] - body["plastic_work"],
                rel=1e-12, abs=1e-12 * initial)
    for name in summary["bodies"]:
        assert history[0]["bodies"][name]["plastic_work"] == 0.0
        assert history[0]["bodies"][name]["energy_remainder"] == 0.0
        assert summary["bodies"][name]["plastic_work"] == history[-1]["bodies"][name]["plastic_work"]


def test_plastic_work_is_positive_and_never_decreases(plastic_run):
    summary, dumps = plastic_run
    initial = summary["energy"]["initial"]
    for name in summary["bodies"]:
        work = np.array([s["bodies"][name]["plastic_work"] for s in summary["energy_history"]])
        assert np.all(work >= 0.0) and np.all(np.diff(work) >= 0.0), (name, work)
        assert work[-1] > 1e-3 * initial, name                  # the impact is plastic
    assert len(dumps) == 13
    for earlier, later in zip(dumps, dumps[1:]):
        assert np.all(later["plastic_work"] >= earlier["plastic_work"])
    final = dumps[-1]
    assert np.all(final["plastic_work"] >= 0.0)
    names = [name for name in summary["bodies"]]
    for index, name in enumerate(names):
        mask = final["body"] == index
        assert np.sum(final["mass"][mask] * final["plastic_work"][mask]) == pytest.approx(
            summary["bodies"][name]["plastic_work"], rel=1e-9)
    # a constant yield stress: w_p = sum Y d eps_p / rho = Y eps_p / rho to the density's change
    flowed = final["plastic_strain"] > 1e-4
    assert flowed.sum() > 50
    assert np.allclose(final["plastic_work"][flowed],
                       YIELD * final["plastic_strain"][flowed] / RHO0, rtol=0.03)


def initial_temperature(body):
    """T0 of each particle: the plate's 400 K, the fragment at room temperature."""
    return np.where(body == 0, T_PLATE, T_ROOM)


def test_the_dumps_temperature_is_t0_plus_chi_plastic_work_over_c_v(plastic_run):
    summary, dumps = plastic_run
    first, final = dumps[0], dumps[-1]
    assert np.allclose(first["temperature"], initial_temperature(first["body"]), rtol=1e-12)
    assert summary["energy_history"][0]["bodies"]["plate"]["internal_energy"] == pytest.approx(
        np.sum(first["mass"][first["body"] == 0]) * HEAT * (T_PLATE - T_ROOM), rel=1e-12)
    expected = initial_temperature(final["body"]) + CHI * final["plastic_work"] / HEAT
    assert np.allclose(final["temperature"], expected, rtol=1e-12)
    heated = final["plastic_work"] > 0
    assert np.all(final["temperature"][heated] > initial_temperature(final["body"])[heated])
    # revision 2's temperature would have been higher: it counts the elastic and numerical heat
    assert np.mean(T_ROOM + final["internal_energy"] / HEAT) > np.mean(final["temperature"])


def test_read_state_gives_the_same_temperature(tmp_path):
    """Simulation.read_state (the API, not the dumps' collective path) follows the model too."""
    scene = load_scene_string(SCENE.format(end="1 us", extra=""), str(tmp_path / "budget.xml"))
    sim = Simulation(scene)
    sim.advance_to(1e-6)
    state = sim.read_state()
    assert np.any(state["plastic_work"] > 0)
    assert np.allclose(state["temperature"], initial_temperature(state["body"])
                       + CHI * state["plastic_work"] / HEAT, rtol=1e-12)


def test_under_internal_energy_the_temperature_is_revision_2s(tmp_path):
    """<solver temperature="internal-energy">: T = T_room + e / c_v in the dumps; the plastic
    work is reported all the same."""
    summary, dumps = run(tmp_path, end="3 us", extra=' temperature="internal-energy"')
    final = dumps[-1]
    assert np.allclose(final["temperature"], T_ROOM + final["internal_energy"] / HEAT,
                       rtol=1e-12)
    assert all(body["plastic_work"] > 0 for body in summary["bodies"].values())
