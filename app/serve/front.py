"""The app's one port: tabs spread over watched worker processes, the lesson pages, the token, fair places.

One Python process runs its sessions on one core (the interpreter lock).
The front listens on --host/--port and starts N processes
``python -m app --worker``, each an :class:`~app.serve.server.App` on 127.0.0.1 at
a port of its own. It reads the head of each request (app.serve.web), decides,
and relays:

- ``/healthz``: answered here, with what the front sees (workers alive and
  answering its probes, tabs open); 200 while a worker answers, else 503;
- with a token: a request without it (``?token=`` once, then the cookie the
  answer sets, which carries a digest with an expiry) gets a plain 403 page;
  wrong guesses from one address past GUESS_RATE a second get 429;
- ``/lessons/<n>/...``: lesson n's page (started on first use, by the front,
  on 127.0.0.1; at most ``max_lessons`` at once, the least recently used idle
  one stopped for a new one; each stopped after ``lesson_idle_s`` without a
  tab), the prefix stripped; its websocket the same way;
- a websocket (one tab) takes a place: at most ``max_tabs`` over the app and
  the lessons, at most ``tabs_per_client`` from one address (then a "server is
  full" answer, or "too many tabs from this computer"); an app tab goes to the
  answering worker with the fewest tabs; plain HTTP (the page's files)
  round-robin. With ``--shared``, the tab that opened the teacher's address
  (``?teacher=``, then its cookie) is marked to the worker as the driver.

Bounded per connection, whatever a client sends or fails to read: a head
must arrive within HEAD_TIMEOUT_S and be at most MAX_HEAD_BYTES; at most
HALF_OPEN_PER_CLIENT connections of one address may be without one; what
follows is relayed by app.serve.relay (frames checked and paced, write
buffers bounded, upstream timeouts). Resource exhaustion (EMFILE in accept)
is logged in one line per LOG_EVERY_S, and the soft file limit is raised to
the hard one at start (app.serve.limits).

A supervisor thread restarts a worker that dies; the loop probes every worker
and lesson page each PROBE_EVERY_S (a tiny GET, PROBE_TIMEOUT_S): one that does
not answer gets no new tabs, and one silent for SILENT_RESTART_S is killed and
started again. Every process the front starts is killed by the kernel when
the front dies, even by ``kill -9`` (app.serve.processes.spawn).
"""

from __future__ import annotations

import asyncio
import collections
import itertools
import json
import logging
import os
import re
import secrets
import subprocess
import threading
import time
import urllib.parse
from dataclasses import dataclass, field
from typing import Any

from app.serve.hosts import browser_host
from app.serve.lessons import ROUTE, LessonLauncher
from app.serve.limits import EXHAUSTED, Bucket, RateLog, raise_file_limit
from app.serve.relay import CONNECT_TIMEOUT_S, answer, bound, relay
from app.serve.web import COOKIE, TEACHER_COOKIE, Request, Secret, escape, line, local_location, page, parse_head, with_headers, with_target
from app.serve.workers import TEACHER_HEADER, Worker, launch_worker, ready

MAX_PORT_TRIES = 100
"""As viser: if --port is taken, the next free one up to this many."""
SUPERVISE_S = 0.2
"""How often the supervisor looks at the workers [s]."""
HEAD_TIMEOUT_S = 5.0
"""Time a connection has to send its request head [s]."""
MAX_HEAD_BYTES = 16 * 1024
HALF_OPEN_PER_CLIENT = 32
"""Connections of one address that have not sent their head yet, at most (more are closed at once)."""
BACKLOG = 1024
PROBE_EVERY_S, PROBE_TIMEOUT_S = 1.0, 2.0
SILENT_RESTART_S = 10.0
"""A worker or lesson page that answers no probe for this long is killed and started again [s]."""
GUESS_RATE, GUESS_BURST = 10.0, 20.0
"""Wrong tokens (or teacher secrets) one address may try per second, sustained and in a burst."""
LOG_EVERY_S = 10.0
MAX_LESSONS = 3
LESSON_IDLE_S = 600.0
_LESSON = re.compile(r"^" + re.escape(ROUTE) + r"([0-9]{1,4})(/.*)?$")

