"""Every measured number the report pages quote (PAGES: docs/validation.md, and each page added
there once it follows the convention) is in a committed results file.

The convention (stated in docs/validation.md, "Where the numbers come from"): a line
`Backed by: `path@commit`, ...` opens a block that runs to the next heading or the next such
line; every number with a unit (mm, m/s, µs, GPa, MPa, %, s, K, particles, steps) in a block
must equal, to the digits quoted, a value of one of the named files (JSON under
validation/results/ or docs/results/) as committed in the named commit (git show commit:path),
scaled to that unit. A number marked `†` is exempt: the doc says it is derived or not from a
results file. Every section whose heading names results must open with such a line."""
import json
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# page: the least number of Backed-by blocks it must have
PAGES = {"docs/validation.md": 5, "docs/performance.md": 2, "docs/results.md": 6,
         "docs/studies/performance_impact_case.md": 1,
         "docs/studies/performance_pair_loop_floor.md": 1,
         "docs/studies/performance_pysph_side_by_side.md": 1,
         "docs/studies/performance_traversal.md": 1,
         "docs/studies/energy_split.md": 1,
         "docs/studies/numerics_damage_interval.md": 1,
         "docs/studies/performance_runs_against_benchmark.md": 3,
         "docs/studies/validation_taylor_anvil.md": 2,
         "docs/studies/validation_taylor_convergence.md": 1,
         "docs/studies/validation_taylor_lip.md": 2,
         "docs/studies/validation_taylor_options.md": 3,
         "docs/studies/validation_taylor_schemes.md": 3,
         "docs/studies/validation_taylor_adaptive_beta.md": 1,
         "docs/studies/validation_wave_fronts.md": 1,
         "docs/studies/validation_wave_sensitivity.md": 1,
         "docs/studies/validation_borvik_variants.md": 5}

UNIT_SCALE = {"m/s": 1.0, "mm": 1e-3, "µs": 1e-6, "GPa": 1e9, "MPa": 1e6, "%": 1e-2,
              "particles": 1.0, "steps": 1.0, "s": 1.0, "K": 1.0}
NUMBER = re.compile(r"(?<![\w./])([+\-−]?(?:[0-9]{1,3}(?: [0-9]{3})+|[0-9]+(?:\.[0-9]+)?))"
                    r" ?(m/s|mm|µs|GPa|MPa|%|particles|steps|s|K)(?![\w/])(†)?")
FILE_AT_COMMIT = re.compile(r"`((?:validation/results|docs/results)/[^`@]+\.json)@([0-9a-f]{7,40})`")
BACKED_BY = "Backed by:"


def _git(*arguments):
    return subprocess.run(["git", "-C", str(ROOT), *arguments], capture_output=True, text=True)


def _in_a_git_checkout():
    return _git("rev-parse", "HEAD").returncode == 0


def blocks(text: str) -> list:
    """[(files [(path, commit)], block text)] for each Backed-by line of the doc."""
    found, current = [], None
    for line in text.splitlines():
        if line.startswith("#"):
            current = None
        elif line.startswith(BACKED_BY):
            current = (FILE_AT_COMMIT.findall(line), [])
            found.append(current)
        elif current is not None:
            current[1].append(line)
    return [(files, "\n".join(lines)) for files, lines in found]


def quoted_numbers(text: str) -> list:
    """[(as written, value, decimals, unit)] for each unmarked number with a unit."""
    numbers = []
    for match in NUMBER.finditer(text):
        written, unit, exempt = match.groups()
        if exempt:
            continue
        digits = written.replace(" ", "").replace("−", "-")
        decimals = len(digits.split(".")[1]) if "." in digits else 0
        numbers.append((match.group(0), float(digits), decimals, unit))
    return numbers


