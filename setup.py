"""The one build step pyproject.toml cannot say: the lessons and the static site read the repository's README,
CHANGELOG, CONTRIBUTING and docs/ (lessons._text.source), so a regular install carries a copy of them in the package,
under lessons/repo/. They are copied when the wheel is built, so the tree keeps one copy and no symlink.

An editable install (``pip install -e .``) builds nothing: there, lessons._text.source reads the same files from the
checkout itself."""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
REPO_FILES = ("README.md", "CHANGELOG.md", "CONTRIBUTING.md")
DOCS = ("*.md", "*.png", "*.csv", "*.json")


class BuildPyWithRepoFiles(build_py):
    """build_py, then the repository's documents into ``lessons/repo/`` of the build."""

    def run(self) -> None:
        super().run()
        dest = Path(self.build_lib) / "lessons" / "repo"
        files = [ROOT / name for name in REPO_FILES] + [p for pattern in DOCS for p in sorted((ROOT / "docs").glob(pattern))]
        for f in files:
            if f.is_file():
                target = dest / f.relative_to(ROOT)
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(f, target)


setup(cmdclass={"build_py": BuildPyWithRepoFiles})
