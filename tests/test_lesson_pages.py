"""The lesson texts as the pages show them: math typeset as MathML, no raw `$`, figures inlined, answers folded."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from lessons import LESSONS, load
from lessons._text import fill, live_links, render_html, stale
from lessons.exercises import Exercise
from lessons.kit import HOME, markdown_text, start_page
from testkit.scripted import free_port, lean

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("number", [n for n, _ in LESSONS], ids=[name for _, name in LESSONS])
def test_every_text_renders_math_and_no_raw_dollar(number: int) -> None:
    """Rendered HTML: MathML for every formula, no `$` left in the visible text, no unparsed formula, folded answers."""
    html = render_html(markdown_text(load(number)))
    assert html.count("<math") >= 10
    visible = re.sub(r"<[^>]+>", "", re.sub(r"<style>.*?</style>", "", html, flags=re.S))
    assert "$" not in visible
    assert "math-error" not in html, "a formula latex2mathml could not parse is shown as code"
    assert "<details>" in html and "<!--=" not in html


def test_figures_are_inlined_and_markers_round_trip() -> None:
    html = render_html(markdown_text(load(8)))
    assert html.count("data:image/png;base64,") == 2
    text = "K = 24.6<!--=ratio-->x and 3<!--=n-->"
    assert fill(text, {"ratio": "25.0", "n": "3"}) == "K = 25.0<!--=ratio-->x and 3<!--=n-->"
    assert stale(text, {"ratio": "24.6"}) == ["n: quoted 3, not measured by the check"]
    with pytest.raises(KeyError):
        fill(text, {})


@pytest.mark.slow
def test_lesson_page_shows_mathml_in_chromium(browser: object) -> None:
    """Lesson 4's page in a real headless Chromium: the text panel has <math> elements and no raw `$`; an answer unfolds."""
    port = free_port()
    page = start_page(load(4), "127.0.0.1", port)
    try:
        tab = browser.new_page(viewport={"width": 1366, "height": 768})  # type: ignore[attr-defined]
        try:
            tab.goto(lean(f"http://127.0.0.1:{port}/"), timeout=30_000)
            tab.locator(".lesson math").first.wait_for(timeout=30_000)
            assert tab.locator(".lesson math").count() >= 10
            text = tab.locator(".lesson").first.inner_text()
            assert "$" not in text and "Theorem 1" in text
            summary = tab.locator(".lesson details summary").first
            summary.click()
            assert tab.locator(".lesson details").first.get_attribute("open") is not None
        finally:
            tab.close()
    finally:
        page.stop()


# ---------------------------------------------------------------------- one page per tab (scripted tabs, no browser)


def _tab(port: int) -> Any:
    from testkit.scripted import TabThread

    return TabThread(f"ws://127.0.0.1:{port}/").start()


def _page_of(server: Any, n: int, timeout: float = 30.0) -> list[Any]:
    from testkit.scripted import wait_for

    return list(wait_for(lambda: len(server.tabs) >= n and list(server.tabs.values()), timeout=timeout, what=f"{n} tab(s) built"))


def _slider(page: Any, label: str) -> Any:
    """The page's widget of that label (from the GUI's own handles of this tab)."""
    from viewer.viser_private import gui_input_handles, widget_state

    return next(h for h in gui_input_handles(page.gui) if widget_state(h).props.label == label)


def _owner(pages: list[Any], uuid: str) -> Any:
    """The page (tab) whose GUI holds the widget ``uuid``."""
    from viewer.viser_private import gui_input_handle

    return next(p for p in pages if gui_input_handle(p.gui, uuid) is not None)


@pytest.mark.slow
def test_two_tabs_have_their_own_widgets_and_state() -> None:
    """Two tabs of lesson 1: each its own widgets (other uuids); tab A's FE = 40 N is not tab B's, whose readout stays at 10 N."""
    from testkit.scripted import update, wait_for

    server = start_page(load(1), "127.0.0.1", free_port())
    a = b = None
    try:
        a, b = _tab(server.port), _tab(server.port)
        for t in (a, b):
            t.wait_for(lambda tab: "FE [N]" in tab.uuid, what="the FE slider")
        assert a.tab.uuid["FE [N]"] != b.tab.uuid["FE [N]"], "each tab its own widget"
        pages = _page_of(server, 2)
        a.send(update(a.tab.uuid["FE [N]"], value=40.0))
        page_a = _owner(pages, a.tab.uuid["FE [N]"])
        page_b = next(p for p in pages if p is not page_a)
        wait_for(lambda: _slider(page_a, "FE [N]").value == 40.0, what="tab A's FE at 40 N")
        wait_for(lambda: "contact reaction" in " ".join(a.tab.markdown), timeout=60, what="tab A's readout at 40 N")
        assert _slider(page_b, "FE [N]").value == 10.0
        assert not any("FE = 40.0 N" in m for m in b.tab.markdown), "tab B never saw tab A's push"
    finally:
        for t in (a, b):
            if t is not None:
                t.stop()
        server.stop()


