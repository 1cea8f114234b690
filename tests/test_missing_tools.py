"""The rule for a test whose tool is missing (conftest.needs_tool, conftest.tool_missing): a skip
that names the package, except with CI set, where it is a failure. Checked by running pytest on
small generated test files that use the helpers, once with CI unset and once with CI=1."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent

# the repository's conftest loaded under another name, its helpers and hooks re-exported
CONFTEST = f"""import importlib.util
spec = importlib.util.spec_from_file_location("repo_conftest", {str(TESTS / "conftest.py")!r})
repo = importlib.util.module_from_spec(spec)
spec.loader.exec_module(repo)
needs_tool, tool_missing = repo.needs_tool, repo.tool_missing
pytest_configure, pytest_runtest_setup = repo.pytest_configure, repo.pytest_runtest_setup
"""

CASES = """import pytest
from conftest import needs_tool, tool_missing


@pytest.fixture
def expensive(tmp_path):
    (tmp_path / "fixture_ran").write_text("")  # must not run for a test whose tool is missing
    raise AssertionError("the fixture ran")


@needs_tool(False, "frobnicator is not installed (apt-get install frobnicator)")
def test_marked_missing(expensive):
    pass


@needs_tool(True, "present")
def test_marked_present():
    pass


def test_missing_inside_the_test():
    tool_missing("widget is not installed (pip install widget)")
"""


def _run(tmp_path, ci):
    (tmp_path / "conftest.py").write_text(CONFTEST)
    (tmp_path / "test_cases.py").write_text(CASES)
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci:
        env["CI"] = "1"
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:cacheprovider",
                             "-W", "error::pytest.PytestUnknownMarkWarning", str(tmp_path)],
                            capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)
    lines = [line for line in result.stdout.splitlines()
             if line.startswith(("PASSED", "FAILED", "ERROR", "SKIPPED"))]
    return result, lines


@pytest.mark.parametrize("ci", [False, True])
def test_a_missing_tool_skips_outside_ci_and_fails_in_ci(tmp_path, ci):
    result, lines = _run(tmp_path, ci)
    summary = result.stdout + result.stderr
    skipped = [line for line in lines if line.startswith("SKIPPED")]
    failed = [line for line in lines if line.startswith(("FAILED", "ERROR"))]
    assert any(line.startswith("PASSED") and "test_marked_present" in line for line in lines), summary
    if not ci:
        assert result.returncode == 0, summary
        assert len(skipped) == 2 and not failed, summary
        assert any("apt-get install frobnicator" in line for line in skipped), summary
        assert any("pip install widget" in line for line in skipped), summary
    else:
        assert result.returncode == 1, summary
        assert len(failed) == 2 and not skipped, summary
        assert "apt-get install frobnicator" in summary and "pip install widget" in summary
        assert any("test_marked_missing" in line for line in failed), summary
        assert any("test_missing_inside_the_test" in line for line in failed), summary
    assert "the fixture ran" not in summary  # the check comes before the test's fixtures
    assert not list(tmp_path.rglob("fixture_ran"))
