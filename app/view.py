"""One view: the scene, the panel and the plots of one scope, published from one Session.

A scope is a ViserServer (``--shared``: every tab sees the same nodes and
widgets) or one ClientHandle (the default: a tab of its own). ``publish`` is
called by the server's ticker after the session advanced; it reads the
session under its lock and sends only what changed: the scene every tick
(when the shown instant moved), the time plots every PLOT_EVERY ticks, V(x)
when the live x moved by more than a pixel, the text every READOUT_EVERY ticks.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from app import record as R
from app.lessons_link import LessonLauncher
from app.panel import Panel
from app.plots import POINTS, WINDOW_S
from app.scene import TRAIL_POINTS, TRAIL_S, SceneView, framing
from app.session import LABELS, Session
from app.theory import Theory, mode_markdown, proven_level, readout_markdown, response_markdown, theory
from vpp import theorem2
from vpp.laws import LAWS

X_TOL = 2e-3
"""Moves of the live x_i below this are not redrawn on the V(x) plot (a pixel or less)."""
PLOT_EVERY = 3
"""Ticks between two updates of the time plots (10 Hz at 30 Hz)."""
READOUT_EVERY = 6
"""Ticks between two updates of the status and theory text (5 Hz at 30 Hz)."""


def initial_error(session: Session) -> float:
    """|e(0)| of the task: the largest offset between the start pose and the start of the desired path [m] (vpp.theorem2)."""
    return float(np.max(np.abs(theorem2.initial_error(session.sim.robot, session.trajectory))))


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
        self._plotted_t: float | None = None
        self._tick = 0
        self._potential: tuple[np.ndarray, float | None] | None = None  # (x, varsigma2) last drawn on V(x)
        self._eigen: tuple[int, tuple[float, float], float] | None = None  # (task revision, Mp eigenvalue range, |e(0)|)
        self._texts: dict[str, str] = {}
        self._twin_fault: str | None = None  # the comparison's failure last shown
        self._theory: tuple[tuple[Any, ...], Theory] | None = None  # (gains, Fc, |e(0)|) and what vpp said of it
        self._framed: str | None = None  # the robot the camera was framed on
        self._shape_known = False  # the tab's first camera report was seen
        self.frames = 0  # published frames (for the benchmark and tests)
        self.plot_frames = 0
        self.rebuilds = 0  # scene and plot rebuilds (robot, task, comparison changes)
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

    def _portrait(self) -> bool | None:
        """True for a tab narrower than tall (a phone), None until its first camera report (or in shared mode)."""
        cam = getattr(self.scope, "camera", None)
        if cam is None or cam._state.update_timestamp == 0.0:
            return None
        return bool(cam.image_width < cam.image_height)

    def _frame_camera(self, robot: Any, path: Any) -> None:
        eye, centre = framing(robot, path, portrait=bool(self._portrait()))
        cams = [self.scope.camera] if hasattr(self.scope, "camera") else [c.camera for c in self.server.get_clients().values()]
        if not hasattr(self.scope, "camera"):
            self.server.initial_camera.position, self.server.initial_camera.look_at = eye, centre
        for cam in cams:
            cam.up_direction = (0.0, 0.0, 1.0)
            cam.position, cam.look_at = eye, centre

    def _text(self, key: str, handle: Any, content: str) -> None:
        """Send a markdown only when its text changed."""
        if self._texts.get(key) != content:
            handle.content = content
            self._texts[key] = content

    def _task(self, s: Session) -> None:
        """The task's Mp eigenvalue range and |e(0)|, computed again only when the task was rebuilt."""
        if self._eigen is None or self._eigen[0] != s.revision:
            self._eigen = (s.revision, theorem2.mp_eigen_range(s.sim.robot, s.trajectory), initial_error(s))

    # ------------------------------------------------------------------ per tick
    def publish(self, fault: str | None) -> None:
        """Send the frame: scene when the shown instant changed, plots at PLOT_EVERY, text at READOUT_EVERY."""
        s = self.session
        if fault is not None:
            self.notify("simulation reset", fault)
        self._tick += 1
        with s.lock:
            rebuilt = s.revision != self._revision
            if rebuilt:
                robot, path, revision = s.sim.robot, s.path(), s.revision
            twin = s.twin
            row = s.shown_row()
            twin_row = s.shown_row(twin) if twin is not None else None
            t = float(row[R.T])
            changed = rebuilt or t != self._shown_t
            # the time plots at PLOT_EVERY, and at once for a paused (or scrubbed) instant not yet drawn
            plot = (rebuilt or t != self._plotted_t) and (rebuilt or self._tick % PLOT_EVERY == 0 or not s.playing)
            window = s.ring.window(t, WINDOW_S, POINTS) if plot else None
            twin_window = twin.ring.sample(window.t) if (window is not None and twin is not None) else None
            trail = s.ring.trail(t, TRAIL_S, TRAIL_POINTS) if changed and self.scene.wants_trail() else None
            gains, perf, controller = s.gains, s.performance, s.controller_name
            playing, speed, control_hz = s.playing, s.speed, s.control_hz
            text = self._tick % READOUT_EVERY == 0 or rebuilt
            since = s.since_disturbance() if text else []
            since_t, scenario, compare, twin_fault = s.last_disturbance_t, s.scenario, s.compare, s.twin_fault
            # where a failed comparison's figures end (read under the lock, shown with the readout)
            stopped = {twin.label: float(twin.sim.t)} if text and twin is not None and twin_fault is not None else {}
            self._task(s)
            assert self._eigen is not None
            e0 = self._eigen[2]
            # Theorem 2's proven level for the task's poses: only the readout shows it
            proven = proven_level(gains, self._eigen[1]) if text else math.nan
        fc = row[R.FC : R.FC + 3]
        key = (gains, fc[0], fc[1], fc[2], e0)
        if self._theory is None or self._theory[0] != key:  # the same while no force acts
            self._theory = (key, theory(gains, fc, e0))
        th = self._theory[1]
        x = (row[R.P : R.P + 3] - row[R.PD : R.PD + 3]) / row[R.RHO]
        with self.scope.atomic():
            if rebuilt:
                twin_label = LABELS[twin.controller_name] if twin is not None else None
                self.scene.load_robot(robot, path, twin_label, LABELS[controller])
                if twin_label != self.panel.plots.twin:
                    self.panel.rebuild_plots(twin_label)
                self.panel.show_compare(compare)
                if robot.spec.name != self._framed:
                    self._frame_camera(robot, path)
                    self._framed = robot.spec.name
                self._revision = revision
                self._potential = None
                self.rebuilds += 1
            if not self._shape_known and self._portrait() is not None:  # the tab's shape is known: frame for it
                self._shape_known = True
                if self._portrait():
                    self._frame_camera(s.sim.robot, s.path())
            if twin_fault != self._twin_fault:  # the comparison's law failed, or a restart cleared it
                if twin_fault is not None:
                    self.notify("comparison stopped", twin_fault)
                self._twin_fault = twin_fault
                self.scene.twin_stopped = twin_fault is not None
            if changed:
                self.scene.main_label = LABELS[controller]
                self.scene.update(row, perf.rho_inf, twin_row, trail)
                self._shown_t = t
                self.frames += 1
            if window is not None:
                self.panel.plots.update(window, th.force_limit, twin_window)
                self._plotted_t = t
                self.plot_frames += 1
            if changed:
                varsigma2 = None if th.d0 is None else th.d0.varsigma2
                if self._potential is None or varsigma2 != self._potential[1] or np.max(np.abs(x - self._potential[0])) > X_TOL:
                    self.panel.plots.update_potential(x, th.d0)
                    self._potential = (x, varsigma2)
            if text:
                self.panel.show_status(t, playing, speed, controller, compare)
                self.panel.show_playing()
                self.panel.show_caption(scenario)
                why = f"  \n**The comparison stopped**: {twin_fault}" if twin_fault else ""
                self._text("response", self.panel.response, mode_markdown(x) + "  \n" + response_markdown(since, since_t, stopped) + why)
                self._text(
                    "readout",
                    self.panel.readout,
                    readout_markdown(
                        th, gains, perf, controller, np.asarray(x), control_hz, proven if LAWS[controller].theorem1 else None, s.sim.robot
                    ),
                )
