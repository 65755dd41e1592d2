"""The recorder (viewer.replay): a recorded run -> a standalone HTML replay, and "Save replay" in the live app.

A replay is opened in Chromium from ``file://`` with every request outside its folder blocked and counted:
it must load nothing from outside, log no console error, change while it plays, and show the arm displaced at
the pulse. Displaced is a comparison of pixels at the same instant against a replay of the same run without
the push: identical before the push (a few pixels of antialiasing), far apart at it. The helpers here are
shared with tests/test_site.py.
"""

from __future__ import annotations

import io
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.live.session import Session
from app.page.replay import replay_filename
from testkit.scripted import wait_for
from viewer.replay import frame_times, replay_html
from vpp.records import Recording

LOAD_S = 60.0
SCENE = {"x": 0, "y": 0, "width": 800, "height": 540}
"""The part of an 800x600 viewport above viser's playback bar."""
SAME_MAX = 0.003
"""Largest fraction of changed 2x2 blocks between two renders of the same state (antialiasing, a label's edge)."""
MOVED_MIN = 0.005
"""Smallest fraction of changed 2x2 blocks that counts as a visible change (about 500 blocks of 108 000)."""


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


def shot(page: Any) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.screenshot(clip=SCENE))).convert("RGB")).astype(np.int16)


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
    """Wait until the player shows its time box and has played a little."""
    page = opened.page
    page.wait_for_selector("canvas", timeout=LOAD_S * 1000)
    page.locator("input").first.wait_for(timeout=LOAD_S * 1000)
    wait_for(lambda: player_time(page) > 0.0, LOAD_S, "the replay to play")
    page.add_style_tag(content="#vpp-overlay { display: none; }")  # the scene alone is compared (its x(t) differs by run)
    time.sleep(1.0)  # the scene fades in


def seek(page: Any, t: float) -> np.ndarray:
    """Pause the player at ``t`` (its time box) and return the rendered scene."""
    box = page.locator("input").first
    if not page.evaluate("window.__vppPaused === true"):  # a playing player re-renders its time box every frame
        page.locator("canvas").last.click(position={"x": 5, "y": 5})  # focus off the inputs: the space bar pauses
        page.keyboard.press("Space")
        page.evaluate("window.__vppPaused = true")
    box.fill(f"{t:.2f}")
    wait_for(lambda: abs(player_time(page) - t) < 0.06, 10.0, f"the player at t = {t}")
    return settled(page)


def settled(page: Any, timeout: float = 8.0) -> np.ndarray:
    """The scene once two renders 0.3 s apart agree (software WebGL takes a moment to draw a new state)."""
    last = shot(page)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        time.sleep(0.3)
        now = shot(page)
        if changed(last, now) < 1e-4:
            return now
        last = now
    return last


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
                time.sleep(1.0)
                out["playing"] = changed(a, shot(o.page))
            frames[name] = (seek(o.page, before), seek(o.page, pulse))
            assert not o.outside, f"{p.name} requested outside its folder: {o.outside[:5]}"
            assert not o.errors, f"{p.name} logged console errors: {o.errors[:5]}"
    out["before"] = changed(frames["replay"][0], frames["reference"][0])
    out["pulse"] = changed(frames["replay"][1], frames["reference"][1])
    print(f"{path.name} against {reference.name}: fraction of the scene's 2x2 blocks changed {out}")
    assert out["playing"] > MOVED_MIN, f"{path.name}: the scene did not change in 1 s of playing ({out})"
    assert out["before"] < SAME_MAX, f"{path.name}: before the push it differs from the run without it ({out})"
    assert out["pulse"] > MOVED_MIN and out["pulse"] > 5 * out["before"], f"{path.name}: the arm is not displaced at the pulse ({out})"
    return out


# ---------------------------------------------------------------------- the recorder, headless


@pytest.fixture(scope="module")
def pulse_run() -> Any:
    from vpp.experiments import pulse_experiment

    return pulse_experiment(40.0, duration=1.5)[1]


