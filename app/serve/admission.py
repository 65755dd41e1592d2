"""Where an authorised request goes, and whether a new tab gets a place.

- ``/lessons/<n>/...``: lesson n's page (app.serve.pool: started on first use, at most ``max_lessons`` at once),
  the prefix stripped; its websocket the same way;
- anything else: the app, on a worker (app.serve.supervision.Workers) that answers its probes: a tab to the one
  with the fewest tabs, plain HTTP (the page's files) round-robin; a worker that died and is not yet replaced
  refuses the connection, and the next is tried;
- ``/lessons/glossary/`` and ``/docs/model/``: read-only pages (app.serve.docs);
- a websocket (one tab) takes a place: at most ``max_tabs`` over the app and the lessons, at most
  ``tabs_per_client`` from one address (then a "server is full" answer, or "too many tabs from this computer");
- new websockets (reloads) of one address are paced: HANDSHAKE_BURST at once (a class behind one address), then
  HANDSHAKE_RATE a second; past it a 429 answer at once (the page retries), not a hang;
- a lesson page that is not running is started for one address at most LESSON_START_BURST times, then once per
  1/LESSON_START_RATE s (a 429 answer past it; a running page is served to anybody);
- a tab's handshake a worker does not answer within REDISPATCH_S goes to another worker that answers its probes
  (HAProxy's ``option redispatch``), and the silent worker gets no new tab until a probe is answered; but while
  no worker has answered anything yet (start-up, perhaps on a saturated machine) a request waits for one, up to
  START_WAIT_S, rather than being refused (the page shows its "connecting" state meanwhile), FIRST_BYTE_S on each
  worker while another is left to ask (so one stopped at start-up does not hold it until it is killed); when every worker
  has missed its last probe, up to BUSY_WAIT_S for one to answer again; and the last worker a request may go to
  has LAST_WAIT_S to answer.

What follows the head is relayed by app.serve.relay (frames checked and paced, write buffers bounded).
"""

from __future__ import annotations

import asyncio
import collections
import functools
import itertools
import os
import re
from dataclasses import dataclass

from app.serve import docs
from app.serve.lessons import ROUTE
from app.serve.limits import EXHAUSTED, Bucket
from app.serve.pool import LessonPool
from app.serve.relay import CONNECT_TIMEOUT_S, FIRST_BYTE_S, Warn, answer, relay
from app.serve.supervision import LessonTarget, Probes, WorkerTarget
from app.serve.web import Request, escape, line, page, with_target
from app.serve.workers import Worker

Connection = tuple[asyncio.StreamReader, asyncio.StreamWriter]
LESSON_PATH = re.compile(r"^" + re.escape(ROUTE) + r"([0-9]{1,4})(/.*)?$")
"""ROUTE + n + the path on lesson n's page."""
HANDSHAKE_RATE, HANDSHAKE_BURST = 2.0, 30.0
"""New websockets (tabs, reloads) one address may open per second, sustained and at once."""
LESSON_START_RATE, LESSON_START_BURST = 0.1, 3.0
"""Lesson pages one address may have started per second (one per 10 s), sustained and at once."""
REDISPATCH_S = 1.0
"""Time a worker has to answer a request (a tab's handshake) before it goes to another answering worker [s]."""
START_WAIT_S = 60.0
"""While no worker has answered anything yet (the front has just started, maybe on a saturated machine), how long a
request waits for one [s]: the tab stays in its "connecting" state meanwhile, it is not refused."""
LAST_WAIT_S = 30.0
"""How long a request waits for the last worker it may go to (every other one was asked, or does not answer) [s]:
slow is not dead (a saturated machine), and one silent for ``silent_restart_s`` is killed and replaced by then."""
BUSY_WAIT_S = 10.0
"""When every live worker has missed its last probe (a saturated machine), how long a new request waits for one to
answer again before the "do not answer right now" page [s] (probes are sent every second)."""
KEPT = 4096
"""Addresses whose pacing is remembered (past it, those with a full bucket are forgotten)."""
LESSON_PAGE_WAIT_S = 20.0
"""How long a request for a lesson's page (not its tab) waits for the page to start before a "starting" page that
reloads itself answers it [s]: ten lessons asked at once start one after the other on a busy machine, and a proxy
gives up on a silent answer (deploy/haproxy.cfg's ``timeout server``, 60 s: 504); the start goes on meanwhile."""
RELOAD_S = 3
"""The "starting" page reloads itself after this long [s] (``Refresh`` and ``Retry-After``)."""


