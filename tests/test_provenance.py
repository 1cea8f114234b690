"""What made a result (output/provenance.py): the commit of the checkout, which changes count as
other code, and the sweep's warning when it reuses a case made by other code."""
import shutil
import subprocess

import pytest

from taichi_sph.jobs import sweep
from taichi_sph.output import provenance

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")


def _git(root, *arguments):
    return subprocess.run(["git", "-C", str(root), "-c", "user.name=t", "-c", "user.email=t@t",
                           *arguments], capture_output=True, text=True, check=True).stdout.strip()


@pytest.fixture
def checkout(tmp_path):
    """A git checkout with a package file and a doc, two commits: (root, first, second), the
    second changing the package."""
    root = tmp_path / "tree"
    (root / "taichi_sph").mkdir(parents=True)
    (root / "docs").mkdir()
    _git(root, "init", "-q")
    (root / "taichi_sph" / "solver.py").write_text("x = 1\n")
    (root / "docs" / "notes.md").write_text("one\n")
    _git(root, "add", "-A")
    _git(root, "commit", "-q", "-m", "first")
    first = _git(root, "rev-parse", "HEAD")
    (root / "taichi_sph" / "solver.py").write_text("x = 2\n")
    _git(root, "commit", "-q", "-am", "second")
    return root, first, _git(root, "rev-parse", "HEAD")


def test_code_version_is_the_checkouts_commit_and_its_changes(checkout):
    root, _, second = checkout
    assert provenance.code_version(root) == {"commit": second, "uncommitted_changes": False,
                                             "changed_files": []}
    (root / "docs" / "notes.md").write_text("two\n")
    version = provenance.code_version(root)
    assert version["uncommitted_changes"] and version["changed_files"] == ["docs/notes.md"]


def test_a_folder_inside_a_checkout_is_not_that_checkout(checkout):
    """An installed package whose site-packages lies inside some repository has no commit."""
    root, _, _ = checkout
    assert provenance.code_version(root / "taichi_sph")["commit"] is None
    assert provenance.code_differs({"commit": None}, root / "taichi_sph") is None


def test_only_the_packages_changes_make_other_code(checkout):
    root, first, second = checkout
    assert provenance.code_differs({"commit": second}, root) is None
    assert "taichi_sph/solver.py" in provenance.code_differs({"commit": first}, root)
    # a commit that changes only the docs is the same code
    (root / "docs" / "notes.md").write_text("two\n")
    _git(root, "commit", "-q", "-am", "docs")
    assert provenance.code_differs({"commit": second}, root) is None
    # an uncommitted change of the package is other code than the commit that made a result
    (root / "taichi_sph" / "solver.py").write_text("x = 3\n")
    assert "1 file(s)" in provenance.code_differs({"commit": second}, root)


def test_unknown_or_missing_commits_are_reported(checkout):
    root, _, _ = checkout
    assert "does not have" in provenance.code_differs({"commit": "0" * 40}, root)
    assert "records no commit" in provenance.code_differs({}, root)
    assert "records no commit" in provenance.code_differs(None, root)


def test_the_sweep_warns_when_it_reuses_a_case_of_other_code(monkeypatch, checkout):
    root, first, second = checkout
    monkeypatch.setattr(provenance, "SOURCE_ROOT", root)
    assert sweep.made_by_other_code("case", {"run_on": {"commit": second}}) == []
    [warning] = sweep.made_by_other_code("case", {"run_on": {"commit": first}})
    assert warning.startswith("case: reused;") and "--force" in warning
    [warning] = sweep.made_by_other_code("case", {"exit": "done"})
    assert "records no commit" in warning
