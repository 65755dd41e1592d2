"""The README a newcomer reads and the documents a user looks things up in: the README's Python runs and prints what it
says, every relative link of every document resolves, every option of ``vpp-app`` and every subcommand of ``vpp`` is
documented, and the static site carries every reference document."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

from app.main import build_parser
from lessons.site.build import DOCUMENTS
from vpp.cli.main import build_parser as vpp_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = [README, ROOT / "CONTRIBUTING.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]
DOCS.remove(ROOT / "docs" / "README_SECTION.md")  # the README's generated block: its links are the README's
LINK = re.compile(r"(!?)\[([^\]]*)\]\(([^)\s]+)\)")


def python_blocks(markdown: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", markdown, re.S | re.M)


def test_the_readme_is_short_and_points_to_the_documents() -> None:
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 150
    for name in ("docs/app.md", "docs/deploy.md", "docs/cli.md", "CONTRIBUTING.md", "CHANGELOG.md", "lessons/README.md"):
        assert f"]({name})" in text, name


def test_the_readmes_python_runs_and_prints_what_its_comment_says() -> None:
    (block,) = python_blocks(README.read_text(encoding="utf-8"))
    said = re.findall(r"^print\(.*\)\s*#\s*(\S.*?)(?::.*)?$", block, re.M)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block, "README.md", "exec"), {})
    assert said and out.getvalue().split() and out.getvalue().strip() == said[0].strip()


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(doc: Path) -> None:
    broken = []
    for _, _, target in LINK.findall(doc.read_text(encoding="utf-8")):
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue
        path = (doc.parent / target.partition("#")[0]).resolve()
        if not path.exists():
            broken.append(target)
    assert not broken, broken


def test_every_option_of_the_app_is_documented() -> None:
    text = "".join((ROOT / "docs" / name).read_text(encoding="utf-8") for name in ("app.md", "deploy.md", "proxy.md"))
    options = [o for a in build_parser()._actions if a.help != "==SUPPRESS==" for o in a.option_strings if o.startswith("--")]
    missing = [o for o in options if o not in ("--help",) and not re.search(re.escape(o) + r"(?![\w-])", text)]
    assert options and not missing, f"document these vpp-app options in docs/app.md, deploy.md or proxy.md: {missing}"


def test_every_subcommand_of_the_cli_is_documented() -> None:
    import argparse

    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    (sub,) = [a for a in vpp_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    missing = [name for name in sub.choices if f"`vpp {name}" not in text]
    assert sub.choices and not missing, missing


def test_the_site_carries_every_reference_document() -> None:
    for path, page, title, _ in DOCUMENTS:
        assert (ROOT / path).is_file(), path
        assert page.endswith(".html") and title


def test_ci_runs_the_readmes_two_set_up_commands_test_command_verbatim() -> None:
    """The README's second command (install with the test extra, run the suite) is the last line of .ci/run."""
    blocks = re.findall(r"^```bash\n(.*?)^```", README.read_text(encoding="utf-8"), re.S | re.M)
    test_command = blocks[1].strip()
    assert "pytest" in test_command and "\n" not in test_command
    lines = [ln for ln in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines() if ln.strip() and not ln.startswith("#")]
    assert lines[-1] == test_command
