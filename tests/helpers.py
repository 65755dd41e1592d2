"""What several test files share (test files import this module, never one another): driving the live app's page in
Chromium (a tab and its session, the panel's buttons, tabs and sliders) and checking a standalone replay opened from
``file://`` (test_replay.py's recorder, test_site.py's site).

A replay is opened with every request outside its folder blocked and counted: it must load nothing from outside, log
no console error, change while it plays, and show the arm displaced at the pulse. Displaced is a comparison of pixels
at the same instant against a replay of the same run without the push: identical before the push (a few pixels of
antialiasing), far apart at it.

The client and the polling (:func:`testkit.scripted.wait_for`) are testkit's; nothing here measures a speed.
"""

from __future__ import annotations

import atexit
import functools
import io
import re
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from app.live.session import Session
from app.page.view import View
from app.serve.server import App
from lessons import site as S
from testkit.scripted import lean, wait_for

LOAD_S = 120.0
"""How long a page may take to load (software WebGL on a loaded machine: usually a few seconds)."""
WAIT_S = 120.0
"""How long a test waits for what a click or an edit should bring about (a session's state, a run's progress, a page's
text): generous, as the machine may be busy with other work (two cores shared at a load of 40 once made 30 s too short
for 0.5 s of a run); a wait ends as soon as its condition holds."""
WAIT_MS = WAIT_S * 1000  # Playwright's timeouts are in ms


# ---------------------------------------------------------------------- the live app's page
def open_page(
    browser: Any, app: App, width: int = 1280, height: int = 720, phone: bool = False, query: str = ""
) -> tuple[Any, Any, Session]:
    """A new tab on the app (``query``: more of the address's options, as "projector=1"); returns (context, page, its
    session) once the session runs."""
    before = set(app.sessions)
    ctx = browser.new_context(viewport={"width": width, "height": height}, accept_downloads=True, is_mobile=phone, has_touch=phone)
    page = ctx.new_page()
    page.goto(lean(app.url) + (f"&{query}" if query else ""))
    page.wait_for_selector("canvas", timeout=LOAD_S * 1000)
    (key,) = wait_for(lambda: list(set(app.sessions) - before), LOAD_S, "the tab's session")
    session = app.sessions[key]
    push_button(page, "+x").wait_for(timeout=LOAD_S * 1000)
    wait_for(lambda: session.t > 0.2, LOAD_S, "the session to run")
    return ctx, page, session


def view_of(app: App, session: Session) -> View:
    """The view (app.page.view.View) that shows ``session``."""
    return next(v for v in app.views.values() if v.session is session)


def pause(page: Any, session: Session) -> None:
    """Click Pause, as a person would, and wait for the session to stop. For the checks of layout: a still scene is not
    drawn again, and software WebGL no longer takes each of Playwright's steps 0.5 s of waiting for a frame."""
    page.get_by_role("button", name="Pause", exact=True).first.click()
    wait_for(lambda: not session.playing, WAIT_S, "the pause")
    page.get_by_role("button", name="Play", exact=True).first.wait_for(timeout=WAIT_MS)


def push_button(page: Any, axis: str) -> Any:
    """The Push button of one axis (a button of the "Push" group)."""
    return page.get_by_role("button", name=axis, exact=True).first


def open_tab(page: Any, name: str) -> None:
    """Show one tab of the control panel's folded settings (Funnel, Push, Task, Record, Lessons)."""
    page.get_by_role("tab", name=name, exact=True).first.click()


def slider_id(page: Any, label: str) -> str:
    return label_of(page, label).get_attribute("for")


def label_of(page: Any, label: str) -> Any:
    """The widget label whose whole text is ``label`` (a regular expression: Playwright's :text-is() misreads "k [m/s]")."""
    return page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first


# ---------------------------------------------------------------------- a replay opened from file://
SCENE: dict[str, float] = {"x": 0, "y": 0, "width": 800, "height": 540}
"""The part of an 800x600 viewport above viser's playback bar."""
SAME_MAX = 0.003
"""Largest fraction of changed 2x2 blocks between two renders of the same state (antialiasing, a label's edge)."""
MOVED_MIN = 0.005
"""Smallest fraction of changed 2x2 blocks that counts as a visible change (about 500 blocks of 108 000)."""
STILL_S = 0.3
"""A rendered scene is settled when two screenshots this far apart agree (software WebGL takes a moment to draw a new
state): the interval is part of what "settled" means, not a wait for something else."""


class Opened:
    """A file opened in its own browser context, every request outside ``folder`` blocked and counted."""

    def __init__(
        self, browser: Any, path: Path, folder: Path | None = None, width: int = 800, height: int = 600, stub: str | None = None
    ) -> None:
        """``stub``: a subfolder whose files are answered with an empty page (a page's replay iframes, opened on their own)."""
        self.ctx = browser.new_context(viewport={"width": width, "height": height})
        self.page = self.ctx.new_page()
        self.outside: list[str] = []
        self.errors: list[str] = []
        root = (folder or path.parent).resolve().as_uri() + "/"

        def route(r: Any) -> None:
            url = r.request.url
            if stub is not None and url.startswith(root + stub):
                r.fulfill(status=200, content_type="text/html", body="<!doctype html><title>stub</title>")
            elif url.startswith((root, "data:", "blob:")):
                r.continue_()
            else:
                self.outside.append(url)
                r.abort()

        self.page.route("**/*", route)
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto(path.resolve().as_uri())

    def __enter__(self) -> Opened:
        return self

    def __exit__(self, *exc: object) -> None:
        self.ctx.close()


