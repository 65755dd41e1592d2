"""The live app in a real headless Chromium (Debian's), driven by Playwright: what a person does on the page.

Each test opens its own page(s) on an in-process App, so it can check the
session behind a tab directly. Chromium renders WebGL in software here, so
page loads take a few seconds.
"""

from __future__ import annotations

import io
import socket
from typing import Any

import numpy as np
import pytest
from helpers import LOAD_S, WAIT_MS, WAIT_S, label_of, open_page, open_tab, push_button, slider_id

from app.live import record as R
from app.live.session import Session
from app.serve.server import App
from testkit.scripted import free_port, lean, wait_for
from vpp.records import RunResult

pytestmark = pytest.mark.slow  # every test here drives a real Chromium on a running app


def set_number(page: Any, label: str, value: float) -> None:
    """Type a value in the number box of the slider labelled ``label`` (as a person would), then Enter."""
    box = page.locator(f'[id="{slider_id(page, label)}"]').locator("xpath=..").locator("input").last
    box.fill(str(value))
    box.press("Enter")


def press_slider(page: Any, label: str, key: str, times: int) -> None:
    """Focus the slider's thumb and move it with the keyboard (one step per key press), as a person does: the keys go to
    the focused thumb (Playwright's ``locator.press`` would wait for the thumb to hold still over two frames first)."""
    thumb = page.locator(f'[id="{slider_id(page, label)}"] [role="slider"]')
    thumb.focus()
    for _ in range(times):
        page.keyboard.press(key)


def x_since(session: Session, t0: float) -> RunResult:
    with session.lock:
        return session.ring.window(session.t, session.t - t0, 100_000)


