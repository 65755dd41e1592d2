"""The "Real arm" folder in a real headless Chromium: closed by default; one period of delay at 1 kHz makes the readout
warn with the new critical rate, and the arm oscillates."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest
from helpers import label_of, open_page

from testkit.scripted import wait_for


def number_box(page: Any, label: str) -> Any:
    """The number box beside the slider labelled ``label``."""
    lab = label_of(page, label)
    lab.scroll_into_view_if_needed()
    return page.locator(f'[id="{lab.get_attribute("for")}"]').locator("xpath=..").locator("input").last


def open_folder(page: Any) -> None:
    """Open the closed "Real arm" folder of the panel (its widgets are hidden until then)."""
    folder = page.get_by_text("Real arm", exact=True).first
    folder.scroll_into_view_if_needed()
    assert not label_of(page, "computation delay [periods]").is_visible()
    folder.click()


@pytest.mark.slow
@pytest.mark.parametrize("width,height,phone", [(1366, 768, False), (390, 844, True)])
def test_a_delay_of_one_period_warns_and_the_arm_oscillates(browser: Any, app: Any, width: int, height: int, phone: bool) -> None:
    ctx, page, session = open_page(browser, app, width, height, phone=phone)
    with ctx:
        open_folder(page)
        box = number_box(page, "computation delay [periods]")
        box.fill("1")
        box.press("Enter")
        wait_for(lambda: session.effects.delay_periods == 1, 30.0, "the delay to apply")
        page.get_by_text("below it", exact=False).first.wait_for(timeout=60_000)
        assert "1224 Hz" in page.get_by_text("critical control rate with 1 period", exact=False).first.inner_text()
        t0 = session.t
        wait_for(lambda: session.t > t0 + 1.0, 60.0, "a second of the delayed run")
        w = session.ring.run()
        assert float(np.abs(w.x[w.t >= t0 + 0.5]).max()) > 0.2  # the arm oscillates


@pytest.mark.slow
def test_a_payload_past_the_absorbed_level_leaves_nominal_mode_and_a_torque_limit_shows_in_the_plot(browser: Any, app: Any) -> None:
    """1.5 kg the controller does not know (lesson 10: the nominal mode absorbs about 0.95 kg): the page's mode line
    says contact reaction along z; a torque limit of 20 N m: the folder's torque plot is the one with the limit lines
    ±τmax (whether a joint saturates is tests/test_effects.py's)."""
    ctx, page, session = open_page(browser, app, 1366, 768)
    with ctx:
        page.get_by_text(re.compile(r"z nominal \(\d")).first.wait_for(timeout=60_000)
        open_folder(page)
        box = number_box(page, "unmodelled payload [kg]")
        box.fill("1.5")
        box.press("Enter")
        wait_for(lambda: session.effects.payload_kg == 1.5, 30.0, "the payload to apply")
        page.get_by_text(re.compile(r"z contact reaction \(\d")).first.wait_for(timeout=60_000)
        assert not page.get_by_text("and the limit ±τmax", exact=False).first.is_visible()
        box = number_box(page, "torque limit [N m]")
        box.fill("20")
        box.press("Enter")
        wait_for(lambda: session.effects.torque_limit == 20.0, 30.0, "the limit to apply")
        page.get_by_text("and the limit ±τmax", exact=False).first.wait_for(state="visible", timeout=60_000)
        assert all(lane.sim.effects.torque_limit == 20.0 for lane in session.lanes)
