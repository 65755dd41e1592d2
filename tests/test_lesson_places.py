"""A lesson tab is a tab: a reader who sends nothing keeps the page, whoever asks for another lesson.

The front runs with a short ``lesson_idle_s`` (the idle time after which a page without a tab is stopped: 10 min
by default, 1 s here, so the test waits seconds, not minutes) and room for one lesson page.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from app.serve.front import Front
from app.serve.supervision import SUPERVISE_S
from testkit.scripted import TabThread, free_port, get
from testkit.scripted import wait_for as wait_until

pytestmark = [pytest.mark.slow]  # the front, a worker and lesson pages

IDLE_S = 1.0


@pytest.fixture(scope="module")
def front() -> Iterator[Front]:
    f = Front("127.0.0.1", free_port(), 1, max_tabs=10, max_lessons=1, lesson_idle_s=IDLE_S).start()
    try:
        yield f
    finally:
        f.stop()


def test_by_default_every_lesson_may_run_at_once() -> None:
    from lessons import catalog

    f = Front("127.0.0.1", 0, 1)  # not started: only its settings
    try:
        assert f.lessons.max_lessons == len(catalog())
    finally:
        f.lessons.stop()


def test_a_quiet_reader_keeps_the_page_past_the_idle_time_and_when_another_lesson_is_asked(front: Front) -> None:
    reader = TabThread(f"ws://127.0.0.1:{front.port}/lessons/2/", source="127.0.0.61").start()
    try:
        reader.wait_for(lambda t: "pulse FE [N]" in t.uuid, 90, "the lesson's widgets")
        pid = front.lessons.running()[2]
        time.sleep(IDLE_S * 3 + SUPERVISE_S * 5)  # several idle times, several rounds of the supervisor's stop_idle
        status, _, body = get(front.port, "/lessons/3/", source="127.0.0.62")  # a classmate asks for another lesson
        assert status == 503 and b"Lessons busy" in body  # the one place this front has is the reader's
        assert front.lessons.running() == {2: pid} and reader.tab.closed is None
    finally:
        reader.stop()
    wait_until(lambda: 2 not in front.lessons.running(), 30, "the page to stop once its last tab has been closed for the idle time")


def test_a_lesson_page_still_starting_answers_a_page_that_reloads_itself(front: Front, monkeypatch: pytest.MonkeyPatch) -> None:
    """Ten lessons asked at once start one after the other; a proxy gives up on a request that waits too long (504).
    A request for the page's file waits LESSON_PAGE_WAIT_S (0 here: every start takes longer), then gets a page that
    says the lesson is starting and reloads itself; the start goes on, and the reload gets the lesson."""
    from app.serve import admission

    wait_until(lambda: not front.lessons.running() and not front.lessons.starting(), 60, "no lesson page running")
    monkeypatch.setattr(admission, "LESSON_PAGE_WAIT_S", 0.0)
    status, headers, body = get(front.port, "/lessons/5/", source="127.0.0.63")
    assert status == 503 and b"Lesson 5 is starting" in body and headers.get("refresh") == str(admission.RELOAD_S), (status, body)
    wait_until(lambda: 5 in front.lessons.ports(), 120, "the start to go on without the request")
    status, _, body = get(front.port, "/lessons/5/", source="127.0.0.63")  # the page's own reload
    assert status == 200 and b"<html" in body.lower()