@pytest.mark.slow
def test_a_heavy_computation_in_one_tab_stalls_no_other_tab() -> None:
    """Lesson 7: tab A starts the six bisections; while they run, tab B's k change is computed and shown (its own worker)."""
    from testkit.scripted import click, update, wait_for

    server = start_page(load(7), "127.0.0.1", free_port())
    a = b = None
    sweep = "threshold against push duration, 0.05-2 s (6 bisections)"
    try:
        a, b = _tab(server.port), _tab(server.port)
        for t in (a, b):
            t.wait_for(lambda tab: sweep in tab.uuid and "k [m/s]" in tab.uuid, what="lesson 7's widgets")
        pages = _page_of(server, 2)
        page_a = _owner(pages, a.tab.uuid["k [m/s]"])
        page_b = next(p for p in pages if p is not page_a)
        wait_for(lambda: all(p._workers[0].runs >= 1 for p in pages), timeout=120, what="both tabs' first readout")
        a.send(click(a.tab.uuid[sweep]))
        wait_for(lambda: page_a._compute_lock.locked(), what="tab A's sweep running")
        before = page_b._workers[0].runs
        b.send(update(b.tab.uuid["k [m/s]"], value=0.3))
        wait_for(lambda: page_b._workers[0].runs > before, timeout=120, what="tab B's readout for k = 0.3")
        assert page_a._compute_lock.locked(), "tab B's readout came while tab A's sweep still ran"
    finally:
        for t in (a, b):
            if t is not None:
                t.stop()
        server.stop()


class _Lesson:
    """A lesson module of two exercises and no widgets (the page's exercise boxes alone)."""

    __name__ = "lessons.fake"
    NUMBER, TITLE, MARKDOWN = 1, "A test", "01_funnel.md"
    EXERCISES = (Exercise("t_one", "One half?", lambda: 0.5, 0.01), Exercise("t_ten", "Ten newtons?", lambda: 10.0, 0.1, "N"))

    @staticmethod
    def build(page: Any) -> None:
        page.readout("nothing else")


@pytest.mark.slow
def test_the_live_page_grades_an_answer_and_links_back_to_the_demonstrator() -> None:
    from testkit.scripted import click, update

    server = start_page(_Lesson, "127.0.0.1", free_port())  # type: ignore[arg-type]
    t = None
    try:
        t = _tab(server.port)
        t.wait_for(lambda tab: "answer [N]" in tab.uuid, what="the exercise boxes")
        page = _page_of(server, 1)[0]
        assert f'href="{HOME}"' in page.text.content and "demonstrator" in page.text.content
        t.send(update(t.tab.uuid["answer [N]"], value="9.95 N"))
        t.wait_for(lambda tab: page.verdicts["t_ten"].content.startswith("✓ right"), what="the verdict: right")
        t.send(update(t.tab.uuid["answer [N]"], value="9.8"))
        t.send(click(t.tab.uuid["Check"]))  # the first Check: t_one's, still empty -> not a number
        t.wait_for(lambda tab: page.verdicts["t_ten"].content.startswith("✗ not yet"), what="the verdict: wrong")
        assert not server.errors
    finally:
        if t is not None:
            t.stop()
        server.stop()


def test_the_terminal_grades_an_answer_and_asks_every_exercise(capsys: Any) -> None:
    from lessons._cli import ask, lesson_main

    assert lesson_main(_Lesson, ["--answer", "t_ten", "10.05"]) == 0  # type: ignore[arg-type]
    assert capsys.readouterr().out.startswith("right: 10 N")
    assert lesson_main(_Lesson, ["--answer", "t_ten", "10.2"]) == 1  # type: ignore[arg-type]
    assert lesson_main(_Lesson, ["--answer", "t_ten", "ten"]) == 1  # type: ignore[arg-type]
    assert lesson_main(_Lesson, ["--answer", "nope", "1"]) == 2  # type: ignore[arg-type]
    typed = iter(["0,5", "abc", "9", "10"])
    assert ask(_Lesson.EXERCISES, lambda prompt: next(typed)) == 1  # 0,5 right; abc asked again; 9 wrong (next); 10 unused
    out = capsys.readouterr().out
    assert "right: 0.5" in out and "'abc' is not a number" in out and "not yet" in out and "1 of 2 right" in out


def test_live_links_resolve_on_the_live_page() -> None:
    """Another lesson -> its live page; the glossary and the model -> the site's pages if given, else the pages the
    front serves (app.serve.docs); other repository files plain words; images kept."""
    from app.serve.docs import ROUTES

    text = "[lesson 4](04_theorem1.md), [the glossary](GLOSSARY.md#k), [§3](../docs/model.md), ![f](figures/a.png), [w](https://x.org)"
    live = live_links(text, "lessons/01_funnel.md")
    assert (
        live == "[lesson 4](/lessons/4/), [the glossary](/lessons/glossary/), [§3](/docs/model/), ![f](figures/a.png), [w](https://x.org)"
    )
    assert {"/lessons/glossary/", "/docs/model/"} <= set(ROUTES)  # the front serves both
    linked = live_links(text, "lessons/01_funnel.md", "https://site.example/vpp/")
    assert "[the glossary](https://site.example/vpp/glossary.html#k)" in linked and "[§3](https://site.example/vpp/model.html)" in linked
    for n, _ in LESSONS:  # every relative link of every text becomes one of those
        for target in re.findall(
            r"\]\(([^)\s]+)\)", re.sub(r"!\[[^\]]*\]\([^)]*\)", "", live_links(markdown_text(load(n)), f"lessons/{load(n).MARKDOWN}"))
        ):
            assert re.fullmatch(r"/lessons/\d+/", target) or target in ROUTES or target.startswith(("http", "#")), (n, target)
