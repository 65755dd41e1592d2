"""Tabs spread over worker processes behind one port (``vpp-app --workers N``).

One Python process runs its sessions on one core (the GIL, shared/PERF.md).
With N workers the front listens on --host/--port and starts N processes
``python -m app --worker``, each an :class:`~app.server.App` on 127.0.0.1 at
a port of its own. A websocket (one tab, one session) goes to the worker
with the fewest tabs; plain HTTP requests (the page's files) go round-robin.
The front parses nothing but the request head: after it, it copies bytes.
"""

from __future__ import annotations

import asyncio
import itertools
import shutil
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass, field

WORKER_READY = "vpp-app worker port "
"""Line a worker prints once it listens (followed by its port)."""
MAX_PORT_TRIES = 100
"""As viser: if --port is taken, the next free one up to this many."""
_CHUNK = 1 << 16


@dataclass
class Worker:
    proc: subprocess.Popen[str]
    port: int
    tabs: int = 0
    pumps: set[asyncio.Task[None]] = field(default_factory=set)

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None


def start_worker(robot: str, rate: float, lessons_host: str = "127.0.0.1", lessons_dir: str | None = None) -> Worker:
    """A worker process; returns once it listens. Its stdin is our pipe: it exits when the front does.

    Lesson pages it starts listen on ``lessons_host`` (the front's host); ``lessons_dir`` is the
    registry the workers share so that each lesson runs once.
    """
    cmd = [sys.executable, "-m", "app", "--worker", "--robot", robot, "--rate", str(rate), "--lessons-host", lessons_host]
    if lessons_dir is not None:
        cmd += ["--lessons-dir", lessons_dir]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith(WORKER_READY):
            threading.Thread(target=proc.stdout.read, daemon=True).start()  # drain the rest
            return Worker(proc, int(line[len(WORKER_READY) :]))
    proc.wait()
    raise OSError(f"vpp-app worker exited with {proc.returncode} before listening")


async def _pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    try:
        while data := await reader.read(_CHUNK):
            writer.write(data)
            await writer.drain()
    except (ConnectionError, OSError):
        pass
    finally:
        writer.close()


class Front:
    """The listening port and its workers. ``start`` returns once every worker listens."""

    def __init__(self, host: str, port: int, workers: int, robot: str = "paper", rate_hz: float = 30.0) -> None:
        self.host, self.requested_port, self.n, self.robot, self.rate = host, int(port), int(workers), robot, float(rate_hz)
        self.workers: list[Worker] = []
        self.port = 0
        self._loop = asyncio.new_event_loop()
        self._server: asyncio.Server | None = None
        self._thread: threading.Thread | None = None
        self._rr = itertools.count()
        self.lessons_dir = tempfile.mkdtemp(prefix="vpp-lessons-")

    def start(self) -> Front:
        try:
            for _ in range(self.n):
                self.workers.append(start_worker(self.robot, self.rate, self.host, self.lessons_dir))
            ready = threading.Event()
            failure: list[BaseException] = []
            self._thread = threading.Thread(target=self._serve, args=(ready, failure), name="vpp-front", daemon=True)
            self._thread.start()
            ready.wait()
            if failure:
                raise failure[0]
        except BaseException:
            self.stop()
            raise
        return self

    @property
    def url(self) -> str:
        host = "localhost" if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://{host}:{self.port}"

    def tabs(self) -> list[int]:
        """Open tabs per worker."""
        return [w.tabs for w in self.workers]

    def stop(self) -> None:
        """Close the port, drop every connection, end the workers."""
        if self._thread is not None and self._thread.is_alive():
            asyncio.run_coroutine_threadsafe(self._close(), self._loop).result(timeout=10)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=10)
        for w in self.workers:
            if w.proc.stdin is not None:
                w.proc.stdin.close()  # the worker's signal to stop
            try:
                w.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                w.proc.kill()
                w.proc.wait()
        shutil.rmtree(self.lessons_dir, ignore_errors=True)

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
        if self._server is not None:
            await self._server.wait_closed()

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), timeout=30.0)
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, asyncio.TimeoutError, ConnectionError):
            writer.close()
            return
        alive = [w for w in self.workers if w.alive] or self.workers
        is_tab = b"upgrade: websocket" in head.lower()
        worker = min(alive, key=lambda w: w.tabs) if is_tab else alive[next(self._rr) % len(alive)]
        worker.tabs += is_tab  # counted before any await: tabs connecting together must see each other
        task = asyncio.current_task()
        assert task is not None
        worker.pumps.add(task)
        try:
            up_reader, up_writer = await asyncio.open_connection("127.0.0.1", worker.port)
        except OSError:
            worker.tabs -= is_tab
            worker.pumps.discard(task)
            writer.close()
            return
        try:
            up_writer.write(head)
            await asyncio.gather(_pipe(reader, up_writer), _pipe(up_reader, writer))
        except asyncio.CancelledError:
            pass
        finally:
            worker.tabs -= is_tab
            worker.pumps.discard(task)
            writer.close()
            up_writer.close()
