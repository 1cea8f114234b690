"""A reduced run of the elastic-plastic wave validation case (docs/validation.md, "Reduced
level"): the uniaxial-strain flyer-plate impact at dx = 0.5 mm for 25 us, compared with its
analytic solution (validation/elastic_plastic_wave/reference.json: precursor at the Hugoniot
elastic limit, plastic shock and final state from the exact Lagrangian jump conditions and the
impedance match u_final = v_impact / 2), with the validation's own tolerances."""
import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from validation import run as validation_run  # noqa: E402
from validation.elastic_plastic_wave import case as wave  # noqa: E402


@pytest.fixture(scope="module")
def reduced_run():
    result = wave.run("reduced", arch="cpu", log=lambda line: None)
    return result, validation_run.compare(result["measured"], wave.load_reference())


def test_reduced_level_is_the_coarse_spacing_for_a_shorter_time():
    """The reduced level differs from the coarse one only in time and column lengths."""
    coarse, reduced = wave.level_settings("coarse"), wave.level_settings("reduced")
    assert reduced["dx"] == coarse["dx"]
    assert reduced["end_us"] < coarse["end_us"]
    scene = wave.build("reduced")
    assert scene.solver.end_time == pytest.approx(reduced["end_us"] * 1e-6)
    flyer, target = scene.bodies
    half_cell = reduced["dx"] / 2
    assert flyer.positions[:, 2].min() == pytest.approx(-reduced["flyer_length"] + half_cell)
    assert target.positions[:, 2].max() == pytest.approx(reduced["target_length"] - half_cell)
    # the flyer's rear-face release (at the longitudinal speed) has not come back to the impact
    # face by the end, and the precursor has not reached the target's far end
    material = wave.load_reference()["material"]
    c_l, _ = wave.acoustic_speeds(material)
    end = reduced["end_us"] * 1e-6
    assert 2 * reduced["flyer_length"] / c_l > end
    assert c_l * end < reduced["target_length"]


@pytest.mark.slow
@pytest.mark.parametrize("quantity", sorted(wave.load_reference()["tolerances"]))
def test_reduced_wave_matches_the_analytic_solution(reduced_run, quantity):
    """Each measured quantity within the tolerance of reference.json (docs/validation.md)."""
    result, rows = reduced_run
    (row,) = [r for r in rows if r["quantity"] == quantity]
    assert math.isfinite(row["measured"]), row
    assert row["passed"], (f"{quantity}: measured {row['measured']:.6g}, reference "
                           f"{row['reference']:.6g}, error {row['relative_error']:+.2%}, "
                           f"tolerance ±{row['tolerance']:.0%}")
    assert result["run"]["steps"] > 0 and not result.get("notes")
