"""Numbers with units (taichi_sph/scene/units.py).

Proves: every unit of the scene format converts to SI exactly as documented; a unit after a
vector applies to every component; bare numbers are SI; a unit of the wrong dimension, an
unknown unit, a non-number and a wrong count are errors whose message names what was
expected and what was written; format_quantity writes text that reads back bit for bit.
"""
import math

import pytest

from taichi_sph.scene.units import (UNITS, UnitError, format_quantity, parse_numbers,
                              parse_quantity, parse_vector)


@pytest.mark.parametrize("text, dimension, si", [
    ("6.2 mm", "length", 0.0062), ("6.2mm", "length", 0.0062), ("2 cm", "length", 0.02),
    ("1.5 m", "length", 1.5), ("250 um", "length", 250e-6), ("0.004", "length", 0.004),
    ("60 us", "time", 60e-6), ("1.2 ms", "time", 1.2e-3), ("3 s", "time", 3.0),
    ("50 ns", "time", 50e-9),
    ("1150 m/s", "velocity", 1150.0), ("2 km/s", "velocity", 2000.0),
    ("1193 kg/m3", "density", 1193.0), ("7.85 g/cm3", "density", 7850.0),
    ("101325 Pa", "pressure", 101325.0), ("5 kPa", "pressure", 5e3),
    ("100 MPa", "pressure", 1e8), ("2.95 GPa", "pressure", 2.95e9),
    ("293 K", "temperature", 293.0), ("1.5 g", "mass", 1.5e-3), ("2 kg", "mass", 2.0),
    ("452 J/kg/K", "specific_heat", 452.0),
    ("90 deg", "angle", math.pi / 2), ("0.5 rad", "angle", 0.5),
    ("1e3 1/s", "strain_rate", 1e3), ("1 /s", "strain_rate", 1.0),
    ("1.7", "dimensionless", 1.7), ("inf", "pressure", math.inf),
])
def test_units_convert_to_si(text, dimension, si):
    assert parse_quantity(text, dimension) == pytest.approx(si, rel=1e-15)


def test_decimal_sub_units_are_exact():
    # divisors, not multipliers by 1e-3: "6.2 mm" is the same float as 0.0062
    assert parse_quantity("6.2 mm", "length") == 0.0062
    assert parse_quantity("0.36 mm", "length") == 0.36 / 1000


def test_a_unit_after_a_vector_applies_to_every_component():
    assert parse_vector("0 0 -1150 m/s", "velocity") == (0.0, 0.0, -1150.0)
    assert parse_vector("1 2 3 mm", "length") == (0.001, 0.002, 0.003)
    assert parse_vector("1, 2, 3", "length") == (1.0, 2.0, 3.0)


def test_wrong_dimension_is_an_error_that_says_what_was_expected():
    with pytest.raises(UnitError) as error:
        parse_quantity("6.2 kg", "length")
    assert str(error.value).startswith("expected a length, got '6.2 kg'")
    assert "mass" in str(error.value)


def test_plain_numbers_take_no_unit():
    with pytest.raises(UnitError, match="takes no unit"):
        parse_quantity("2 mm", "dimensionless")


def test_unknown_unit_suggests_the_closest():
    with pytest.raises(UnitError, match="did you mean 'MPa'"):
        parse_quantity("100 mpa", "pressure")
    with pytest.raises(UnitError, match="unknown unit 'furlong'"):
        parse_quantity("3 furlong", "length")


@pytest.mark.parametrize("text, count, why", [
    ("abc", 1, "not a number"), ("", 1, "no number"), ("1 2", 1, "2 numbers instead of 1"),
    ("0 0 mm", 3, "2 numbers instead of 3"), ("nan", 1, "NaN"),
])
def test_bad_numbers(text, count, why):
    with pytest.raises(UnitError, match=why):
        parse_numbers(text, "length", count)


@pytest.mark.parametrize("dimension", sorted(UNITS))
def test_format_reads_back_exactly(dimension):
    values = (0.1, -3.0000000000000004e-7, 12345.678)
    assert tuple(parse_numbers(format_quantity(values, dimension), dimension)) == values
