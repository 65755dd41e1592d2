"""The lesson pages a server runs: started on demand, at most a few at once, stopped when idle.

Each lesson (``lessons.catalog()``) is its own viser page, started as
``python -m app.serve.lessons lessons.lNN_name --host H --port P`` (its own
main, its viser server guarded: app.serve.lessons.run_guarded) the first time
somebody asks for it, on a free port of the pool's host, and reused
afterwards. Pools sharing a registry directory (a port file per lesson, under
a file lock) never start the same lesson twice. A page never outlives the
process that started it (it ends when its lifeline pipe to its parent closes,
even after a ``kill -9`` of the parent: app.serve.processes), and
:meth:`LessonPool.stop` stops every page the pool started.

Under the front (app.serve.front) the pool also keeps, per lesson, when it was
last used and how many requests it serves now: at most ``max_lessons`` pages
run at once (:meth:`LessonPool.claim` stops the least recently used idle one
for a new one), and :meth:`LessonPool.stop_idle` stops a page without a
request for ``idle_s``. A page is idle when no request is in flight and no
tab is open on it: a tab is a tab, however quietly it is read (a page with an
open tab is never stopped, for room or for idleness).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import fcntl
import logging
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from app.serve.hosts import every_interface, link_host, local_host
from app.serve.lessons import LessonCatalog
from app.serve.processes import spawn

START_TIMEOUT_S = 60.0
"""How long a lesson page may take to start listening."""
MAX_LESSONS = 3
"""Lesson pages running at once under the front, by default."""
LESSON_IDLE_S = 600.0
"""A lesson page without a request for this long is stopped under the front, by default [s]."""
TAB_IDLE_S = 30.0
"""A lesson page whose open tabs have sent nothing for this long gives way to another lesson's page [s]."""

log = logging.getLogger("vpp-app")


def listening(host: str, port: int) -> bool:
    """True iff something accepts TCP connections on (host, port)."""
    try:
        with socket.create_connection((local_host(host), port), timeout=0.5):
            return True
    except OSError:
        return False


def _free_port(host: str) -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("0.0.0.0" if every_interface(host) else host, 0))
        return int(s.getsockname()[1])


