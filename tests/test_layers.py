"""The architecture as a contract: the packages point one way, app/'s layers likewise, no import cycles, and
private APIs of dependencies only in the two modules that say why (viewer/viser_private.py: the drawing's;
app/serve/viser_hooks.py: the server's).

The packages, lowest first: vpp (the library: no viser, no app, no lessons) <- viewer (the viser drawing that the
app's pages, the lesson pages and the replays share) <- lessons (never the app) <- app (it serves the lessons).

The layers (app/__init__.py): live (the session; no viser) <- page (what a tab shows) <- serve (processes,
sockets, limits). Imports are read from the source (ast), including the ones inside functions and under
TYPE_CHECKING: a dependency is a dependency wherever it is written; so is a module started as ``python -m NAME``
(an argument list holding "-m" and the module's name) or by ``importlib.import_module``.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("app", "lessons", "viewer", "vpp")
PRIVATE_HOMES = ("viewer/viser_private.py", "app/serve/viser_hooks.py")
"""The modules that reach into private APIs of viser and Pinocchio, each saying why and what public API would do."""


def sources(*packages: str) -> Iterator[Path]:
    for package in packages:
        yield from sorted((ROOT / package).rglob("*.py"))


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _package(path: Path) -> str:
    return module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]


def _from(node: ast.ImportFrom, package: str) -> str:
    """The absolute name of the module a ``from ... import`` reads (a relative one resolved against ``package``)."""
    base = node.module or ""
    if node.level:
        up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
        base = ".".join([*up, base] if base else up)
    return base


def imports(path: Path) -> set[str]:
    """Every module ``path`` imports (absolute names; a relative import resolved against its package)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = _package(path)
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _from(node, package)
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)  # `from app.live import session`
        elif isinstance(node, (ast.List, ast.Tuple)):  # [sys.executable, "-m", "app.serve.lessons", ...]
            for a, b in zip(node.elts, node.elts[1:], strict=False):
                if isinstance(a, ast.Constant) and a.value == "-m" and isinstance(b, ast.Constant) and isinstance(b.value, str):
                    found.add(b.value)
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) == "import_module" and node.args:
            arg = node.args[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                found.add(arg.value)
            elif isinstance(arg, ast.JoinedStr) and isinstance(head := arg.values[0], ast.Constant) and isinstance(head.value, str):
                found.add(head.value.rstrip("."))  # f"lessons.{name}"
    return found


ORDER = ("vpp", "viewer", "lessons", "app")
"""The packages, lowest first: each may import itself and the ones before it."""


def package_edges() -> dict[str, set[tuple[str, str]]]:
    """For each package, (file, module of another of the project's packages) it uses."""
    out: dict[str, set[tuple[str, str]]] = {p: set() for p in ORDER}
    for package in ORDER:
        for path in sources(package):
            for m in imports(path):
                top = m.split(".")[0]
                if top in ORDER and top != package:
                    out[package].add((str(path.relative_to(ROOT)), m))
    return out


@pytest.mark.parametrize("package", ORDER)
def test_a_package_uses_only_the_packages_below_it(package: str) -> None:
    allowed = set(ORDER[: ORDER.index(package)])
    bad = sorted((f, m) for f, m in package_edges()[package] if m.split(".")[0] not in allowed)
    assert not bad, f"{package} may use only {sorted(allowed) or 'none of the others'}; it uses: {bad}"


def test_the_package_checker_sees_every_kind_of_use() -> None:
    """Not blind: the app is seen serving the lessons, a lesson page drawing with viewer, the lesson pool launching."""
    found = package_edges()
    assert any(m.startswith("lessons") for _, m in found["app"]), "the app serves the lessons: an edge app -> lessons exists"
    assert any(m.startswith("viewer") for _, m in found["lessons"]), "the lesson pages draw with viewer"
    launched = {m for p in sources("app") for m in imports(p)}
    assert "app.serve.lessons" in launched, "the lesson pool's `python -m app.serve.lessons` launch is read"


def test_importing_the_library_loads_no_gui() -> None:
    """``import vpp`` (and every module of vpp) loads neither viser nor the app, the lessons or viewer."""
    mods = [module_name(p) for p in sources("vpp") if p.name != "__main__.py"]
    code = (
        "import importlib, sys\n"
        f"for m in {mods!r}: importlib.import_module(m)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('viser', 'app', 'lessons', 'viewer'))\n"
        "print(bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "app" and parts[1] in ("live", "page", "serve") else None


def test_the_app_has_its_three_layers() -> None:
    """Each layer is a package with a docstring that says what it may import."""
    for name in ("live", "page", "serve"):
        init = ROOT / "app" / name / "__init__.py"
        doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8")))
        assert doc and "import" in doc, f"app/{name}/__init__.py must say what the layer may import"


@pytest.mark.parametrize("path", list(sources("app")), ids=lambda p: str(p.relative_to(ROOT)))
def test_a_layer_imports_only_the_layers_below_it(path: Path) -> None:
    """live imports no viser, page and serve; page imports no serve."""
    own = layer(module_name(path))
    found = imports(path)
    if own == "live":
        bad = {
            m
            for m in found
            if m.split(".")[0] == "viser"
            or m.split(".")[0] == "viewer"
            or m.startswith(("pinocchio.visualize", "app.main"))
            or layer(m) in ("page", "serve")
        }
        assert not bad, f"{path.name} (live) imports {sorted(bad)}"
    if own == "page":
        bad = {m for m in found if layer(m) == "serve" or m.startswith("app.main")}
        assert not bad, f"{path.name} (page) imports {sorted(bad)}"


def import_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of ``graph`` (module -> the modules it imports), as the path that closes it; None if it has none."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return [*stack[stack.index(n) :], n]
            if n not in state and (found := visit(n)) is not None:
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)) is not None:
            return found
    return None