log = logging.getLogger("vpp-app")


@dataclass
class Place:
    """A websocket's place, while it is open."""

    addr: str
    lesson: int | None = None


@dataclass
class Probed:
    """What the front's probes saw of one upstream (a worker or a lesson page)."""

    answered: float = field(default_factory=time.monotonic)
    answering: bool = True


class Front:
    """The listening port, its workers and the lesson pages. ``start`` returns once every worker listens."""

    def __init__(
        self,
        host: str,
        port: int,
        workers: int,
        robot: str = "paper",
        rate_hz: float = 30.0,
        shared: bool = False,
        token: str | None = None,
        max_tabs: int | None = None,
        tabs_per_client: int | None = 4,
        teacher: str | None = None,
        max_lessons: int = MAX_LESSONS,
        lesson_idle_s: float = LESSON_IDLE_S,
        silent_restart_s: float = SILENT_RESTART_S,
    ) -> None:
        self.host, self.requested_port, self.n, self.robot, self.rate = host, int(port), int(workers), robot, float(rate_hz)
        self.shared, self.token, self.max_tabs = bool(shared), token or None, max_tabs
        self.tabs_per_client = tabs_per_client or None
        self.teacher = (teacher or secrets.token_urlsafe(12)) if self.shared else None
        self.max_lessons, self.lesson_idle_s = max(1, int(max_lessons)), float(lesson_idle_s)
        self.silent_restart_s = float(silent_restart_s)
        self._token = Secret(self.token, "token", COOKIE) if self.token else None
        self._teacher = Secret(self.teacher, "teacher", TEACHER_COOKIE) if self.teacher else None
        self._teacher_key = secrets.token_hex(16)  # what the worker trusts as "this tab is the teacher's"
        self.workers: list[Worker] = []
        self.restarts: list[tuple[float, float]] = []  # (seconds from death seen to new worker listening, monotonic time)
        self.port = 0
        self.lessons = LessonLauncher("127.0.0.1")
        self.places: dict[int, Place] = {}  # id of the relaying task -> its place
        self.probed: dict[Any, Probed] = {}  # worker pid or ("lesson", n) -> what the probes saw
        self.refused: collections.Counter[str] = collections.Counter()  # why -> connections refused (a figure for tests)
        self._half_open: collections.Counter[str] = collections.Counter()
        self._guesses: dict[str, Bucket] = {}
        self._lesson_used: dict[int, float] = {}
        self._starting: set[int] = set()  # lessons whose page a request is starting
        self._lesson_busy: collections.Counter[int] = collections.Counter()  # lesson -> requests being served (tabs too)
        self._log_once = RateLog(log, LOG_EVERY_S)
        self._loop = asyncio.new_event_loop()
        self._server: asyncio.Server | None = None
        self._thread: threading.Thread | None = None
        self._supervisor: threading.Thread | None = None
        self._stopping = threading.Event()
        self._rr = itertools.count()
        self._tasks: set[asyncio.Task[Any]] = set()

    def start(self) -> Front:
        self.file_limit = raise_file_limit()
        try:
            launched = [self._launch_worker() for _ in range(self.n)]  # side by side: each takes seconds to start
            try:
                for proc in launched:
                    self.workers.append(ready(proc))
            except BaseException:
                for proc in launched:
                    proc.kill()
                raise
            listening = threading.Event()
            failure: list[BaseException] = []
            self._thread = threading.Thread(target=self._serve, args=(listening, failure), name="vpp-front", daemon=True)
            self._thread.start()
            listening.wait()
            if failure:
                raise failure[0]
            self._supervisor = threading.Thread(target=self._supervise, name="vpp-supervisor", daemon=True)
            self._supervisor.start()
        except BaseException:
            self.stop()
            raise
        return self

    def _launch_worker(self) -> subprocess.Popen[str]:
        return launch_worker(self.robot, self.rate, self.shared, self._teacher_key if self.shared else None)

    def _start_worker(self) -> Worker:
        return ready(self._launch_worker())

    @property
    def url(self) -> str:
        """The address to open (with the token, if any)."""
        host = browser_host(self.host)
        return f"http://{host}:{self.port}/" + (f"?token={urllib.parse.quote(self.token, safe='')}" if self.token else "")

    @property
    def teacher_url(self) -> str | None:
        """The address of the tab that drives a shared demonstrator (None unless ``shared``)."""
        if self.teacher is None:
            return None
        sep = "&" if self.token else "?"
        return self.url + f"{sep}teacher={urllib.parse.quote(self.teacher, safe='')}"

    def tabs(self) -> list[int]:
        """Open app tabs per worker."""
        return [w.tabs for w in self.workers]

    def open_tabs(self) -> int:
        """Every open websocket (app and lessons)."""
        return len(self.places)

    def stop(self) -> None:
        """Close the port, drop every connection, end the workers and the lesson pages."""
        self._stopping.set()
        if self._supervisor is not None:
            self._supervisor.join(timeout=5)
        if self._thread is not None and self._thread.is_alive():
            asyncio.run_coroutine_threadsafe(self._close(), self._loop).result(timeout=10)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=10)
        for w in self.workers:
            if w.proc.stdin is not None:
                try:
                    w.proc.stdin.close()  # the worker's signal to stop
                except OSError:
                    pass
        for w in self.workers:
            try:
                w.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                w.proc.kill()
                w.proc.wait()
        self.lessons.stop()

    # ------------------------------------------------------------------ supervision
    def _supervise(self) -> None:
        """Replace a dead worker by a new one (this thread starts it, so it too dies with the front); stop idle lesson pages."""
        while not self._stopping.wait(SUPERVISE_S):
            self.lessons.reap()  # a lesson page that died is started again on its next request
            self._stop_idle_lessons()
            for i, w in enumerate(list(self.workers)):
                if w.alive or self._stopping.is_set():
                    continue
                seen = time.monotonic()
                log.warning("worker %d (pid %d) exited with %s; starting a new one", i, w.proc.pid, w.proc.returncode)
                try:
                    new = self._start_worker()
                except OSError as exc:
                    log.error("restarting worker %d failed: %s", i, exc)
                    continue
                if self._stopping.is_set():
                    new.proc.kill()
                    new.proc.wait()
                    return
                self.workers[i] = new
                self.probed.pop(w.proc.pid, None)
                self.restarts.append((time.monotonic() - seen, time.monotonic()))

    def _lesson_tabs(self, n: int) -> int:
        return sum(1 for p in list(self.places.values()) if p.lesson == n)

    def _stop_idle_lessons(self) -> None:
        now = time.monotonic()
        for n in self.lessons.running():
            busy = self._lesson_busy[n] > 0 or n in self._starting  # a request in flight (a start, a page's files)
            if not busy and now - self._lesson_used.get(n, now) > self.lesson_idle_s:
                log.info("lesson %d: no tab for %.0f s; its page is stopped (started again on its next request)", n, self.lesson_idle_s)
                self.lessons.stop_one(n)
                self.probed.pop(("lesson", n), None)

    # ------------------------------------------------------------------ the loop thread
    def _serve(self, ready: threading.Event, failure: list[BaseException]) -> None:
        asyncio.set_event_loop(self._loop)
        self._loop.set_exception_handler(self._loop_exception)
        try:
            self._server = self._loop.run_until_complete(self._listen())
            sock = self._server.sockets[0]
            self.port = int(sock.getsockname()[1])
        except BaseException as exc:
            failure.append(exc)
            ready.set()
            return
        self._spawn(self._probe_forever())
        ready.set()
        self._loop.run_forever()
        self._loop.close()

    def _spawn(self, coro: Any) -> None:
        task = self._loop.create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def _loop_exception(self, loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        """asyncio's accept loop reports running out of files (EMFILE...) here on every retry: one line per interval."""
        exc = context.get("exception")
        if isinstance(exc, OSError) and exc.errno in EXHAUSTED:
            self._log_once("exhausted", "out of resources accepting connections: %s", os.strerror(exc.errno or 0))
            return
        self._log_once(f"loop:{type(exc).__name__}", "event loop: %s: %s", str(context.get("message"))[:200], exc)

    async def _listen(self) -> asyncio.Server:
        last: OSError | None = None
        for port in range(self.requested_port, self.requested_port + MAX_PORT_TRIES) if self.requested_port else [0]:
            try:
                return await asyncio.start_server(self._handle, self.host, port, reuse_address=True, limit=MAX_HEAD_BYTES, backlog=BACKLOG)
            except OSError as exc:
                last = exc
        raise last if last is not None else OSError("no port")

    async def _close(self) -> None:
        if self._server is not None:
            self._server.close()
        for task in list(self._tasks):
            task.cancel()
        if self._server is not None:
            await self._server.wait_closed()

    # ------------------------------------------------------------------ probes
    async def _probe(self, port: int) -> bool | None:
        """True iff something on 127.0.0.1:port answers a tiny HTTP request within PROBE_TIMEOUT_S (None: this process
        could not open a socket to ask)."""
        opened: list[asyncio.StreamWriter] = []

        async def ask() -> bool:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            opened.append(writer)
            writer.write(b"GET /vpp-probe HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
            return (await reader.read(5)) == b"HTTP/"

        try:
            return await asyncio.wait_for(ask(), PROBE_TIMEOUT_S)
        except OSError as exc:
            return None if exc.errno in EXHAUSTED else False  # out of files here: the probe says nothing of the worker
        except asyncio.TimeoutError:
            return False
        finally:
            for writer in opened:
                writer.close()

    async def _probe_one(self, key: Any, port: int, kill: Any) -> None:
        seen = self.probed.setdefault(key, Probed())
        ok = await self._probe(port)
        now = time.monotonic()
        if ok is None:
            return
        if ok:
            if not seen.answering:
                log.warning("%s answers again", _name(key))
            seen.answered, seen.answering = now, True
            return
        if seen.answering:
            log.warning("%s does not answer (probe timed out): no new tabs go to it", _name(key))
        seen.answering = False
        if now - seen.answered > self.silent_restart_s:
            log.error("%s silent for %.0f s: killed, to be started again", _name(key), now - seen.answered)
            seen.answered = now
            await asyncio.get_running_loop().run_in_executor(None, kill)

    async def _probe_forever(self) -> None:
        while True:
            probes = [self._probe_one(w.proc.pid, w.port, w.proc.kill) for w in list(self.workers) if w.alive]
            ports = self.lessons.ports()
            probes += [self._probe_one(("lesson", n), port, _stopper(self.lessons, n)) for n, port in ports.items()]
            await asyncio.gather(*probes, return_exceptions=True)
            await asyncio.sleep(PROBE_EVERY_S)

    def _answering(self, w: Worker) -> bool:
        seen = self.probed.get(w.proc.pid)
        return w.alive and (seen is None or seen.answering)

    def health(self) -> dict[str, Any]:
        """What /healthz answers."""
        alive = [w for w in self.workers if w.alive]
        answering = [w for w in alive if self._answering(w)]
        lesson_tabs = sum(1 for p in list(self.places.values()) if p.lesson is not None)
        return {
            "workers": len(alive),
            "answering": len(answering),
            "tabs": len(self.places),
            "app_tabs": sum(w.tabs for w in alive),
            "lesson_tabs": lesson_tabs,
            "lessons": sorted(self.lessons.running()),
            "lessons_answering": sorted(n for n in self.lessons.running() if self.probed.get(("lesson", n), Probed()).answering),
            "max_tabs": self.max_tabs,
        }

    # ------------------------------------------------------------------ a connection
    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peer = writer.get_extra_info("peername")
        addr = str(peer[0]) if peer else "?"
        if self._half_open[addr] >= HALF_OPEN_PER_CLIENT:
            self.refused["half-open"] += 1
            self._log_once("half-open", "%s: too many connections without a request head; closing new ones", addr)
            writer.transport.abort()
            return
        bound(writer)
        self._half_open[addr] += 1
        try:
            head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), timeout=HEAD_TIMEOUT_S)
        except asyncio.LimitOverrunError:
            return await answer(writer, line("400 Bad Request", "bad request: request head too long"))
        except (asyncio.IncompleteReadError, asyncio.TimeoutError, ConnectionError, OSError):
            writer.close()
            return
        finally:
            self._half_open[addr] -= 1
            if self._half_open[addr] <= 0:
                del self._half_open[addr]
        req = parse_head(head)
        if isinstance(req, str):
            return await answer(writer, line("400 Bad Request", f"bad request: {req}"))
        if req.path == "/healthz":
            health = self.health()
            body = json.dumps(health)
            status = "200 OK" if health["answering"] else "503 Service Unavailable"
            reply = f"HTTP/1.1 {status}\r\nContent-Type: application/json\r\nContent-Length: {len(body)}\r\nConnection: close\r\n\r\n"
            return await answer(writer, (reply + body).encode())
        verdict = self._authorise(req, addr)
        if isinstance(verdict, bytes):
            return await answer(writer, verdict)
        teacher, set_cookies = verdict
        if set_cookies and not req.is_websocket:  # set the cookies, and drop the secrets from the address bar
            location = local_location(req, (b"token", b"teacher"))
            headers = set_cookies + f"Location: {location}\r\n"
            return await answer(writer, page("303 See Other", "Redirect", f'<a href="{escape(location)}">continue</a>', headers))
        head = with_headers(head, TEACHER_HEADER, {TEACHER_HEADER: self._teacher_key} if teacher and req.is_websocket else None)
        lesson = _LESSON.match(req.path)
        if req.path.startswith(ROUTE) and lesson is None:
            return await answer(writer, page("404 Not Found", "No such lesson", "There is no such lesson."))
        if lesson is not None:
            return await self._lesson(int(lesson.group(1)), lesson.group(2), req, head, addr, reader, writer)
        if req.is_websocket or req.path in ("/", "/index.html"):
            refusal = self._no_place(addr)
            if refusal is not None:
                return await answer(writer, refusal)
        return await self._app(req, head, addr, reader, writer)

    def _authorise(self, req: Request, addr: str) -> bytes | tuple[bool, str]:
        """An answer that refuses the request, or (it comes from the teacher's browser, the cookies to set)."""
        cookies = ""
        checks: list[bool | None] = []
        for secret in (self._token, self._teacher):
            if secret is None:
                checks.append(None)
                continue
            given = secret.in_query(req)
            if given is None:
                given = secret.in_cookie(req)
            elif given:
                cookies += secret.set_cookie()
            checks.append(given)
        token_ok, teacher_ok = checks
        wrong = token_ok is False or teacher_ok is False
        if wrong:  # a guess: limited per address
            bucket = self._guesses.setdefault(addr, Bucket(GUESS_RATE, GUESS_BURST))
            if len(self._guesses) > 10_000:
                self._guesses = {addr: bucket}
            if not bucket.allow():
                self.refused["guesses"] += 1
                return line("429 Too Many Requests", "too many wrong tokens from this address; wait a few seconds", "Retry-After: 5\r\n")
        if self._token is not None and not token_ok:
            text = "This demonstrator needs its address with the token (<code>?token=...</code>); ask whoever started it."
            return page("403 Forbidden", "Forbidden", text)
        return bool(teacher_ok), cookies

    def _no_place(self, addr: str) -> bytes | None:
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

    async def _app(self, req: Request, head: bytes, addr: str, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        is_tab = req.is_websocket
        tried: set[int] = set()
        task = asyncio.current_task()
        assert task is not None
        place = Place(addr) if is_tab else None
        if place is not None:
            self.places[id(task)] = place  # counted before any await: tabs connecting together must see each other
        self._tasks.add(task)
        try:
            while True:  # a worker that died and is not yet replaced refuses the connection: try the next
                live = [w for w in self.workers if w.alive and w.proc.pid not in tried]
                alive = [w for w in live if self._answering(w)]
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

    async def _connect(self, port: int, writer: asyncio.StreamWriter) -> tuple[asyncio.StreamReader, asyncio.StreamWriter] | bool | None:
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
        if n not in self.lessons.lessons:
            return await answer(writer, page("404 Not Found", "No such lesson", f"There is no lesson {n}."))
        if rest is None and not req.is_websocket:  # /lessons/3 -> /lessons/3/
            return await answer(writer, page("301 Moved Permanently", "Moved", "", f"Location: {ROUTE}{n}/\r\n"))
        if req.is_websocket:
            refusal = self._no_place(addr)
            if refusal is not None:
                return await answer(writer, refusal)
        query = req.target.partition("?")[2]
        target = (rest or "/") + (f"?{query}" if query else "")
        task = asyncio.current_task()
        assert task is not None
        if req.is_websocket:
            self.places[id(task)] = Place(addr, n)
        self._tasks.add(task)
        self._lesson_used[n] = time.monotonic()
        self._lesson_busy[n] += 1
        try:
            seen = self.probed.get(("lesson", n))
            if seen is not None and not seen.answering and n in self.lessons.running():
                text = f"lesson {n} does not answer right now; reload in a few seconds"
                return await answer(writer, line("503 Service Unavailable", text))
            refusal = await self._room_for_lesson(n)
            if refusal is not None:
                return await answer(writer, refusal)
            try:
                port = await asyncio.get_running_loop().run_in_executor(None, self.lessons.port, n)
            except (RuntimeError, OSError) as exc:
                return await answer(writer, page("503 Service Unavailable", "Lesson unavailable", escape(f"Lesson {n}: {exc}")))
            finally:
                self._starting.discard(n)
            for _ in range(5):  # a page killed a moment ago may still hold its port for a few milliseconds
                try:
                    port = await asyncio.get_running_loop().run_in_executor(None, self.lessons.port, n)
                except (RuntimeError, OSError) as exc:
                    return await answer(writer, page("503 Service Unavailable", "Lesson unavailable", escape(f"Lesson {n}: {exc}")))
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
            self._lesson_used[n] = time.monotonic()
            self._lesson_busy[n] -= 1
        return await answer(writer, page("503 Service Unavailable", "Lesson unavailable", f"Lesson {n} does not answer."))

    async def _room_for_lesson(self, n: int) -> bytes | None:
        """Make room for lesson n's page (stop the least recently used one without a tab, not starting); an answer if
        there is none. A page that is to start is claimed in ``_starting`` before any await (the caller releases it)."""
        running = set(self.lessons.running())
        if n in running or n in self._starting:
            return None
        if len(running | self._starting) >= self.max_lessons:
            idle = [m for m in running - self._starting if self._lesson_busy[m] == 0]
            if not idle:
                text = f"{self.max_lessons} lesson pages are open (the most this server runs at once). Try again when one is closed."
                return page("503 Service Unavailable", "Lessons busy", text, "Retry-After: 30\r\n")
            victim = min(idle, key=lambda m: self._lesson_used.get(m, 0.0))
            self._starting.add(n)
            log.info("lesson %d: its page is stopped to make room for lesson %d (at most %d at once)", victim, n, self.max_lessons)
            await asyncio.get_running_loop().run_in_executor(None, self.lessons.stop_one, victim)
            self.probed.pop(("lesson", victim), None)
            return None
        self._starting.add(n)
        return None


def _name(key: Any) -> str:
    return f"lesson page {key[1]}" if isinstance(key, tuple) else f"worker pid {key}"


def _stopper(lessons: LessonLauncher, n: int) -> Any:
    return lambda: lessons.stop_one(n)