def test_a_run_keeps_its_force_split_by_source(pulse_run: Any) -> None:
    """The pulse run's Fc is all of kind "pulse" (its one disturbance), by name: no other kind, no column index."""
    np.testing.assert_array_equal(pulse_run.force("pulse"), pulse_run.fc)
    assert set(pulse_run.fc_by_kind) == {"pulse"} and not pulse_run.force("obstacle").any()
    assert np.linalg.norm(pulse_run.force("pulse"), axis=1).max() > 39.0  # the 40 N pulse is there
    with pytest.raises(ValueError, match="kind"):
        pulse_run.force("wind")


def test_frames_are_thirty_per_simulated_second(pulse_run: Any) -> None:
    t = pulse_run.t
    ts = frame_times(pulse_run)
    assert ts[0] == t[0] and abs(ts[-1] - t[-1]) < 1e-9
    steps = np.diff(ts)
    assert np.allclose(steps[:-1], 1.0 / 30.0) and 0.0 < steps[-1] <= 1.0 / 30.0 + 1e-12  # the last instant shown too
    assert ts.size == int(np.floor((t[-1] - t[0]) * 30.0 + 1e-9)) + 1 + (steps[-1] < 1.0 / 30.0 - 1e-9)


def test_a_recording_refuses_what_it_cannot_show(pulse_run: Any) -> None:
    with pytest.raises(ValueError, match="at least one"):
        Recording("paper", pulse_run.take(slice(0, 0)), "VPP", 1e-3)
    with pytest.raises(ValueError, match="together"):
        Recording("paper", pulse_run, "VPP", 1e-3, twin=pulse_run)
    with pytest.raises(ValueError, match="rho_inf"):
        Recording("paper", pulse_run, "VPP", 0.0)


def test_a_replay_is_one_html_file_with_the_recording_inlined(pulse_run: Any) -> None:
    html = replay_html(Recording("paper", pulse_run, "VPP (proposed)", 1e-3, title="a <test>"))
    assert html.startswith("<!doctype html>") and "window.__VISER_EMBED_DATA__" in html
    assert "<title>a &lt;test></title>" in html
    assert len(html.encode()) < 3e6


def test_the_session_hands_out_copies_of_both_lanes() -> None:
    s = Session()
    s.set_compare("impedance")
    for _ in range(5):
        s.advance(0.1)
    rec = s.recording()
    assert rec.robot == "paper" and rec.label == "VPP (proposed)" and rec.twin_label == "stiff impedance"
    assert rec.twin is not None and len(rec.twin) > 10 and rec.twin_stopped_at is None
    assert rec.title == "vpp replay: VPP (proposed) vs stiff impedance on the paper arm" and "Kv 30 N s/m" in rec.gains
    rec.run.q[:] = np.nan
    assert np.isfinite(s.recording().run.q).all()  # a copy
    name = replay_filename(rec, "2024-05-01_14-03-22")
    assert name == "vpp-replay_VPP-proposed_vs_stiff-impedance_paper_2024-05-01_14-03-22.html"


# ---------------------------------------------------------------------- "Save replay" from a live tab


