"""The recorder (viewer.replay): a recorded run -> a standalone HTML replay, and "Save replay" in the live app.

A replay is opened in Chromium from ``file://`` and checked by tests/helpers.py's check_replay (as the site's are,
tests/test_site.py): nothing loaded from outside, no console error, it changes while it plays, and the arm is
displaced at the pulse against a replay of the same run without the push.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import LOAD_S, WAIT_S, Opened, check_replay, open_page, open_tab, push_button

from app.live.session import Session
from app.page.replay import replay_filename
from testkit.scripted import wait_for
from viewer.replay import frame_times, replay_html
from vpp.records import Recording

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
    ctx, page, session = open_page(browser, app)
    with ctx:
        wait_for(lambda: session.t > 1.0, WAIT_S, "a second of the run")
        session.set_push(amplitude=40.0)  # Fig. 5's pulse (the default is Fig. 4's 10 N, which displaces the arm ~0.4 mm)
        push_button(page, "+x").click()
        wait_for(lambda: session.last_disturbance_t is not None, WAIT_S, "the push")
        pushed = float(session.last_disturbance_t or 0.0)
        wait_for(lambda: session.t > pushed + 1.0, WAIT_S, "a second after the push")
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
            wait_for(lambda want=want: page.locator("#vpp-clock").text_content() == want, WAIT_S, f"the clock at {want}")
            cursors.append(float(page.locator("#vpp-cursor").get_attribute("x1") or "nan"))
        assert cursors[1] > cursors[0] + 10
        fits = page.evaluate(
            "[...document.querySelectorAll('input')].filter(e => e.value === '1x').map(e => e.scrollWidth <= e.clientWidth)"
        )  # noqa: E501
        assert fits and all(fits), f"the speed box: {fits}"
        page.screenshot(path=str(tmp_path / "replay-overlay.png"))
        assert not o.errors