def shot(page: Any, clip: dict[str, float] = SCENE) -> np.ndarray:
    """The page's pixels in ``clip`` (RGB, as int16: differences do not wrap)."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.screenshot(clip=clip))).convert("RGB")).astype(np.int16)


def changed(a: np.ndarray, b: np.ndarray) -> float:
    """The fraction of 2x2 pixel blocks whose mean colours differ by more than 40 levels in some channel.

    Blocks, not pixels: viser lowers a slow page's render resolution by itself (a canvas of 700x490 for an 800x560
    view, seen under software WebGL), and the upscaled picture moves every edge by a fraction of a pixel; the same
    scene at two resolutions then differed in 0.2-0.3 % of its pixels, in 0.005 % of its blocks.
    """
    h, w = (min(a.shape[0], b.shape[0]) // 2) * 2, (min(a.shape[1], b.shape[1]) // 2) * 2

    def blocks(x: np.ndarray) -> np.ndarray:
        return x[:h, :w].reshape(h // 2, 2, w // 2, 2, x.shape[2]).mean(axis=(1, 3))

    return float((np.abs(blocks(a) - blocks(b)).max(axis=2) > 40).mean())


def player_time(page: Any) -> float:
    return float(page.locator("input").first.input_value() or "nan")


def loaded(opened: Opened) -> None:
    """Wait until the player shows its time box and has played a second of its run (viser's scene fades in over its
    first moments, so the scene compared is the one drawn in full)."""
    page = opened.page
    page.wait_for_selector("canvas", timeout=LOAD_S * 1000)
    page.locator("input").first.wait_for(timeout=LOAD_S * 1000)
    wait_for(lambda: player_time(page) > 0.0, LOAD_S, "the replay to play")
    page.add_style_tag(content="#vpp-overlay { display: none; }")  # the scene alone is compared (its x(t) differs by run)
    start = player_time(page)

    def played_a_second() -> bool:
        t = player_time(page)
        return t >= start + 1.0 or t < start  # or it looped

    wait_for(played_a_second, LOAD_S, "a second of the replay played")


def seek(page: Any, t: float) -> np.ndarray:
    """Pause the player at ``t`` (its time box) and return the rendered scene."""
    box = page.locator("input").first
    if not page.evaluate("window.__vppPaused === true"):  # a playing player re-renders its time box every frame
        page.locator("canvas").last.click(position={"x": 5, "y": 5})  # focus off the inputs: the space bar pauses
        page.keyboard.press("Space")
        page.evaluate("window.__vppPaused = true")
    box.fill(f"{t:.2f}")
    wait_for(lambda: abs(player_time(page) - t) < 0.06, WAIT_S, f"the player at t = {t}")
    return settled(page)


def settled(page: Any, timeout: float = 20.0) -> np.ndarray:
    """The scene once two renders :data:`STILL_S` apart agree (the last render if none agree within ``timeout``)."""
    last = shot(page)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        time.sleep(STILL_S)  # the interval that defines "settled" (STILL_S)
        now = shot(page)
        if changed(last, now) < 1e-4:
            return now
        last = now
    return last


def moved(before: np.ndarray, page: Any) -> float:
    """The fraction of the scene changed since the render ``before``, if it counts as a visible change
    (:data:`MOVED_MIN`), else 0."""
    f = changed(before, shot(page))
    return f if f > MOVED_MIN else 0.0


def check_replay(browser: Any, path: Path, reference: Path, before: float, pulse: float, folder: Path | None = None) -> dict[str, float]:
    """The checks of a replay against the replay of the same run without the push (player times ``before`` the push and at
    its ``pulse``): nothing from outside, no console error, it moves while playing, same scene before the push, the arm
    displaced at it. Returns the measured fractions."""
    out: dict[str, float] = {}
    frames = {}
    for name, p in (("replay", path), ("reference", reference)):
        with Opened(browser, p, folder) as o:
            loaded(o)
            if name == "replay":
                a = shot(o.page)
                out["playing"] = wait_for(lambda a=a, page=o.page: moved(a, page), LOAD_S, "the scene to change while it plays")
            frames[name] = (seek(o.page, before), seek(o.page, pulse))
            assert not o.outside, f"{p.name} requested outside its folder: {o.outside[:5]}"
            assert not o.errors, f"{p.name} logged console errors: {o.errors[:5]}"
    out["before"] = changed(frames["replay"][0], frames["reference"][0])
    out["pulse"] = changed(frames["replay"][1], frames["reference"][1])
    print(f"{path.name} against {reference.name}: fraction of the scene's 2x2 blocks changed {out}")
    assert out["before"] < SAME_MAX, f"{path.name}: before the push it differs from the run without it ({out})"
    assert out["pulse"] > MOVED_MIN and out["pulse"] > 5 * out["before"], f"{path.name}: the arm is not displaced at the pulse ({out})"
    return out


@functools.cache
def site_build() -> S.Built:
    """The static site built once per test process (test_search.py and test_a11y.py read it; nothing writes to it)."""
    out = Path(tempfile.mkdtemp(prefix="vpp-site-"))
    atexit.register(shutil.rmtree, out, True)
    return S.build(out, progress=False)
