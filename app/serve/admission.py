"""Where an authorised request goes, and whether a new tab gets a place.

- ``/lessons/<n>/...``: lesson n's page (app.serve.pool: started on first use, at most ``max_lessons`` at once),
  the prefix stripped; its websocket the same way;
- anything else: the app, on a worker (app.serve.supervision.Workers) that answers its probes: a tab to the one
  with the fewest tabs, plain HTTP (the page's files) round-robin; a worker that died and is not yet replaced
  refuses the connection, and the next is tried;
- a websocket (one tab) takes a place: at most ``max_tabs`` over the app and the lessons, at most
  ``tabs_per_client`` from one address (then a "server is full" answer, or "too many tabs from this computer").

What follows the head is relayed by app.serve.relay (frames checked and paced, write buffers bounded).
"""

from __future__ import annotations

import asyncio
import collections
import itertools
import os
import re
from dataclasses import dataclass
from typing import Any

from app.serve.lessons import ROUTE
from app.serve.limits import EXHAUSTED
from app.serve.pool import LessonPool
from app.serve.relay import CONNECT_TIMEOUT_S, Warn, answer, relay
from app.serve.supervision import LessonTarget, Probes, WorkerTarget
from app.serve.web import Request, escape, line, page, with_target
from app.serve.workers import Worker

Connection = tuple[asyncio.StreamReader, asyncio.StreamWriter]
LESSON_PATH = re.compile(r"^" + re.escape(ROUTE) + r"([0-9]{1,4})(/.*)?$")
"""ROUTE + n + the path on lesson n's page."""


@dataclass
class Place:
    """A websocket's place, while it is open."""

    addr: str
    lesson: int | None = None


