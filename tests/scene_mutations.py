"""Mutated bundled scenes for the scene-reader fuzzing (tests/test_scene_fuzz.py and
tools/fuzz_scenes.py share this one home of the strategies).

A case is one of the files in scenes/ changed by one to three mutations: an attribute value
replaced (junk, another unit, 1e308, 1e400, nan, inf, negative, zero, empty, a scaled number),
an attribute or element renamed, deleted, duplicated or moved into another element, a DOCTYPE
with entity declarations inserted (internal, external SYSTEM "file:///etc/passwd", billion
laughs), raw bytes spliced in, or the file cut at a random byte.

`outcome(case, ...)` loads a case and classifies what happened:
- "valid": a SceneDescription (and its resolved XML reads back as a scene);
- "input error": InputError whose every message starts with "file:line: ";
- "too large to fill": (full load only) valid when checked, but its lattices would hold more
  candidate points than `FILL_LIMIT`, so the particles are not generated;
- "other": anything else (another exception, a message without file:line, a case running past
  `CASE_TIMEOUT_S`): a bug in the scene reader.
"""
from __future__ import annotations

import math
import re
import signal
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

from taichi_sph.scene import geometry
from taichi_sph.errors import InputError
from taichi_sph.scene.reader import load_scene_string
from taichi_sph.scene.elements import build_primitive, check_node
from taichi_sph.scene.schema import ELEMENTS
from taichi_sph.scene.xml_tree import Problems, parse_xml
from taichi_sph.scene.units import UNITS

SCENES_DIR = Path(__file__).resolve().parents[1] / "scenes"
SCENE_TEXTS = {path.stem: path.read_text(encoding="utf-8")
               for path in sorted(SCENES_DIR.glob("*.xml"))}
COARSENING = 6.0           # full load: every body's dx = COARSENING x the scene's first dx
FILL_LIMIT = 400_000       # full load: most lattice candidate points generated for one case
CASE_TIMEOUT_S = 10.0      # one case running longer is a hang

OUTCOMES = ("valid", "input error", "too large to fill", "other")


@dataclass
class Case:
    scene: str             # stem of the bundled scene it was made from
    data: bytes            # the mutated file
    steps: tuple           # what was done to it, one line per mutation

    @property
    def source(self) -> str:
        return f"fuzz/{self.scene}.xml"

    def __repr__(self):      # what hypothesis prints for a failing case
        data = self.data if len(self.data) < 400 else self.data[:400] + b"..."
        return f"Case({self.scene!r}, steps={list(self.steps)!r}, {len(self.data)} bytes: {data!r})"


# ---------------------------------------------------------------- where things are in the text

_COMMENT = re.compile(r"<!--.*?-->", re.S)
_ATTRIBUTE = re.compile(r"(?<=\s)([A-Za-z_][\w:.-]*)(\s*=\s*\")([^\"<]*)\"")
_START_TAG = re.compile(r"<([A-Za-z_][\w:.-]*)")


def _outside_comments(text: str, matches) -> list:
    comments = [m.span() for m in _COMMENT.finditer(text)]
    return [m for m in matches if not any(a <= m.start() < b for a, b in comments)]


def attribute_matches(text: str) -> list:
    """Every name="value" outside comments (the XML declaration's too)."""
    return _outside_comments(text, _ATTRIBUTE.finditer(text))


def element_spans(text: str) -> list:
    """(tag, start, end of the start tag, end of the element) of every element; the element
    ends at the first matching end tag (the bundled scenes do not nest a tag in itself)."""
    spans = []
    for match in _outside_comments(text, _START_TAG.finditer(text)):
        tag_end = text.find(">", match.end())
        if tag_end < 0:
            continue
        tag_end += 1
        if text[tag_end - 2] == "/":
            spans.append((match.group(1), match.start(), tag_end, tag_end))
            continue
        close = text.find(f"</{match.group(1)}>", tag_end)
        if close >= 0:
            spans.append((match.group(1), match.start(), tag_end, close + len(match.group(1)) + 3))
    return spans


