"""tools/gpu_agreement.py's verdict can fail: `compare()` fed two constructed states (no run, no
GPU) reports agreement only where they agree to the tool's bound (10 x steps x eps of the
precision, relative to each quantity's largest magnitude in the reference). A velocity off by
more than the bound, a failed flag that differs, a NaN (a run that blew up) are disagreement;
`main` then prints DISAGREE and exits 1. A check that could not fail would pass a GPU run
with a wrong neighbour set as readily as a right one (docs/performance.md, "GPU check")."""
import numpy as np
import pytest

from conftest import tool_module

STEPS = 50
N = 200


@pytest.fixture(scope="module")
def agreement():
    return tool_module("gpu_agreement")


def reference_state(seed=7) -> dict:
    rng = np.random.default_rng(seed)
    return {"id": np.arange(N), "position": rng.uniform(-0.01, 0.01, (N, 3)),
            "velocity": rng.uniform(-500.0, 500.0, (N, 3)),
            "density": rng.uniform(7800.0, 7900.0, N), "pressure": rng.uniform(-1e8, 1e9, N),
            "deviatoric_stress": rng.uniform(-3e8, 3e8, (N, 3, 3)),
            "failed": np.zeros(N, dtype=np.uint8), "time": 3.0e-6, "particles": N,
            "arch": "cpu"}


def copy(state: dict) -> dict:
    return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in state.items()}


def test_identical_states_agree_and_round_off_within_the_bound_agrees(agreement):
    """The control: the same state agrees; every velocity moved by a tenth of the bound agrees
    too (the bound is not zero: summation order differs between the pair loops)."""
    reference = reference_state()
    assert agreement.compare(reference, copy(reference), STEPS, "f32")["within_bound"] is True
    candidate = copy(reference)
    bound = agreement.BOUND_FACTOR * STEPS * agreement.EPSILON["f32"]
    scale = np.abs(reference["velocity"]).max()
    candidate["velocity"] += 0.1 * bound * scale
    result = agreement.compare(reference, candidate, STEPS, "f32")
    assert result["within_bound"] is True
    assert result["quantities"]["velocity"]["relative"] == pytest.approx(0.1 * bound, rel=1e-6)


def test_one_velocity_beyond_the_bound_is_disagreement(agreement):
    """One particle's velocity off by ten times the bound: disagreement, and the report names
    the quantity's ratio to the bound and that particle's id."""
    reference = reference_state()
    candidate = copy(reference)
    bound = agreement.BOUND_FACTOR * STEPS * agreement.EPSILON["f32"]
    candidate["velocity"][37, 2] += 10 * bound * np.abs(reference["velocity"]).max()
    result = agreement.compare(reference, candidate, STEPS, "f32")
    assert result["within_bound"] is False
    velocity = result["quantities"]["velocity"]
    assert velocity["relative"] / result["bound"] == pytest.approx(10.0, rel=1e-6)
    assert velocity["worst_particle_id"] == 37
    assert all(result["quantities"][q]["relative"] == 0.0 for q in ("position", "density"))


def test_a_failed_flag_that_differs_is_disagreement(agreement):
    reference = reference_state()
    candidate = copy(reference)
    candidate["failed"][5] = 1
    result = agreement.compare(reference, candidate, STEPS, "f32")
    assert result["failed_flag_flips"] == 1 and result["within_bound"] is False


def test_a_nan_in_the_candidate_is_disagreement(agreement):
    """A run that blew up: NaN compares as no number, and is never within the bound."""
    reference = reference_state()
    candidate = copy(reference)
    candidate["pressure"][11] = np.nan
    assert agreement.compare(reference, candidate, STEPS, "f32")["within_bound"] is False


def test_different_particles_are_refused(agreement):
    reference = reference_state()
    candidate = copy(reference)
    candidate["id"] = candidate["id"][::-1].copy()
    with pytest.raises(ValueError, match="different particles"):
        agreement.compare(reference, candidate, STEPS, "f32")


def test_main_prints_disagree_and_exits_1_for_disagreeing_runs(agreement, monkeypatch, capsys):
    """The command end to end with its two runs replaced by constructed states that disagree."""
    reference = reference_state()
    candidate = copy(reference)
    candidate["density"][3] *= 1.01                  # 1 %: far beyond f32 round-off growth
    candidate["arch"] = "cuda"

    def run_child(config, folder, label):
        return (candidate if label == "candidate" else reference), None
    monkeypatch.setattr(agreement, "run_child", run_child)
    assert agreement.main(["--steps", str(STEPS)]) == 1
    assert "verdict: DISAGREE" in capsys.readouterr().out
    candidate["density"][3] = reference["density"][3]
    assert agreement.main(["--steps", str(STEPS)]) == 0
    assert "verdict: AGREE" in capsys.readouterr().out
