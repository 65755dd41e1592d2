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
from test_app_browser import LOAD_S, open_page, push_button, wait_for

from app.page.plots import X_TITLE
from app.serve.server import App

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
BUTTONS = {"Pause": None, "Step": None, "Reset": None, "+x": None, "−z": None, "Run scenario": None,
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
    """390x844 (viser's mobile bottom sheet): each control can be brought inside the viewport, tabs opened as needed."""
    w, h = 390, 844
    ctx, page, session = open_page(browser, app, w, h, phone=True)
    with ctx:
        for name, tab in [*TABBED.items(), *BUTTONS.items()]:
            if tab is not None:
                tab_el = page.get_by_role("tab", name=tab, exact=True).first
                tab_el.scroll_into_view_if_needed()
                tab_el.click()
            if name in BUTTONS:
                el = page.get_by_role("button", name=name, exact=True).first
            else:
                el = page.locator("label").filter(has_text=re.compile(f"^{re.escape(name)}$")).first
            el.scroll_into_view_if_needed(timeout=30_000)
            if not inside(el.bounding_box(), w, h):  # "if needed" may stop with the control a pixel past the sheet's edge
                el.evaluate("e => e.scrollIntoView({block: 'center'})")
            assert inside(el.bounding_box(), w, h), f"{name} cannot be brought on screen at {w}x{h}"
        # the plots are a section of the sheet too: it opens and shows x(t)
        page.get_by_text("Plots", exact=True).first.scroll_into_view_if_needed()
        page.get_by_text("Plots", exact=True).first.click()
        x = plot(page, X_TITLE)
        x.scroll_into_view_if_needed(timeout=30_000)
        assert inside(x.bounding_box(), w, h)


def test_compare_runs_a_second_arm_and_a_push_reaches_both(browser: Any, app: App) -> None:
    """Compare with the stiff impedance, push 40 N: both lanes feel it; VPP yields (|e| tens of mm), the stiff law holds."""
    ctx, page, session = open_page(browser, app)
    with ctx:
        page.locator('label:text-is("Compare")').first.click()
        wait_for(lambda: session.twin is not None, 10.0, "the comparison lane")
        wait_for(lambda: session.t > 0.5, 10.0, "the restarted run")
        plot(page, "(stiff impedance)").wait_for(timeout=10_000)  # the plots have the dashed series of the comparison
        view = next(v for v in app.views.values() if v.session is session)
        rebuilds, frames = view.rebuilds, view.frames
        wait_for(lambda: view.frames > frames + 10, 10.0, "frames after the rebuild")
        assert view.rebuilds == rebuilds  # the comparison was built once, not on every frame
        push_button(page, "+x").click()
        wait_for(lambda: len(session.since_disturbance()) == 2 and session.t > session.last_disturbance_t + 0.5, 10.0, "the push")  # type: ignore[operator]
        vpp_, stiff = session.since_disturbance()
        assert vpp_.peak_force == pytest.approx(40.0, rel=0.02) and stiff.peak_force == pytest.approx(40.0, rel=0.02)
        assert vpp_.max_error > 10 * stiff.max_error
        page.locator("p").filter(has_text="peak |Fc|").filter(has_text="stiff impedance").first.wait_for(timeout=20_000)


def test_a_scenario_runs_from_the_page_with_its_caption(browser: Any, app: App) -> None:
    """Scenario Fig. 5: the run restarts, the 40 N pulse comes at 0.95 s, the caption says what to watch, the run pauses at 3 s."""
    ctx, page, session = open_page(browser, app)
    with ctx:
        page.locator('label:text-is("scenario")').first.click()
        page.get_by_role("option", name="Fig. 5: 40 N pulse (contact reaction)").click()
        page.get_by_role("button", name="Run scenario").click()
        wait_for(lambda: session.scenario is not None and session.scenario.name == "fig5", 10.0, "the scenario")
        page.get_by_text("40 N pulse along x at t = 0.95 s", exact=False).first.wait_for(timeout=10_000)
        wait_for(lambda: not session.playing, 20.0, "the pause at the end of the run")
        assert session.t == pytest.approx(3.0)
        w = session.ring.window(3.0, 3.0, 100_000)
        assert w.mode.any() and np.abs(w.force("pulse")[:, 0]).max() == pytest.approx(40.0, rel=0.01)
        page.get_by_role("button", name="Play", exact=True).first.wait_for(timeout=10_000)
