"""The static site (``python -m lessons --site OUT``), built once for this module into a temporary folder and opened
in Chromium from ``file://`` with every request outside the folder blocked and counted.

Every page renders its math (MathML, no raw ``$``), logs no console error and loads nothing from outside; the
replays of lesson 2 and of Fig. 5 play and show the arm displaced at the pulse (pixels compared at the same
instant with a replay of the same run without the push, as in tests/test_replay.py).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest
from test_replay import Opened, check_replay

from lessons import LESSONS
from lessons import site as S


@pytest.fixture(scope="module")
def built(tmp_path_factory: Any) -> S.Built:
    return S.build(tmp_path_factory.mktemp("site"), progress=False)


def pages(built: S.Built) -> list[Path]:
    return sorted(built.out.glob("*.html"))


def test_the_site_has_every_page_within_its_budgets(built: S.Built) -> None:
    names = {p.name for p in pages(built)}
    assert {"index.html", "reproduction.html", "model.html", "glossary.html"} <= names
    assert {f"lesson-{n:02d}.html" for n, _ in LESSONS} <= names
    assert set(built.replay_bytes) == set(S.EXPERIMENTS)
    for name, size in built.replay_bytes.items():
        assert (built.out / "replays" / f"{name}.html").stat().st_size == size <= S.REPLAY_MB * 1e6, name
    assert built.total_bytes <= S.SITE_MB * 1e6
    for n, replays in S.LESSON_REPLAYS.items():
        text = (built.out / f"lesson-{n:02d}.html").read_text(encoding="utf-8")
        for name in replays:
            assert f'<iframe src="replays/{name}.html"' in text, (n, name)
            for plot in re.findall(rf'src="(plots/{name}-[\w-]+\.svg)"', text):
                assert (built.out / plot).read_bytes().startswith(b"<?xml"), plot
        assert f"http://localhost:8080/lessons/{n}/" in text and "vpp-app" in text


def test_every_local_link_and_source_is_in_the_folder(built: S.Built) -> None:
    for page in pages(built):
        text = page.read_text(encoding="utf-8")
        for attr, target in re.findall(r'\b(src|href)="([^"#]*)[^"]*"', text):
            if not target:
                continue
            if re.match(r"^[a-z]+:", target):
                assert attr == "href" and not target.startswith("file:"), f"{page.name} loads {target}"  # a link, never a load
                continue
            assert (built.out / target).is_file(), f"{page.name}: {target} is not in the site"


def test_the_header_lines_of_a_lesson_are_read_robustly() -> None:
    text = (
        "Some preamble\n\n# Lesson 9 — A new one\n\n*What it is about (paper §V). About 35 minutes.*\n\n**You will:** learn.\n\n"
        "**Prerequisites.** Lesson 8 and $x = e/\\rho$.\nA second line.\n\n## The picture\n"
    )
    t = S.lesson_text(9, text)
    assert (t.title, t.minutes) == ("A new one", 35)
    assert t.summary == "What it is about (paper §V). About 35 minutes."
    assert t.prerequisites == "Lesson 8 and $x = e/\\rho$.\nA second line."
    bare = S.lesson_text(3, "no header at all")
    assert (bare.title, bare.minutes, bare.prerequisites) == ("Lesson 3", None, "")


def test_every_page_renders_offline(browser: Any, built: S.Built) -> None:
    """Each page, its replays' iframes given an empty page (the replays are opened on their own below)."""
    for page_path in pages(built):
        with Opened(browser, page_path, built.out, width=1366, height=768, stub="replays/") as o:
            o.page.wait_for_load_state("load")
            text = o.page.evaluate(
                "(() => { const m = document.querySelector('main').cloneNode(true);"
                " m.querySelectorAll('code, pre, math, iframe').forEach(e => e.remove()); return m.innerText; })()"
            )
            maths = o.page.locator("math").count()
            assert not o.outside, f"{page_path.name} requested outside the folder: {o.outside[:5]}"
            assert not o.errors, f"{page_path.name} logged console errors: {o.errors[:5]}"
        assert "$" not in text, f"{page_path.name} shows a raw $: ...{text[max(0, text.find('$') - 60) : text.find('$') + 60]}..."
        if page_path.name.startswith(("lesson-", "glossary", "index")):
            assert maths > 0, f"{page_path.name} has math in its text but no <math>"


def test_the_lesson_2_replay_plays_and_the_arm_yields_to_the_pulse(browser: Any, built: S.Built, tmp_path: Path) -> None:
    from viewer.replay import replay_html
    from vpp.laws import law
    from vpp.records import Recording

    # lesson 2's run without the pulse: both laws (the barrier does not fail without it)
    vpp, _ = S._barrier_run("vpp", 0.0)
    ppc, _ = S._barrier_run("ppc", 0.0)
    labels = law("vpp").label, law("ppc").label  # as the site labels them (the funnel's label is drawn)
    rec = Recording("paper", vpp, labels[0], 1e-3, twin=ppc, twin_label=labels[1])
    reference = built.out / "replays" / "_test_l02_without_pulse.html"
    reference.write_text(replay_html(rec), encoding="utf-8")
    try:
        check_replay(browser, built.out / "replays" / "l02.html", reference, before=0.6, pulse=1.05, folder=built.out)
    finally:
        reference.unlink()


def test_the_fig5_replay_plays_and_the_arm_yields_to_the_pulse(browser: Any, built: S.Built) -> None:
    """Against Fig. 4's replay: the same run with a 10 N pulse (the two are the same motion until the pulse)."""
    replays = built.out / "replays"
    check_replay(browser, replays / "fig5.html", replays / "fig4.html", before=0.6, pulse=1.05, folder=built.out)