def module_graph(*packages: str) -> dict[str, set[str]]:
    """The module import graph of ``packages`` (every import, wherever written, lazy ones included).

    ``from vpp.reproduce import progress`` is an edge to the module vpp.reproduce.progress, not to the package's
    __init__ (which Python has begun to run already when one of its modules imports a sibling so), unless the same
    file imports a name of the __init__ itself."""
    modules = {module_name(p): p for p in sources(*packages)}

    def edges(m: str, path: Path) -> set[str]:
        only_submodules: set[str] = set()
        names_of: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                base = _from(node, _package(path))
                subs = all(f"{base}.{a.name}" in modules for a in node.names)
                (only_submodules if subs else names_of).add(base)
        return {i for i in imports(path) if i in modules and i != m} - (only_submodules - names_of)

    return {m: edges(m, p) for m, p in modules.items()}


def test_no_import_cycle_between_the_modules_of_the_four_packages() -> None:
    """The module import graph of vpp, viewer, lessons and app together (every import, wherever written: one inside a
    function closes a cycle as well) has no cycle."""
    graph = module_graph(*PACKAGES)
    assert {"vpp", "viewer", "lessons", "app"} <= {m.split(".")[0] for m in graph}
    cycle = import_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_cycle_checker_sees_a_cycle() -> None:
    """Not blind: the old lessons._cli <-> lessons._page circle (each imported the other inside a function) is one, and
    so is any loop through several modules."""
    assert import_cycle({"lessons._cli": {"lessons._page"}, "lessons._page": {"lessons._cli"}}) == [
        "lessons._cli",
        "lessons._page",
        "lessons._cli",
    ]
    assert import_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) is not None
    assert import_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


STDLIB_PUBLIC = {"_exit", "_replace", "_asdict", "_fields", "_make"}
"""Underscored names the standard library documents as public (os._exit, the namedtuple methods)."""


def project_names() -> set[str]:
    """Every name the project itself defines (modules, functions, classes, attributes it assigns, module globals),
    but for what the modules of private uses define: a private name in this set is the project's own."""
    names: set[str] = set()
    for path in sources(*PACKAGES):
        if str(path.relative_to(ROOT)) in PRIVATE_HOMES:
            continue
        names.add(path.stem)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                names.add(node.attr)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                names.add(node.target.id)
    return names


