"""Every robot the app offers, in a real headless Chromium (Debian's): its arm is drawn, its simulated time
advances, a push acts; and a view that cannot be built says why in the page.

The UR5's meshes are COLLADA files: this is what fails on an install without pycollada.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import app.serve.server as server_module
from app.serve.server import App
from testkit.scripted import TabThread, free_port, lean, wait_for
from vpp.robot import robot_names

pytestmark = pytest.mark.slow  # every test here drives a real Chromium on a running app

LOAD_S = 90.0
SHOTS = Path("/tmp/vpp-screenshots")


def shown_t(page: Any) -> float | None:
    """The simulated time the page's status line shows (t = 1.23 s)."""
    text = page.locator("text=/t = [0-9.]+ s/").first.inner_text(timeout=LOAD_S * 1000)
    try:
        return float(text.split("t = ", 1)[1].split(" s", 1)[0])
    except (IndexError, ValueError):
        return None


@pytest.mark.parametrize("robot", robot_names())
def test_every_robot_is_drawn_runs_and_takes_a_push_in_chromium(browser: Any, app: App, robot: str) -> None:
    """Chosen in the page's robot menu (the UR5 used to freeze the tab): all its visual geometries are in the
    tab's scene, the page's clock advances, and the push "+x" puts the pulse force on the end effector."""
    before = set(app.sessions)
    ctx = browser.new_context(viewport={"width": 1366, "height": 768})
    try:
        page = ctx.new_page()
        page.goto(lean(app.url))
        page.wait_for_selector("canvas", timeout=LOAD_S * 1000)
        (key,) = wait_for(lambda: list(set(app.sessions) - before), LOAD_S, "the tab's session")
        view = app.views[key]
        page.get_by_role("button", name="+x", exact=True).wait_for(timeout=LOAD_S * 1000)
        if view.session.robot_name != robot:
            page.get_by_role("tab", name="Task").click()
            select = page.locator('label:text-is("robot")').first.get_attribute("for")
            page.locator(f'[id="{select}"]').click()
            page.get_by_role("option", name=robot, exact=True).click()
            wait_for(lambda: view.session.robot_name == robot, LOAD_S, f"the session to load {robot}")
        geoms = view.session.sim.robot.visual_model.ngeoms

        def drawn() -> bool:
            vis = getattr(view.scene, "vis", None)
            return vis is not None and vis.visual_model.ngeoms == geoms and len(vis.frames) >= geoms

        wait_for(drawn, LOAD_S, "every link's mesh in the tab's scene")
        t0 = wait_for(lambda: shown_t(page), LOAD_S, "the status line")
        wait_for(lambda: (shown_t(page) or 0.0) > t0 + 0.5, LOAD_S, "the page's clock to advance")
        assert key in app.views, "the view was dropped (its build failed)"
        t_push = view.session.t
        page.get_by_role("button", name="+x", exact=True).click()

        def pushed() -> bool:
            with view.session.lock:
                w = view.session.ring.window(view.session.t, view.session.t - t_push + 0.01, 10_000)
            return bool(np.abs(w.force("pulse")[:, 0]).max() > 1.0) if len(w.t) else False

        wait_for(pushed, 20, "the pulse force")
        SHOTS.mkdir(exist_ok=True)
        page.screenshot(path=str(SHOTS / f"robot-{robot}.png"))
    finally:
        ctx.close()


def test_a_view_that_cannot_be_built_says_why_in_the_page(browser: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    """A missing mesh reader (what the UR5 met without pycollada) must not leave a silent, empty tab."""

    class Broken:
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            raise ImportError("pycollada is needed to read COLLADA meshes")

    monkeypatch.setattr(server_module, "View", Broken)
    a = App(port=free_port()).start()
    try:
        assert a.server is not None
        tab = TabThread(f"ws://127.0.0.1:{a.server.get_port()}").start()
        tab.wait_for(lambda t: any("pycollada" in b for _, b in t.notifications), 30, "the notification")
        tab.stop()
        ctx = browser.new_context(viewport={"width": 1366, "height": 768})
        try:
            page = ctx.new_page()
            page.goto(lean(a.url))
            page.get_by_text("ImportError: pycollada is needed", exact=False).first.wait_for(timeout=LOAD_S * 1000)
        finally:
            ctx.close()
        assert not a.views
    finally:
        a.stop()
