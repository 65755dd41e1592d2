"""The page as a class sees it (issue 9), in a real headless Chromium: layout at laptop, projector and phone
sizes, the comparison, and the paper's scenarios.

The layout checks read element bounding boxes: at 1366x768 and 1920x1080,
on load and without scrolling, the 3D scene, the x(t) plot, the V(x) plot
and the Push buttons are all inside the viewport. At phone size every
control can be scrolled to inside viewer's bottom sheet.
"""

from __future__ import annotations

import io
import re
from typing import Any

import numpy as np
import pytest
from helpers import LOAD_S, WAIT_MS, WAIT_S, label_of, open_page, pause, push_button, slider_id, view_of

from app.page.plots import X_TITLE
from app.serve.server import App
from testkit.scripted import free_port, lean, wait_for

pytestmark = pytest.mark.slow  # every test here drives a real Chromium on a running app

V_TITLE = "potential V(x)"
TABBED = {  # control label -> the tab it is folded in (None: always shown)
    "pulse amplitude [N]": None,
    "scenario": None,
    "controller": None,
    "Compare": None,
    "compare with": None,
    "k [m/s]": None,
    "ks [1/s]": None,
    "Kv [N s/m]": None,
    "ρ∞ [mm]": None,
    "ρ0 [mm]": "Funnel",
    "l [1/s]": "Funnel",
    "pulse duration [s]": "Push",
    "drag stiffness [N/m]": "Push",
    "robot": "Task",
    "speed [×]": "Task",
    "delay [s]": "Task",
    "timeline [s]": "Record",
}
BUTTONS = {"Play": None, "Step": None, "Reset": None, "+x": None, "−z": None, "Run scenario": None,
           "Spring obstacle": "Push", "Push along direction": "Push", "Download CSV": "Record"}  # fmt: skip


def inside(box: dict[str, float] | None, width: int, height: int) -> bool:
    return (
        box is not None
        and box["x"] >= -0.5
        and box["y"] >= -0.5
        and box["x"] + box["width"] <= width + 0.5
        and box["y"] + box["height"] <= height + 0.5
    )


def plot(page: Any, title: str) -> Any:
    return page.locator(".uplot", has_text=title).first