class LessonPool(LessonCatalog):
    """Lesson pages on demand; ``open(n)`` returns the URL of lesson n, ``port(n)`` its port.

    ``on_stopped(n)`` is called when the pool stops lesson n's page to make room or for idleness.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        registry: str | Path | None = None,
        max_lessons: int = MAX_LESSONS,
        idle_s: float = LESSON_IDLE_S,
        on_stopped: Callable[[int], None] | None = None,
    ) -> None:
        super().__init__()
        self.host = host
        self.max_lessons, self.idle_s = max(1, int(max_lessons)), float(idle_s)
        self.on_stopped = on_stopped
        self._own_registry = registry is None
        self.registry = Path(registry) if registry is not None else Path(tempfile.mkdtemp(prefix="vpp-lessons-"))
        self.registry.mkdir(parents=True, exist_ok=True)
        self._procs: list[subprocess.Popen[bytes]] = []
        self._lock = threading.Lock()  # one lesson start at a time
        self._plock = threading.Lock()  # the list of started pages
        self._started: dict[int, subprocess.Popen[bytes]] = {}  # lesson -> the page this pool started
        self._ports: dict[int, int] = {}  # lesson -> the port of the page this pool started
        self._used: dict[int, float] = {}  # lesson -> monotonic time of its last request
        self._starting: set[int] = set()  # lessons whose page a request is starting
        self._busy: collections.Counter[int] = collections.Counter()  # lesson -> requests being served (tabs too)
        self._tabs: collections.Counter[int] = collections.Counter()  # lesson -> its open tabs (websockets)
        self._heard: dict[int, float] = {}  # lesson -> monotonic time of its last request or tab message

    # ------------------------------------------------------------------ processes and ports
    def url(self, port: int) -> str:
        return f"http://{link_host(self.host)}:{port}"

    def open(self, n: int) -> str:
        """The URL of lesson n's page, starting it if nobody has (blocks until it listens)."""
        return self.url(self.port(n))

    def port(self, n: int) -> int:
        """The port of lesson n's page, starting it if nobody has (blocks until it listens)."""
        self.known(n)
        with self._lock, open(self.registry / "lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            record = self.registry / f"lesson-{n}.port"
            mine = self._started.get(n)
            if record.exists() and (mine is None or mine.poll() is None):  # a page that exited may hold its port a moment
                port = int(record.read_text() or 0)
                if port and listening(self.host, port):
                    return port
            port = _free_port(self.host)
            cmd = [sys.executable, "-m", "app.serve.lessons", str(self.lessons[n]["module"]), "--host", self.host, "--port", str(port)]
            proc = spawn(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            with self._plock:
                self._procs.append(proc)
                self._started[n] = proc
            deadline = time.monotonic() + START_TIMEOUT_S
            while not listening(self.host, port):
                if proc.poll() is not None:
                    raise RuntimeError(f"lesson {n}'s page exited with code {proc.returncode} before listening")
                if time.monotonic() > deadline:
                    proc.kill()
                    raise RuntimeError(f"lesson {n}'s page did not start within {START_TIMEOUT_S:g} s")
                time.sleep(0.1)
            record.write_text(str(port))
            with self._plock:
                self._ports[n] = port
            return port

    def running(self) -> dict[int, int]:
        """Lesson -> pid of each page this pool started that still runs."""
        with self._plock:
            return {n: p.pid for n, p in self._started.items() if p.poll() is None}

    def ports(self) -> dict[int, int]:
        """Lesson -> port of each page this pool started that still runs (and listens by now)."""
        with self._plock:
            return {n: self._ports[n] for n, p in self._started.items() if p.poll() is None and n in self._ports}

    def stop_one(self, n: int) -> bool:
        """Stop lesson n's page if this pool started it and it runs (blocks until it exited); True if it did."""
        with self._plock:
            proc = self._started.pop(n, None)
            self._ports.pop(n, None)
        if proc is None or proc.poll() is not None:
            return False
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:  # a stopped (SIGSTOP) or hung page
            proc.kill()
            proc.wait()
        (self.registry / f"lesson-{n}.port").unlink(missing_ok=True)
        return True

    def reap(self) -> int:
        """Forget the pages that exited (collecting their exit status); how many still run."""
        with self._plock:
            self._procs = [p for p in self._procs if p.poll() is None]
            return len(self._procs)

    def stop(self) -> None:
        """Stop the lesson pages this pool started (their ports are free when it returns)."""
        for proc in self._procs:
            if proc.poll() is None:
                proc.terminate()
        for proc in self._procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        self._procs.clear()
        if self._own_registry:
            shutil.rmtree(self.registry, ignore_errors=True)

    # ------------------------------------------------------------------ use: least recently used, idle
    @contextlib.contextmanager
    def use(self, n: int, tab: bool = False) -> Iterator[None]:
        """While a request for lesson n is served (``tab``: a websocket, else a page's file): its page is used at both
        ends; busy while a file is served, or while a tab is open that has sent a message lately (:meth:`idle`)."""
        self._used[n] = self._heard[n] = time.monotonic()
        self._busy[n] += 1
        self._tabs[n] += tab
        try:
            yield
        finally:
            self._used[n] = time.monotonic()
            self._busy[n] -= 1
            self._tabs[n] -= tab

    def heard(self, n: int) -> None:
        """A tab of lesson n sent a message (app.serve.relay)."""
        self._used[n] = self._heard[n] = time.monotonic()

    def idle(self, n: int, quiet_s: float) -> bool:
        """No request of lesson n in flight, no tab open on it, and no start (``quiet_s`` is kept for callers: a
        reader's tab that sends nothing for any time keeps its page)."""
        return n not in self._starting and self._busy[n] == 0

    def starting(self) -> set[int]:
        """The lessons whose page a request is starting."""
        return set(self._starting)

    async def claim(self, n: int) -> bool:
        """Make room for lesson n's page: stop the least recently used one without a request, not starting; False if
        there is none. A page that is to start is claimed before any await (the caller releases it: :meth:`release`)."""
        running = set(self.running())
        if n in running or n in self._starting:
            return True
        if len(running | self._starting) >= self.max_lessons:
            idle = [m for m in running - self._starting if self.idle(m, TAB_IDLE_S)]
            if not idle:
                return False
            victim = min(idle, key=lambda m: self._used.get(m, 0.0))
            self._starting.add(n)
            log.info("lesson %d: its page is stopped to make room for lesson %d (at most %d at once)", victim, n, self.max_lessons)
            await asyncio.get_running_loop().run_in_executor(None, self.stop_one, victim)
            self._stopped(victim)
            return True
        self._starting.add(n)
        return True

    def release(self, n: int) -> None:
        """Lesson n's start (claimed by :meth:`claim`) is over, started or not."""
        self._starting.discard(n)

    def stop_idle(self) -> None:
        """Stop the pages without a request for ``idle_s`` (started again on their next request)."""
        now = time.monotonic()
        for n in self.running():
            if self.idle(n, self.idle_s) and now - self._used.get(n, now) > self.idle_s:
                log.info("lesson %d: no tab for %.0f s; its page is stopped (started again on its next request)", n, self.idle_s)
                self.stop_one(n)
                self._stopped(n)

    def _stopped(self, n: int) -> None:
        if self.on_stopped is not None:
            self.on_stopped(n)
