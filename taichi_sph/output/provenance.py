"""What made a result: the code (taichi_sph's version, the git commit of its checkout and whether
tracked files differ from it), Taichi's version and the machine (CPU model, cores, the thread
limit). summary.json records it as `run_on` (docs/outputs.md), `bench --json` as its machine,
the validation results as theirs, and a sweep says when it reuses a case made by other code.

A figure in a doc must say what produced it; this is the one place that finds out."""
from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path

#: the checkout the package sits in when it runs from a source tree (pip install -e, or a clone)
SOURCE_ROOT = Path(__file__).resolve().parents[2]


def _git(root: Path, *arguments) -> str:
    return subprocess.run(["git", "-C", str(root), *arguments], capture_output=True, text=True,
                          check=True, timeout=30).stdout


def code_version(root: Path | None = None) -> dict:
    """{"commit", "uncommitted_changes", "changed_files"} of the git checkout whose top level is
    `root` (default SOURCE_ROOT): the commit HEAD is on and the tracked files that differ from it. All None (and no
    files) without git, outside a checkout, or when `root` is only inside some other repository
    (an installed package in a site-packages that a git repository contains)."""
    root = SOURCE_ROOT if root is None else root
    unknown = {"commit": None, "uncommitted_changes": None, "changed_files": []}
    try:
        top = Path(_git(root, "rev-parse", "--show-toplevel").strip()).resolve()
        if top != Path(root).resolve():
            return unknown
        commit = _git(root, "rev-parse", "HEAD").strip()
        changed = [line[3:] for line in _git(root, "status", "--porcelain",
                                             "--untracked-files=no").splitlines() if line.strip()]
    except (OSError, subprocess.SubprocessError):
        return unknown
    return {"commit": commit, "uncommitted_changes": bool(changed), "changed_files": changed}


def _package_changes_since(commit: str, root: Path) -> list | None:
    """The files of the package (taichi_sph/) that differ between `commit` and the working tree
    of the checkout `root` ([] when none), or None when git cannot tell (a commit this checkout
    does not have). `root` must be a checkout's top level (code_differs checks)."""
    try:
        return _git(root, "diff", "--name-only", commit, "--", "taichi_sph").split()
    except (OSError, subprocess.SubprocessError):
        return None


def code_differs(run_on: dict | None, root: Path | None = None) -> str | None:
    """Why a result with summary.json's `run_on` may not be one of the current checkout's code:
    it records no commit (made before `run_on` existed), its commit is not in this checkout, or
    files of taichi_sph/ differ between it and the working tree (a docs-only commit does not
    count). None when the code is the same, or when this is not a git checkout (nothing to
    compare with). `root`: the checkout (default SOURCE_ROOT)."""
    root = SOURCE_ROOT if root is None else root
    if code_version(root)["commit"] is None:
        return None
    made = (run_on or {}).get("commit")
    if made is None:
        return "it records no commit (made before summary.json had run_on): its code may differ"
    changed = _package_changes_since(made, root)
    if changed is None:
        return f"made by commit {made[:10]}, which this checkout does not have"
    if changed:
        return (f"made by commit {made[:10]}: {len(changed)} file(s) of taichi_sph/ differ from "
                f"the current tree, e.g. {changed[0]}")
    return None


def machine_description() -> dict:
    """Platform, Python, logical CPUs and the CPU's model name (Linux: /proc/cpuinfo)."""
    info = {"platform": platform.platform(), "python": platform.python_version(),
            "cpus": os.cpu_count(), "cpu_model": platform.processor() or platform.machine()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu_model"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info


def taichi_version() -> str | None:
    """Taichi's version, e.g. "1.7.4" (None when Taichi is not importable)."""
    try:
        import taichi as ti
    except ImportError:
        return None
    return ".".join(str(part) for part in ti.__version__)


def run_on() -> dict:
    """The code and machine of this process: summary.json's `run_on` (docs/outputs.md)."""
    import taichi_sph
    return {"taichi_sph": taichi_sph.__version__, **code_version(), "taichi": taichi_version(),
            **machine_description(),
            "cpu_threads": os.environ.get("TI_CPU_MAX_NUM_THREADS")}   # None: all cores
