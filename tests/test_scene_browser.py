"""The scene as a class sees it, in headless Chromium: its one label inside the canvas at a laptop's, a projector's and
a phone's size (its box read off screenshots), and the drag gizmo pulling the arm from a paused run."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import pytest
from helpers import WAIT_S, open_page, pause, shot, view_of

from app.page.panel import PANEL_TITLE
from app.page.view import View
from app.serve.server import App
from testkit.scripted import wait_for
from viewer.label_layout import Camera, lay_out, project, text_box

pytestmark = pytest.mark.slow

SIZES = [(1366, 768, False, ""), (1920, 1080, False, "projector=1"), (390, 844, True, "")]
"""(width, height, phone, the address's options) of the three screens of the issue."""
INK = 40
"""A pixel belongs to the label when hiding it changes the pixel's R+G+B by more than this."""


def canvas(page: Any) -> dict[str, float]:
    box = page.locator("canvas").first.bounding_box()
    assert box is not None
    return box


def label_box(page: Any, view: View) -> tuple[int, int, int, int]:
    """The label's box on the canvas (left, top, right, bottom) [px]: the pixels that change when it is hidden, and
    come back when it is shown again (the same three times: nothing else moved meanwhile)."""
    label, clip = view.scene.funnel_label, canvas(page)

    def settled() -> np.ndarray:  # software WebGL takes a frame or two to draw a change
        def still() -> list[np.ndarray]:
            a, b = shot(page, clip), shot(page, clip)
            return [a] if np.array_equal(a, b) else []

        return wait_for(still, WAIT_S, "a still canvas")[0]

    for _ in range(5):
        label.visible = True
        shown = settled()
        label.visible = False
        hidden = settled()
        label.visible = True
        again = settled()
        if np.abs(shown - again).sum(axis=2).max() <= INK:
            ys, xs = np.nonzero(np.abs(shown - hidden).sum(axis=2) > INK)
            assert len(xs), "the label draws nothing"
            return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())
    raise AssertionError("the canvas kept changing while the label was toggled")


@pytest.mark.parametrize(("width", "height", "phone", "query"), SIZES)
def test_the_scenes_one_label_lies_inside_the_canvas(browser: Any, app: App, width: int, height: int, phone: bool, query: str) -> None:
    """With both laws and both pulse lines the label is at its longest (five lines); its box, read off the screen, is
    inside the canvas with a margin, and inside the box its layout estimated (so the estimate is on the large side)."""
    ctx, page, session = open_page(browser, app, width, height, phone=phone, query=query)
    with ctx:
        view = view_of(app, session)
        if query:
            wait_for(lambda: view.scene.label_scale > 1.0, WAIT_S, "the projector option")
        session.set_compare("impedance")
        wait_for(lambda: view.scene.twin is not None, WAIT_S, "the comparison arm")
        # a pulse of 1 s: its arrows and lines are drawn for 2.5 s of the run (held 1.5 s), whatever frames a busy page gets
        session.push((0.0, 1.0, 0.0), amplitude=40.0, width=1.0)
        wait_for(lambda: view.scene.funnel_label.text.count("\n") == 4, WAIT_S, "five lines")
        session.set_playing(False)  # at once (a click may come later; a frame already under way may still be drawn)

        def measured() -> list[Any]:
            """(camera, canvas, text, label box) once the tab's camera reports the canvas's shape (after the projector's
            resize) and the label was laid out for it, all unchanged while its box was read."""
            c, laid, b, text = view.scene.camera, view.scene._laid, canvas(page), view.scene.funnel_label.text
            if c is None or laid is None or laid[0] != c or c.width / b["width"] != pytest.approx(c.height / b["height"], rel=0.01):
                return []
            got = label_box(page, view)
            same = view.scene._laid == laid and canvas(page) == b and view.scene.funnel_label.text == text
            return [(c, b, text, got)] if same else []

        ((cam, box, text, (left, top, right, bottom)),) = wait_for(measured, WAIT_S, "the label laid out for the canvas's shape")
        assert len(re.findall(r"pulse( peak)? \d+\.\d N", text)) == 2, text  # both arms' force lines: five lines
        assert view.scene.phone == phone  # the view took the tab for a phone's (its sheet) or not
        r = cam.width / box["width"]  # device pixels per CSS pixel (0.5 on the tests' lean page)
        assert left >= 2 and top >= 2 and right <= box["width"] - 3 and bottom <= box["height"] - 3, (left, top, right, bottom)
        if phone:  # above the control sheet that covers the canvas's lower part
            sheet = page.get_by_text(PANEL_TITLE).first.bounding_box()
            assert sheet is not None and bottom < sheet["y"] - box["y"], (bottom, sheet)
        layout = lay_out(
            cam, np.asarray(session.shown_row().pd), view.scene._box[0] * view.scene._box[1], text, view.scene.label_scale, view.scene.phone
        )
        assert layout is not None
        u, v = (c / r for c in layout.corner)
        w, h = (c / r for c in text_box(text, layout.em))
        assert u - 2 <= left and right <= u + w + 2 and v - 2 <= top and bottom <= v + h + 2, ((u, v, w, h), (left, top, right, bottom))
        if not phone:  # a phone's narrow canvas may make it smaller (it fits across)
            assert layout.em / r >= 12.0  # the text is at least viser's own 12 px


def test_a_drag_of_the_gizmo_on_a_paused_run_plays_it_and_pulls(browser: Any, app: App) -> None:
    """A new user's drag: press on the gizmo's x arrow where it is drawn at the hand and move along it. The paused run
    plays, the spring's force is recorded, and the readout names the drag."""
    ctx, page, session = open_page(browser, app, 1366, 768)
    with ctx:
        view = view_of(app, session)
        pause(page, session)
        wait_for(lambda: view.scene.camera is not None, WAIT_S, "the tab's camera")
        cam: Camera = view.scene.camera
        box = canvas(page)
        p = np.asarray(session.shown_row().p)
        r = cam.width / box["width"]  # device pixels per CSS pixel
        here, ahead = project(cam, np.stack([p, p + np.array([0.05, 0.0, 0.0])]))[0] / r
        along = (ahead - here) / math.hypot(*(ahead - here))
        grip = here + 0.75 * 110.0 * along  # three quarters along the 110 px arrow (viewer.scene.GIZMO_PX)
        page.mouse.move(box["x"] + grip[0], box["y"] + grip[1])
        page.mouse.down()
        for k in range(1, 9):
            page.mouse.move(box["x"] + grip[0] + 10 * k * along[0], box["y"] + grip[1] + 10 * k * along[1])
        wait_for(lambda: session.playing and session.last_disturbance_kind == "drag", WAIT_S, "the drag to play the run")
        wait_for(lambda: abs(session.shown_row().fc_by_kind.get("drag", [0.0])[0]) > 1.0, WAIT_S, "the spring to pull along x")
        page.mouse.up()
        wait_for(lambda: "drag" not in session.shown_row().fc_by_kind, WAIT_S, "letting go")
        (since,) = session.since_disturbance()
        assert since.peak_force > 1.0
        wait_for(lambda: "(a drag of the gizmo)" in view.readouts.response.content, WAIT_S, "the readout")