def private_uses(path: Path, own: set[str]) -> list[str]:
    """Private names of dependencies that ``path`` uses: ``x._name`` where the project defines no ``_name``,
    ``from viser._x import ...`` / ``from pinocchio... import _x``, and an override of Pinocchio's ``_add_mesh...``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            if node.attr in own or node.attr in STDLIB_PUBLIC:
                continue
            out.append(f"line {node.lineno}: .{node.attr}")
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in ("viser", "pinocchio"):
            names = [*node.module.split("."), *(a.name for a in node.names)]
            out += [f"line {node.lineno}: {n}" for n in names if n.startswith("_") and not n.startswith("__")]
        elif isinstance(node, ast.FunctionDef) and node.name.startswith("_add_mesh"):  # overriding Pinocchio's private method
            out.append(f"line {node.lineno}: def {node.name}")
    return out


def test_private_apis_of_dependencies_live_in_one_module() -> None:
    """No module of app/, lessons/, viewer/ or vpp/ but the two of PRIVATE_HOMES reaches into a private name of another
    module, and each of those says why it exists."""
    own = project_names()
    found = {
        str(p.relative_to(ROOT)): uses
        for p in sources(*PACKAGES)
        if str(p.relative_to(ROOT)) not in PRIVATE_HOMES and (uses := private_uses(p, own))
    }
    assert not found, f"private names outside {PRIVATE_HOMES}: {found}"
    for home in PRIVATE_HOMES:
        assert len(private_uses(ROOT / home, own)) >= 5, f"the checker finds the private names in {home} (it is not blind)"
        doc = ast.get_docstring(ast.parse((ROOT / home).read_text(encoding="utf-8"))) or ""
        assert "Why this module exists" in doc and "Proposed:" in doc, f"{home} says why it exists and what public API would do"


def test_no_dependency_is_monkeypatched_with_a_type_ignore() -> None:
    """No ``# type: ignore[method-assign]`` in the packages: no method of viser (or of anything) is replaced behind
    mypy's back; a class of viser's is extended by a subclass (app.serve.viser_hooks)."""
    found = [str(p.relative_to(ROOT)) for p in sources(*PACKAGES) if "ignore[method-assign]" in p.read_text(encoding="utf-8")]
    assert not found, found


def test_no_test_module_imports_another() -> None:
    """What several test files share lives in tests/helpers.py (or testkit/): a test module imported by another would
    run its fixtures and its module-level set-up twice, and ties the two files' edits together."""
    tests = {p.stem for p in (ROOT / "tests").glob("test_*.py")}
    found = []
    for path in sorted((ROOT / "tests").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            found += [f"{path.name} imports {n}" for n in names if n.split(".")[-1] in tests or n.removeprefix("tests.") in tests]
    assert not found, found


def test_the_version_pins_name_the_module_of_private_uses() -> None:
    """viser and pin have upper bounds in pyproject.toml, and the comment beside them names the modules of private uses."""
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    deps = text.split("dependencies = [", 1)[1].split("]", 1)[0]
    for name in ("viser", "pin"):
        line = next(line for line in deps.splitlines() if line.strip().startswith(f'"{name}>'))
        assert "<" in line, f"{name} needs an upper bound: {line.strip()}"
    assert "viewer/viser_private.py" in deps or "viewer.viser_private" in deps


def widget_labels(path: Path) -> set[str]:
    """The labels of the widgets ``path`` makes: the first argument of each ``gui.add_...("label", ...)`` call."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr.startswith("add_") and node.args:
            first = node.args[0]
            if isinstance(first, ast.Constant) and isinstance(first.value, str):
                found.add(first.value)
    return found


def string_constants(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}


@pytest.mark.parametrize("reader", ["app/serve/guard.py", "app/page/shared.py"])
def test_what_a_widget_means_is_not_read_from_its_label(reader: str) -> None:
    """The guard and the shared panels know a costly widget, or one a watcher may use, by the mark the panel gives it
    where it is made (app.page.roles), not by its label: neither module spells a label of the panel's widgets."""
    labels = widget_labels(ROOT / "app/page/panel.py")
    assert {"robot", "target p_df [m]", "Download CSV"} <= labels, "the checker finds the panel's labels (it is not blind)"
    spelled = (labels - {""}) & string_constants(ROOT / reader)
    assert not spelled, f"{reader} spells the panel's widget labels {sorted(spelled)}"


def test_a_lesson_module_uses_the_lessons_kit() -> None:
    """Every lesson module (lessons/lNN_*.py) takes its page, claims and command line from lessons.kit, the public kit,
    never from the modules behind it (lessons._page, lessons._cli, lessons._claims)."""
    behind = {"lessons._page", "lessons._cli", "lessons._claims"}
    lessons = sorted((ROOT / "lessons").glob("l[0-9][0-9]_*.py"))
    assert len(lessons) >= 10, "the checker finds the lesson modules (it is not blind)"
    for path in lessons:
        found = imports(path)
        assert "lessons.kit" in found, f"{path.name} does not import lessons.kit"
        assert not found & behind, f"{path.name} imports {sorted(found & behind)}: the kit's own modules"
