"""The app's one port: tabs spread over supervised worker processes, the lesson pages, the optional token.

One Python process runs its sessions on one core (the interpreter lock).
The front listens on --host/--port and starts N processes
``python -m app --worker``, each an :class:`~app.serve.server.App` on 127.0.0.1 at
a port of its own. It reads the head of each request and then only copies
bytes:

- ``/healthz``: answered here (200 while a worker lives, else 503);
- with a token: a request without it (``?token=`` once, then the cookie the
  answer sets) gets a plain 403 page;
- ``/lessons/<n>/...``: lesson n's page (started on first use, by the front,
  on 127.0.0.1), the prefix stripped; its websocket the same way;
- a websocket (one tab, one session) goes to the live worker with the fewest
  tabs, unless ``max_tabs`` are open (then a "server is full" answer); plain
  HTTP (the page's files) goes round-robin.

A supervisor thread restarts a worker that dies (its tabs reconnect to the
others, then spread again). Every process the front starts is killed by the
kernel when the front dies, even by ``kill -9`` (app.serve.processes.spawn).
"""

from __future__ import annotations

import asyncio
import itertools
import json
import logging
import re
import subprocess
import threading
import time
import urllib.parse

from app.serve.hosts import browser_host
from app.serve.lessons import ROUTE, LessonLauncher
from app.serve.web import COOKIE, Request, authorised, page, parse_head, with_target
from app.serve.workers import Worker, start_worker

MAX_PORT_TRIES = 100
"""As viser: if --port is taken, the next free one up to this many."""
SUPERVISE_S = 0.2
"""How often the supervisor looks at the workers [s]."""
HEAD_TIMEOUT_S = 30.0
_CHUNK = 1 << 16
_LESSON = re.compile(r"^" + re.escape(ROUTE) + r"(\d+)(/.*)?$")

log = logging.getLogger("vpp-app")


async def _pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    try:
        while data := await reader.read(_CHUNK):
            writer.write(data)
            await writer.drain()
    except (ConnectionError, OSError):
        pass
    finally:
        writer.close()