@pytest.mark.parametrize("size", [(1366, 768), (1920, 1080)])
def test_scene_x_plot_v_plot_and_push_are_on_screen_at_load(browser: Any, app: App, size: tuple[int, int], tmp_path: Any) -> None:
    from PIL import Image

    w, h = size
    ctx, page, session = open_page(browser, app, w, h)
    with ctx:
        plot(page, X_TITLE).wait_for(timeout=LOAD_S * 1000)
        pause(page, session)  # the layout is the same paused; the checks below then wait for no frames
        boxes = {
            "x(t) plot": plot(page, X_TITLE).bounding_box(),
            "V(x) plot": plot(page, V_TITLE).bounding_box(),
            **{f"Push {a}": push_button(page, a).bounding_box() for a in ("+x", "−x", "+y", "−y", "+z", "−z")},
        }
        for name, box in boxes.items():
            assert inside(box, w, h), f"{name} is not fully inside the {w}x{h} viewport: {box}"
            assert box is not None and box["width"] > 20 and box["height"] > 15
        x_box, v_box = boxes["x(t) plot"], boxes["V(x) plot"]
        assert x_box is not None and v_box is not None and x_box["height"] > 150 and v_box["height"] > 120
        # the scene: the canvas sits between the two docked panels, fully on screen, a good part of the width
        panel_right = max(x_box["x"] + x_box["width"], v_box["x"] + v_box["width"])
        push_left = min(b["x"] for k, b in boxes.items() if k.startswith("Push") and b is not None)
        canvas = page.locator("canvas").first.bounding_box()
        assert inside(canvas, w, h), f"the 3D scene is not fully inside the viewport: {canvas}"
        assert canvas is not None and canvas["x"] >= panel_right and canvas["x"] + canvas["width"] <= push_left
        assert canvas["width"] > 0.3 * w and canvas["height"] > 0.9 * h, "the 3D scene is too small"
        # the screenshot keeps the layout honest: the scene is drawn (not one colour) and the x(t) plot has its curves
        png = page.screenshot(path=str(tmp_path / f"page-{w}x{h}.png"))
        img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
        scene = img[int(0.2 * h) : int(0.8 * h), int(canvas["x"]) + 10 : int(canvas["x"] + canvas["width"]) - 10]
        assert len(np.unique((scene // 16).reshape(-1, 3), axis=0)) > 20, "the scene area shows (almost) one colour"
        xp = img[int(x_box["y"]) : int(x_box["y"] + x_box["height"]), int(x_box["x"]) : int(x_box["x"] + x_box["width"])]
        red = (xp[..., 0] > 150) & (xp[..., 1] < 100) & (xp[..., 2] < 100)
        assert red.sum() > 20, "the x_x curve (red) is not drawn in the x(t) plot"


def test_a_phone_reaches_every_control(browser: Any, app: App) -> None:
    """390x844 (viser's mobile bottom sheet): each control can be brought inside the viewport, tabs opened as needed
    (the run paused first: its first button then reads Play)."""
    w, h = 390, 844
    ctx, page, session = open_page(browser, app, w, h, phone=True)
    with ctx:
        pause(page, session)
        for name, tab in [*TABBED.items(), *BUTTONS.items()]:
            if tab is not None:
                tab_el = page.get_by_role("tab", name=tab, exact=True).first
                tab_el.scroll_into_view_if_needed()
                tab_el.click()
            if name in BUTTONS:
                el = page.get_by_role("button", name=name, exact=True).first
            else:
                el = page.locator("label").filter(has_text=re.compile(f"^{re.escape(name)}$")).first
            el.scroll_into_view_if_needed(timeout=WAIT_MS)
            if not inside(el.bounding_box(), w, h):  # "if needed" may stop with the control a pixel past the sheet's edge
                el.evaluate("e => e.scrollIntoView({block: 'center'})")
            assert inside(el.bounding_box(), w, h), f"{name} cannot be brought on screen at {w}x{h}"
        # the plots are a section of the sheet too: it opens and shows x(t)
        page.get_by_text("Plots", exact=True).first.scroll_into_view_if_needed()
        page.get_by_text("Plots", exact=True).first.click()
        x = plot(page, X_TITLE)
        for _ in range(5):  # the opened section may mount its plots again: a node detached mid-scroll is looked up anew
            try:
                x.scroll_into_view_if_needed(timeout=WAIT_MS)
                break
            except Exception as exc:  # Playwright's Error (imported only where Chromium runs)
                if "not attached" not in str(exc):
                    raise
        assert inside(x.bounding_box(), w, h)


def test_compare_runs_a_second_arm_and_a_push_reaches_both(browser: Any, app: App) -> None:
    """Compare with the stiff impedance, push 40 N: both lanes feel it; VPP yields (|e| tens of mm), the stiff law holds."""
    ctx, page, session = open_page(browser, app)
    with ctx:
        label_of(page, "Compare").click()
        wait_for(lambda: session.twin is not None, WAIT_S, "the comparison lane")
        wait_for(lambda: session.t > 0.5, WAIT_S, "the restarted run")
        plot(page, "(stiff impedance)").wait_for(timeout=WAIT_MS)  # the plots have the dashed series of the comparison
        view = next(v for v in app.views.values() if v.session is session)
        rebuilds, frames = view.rebuilds, view.frames
        wait_for(lambda: view.frames > frames + 10, WAIT_S, "frames after the rebuild")
        assert view.rebuilds == rebuilds  # the comparison was built once, not on every frame
        session.set_push(amplitude=40.0)  # Fig. 5's pulse (the default is Fig. 4's 10 N)
        push_button(page, "+x").click()
        wait_for(lambda: len(session.since_disturbance()) == 2 and session.t > session.last_disturbance_t + 0.5, WAIT_S, "the push")  # type: ignore[operator]
        vpp_, stiff = session.since_disturbance()
        assert vpp_.peak_force == pytest.approx(40.0, rel=0.02) and stiff.peak_force == pytest.approx(40.0, rel=0.02)
        assert vpp_.max_error > 10 * stiff.max_error
        page.locator("p").filter(has_text="peak |Fc|").filter(has_text="stiff impedance").first.wait_for(timeout=WAIT_MS)


def test_a_scenario_runs_from_the_page_with_its_caption(browser: Any, app: App) -> None:
    """Scenario Fig. 5: the run restarts, the 40 N pulse comes at 0.95 s, the caption says what to watch, the run pauses at 3 s."""
    ctx, page, session = open_page(browser, app)
    with ctx:
        label_of(page, "scenario").click()
        page.get_by_role("option", name="Fig. 5: 40 N pulse (contact reaction)").click()
        page.get_by_role("button", name="Run scenario").click()
        wait_for(lambda: session.scenario is not None and session.scenario.name == "fig5", WAIT_S, "the scenario")
        page.get_by_text("40 N pulse along x at t = 0.95 s", exact=False).first.wait_for(timeout=WAIT_MS)
        wait_for(lambda: not session.playing, WAIT_S, "the pause at the end of the run")
        assert session.t == pytest.approx(3.0)
        w = session.ring.window(3.0, 3.0, 100_000)
        assert w.mode.any() and np.abs(w.force("pulse")[:, 0]).max() == pytest.approx(40.0, rel=0.01)
        page.get_by_role("button", name="Play", exact=True).first.wait_for(timeout=WAIT_MS)


# ----------------------------------------------------------------------------- a teacher's first ten minutes (issue 25)
def test_nothing_silent_a_push_on_a_paused_run_plays_and_restarts_keep_playing(browser: Any, app: App, tmp_path: Any) -> None:
    """1366x768: Pause, then a push plays the run; a scenario's end says so; Reset after it plays from t = 0; Compare and a
    robot switch keep the play state; the default pulse is Fig. 4's 10 N, Fig. 5's caption says why x_x goes to -3."""
    ctx, page, session = open_page(browser, app, 1366, 768)
    with ctx:
        box = page.locator(f'[id="{slider_id(page, "pulse amplitude [N]")}"]').locator("xpath=..").locator("input").last
        assert box.input_value() == "10"
        page.get_by_role("button", name="Pause", exact=True).first.click()
        wait_for(lambda: not session.playing, WAIT_S, "the pause")
        t0 = session.t
        push_button(page, "+x").click()
        wait_for(lambda: session.playing and session.t > t0 + 0.3, WAIT_S, "the push to play the paused run")
        page.get_by_role("button", name="Pause", exact=True).first.wait_for(timeout=WAIT_MS)
        marks = page.locator("p").filter(has_text="Push marks")
        marks.filter(has_text=re.compile(r"(9\.\d+|10(\.0+)?) N\s*at t =")).first.wait_for(timeout=WAIT_MS)
        page.screenshot(path=str(tmp_path / "pushed.png"))
        label_of(page, "scenario").click()
        page.get_by_role("option", name="Fig. 5: 40 N pulse (contact reaction)").click()
        page.get_by_role("button", name="Run scenario").click()
        page.get_by_text("the arm yields to the push", exact=False).first.wait_for(timeout=WAIT_MS)
        wait_for(lambda: not session.playing and session.t == pytest.approx(3.0), WAIT_S, "the scenario's end")
        page.get_by_text("Scenario ended", exact=False).first.wait_for(timeout=WAIT_MS)
        page.get_by_role("button", name="Reset", exact=True).first.click()
        wait_for(lambda: session.playing and 0.0 < session.t < 2.0, WAIT_S, "Reset to play (the scenario's pause was not the teacher's)")
        label_of(page, "Compare").click()
        wait_for(lambda: session.twin is not None and session.playing, WAIT_S, "Compare, still playing")
        page.get_by_role("button", name="Pause", exact=True).first.click()
        wait_for(lambda: not session.playing, WAIT_S, "the pause")
        label_of(page, "Compare").click()
        wait_for(lambda: session.twin is None, WAIT_S, "Compare off")
        assert not session.playing  # the teacher had paused it: still paused


def test_the_funnel_is_never_larger_than_the_arm_and_a_push_stays_visible(browser: Any, app: App) -> None:
    """After Reset (t = 0, ρ0 = 20 mm) the box is at most a quarter of the arm, its factor written beside it; a push's
    arrow is held at its peak, its line in the label, fading after the pulse; the comparison's e series is named e_x (…)."""
    from viewer.scene import ARM_FRACTION, arm_size
    from vpp.robot import fresh_robot

    ctx, page, session = open_page(browser, app, 1366, 768)
    with ctx:
        view = view_of(app, session)
        page.get_by_role("button", name="Pause", exact=True).first.click()
        page.get_by_role("button", name="Reset", exact=True).first.click()
        wait_for(lambda: session.t == 0.0 and view._shown_t == 0.0, WAIT_S, "the reset, shown")
        side = float(view.scene.funnel.dimensions[0])
        assert side <= ARM_FRACTION * arm_size(fresh_robot("paper")) + 1e-9
        assert view.scene.funnel_label.text.startswith("funnel ×2\n")  # ρ0 = 20 mm drawn ×2 (×50 would be 2 m)
        push_button(page, "+x").click()  # plays the paused run
        wait_for(lambda: session.last_disturbance_t is not None, WAIT_S, "the pulse")
        pushed = float(session.last_disturbance_t or 0.0)  # may be 0.0: the push plays the reset run from t = 0
        # the view's drawn time, not the session's (which runs ahead of the last frame drawn on a busy machine)
        wait_for(lambda: view._shown_t > pushed + 0.6, WAIT_S, "after the pulse, drawn")
        arrows = view.scene.forces
        text = view.scene.funnel_label.text  # the scene's one label prints the arrow's line
        held = re.search(r"^pulse peak (\d+\.\d) N$", text, re.MULTILINE)  # held 0.5 s after it ended
        # the largest force of the frames shown: the 10 N pulse's peak, or just under it when a busy machine shows fewer
        # frames (9.8 N seen), as the Push marks above
        assert arrows._shown["pulse"] and held is not None and 9.0 <= float(held[1]) <= 10.0, text
        wait_for(lambda: view._shown_t > pushed + 2.2, WAIT_S, "the fade's end, drawn")
        wait_for(lambda: not arrows._shown["pulse"], WAIT_S, "the arrow gone after its fade")
        label_of(page, "Compare").click()
        plot(page, "e_x (stiff impedance)").wait_for(timeout=WAIT_MS)


def test_units_lessons_and_the_small_things_at_1366(browser: Any, app: App, tmp_path: Any) -> None:
    """Every slider label carries its unit (ρ in mm: ρ0 reads 20); the title is whole; the Push buttons are one row;
    no tooltip over the status line after a click; Lessons ↗ is seen without scrolling and a lesson opens in a new tab."""
    ctx, page, session = open_page(browser, app, 1366, 768)
    with ctx:
        pause(page, session)  # nothing here needs the run to move (Reset below keeps it paused)
        labels: set[str] = set()
        for tab in ("Funnel", "Push", "Task", "Record"):  # a tab's widgets are in the page while it is open
            page.get_by_role("tab", name=tab, exact=True).first.click()
            labels |= set(
                page.evaluate(
                    "[...document.querySelectorAll('label')]"
                    ".filter(l => document.getElementById(l.htmlFor)?.querySelector('[role=slider]'))"
                    ".map(l => l.textContent)"
                )
            )
        assert {"speed [×]", "delay [s]", "l [1/s]", "timeline [s]"} <= labels, labels
        assert len(labels) >= 12 and all(re.search(r"\[[^\]]+\]$", t) for t in labels), labels
        page.get_by_role("tab", name="Funnel", exact=True).first.click()
        box = page.locator(f'[id="{slider_id(page, "ρ0 [mm]")}"]').locator("xpath=..").locator("input").last
        assert box.input_value() == "20"
        page.get_by_text("vpp · live demonstrator", exact=True).first.wait_for(timeout=WAIT_MS)
        ys = {a: push_button(page, a).bounding_box()["y"] for a in ("+x", "−z")}  # type: ignore[index]
        assert abs(ys["+x"] - ys["−z"]) < 2, ys
        page.get_by_role("button", name="Reset", exact=True).first.hover()
        page.get_by_role("button", name="Reset", exact=True).first.click()
        page.wait_for_timeout(800)
        assert not page.locator('[role="tooltip"]').is_visible()
        line = page.get_by_text("Lessons ↗", exact=False).first
        assert inside(line.bounding_box(), 1366, 768)
        page.get_by_role("tab", name="Lessons", exact=True).first.click()
        page.get_by_role("button", name="Open lesson").click()
        link = page.locator('a[target="_blank"][href^="http://127.0.0.1:"]').first
        link.wait_for(timeout=LOAD_S * 1000)
        with ctx.expect_page(timeout=LOAD_S * 1000) as new:
            link.click()
        assert new.value.url.rstrip("/") == (link.get_attribute("href") or "").rstrip("/")
        new.value.wait_for_selector("canvas", timeout=LOAD_S * 1000)
        assert push_button(page, "+x").is_visible()  # the demonstrator's own tab is still there
        page.screenshot(path=str(tmp_path / "desk.png"))


def test_a_phone_shows_the_arm_the_push_buttons_and_a_live_plot_together(browser: Any, app: App, tmp_path: Any) -> None:
    """390x844: without scrolling, the scene above the sheet, the Push buttons and the compact x(t) plot on screen; the
    sheet spans the width; touch targets at least 40 px tall."""
    from viewer.style import TOUCH_PX

    w, h = 390, 844
    ctx, page, session = open_page(browser, app, w, h, phone=True)
    with ctx:
        phone = page.locator(".uplot", has_text="x = e/ρ against ±1 (live)").first
        phone.wait_for(timeout=LOAD_S * 1000)
        pause(page, session)  # the layout is the same paused (the first run button then reads Play)
        buttons = {a: push_button(page, a).bounding_box() for a in ("+x", "−x", "+y", "−y", "+z", "−z")}
        for name, b in {**buttons, "x(t)": phone.bounding_box()}.items():
            assert inside(b, w, h), f"{name} is not on screen: {b}"
        top = min(b["y"] for b in buttons.values() if b is not None)
        assert top > 0.3 * h  # the upper part of the screen is the scene's: the arm
        for name in ("Play", "Reset", "+x", "Run scenario"):
            b = page.get_by_role("button", name=name, exact=True).first.bounding_box()
            assert b is not None and b["height"] >= TOUCH_PX - 0.5, f"{name}: {b}"
        sheet = page.get_by_role("button", name="Play", exact=True).first.evaluate(
            "e => { while (e && getComputedStyle(e).position !== 'fixed') e = e.parentElement;"
            " return e ? e.getBoundingClientRect().width : 0 }"
        )
        assert sheet >= w - 1
        page.screenshot(path=str(tmp_path / "phone.png"))


def test_a_watchers_refused_edit_shows_the_teachers_value_and_a_watcher_saves_a_replay(browser: Any) -> None:
    """Shared, with a teacher: a watcher's typed k is refused and its box shows the teacher's k again; Save replay works."""
    shared = App(port=free_port(), shared=True, teacher_key="the-teacher").start()  # a tab without the front's key watches
    try:
        ctx = browser.new_context(viewport={"width": 1366, "height": 768}, accept_downloads=True)
        page = ctx.new_page()
        page.goto(lean(shared.url))
        page.get_by_text("You are watching", exact=False).first.wait_for(timeout=LOAD_S * 1000)
        box = page.locator(f'[id="{slider_id(page, "k [m/s]")}"]').locator("xpath=..").locator("input").last
        wait_for(lambda: box.input_value() == "0.4", WAIT_S, "the teacher's k")
        box.fill("1", force=True)  # viser leaves a disabled slider's box editable (the page's CSS only stops clicks)
        box.press("Enter")
        page.get_by_text("this tab watches", exact=False).first.wait_for(timeout=WAIT_MS)
        wait_for(lambda: box.input_value() == "0.4", WAIT_S, "the teacher's k back in the box")
        assert shared.sessions["shared"].gains.k == pytest.approx(0.4)
        page.get_by_role("tab", name="Record", exact=True).first.click()
        with page.expect_download(timeout=60_000) as info:
            page.get_by_role("button", name="Save replay").click()
        assert info.value.suggested_filename.startswith("vpp-replay_")
        ctx.close()
    finally:
        shared.stop()
