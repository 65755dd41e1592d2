"""The app's one port: tabs spread over watched worker processes, the lesson pages, the token, fair places.

One Python process runs its sessions on one core (the interpreter lock).
The front listens on --host/--port and starts N processes
``python -m app --worker``, each an :class:`~app.serve.server.App` on 127.0.0.1 at
a port of its own. It reads the head of each request (app.serve.web), decides,
and relays. Its parts, one job each:

- this module: the port, the head of each request, ``/healthz`` (answered
  here, with what the front sees: workers alive and answering its probes,
  tabs open, the addresses they come from (``clients``), each worker's tick lag: seconds since its ticker last ticked, from
  the heartbeat file it writes; 200 while a worker answers, else 503);
- app.serve.clients: whose connection it is, the address every per-address
  limit counts by: the socket's peer, or, from a peer named in
  ``trusted_proxies``, the client its PROXY header (read before the head) or
  X-Forwarded-For names (docs/proxy.md);
- app.serve.auth: the token and the teacher's secret (403 without the token,
  429 past GUESS_RATE wrong guesses a second from one address);
- app.serve.admission: a new tab's place (``max_tabs``, ``tabs_per_client``)
  and where a request goes (a worker, or lesson n's page under ``/lessons/n/``);
- app.serve.pool: the lesson pages (started on first use, at most
  ``max_lessons`` at once, by default every lesson; the least recently used
  one without a tab stopped for a new one, a page with an open tab never;
  each stopped after ``lesson_idle_s`` without a tab);
- app.serve.supervision: a supervisor thread restarts a worker that dies; the
  loop probes every worker and lesson page each PROBE_EVERY_S: one that does
  not answer gets no new tabs, one silent for ``silent_restart_s`` is killed
  and started again.

Bounded per connection, whatever a client sends or fails to read: a head
must arrive within HEAD_TIMEOUT_S and be at most MAX_HEAD_BYTES; at most
HALF_OPEN_PER_CLIENT connections of one address may be without one; what
follows is relayed by app.serve.relay (frames checked and paced, write
buffers bounded, upstream timeouts). Resource exhaustion (EMFILE in accept)
is logged in one line per LOG_EVERY_S, and the soft file limit is raised to
the hard one at start (app.serve.limits). Every process the front starts is
killed by the kernel when the front dies, even by ``kill -9``
(app.serve.processes.spawn).
"""

from __future__ import annotations

import asyncio
import collections
import json
import logging
import os
import secrets
import threading
import urllib.parse
from collections.abc import Sequence
from typing import Any

from app.serve.admission import HANDSHAKE_BURST, HANDSHAKE_RATE, LESSON_START_BURST, LESSON_START_RATE, Admission, PerClient, Place
from app.serve.auth import Auth
from app.serve.clients import ProxyHeaderError, Trusted, forwarded_client, normal, read_proxy
from app.serve.hosts import browser_host
from app.serve.lessons import LessonCatalog
from app.serve.limits import EXHAUSTED, RateLog, raise_file_limit
from app.serve.pool import LESSON_IDLE_S, LessonPool
from app.serve.relay import answer, bound
from app.serve.supervision import SILENT_RESTART_S, LessonTarget, Probes, Workers, budget_args, targets
from app.serve.web import escape, line, local_location, page, parse_head, with_headers
from app.serve.workers import CLIENT_HEADER, TEACHER_HEADER, Worker

MAX_PORT_TRIES = 100
"""As viser: if --port is taken, the next free one up to this many."""
HEAD_TIMEOUT_S = 5.0
"""Time a connection has to send its request head [s]."""
MAX_HEAD_BYTES = 16 * 1024
HALF_OPEN_PER_CLIENT = 32
"""Connections of one address that have not sent their head yet, at most (more are closed at once)."""
BACKLOG = 1024
LOG_EVERY_S = 10.0

