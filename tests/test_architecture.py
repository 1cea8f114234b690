"""The layout rules, checked on the source: the package's levels (LEVELS: scene -> solver ->
output -> run -> jobs -> command line) with no import from a level above; the public API from
the package root without starting Taichi; no import cycles between the package's modules; no
module importing another's private names; modules of at most ~400 lines and functions of at
most 80 lines (but LONG_FUNCTIONS), the same sizes for the scripts in tools/ and validation/;
and no ti.kernel or ti.func of more than 20 parameters (the particle side, the pair and the
array groups travel as named structs and argument packs)."""
import ast
import functools
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "taichi_sph"
MODULE_LINES = 420        # "no module past ~400 lines" (DEVELOPERS.md)
FUNCTION_LINES = 80
# the functions allowed past FUNCTION_LINES, each with why it stays one function
LONG_FUNCTIONS = {
    "taichi_sph.solver.pair_loop._visit":
        "the batched and the direct traversal must visit the same pairs",
    "taichi_sph.solver.pair_loop.compute_rates":
        "a particle's own pairs, its mirror images' and the finishing of its rates in one pass "
        "over its neighbours",
}
KERNEL_PARAMETERS = 20


@functools.lru_cache(maxsize=1)
def modules() -> dict:
    """'taichi_sph.x.y' -> (path, parsed tree) of every module of the package."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        name = ".".join(("taichi_sph",) + path.relative_to(PACKAGE).with_suffix("").parts)
        found[name.removesuffix(".__init__")] = (path, ast.parse(path.read_text()))
    return found


def imports(tree, names) -> list:
    """(line, module imported, imported name or None) of every import of the package's modules
    in `tree` (at any depth: lazy imports count)."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and \
                node.module.startswith("taichi_sph"):
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                found.append((node.lineno, full if full in names else node.module,
                              None if full in names else alias.name))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name, None) for a in node.names
                      if a.name.startswith("taichi_sph")]
    return found


