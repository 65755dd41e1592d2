"""The lesson texts as the pages show them: math typeset as MathML, no raw `$`, figures inlined, answers folded."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from app.scripted import free_port
from lessons import LESSONS, load
from lessons._page import markdown_text, start_page
from lessons._text import fill, render_html, stale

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


def test_lesson_page_shows_mathml_in_chromium(browser: object) -> None:
    """Lesson 4's page in a real headless Chromium: the text panel has <math> elements and no raw `$`; an answer unfolds."""
    port = free_port()
    page = start_page(load(4), "127.0.0.1", port)
    try:
        tab = browser.new_page(viewport={"width": 1366, "height": 768})  # type: ignore[attr-defined]
        try:
            tab.goto(f"http://127.0.0.1:{port}/", timeout=30_000)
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
