"""Bad input, fuzzed: mutated bundled scenes (tests/scene_mutations.py) either load or raise
InputError whose every message starts with "file:line: ", never another exception or a hang.

200 cases here (170 checked without particles, 30 filled at a coarse dx), reproducible
(derandomize); tools/fuzz_scenes.py runs 10 000 with the same strategies. The DOCTYPE refusal
(no entity expansion) and the bugs the fuzzer found have their own tests below.
"""
import resource
import time
from datetime import timedelta

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

import scene_mutations
from scene_mutations import DOCTYPES, SCENE_TEXTS, Case, outcome
from taichi_sph.scene import geometry
from taichi_sph.errors import InputError
from taichi_sph.scene.reader import load_scene_string

FUZZ_SETTINGS = dict(derandomize=True, deadline=timedelta(seconds=5), database=None,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@settings(max_examples=170, **FUZZ_SETTINGS)
@given(case=scene_mutations.scene_cases())
def test_a_mutated_scene_is_valid_or_an_input_error_with_file_and_line(case):
    result, detail = outcome(case)
    assert result in ("valid", "input error"), detail


@settings(max_examples=30, **FUZZ_SETTINGS)
@given(case=scene_mutations.scene_cases())
def test_a_mutated_scene_fills_with_particles_or_is_an_input_error(case):
    result, detail = outcome(case, full=True)
    assert result in ("valid", "input error", "too large to fill"), detail


# ---------------------------------------------------------------- the harness can fail

def test_the_harness_reports_other_exceptions_hangs_and_messages_without_a_line(monkeypatch):
    case = Case("tile", SCENE_TEXTS["tile"].encode(), ())
    assert outcome(case) == ("valid", "")

    def raise_value_error(*args, **kwargs):
        raise ValueError("could not convert string to float: 'x'")
    monkeypatch.setattr(scene_mutations, "load_scene_string", raise_value_error)
    assert outcome(case)[0] == "other"

    def raise_without_line(*args, **kwargs):
        raise InputError([f"{case.source}: something"])
    monkeypatch.setattr(scene_mutations, "load_scene_string", raise_without_line)
    assert outcome(case)[0] == "other"

    def hang(*args, **kwargs):
        time.sleep(5.0)
    monkeypatch.setattr(scene_mutations, "load_scene_string", hang)
    monkeypatch.setattr(scene_mutations, "CASE_TIMEOUT_S", 0.2)
    started = time.perf_counter()
    result, detail = outcome(case)
    assert result == "other" and "still running" in detail
    assert time.perf_counter() - started < 2.0


# ---------------------------------------------------------------- no DOCTYPE, no entities

def _with_doctype(doctype: str, value: str) -> str:
    """tile.xml with `doctype` on line 2 and the plate's dx replaced by `value`."""
    text = SCENE_TEXTS["tile"].replace("?>\n", f"?>\n{doctype}\n", 1)
    return text.replace('dx="0.3 mm"', f'dx="{value}"', 1)


@pytest.mark.parametrize("name", sorted(DOCTYPES))
def test_a_doctype_is_refused_at_its_line_before_any_entity_is_read(name):
    reference = {"billion laughs": "&lol9;", "parameter entity": "0.3 mm"}.get(name, "&v;")
    text = _with_doctype(DOCTYPES[name], reference)
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    started = time.perf_counter()
    with pytest.raises(InputError) as raised:
        load_scene_string(text, "bomb.xml", generate=False)
    assert time.perf_counter() - started < 0.5
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak_kib < 20_000
    assert raised.value.messages == [
        "bomb.xml:2: a DOCTYPE is not allowed in a scene file (no document type, entity "
        "declarations or external references: write every value out)"]


def test_an_internal_entity_is_not_expanded_into_a_value():
    # expanded, this would be a valid scene with dx = 0.3 mm
    with pytest.raises(InputError, match=r"^x\.xml:2: a DOCTYPE is not allowed"):
        load_scene_string(_with_doctype('<!DOCTYPE scene [<!ENTITY d "0.3 mm">]>', "&d;"),
                          "x.xml", generate=False)


def test_an_entity_reference_without_a_doctype_is_malformed_xml_at_its_line():
    text = SCENE_TEXTS["tile"].replace('dx="0.3 mm"', 'dx="&lol9;"', 1)
    line = text[:text.index("&lol9;")].count("\n") + 1
    with pytest.raises(InputError, match=rf"^x\.xml:{line}: malformed XML: undefined entity"):
        load_scene_string(text, "x.xml", generate=False)


# ---------------------------------------------------------------- bugs the fuzzer found

@pytest.mark.parametrize("encoding", ["junk", "Infinity", "utf-32"])
def test_an_unsupported_encoding_is_an_input_error_on_line_1(encoding):
    # found: LookupError (unknown name) and ValueError (multi-byte) escaped from expat
    text = SCENE_TEXTS["tile"].replace('encoding="utf-8"', f'encoding="{encoding}"', 1)
    with pytest.raises(InputError, match=r"^x\.xml:1: malformed XML: unsupported encoding"):
        load_scene_string(text.encode("utf-8"), "x.xml", generate=False)


@pytest.mark.parametrize("written, expected", [
    ("1e308 1e308 1e308", (3 ** -0.5,) * 3), ("1e-200 0 0", (1.0, 0.0, 0.0)),
    ("3 4 0", (0.6, 0.8, 0.0))])
def test_a_boundary_normal_of_huge_or_tiny_components_is_normalised(written, expected):
    # found: |n| overflowed to inf (normal silently (0, 0, 0)) or underflowed to 0 ("zero")
    text = SCENE_TEXTS["tile"].replace('type="symmetry" point="0 0 0" normal="1 0 0"',
                                       f'type="wall" point="0 0 -1 m" normal="{written}"', 1)
    scene = load_scene_string(text, "x.xml", generate=False)
    wall = next(b for b in scene.boundaries if b.type == "wall")
    np.testing.assert_allclose(wall.normal, expected, rtol=1e-12, atol=1e-15)


def test_rotations_about_huge_or_tiny_axes_are_those_about_the_same_direction():
    # found: axis "1e308 1e308 0" gave the identity, direction "1e308 1e308 1e308" a half turn
    np.testing.assert_allclose(geometry.rotation_from_axis_angle((1e308, 1e308, 0), 1.0),
                               geometry.rotation_from_axis_angle((1, 1, 0), 1.0), atol=1e-15)
    np.testing.assert_allclose(geometry.rotation_from_direction((1e308, 1e308, 1e308)),
                               geometry.rotation_from_direction((1, 1, 1)), atol=1e-15)
    np.testing.assert_allclose(geometry.rotation_from_direction((1e-200, 0, 1e-200)),
                               geometry.rotation_from_direction((1, 0, 1)), atol=1e-15)


def test_a_normal_of_subnormal_components_is_the_zero_vector_whatever_ran_before():
    # found in the full suite: "1e-320 0 0" loaded as (1, 0, 0) alone but was "the zero vector"
    # after Taichi had run (flush-to-zero); subnormal components now always count as zero
    text = SCENE_TEXTS["tile"].replace('type="symmetry" point="0 0 0" normal="1 0 0"',
                                       'type="wall" point="0 0 -1 m" normal="1e-320 0 0"', 1)
    with pytest.raises(InputError, match=r"x\.xml:\d+: element <boundary>: attribute 'normal': "
                                         r"the normal is the zero vector"):
        load_scene_string(text, "x.xml", generate=False)


def _tile_with(old: str, new: str) -> str:
    assert old in SCENE_TEXTS["tile"]
    return SCENE_TEXTS["tile"].replace(old, new, 1)


def test_a_bulk_modulus_rho_c0_squared_that_overflows_is_an_input_error():
    # found: OverflowError from c0 ** 2 for a Mie-Grueneisen material without bulk_modulus
    text = _tile_with('<material name="steel20" preset="steel20" model="seed"/>',
                      '<material name="steel20" density="7850 kg/m3" eos="mie-gruneisen" '
                      'gruneisen_c0="1e200 m/s" gruneisen_s1="1.5"/>')
    line = text[:text.index('<material name="steel20"')].count("\n") + 1
    with pytest.raises(InputError, match=rf"^x\.xml:{line}: element <material name=\"steel20\">: "
                                         r"attribute 'gruneisen_c0': the bulk modulus"):
        load_scene_string(text, "x.xml", generate=False)


def test_a_frame_colour_range_must_be_finite():
    # found: range="0 1e400 m/s" was accepted (a colour scale to infinity)
    text = _tile_with('range="0 1200 m/s"', 'range="0 1e400 m/s"')
    with pytest.raises(InputError, match=r"attribute 'range': both ends must be finite"):
        load_scene_string(text, "x.xml", generate=False)
