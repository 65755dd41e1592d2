"""The app's link to the lessons: what a Lessons menu offers, and how a lesson page runs under the app.

Each lesson (``lessons.catalog()``) is its own viser page. The pages a
server runs are app.serve.pool's (started on demand, at most a few at once,
stopped when idle). Under ``vpp-app`` the front owns the pool and serves
lesson n's page under ``/lessons/n/`` of the app's one port; the workers'
menus only link there (:class:`LessonLinks`). A page is started as
``python -m app.serve.lessons lessons.lNN_name --host H --port P``: the
lesson's own command line (lessons.kit.lesson_main), given a server factory
(:func:`guarded_server`) that puts the server it makes under app.serve.guard
(what a tab may send, and how fast), as the app's.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import viser

HELD_S = 30.0
"""Longest a tab that connected while its lesson page's server was being made waits for the guard [s]."""
ROUTE = "/lessons/"
"""Path under which the front serves lesson pages: ROUTE + "3/" is lesson 3."""


class LessonCatalog:
    """The lessons a menu offers (``lessons``: number -> lessons.catalog() entry) and what it calls them."""

    def __init__(self) -> None:
        from lessons import catalog

        self.lessons: dict[int, dict[str, Any]] = {int(str(c["number"])): dict(c) for c in catalog()}

    def title(self, n: int) -> str:
        return f"Lesson {n}: {self.lessons[n]['title']}"

    def known(self, n: int) -> None:
        """ValueError unless there is a lesson n."""
        if n not in self.lessons:
            raise ValueError(f"no lesson {n}; there are lessons {min(self.lessons)}-{max(self.lessons)}")

    def open(self, n: int) -> str:
        raise NotImplementedError

    def stop(self) -> None:
        """Stop whatever this menu started (nothing by default)."""


class LessonLinks(LessonCatalog):
    """The Lessons menu of a worker behind the front: links to ROUTE + "n/" of the app's own port, starts nothing.

    The front starts the page when the link is first followed.
    """

    def __init__(self, route: str = ROUTE) -> None:
        super().__init__()
        self.route = route

    def open(self, n: int) -> str:
        self.known(n)
        return f"{self.route}{n}/"


def guarded_server(host: str, port: int) -> viser.ViserServer:
    """A lesson page's viser server (a lessons.kit.ServerFactory), under app.serve.guard from its first tab on.

    viser serves from inside its constructor, before the guard can know the server: a tab that connects meanwhile
    (a class opening the page as it starts) is held, its messages unread, until the server is guarded."""
    import asyncio
    import threading

    from app.serve import guard, viser_hooks
    from lessons.kit import plain_server

    guarded = threading.Event()

    async def held(
        websocket: viser_hooks.Connection, handle: Callable[[viser_hooks.Message], None], cls: type[viser_hooks.Message]
    ) -> None:
        if not await asyncio.get_running_loop().run_in_executor(None, guarded.wait, HELD_S):
            await websocket.close(1013, "the page is starting; try again")
            return
        await viser_hooks.message_consumer()(websocket, handle, cls)

    before = viser_hooks.message_consumer()
    viser_hooks.replace_message_consumer(held)
    try:
        server = plain_server(host, port)
        guard.guard(server)  # the guard's read loop, for every connection from now on (and the held ones)
    except BaseException:
        viser_hooks.replace_message_consumer(before)  # no server: the held ones (if any) go on as before
        raise
    finally:
        guarded.set()
    return server


def run_guarded(argv: list[str]) -> int:
    """``python -m app.serve.lessons MODULE ARGS...``: lesson MODULE's command line, its page on a guarded server."""
    import importlib

    from app.serve import viser_hooks
    from app.serve.processes import watch_lifeline
    from lessons.kit import lesson_main

    watch_lifeline()  # the page ends with the front that started it
    viser_hooks.loop_safe_message_events()  # as the app: messages pushed from a lesson's own threads
    try:
        return lesson_main(importlib.import_module(argv[0]), argv[1:], server_factory=guarded_server)
    except SystemExit as exc:  # argparse's --help and usage errors
        return int(exc.code or 0) if not isinstance(exc.code, str) else 1


if __name__ == "__main__":
    raise SystemExit(run_guarded(sys.argv[1:]))