def candidate_values(data) -> list:
    """The numbers a results file holds: scalars and records (the comparison rows), not long
    lists of numbers (profiles, front positions); of a history only its last entry; and the
    spread of each settling range."""
    values = []

    def walk(node):
        if isinstance(node, bool):
            return
        if isinstance(node, (int, float)):
            values.append(float(node))
        elif isinstance(node, dict):
            for key, value in node.items():
                if key != "history":
                    walk(value)
        elif isinstance(node, list) and (len(node) <= 3
                                         or all(isinstance(v, dict) for v in node)):
            for value in node:
                walk(value)

    walk(data)
    if not isinstance(data, dict):  # a list of records (docs/results/side_by_side_pysph.json)
        return values
    if isinstance(data.get("history"), list) and data["history"]:
        walk(data["history"][-1])
    for low, high in (data.get("settling_range") or {}).values():
        values.append(high - low)
    return values


def backs(value: float, decimals: int, unit: str, candidates) -> bool:
    """Does a candidate, in the doc's unit, round to the quoted digits?"""
    half_step = 0.5 * 10.0 ** -decimals * (1 + 1e-9)
    return any(abs(c / UNIT_SCALE[unit] - value) <= half_step for c in candidates)


def committed_file(path: str, commit: str):
    shown = _git("show", f"{commit}:{path}")
    assert shown.returncode == 0, f"{path} is not committed in {commit}: {shown.stderr.strip()}"
    assert _git("merge-base", "--is-ancestor", commit, "HEAD").returncode == 0, (
        f"{commit} is not in this branch's history")
    return json.loads(shown.stdout)


def test_number_extraction_reads_units_signs_and_the_exemption_mark():
    assert quoted_numbers("dx = 1/3 mm") == []
    numbers = quoted_numbers("L_f 17.13 mm, error +5.7 % and −0.56 %, 8 100 particles, 45 s "
                             "wall at 45 µs, 21 mm† wide, 5816.5 m/s, σ 1.3744 GPa, 543 K, "
                             "p 250.5 MPa")
    assert [(v, d, u) for _, v, d, u in numbers] == [
        (17.13, 2, "mm"), (5.7, 1, "%"), (-0.56, 2, "%"), (8100, 0, "particles"),
        (45, 0, "s"), (45, 0, "µs"), (5816.5, 1, "m/s"), (1.3744, 4, "GPa"), (543, 0, "K"),
        (250.5, 1, "MPa")]
    assert backs(45, 0, "µs", [45.2e-6]) and not backs(45, 0, "µs", [45.2])
    assert backs(17.13, 2, "mm", [0.0171337]) and not backs(17.13, 2, "mm", [0.01712])
    assert backs(-0.56, 2, "%", [-0.005569]) and not backs(-0.56, 2, "%", [0.005569])


@pytest.mark.skipif(not _in_a_git_checkout(), reason="needs the git history of the results")
@pytest.mark.parametrize("page", sorted(PAGES))
def test_every_number_in_the_results_sections_is_in_its_committed_results_file(page):
    text = (ROOT / page).read_text()
    for section in re.split(r"\n(?=#)", text):
        heading = section.splitlines()[0]
        if heading.startswith("#") and "Results" in heading:
            first = next(line for line in section.splitlines()[1:] if line.strip())
            assert first.startswith(BACKED_BY), f"{heading!r} does not open with {BACKED_BY}"
    found = blocks(text)
    assert len(found) >= PAGES[page]
    cache, unbacked = {}, []
    for files, block in found:
        assert files, f"a {BACKED_BY} line names no `path@commit`: {block[:80]!r}"
        candidates = []
        for path, commit in files:
            if (path, commit) not in cache:
                cache[path, commit] = candidate_values(committed_file(path, commit))
            candidates += cache[path, commit]
        numbers = quoted_numbers(block)
        assert numbers, f"a block with no numbers after {files}"
        unbacked += [(written, files[0][0]) for written, value, decimals, unit in numbers
                     if not backs(value, decimals, unit, candidates)]
    assert not unbacked, f"numbers in {page} not in the named results files:\n" + (
        "\n".join(f"  {w!r} (block of {p})" for w, p in unbacked))
