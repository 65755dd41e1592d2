"""The app's link to the lessons: start a lesson's page on demand and hand out its URL.

Each lesson (``lessons.catalog()``) is its own viser page, served by
``python -m lessons.lNN_name --host H --port P``. The launcher starts one the
first time somebody asks for it, on a free port of the app's host, and reuses
it afterwards. Launchers sharing a registry directory (a port file per
lesson, under a file lock) never start the same lesson twice. A launcher
stops the pages it started when the app stops, and a page never outlives
the process that started it (Linux: the kernel kills it when its parent
dies, even by ``kill -9``; the pages are started from one long-lived thread,
since that signal follows the thread that forked: app.serve.processes).

Under ``vpp-app`` the front owns the launcher and serves lesson n's page
under ``/lessons/n/`` of the app's one port; the workers' menus only link
there (:class:`LessonLinks`). A page is started as
``python -m app.serve.lessons lessons.lNN_name --host H --port P``: the
lesson's own main, with its viser server under app.serve.guard (what a tab may
send, and how fast), as the app's.
"""

from __future__ import annotations

import fcntl
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from app.serve.hosts import every_interface, link_host, local_host
from app.serve.processes import spawn

START_TIMEOUT_S = 60.0
"""How long a lesson page may take to start listening."""
ROUTE = "/lessons/"
"""Path under which the front serves lesson pages: ROUTE + "3/" is lesson 3."""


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


class LessonLauncher(LessonCatalog):
    """Start lesson pages on demand; ``open(n)`` returns the URL of lesson n."""

    def __init__(self, host: str = "127.0.0.1", registry: str | Path | None = None) -> None:
        super().__init__()
        self.host = host
        self._own_registry = registry is None
        self.registry = Path(registry) if registry is not None else Path(tempfile.mkdtemp(prefix="vpp-lessons-"))
        self.registry.mkdir(parents=True, exist_ok=True)
        self._procs: list[subprocess.Popen[bytes]] = []
        self._lock = threading.Lock()  # one lesson start at a time
        self._plock = threading.Lock()  # the list of started pages
        self._started: dict[int, subprocess.Popen[bytes]] = {}  # lesson -> the page this launcher started
        self._ports: dict[int, int] = {}  # lesson -> the port of the page this launcher started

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
        """Lesson -> pid of each page this launcher started that still runs."""
        with self._plock:
            return {n: p.pid for n, p in self._started.items() if p.poll() is None}

    def ports(self) -> dict[int, int]:
        """Lesson -> port of each page this launcher started that still runs (and listens by now)."""
        with self._plock:
            return {n: self._ports[n] for n, p in self._started.items() if p.poll() is None and n in self._ports}

    def stop_one(self, n: int) -> bool:
        """Stop lesson n's page if this launcher started it and it runs (blocks until it exited); True if it did."""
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
        """Stop the lesson pages this launcher started (their ports are free when it returns)."""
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


def run_guarded(argv: list[str]) -> int:
    """``python -m app.serve.lessons MODULE ARGS...``: run lesson MODULE's main with every viser server it makes guarded."""
    import runpy

    from app import viser_private
    from app.serve import guard

    viser_private.on_every_new_server(guard.guard)
    module, sys.argv = argv[0], argv
    try:
        runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        return int(exc.code or 0) if not isinstance(exc.code, str) else 1
    return 0


if __name__ == "__main__":
    raise SystemExit(run_guarded(sys.argv[1:]))