log = logging.getLogger("vpp-app")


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
        max_lessons: int | None = None,
        lesson_idle_s: float = LESSON_IDLE_S,
        silent_restart_s: float = SILENT_RESTART_S,
        handshake_rate: float | None = HANDSHAKE_RATE,
        handshake_burst: float = HANDSHAKE_BURST,
        lesson_start_rate: float | None = LESSON_START_RATE,
        lesson_start_burst: float = LESSON_START_BURST,
        cpu_per_client: float | None = None,
        cpu_burst: float | None = None,
        trusted_proxies: Sequence[str] = (),
    ) -> None:
        self.host, self.requested_port, self.n, self.robot, self.rate = host, int(port), int(workers), robot, float(rate_hz)
        self.shared, self.max_tabs = bool(shared), max_tabs
        self.tabs_per_client = tabs_per_client or None
        self.per_client = PerClient(self.tabs_per_client, handshake_rate, handshake_burst, lesson_start_rate, lesson_start_burst)
        self.trusted = Trusted(trusted_proxies)  # peers whose PROXY header or X-Forwarded-For names the client (app.serve.clients)
        self.refused: collections.Counter[str] = collections.Counter()  # why -> connections refused (a figure for tests)
        self.auth = Auth(token, (teacher or secrets.token_urlsafe(12)) if self.shared else None, self.refused)
        self.token, self.teacher = self.auth.token, self.auth.teacher
        self.port = 0
        self.probes = Probes(silent_restart_s)
        every = max_lessons if max_lessons else len(LessonCatalog().lessons)  # by default every lesson may run at once
        self.lessons = LessonPool("127.0.0.1", max_lessons=every, idle_s=lesson_idle_s, on_stopped=self._lesson_stopped)
        self._workers = Workers(robot, self.rate, self.shared, self.auth.teacher_key, budget_args(cpu_per_client, cpu_burst))
        self._log_once = RateLog(log, LOG_EVERY_S)
        self._tasks: set[asyncio.Task[object]] = set()
        self.admission = Admission(
            self._workers.workers, self.lessons, self.probes, max_tabs, self.per_client, self.refused, self._log_once, self._tasks
        )
        self._half_open: collections.Counter[str] = collections.Counter()
        self._loop = asyncio.new_event_loop()
        self._server: asyncio.Server | None = None
        self._thread: threading.Thread | None = None
        self._supervisor: threading.Thread | None = None
        self._stopping = threading.Event()

    @property
    def workers(self) -> list[Worker]:
        """The worker processes, in the order they were started (a restarted one in its predecessor's place)."""
        return self._workers.workers

    @property
    def restarts(self) -> list[tuple[float, float]]:
        """(seconds from a worker's death seen to its successor listening, monotonic time) per restart."""
        return self._workers.restarts

    def _lesson_stopped(self, n: int) -> None:
        self.probes.forget(LessonTarget(n))

    def start(self) -> Front:
        self.file_limit = raise_file_limit()
        try:
            self._workers.start(self.n)
            listening = threading.Event()
            failure: list[BaseException] = []
            self._thread = threading.Thread(target=self._serve, args=(listening, failure), name="vpp-front", daemon=True)
            self._thread.start()
            listening.wait()
            if failure:
                raise failure[0]
            supervise = (self._stopping, self.lessons, self.probes.forget)
            self._supervisor = threading.Thread(target=self._workers.supervise, args=supervise, name="vpp-supervisor", daemon=True)
            self._supervisor.start()
        except BaseException:
            self.stop()
            raise
        return self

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

    @property
    def places(self) -> dict[int, Place]:
        """The open websockets' places, by relaying task."""
        return self.admission.places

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
        self._workers.stop()
        self.lessons.stop()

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
        task = self._loop.create_task(self.probes.forever(lambda: targets(self._workers, self.lessons)))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)
        ready.set()
        self._loop.run_forever()
        self._loop.close()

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
        tasks = list(self._tasks)
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)  # each ends (its finally runs) before the loop closes
        if self._server is not None:
            await self._server.wait_closed()

    def health(self) -> dict[str, Any]:
        """What /healthz answers."""
        alive = self._workers.alive()
        answering = [w for w in alive if self.admission.answering(w)]
        places = list(self.places.values())
        running = self.lessons.running()
        return {
            "workers": len(alive),
            "answering": len(answering),
            "tabs": len(places),
            "clients": len({p.addr for p in places}),
            "app_tabs": sum(w.tabs for w in alive),
            "lesson_tabs": sum(1 for p in places if p.lesson is not None),
            "lessons": sorted(running),
            "lessons_answering": sorted(n for n in running if self.probes.answering(LessonTarget(n))),
            "max_tabs": self.max_tabs,
            "tick_lag_s": [None if (lag := w.tick_lag()) is None else round(lag, 3) for w in alive],
        }

    # ------------------------------------------------------------------ a connection
    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peer_info = writer.get_extra_info("peername")
        peer = normal(str(peer_info[0])) if peer_info else "?"
        proxied: str | None = None
        start = b""  # bytes of the request read with a PROXY header's place
        if peer in self.trusted:  # a proxy the operator named: the client's address is the one it gives
            bound(writer)
            try:
                proxied, start = await asyncio.wait_for(read_proxy(reader), HEAD_TIMEOUT_S)
            except ProxyHeaderError as exc:
                self.refused["proxy-header"] += 1
                self._log_once("proxy-header", "%s (a trusted proxy) sent %s; closing", peer, exc)
                writer.transport.abort()
                return
            except (asyncio.IncompleteReadError, asyncio.TimeoutError, ConnectionError, OSError):
                writer.close()
                return
        addr = proxied or peer
        if self._half_open[addr] >= HALF_OPEN_PER_CLIENT and (proxied is not None or peer not in self.trusted):
            self.refused["half-open"] += 1
            self._log_once("half-open", "%s: too many connections without a request head; closing new ones", addr)
            writer.transport.abort()
            return
        bound(writer)
        self._half_open[addr] += 1
        try:
            head = start + await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), timeout=HEAD_TIMEOUT_S)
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
        if peer in self.trusted and proxied is None:  # no PROXY header: the proxy's X-Forwarded-For, if any
            addr = forwarded_client(req.forwarded_for, peer, self.trusted)
        if req.path == "/healthz":
            health = self.health()
            body = json.dumps(health)
            status = "200 OK" if health["answering"] else "503 Service Unavailable"
            reply = f"HTTP/1.1 {status}\r\nContent-Type: application/json\r\nContent-Length: {len(body)}\r\nConnection: close\r\n\r\n"
            return await answer(writer, (reply + body).encode())
        verdict = self.auth.authorise(req, addr)
        if isinstance(verdict, bytes):
            return await answer(writer, verdict)
        teacher, set_cookies = verdict
        if set_cookies and not req.is_websocket:  # set the cookies, and drop the secrets from the address bar
            location = local_location(req, (b"token", b"teacher"))
            headers = set_cookies + f"Location: {location}\r\n"
            return await answer(writer, page("303 See Other", "Redirect", f'<a href="{escape(location)}">continue</a>', headers))
        head = with_headers(head, TEACHER_HEADER, {TEACHER_HEADER: self.auth.teacher_key} if teacher and req.is_websocket else None)
        head = with_headers(head, CLIENT_HEADER, {CLIENT_HEADER: addr})  # what the worker charges this tab's costs to
        return await self.admission.route(req, head, addr, reader, writer)
