"""A page a screen reader and a keyboard can use: axe-core (the copy the PyPI package axe-playwright-python ships,
run here by Playwright's own ``evaluate``) finds no critical or serious violation on the demonstrator (each tab of
its panel shown in turn, at laptop and phone size), on a live lesson page and on every page of the static site; and
the run and Push buttons are the first Tab stops of the demonstrator.

What makes viser's own markup pass is viewer.a11y (a script the page serves) and viewer.style.THEME.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest
from helpers import LOAD_S, Opened, open_tab, site_build

from app.serve.server import App
from testkit.scripted import free_port, lean

pytestmark = pytest.mark.slow  # a real Chromium on a running app, or on the built site

BLOCKING = ("critical", "serious")
"""axe-core's impacts that fail a page."""
PANEL_TABS = ("Funnel", "Push", "Task", "Record", "Lessons")


def axe_script() -> str:
    axe = pytest.importorskip("axe_playwright_python")
    path = Path(os.path.dirname(axe.__file__)) / "axe.min.js"
    assert path.is_file(), f"{path}: axe-playwright-python ships no axe.min.js"
    return str(path)


def violations(page: Any) -> dict[str, int]:
    """axe-core's blocking violations of the page as it is now: rule -> number of elements."""
    if not page.evaluate("typeof axe !== 'undefined'"):
        page.add_script_tag(path=axe_script())
    found = page.evaluate("axe.run(document, {resultTypes: ['violations']}).then(r => r.violations)")
    return {v["id"]: len(v["nodes"]) for v in found if v["impact"] in BLOCKING}


def ready(page: Any) -> None:
    """viser's page with its panel drawn and viewer.a11y's first pass done (it marks the panel's title)."""
    page.wait_for_selector("[data-vpp-title]", state="attached", timeout=LOAD_S * 1000)
    page.wait_for_timeout(500)  # one more pass of the script (it runs 150 ms after viser's last change)


@pytest.mark.parametrize("size", [(1366, 768), (390, 844)], ids=["laptop", "phone"])
def test_the_demonstrator_has_no_critical_or_serious_violation(browser: Any, app: App, size: tuple[int, int]) -> None:
    w, h = size
    phone = w < h
    ctx = browser.new_context(viewport={"width": w, "height": h}, is_mobile=phone, has_touch=phone)
    with ctx:
        page = ctx.new_page()
        page.goto(lean(app.url))
        ready(page)
        seen = {"(load)": violations(page)}
        for tab in PANEL_TABS:
            open_tab(page, tab)
            page.wait_for_timeout(400)
            seen[tab] = violations(page)
        assert not any(seen.values()), seen


@pytest.mark.parametrize("name", ["l04_theorem1", "l09_sampled_data"])
def test_a_live_lesson_page_has_no_critical_or_serious_violation(browser: Any, name: str) -> None:
    import importlib

    from lessons._page import start_page

    server = start_page(importlib.import_module(f"lessons.{name}"), port=free_port())
    ctx = browser.new_context(viewport={"width": 1366, "height": 768})
    try:
        page = ctx.new_page()
        page.goto(lean(f"http://127.0.0.1:{server.port}/"))
        ready(page)
        page.wait_for_timeout(2500)  # its text laid out in the docked panel (a wide formula starts to scroll then)
        assert violations(page) == {}
    finally:
        ctx.close()
        server.stop()


def test_every_site_page_has_no_critical_or_serious_violation(browser: Any) -> None:
    built = site_build()
    found = {}
    for path in sorted(built.out.glob("*.html")):
        for w, h in ((1366, 768), (390, 844)):
            with Opened(browser, path, built.out, width=w, height=h, stub="replays/") as o:
                o.page.wait_for_load_state("load")
                got = violations(o.page)
                if got:
                    found[f"{path.name} at {w}x{h}"] = got
    assert not found, found


def test_the_run_and_push_buttons_are_the_first_tab_stops(browser: Any, app: App) -> None:
    ctx = browser.new_context(viewport={"width": 1366, "height": 768})
    with ctx:
        page = ctx.new_page()
        page.goto(lean(app.url))
        ready(page)
        page.get_by_role("button", name="+x", exact=True).first.wait_for(timeout=LOAD_S * 1000)
        stops = []
        for _ in range(9):
            page.keyboard.press("Tab")
            stops.append(page.evaluate("document.activeElement.textContent.trim()"))
        assert stops[0] in ("Pause", "Play") and stops[1:] == ["Step", "Reset", "+x", "−x", "+y", "−y", "+z", "−z"], stops
        # every widget the panel made has a name a screen reader reads
        unnamed = page.evaluate(
            """() => [...document.querySelectorAll('#root button, #root input, #root [role=slider]')]
                 .filter(e => e.offsetParent !== null)
                 .filter(e => !((e.getAttribute('aria-label') || '').trim() || (e.labels && e.labels.length) || e.textContent.trim()))
                 .map(e => e.outerHTML.slice(0, 120))"""
        )
        assert unnamed == [], unnamed


SMALLEST_TEXT = """() => [...document.querySelectorAll('#root *')]
  .filter(e => e.childElementCount === 0 && e.textContent.trim() && e.offsetParent !== null && !e.closest('canvas'))
  .filter(e => { const r = e.getBoundingClientRect(); return r.width > 0 && r.height > 0 && r.x >= 0 && r.x < innerWidth; })
  .map(e => [parseFloat(getComputedStyle(e).fontSize), e.textContent.trim().slice(0, 30)])
  .sort((a, b) => a[0] - b[0]).slice(0, 5)"""
"""The five smallest font sizes of the page's visible text [px], with what they are."""


LARGE = "() => getComputedStyle(document.documentElement).fontSize === '24px'"
"""The projector option's root font size is on (16 px x viewer.style.PROJECTOR)."""


def test_the_projector_option_makes_the_text_large_and_the_tab_remembers_it(browser: Any, app: App) -> None:
    from viewer.style import PROJECTOR_LABEL

    ctx = browser.new_context(viewport={"width": 1920, "height": 1080})
    with ctx:
        page = ctx.new_page()
        page.goto(lean(app.url))
        ready(page)
        before = page.evaluate(SMALLEST_TEXT)
        assert before[0][0] < 16.0, before  # viser's own sizes: 11 px buttons
        page.goto(lean(app.url) + ("&" if "?" in lean(app.url) else "?") + "projector=1")
        ready(page)
        box = page.get_by_label(PROJECTOR_LABEL).first
        page.wait_for_function(LARGE, timeout=30_000)
        assert box.is_checked()
        after = page.evaluate(SMALLEST_TEXT)
        assert after[0][0] >= 16.0, after
        page.goto(lean(app.url))  # the same tab, without the option in its address: it remembers
        ready(page)
        page.wait_for_function(LARGE, timeout=30_000)
