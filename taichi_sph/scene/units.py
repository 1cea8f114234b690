"""Numbers with units, as written in scene files: "6.2 mm", "0 0 -1150 m/s", "7.85 g/cm3".

A value is one or more numbers followed by at most one unit; the unit applies to every number
("0 0 -3.1 mm" is three lengths in millimetres). The unit may be written with or without a
space ("6.2mm"). A bare number is taken in SI units (metres, seconds, kilograms, pascals,
kelvins, radians). Each caller says which physical dimension it expects; a unit of another
dimension is an error ("expected a length, got '6.2 kg'").

Everything returned is in SI units, as float.
"""
from __future__ import annotations

import difflib
import math
import re

from taichi_sph.errors import InputError

# dimension -> (unit -> (multiplier, divisor) to SI: value_SI = value * multiplier / divisor).
# Divisors keep decimal sub-units exact ("6.2 mm" -> 6.2 / 1000 == 0.0062). The first unit
# of each table is the SI unit.
UNITS = {
    "length": {"m": (1, 1), "cm": (1, 100), "mm": (1, 1000), "um": (1, 10**6),
               "µm": (1, 10**6), "nm": (1, 10**9), "km": (1000, 1)},
    "time": {"s": (1, 1), "ms": (1, 1000), "us": (1, 10**6), "µs": (1, 10**6),
             "ns": (1, 10**9), "min": (60, 1), "h": (3600, 1)},
    "velocity": {"m/s": (1, 1), "km/s": (1000, 1), "mm/us": (1000, 1), "mm/µs": (1000, 1),
                 "cm/s": (1, 100)},
    "density": {"kg/m3": (1, 1), "kg/m^3": (1, 1), "g/cm3": (1000, 1), "g/cm^3": (1000, 1),
                "g/cc": (1000, 1)},
    "pressure": {"Pa": (1, 1), "kPa": (10**3, 1), "MPa": (10**6, 1), "GPa": (10**9, 1),
                 "bar": (10**5, 1), "kbar": (10**8, 1), "Mbar": (10**11, 1)},
    "temperature": {"K": (1, 1)},
    "mass": {"kg": (1, 1), "g": (1, 1000), "mg": (1, 10**6)},
    "specific_heat": {"J/kg/K": (1, 1), "J/(kg*K)": (1, 1), "J/(kg.K)": (1, 1),
                      "kJ/kg/K": (1000, 1)},
    "specific_energy": {"J/kg": (1, 1), "kJ/kg": (1000, 1), "MJ/kg": (10**6, 1)},
    "angle": {"rad": (1, 1), "deg": (math.pi, 180), "°": (math.pi, 180)},
    "strain_rate": {"1/s": (1, 1), "/s": (1, 1), "s^-1": (1, 1), "1/ms": (1000, 1),
                    "1/us": (10**6, 1)},
    "dimensionless": {},
}

# how a message names a dimension: (singular with article, plural)
DIMENSION_WORDS = {
    "length": ("a length", "lengths"),
    "time": ("a time", "times"),
    "velocity": ("a velocity", "velocities"),
    "density": ("a density", "densities"),
    "pressure": ("a pressure or stress", "pressures or stresses"),
    "temperature": ("a temperature", "temperatures"),
    "mass": ("a mass", "masses"),
    "specific_heat": ("a specific heat", "specific heats"),
    "specific_energy": ("a specific energy", "specific energies"),
    "angle": ("an angle", "angles"),
    "strain_rate": ("a strain rate", "strain rates"),
    "dimensionless": ("a number", "numbers"),
}

SI_UNIT = {dim: (next(iter(table)) if table else "") for dim, table in UNITS.items()}

# every known unit -> its dimension; used to say what a misplaced unit measures
_ALL_UNITS = {unit: dim for dim, table in UNITS.items() for unit in table}
_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_NUMBER_THEN_UNIT = re.compile(rf"^({_NUMBER})(\S+)$")


