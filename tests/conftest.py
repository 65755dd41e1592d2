"""The suite's fixtures (fixtures only): a real headless Chromium (Debian's) driven by Playwright, and one worker
of the live app. The client the tests share (scripted tabs, free ports, polling, HTTP GET) is testkit/scripted.py;
the helpers of several test files are in tests/helpers.py.

Browser tests need /usr/bin/chromium (``apt-get install chromium``; .ci/run
installs it). Without it they are skipped on a developer machine, and fail
under CI (CI=true), so a green CI always ran them.

No test measures a speed (those are benchmarks/' figures): a test waits on an event or polls a condition with a
generous timeout, so the suite passes on a loaded machine, in one process or spread over workers (``-n auto``).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import hypothesis
import pytest

from testkit.scripted import CHROMIUM, CHROMIUM_ARGS, LEAN_ARGS, free_port

# No per-example deadline: speed is for the benchmarks.
hypothesis.settings.register_profile("suite", deadline=None)
hypothesis.settings.load_profile("suite")

SERVING = {"browser", "app"}


def serves(item: pytest.Item) -> bool:
    """Asks for a browser or the app."""
    return bool(SERVING & set(getattr(item, "fixturenames", ())))


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The quick tier (``-m "not slow"``) holds no browser and no server: a test that asks for ``browser`` or ``app``
    without the ``slow`` marker is a collection error, not a slow quick tier."""
    unmarked = [i.nodeid for i in items if serves(i) and i.get_closest_marker("slow") is None]
    if unmarked:
        raise pytest.UsageError("mark these @pytest.mark.slow (they start a browser or the app): " + ", ".join(unmarked))


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    """A Playwright Chromium browser (Debian's /usr/bin/chromium, headless), one per test module.

    Not one per session: Playwright's sync API keeps its event loop running on the main thread while it is open, and
    ``asyncio.run`` refuses to start beside a running loop, so every later test of that xdist worker that runs a
    coroutine (tests/test_admission.py, tests/test_edits.py) would fail after the first browser test it happened to
    follow."""
    if not os.path.exists(CHROMIUM):
        if os.environ.get("CI"):
            pytest.fail(f"{CHROMIUM} is missing: .ci/run must install Debian's chromium")
        pytest.skip(f"{CHROMIUM} not installed (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as pw:  # Playwright gives the browser a fresh temporary profile
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS + LEAN_ARGS)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="module")
def app() -> Iterator[Any]:
    """One worker of the live app (app.serve.server.App) on a free loopback port, stopped after the module."""
    from app.serve.server import App

    a = App(port=free_port()).start()
    try:
        yield a
    finally:
        a.stop()