def _escape(value: str) -> str:
    return value.replace("&", "&amp;").replace("<", "&lt;").replace('"', "&quot;")


# ---------------------------------------------------------------- replacement values

ATTRIBUTE_NAMES = sorted({name for spec in ELEMENTS.values() for name in spec.attributes})
TAGS = sorted(ELEMENTS)
CHOICE_WORDS = sorted({word for spec in ELEMENTS.values() for attr in spec.attributes.values()
                       for word in attr.choices})
ALL_UNITS = sorted({unit for table in UNITS.values() for unit in table})
ODD_UNITS = ["MM", "mm mm", "m/s/s", "µ", "%", "°C", "kg/m", "1/s/s", "Pa·s", "e3", "mm;"]
EDGE_NUMBERS = ["1e308", "-1e308", "1e400", "-1e400", "1.8e308", "nan", "NaN", "-nan", "inf",
                "-inf", "Infinity", "+inf", "0", "-0", "0.0", "-1", "-1e-300", "1e-320",
                "5e-324", "", " ", "99999999999999999999999999", "-9999999999999", "0x10",
                "1_000", "1e", ".", "+", "--1", "1..2", "1e-400", "2147483648",
                "9223372036854775808", "1e308 1e308 1e308", "nan nan nan", "inf 0 0",
                "0 0 0", "1e-200 0 0", "1e308 1e308 0", "1,2,3", ";", "1;2"]