class Paces:
    """A token bucket per address (bounded: the full ones are forgotten first); ``rate`` None: no pacing."""

    def __init__(self, rate: float | None, burst: float) -> None:
        self.rate, self.burst = rate, burst
        self.buckets: dict[str, Bucket] = {}

    def allow(self, addr: str) -> bool:
        if self.rate is None:
            return True
        bucket = self.buckets.get(addr)
        if bucket is None:
            if len(self.buckets) >= KEPT:
                for a in [a for a, b in self.buckets.items() if b.tokens >= b.burst - 1.0] or list(self.buckets)[: KEPT // 2]:
                    del self.buckets[a]
            bucket = self.buckets[addr] = Bucket(self.rate, self.burst)
        return bucket.allow()


@dataclass(frozen=True)
class PerClient:
    """What one address may do at the front (None: no limit), each set by an option of vpp-app (docs/proxy.md):
    ``tabs`` open at once, new tabs ``handshake_rate`` a second after ``handshake_burst`` at once, lesson pages
    started ``lesson_start_rate`` a second after ``lesson_start_burst``."""

    tabs: int | None = 4
    handshake_rate: float | None = HANDSHAKE_RATE
    handshake_burst: float = HANDSHAKE_BURST
    lesson_start_rate: float | None = LESSON_START_RATE
    lesson_start_burst: float = LESSON_START_BURST

    def __post_init__(self) -> None:
        if self.tabs is not None and self.tabs < 1:
            raise ValueError(f"tabs per client: at least 1 (None: no limit), got {self.tabs}")
        for name in ("handshake", "lesson_start"):
            rate, burst = getattr(self, f"{name}_rate"), getattr(self, f"{name}_burst")
            if rate is not None and not (0.0 < rate < float("inf") and 1.0 <= burst < float("inf")):
                raise ValueError(f"{name} pace: a rate > 0 and a burst >= 1 (rate None: no limit), got {rate!r}, {burst!r}")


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
        per_client: PerClient,
        refused: collections.Counter[str],
        log_once: Warn,
        tasks: set[asyncio.Task[object]],
    ) -> None:
        self.workers, self.pool, self.probes = workers, pool, probes
        self.max_tabs, self.per_client, self.tabs_per_client = max_tabs, per_client, per_client.tabs
        self.refused, self._log_once, self._tasks = refused, log_once, tasks
        self.places: dict[int, Place] = {}
        self._rr = itertools.count()
        self.handshakes = Paces(per_client.handshake_rate, per_client.handshake_burst)
        self.lesson_starts = Paces(per_client.lesson_start_rate, per_client.lesson_start_burst)
        self.redispatched = 0  # requests sent on to another worker after REDISPATCH_S (a figure for tests)

    async def route(self, req: Request, head: bytes, addr: str, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        """Serve an authorised request: a lesson page, a document, or the app (a new tab only if it has a place)."""
        doc = None if req.is_websocket else docs.wants(req.path)
        if doc is not None:
            if doc != req.path:
                return await answer(writer, page("301 Moved Permanently", "Moved", "", f"Location: {doc}\r\n"))
            return await answer(writer, await asyncio.get_running_loop().run_in_executor(None, docs.answer_for, doc))
        if req.is_websocket and not self.handshakes.allow(addr):
            self.refused["handshakes"] += 1
            self._log_once("handshakes", "%s: new tabs too fast; answered 429", addr)
            text = f"This computer opens tabs faster than {self.handshakes.rate:g} a second; this one retries in a moment."
            return await answer(writer, page("429 Too Many Requests", "Too many new tabs", text, "Retry-After: 1\r\n"))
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

    def warm(self) -> bool:
        """True once a live worker has answered a probe or a request (before: the workers are starting)."""
        return any(self.probes.ever_answered(WorkerTarget(w.proc.pid)) for w in self.workers if w.alive)

    async def _app(self, req: Request, head: bytes, addr: str, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        is_tab = req.is_websocket
        tried: set[int] = set()
        task = _current()
        loop = asyncio.get_running_loop()
        deadline, busy_until = loop.time() + START_WAIT_S, loop.time() + BUSY_WAIT_S
        if is_tab:
            self.places[id(task)] = Place(addr)  # counted before any await: tabs connecting together must see each other
        self._tasks.add(task)
        try:
            while True:  # a worker that died and is not yet replaced refuses the connection: try the next
                cold = not self.warm()  # no worker has answered yet: wait for one, as long as START_WAIT_S
                live = [w for w in self.workers if w.alive and w.proc.pid not in tried]
                alive = [w for w in live if cold or self.answering(w)]
                if not alive:
                    if cold and loop.time() < deadline and any(w.alive for w in self.workers):
                        tried.clear()  # each refused at once (not listening yet?): ask them all again in a moment
                        await asyncio.sleep(0.25)
                        continue
                    if not tried and live and loop.time() < busy_until:  # every worker missed its last probe: wait a little
                        await asyncio.sleep(0.25)
                        continue
                    if any(w.alive for w in self.workers) and not tried:
                        text = "The simulation processes do not answer right now. Reload this page in a few seconds."
                        return await answer(writer, page("503 Service Unavailable", "Busy", text, "Retry-After: 5\r\n"))
                    if tried and any(w.alive for w in self.workers):  # alive, asked, silent
                        return await answer(writer, line("502 Bad Gateway", "the simulation process gave no answer"))
                    text = "The simulation processes are restarting. Reload this page in a few seconds."
                    return await answer(writer, page("503 Service Unavailable", "Restarting", text, "Retry-After: 5\r\n"))
                worker = min(alive, key=lambda w: w.tabs) if is_tab else alive[next(self._rr) % len(alive)]
                others = len(alive) > 1  # another answering worker to send it to if this one is silent
                target = WorkerTarget(worker.proc.pid)
                worker.tabs += is_tab
                try:
                    upstream = await self._connect(worker.port, writer)
                    if upstream is None:
                        return None
                    # cold (start-up): a worker gets FIRST_BYTE_S while another is left to try (one stopped then does
                    # not hold the tab until it is killed), the last one the rest of START_WAIT_S
                    last = max(0.1, deadline - loop.time())
                    wait = (min(FIRST_BYTE_S, last) if others else last) if cold else REDISPATCH_S if others else LAST_WAIT_S
                    heard = functools.partial(self.probes.heard, target)
                    if isinstance(upstream, tuple) and await relay(
                        head, reader, writer, upstream, is_tab, self._log_once, first_byte_s=wait, on_answer=heard
                    ):
                        return None
                finally:
                    worker.tabs -= is_tab
                tried.add(worker.proc.pid)
                if not cold and others and worker.alive:
                    self.redispatched += 1
                    self.probes.missed(target, f"no answer within {wait:g} s")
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
        starting = n not in pool.running() and n not in pool.starting()
        if starting and (req.is_websocket or rest == "/") and not self.lesson_starts.allow(addr):
            self.refused["lesson-starts"] += 1
            self._log_once("lesson-starts", "%s: lesson pages started too often; answered 429", addr)
            rate = self.lesson_starts.rate or 1.0
            text = f"This computer has started lesson pages too often; lesson {n} can start in {1 / rate:g} s."
            return await answer(writer, page("429 Too Many Requests", "Too many lesson starts", text, "Retry-After: 10\r\n"))
        query = req.target.partition("?")[2]
        target = (rest or "/") + (f"?{query}" if query else "")
        task = _current()
        if req.is_websocket:
            self.places[id(task)] = Place(addr, n)
        self._tasks.add(task)
        try:
            with pool.use(n, tab=req.is_websocket):
                if not self.probes.answering(LessonTarget(n)) and n in pool.running():
                    text = f"lesson {n} does not answer right now; reload in a few seconds"
                    return await answer(writer, line("503 Service Unavailable", text))
                if not await pool.claim(n):
                    text = f"{pool.max_lessons} lesson pages are open (the most this server runs at once). Try again when one is closed."
                    return await answer(writer, page("503 Service Unavailable", "Lessons busy", text, "Retry-After: 30\r\n"))
                start = asyncio.get_running_loop().run_in_executor(None, pool.port, n)
                start.add_done_callback(functools.partial(_started, pool, n))  # the claim lasts as long as the start
                # a tab waits for its page; a request for the file of a page still to start, LESSON_PAGE_WAIT_S at most
                patience = None if req.is_websocket or n in pool.ports() else LESSON_PAGE_WAIT_S
                try:
                    await asyncio.wait_for(asyncio.shield(start), patience)
                except asyncio.TimeoutError:
                    return await answer(writer, _starting(n))
                except (RuntimeError, OSError) as exc:
                    return await answer(writer, _unavailable(n, exc))
                for _ in range(5):  # a page killed a moment ago may still hold its port for a few milliseconds
                    try:
                        port = await asyncio.get_running_loop().run_in_executor(None, pool.port, n)
                    except (RuntimeError, OSError) as exc:
                        return await answer(writer, _unavailable(n, exc))
                    upstream = await self._connect(port, writer)
                    if upstream is None:
                        return None
                    to_lesson = with_target(head, target)
                    heard = functools.partial(pool.heard, n)
                    if isinstance(upstream, tuple) and await relay(
                        to_lesson, reader, writer, upstream, req.is_websocket, self._log_once, on_message=heard
                    ):
                        return None
                    await asyncio.sleep(0.2)
        finally:
            self.places.pop(id(task), None)
            self._tasks.discard(task)
        return await answer(writer, page("503 Service Unavailable", "Lesson unavailable", f"Lesson {n} does not answer."))


def _started(pool: LessonPool, n: int, start: asyncio.Future[int]) -> None:
    """Lesson n's start is over (waited for or not): its claim ends; a failure is the waiting request's to answer, or,
    if none waits any more, the next request's (it starts the page again)."""
    pool.release(n)
    if not start.cancelled():
        start.exception()  # retrieved: asyncio does not log it as never retrieved


def _starting(n: int) -> bytes:
    """Lesson n's page is still starting: a page that says so and reloads itself."""
    text = f"Lesson {n}'s page is starting (other lessons may be starting too). This page reloads itself in {RELOAD_S} s."
    return page("503 Service Unavailable", f"Lesson {n} is starting", text, f"Retry-After: {RELOAD_S}\r\nRefresh: {RELOAD_S}\r\n")


def _unavailable(n: int, exc: BaseException) -> bytes:
    return page("503 Service Unavailable", "Lesson unavailable", escape(f"Lesson {n}: {exc}"))


def _current() -> asyncio.Task[object]:
    task = asyncio.current_task()
    assert task is not None
    return task
