"""The suite's fixtures (fixtures only): a real headless Chromium (Debian's) driven by Playwright, and one worker
of the live app. The helpers tests share (scripted tabs, free ports, polling, HTTP GET) are in app/scripted.py.

Browser tests need /usr/bin/chromium (``apt-get install chromium``; .ci/run
installs it). Without it they are skipped on a developer machine, and fail
under CI (CI=true), so a green CI always ran them.

Two lanes (pytest-xdist, ``-n 2 --dist loadgroup`` in pyproject): the tests marked ``live`` (a browser, a server, a
measured real time) run one after another in one worker at normal priority; every other test (computations: the
lessons' checks, bisections, sweeps, the CLI) runs in the other worker under Linux's SCHED_IDLE policy, so it takes
the processor time the live lane leaves idle and yields at once when a live test's process wakes. It is not free:
measured on the 2-core VM, the page tests (tests/test_app_page.py) took 60 s alone and 70 s beside a SCHED_IDLE
busy loop (four runs each; a busy neighbour core still costs the browser's threads). The real-time checks keep their
margins. ``-n 0`` runs everything in one process, at normal priority.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Iterator
from typing import Any

import hypothesis
import pytest

from app.scripted import CHROMIUM, CHROMIUM_ARGS, LEAN_ARGS, free_port

# No per-example deadline: speed is for the benchmarks, and the compute lane runs at idle priority.
hypothesis.settings.register_profile("suite", deadline=None)
hypothesis.settings.load_profile("suite")

SERVING = {"browser", "app"}


def serves(item: pytest.Item) -> bool:
    """Asks for a browser or the app."""
    return bool(SERVING & set(getattr(item, "fixturenames", ())))


def is_live(item: pytest.Item) -> bool:
    """Marked ``live``, or :func:`serves`."""
    return item.get_closest_marker("live") is not None or serves(item)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The quick tier (``-m "not slow"``) holds no browser and no server: a test that asks for ``browser`` or ``app``
    without the ``slow`` marker is a collection error, not a slow quick tier.

    Every test gets its lane as an xdist group, ``live`` or ``compute``: one worker takes each."""
    unmarked = [i.nodeid for i in items if serves(i) and i.get_closest_marker("slow") is None]
    if unmarked:
        raise pytest.UsageError("mark these @pytest.mark.slow (they start a browser or the app): " + ", ".join(unmarked))
    for item in items:
        item.add_marker(pytest.mark.xdist_group("live" if is_live(item) else "compute"))


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    """With two workers or more, the worker of the compute lane runs at SCHED_IDLE from its first test on (set before
    the test's fixtures; what it starts, threads and subprocesses, inherits it). A worker never leaves SCHED_IDLE
    (Linux lets only a privileged process do that), so with one worker nothing is lowered."""
    if int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")) < 2 or is_live(item) or not sys.platform.startswith("linux"):
        return
    if os.sched_getscheduler(0) != os.SCHED_IDLE:
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        except OSError as e:  # a sandbox that forbids it: the lane runs at normal priority, slower live tests
            warnings.warn(f"the compute lane stays at normal priority: {e}", stacklevel=1)


@pytest.fixture(scope="session")
def browser() -> Iterator[object]:
    """A Playwright Chromium browser (Debian's /usr/bin/chromium, headless)."""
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