def _numbers_of(value: str) -> list:
    return re.findall(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", value)


@st.composite
def replacement_value(draw, original: str) -> str:
    """A new attribute value, mostly derived from the original one."""
    numbers = _numbers_of(original)
    unit = original.split()[-1] if original.split() and not _numbers_of(original.split()[-1]) \
        else ""
    kind = draw(st.sampled_from(["edge", "edge in place", "edge everywhere", "unit", "scaled", "plausible",
                                 "plausible", "float", "integer", "choice", "junk", "count"]))
    if kind == "edge":
        return draw(st.sampled_from(EDGE_NUMBERS))
    if kind == "edge in place" and numbers:
        index = draw(st.integers(0, len(numbers) - 1))
        edge = draw(st.sampled_from(EDGE_NUMBERS))
        return " ".join(edge if i == index else n for i, n in enumerate(numbers)) + \
            (f" {unit}" if unit else "")
    if kind == "edge everywhere" and numbers:     # e.g. a normal "1e308 1e308 1e308"
        edge = draw(st.sampled_from([n for n in EDGE_NUMBERS if n and " " not in n]))
        return " ".join(edge for _ in numbers) + (f" {unit}" if unit else "")
    if kind == "unit" and numbers:
        new_unit = draw(st.sampled_from(ALL_UNITS + ODD_UNITS + [""]))
        glue = draw(st.sampled_from([" ", ""]))
        return " ".join(numbers) + glue + new_unit
    if kind == "scaled" and numbers:
        factor = draw(st.sampled_from([1e-300, 1e-9, 1e-3, -1.0, 1e3, 1e9, 1e300]))
        return " ".join(repr(float(n) * factor) for n in numbers) + (f" {unit}" if unit else "")
    if kind == "plausible" and numbers:       # often still a valid scene
        factors = draw(st.lists(st.floats(0.2, 5.0), min_size=len(numbers),
                                max_size=len(numbers)))
        return " ".join(f"{float(n) * f:.4g}" for n, f in zip(numbers, factors)) + \
            (f" {unit}" if unit else "")
    if kind == "float":
        count = draw(st.integers(1, 4))
        values = draw(st.lists(st.floats(allow_nan=True, allow_infinity=True),
                               min_size=count, max_size=count))
        return " ".join(repr(v) for v in values) + draw(st.sampled_from(["", " m", " mm", " K"]))
    if kind == "integer":
        return str(draw(st.integers(-10**30, 10**30)))
    if kind == "choice":
        return draw(st.sampled_from(CHOICE_WORDS + ["true", "false", "yes", "2"]))
    if kind == "count" and numbers:
        extra = draw(st.sampled_from(["drop", "append"]))
        kept = numbers[:-1] if extra == "drop" else numbers + ["1"]
        return " ".join(kept) + (f" {unit}" if unit else "")
    return draw(st.text(max_size=24))


_NAME_CHARS = st.characters(whitelist_categories=("Ll", "Lu", "Nd"), whitelist_characters="_-.")
_XML_NAMES = st.from_regex(r"\A[A-Za-z_][A-Za-z0-9_.-]{0,12}\Z")
new_name = st.one_of(st.sampled_from(ATTRIBUTE_NAMES + TAGS), _XML_NAMES,
                     st.text(_NAME_CHARS, max_size=8), st.text(max_size=6))


# ---------------------------------------------------------------- mutations (text -> text)

class _NoTarget(Exception):
    """The text has nothing this mutation works on (an earlier mutation removed it)."""


def _pick(draw, items):
    if not items:
        raise _NoTarget
    return draw(st.sampled_from(items))     # uniform (st.integers favours the ends)


def replace_value(draw, text):
    matches = attribute_matches(text)
    m = _pick(draw, matches)
    value = draw(replacement_value(m.group(3)))
    return (text[:m.start(3)] + _escape(value) + text[m.end(3):],
            f"{m.group(1)}={value!r} (was {m.group(3)!r})")


def rename_attribute(draw, text):
    m = _pick(draw, attribute_matches(text))
    name = draw(new_name)
    return text[:m.start(1)] + name + text[m.end(1):], f"attribute {m.group(1)} -> {name!r}"


def delete_attribute(draw, text):
    m = _pick(draw, attribute_matches(text))
    return text[:m.start()] + text[m.end():], f"delete attribute {m.group(1)}"


SAMPLE_VALUES = ["1", "0", "2", "true", "false", "1 0 0", "0 0 1", "1 1 0", "2 mm", "1 1 1 mm",
                 "0.5", "1 GPa", "100 K", "1 us", "3 3 3", "line", "density pressure"]


def add_attribute(draw, text):
    """A known attribute (of that element, mostly) added to a start tag, with some value."""
    tag, start, tag_end, _ = _pick(draw, element_spans(text))
    known = sorted(ELEMENTS[tag].attributes) if tag in ELEMENTS else ATTRIBUTE_NAMES
    name = draw(st.sampled_from(known) if draw(st.booleans()) else st.sampled_from(
        ATTRIBUTE_NAMES))
    value = draw(st.one_of(st.sampled_from(SAMPLE_VALUES),
                           replacement_value(draw(st.sampled_from(SAMPLE_VALUES)))))
    at = start + 1 + len(tag)
    return text[:at] + f' {name}="{_escape(value)}"' + text[at:], f"add {tag} {name}={value!r}"


def rename_element(draw, text):
    tag, start, tag_end, end = _pick(draw, element_spans(text))
    name = draw(new_name)
    if end > tag_end:                           # rename the end tag too
        text = text[:end - len(tag) - 3] + f"</{name}>" + text[end:]
    return text[:start + 1] + name + text[start + 1 + len(tag):], f"element {tag} -> {name!r}"


def delete_element(draw, text):
    tag, start, _, end = _pick(draw, element_spans(text))
    return text[:start] + text[end:], f"delete element {tag}"


def duplicate_element(draw, text):
    tag, start, _, end = _pick(draw, element_spans(text))
    return text[:end] + "\n" + text[start:end] + text[end:], f"duplicate element {tag}"


def move_element(draw, text):
    """Copy an element into another one (right after the other's start tag)."""
    spans = element_spans(text)
    tag, start, _, end = _pick(draw, spans)
    parents = [s for s in spans if s[3] > s[2]]
    host, _, host_tag_end, _ = _pick(draw, parents)
    return (text[:host_tag_end] + text[start:end] + text[host_tag_end:],
            f"copy element {tag} into {host}")


_LAUGHS = "".join(f'<!ENTITY lol{i} "{f"&lol{i - 1};" * 10}">' for i in range(1, 10))
DOCTYPES = {
    "internal entity": '<!DOCTYPE scene [<!ENTITY v "0.3 mm">]>',
    "external entity": '<!DOCTYPE scene [<!ENTITY v SYSTEM "file:///etc/passwd">]>',
    "billion laughs": f'<!DOCTYPE scene [<!ENTITY lol0 "lol">{_LAUGHS}]>',
    "quadratic blowup": f'<!DOCTYPE scene [<!ENTITY v "{"x" * 10000}">]>',
    "parameter entity": '<!DOCTYPE scene [<!ENTITY % p SYSTEM "file:///etc/passwd"> %p;]>',
    "external subset": '<!DOCTYPE scene SYSTEM "file:///etc/passwd">',
    "bare doctype": "<!DOCTYPE scene>",
}
ENTITY_REFERENCES = ["&v;", "&lol9;", "&undefined;", "&amp;", "&#x41;", "&#0;", "&#xD800;",
                     "&", "&v"]


def insert_doctype(draw, text):
    """A DOCTYPE after the XML declaration (or first), its entity used in a value or as text."""
    name = draw(st.sampled_from(sorted(DOCTYPES)))
    declaration_end = text.find("?>") + 2 if text.startswith("<?xml") else 0
    text = text[:declaration_end] + "\n" + DOCTYPES[name] + text[declaration_end:]
    reference = draw(st.sampled_from(ENTITY_REFERENCES))
    where = draw(st.sampled_from(["value", "content"]))
    if where == "value" and attribute_matches(text):
        m = _pick(draw, attribute_matches(text))
        text = text[:m.start(3)] + reference + text[m.end(3):]
    else:
        spans = [s for s in element_spans(text) if s[3] > s[2]]
        if spans:
            _, _, tag_end, _ = _pick(draw, spans)
            text = text[:tag_end] + reference + text[tag_end:]
    return text, f"DOCTYPE {name}, {reference} in {where}"


def reference_entity(draw, text):
    """An entity or character reference without any DOCTYPE."""
    m = _pick(draw, attribute_matches(text))
    reference = draw(st.sampled_from(ENTITY_REFERENCES))
    return text[:m.start(3)] + reference + text[m.end(3):], f"{m.group(1)}={reference!r}"


MUTATIONS = (replace_value, replace_value, replace_value, add_attribute, add_attribute,
             rename_attribute, delete_attribute,
             rename_element, delete_element, duplicate_element, move_element, insert_doctype,
             reference_entity)


def _splice_bytes(draw, data: bytes):
    where = draw(st.sampled_from(range(len(data) + 1)))
    junk = draw(st.one_of(st.binary(min_size=1, max_size=8),
                          st.sampled_from([b"<", b">", b"&", b'"', b"]]>", b"<!--", b"\x00",
                                           b"\xff\xfe", b"\xc3", b"\xed\xa0\x80"])))
    return data[:where] + junk + data[where:], f"insert bytes {junk!r} at {where}"


@st.composite
def scene_cases(draw) -> Case:
    """A bundled scene with one to three mutations, maybe byte-spliced or truncated."""
    scene = draw(st.sampled_from(sorted(SCENE_TEXTS)))
    text, steps = SCENE_TEXTS[scene], []
    for _ in range(draw(st.sampled_from([1, 1, 1, 2, 3]))):
        mutation = draw(st.sampled_from(MUTATIONS))
        try:
            text, step = mutation(draw, text)
        except _NoTarget:
            step = "nothing to work on"
        steps.append(f"{mutation.__name__}: {step}")
    data = text.encode("utf-8")
    ending = draw(st.sampled_from(["none"] * 6 + ["splice", "truncate"]))
    if ending == "splice":
        data, step = _splice_bytes(draw, data)
        steps.append(step)
    elif ending == "truncate":
        cut = draw(st.sampled_from(range(len(data) + 1)))
        data = data[:cut]
        steps.append(f"truncate at byte {cut}")
    return Case(scene, data, tuple(steps))


# ---------------------------------------------------------------- loading a case

class CaseTimeout(Exception):
    """A case ran past CASE_TIMEOUT_S."""


def _on_alarm(signum, frame):
    raise CaseTimeout(f"still running after {CASE_TIMEOUT_S} s")


def coarse_dx(scene: str) -> float:
    """dx of the full-load stage: COARSENING times the first dx of the unmutated scene."""
    first = load_scene_string(SCENE_TEXTS[scene], generate=False).bodies[0].dx
    return COARSENING * first


def lattice_candidates(resolved_xml: str, dx: float) -> float:
    """Lattice points that filling every body of a (resolved, valid) scene at dx would test:
    the bounding box of each body in lattice steps (world axes, so an upper bound)."""
    root = parse_xml(resolved_xml, "<resolved>")
    problems = Problems("<resolved>")
    total = 0.0
    for body in root.children_named("body"):
        primitives = [build_primitive(child, check_node(child, problems), problems, index == 0)
                      for index, child in enumerate(body.children)]
        low, high = geometry.body_bounds(primitives)
        total += math.prod(float(h - l) / dx + 2.0 for l, h in zip(low, high))
    return total


def check_error_messages(error: InputError, source: str) -> list:
    """The messages of `error` that do not start with "source:line: "."""
    where = re.compile(re.escape(source) + r":[1-9]\d*: ")
    return [m for m in error.messages if not where.match(m)] or \
        ([] if error.messages else ["(no message)"])


def broken_promises(scene) -> list:
    """What a valid SceneDescription promises but `scene` breaks (empty when sound)."""
    found = []
    for boundary in scene.boundaries:
        if not abs(math.hypot(*boundary.normal) - 1.0) < 1e-9:
            found.append(f"boundary normal {boundary.normal} is not a unit vector")
    for body in scene.bodies:
        if not (0.0 < body.dx < math.inf):
            found.append(f"body {body.name}: dx {body.dx!r}")
        if not all(math.isfinite(v) for v in body.velocity):
            found.append(f"body {body.name}: velocity {body.velocity!r}")
        if len(body.positions) and not bool(np.all(np.isfinite(body.positions))):
            found.append(f"body {body.name}: positions not finite")
    return found


def _valid(scene) -> tuple:
    broken = broken_promises(scene)
    return ("other", "valid, but " + "; ".join(broken)) if broken else ("valid", "")


def _load(case: Case, full: bool) -> tuple:
    if not full:
        scene = load_scene_string(case.data, case.source, generate=False)
        load_scene_string(scene.resolved_xml, case.source + " (resolved)", generate=False)
        return _valid(scene)
    dx = coarse_dx(case.scene)
    checked = load_scene_string(case.data, case.source, dx=dx, generate=False)
    candidates = lattice_candidates(checked.resolved_xml, dx)
    if not candidates <= FILL_LIMIT:
        return "too large to fill", f"{candidates:.3g} lattice candidates"
    return _valid(load_scene_string(case.data, case.source, dx=dx, generate=True))


def outcome(case: Case, full: bool = False) -> tuple:
    """(one of OUTCOMES, detail). full: fill the bodies with particles (every body's dx set to
    coarse_dx, so a mutated dx attribute does not matter there)."""
    previous = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, CASE_TIMEOUT_S)
    try:
        result, detail = _load(case, full)
        if result != "input error" and b"<!DOCTYPE" in case.data:
            return "other", f"{result}, but the file has a DOCTYPE (it must be refused)"
        return result, detail
    except InputError as error:
        bad = check_error_messages(error, case.source)
        if bad:
            return "other", f"InputError message without {case.source}:line: {bad[0]!r}"
        return "input error", error.messages[0]
    except Exception as error:          # noqa: BLE001 - every other exception is the finding
        return "other", "".join(traceback.format_exception_only(type(error), error)).strip() \
            + "\n" + "".join(traceback.format_tb(error.__traceback__)[-3:])
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
