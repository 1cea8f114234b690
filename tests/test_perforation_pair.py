"""A reduced perforation / non-perforation pair run through the whole chain (scene -> solver ->
dumps -> summary.json's perforation analysis), in the test budget (about 5 s each on 2 cores).

The reduction: the seed's cube (5.76 mm steel 20 at 1150 m/s on 6.2 mm of 09G2S, 54 000
particles and minutes per run) is replaced by a 4 mm steel 20 cube on a 2 mm 09G2S plate at
dx = 0.5 mm (4 layers, 2 432 particles in a quarter model), run for 12 us. At 1500 m/s the
0.5 g fragment carries 565 J, and its face pushes through 2 mm of plate (plate thickness /
fragment width 0.5, against 1.08 for the seed's cube): it must perforate with a plug. At
150 m/s (5.6 J) it must not. The outcomes are clear-cut
so the test checks the solver and the analysis together, not the seed's borderline claims
(those need the full scenes: docs/results.md)."""
import json
import subprocess
import sys

import pytest

PAIR = """<scene name="pair">
  <solver scheme="hybrid" end_time="12 us" precision="f32"/>
  <material name="steel20" preset="steel20"/>
  <material name="steel09g2s" preset="steel09g2s"/>
  <body name="plate" material="steel09g2s" dx="0.5 mm" role="target">
    <box center="0 0 -1 mm" size="24 24 2 mm"/>
  </body>
  <body name="fragment" material="steel20" dx="0.5 mm" velocity="0 0 -1500 m/s" role="projectile">
    <box center="0 0 2.5 mm" size="4 4 4 mm"/>
  </body>
  <boundary type="symmetry" point="0 0 0" normal="1 0 0"/>
  <boundary type="symmetry" point="0 0 0" normal="0 1 0"/>
  <output every="6 us"><particles every="6 us"/></output>
</scene>
"""


def _run(tmp_path, speed):
    scene = tmp_path / "pair.xml"
    scene.write_text(PAIR)
    out = tmp_path / f"v{speed}"
    result = subprocess.run([sys.executable, "-m", "taichi_sph", str(scene), "--out", str(out),
                             "--quiet", "--set", f"fragment.velocity=0 0 -{speed} m/s"],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit"] == "done"
    return summary["perforation"]["plate"], summary


def test_fast_fragment_perforates_with_a_plug(tmp_path):
    plate, summary = _run(tmp_path, 1500)
    assert plate["perforated"] is True
    assert 0 < plate["residual_velocity"] < 1500
    assert plate["hole_diameter"] > 4e-3  # at least the fragment's width
    assert plate["plug_mass"] > 0
    energy = summary["energy"]
    assert abs(energy["final"] - energy["initial"]) < 0.01 * energy["initial"]


def test_slow_fragment_does_not_perforate(tmp_path):
    """At 150 m/s the fragment's leading face, 0.5 mm above the plate at t = 0, is at most
    v0 t - 0.5 mm = 1.3 mm below the plate's front face at 12 us (free flight: the plate only
    slows it), less than the 2 mm plate: "depth < thickness" could not fail. What tells a plate
    that holds the fragment from one it passes through unresisted is the momentum the plate
    took up. Along the impact the model's momentum is conserved (the symmetry planes are
    parallel to it), so the plate carries what the fragment lost, m_p v_p = m_f (v0 - v_f),
    v_p > 0; and no collision gives the plate more than an elastic one does,
    v_p <= 2 m_f v0 / (m_f + m_p) (momentum and kinetic energy conserved, internal energy >= 0).
    A plate that does not resist has v_p = 0 and the free-flight depth; one that is pushed
    harder than momentum and energy allow fails the upper bound."""
    plate, summary = _run(tmp_path, 150)
    assert plate["perforated"] is False
    assert plate["hole_diameter"] == 0.0
    v0, t, gap = 150.0, 12e-6, 0.5e-3
    assert 0.0 < plate["penetration_depth"] <= v0 * t - gap
    momentum = summary["momentum"]
    assert momentum["final"][2] == pytest.approx(momentum["initial"][2], rel=1e-4)
    fragment, body = summary["bodies"]["fragment"], summary["bodies"]["plate"]
    m_f, m_p = fragment["mass"], body["mass"]          # the quarter model's: the ratio counts
    v_f, v_p = -fragment["velocity"][2], -body["velocity"][2]     # along the impact, -z
    assert m_p * v_p == pytest.approx(m_f * (v0 - v_f), rel=1e-3)
    assert 0.0 < v_p <= 2 * m_f * v0 / (m_f + m_p)
