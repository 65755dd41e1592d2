"""The packages as a contract: each imports only the ones below it, so the graph points one way.

    vpp  <-  viewer  <-  lessons  <-  app

vpp is the library (no viser, no app, no lessons); viewer is the viser drawing that the app's pages, the
lesson pages and the replays share (vpp only); the lessons use vpp and viewer and never the app; the app
may import all three (it serves the lessons). Every import counts wherever it is written (inside a
function, under TYPE_CHECKING), and so does a module started as ``python -m NAME`` (an argument list
holding "-m" and the module's name).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ORDER = ("vpp", "viewer", "lessons", "app")
"""The packages, lowest first: each may import itself and the ones before it."""


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def uses(path: Path) -> set[str]:
    """The modules ``path`` imports or launches with ``-m`` (absolute names)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*up, base] if base else up)
            found.add(base)
        elif isinstance(node, (ast.List, ast.Tuple)):
            items = node.elts
            for a, b in zip(items, items[1:], strict=False):
                if isinstance(a, ast.Constant) and a.value == "-m" and isinstance(b, ast.Constant) and isinstance(b.value, str):
                    found.add(b.value)
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) == "import_module":
            if node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
                found.add(node.args[0].value)
            elif node.args and isinstance(node.args[0], ast.JoinedStr):  # f"lessons.{name}"
                head = node.args[0].values[0]
                if isinstance(head, ast.Constant) and isinstance(head.value, str):
                    found.add(head.value.rstrip("."))
    return found


def edges() -> dict[str, set[tuple[str, str]]]:
    """For each package, (file, module of another of our packages) it uses."""
    out: dict[str, set[tuple[str, str]]] = {p: set() for p in ORDER}
    for package in ORDER:
        for path in sorted((ROOT / package).rglob("*.py")):
            for m in uses(path):
                top = m.split(".")[0]
                if top in ORDER and top != package:
                    out[package].add((str(path.relative_to(ROOT)), m))
    return out


@pytest.mark.parametrize("package", ORDER)
def test_a_package_uses_only_the_packages_below_it(package: str) -> None:
    allowed = set(ORDER[: ORDER.index(package)])
    bad = sorted((f, m) for f, m in edges()[package] if m.split(".")[0] not in allowed)
    assert not bad, f"{package} may use only {sorted(allowed) or 'none of the others'}; it uses: {bad}"


def test_the_checker_sees_every_kind_of_use() -> None:
    """Not blind: the app's lesson pool is seen launching the lessons, a lesson page is seen drawing with viewer."""
    found = edges()
    assert any(m.startswith("lessons") for _, m in found["app"]), "the app serves the lessons: an edge app -> lessons exists"
    assert any(m.startswith("viewer") for _, m in found["lessons"]), "the lesson pages draw with viewer"
    assert any(m == "app.serve.lessons" or m.startswith("lessons") for f, m in found["app"] if f.startswith("app/serve"))
    launched = uses(ROOT / "app" / "serve" / "lessons.py")
    assert any(m.startswith(("app.", "lessons")) for m in launched)


def test_importing_the_library_loads_no_gui() -> None:
    """``import vpp`` (and every module of vpp) loads neither viser nor the app, the lessons or viewer."""
    mods = [module_name(p) for p in sorted((ROOT / "vpp").rglob("*.py")) if p.name != "__main__.py"]
    code = (
        "import importlib, sys\n"
        f"for m in {mods!r}: importlib.import_module(m)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('viser', 'app', 'lessons', 'viewer'))\n"
        "print(bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
