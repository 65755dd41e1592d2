"""One view: the scene, the panel and the plots of one scope, published from one Session.

A scope is a ViserServer (``--shared``: every tab sees the same nodes and
widgets) or one ClientHandle (the default: a tab of its own). ``publish`` is
called by the server's ticker after the session advanced; it takes one
snapshot of the session (app.live.session.Snapshot: what this frame draws, no
reach into lanes, rings or simulations) and sends only what changed: the scene
every tick (when the shown instant moved), the time plots every PLOT_EVERY
ticks, V(x) when the live x moved by more than a pixel, the text every
READOUT_EVERY ticks.
"""

from __future__ import annotations

import time

import numpy as np
import viser
from numpy.typing import NDArray

from app.live.lane import fresh_robot, law_label
from app.live.session import Session, Snapshot, Wants
from app.page.panel import LessonMenu, Panel, PanelShows, Readouts
from app.page.plots import POINTS, WINDOW_S
from app.page.theory import Theory, mode_markdown, proven_level, readout_markdown, response_markdown, theory
from app.page.words import notice
from viewer.label_layout import Camera
from viewer.scene import TRAIL_POINTS, TRAIL_S, SceneView, framing
from viewer.viser_private import ask_camera
from vpp.laws import LAWS
from vpp.robot import Robot

X_TOL = 2e-3
"""Moves of the live x_i below this are not redrawn on the V(x) plot (a pixel or less)."""
PLOT_EVERY = 3
"""Ticks between two updates of the time plots (10 Hz at 30 Hz)."""
READOUT_EVERY = 6
"""Ticks between two updates of the status and theory text (5 Hz at 30 Hz)."""
ASK_AFTER_S = 0.5
"""After a resize of a tab's canvas, the tab is asked for its camera again this much later [s] (its first report may
carry the old size: viewer.viser_private.ask_camera)."""


