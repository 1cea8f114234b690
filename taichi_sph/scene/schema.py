"""The scene file format as tables: element -> attributes (kind, physical dimension, default).

This module is the single statement of which elements and attributes exist (docs/scene-format.md
describes them for people; a test checks that every name below is documented there). Values
are converted to Python (SI floats, tuples, bools, ints, strings) by `convert`.
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass

from taichi_sph.scene import description, presets
from taichi_sph.scene.shapes import SHAPES
from taichi_sph.scene.units import UnitError, format_quantity, parse_numbers


@dataclass(frozen=True)
class Attr:
    """One attribute: how to read it and what it may be.

    kind: quantity (one number) | vector (`count` numbers, one unit) | choice | bool | int |
          ints (`count` integers; count None = any) | names (blank-separated words from
          `choices`) | text (kept as written; converted later where it depends on another
          attribute). check: '' | positive | nonnegative | fraction (0..1).
    infinite_ok: 'inf' is allowed (material limits that default to infinity: "no limit")."""

    kind: str
    dimension: str = "dimensionless"
    count: int | None = 1
    required: bool = False
    choices: tuple = ()
    check: str = ""
    infinite_ok: bool = False


def Q(dimension="dimensionless", check="", required=False, infinite_ok=False):
    return Attr("quantity", dimension, 1, required, (), check, infinite_ok)


def V(dimension="dimensionless", required=False, count=3):
    return Attr("vector", dimension, count, required)


def C(choices, required=False):
    return Attr("choice", choices=tuple(choices), required=required)


BOOL = Attr("bool")
TEXT = Attr("text")
REQUIRED_TEXT = Attr("text", required=True)

SOLVER = {
    "scheme": C(description.SCHEMES), "beta": Q(check="fraction"),
    "beta_mode": C(description.BETA_MODES), "beta_min": Q(check="fraction"),
    "beta_max": Q(check="fraction"), "beta_decay": Q(check="positive"),
    "beta_gain": Q(check="nonnegative"),
    "end_time": Q("time", "positive"), "cfl": Q(check="positive"),
    "h_factor": Q(check="positive"), "integrator": C(description.INTEGRATORS),
    "precision": C(description.PRECISIONS), "artificial_stress": BOOL,
    "contact_shear_limit": BOOL, "reconstruction": C(description.RECONSTRUCTIONS),
    "gradient_correction": C(description.GRADIENT_CORRECTIONS),
    "smoothing_length": C(description.SMOOTHING_LENGTHS),
    "h_min_factor": Q(check="positive"), "h_max_factor": Q(check="positive"),
    "contact": C(description.CONTACTS), "contact_friction": Q(check="nonnegative"),
    "artificial_stress_epsilon": Q(check="nonnegative"),
    "artificial_stress_exponent": Q(check="positive"),
    "av_alpha": Q(check="nonnegative"), "av_beta": Q(check="nonnegative"),
    "fixed_dt": Q("time", "positive"), "max_steps": Attr("int", check="positive"),
    "damage_interval": Attr("int", check="positive"),
    "dt_collapse_ratio": Q(check="positive"),
    "debris_density_ratio": Q(check="nonnegative"),
    "temperature": C(description.TEMPERATURE_MODELS),
    "energy_split": C(description.ENERGY_SPLITS),
}

# the Material fields (all but name), in the order of description.Material
MATERIAL_FIELDS = {
    "density": Q("density", "positive"), "bulk_modulus": Q("pressure", "positive"),
    "eos": C(description.EOS_MODELS), "murnaghan_n": Q(check="positive"),
    "gruneisen_c0": Q("velocity", "nonnegative"), "gruneisen_s1": Q(check="nonnegative"),
    "gruneisen_gamma0": Q(check="nonnegative"),
    "tillotson_a": Q(check="nonnegative"), "tillotson_b": Q(check="nonnegative"),
    "tillotson_A": Q("pressure", "positive"), "tillotson_B": Q("pressure", "nonnegative"),
    "tillotson_E0": Q("specific_energy", "positive"),
    "tillotson_Eiv": Q("specific_energy", "positive"),
    "tillotson_Ecv": Q("specific_energy", "positive"),
    "tillotson_alpha": Q(check="nonnegative"), "tillotson_beta": Q(check="nonnegative"),
    "shear_modulus": Q("pressure", "nonnegative"),
    "strength": C(description.STRENGTH_MODELS),
    "yield_stress": Q("pressure", "positive", infinite_ok=True),
    "jc_a": Q("pressure", "nonnegative"), "jc_b": Q("pressure", "nonnegative"),
    "jc_n": Q(check="nonnegative"), "jc_c": Q(check="nonnegative"), "jc_m": Q(check="positive"),
    "jc_strain_rate_ref": Q("strain_rate", "positive"),
    "jc_rate_form": C(description.JC_RATE_FORMS),
    "melt_temperature": Q("temperature", "positive", infinite_ok=True),
    "room_temperature": Q("temperature", "positive"),
    "specific_heat": Q("specific_heat", "positive", infinite_ok=True),
    "taylor_quinney": Q(check="fraction"),
    "failure_strain": Q(infinite_ok=True),    # D1; negative for some metals (Johnson & Cook 1985)
    "spall_pressure": Q("pressure", "positive", infinite_ok=True),
    "failure_d2": Q(), "failure_d3": Q(), "failure_d4": Q(), "failure_d5": Q(),
    "failure_strain_min": Q(check="positive"),
    "failure_triaxiality_cutoff": Q(infinite_ok=True),
    "failure_length": Q("length", "nonnegative"),
    "critical_damage": Q(check="positive"),
}
MATERIAL = {"name": REQUIRED_TEXT, "preset": C(presets.PRESETS), "model": C(presets.MODELS),
            **MATERIAL_FIELDS}

BODY = {
    "name": REQUIRED_TEXT, "material": REQUIRED_TEXT, "dx": Q("length", "positive", True),
    "velocity": V("velocity"), "role": C(description.ROLES),
    "temperature": Q("temperature", "positive"),
}

PLACEMENT = {
    "center": V("length", required=True), "axis": V(), "angle": Q("angle"),
    "direction": V(), "subtract": BOOL, "intersect": BOOL, "fixed": BOOL,
}
LENGTH = Q("length", "positive", True)
PRIMITIVES = {
    "box": {"size": V("length", required=True)},
    "sphere": {"radius": LENGTH},
    "cylinder": {"radius": LENGTH, "length": LENGTH},
    "spherical_shell": {"outer_radius": LENGTH, "thickness": LENGTH},
    "capsule_shell": {"radius": LENGTH, "length": Q("length", "nonnegative", True),
                      "thickness": LENGTH, "partitions": Attr("int", check="nonnegative"),
                      "partition_thickness": Q("length", "positive")},
    "hollow_box": {"size": V("length", required=True), "wall_thickness": LENGTH,
                   "partitions": Attr("ints", count=3, check="nonnegative"),
                   "partition_thickness": Q("length", "positive")},
}
assert set(PRIMITIVES) == set(SHAPES)

BOUNDARY = {"type": C(description.BOUNDARY_TYPES, True), "point": V("length", True),
            "normal": V(required=True), "friction": Q(check="nonnegative"), "name": TEXT,
            "rule": C(description.WALL_RULES)}

OUTPUT = {"dir": TEXT, "every": Q("time", "positive"), "checkpoint_every": Q("time", "positive")}
PARTICLES = {"every": Q("time", "positive")}
FRAMES = {
    "name": TEXT, "every": Q("time", "positive"), "field": C(description.SCALAR_FIELDS),
    "range": TEXT, "width": Attr("int", check="positive"), "height": Attr("int", check="positive"),
    "camera": V("length"), "look_at": V("length"), "up": V(), "fov": Q("angle", "positive"),
    "section": V(), "section_point": V("length"), "failed": C(description.FAILED_DRAWINGS),
    "renderer": C(description.FRAME_RENDERERS),
}
SLICE = {
    "name": REQUIRED_TEXT, "type": C(description.SLICE_TYPES, True),
    "points": Attr("text", required=True),
    "resolution": Attr("ints", count=None, required=True, check="positive"),
    "fields": Attr("names", choices=description.SLICE_FIELDS, required=True),
    "every": Q("time", "positive"),
}


@dataclass(frozen=True)
class ElementSpec:
    attributes: dict
    children: tuple = ()
    unique: bool = False       # at most one such element in its parent


ELEMENTS = {
    "scene": ElementSpec({"name": TEXT}, ("solver", "material", "body", "boundary", "output")),
    "solver": ElementSpec(SOLVER, unique=True),
    "material": ElementSpec(MATERIAL),
    "body": ElementSpec(BODY, tuple(PRIMITIVES)),
    **{tag: ElementSpec({**PLACEMENT, **attrs}) for tag, attrs in PRIMITIVES.items()},
    "boundary": ElementSpec(BOUNDARY),
    "output": ElementSpec(OUTPUT, ("particles", "frames", "slice"), unique=True),
    "particles": ElementSpec(PARTICLES, unique=True),
    "frames": ElementSpec(FRAMES),
    "slice": ElementSpec(SLICE),
}
ROOT = "scene"

TRUE_WORDS, FALSE_WORDS = ("true", "on", "yes", "1"), ("false", "off", "no", "0")


def closest(word: str, candidates) -> str:
    """' (did you mean 'x'?)' for the closest candidate, or ''."""
    match = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean '{match[0]}'?)" if match else ""


def _check_range(value, check: str, shown: str):
    values = value if isinstance(value, tuple) else (value,)
    for v in values:
        if check == "positive" and not v > 0:
            raise UnitError(f"must be positive, got '{shown}'")
        if check == "nonnegative" and not v >= 0:
            raise UnitError(f"must not be negative, got '{shown}'")
        if check == "fraction" and not 0 <= v <= 1:
            raise UnitError(f"must lie between 0 and 1, got '{shown}'")


def convert(attr: Attr, text: str):
    """The Python value of an attribute's text, or UnitError with the message to show."""
    shown = text.strip()
    if attr.kind in ("quantity", "vector"):
        values = parse_numbers(text, attr.dimension, attr.count)
        if not attr.infinite_ok and any(math.isinf(v) for v in values):
            raise UnitError(f"must be finite, got '{shown}'")
        value = values[0] if attr.kind == "quantity" else tuple(values)
    elif attr.kind == "choice":
        if shown not in attr.choices:
            raise UnitError(f"unknown value '{shown}'{closest(shown, attr.choices)}; "
                            f"expected one of: {', '.join(attr.choices)}")
        return shown
    elif attr.kind == "bool":
        if shown.lower() not in TRUE_WORDS + FALSE_WORDS:
            raise UnitError(f"expected true or false, got '{shown}'")
        return shown.lower() in TRUE_WORDS
    elif attr.kind in ("int", "ints"):
        try:
            numbers = [int(token) for token in shown.replace(",", " ").split()]
        except ValueError:
            raise UnitError(f"expected {'an integer' if attr.kind == 'int' else 'integers'}, "
                            f"got '{shown}'") from None
        wanted = 1 if attr.kind == "int" else attr.count
        if not numbers or wanted is not None and len(numbers) != wanted:
            raise UnitError(f"expected {wanted or 'some'} integer{'s' * (wanted != 1)}, "
                            f"got '{shown}'")
        value = numbers[0] if attr.kind == "int" else tuple(numbers)
    elif attr.kind == "names":
        words = tuple(shown.replace(",", " ").split())
        unknown = [w for w in words if w not in attr.choices]
        if unknown or not words:
            bad = unknown[0] if unknown else ""
            raise UnitError(f"unknown name '{bad}'{closest(bad, attr.choices)}; expected "
                            f"blank-separated names from: {', '.join(attr.choices)}")
        return words
    else:
        return text
    _check_range(value, attr.check, shown)
    return value


def format_value(attr: Attr, value) -> str:
    """Text that `convert` reads back to exactly `value` (used for the resolved scene)."""
    if attr.kind in ("quantity", "vector"):
        return format_quantity(value, attr.dimension)
    if attr.kind == "bool":
        return "true" if value else "false"
    if attr.kind == "ints":
        return " ".join(str(v) for v in value)
    if attr.kind == "names":
        return " ".join(value)
    return str(value)
