"""A regular install: the wheel built from what the Dockerfile copies into its image (its COPY lines, symlinks kept as
docker keeps them: there are none), installed outside the checkout, serves every lesson's text with its figures and builds the static
site from another folder (every file read as package data, none by a path into the checkout). The system's
dependencies are reused (``--no-deps``), so nothing is downloaded but the build backend."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHECK = """
import re, lessons
from lessons import LESSONS, load
from lessons.kit import markdown_text
from lessons._text import render_html
assert "site-packages" in lessons.__file__ or {target!r} in lessons.__file__, lessons.__file__
for n, _ in LESSONS:
    page = render_html(markdown_text(load(n)))
    wanted = len(re.findall(r"!\\[[^\\]]*\\]\\(", markdown_text(load(n))))
    got = page.count("data:image/png;base64,")
    assert got == wanted, (n, got, wanted)
print("lessons ok")
"""


def _pattern(glob: str) -> re.Pattern[str]:
    """A .dockerignore line as docker matches it (Go's filepath.Match: * and ? stay within one folder, ** spans folders)."""
    out = re.escape(glob.strip("/")).replace(r"\*\*/", "(.*/)?").replace(r"\*\*", ".*").replace(r"\*", "[^/]*").replace(r"\?", "[^/]")
    return re.compile(out + "(/.*)?")  # a folder excludes what it holds


def docker_context(dest: Path) -> Path:
    """The files the Dockerfile's COPY lines put into /src (what its ``pip install .`` sees), the build context filtered
    by .dockerignore, copied into ``dest`` (symlinks kept, as docker keeps them)."""
    rules = [ln.strip() for ln in (ROOT / ".dockerignore").read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    patterns = [(r.startswith("!"), _pattern(r.lstrip("!"))) for r in rules]

    def ignored(rel: str) -> bool:
        out = False
        for keep, pattern in patterns:  # the last rule that matches decides
            if pattern.fullmatch(rel):
                out = not keep
        return out

    dest.mkdir()
    for line in (ROOT / "Dockerfile").read_text().splitlines():
        m = re.match(r"^COPY\s+(.+?)\s+(\S+)\s*$", line)
        if not m:
            continue
        *sources, to = m.group(1).split() + [m.group(2)]
        for src in sources:
            path = ROOT / src
            files = [p for p in path.rglob("*") if p.is_file() or p.is_symlink()] if path.is_dir() and not path.is_symlink() else [path]
            for f in files:
                rel = f.relative_to(ROOT).as_posix()
                if ignored(rel) or any(part in ("__pycache__",) for part in f.parts):
                    continue
                where = dest / (rel if to in ("./", ".") or path.is_dir() else to)
                where.parent.mkdir(parents=True, exist_ok=True)
                if f.is_symlink():
                    where.symlink_to(os.readlink(f))
                else:
                    shutil.copy2(f, where)
    return dest


@pytest.mark.slow
def test_the_installed_wheel_serves_the_lessons_and_builds_the_site(tmp_path: Path) -> None:
    wheels, target, elsewhere = tmp_path / "wheels", tmp_path / "target", tmp_path / "elsewhere"
    elsewhere.mkdir()
    context = docker_context(tmp_path / "context")
    assert not [f for f in context.rglob("*") if f.is_symlink()] and (context / "pyproject.toml").is_file()
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    subprocess.run([*pip, "wheel", "--no-deps", ".", "-w", str(wheels)], cwd=context, check=True, capture_output=True, timeout=600)
    (wheel,) = wheels.glob("vpp-*.whl")
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    assert {f"{pkg}/py.typed" for pkg in ("vpp", "viewer", "app", "lessons")} <= names
    assert {"lessons/repo/README.md", "lessons/repo/docs/model.md", "lessons/repo/docs/fig4.csv"} <= names
    assert not [n for n in names if n.startswith(("testkit/", "tests/", "benchmarks/")) or n == "app/scripted.py"], sorted(names)
    subprocess.run([*pip, "install", "--no-deps", "--target", str(target), str(wheel)], check=True, capture_output=True, timeout=300)
    assert not (target / "docs").exists(), "the wheel installs packages only, no loose docs/ folder"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": str(target), "PYTHONSAFEPATH": "1"}
    run = dict(cwd=elsewhere, env=env, capture_output=True, text=True, timeout=900)
    where = subprocess.run([sys.executable, "-c", "import lessons, vpp; print(lessons.__file__, vpp.__file__)"], **run)  # type: ignore[call-overload]
    assert where.returncode == 0 and str(ROOT) not in where.stdout and str(target) in where.stdout, where.stdout + where.stderr
    lessons = subprocess.run([sys.executable, "-c", CHECK.format(target=str(target))], **run)  # type: ignore[call-overload]
    assert lessons.returncode == 0, lessons.stdout + lessons.stderr
    site = subprocess.run([sys.executable, "-m", "lessons", "--site", "out", "--no-progress"], **run)  # type: ignore[call-overload]
    assert site.returncode == 0, site.stdout + site.stderr
    out = elsewhere / "out"
    assert {"index.html", "reproduction.html", "model.html", "glossary.html", "lesson-01.html"} <= {p.name for p in out.glob("*.html")}
    assert (out / "files" / "summary.json").is_file() and (out / "figures" / "l02_transformations.png").is_file()
    assert "The data files" in (out / "reproduction.html").read_text(encoding="utf-8")