def test_page_loads_and_the_3d_canvas_is_not_blank(browser: Any, app: App) -> None:
    from PIL import Image

    ctx, page, session = open_page(browser, app)
    try:
        canvas = page.locator("canvas").first
        seen: list[tuple[int, float, float]] = []

        def drawn() -> bool:
            """The canvas shows the scene: many colours, contrast, and the arm in its own colours (URDF materials), not
            only the white background and grey grid (the scene fades in: polled until it shows)."""
            img = np.asarray(Image.open(io.BytesIO(canvas.screenshot())).convert("RGB"), dtype=float)
            colours = len(np.unique((img // 16).reshape(-1, 3), axis=0))
            saturated = float(((img.max(axis=2) - img.min(axis=2)) > 60).mean())
            seen.append((colours, float(img.std()), saturated))
            return min(img.shape[:2]) > 300 and colours > 20 and img.std() > 5.0 and saturated > 0.002

        try:
            wait_for(drawn, LOAD_S, "the scene on the canvas")
        except AssertionError:
            raise AssertionError(f"the canvas never showed the scene (colours, std, saturated fraction): {seen[-3:]}") from None
    finally:
        ctx.close()


def test_a_push_button_drives_x_out_of_the_funnel_and_back(browser: Any, app: App) -> None:
    """Paper Section IV: a large pulse (60 N here) leaves the nominal mode (some |x_i| > 1), then x returns inside."""
    ctx, page, session = open_page(browser, app)
    try:
        set_number(page, "pulse amplitude [N]", 60)
        wait_for(lambda: session.pulse_amplitude == 60.0, WAIT_S, "the amplitude to reach the session")
        t0 = session.t
        push_button(page, "+x").click()
        wait_for(lambda: np.abs(x_since(session, t0).x).max() > 1.0, WAIT_S, "|x| > 1 after the push")
        w = x_since(session, t0)
        assert w.mode.any(axis=1).any() and not w.mode[0].any()  # the mode changed: nominal -> contact reaction
        wait_for(lambda: session.t > t0 + 0.5 and not x_since(session, session.t - 0.05).mode.any(), WAIT_S, "the return to nominal")
        page.get_by_text("contact reaction", exact=False)  # the readout names the mode (not asserted: 5 Hz text)
    finally:
        ctx.close()


def test_moving_the_k_slider_changes_that_sessions_gain(browser: Any, app: App) -> None:
    ctx, page, session = open_page(browser, app)
    try:
        assert session.gains.k == pytest.approx(0.4)
        press_slider(page, "k [m/s]", "ArrowRight", 5)  # step 0.01
        wait_for(lambda: abs(session.gains.k - 0.45) < 1e-9, WAIT_S, "k = 0.45 in the session")
        assert session.sim.controller.gains.k == pytest.approx(0.45)
    finally:
        ctx.close()


def test_a_refused_value_is_notified_and_the_last_good_one_kept(browser: Any, app: App) -> None:
    """rho_inf >= rho0 makes no funnel: refused with a visible notification, the slider goes back (ρ in mm on the page)."""
    ctx, page, session = open_page(browser, app)
    try:
        open_tab(page, "Funnel")
        set_number(page, "ρ0 [mm]", 3)
        wait_for(lambda: session.performance.rho0 == pytest.approx(0.003), WAIT_S, "rho0 = 3 mm")
        set_number(page, "ρ∞ [mm]", 5)
        page.get_by_text("refused", exact=False).first.wait_for(timeout=WAIT_MS)
        assert session.performance.rho_inf == pytest.approx(0.001)
        box = page.locator(f'[id="{slider_id(page, "ρ∞ [mm]")}"]').locator("xpath=..").locator("input").last
        wait_for(lambda: box.input_value() == "1", WAIT_S, "the slider back at 1 mm")
    finally:
        ctx.close()


def test_two_pages_have_independent_sessions(browser: Any, app: App) -> None:
    ctx_a, page_a, a = open_page(browser, app)
    ctx_b, page_b, b = open_page(browser, app)
    try:
        assert a is not b and a.sim is not b.sim
        press_slider(page_a, "k [m/s]", "ArrowRight", 10)
        wait_for(lambda: abs(a.gains.k - 0.5) < 1e-9, WAIT_S, "k = 0.5 on page A")
        a.set_push(amplitude=60.0)  # out of the funnel (the default is Fig. 4's 10 N, which stays inside)
        t0 = b.t
        push_button(page_a, "+x").click()
        wait_for(lambda: np.abs(x_since(a, t0).x).max() > 1.0, WAIT_S, "A pushed out of its funnel")
        pushed = b.t
        wait_for(lambda: b.t > pushed + 0.5, WAIT_S, "B's run half a second on")
        assert b.gains.k == pytest.approx(0.4)
        assert not x_since(b, t0).mode.any()  # B never left the nominal mode
    finally:
        ctx_a.close()
        ctx_b.close()


def test_closing_one_page_mid_run_leaves_the_other_running(browser: Any, app: App) -> None:
    ctx_a, page_a, a = open_page(browser, app)
    ctx_b, page_b, b = open_page(browser, app)
    try:
        n = len(app.sessions)
        push_button(page_a, "−y").click()  # mid-update: a pulse in flight
        ctx_a.close()
        wait_for(lambda: len(app.sessions) == n - 1, WAIT_S, "the closed tab's session to be freed")
        assert all(s is not a for s in app.sessions.values())
        t0 = b.t
        wait_for(lambda: b.t > t0 + 1.0, WAIT_S, "the other page's run to go on")  # its pace is benchmarks/soak.py's (churn)
        assert b.playing and push_button(page_b, "+x").is_visible()
    finally:
        ctx_b.close()


def test_download_csv_gives_the_recording(browser: Any, app: App) -> None:
    ctx, page, session = open_page(browser, app)
    try:
        open_tab(page, "Record")
        with page.expect_download(timeout=WAIT_MS) as info:
            page.get_by_role("button", name="Download CSV").click()
        text = open(info.value.path()).read()
        lines = text.splitlines()
        assert lines[0].startswith("# units") and lines[1] == "# law: VPP (proposed)"
        assert lines[2].split(",") == R.CSV_HEADER
        assert len(lines) > 10
    finally:
        ctx.close()


def test_shared_mode_gives_every_tab_one_simulation(browser: Any) -> None:
    shared = App(port=free_port(), shared=True).start()
    try:
        ctx_a, page_a, _ = open_shared(browser, shared)
        ctx_b, page_b, _ = open_shared(browser, shared)
        assert list(shared.sessions) == ["shared"]
        s = shared.sessions["shared"]
        press_slider(page_a, "k [m/s]", "ArrowRight", 3)
        wait_for(lambda: abs(s.gains.k - 0.43) < 1e-9, WAIT_S, "k = 0.43 from tab A")
        press_slider(page_b, "k [m/s]", "ArrowRight", 2)
        wait_for(lambda: abs(s.gains.k - 0.45) < 1e-9, WAIT_S, "k = 0.45 from tab B, which saw A's move")
        ctx_a.close()
        ctx_b.close()
    finally:
        shared.stop()


def open_shared(browser: Any, app: App) -> tuple[Any, Any, None]:
    ctx = browser.new_context(viewport={"width": 1400, "height": 900})
    page = ctx.new_page()
    page.goto(lean(app.url))
    push_button(page, "+x").wait_for(timeout=LOAD_S * 1000)
    return ctx, page, None


def test_the_server_stops_and_frees_its_port_with_a_page_open(browser: Any) -> None:
    """After stop() nothing listens and a new app gets the same port back.

    (The browser's closed connections linger in TIME-WAIT on the server's
    side, which only a bind without SO_REUSEADDR, like testkit.scripted.port_is_free, minds.)
    """
    port = free_port()
    a = App(port=port).start()
    ctx, page, session = open_page(browser, a)
    a.stop()
    assert a.sessions == {}
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=2.0)
    again = App(port=port).start()  # viser would move to the next port if this one were taken
    try:
        assert again.server is not None and again.server.get_port() == port
    finally:
        again.stop()
        ctx.close()


def test_workers_behind_one_port_each_take_a_tab(browser: Any) -> None:
    """vpp-app --workers 2: two tabs on the one port land in two worker processes; stop ends them and frees the port."""
    from app.serve.front import Front

    port = free_port()
    front = Front("127.0.0.1", port, workers=2).start()
    ctx = None
    try:
        assert front.port == port and all(w.alive for w in front.workers)
        ctx = browser.new_context(viewport={"width": 1200, "height": 800})
        pages = [ctx.new_page(), ctx.new_page()]
        for page in pages:
            page.goto(lean(front.url))
            push_button(page, "+x").wait_for(timeout=LOAD_S * 1000)
        wait_for(lambda: front.tabs() == [1, 1], WAIT_S, "one tab per worker")
        pages[0].close()
        wait_for(lambda: sorted(front.tabs()) == [0, 1], WAIT_S, "the closed tab to leave its worker")
    finally:
        if ctx is not None:
            ctx.close()
        front.stop()
    assert not any(w.alive for w in front.workers)
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=2.0)


def test_lessons_menu_opens_a_lesson_page(browser: Any, app: App) -> None:
    """The app links the lessons: 'Open lesson' starts lesson 1's page and shows its link, which serves the lesson."""
    ctx, page, _ = open_page(browser, app)
    try:
        open_tab(page, "Lessons")
        label_of(page, "lesson").click()
        page.get_by_role("option", name="Lesson 1: The funnel").click()  # the menu starts at lesson 0, the toolkit
        page.get_by_role("button", name="Open lesson").click()
        link = page.locator('a[target="_blank"][href^="http://127.0.0.1:"]').first  # a lesson opens in a new tab
        link.wait_for(timeout=LOAD_S * 1000)
        href = link.get_attribute("href")
        assert href is not None
        lesson = ctx.new_page()
        lesson.goto(lean(href))
        lesson.get_by_text("The funnel").first.wait_for(timeout=LOAD_S * 1000)
    finally:
        ctx.close()