class Admission:
    """The places of the open tabs (``places``: id of the relaying task -> its place), and the routes."""

    def __init__(
        self,
        workers: list[Worker],
        pool: LessonPool,
        probes: Probes,
        max_tabs: int | None,
        tabs_per_client: int | None,
        refused: collections.Counter[str],
        log_once: Warn,
        tasks: set[asyncio.Task[Any]],
    ) -> None:
        self.workers, self.pool, self.probes = workers, pool, probes
        self.max_tabs, self.tabs_per_client = max_tabs, tabs_per_client
        self.refused, self._log_once, self._tasks = refused, log_once, tasks
        self.places: dict[int, Place] = {}
        self._rr = itertools.count()

    async def route(self, req: Request, head: bytes, addr: str, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        """Serve an authorised request: a lesson page, or the app (a new tab only if it has a place)."""
        lesson = LESSON_PATH.match(req.path)
        if req.path.startswith(ROUTE) and lesson is None:
            return await answer(writer, page("404 Not Found", "No such lesson", "There is no such lesson."))
        if lesson is not None:
            return await self._lesson(int(lesson.group(1)), lesson.group(2), req, head, addr, reader, writer)
        if req.is_websocket or req.path in ("/", "/index.html"):
            refusal = self.no_place(addr)
            if refusal is not None:
                return await answer(writer, refusal)
        return await self._app(req, head, addr, reader, writer)

    def no_place(self, addr: str) -> bytes | None:
        """The answer to a new tab when there is no place for it (None: there is)."""
        if self.max_tabs is not None and len(self.places) >= self.max_tabs:
            self.refused["full"] += 1
            text = f"All {self.max_tabs} places of this demonstrator are taken. Try again in a minute, or ask for another server."
            return page("503 Service Unavailable", "This server is full", text, "Retry-After: 30\r\n")
        if self.tabs_per_client is not None and sum(1 for p in list(self.places.values()) if p.addr == addr) >= self.tabs_per_client:
            self.refused["client"] += 1
            text = f"This computer has {self.tabs_per_client} tabs of this demonstrator open already; close one to open another."
            return page("429 Too Many Requests", "Too many tabs", text, "Retry-After: 30\r\n")
        return None

    def answering(self, w: Worker) -> bool:
        return w.alive and self.probes.answering(WorkerTarget(w.proc.pid))

    async def _app(self, req: Request, head: bytes, addr: str, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        is_tab = req.is_websocket
        tried: set[int] = set()
        task = _current()
        if is_tab:
            self.places[id(task)] = Place(addr)  # counted before any await: tabs connecting together must see each other
        self._tasks.add(task)
        try:
            while True:  # a worker that died and is not yet replaced refuses the connection: try the next
                live = [w for w in self.workers if w.alive and w.proc.pid not in tried]
                alive = [w for w in live if self.answering(w)]
                if not alive:
                    if any(w.alive for w in self.workers) and not tried:
                        text = "The simulation processes do not answer right now. Reload this page in a few seconds."
                        return await answer(writer, page("503 Service Unavailable", "Busy", text, "Retry-After: 5\r\n"))
                    if tried and live:
                        return await answer(writer, line("502 Bad Gateway", "the simulation process gave no answer"))
                    text = "The simulation processes are restarting. Reload this page in a few seconds."
                    return await answer(writer, page("503 Service Unavailable", "Restarting", text, "Retry-After: 5\r\n"))
                worker = min(alive, key=lambda w: w.tabs) if is_tab else alive[next(self._rr) % len(alive)]
                worker.tabs += is_tab
                try:
                    upstream = await self._connect(worker.port, writer)
                    if upstream is None:
                        return None
                    if isinstance(upstream, tuple) and await relay(head, reader, writer, upstream, is_tab, self._log_once):
                        return None
                finally:
                    worker.tabs -= is_tab
                tried.add(worker.proc.pid)
        finally:
            self.places.pop(id(task), None)
            self._tasks.discard(task)

    async def _connect(self, port: int, writer: asyncio.StreamWriter) -> Connection | bool | None:
        """A connection to 127.0.0.1:port; False if refused or timed out (try elsewhere); None if this process is out of
        files (the client was answered)."""
        try:
            return await asyncio.wait_for(asyncio.open_connection("127.0.0.1", port), CONNECT_TIMEOUT_S)
        except OSError as exc:
            if exc.errno in EXHAUSTED:
                self._log_once("exhausted", "out of resources connecting upstream: %s", os.strerror(exc.errno or 0))
                await answer(writer, line("503 Service Unavailable", "the server is out of resources; try again in a minute"))
                return None
            return False
        except asyncio.TimeoutError:
            return False

    async def _lesson(
        self, n: int, rest: str | None, req: Request, head: bytes, addr: str, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        pool = self.pool
        if n not in pool.lessons:
            return await answer(writer, page("404 Not Found", "No such lesson", f"There is no lesson {n}."))
        if rest is None and not req.is_websocket:  # /lessons/3 -> /lessons/3/
            return await answer(writer, page("301 Moved Permanently", "Moved", "", f"Location: {ROUTE}{n}/\r\n"))
        if req.is_websocket:
            refusal = self.no_place(addr)
            if refusal is not None:
                return await answer(writer, refusal)
        query = req.target.partition("?")[2]
        target = (rest or "/") + (f"?{query}" if query else "")
        task = _current()
        if req.is_websocket:
            self.places[id(task)] = Place(addr, n)
        self._tasks.add(task)
        try:
            with pool.use(n):
                if not self.probes.answering(LessonTarget(n)) and n in pool.running():
                    text = f"lesson {n} does not answer right now; reload in a few seconds"
                    return await answer(writer, line("503 Service Unavailable", text))
                if not await pool.claim(n):
                    text = f"{pool.max_lessons} lesson pages are open (the most this server runs at once). Try again when one is closed."
                    return await answer(writer, page("503 Service Unavailable", "Lessons busy", text, "Retry-After: 30\r\n"))
                try:
                    await asyncio.get_running_loop().run_in_executor(None, pool.port, n)
                except (RuntimeError, OSError) as exc:
                    return await answer(writer, _unavailable(n, exc))
                finally:
                    pool.release(n)
                for _ in range(5):  # a page killed a moment ago may still hold its port for a few milliseconds
                    try:
                        port = await asyncio.get_running_loop().run_in_executor(None, pool.port, n)
                    except (RuntimeError, OSError) as exc:
                        return await answer(writer, _unavailable(n, exc))
                    upstream = await self._connect(port, writer)
                    if upstream is None:
                        return None
                    to_lesson = with_target(head, target)
                    if isinstance(upstream, tuple) and await relay(to_lesson, reader, writer, upstream, req.is_websocket, self._log_once):
                        return None
                    await asyncio.sleep(0.2)
        finally:
            self.places.pop(id(task), None)
            self._tasks.discard(task)
        return await answer(writer, page("503 Service Unavailable", "Lesson unavailable", f"Lesson {n} does not answer."))


def _unavailable(n: int, exc: BaseException) -> bytes:
    return page("503 Service Unavailable", "Lesson unavailable", escape(f"Lesson {n}: {exc}"))


def _current() -> asyncio.Task[Any]:
    task = asyncio.current_task()
    assert task is not None
    return task
