"""One view: the scene, the panel and the plots of one scope, published from one Session.

A scope is a ViserServer (``--shared``: every tab sees the same nodes and
widgets) or one ClientHandle (the default: a tab of its own). ``publish`` is
called by the server's ticker after the session advanced; it reads the
session under its lock and sends only what changed.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from app import record as R
from app.lessons_link import LessonLauncher
from app.panel import Panel
from app.plots import POINTS, WINDOW_S
from app.scene import SceneView
from app.session import Session
from app.theory import readout_markdown, theory

X_TOL = 2e-3
"""Moves of the live x_i below this are not redrawn on the V(x) plot (a pixel or less)."""
READOUT_EVERY = 6
"""Ticks between two updates of the status and theory text (5 Hz at 30 Hz)."""


def initial_error(session: Session) -> float:
    """|e(0)| of the task: the largest offset between the start pose and the start of the desired path [m]."""
    spec = session.sim.robot.spec
    return max(abs(a - b) for a, b in zip(spec.start, session.sim.trajectory(0.0)[0], strict=True))


class View:
    """Publishes one Session into one scope."""

    def __init__(self, scope: Any, session: Session, server: Any, lessons: LessonLauncher | None = None) -> None:
        self.scope = scope
        self.server = server
        self.session = session
        self.scene = SceneView(scope, on_drag=self._drag)
        self.panel = Panel(scope.gui, session, self.notify, self.download, lessons)
        self._revision = -1
        self._shown_t: float | None = None
        self._tick = 0
        self._potential: tuple[np.ndarray, float | None] | None = None  # (x, varsigma2) last drawn on V(x)
        self.frames = 0  # published frames (for the benchmark and tests)
        self.last_advance = time.perf_counter()  # wall clock of the session's last advance

    # ------------------------------------------------------------------ scope helpers
    def notify(self, title: str, body: str, client: Any = None) -> None:
        """A notification to ``client``, else to the scope's tab, else (shared) to every tab."""
        targets = (
            [client] if client is not None else [self.scope] if hasattr(self.scope, "client_id") else self.server.get_clients().values()
        )
        for c in targets:
            c.add_notification(title, body, auto_close_seconds=8.0, color="red" if "refused" in title or "reset" in title else None)

    def download(self, client: Any, filename: str, content: bytes) -> None:
        target = client if client is not None else self.scope
        target.send_file_download(filename, content, save_immediately=True)

    def _drag(self, anchor: Any) -> None:
        try:
            self.session.drag(anchor)
        except Exception as exc:  # a bad gizmo pose must not kill the callback thread
            self.notify("drag: refused", str(exc))

    # ------------------------------------------------------------------ per tick
    def publish(self, fault: str | None) -> None:
        """Send the frame: scene and plots when the shown instant changed, text every READOUT_EVERY ticks."""
        s = self.session
        if fault is not None:
            self.notify("simulation reset", fault)
        with s.lock:
            rebuilt = s.revision != self._revision
            if rebuilt:
                robot, path, revision = s.sim.robot, s.path(), s.revision
            row = s.shown_row()
            t = float(row[R.T])
            changed = rebuilt or t != self._shown_t
            window = s.ring.window(t, WINDOW_S, POINTS) if changed else None
            gains, perf, controller = s.gains, s.performance, s.controller_name
            playing, speed, control_hz = s.playing, s.speed, s.control_hz
            e0 = initial_error(s)
        self._tick += 1
        fc = row[R.FC : R.FC + 3]
        th = theory(gains, fc, e0)
        x = (row[R.P : R.P + 3] - row[R.PD : R.PD + 3]) / row[R.RHO]
        with self.scope.atomic():
            if rebuilt:
                self.scene.load_robot(robot, path)
                self._revision = revision
            if changed:
                assert window is not None
                self.scene.update(row)
                self.panel.plots.update(window, th.force_limit)
                varsigma2 = None if th.d0 is None else th.d0.varsigma2
                if rebuilt or self._potential is None or varsigma2 != self._potential[1] or np.max(np.abs(x - self._potential[0])) > X_TOL:
                    self.panel.plots.update_potential(x, th.d0)
                    self._potential = (x, varsigma2)
                self._shown_t = t
                self.frames += 1
            if self._tick % READOUT_EVERY == 0 or rebuilt:
                self.panel.show_status(t, playing, speed, controller)
                self.panel.readout.content = readout_markdown(th, gains, perf, controller, np.asarray(x), control_hz)