def test_the_api_is_importable_from_the_package_without_starting_taichi():
    code = ("import sys, taichi_sph; from taichi_sph import load_scene, SceneDescription; "
            "assert 'taichi' not in sys.modules, 'importing the API started Taichi'; "
            "from taichi_sph import Simulation; assert 'taichi' in sys.modules; "
            "print(sorted(taichi_sph.__all__))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=PACKAGE.parent)
    assert result.returncode == 0, result.stderr
    assert "Simulation" in result.stdout and "load_scene" in result.stdout


# The package's levels, lowest first: scene -> solver -> output -> run -> jobs, under the
# command line. A module may import from its own level and the levels below it, never from one
# above (at module level or inside a function). Each module's level is that of the longest
# prefix below that names it; a module no prefix names fails the test until it is placed.
LEVELS = (
    # the version (output.provenance reads it) and the error types; the root's public API
    # (`taichi_sph.run`, `Simulation`, ...) is resolved by importlib on first use, not imported
    ("base", ("taichi_sph", "taichi_sph.errors")),
    ("scene", ("taichi_sph.scene",)),
    ("solver", ("taichi_sph.solver",)),
    ("output", ("taichi_sph.output",)),
    # one run: its loop, control and analysis; a decomposed run's processes; the benchmark's runs
    ("run", ("taichi_sph.runs", "taichi_sph.parallel", "taichi_sph.bench")),
    ("jobs", ("taichi_sph.jobs",)),  # campaigns of runs: sweeps, the ballistic limit
    # the front ends: the command line and the live window
    ("command line", ("taichi_sph.__main__", "taichi_sph.cli", "taichi_sph.gui")),
)


def level_of(module: str):
    """(index, name) of the level of `module`, or None when no prefix of LEVELS names it."""
    matches = [(len(prefix), index, name) for index, (name, prefixes) in enumerate(LEVELS)
               for prefix in prefixes
               if module == prefix or (prefix != "taichi_sph" and module.startswith(prefix + "."))]
    return max(matches)[1:] if matches else None


def imported_modules(module: str, path: Path, tree, names) -> list:
    """(line, module) of every import of a package module in `tree`, at any depth, relative
    imports resolved; `from package import name` counts as the module package.name when that
    is a module, else as the package."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            if base.split(".")[0] == "taichi_sph":
                found += [(node.lineno, f"{base}.{alias.name}" if f"{base}.{alias.name}" in names
                           else base) for alias in node.names]
        elif isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names
                      if alias.name.split(".")[0] == "taichi_sph"]
    return found


def test_every_module_has_a_level():
    unplaced = sorted(name for name in modules() if level_of(name) is None)
    assert not unplaced, f"modules no level of LEVELS names: {unplaced}"


def test_no_import_runs_back_up_a_level():
    """scene -> solver -> output -> run -> jobs -> command line: no module imports from a
    level above its own, lazily or not."""
    found = modules()
    upward = []
    for module, (path, tree) in found.items():
        own = level_of(module)
        for line, target in imported_modules(module, path, tree, found):
            theirs = level_of(target)
            if own is not None and theirs is not None and theirs[0] > own[0]:
                upward.append(f"{path.relative_to(PACKAGE.parent)}:{line} ({own[1]}) imports "
                              f"{target} ({theirs[1]})")
    assert not upward, "imports that run back up a level: " + "; ".join(upward)


def test_no_import_cycles():
    found = modules()
    graph = {name: {target for _, target, _ in imports(tree, found)
                    if target in found and target not in (name, "taichi_sph")}
             for name, (_, tree) in found.items()}
    state, cycles = {}, []

    def visit(node, path):
        state[node] = "open"
        for target in sorted(graph[node]):
            if state.get(target) == "open":
                cycles.append(path[path.index(target):] + [target])
            elif target not in state:
                visit(target, path + [target])
        state[node] = "done"
    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_no_module_imports_another_modules_private_names():
    found = modules()
    offences = [f"{path.name}:{line}: {name} from {target}"
                for module, (path, tree) in found.items()
                for line, target, name in imports(tree, found)
                if name is not None and name.startswith("_") and target != module]
    assert not offences, offences


def assert_sizes(path: Path, tree, allowed=()):
    """At most MODULE_LINES lines in the module, FUNCTION_LINES in each function but those
    named in `allowed`."""
    shown = path.relative_to(PACKAGE.parent)
    lines = len(path.read_text().splitlines())
    assert lines <= MODULE_LINES, f"{shown}: {lines} lines"
    long = [f"{node.name} ({node.end_lineno - node.lineno + 1} lines)" for node in ast.walk(tree)
            if isinstance(node, ast.FunctionDef) and node.end_lineno - node.lineno + 1 > FUNCTION_LINES
            and node.name not in allowed]
    assert not long, f"{shown}: {', '.join(long)}"


def test_every_long_function_allowed_is_still_there_and_long():
    lengths = {f"{module}.{node.name}": node.end_lineno - node.lineno + 1
               for module, (_, tree) in modules().items() for node in ast.walk(tree)
               if isinstance(node, ast.FunctionDef)}
    stale = [name for name in LONG_FUNCTIONS if lengths.get(name, 0) <= FUNCTION_LINES]
    assert not stale, f"LONG_FUNCTIONS names functions that are gone or short now: {stale}"


@pytest.mark.parametrize("name", sorted(modules()))
def test_module_and_function_sizes(name):
    path, tree = modules()[name]
    assert_sizes(path, tree, {long.rpartition(".")[2] for long in LONG_FUNCTIONS
                              if long.rpartition(".")[0] == name})



def taichi_functions(tree):
    """Every function of `tree` decorated as a ti.kernel or ti.func."""
    return [node for node in ast.walk(tree) if isinstance(node, ast.FunctionDef) and
            any(ast.unparse(d) in ("ti.kernel", "ti.func") for d in node.decorator_list)]


def test_no_kernel_or_taichi_function_takes_more_than_20_parameters():
    found = [f"{path.relative_to(PACKAGE.parent)}:{node.lineno} {node.name} "
             f"({len(node.args.args)})"
             for path, tree in modules().values() for node in taichi_functions(tree)
             if len(node.args.args) > KERNEL_PARAMETERS]
    assert not found, ", ".join(found)
    assert sum(len(taichi_functions(tree)) for _, tree in modules().values()) > 50  # it sees them


SCRIPTS = sorted(path for folder in ("tools", "validation")
                 for path in (PACKAGE.parent / folder).rglob("*.py"))


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: str(p.relative_to(PACKAGE.parent)))
def test_script_sizes(path):
    """The same limits for the scripts beside the package (tools/, validation/): a campaign or
    a figure script is read and extended like the package, so it is split the same way."""
    assert_sizes(path, ast.parse(path.read_text()))

def test_every_import_of_the_package_in_the_repository_resolves():
    """Scripts outside the package (tests, tools, validation) name modules that exist: a
    static check, so that a lazy import inside a function cannot rot unseen."""
    import importlib
    repository = PACKAGE.parent
    missing = []
    for folder in ("taichi_sph", "tests", "tools", "validation"):
        for path in sorted((repository / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and \
                        node.module.startswith("taichi_sph"):
                    module = importlib.import_module(node.module)
                    for alias in node.names:
                        if hasattr(module, alias.name):
                            continue
                        try:
                            importlib.import_module(f"{node.module}.{alias.name}")
                        except ImportError:
                            missing.append(f"{path.relative_to(repository)}:{node.lineno}: "
                                           f"{node.module}.{alias.name}")
                elif isinstance(node, ast.Import):
                    for alias in node.names:
                        if alias.name.startswith("taichi_sph"):
                            importlib.import_module(alias.name)
    assert not missing, missing