@pytest.mark.slow
def test_save_replay_downloads_a_replay_of_the_tab_that_plays_offline(browser: Any, app: Any, tmp_path: Path) -> None:
    from test_app_browser import open_page, open_tab, push_button

    ctx, page, session = open_page(browser, app)
    with ctx:
        wait_for(lambda: session.t > 1.0, 20.0, "a second of the run")
        session.set_push(amplitude=40.0)  # Fig. 5's pulse (the default is Fig. 4's 10 N, which displaces the arm ~0.4 mm)
        push_button(page, "+x").click()
        wait_for(lambda: session.last_disturbance_t is not None, 10.0, "the push")
        pushed = float(session.last_disturbance_t or 0.0)
        wait_for(lambda: session.t > pushed + 1.0, 20.0, "a second after the push")
        session.set_playing(False)
        open_tab(page, "Record")
        with page.expect_download(timeout=60_000) as info:
            page.get_by_role("button", name="Save replay").click()
        download = info.value
        assert download.suggested_filename.startswith("vpp-replay_VPP-proposed_paper_")
        path = tmp_path / "live" / download.suggested_filename
        path.parent.mkdir()
        download.save_as(path)
        recorded = session.recording()
    assert path.stat().st_size < 3e6
    # the same run without the push: a fresh session stepped to the same instant (the simulation is deterministic)
    ref = Session()
    end = float(recorded.run.t[-1])
    while ref.t < end - 1e-9:
        ref.advance(min(0.1, end - ref.t))
    ref_path = tmp_path / "reference.html"
    ref_path.write_text(replay_html(ref.recording()), encoding="utf-8")
    t0 = float(recorded.run.t[0])
    check_replay(browser, path, ref_path, before=pushed - t0 - 0.3, pulse=pushed - t0 + 0.12, folder=tmp_path)


# ---------------------------------------------------------------------- beside the scene (issue 25)
def test_a_replay_carries_its_title_gains_and_x_plot(pulse_run: Any) -> None:
    """The overlay: the run's title and gains, a clock, x_x, x_y, x_z of the whole run against ±1, in the one file."""
    rec = Recording("paper", pulse_run, "VPP (proposed)", 1e-3, title="vpp replay: VPP (proposed) on the paper arm", gains="k 0.4 m/s")
    html = replay_html(rec)
    assert html.count('id="vpp-overlay"') == 1 and "vpp replay: VPP (proposed) on the paper arm</h1>" in html and "k 0.4 m/s" in html
    assert html.count("<polyline") == 3 and 'id="vpp-clock"' in html and "MutationObserver" in html
    assert "http://" not in html.split('id="vpp-overlay"')[1].replace("http://www.w3.org/2000/svg", "")  # nothing from outside


@pytest.mark.slow
def test_the_replays_clock_and_cursor_follow_its_timeline_which_ends_with_the_run(browser: Any, pulse_run: Any, tmp_path: Path) -> None:
    """In Chromium: the timeline spans the run (no hold after it), the clock reads the run's time where the player is
    (paused and moved by its time box), the cursor moves with it, and the speed box shows "1x" whole."""
    rec = Recording("paper", pulse_run, "VPP (proposed)", 1e-3, title="vpp replay: VPP (proposed) on the paper arm", gains="k 0.4 m/s")
    path = tmp_path / "replay.html"
    path.write_text(replay_html(rec), encoding="utf-8")
    span = float(frame_times(pulse_run)[-1] - pulse_run.t[0])
    with Opened(browser, path) as o:
        page = o.page
        page.locator("#vpp-overlay").wait_for(timeout=LOAD_S * 1000)
        end = "document.querySelector('[role=slider]')?.getAttribute('aria-valuemax')"
        wait_for(lambda: page.evaluate(end) is not None, LOAD_S, "the timeline")
        assert float(page.evaluate(end)) == pytest.approx(span, abs=0.02)
        page.locator("input").first.wait_for(timeout=LOAD_S * 1000)
        page.locator("canvas").last.click(position={"x": 5, "y": 5})
        page.keyboard.press("Space")  # pause
        cursors = []
        for t in (0.3, 1.2):
            page.locator("input").first.fill(f"{t:.2f}")
            want = f"t = {float(pulse_run.t[0]) + t:.2f} s"
            wait_for(lambda want=want: page.locator("#vpp-clock").text_content() == want, 10.0, f"the clock at {want}")
            cursors.append(float(page.locator("#vpp-cursor").get_attribute("x1") or "nan"))
        assert cursors[1] > cursors[0] + 10
        fits = page.evaluate(
            "[...document.querySelectorAll('input')].filter(e => e.value === '1x').map(e => e.scrollWidth <= e.clientWidth)"
        )  # noqa: E501
        assert fits and all(fits), f"the speed box: {fits}"
        page.screenshot(path=str(tmp_path / "replay-overlay.png"))
        assert not o.errors
