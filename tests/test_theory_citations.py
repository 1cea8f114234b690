"""Citations of the theory manual point at sections it has.

Docstrings and documents cite docs/theory.md as `theory.md §N` or `theory.md §N.M` (also a list
after one name: `theory.md §5.2, §5.5`). Every section cited in the Python files of
taichi_sph/, validation/, tools/ and tests/, in the pages under docs/ (docs/studies/ included)
other than theory.md itself, and in README.md must have a heading in docs/theory.md
(`## N. Title` or `### N.M Title`); and every section that docs/theory_sections.json maps a
physics.md section to (or refines it to) must be one. Plain text only: no Taichi.
"""
import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
THEORY = ROOT / "docs" / "theory.md"
MAPPING = ROOT / "docs" / "theory_sections.json"
SOURCES = ("taichi_sph", "validation", "tools", "tests")
THIS_FILE = Path(__file__).resolve()   # its sample cites missing sections on purpose

_HEADING = re.compile(r"^(?:## (\d+)\.|### (\d+\.\d+)) ", re.MULTILINE)
_SECTION = r"§\s?\d+(?:\.\d+)?"
# `theory.md` then one or more sections, separated by commas, semicolons, "and" or "or"
_CITATION = re.compile(r"theory\.md,?\s*(" + _SECTION + r"(?:\s*(?:,|;|and|or)\s*" + _SECTION
                       + r")*)")
_NUMBER = re.compile(r"§\s?(\d+(?:\.\d+)?)")


def headings(text: str) -> set:
    """The section numbers ("5", "5.2") of the headings of a theory manual."""
    return {top or sub for top, sub in _HEADING.findall(text)}


def citations(text: str):
    """(line number, section) of every `theory.md §...` citation in `text`; a citation may break
    across a line (a docstring's wrap), and counts on the line where it starts."""
    for match in _CITATION.finditer(text):
        line = text.count("\n", 0, match.start()) + 1
        for number in _NUMBER.findall(match.group(1)):
            yield line, number


def cited_files():
    """The files whose citations are checked."""
    for folder in SOURCES:
        yield from sorted(path for path in (ROOT / folder).rglob("*.py") if path != THIS_FILE)
    yield from sorted(path for path in (ROOT / "docs").rglob("*.md") if path != THEORY)
    yield ROOT / "README.md"


def missing_sections(paths, known: set) -> list:
    """'path:line: theory.md §N' for every citation in `paths` of a section not in `known`."""
    problems = []
    for path in paths:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
        for line, number in citations(text):
            if number not in known:
                shown = Path(path).relative_to(ROOT) if Path(path).is_relative_to(ROOT) else path
                problems.append(f"{shown}:{line}: theory.md §{number}")
    return problems


def test_every_cited_section_of_the_theory_manual_exists():
    known = headings(THEORY.read_text(encoding="utf-8"))
    problems = missing_sections(cited_files(), known)
    assert not problems, ("citations of sections docs/theory.md has no heading for:\n"
                          + "\n".join(problems))


def test_the_manual_s_own_cross_references_exist():
    """Inside docs/theory.md a bare `§N.M` is one of its own sections."""
    text = THEORY.read_text(encoding="utf-8")
    known = headings(text)
    wrong = [(text.count("\n", 0, match.start()) + 1, match.group(1))
             for match in re.finditer(_NUMBER, text) if match.group(1) not in known]
    assert not wrong, f"docs/theory.md cites its own sections it has no heading for: {wrong}"


def test_the_checked_files_include_the_tests_and_every_page_of_the_docs():
    """The scan reaches the tests, the pages under docs/ (docs/studies/ too) and the README, and
    skips only the manual itself and this file."""
    files = set(cited_files())
    assert ROOT / "tests" / "test_reconstruction.py" in files
    assert ROOT / "tests" / "mpi" / "check_parallel.py" in files
    assert ROOT / "docs" / "scene-format.md" in files and ROOT / "README.md" in files
    studies = sorted((ROOT / "docs" / "studies").glob("*.md"))
    assert studies and set(studies) <= files
    assert THEORY not in files and THIS_FILE not in files


def test_the_physics_md_mapping_points_at_sections_of_the_manual():
    known = headings(THEORY.read_text(encoding="utf-8"))
    table = json.loads(MAPPING.read_text(encoding="utf-8"))
    targets = [(source, entry["theory"]) for source, entry in table["sections"].items()]
    targets += [(source, rule["theory"]) for source, rules in table.get("refine", {}).items()
                if source.startswith("§") for rule in rules]
    wrong = [(source, target) for source, target in targets if target.lstrip("§") not in known]
    assert not wrong, f"docs/theory_sections.json maps to sections without a heading: {wrong}"
    unknown = [source for source in table.get("refine", {})
               if source.startswith("§") and source not in table["sections"]]
    assert not unknown, f"refine rules for sections the mapping lacks: {unknown}"


def test_the_check_finds_a_citation_of_a_missing_section(tmp_path):
    """The check itself: a fake citation is reported with its file and line; real ones, lists
    and a citation wrapped across lines are read as such."""
    known = headings("## 1. One\n### 1.1 Sub\n## 2. Two\n### 2.3 Three\n")
    assert known == {"1", "1.1", "2", "2.3"}
    sample = tmp_path / "sample.py"
    sample.write_text('"""A docstring (theory.md §1.1, §2.3) and theory.md §2;\n'
                      'a wrong one, theory.md §9.9, and a list theory.md §1, §7.\n'
                      'Wrapped: theory.md\n    §8."""\n', encoding="utf-8")
    problems = missing_sections([sample], known)
    assert problems == [f"{sample}:2: theory.md §9.9", f"{sample}:2: theory.md §7",
                        f"{sample}:3: theory.md §8"]
    page = tmp_path / "page.md"   # a page under docs/studies/ cites ../theory.md
    page.write_text("As ../theory.md §2.3 states; see docs/theory.md §1, and ../theory.md §4.1.\n",
                    encoding="utf-8")
    assert missing_sections([page], known) == [f"{page}:1: theory.md §4.1"]
