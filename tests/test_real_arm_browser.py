"""The "Real arm" folder in a real headless Chromium: closed by default; one period of delay at 1 kHz makes the readout
warn with the new critical rate, and the arm oscillates."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest

from testkit.scripted import lean, wait_for

LOAD_S = 120.0


def _number_box(page: Any, label: str) -> Any:
    lab = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first
    lab.scroll_into_view_if_needed()
    return page.locator(f'[id="{lab.get_attribute("for")}"]').locator("xpath=..").locator("input").last


@pytest.mark.slow
@pytest.mark.parametrize("width,height,phone", [(1366, 768, False), (390, 844, True)])
def test_a_delay_of_one_period_warns_and_the_arm_oscillates(browser: Any, app: Any, width: int, height: int, phone: bool) -> None:
    before = set(app.sessions)
    ctx = browser.new_context(viewport={"width": width, "height": height}, is_mobile=phone, has_touch=phone)
    try:
        page = ctx.new_page()
        page.goto(lean(app.url))
        page.wait_for_selector("canvas", timeout=LOAD_S * 1000)
        (key,) = wait_for(lambda: list(set(app.sessions) - before), LOAD_S, "the tab's session")
        session = app.sessions[key]
        wait_for(lambda: session.t > 0.2, 60.0, "the session to run")
        folder = page.get_by_text("Real arm", exact=True).first
        folder.scroll_into_view_if_needed()
        assert not page.locator("label").filter(has_text=re.compile(r"^computation delay \[periods\]$")).first.is_visible()
        folder.click()
        box = _number_box(page, "computation delay [periods]")
        box.fill("1")
        box.press("Enter")
        wait_for(lambda: session.effects.delay_periods == 1, 30.0, "the delay to apply")
        page.get_by_text("below it", exact=False).first.wait_for(timeout=60_000)
        assert "1224 Hz" in page.get_by_text("critical control rate with 1 period", exact=False).first.inner_text()
        t0 = session.t
        wait_for(lambda: session.t > t0 + 1.0, 60.0, "a second of the delayed run")
        w = session.ring.run()
        assert float(np.abs(w.x[w.t >= t0 + 0.5]).max()) > 0.2  # the arm oscillates
    finally:
        ctx.close()


@pytest.mark.slow
def test_a_payload_past_the_absorbed_level_leaves_nominal_mode_and_a_torque_limit_shows_in_the_plot(browser: Any, app: Any) -> None:
    """1.5 kg the controller does not know (lesson 10: the nominal mode absorbs about 0.95 kg): the page's mode line
    says contact reaction along z; a torque limit of 20 N m: the folder's torque plot is the one with the limit lines
    ±τmax (whether a joint saturates is tests/test_effects.py's)."""
    before = set(app.sessions)
    ctx = browser.new_context(viewport={"width": 1366, "height": 768})
    try:
        page = ctx.new_page()
        page.goto(lean(app.url))
        page.wait_for_selector("canvas", timeout=LOAD_S * 1000)
        (key,) = wait_for(lambda: list(set(app.sessions) - before), LOAD_S, "the tab's session")
        session = app.sessions[key]
        wait_for(lambda: session.t > 0.2, 60.0, "the session to run")
        page.get_by_text(re.compile(r"z nominal \(\d")).first.wait_for(timeout=60_000)
        folder = page.get_by_text("Real arm", exact=True).first
        folder.scroll_into_view_if_needed()
        folder.click()
        box = _number_box(page, "unmodelled payload [kg]")
        box.fill("1.5")
        box.press("Enter")
        wait_for(lambda: session.effects.payload_kg == 1.5, 30.0, "the payload to apply")
        page.get_by_text(re.compile(r"z contact reaction \(\d")).first.wait_for(timeout=60_000)
        assert not page.get_by_text("and the limit ±τmax", exact=False).first.is_visible()
        box = _number_box(page, "torque limit [N m]")
        box.fill("20")
        box.press("Enter")
        wait_for(lambda: session.effects.torque_limit == 20.0, 30.0, "the limit to apply")
        page.get_by_text("and the limit ±τmax", exact=False).first.wait_for(state="visible", timeout=60_000)
        assert all(lane.sim.effects.torque_limit == 20.0 for lane in session.lanes)
    finally:
        ctx.close()
