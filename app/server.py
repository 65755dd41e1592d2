"""The app server: a viser.ViserServer, one Session + View per tab (or one shared), and a ticker.

The ticker is one thread that, RATE_HZ times a second, advances every
session by the wall-clock time since its last advance (times its speed) and
publishes its view. Pacing matters (shared/PERF.md): a loop that publishes
as fast as it can starves viser's own thread. Sessions are created on
connect and dropped on disconnect; a fault or a dead connection in one
session never stops the others.
"""

from __future__ import annotations

import logging
import threading
import time
import warnings
from typing import Any

import viser

from app.lessons_link import LessonLauncher
from app.session import Session
from app.view import View

RATE_HZ = 30.0
"""Scene and plot updates per second."""

LABEL = "vpp · prescribed performance with vanishing vector fields"

log = logging.getLogger("vpp-app")

# A tab that closes mid-frame: the ticker may publish once more before the disconnect callback drops its view.
warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection", category=UserWarning)


class App:
    """Start with :meth:`start`, stop with :meth:`stop`; ``sessions`` maps a client id (or "shared") to its Session."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8080,
        robot: str = "paper",
        shared: bool = False,
        rate_hz: float = RATE_HZ,
        lessons: LessonLauncher | None = None,
    ) -> None:
        self.host, self.port, self.robot, self.shared = host, int(port), robot, bool(shared)
        self.lessons = lessons if lessons is not None else LessonLauncher(host)
        self.period = 1.0 / float(rate_hz)
        self.views: dict[Any, View] = {}
        self._views_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.server: viser.ViserServer | None = None
        self.ticks = 0
        self.tick_seconds = 0.0  # wall time spent inside ticks (load figure)

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> App:
        Session(self.robot)  # fail early on a bad robot name, and warm the robot cache
        server = viser.ViserServer(host=self.host, port=self.port, label=LABEL, verbose=False)
        self.server = server
        server.initial_camera.position = (1.5, -1.1, 1.1)
        server.initial_camera.look_at = (0.25, 0.25, 0.35)
        server.initial_camera.up = (0.0, 0.0, 1.0)
        if self.shared:
            self._add_view("shared", server, Session(self.robot))
        else:
            server.on_client_connect(self._connect)
            server.on_client_disconnect(self._disconnect)
        self._thread = threading.Thread(target=self._run, name="vpp-ticker", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the ticker and the server (its port is free when this returns)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self.server is not None:
            self.server.stop()
        with self._views_lock:
            self.views.clear()
        self.lessons.stop()

    @property
    def url(self) -> str:
        assert self.server is not None
        host = "localhost" if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://{host}:{self.server.get_port()}"

    @property
    def sessions(self) -> dict[Any, Session]:
        with self._views_lock:
            return {key: view.session for key, view in self.views.items()}

    # ------------------------------------------------------------------ clients
    def _add_view(self, key: Any, scope: Any, session: Session) -> None:
        view = View(scope, session, self.server, self.lessons)
        with self._views_lock:
            self.views[key] = view

    def _connect(self, client: viser.ClientHandle) -> None:
        try:
            self._add_view(client.client_id, client, Session(self.robot))
        except Exception:  # a tab that closed while being built
            log.exception("building the view of client %s failed", client.client_id)

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._views_lock:
            self.views.pop(client.client_id, None)

    # ------------------------------------------------------------------ ticker
    def _run(self) -> None:
        next_tick = time.perf_counter()
        while not self._stop.is_set():
            t0 = time.perf_counter()
            with self._views_lock:
                views = list(self.views.items())
            for key, view in views:
                self._tick(key, view)
            self.ticks += 1
            self.tick_seconds += time.perf_counter() - t0
            next_tick += self.period
            delay = next_tick - time.perf_counter()
            if delay < 0.0:  # overloaded: skip the missed ticks, do not burst
                next_tick = time.perf_counter()
                delay = 0.0
            self._stop.wait(delay)

    def _tick(self, key: Any, view: View) -> None:
        now = time.perf_counter()
        try:
            fault = view.session.advance(now - view.last_advance)
            view.last_advance = now
            view.publish(fault)
        except Exception:
            log.exception("session %s failed; dropping its view", key)
            with self._views_lock:
                if self.views.get(key) is view and key != "shared":
                    self.views.pop(key, None)
