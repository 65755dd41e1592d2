"""The package as a maintainer publishes it: every library the code imports is declared in pyproject.toml, the
Python floor it claims parses the code, nothing reaches the wheel through a symlink, and child processes are started
without code run between fork and exec.

The installed wheel itself (its files, the lessons and the site read as package data) is tests/test_wheel.py's."""

from __future__ import annotations

import ast
import importlib.metadata
import os
import re
import signal
import subprocess
import sys
import time
from functools import cache
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10, the floor
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("vpp", "viewer", "lessons", "app")
"""What the wheel ships (pyproject's packages.find)."""
NEWER_STDLIB = {"tomllib"}
"""Standard-library modules of a newer Python than the floor, imported only under a version check."""
TEST_CODE = ("tests", "testkit", "benchmarks")
"""Code that runs from the checkout only: its libraries are the ``test`` extra's."""

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _name(requirement: str) -> str:
    """The normalised distribution name of a requirement string ("numpy>=2.2" -> "numpy", "PyYAML" -> "pyyaml")."""
    m = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement)
    assert m, requirement
    return re.sub(r"[-_.]+", "-", m.group(1)).lower()


def _python_files(*folders: str) -> list[Path]:
    found = (p for folder in folders if (ROOT / folder).is_dir() for p in (ROOT / folder).rglob("*.py"))
    return sorted(p for p in found if "__pycache__" not in p.parts)


def imported_modules(files: list[Path]) -> dict[str, set[str]]:
    """Top-level module name -> the files that import it (absolute imports anywhere in the file, functions included)."""
    out: dict[str, set[str]] = {}
    for path in files:
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                out.setdefault(name.split(".")[0], set()).add(str(path.relative_to(ROOT)))
    return out


@cache
def providers() -> dict[str, set[str]]:
    """Top-level module name -> the installed distributions whose files hold it (read from each distribution's file
    list, so a module installed under another prefix, as Pinocchio's cmeel wheels install theirs, is found too)."""
    out: dict[str, set[str]] = {}
    for dist in importlib.metadata.distributions():
        name = _name(dist.metadata["Name"] or "")
        for f in dist.files or ():
            parts = f.parts
            if "site-packages" in parts:
                parts = parts[len(parts) - 1 - parts[::-1].index("site-packages") + 1 :]
            if not parts or parts[0].endswith((".dist-info", ".egg-info", ".pth")) or parts[0] in ("..", "bin"):
                continue
            top = parts[0][:-3] if len(parts) == 1 and parts[0].endswith(".py") else parts[0]
            if len(parts) == 1 and not parts[0].endswith((".py", ".so")):
                continue
            out.setdefault(top.split(".")[0], set()).add(name)
    return out


def undeclared(files: list[Path], declared: set[str]) -> dict[str, str]:
    """Third-party module -> why it is not covered by ``declared`` (a distribution providing it is not declared)."""
    ours = set(PACKAGES) | set(TEST_CODE) | {p.stem for p in files}  # a script's neighbours (benchmarks/server.py)
    bad: dict[str, str] = {}
    for module, where in imported_modules(files).items():
        if module in sys.stdlib_module_names or module in NEWER_STDLIB or module in ours or module == "__future__":
            continue
        found = providers().get(module, set())
        if not found and _name(module) in declared:  # declared for another Python only (tomli: 3.10)
            continue
        if not found & declared:
            bad[module] = f"imported by {sorted(where)[:3]}, provided by {sorted(found) or 'no installed distribution'}"
    return bad


def test_every_library_the_package_imports_is_a_declared_dependency() -> None:
    declared = {_name(r) for r in PYPROJECT["project"]["dependencies"]}
    bad = undeclared(_python_files(*PACKAGES), declared)
    assert not bad, f"declare these in [project] dependencies of pyproject.toml (or stop importing them): {bad}"


def test_every_library_the_tests_and_benchmarks_import_is_declared_or_a_test_extra() -> None:
    declared = {_name(r) for r in PYPROJECT["project"]["dependencies"] + PYPROJECT["project"]["optional-dependencies"]["test"]}
    bad = undeclared(_python_files(*TEST_CODE), declared)
    assert not bad, f"declare these in the test extra of pyproject.toml: {bad}"


def test_the_import_reader_sees_a_library_that_is_not_declared() -> None:
    """The two checks above can fail: numpy is imported by vpp, and without it in the declared set it is reported."""
    declared = {_name(r) for r in PYPROJECT["project"]["dependencies"]} - {"numpy"}
    assert "numpy" in undeclared(_python_files("vpp"), declared)


def test_the_python_floor_the_project_claims_parses_every_module() -> None:
    """requires-python's floor is the classifiers' oldest version, and every module parses with that grammar (the
    quick tier runs under that Python too: CONTRIBUTING.md, .ci/pythons)."""
    floor = re.fullmatch(r">=\s*3\.(\d+)", PYPROJECT["project"]["requires-python"])
    assert floor, PYPROJECT["project"]["requires-python"]
    minor = int(floor.group(1))
    named = [c for c in PYPROJECT["project"]["classifiers"] if re.fullmatch(r"Programming Language :: Python :: 3\.\d+", c)]
    versions = sorted(int(c.rsplit(".", 1)[1]) for c in named)
    assert versions[0] == minor, (versions, minor)
    assert PYPROJECT["tool"]["ruff"]["target-version"] == f"py3{minor}"
    for path in _python_files(*PACKAGES):
        ast.parse(path.read_text(encoding="utf-8"), filename=str(path), feature_version=(3, minor))


def test_no_symlink_is_tracked_and_every_package_is_typed() -> None:
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    listed = subprocess.run(["git", "ls-files", "-s"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    links = [line.split("\t", 1)[1] for line in listed.splitlines() if line.startswith("120000 ")]
    assert not links, f"symlinks are tracked (package data must not come through them): {links}"
    for pkg in PACKAGES:
        assert (ROOT / pkg / "py.typed").is_file(), pkg
        assert "py.typed" in PYPROJECT["tool"]["setuptools"]["package-data"][pkg], pkg


def test_no_code_runs_between_fork_and_exec() -> None:
    files = _python_files(*PACKAGES, *TEST_CODE)
    offenders = [str(p.relative_to(ROOT)) for p in files if re.search(r"\bpreexec_fn\s*=", p.read_text(encoding="utf-8"))]
    assert not offenders, offenders


PARENT = """
import sys, time
from app.serve.processes import spawn
child = spawn([sys.executable, "-c", "import time; from app.serve.processes import watch_lifeline; "
               "assert watch_lifeline(); print('watching', flush=True); time.sleep(120)"], stdout=sys.stdout)
print(child.pid, flush=True)
time.sleep(120)
"""


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ", 1)[1][0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_child_of_spawn_ends_when_its_parent_is_killed() -> None:
    """app.serve.processes: a child started by spawn sits in a session of its own and ends once its parent is gone,
    even by ``kill -9`` (its lifeline pipe closes); nothing else tells it."""
    parent = subprocess.Popen([sys.executable, "-c", PARENT], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert parent.stdout is not None
        pid = int(parent.stdout.readline())
        assert parent.stdout.readline().strip() == "watching"
        assert os.getsid(pid) == pid  # start_new_session: its own session, out of reach of the terminal's Ctrl-C
        assert _running(pid)
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=30)
        deadline = time.monotonic() + 30.0
        while _running(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _running(pid), "the child outlived its killed parent"
    finally:
        if parent.poll() is None:
            parent.kill()
        parent.wait()