class UnitError(ValueError):
    """A value that cannot be read as the expected quantity; str() is the full explanation."""


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def split_unit(text: str) -> tuple[list[str], str | None]:
    """Split "0 0 -3.1 mm" into (['0', '0', '-3.1'], 'mm'); the unit is None when absent.

    Numbers may be separated by blanks or commas. The unit, if any, is the last token, or the
    non-numeric tail of the last token ("3.1mm").
    """
    tokens = text.replace(",", " ").split()
    if not tokens or _is_number(tokens[-1]):
        return tokens, None
    last = tokens[-1]
    if last in _ALL_UNITS:
        return tokens[:-1], last                     # "3.1 mm", "1e4 1/s"
    match = _NUMBER_THEN_UNIT.match(last)
    if match:
        return tokens[:-1] + [match.group(1)], match.group(2)   # "3.1mm"
    if len(tokens) > 1 and all(_is_number(t) for t in tokens[:-1]):
        return tokens[:-1], last                     # numbers, then an unknown unit
    return tokens, None                              # not numbers: reported as such


def _unit_factor(unit: str | None, dimension: str, expected: str, text: str) -> tuple:
    """(multiplier, divisor) that convert numbers written in `unit` to SI, or UnitError."""
    if unit is None:
        return (1, 1)
    table = UNITS[dimension]
    if unit in table:
        return table[unit]
    got = f"expected {expected}, got '{text.strip()}'"
    if unit in _ALL_UNITS:
        other = _ALL_UNITS[unit]
        if dimension == "dimensionless":
            raise UnitError(f"{got} (a plain number takes no unit; '{unit}' is a unit of {other})")
        raise UnitError(f"{got} ('{unit}' is a unit of {other.replace('_', ' ')})")
    valid = list(table)
    if not valid:
        raise UnitError(f"{got} (a plain number takes no unit)")
    close = [u for u in valid if u.lower() == unit.lower()]
    close = close or difflib.get_close_matches(unit, valid, n=1, cutoff=0.5)
    hint = f"; did you mean '{close[0]}'?" if close else f"; valid units: {', '.join(valid)}"
    raise UnitError(f"{got} (unknown unit '{unit}'{hint})")


def parse_numbers(text: str, dimension: str, count: int | None = None,
                  expected: str | None = None) -> list[float]:
    """Read `count` numbers (any count if None) with an optional common unit, in SI units.

    `expected` is how the message names what was expected (default from `dimension`).
    Raises UnitError with the message "expected <what>, got '<text>' (<why>)".
    """
    if dimension not in UNITS:
        raise KeyError(f"unknown dimension {dimension!r}")
    singular, plural = DIMENSION_WORDS[dimension]
    if expected is None:
        expected = singular if count == 1 else (f"{count} {plural}" if count else plural)
    got = f"expected {expected}, got '{text.strip()}'"
    tokens, unit = split_unit(text)
    multiplier, divisor = _unit_factor(unit, dimension, expected, text)
    values = []
    for token in tokens:
        try:
            values.append(float(token))
        except ValueError:
            raise UnitError(f"{got} ('{token}' is not a number)") from None
    if not values:
        raise UnitError(f"{got} (no number)")
    if count is not None and len(values) != count:
        raise UnitError(f"{got} ({len(values)} numbers instead of {count})")
    if any(math.isnan(v) for v in values):
        raise UnitError(f"{got} (NaN is not a value)")
    return [v * multiplier / divisor for v in values]


def parse_quantity(text: str, dimension: str) -> float:
    """One number with an optional unit, in SI: parse_quantity("6.2 mm", "length") == 0.0062."""
    return parse_numbers(text, dimension, 1)[0]


def parse_vector(text: str, dimension: str, count: int = 3) -> tuple:
    """`count` numbers sharing one unit: parse_vector("0 0 -1150 m/s", "velocity")."""
    return tuple(parse_numbers(text, dimension, count))


def format_quantity(value, dimension: str) -> str:
    """Write a SI value (number or sequence) so that parse_numbers reads back the same floats."""
    values = value if isinstance(value, (tuple, list)) else (value,)
    numbers = " ".join(repr(float(v)) for v in values)
    unit = SI_UNIT[dimension]
    return f"{numbers} {unit}" if unit else numbers


def parse_length_option(text, option: str):
    """A command-line length such as '0.5 mm' in metres (None stays None); an InputError naming
    `option` when it is not a length."""
    if text is None:
        return None
    try:
        return parse_quantity(text, "length")
    except ValueError as error:   # UnitError and a bad number
        raise InputError([f"{option}: expected a length such as '0.5 mm', got '{text}' ({error})"])