async def _connect(port: int) -> tuple[asyncio.StreamReader, asyncio.StreamWriter] | None:
    try:
        return await asyncio.open_connection("127.0.0.1", port)
    except OSError:
        return None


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
    ) -> None:
        self.host, self.requested_port, self.n, self.robot, self.rate = host, int(port), int(workers), robot, float(rate_hz)
        self.shared, self.token, self.max_tabs = bool(shared), token or None, max_tabs
        self.workers: list[Worker] = []
        self.restarts: list[tuple[float, float]] = []  # (seconds from death seen to new worker listening, monotonic time)
        self.port = 0
        self.lessons = LessonLauncher("127.0.0.1")
        self._loop = asyncio.new_event_loop()
        self._server: asyncio.Server | None = None
        self._thread: threading.Thread | None = None
        self._supervisor: threading.Thread | None = None
        self._stopping = threading.Event()
        self._rr = itertools.count()
        self._lesson_pumps: set[asyncio.Task[None]] = set()

    def start(self) -> Front:
        try:
            for _ in range(self.n):
                self.workers.append(start_worker(self.robot, self.rate, self.shared))
            ready = threading.Event()
            failure: list[BaseException] = []
            self._thread = threading.Thread(target=self._serve, args=(ready, failure), name="vpp-front", daemon=True)
            self._thread.start()
            ready.wait()
            if failure:
                raise failure[0]
            self._supervisor = threading.Thread(target=self._supervise, name="vpp-supervisor", daemon=True)
            self._supervisor.start()
        except BaseException:
            self.stop()
            raise
        return self

    @property
    def url(self) -> str:
        """The address to open (with the token, if any)."""
        host = browser_host(self.host)
        return f"http://{host}:{self.port}/" + (f"?token={urllib.parse.quote(self.token)}" if self.token else "")

    def tabs(self) -> list[int]:
        """Open tabs per worker."""
        return [w.tabs for w in self.workers]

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
        """Replace a dead worker by a new one (this thread starts it, so it too dies with the front)."""
        while not self._stopping.wait(SUPERVISE_S):
            self.lessons.reap()  # a lesson page that died is started again on its next request
            for i, w in enumerate(list(self.workers)):
                if w.alive or self._stopping.is_set():
                    continue
                seen = time.monotonic()
                log.warning("worker %d (pid %d) exited with %s; starting a new one", i, w.proc.pid, w.proc.returncode)
                try:
                    new = start_worker(self.robot, self.rate, self.shared)
                except OSError as exc:
                    log.error("restarting worker %d failed: %s", i, exc)
                    continue
                if self._stopping.is_set():
                    new.proc.kill()
                    new.proc.wait()
                    return
                self.workers[i] = new
                self.restarts.append((time.monotonic() - seen, time.monotonic()))

    # ------------------------------------------------------------------ the loop thread
    def _serve(self, ready: threading.Event, failure: list[BaseException]) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._server = self._loop.run_until_complete(self._listen())
            sock = self._server.sockets[0]
            self.port = int(sock.getsockname()[1])
        except BaseException as exc:
            failure.append(exc)
            ready.set()
            return
        ready.set()
        self._loop.run_forever()
        self._loop.close()

    async def _listen(self) -> asyncio.Server:
        last: OSError | None = None
        for port in range(self.requested_port, self.requested_port + MAX_PORT_TRIES) if self.requested_port else [0]:
            try:
                return await asyncio.start_server(self._handle, self.host, port, reuse_address=True)
            except OSError as exc:
                last = exc
        raise last if last is not None else OSError("no port")

    async def _close(self) -> None:
        if self._server is not None:
            self._server.close()
        for w in self.workers:
            for task in list(w.pumps):
                task.cancel()
        for task in list(self._lesson_pumps):
            task.cancel()
        if self._server is not None:
            await self._server.wait_closed()

    def _full(self) -> bool:
        return self.max_tabs is not None and sum(w.tabs for w in self.workers if w.alive) >= self.max_tabs

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), timeout=HEAD_TIMEOUT_S)
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, asyncio.TimeoutError, ConnectionError):
            writer.close()
            return
        req = parse_head(head)
        if req is None:
            return await self._answer(writer, page("400 Bad Request", "Bad request", "This is not an HTTP request."))
        if req.path == "/healthz":
            alive = [w for w in self.workers if w.alive]
            body = json.dumps({"workers": len(alive), "tabs": sum(w.tabs for w in alive)})
            status = "200 OK" if alive else "503 Service Unavailable"
            answer = f"HTTP/1.1 {status}\r\nContent-Type: application/json\r\nContent-Length: {len(body)}\r\nConnection: close\r\n\r\n"
            return await self._answer(writer, (answer + body).encode())
        allowed, with_query = authorised(req, self.token)
        if not allowed:
            text = "This demonstrator needs its address with the token (<code>?token=...</code>); ask whoever started it."
            return await self._answer(writer, page("403 Forbidden", "Forbidden", text))
        if with_query and not req.is_websocket:  # set the cookie, and drop the token from the address bar
            query = {k: v for k, v in req.query.items() if k != "token"}
            location = req.path + ("?" + urllib.parse.urlencode(query, doseq=True) if query else "")
            cookie = f"Set-Cookie: {COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict\r\nLocation: {location}\r\n"
            return await self._answer(writer, page("303 See Other", "Redirect", f'<a href="{location}">continue</a>', cookie))
        lesson = _LESSON.match(req.path)
        if lesson is not None:
            return await self._lesson(int(lesson.group(1)), lesson.group(2), req, head, reader, writer)
        if self._full() and (req.is_websocket or req.path in ("/", "/index.html")):
            text = f"All {self.max_tabs} places of this demonstrator are taken. Try again in a minute, or ask for another server."
            return await self._answer(writer, page("503 Service Unavailable", "This server is full", text, "Retry-After: 30\r\n"))
        is_tab = req.is_websocket
        tried: set[int] = set()
        while True:  # a worker that died and is not yet replaced refuses the connection: try the next
            alive = [w for w in self.workers if w.alive and w.proc.pid not in tried]
            if not alive:
                text = "The simulation processes are restarting. Reload this page in a few seconds."
                return await self._answer(writer, page("503 Service Unavailable", "Restarting", text, "Retry-After: 5\r\n"))
            worker = min(alive, key=lambda w: w.tabs) if is_tab else alive[next(self._rr) % len(alive)]
            worker.tabs += is_tab  # counted before any await: tabs connecting together must see each other
            task = asyncio.current_task()
            assert task is not None
            worker.pumps.add(task)
            try:
                upstream = await _connect(worker.port)
                if upstream is not None and await self._relay(head, reader, writer, upstream):
                    return None
            finally:
                worker.tabs -= is_tab
                worker.pumps.discard(task)
            tried.add(worker.proc.pid)

    async def _lesson(
        self, n: int, rest: str | None, req: Request, head: bytes, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        if n not in self.lessons.lessons:
            return await self._answer(writer, page("404 Not Found", "No such lesson", f"There is no lesson {n}."))
        if rest is None and not req.is_websocket:  # /lessons/3 -> /lessons/3/
            return await self._answer(writer, page("301 Moved Permanently", "Moved", "", f"Location: {ROUTE}{n}/\r\n"))
        query = urllib.parse.urlsplit(req.target).query
        target = (rest or "/") + (f"?{query}" if query else "")
        task = asyncio.current_task()
        assert task is not None
        self._lesson_pumps.add(task)
        try:
            for _ in range(5):  # a page killed a moment ago may still hold its port for a few milliseconds
                try:
                    port = await asyncio.get_running_loop().run_in_executor(None, self.lessons.port, n)
                except (RuntimeError, OSError) as exc:
                    return await self._answer(writer, page("503 Service Unavailable", "Lesson unavailable", f"Lesson {n}: {exc}"))
                upstream = await _connect(port)
                if upstream is not None and await self._relay(with_target(head, target), reader, writer, upstream):
                    return None
                await asyncio.sleep(0.2)
        finally:
            self._lesson_pumps.discard(task)
        return await self._answer(writer, page("503 Service Unavailable", "Lesson unavailable", f"Lesson {n} does not answer."))

    async def _relay(
        self,
        head: bytes,
        reader: asyncio.StreamReader,
        writer: asyncio.StreamWriter,
        upstream: tuple[asyncio.StreamReader, asyncio.StreamWriter],
    ) -> bool:
        """Send the head upstream, then copy both ways. False (nothing sent to the client yet) if upstream closed
        without answering (a process dying under the connection): the caller may try elsewhere.

        The client's further bytes are copied once the answer starts (the pages send GETs, and a websocket
        sends nothing before its 101).
        """
        up_reader, up_writer = upstream
        try:
            up_writer.write(head)
            await up_writer.drain()
            first = await up_reader.read(_CHUNK)
        except (ConnectionError, OSError):
            first = b""
        if not first:
            up_writer.close()
            return False
        try:
            writer.write(first)
            await asyncio.gather(_pipe(reader, up_writer), _pipe(up_reader, writer))
        except asyncio.CancelledError:
            pass
        finally:
            writer.close()
            up_writer.close()
        return True

    async def _answer(self, writer: asyncio.StreamWriter, data: bytes) -> None:
        try:
            writer.write(data)
            await writer.drain()
        except (ConnectionError, OSError):
            pass
        finally:
            writer.close()