class View:
    """Publishes one Session into one scope."""

    def __init__(
        self,
        scope: viser.ViserServer | viser.ClientHandle,
        session: Session,
        server: viser.ViserServer,
        lessons: LessonMenu | None = None,
        panel: PanelShows | None = None,
        readouts: Readouts | None = None,
    ) -> None:
        """``panel`` and ``readouts`` (both or neither): what stands for the panel (a shared scope whose tabs each have
        a panel of their own passes one object that reaches them all: app.page.shared) and the plots and readout it
        draws (one that every tab of a shared scope sees); by default a Panel on the scope's GUI and its own."""
        self.scope = scope
        self.server = server
        self.session = session
        self.driver: viser.ClientHandle | None = None  # shared: the tab that drives (its refusals go to it only); None: every tab
        self.scene = SceneView(scope, on_drag=self._drag)
        self.own_panel: Panel | None = None  # the panel of a tab of its own (a phone's compact x plot is in it)
        if panel is None:
            own = self.own_panel = Panel(scope.gui, session, self.notify, self.download, lessons)
            own.on_scale = self._scale  # the projector option reaches the scene's label
            panel, readouts = own, readouts or own.readouts
        if readouts is None:
            raise TypeError("a view given a panel is given the readouts it draws too")
        self.panel: PanelShows = panel
        self.readouts: Readouts = readouts
        self._revision = -1
        self._shown_t: float | None = None
        self._plotted_t: float | None = None
        self._tick = 0
        self._potential: tuple[np.ndarray, float | None] | None = None  # (x, varsigma2) last drawn on V(x)
        self.robot: Robot | None = None  # the page's own copy of the task's arm (its visual model, framing, the readout)
        self._texts: dict[str, str] = {}
        self._twin_fault: str | None = None  # the comparison's failure last shown
        self._theory: tuple[tuple[object, ...], Theory] | None = None  # (gains, Fc, |e(0)|) and what vpp said of it
        self._framed: str | None = None  # the robot the camera was framed on
        self._shape_known = False  # the tab's shape was used to frame the camera
        self._camera_reported = False  # the tab has reported its camera (so its shape) at least once
        self._pose: tuple[object, ...] | None = None  # the camera's pose last reported
        self._camera: Camera | None = None  # the camera last reported, as the label's layout reads it
        self._ask_at: float | None = None  # when to ask the tab for its camera again (after a resize)
        self._asked = False  # asked, no answer yet
        cam = getattr(scope, "camera", None)
        if cam is not None:
            cam.on_update(self._camera_report)
        self.frames = 0  # published frames (for the benchmark and tests)
        self.plot_frames = 0
        self.rebuilds = 0  # scene and plot rebuilds (robot, task, comparison changes)
        self.last_advance = time.perf_counter()  # wall clock of the session's last advance

    # ------------------------------------------------------------------ scope helpers
    def notify(self, title: str, body: str, client: viser.ClientHandle | None = None) -> None:
        """A notification to ``client``, else to the scope's tab, else (shared) to every tab."""
        targets = (
            [client] if client is not None else [self.scope] if hasattr(self.scope, "client_id") else self.server.get_clients().values()
        )
        body = notice(body)  # the page's symbols, never the code's names (app.page.words)
        for c in targets:
            c.add_notification(title, body, auto_close_seconds=8.0, color="red" if "refused" in title or "reset" in title else None)

    def download(self, client: viser.ClientHandle | None, filename: str, content: bytes) -> None:
        target = client if client is not None else self.scope
        target.send_file_download(filename, content, save_immediately=True)

    def _drag(self, anchor: NDArray[np.float64] | None) -> None:
        try:
            self.session.drag(anchor)
        except Exception as exc:  # a bad gizmo pose must not kill the callback thread
            self.notify("drag: refused", str(exc), self.driver)

    async def _camera_report(self, camera: viser.CameraHandle) -> None:
        """viser calls this on every camera message of the tab (in its event loop: no thread per report).

        A report whose pose did not change comes from a resize of the canvas, and may carry the canvas's old size
        (viewer.viser_private.ask_camera says why): the tab is asked again ASK_AFTER_S later, once."""
        wxyz, position, fov = tuple(camera.wxyz.tolist()), tuple(camera.position.tolist()), float(camera.fov)
        pose = (wxyz, position, fov)
        if self._asked:
            self._asked = False  # the answer
        elif self._camera_reported and pose == self._pose:
            self._ask_at = time.perf_counter() + ASK_AFTER_S
        self._pose = pose
        try:
            self._camera = Camera(wxyz, position, fov, float(camera.image_width), float(camera.image_height))
        except ValueError:  # a zero-sized canvas (hidden, or being resized): laid out at the next report
            self._camera = None
        self._camera_reported = True

    def _portrait(self) -> bool | None:
        """True for a tab narrower than tall (a phone), None until its first camera report (or in shared mode)."""
        cam = getattr(self.scope, "camera", None)
        if cam is None or not self._camera_reported:
            return None
        return bool(cam.image_width < cam.image_height)

    def _scale(self, scale: float) -> None:
        """The projector option: the label's scale, and the canvas's new size (the panel widened) asked for soon."""
        self.scene.set_label_scale(scale)
        self._ask_at = time.perf_counter() + ASK_AFTER_S

    def _lay_out_label(self) -> None:
        """Lay the scene's label out for the tab's camera as it last reported it (a tab of its own; shared mode keeps
        the label beside the box: each watcher has a camera of their own)."""
        if not self._camera_reported or not isinstance(self.scope, viser.ClientHandle):
            return
        if self._ask_at is not None and time.perf_counter() >= self._ask_at:
            self._ask_at, self._asked = None, True
            ask_camera(self.scope)
        if self._camera is not None:
            self.scene.lay_out(self._camera)

    def _frame_camera(self, robot: Robot, path: np.ndarray) -> None:
        eye, centre = framing(robot, path, portrait=bool(self._portrait()))
        cams = [self.scope.camera] if hasattr(self.scope, "camera") else [c.camera for c in self.server.get_clients().values()]
        if not hasattr(self.scope, "camera"):
            self.server.initial_camera.position, self.server.initial_camera.look_at = eye, centre
        for cam in cams:
            cam.up_direction = (0.0, 0.0, 1.0)
            cam.position, cam.look_at = eye, centre

    def _text(self, key: str, handle: viser.GuiMarkdownHandle, content: str) -> None:
        """Send a markdown only when its text changed."""
        if self._texts.get(key) != content:
            handle.content = content
            self._texts[key] = content

    @property
    def stale(self) -> bool:
        """True iff the session's task changed since this view last drew it (its next publish rebuilds the scene)."""
        return self._revision != self.session.revision

    # ------------------------------------------------------------------ per tick
    def publish(self, fault: str | None) -> None:
        """Send the frame: scene when the shown instant changed, plots at PLOT_EVERY, text at READOUT_EVERY."""
        if fault is not None:
            self.notify("simulation reset", fault)
        self._tick += 1
        text = self._tick % READOUT_EVERY == 0
        wants = Wants(
            revision=self._revision,
            plot=self._tick % PLOT_EVERY == 0,
            plotted_t=self._plotted_t,
            window_s=WINDOW_S,
            points=POINTS,
            trail=self.scene.wants_trail(),
            trail_s=TRAIL_S,
            trail_points=TRAIL_POINTS,
            text=text,
            shown_t=self._shown_t,
        )
        snap = self.session.snapshot(wants)
        task = snap.task
        rebuilt = task.revision != self._revision
        text = text or rebuilt
        changed = rebuilt or snap.t != self._shown_t
        # Theorem 2's proven level for the task's poses: only the readout shows it
        proven = proven_level(snap.gains, task.mp_range) if text else None
        fc = snap.fc
        key = (snap.gains, fc[0], fc[1], fc[2], task.initial_error)
        if self._theory is None or self._theory[0] != key:  # the same while no force acts
            self._theory = (key, theory(snap.gains, fc, task.initial_error))
        th = self._theory[1]
        x = snap.x
        with self.scope.atomic():
            if rebuilt:
                self._rebuild(snap)
            robot = self.robot
            assert robot is not None
            if not self._shape_known and self._portrait() is not None:  # the tab's shape is known: frame for it
                self._shape_known = True
                self.scene.phone = bool(self._portrait())  # the scene's label keeps above a phone's control sheet
                if self._portrait():
                    self._frame_camera(robot, task.path)
                    if self.own_panel is not None:  # a phone: the compact x plot beside the Push buttons
                        self.own_panel.phone_plot.show(True)
            if snap.twin_fault != self._twin_fault:  # the comparison's law failed, or a restart cleared it
                if snap.twin_fault is not None:
                    self.notify("comparison stopped", snap.twin_fault)
                self._twin_fault = snap.twin_fault
                self.scene.twin_stopped = snap.twin_fault is not None
            if changed:
                self.scene.main_label = snap.label
                self.scene.update(snap.row, snap.performance.rho_inf, snap.twin_row, snap.trail, snap.peaks, snap.twin_peaks)
                self._shown_t = snap.t
                self.frames += 1
            if snap.window is not None:
                self.readouts.plots.update(snap.window, th.force_limit, snap.twin_window, snap.marks)
                if self.own_panel is not None:
                    self.own_panel.phone_plot.update(snap.window)
                self._plotted_t = snap.t
                self.plot_frames += 1
            if changed:
                varsigma2 = None if th.d0 is None else th.d0.varsigma2
                if self._potential is None or varsigma2 != self._potential[1] or np.max(np.abs(x - self._potential[0])) > X_TOL:
                    self.readouts.plots.update_potential(x, th.d0)
                    self._potential = (x, varsigma2)
            if text:
                self._lay_out_label()
                self._readout(snap, th, x, proven, robot)

    def _rebuild(self, snap: Snapshot) -> None:
        """A new task (robot, target, loop, comparison): the arm's nodes, the path, the plots, the camera."""
        task = snap.task
        if self.robot is None or self.robot.spec.name != task.robot_name:
            self.robot = fresh_robot(task.robot_name)
        robot = self.robot
        self.scene.load_robot(robot, task.path, task.twin_label, snap.label)
        if task.twin_label != self.readouts.plots.twin:
            self.readouts.rebuild_plots(task.twin_label)
        self.panel.show_compare(snap.compare)
        if task.robot_name != self._framed:
            self._frame_camera(robot, task.path)
            self._framed = task.robot_name
        self._revision = task.revision
        self._potential = None
        self.rebuilds += 1

    def _readout(self, snap: Snapshot, th: Theory, x: np.ndarray, proven: tuple[float, float] | None, robot: Robot) -> None:
        """The status line, the run buttons, the caption, the measured response and the theory readout."""
        self.panel.show_status(snap)
        self.panel.show_playing(snap.playing, snap.span)
        self.panel.show_caption(snap)
        fault = snap.twin_fault
        stopped = {law_label(snap.compare): snap.twin_stopped_at} if snap.compare is not None and snap.twin_stopped_at is not None else {}
        why = f"  \n**The comparison stopped**: {fault}" if fault else ""
        response = mode_markdown(x) + "  \n" + response_markdown(snap.since, snap.since_t, stopped, snap.since_kind) + why
        self._text("response", self.readouts.response, response)
        theorem1 = LAWS[snap.controller].theorem1
        st = self.session.stability(snap)  # None while the bounded pool checks it: never computed on the ticker
        readout = readout_markdown(
            th, snap.gains, snap.performance, snap.controller, x, snap.control_hz, proven if theorem1 else None, robot, st
        )
        self._text("readout", self.readouts.readout, readout)
