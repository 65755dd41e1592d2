"""A lesson's live page: one viser server, and for every browser tab its own widgets, plots, arm and computations.

A lesson module defines NUMBER, TITLE, MARKDOWN (a file name next to it), ``check() -> list[str]`` (raises
:class:`CheckFailed`), ``build(page)`` (adds its widgets to a :class:`Page`) and, optionally, ``EXERCISES``
(lessons.exercises); it imports what it uses from lessons.kit, the lessons' public kit. ``build`` runs once per
tab, when the tab connects (viser's per-client GUI and scene, as the demonstrator's tabs): student A's slider is
never student B's. A tab's computations run in its own worker threads,
one at a time per tab (they share the tab's Robot), at most COMPUTE_SLOTS at once in the process, never in viser's
event loop: a tab that starts lesson 7's bisections slows no other tab's widgets. The terminal side
(``--check``, ``--exercises``, ``--answer``) is lessons._cli's, which imports this module (never the other way).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from importlib import resources
from types import ModuleType
from typing import Any

import numpy as np
import viser
import viser.uplot as uplot

from lessons._text import live_links, render_html, source
from lessons.exercises import Exercise, verdict
from viewer.scene import plain_lighting
from viewer.style import configure, style_html
from viewer.words import symbols

__all__ = ["Page", "LessonServer", "ServerFactory", "plain_server", "start_page", "markdown_text", "downsample"]

COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#7f7f7f")
MAX_POINTS = 600
"""Plots are downsampled to at most this many points (each update is sent to the tab)."""
COMPUTE_SLOTS = max(2, os.cpu_count() or 2)
"""Computations running at once in one lesson process, over all its tabs (the rest wait their turn)."""
HOME = "/"
"""The demonstrator, where every lesson page links back to (the front serves it at /)."""
_slots = threading.BoundedSemaphore(COMPUTE_SLOTS)


def markdown_text(module: ModuleType) -> str:
    """The lesson's Markdown, read as package data next to its module."""
    return resources.files("lessons").joinpath(module.MARKDOWN).read_text(encoding="utf-8")


def downsample(n: int, max_points: int = MAX_POINTS) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / max_points))))


class Readout:
    """A Markdown handle whose ``content`` is shown with the texts' symbols (viewer.words.symbols); everything
    else is the handle's."""

    def __init__(self, handle: Any) -> None:
        object.__setattr__(self, "_handle", handle)

    @property
    def content(self) -> str:
        return str(self._handle.content)

    @content.setter
    def content(self, text: str) -> None:
        self._handle.content = symbols(text)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._handle, name)

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "content":
            object.__setattr__(self, name, value)
        else:
            setattr(self._handle, name, value)


class LivePlot:
    """A uPlot chart in a tab's control panel; ``update(x, *ys)`` replaces its data (downsampled)."""

    def __init__(self, gui: Any, title: str, labels: Sequence[str], x_label: str = "t [s]", height: int = 220) -> None:
        series = [uplot.Series(label=x_label)]
        for i, lab in enumerate(labels):
            series.append(uplot.Series(label=symbols(lab), stroke=COLORS[i % len(COLORS)], width=1.5))
        self.n = len(labels)
        empty = tuple(np.zeros(2) for _ in range(self.n + 1))
        self.handle = gui.add_uplot(
            data=empty,
            series=tuple(series),
            title=symbols(title),
            scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(auto=True)},
            legend=uplot.Legend(show=True),
            aspect=1.6,
            height=height,
        )

    def update(self, x: np.ndarray, *ys: np.ndarray) -> None:
        if len(ys) != self.n:
            raise ValueError(f"plot has {self.n} series, got {len(ys)}")
        sl = downsample(len(x))
        data = [np.asarray(x, dtype=float)[sl]]
        finite: list[np.ndarray] = []
        for y in ys:
            y = np.asarray(y, dtype=float)[sl]
            data.append(np.where(np.isfinite(y), y, np.nan))
            finite.append(y[np.isfinite(y)])
        # uPlot's auto-range does not skip NaN (a gap, e.g. where a law is undefined): set the y range here
        vals = np.concatenate(finite) if finite else np.zeros(0)
        lo, hi = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 1.0)
        pad = 0.05 * (hi - lo) if hi > lo else max(1e-12, 0.05 * abs(hi)) + 1e-12
        self.handle.scales = {"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(auto=False, range=(lo - pad, hi + pad))}
        self.handle.data = tuple(data)


class Worker:
    """Runs ``fn`` in one background thread whenever requested; requests made while it runs coalesce.

    So a dragged slider triggers at most one recomputation at a time and always ends with one for its final value
    (no busy loop, no queue). ``lock``: the tab's (one computation at a time per tab); a run also takes one of the
    process's COMPUTE_SLOTS.
    """

    def __init__(self, fn: Callable[[], None], on_error: Callable[[BaseException], None], lock: threading.Lock | None = None) -> None:
        self.fn = fn
        self.on_error = on_error
        self.lock = lock if lock is not None else threading.Lock()
        self.runs = 0
        self._event = threading.Event()
        self._stop = False
        self._thread = threading.Thread(target=self._loop, daemon=True, name="lesson-worker")
        self._thread.start()

    def request(self, *_: object) -> None:
        self._event.set()

    def _loop(self) -> None:
        while True:
            self._event.wait()
            if self._stop:
                return
            self._event.clear()
            try:
                with self.lock, _slots:
                    if self._stop:
                        return
                    self.fn()
            except Exception as exc:  # shown on the tab, the page keeps serving
                if not self._stop:
                    self.on_error(exc)
            self.runs += 1
            time.sleep(0.05)  # pace: at most ~20 recomputations per second

    def stop(self, wait: float = 5.0) -> None:
        self._stop = True
        self._event.set()
        if wait > 0 and threading.current_thread() is not self._thread:
            self._thread.join(timeout=wait)


class TabServer:
    """What a lesson's ``build`` reaches as ``page.server``: this tab's scene and GUI, and the page's initial camera
    (one for every tab: a lesson sets the same view each time)."""

    def __init__(self, server: viser.ViserServer, client: viser.ClientHandle) -> None:
        self.scene = client.scene
        self.gui = client.gui
        self.initial_camera = server.initial_camera
        self._server = server

    def get_port(self) -> int:
        return int(self._server.get_port())


class ArmView:
    """The robot in a tab's scene, replaying a run at 30 Hz: the app's arm (viewer.arm.ScopedVisualizer, Pinocchio's
    ViserVisualizer with its joints nested as the kinematic tree and only moved poses sent)."""

    FPS = 30.0

    def __init__(self, tab: TabServer, robot: Any) -> None:
        import pinocchio as pin

        from viewer.arm import ScopedVisualizer

        self.viz = ScopedVisualizer(robot.model, pin.GeometryModel(), robot.visual_model)
        self.viz.initViewer(tab)  # it only uses .scene: this tab's
        self.viz.loadViewerModel(rootNodeName="/arm")
        tab.initial_camera.position = (1.6, 1.2, 1.1)
        tab.initial_camera.look_at = (0.3, 0.3, 0.35)
        self._lock = threading.Lock()
        self._t = np.zeros(1)
        self._q = np.zeros((1, robot.model.nq))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def show(self, q: np.ndarray) -> None:
        """Hold one configuration (stops the replay)."""
        with self._lock:
            self._t = np.zeros(1)
            self._q = np.asarray(q, dtype=float)[None, :]
        self.viz.display(np.asarray(q, dtype=float))

    def play(self, t: np.ndarray, q: np.ndarray) -> None:
        """Replay the run (t (N,), q (N, nq)) in a loop at real time while the tab is open."""
        with self._lock:
            self._t = np.asarray(t, dtype=float)
            self._q = np.asarray(q, dtype=float)
        if self._thread is None:
            self._thread = threading.Thread(target=self._loop, daemon=True, name="lesson-arm")
            self._thread.start()

    def _loop(self) -> None:
        start = time.perf_counter()
        while not self._stop.wait(1.0 / self.FPS):
            with self._lock:
                t, q = self._t, self._q
            if t.size < 2:
                continue
            span = float(t[-1] - t[0]) + 1.0  # a 1 s pause at the end of each replay
            now = (time.perf_counter() - start) % span + float(t[0])
            i = min(int(np.searchsorted(t, now)), t.size - 1)
            try:
                self.viz.display(q[i])
            except Exception:  # the tab closed between two frames
                return

    def stop(self, wait: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None and wait > 0:
            self._thread.join(timeout=wait)


def _linked_text(path: str, site_url: str | None) -> str:
    found = source(path)
    return live_links(found.read_text(encoding="utf-8"), path, site_url) if found is not None else ""


class Page:
    """One browser tab of a lesson's page: its text in a panel docked left (with a link back to the demonstrator and,
    when no site is given, the glossary, the model and the tutorial's README as tabs of that panel), its widgets in the control panel on
    the right, its exercises at the end."""

    def __init__(self, module: ModuleType, server: viser.ViserServer, client: viser.ClientHandle, site_url: str | None = None) -> None:
        self.module = module
        self.client = client
        self.server = TabServer(server, client)
        self.scene = client.scene
        gui = self.gui = client.gui
        configure(gui, control_width="large")  # viser's theme (viewer.style.THEME: contrast, no logo image)
        gui.set_panel_label(title := f"Lesson {module.NUMBER}: {module.TITLE}")
        self.text_panel = gui.add_panel()
        home = f'<p class="home"><a href="{HOME}" target="_top">← vpp: the live demonstrator</a></p>'
        with self.text_panel.add_tab(f"Lesson {module.NUMBER}"):
            self.text = gui.add_html(home + render_html(live_links(markdown_text(module), f"lessons/{module.MARKDOWN}", site_url)))
        if not site_url:  # the texts the lesson links, where the learner can read them without a server of their own
            for label, path in (("Glossary", "lessons/GLOSSARY.md"), ("Model", "docs/model.md"), ("About", "lessons/README.md")):
                if text := _linked_text(path, site_url):
                    with self.text_panel.add_tab(label):
                        gui.add_html(render_html(text))
        self.text_panel.dock_left()
        self.text_panel.set_width(480)
        gui.main_panel.dock_right()
        self.style = gui.add_html(style_html(title))  # the demonstrator's phone layout and touch targets (viewer.style)
        self.status = gui.add_markdown("")
        self._workers: list[Worker] = []
        self._arms: list[ArmView] = []
        # one computation at a time per tab: its workers share its Robot (Pinocchio model + data are not thread-safe)
        self._compute_lock = threading.Lock()
        self.verdicts: dict[str, Any] = {}

    @property
    def port(self) -> int:
        return self.server.get_port()

    @contextmanager
    def folder(self, label: str) -> Iterator[None]:
        with self.gui.add_folder(symbols(label)):
            yield

    def plot(self, title: str, labels: Sequence[str], x_label: str = "t [s]", height: int = 220) -> LivePlot:
        return LivePlot(self.gui, title, labels, x_label, height)

    def readout(self, text: str = "") -> Any:
        """A Markdown element for computed numbers; what is set as its ``content`` is shown with the texts'
        symbols (viewer.words: "Delta <= pi k/4" reads "Δ ≤ π k/4")."""
        return Readout(self.gui.add_markdown(symbols(text)))

    def recompute(self, fn: Callable[[], None], widgets: Sequence[Any] = (), run_now: bool = True) -> Worker:
        """Run fn now (in the worker, unless not run_now) and again whenever one of the widgets changes."""

        def guarded() -> None:
            fn()
            if self.status.content:
                self.status.content = ""

        w = Worker(guarded, self._show_error, self._compute_lock)
        self._workers.append(w)
        for widget in widgets:
            widget.on_update(w.request)
        if run_now:
            w.request()
        return w

    def arm(self, robot: Any) -> ArmView:
        a = ArmView(self.server, robot)
        self._arms.append(a)
        return a

    def exercises(self, exercises: Sequence[Exercise]) -> None:
        """One answer box per exercise (its question, a text box, a Check button, the verdict), graded by lessons.exercises."""
        if not exercises:
            return
        with self.folder("Exercises (answers checked here)"):
            for i, ex in enumerate(exercises, 1):
                self.gui.add_markdown(f"**Exercise {i}.** {ex.question}")  # ex.key is the code's name for it
                box = self.gui.add_text(f"answer{' [' + ex.unit + ']' if ex.unit else ''}", initial_value="")
                button = self.gui.add_button("Check")
                shown = self.verdicts[ex.key] = self.gui.add_markdown("")

                def grade(_: object, ex: Exercise = ex, box: Any = box, shown: Any = shown) -> None:
                    said = verdict(ex, box.value)
                    shown.content = ("✓ " if said.startswith("right") else "✗ ") + symbols(said)

                button.on_click(grade)
                box.on_update(grade)

    def _show_error(self, exc: BaseException) -> None:
        self.status.content = f"**{type(exc).__name__}:** {exc}"

    def stop(self, wait: float = 5.0) -> None:
        for w in self._workers:
            w.stop(wait)
        for a in self._arms:
            a.stop(wait)


ServerFactory = Callable[[str, int], viser.ViserServer]
"""Makes a lesson page's viser server from (host, port): :func:`plain_server`, or one of the caller's (the app's
installs its guard on the server it makes, app.serve.lessons)."""


def plain_server(host: str, port: int) -> viser.ViserServer:
    """A viser server as viser makes it (quiet): the lesson's own command line serves with this."""
    return viser.ViserServer(host=host, port=port, verbose=False)


class LessonServer:
    """A lesson's viser server (``server_factory(host, port)``'s): a :class:`Page` built for every tab that connects,
    stopped when it leaves."""

    def __init__(
        self,
        module: ModuleType,
        host: str = "127.0.0.1",
        port: int = 8080,
        site_url: str | None = None,
        server_factory: ServerFactory = plain_server,
    ) -> None:
        self.module = module
        self.site_url = site_url
        self.server = server_factory(host, port)
        plain_lighting(self.server.scene)
        self.tabs: dict[int, Page] = {}
        self.errors: list[str] = []
        self._lock = threading.Lock()
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    def _connect(self, client: viser.ClientHandle) -> None:
        page = Page(self.module, self.server, client, self.site_url)
        with self._lock:
            self.tabs[client.client_id] = page
        try:
            self.module.build(page)
            page.exercises(getattr(self.module, "EXERCISES", ()))
        except Exception as exc:  # this tab shows what failed; the others and the server go on
            self.errors.append(f"{type(exc).__name__}: {exc}")
            page.status.content = f"**This page failed to build:** {type(exc).__name__}: {exc}"

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            page = self.tabs.pop(client.client_id, None)
        if page is not None:
            page.stop(wait=0.0)  # its threads end at their next step; the event loop does not wait for them

    def stop(self) -> None:
        with self._lock:
            pages, self.tabs = list(self.tabs.values()), {}
        for page in pages:
            page.stop()
        self.server.stop()


def start_page(
    module: ModuleType,
    host: str = "127.0.0.1",
    port: int = 8080,
    site_url: str | None = None,
    server_factory: ServerFactory = plain_server,
) -> LessonServer:
    """Serve the lesson's page (non-blocking; each tab gets its own page when it connects) on the server
    ``server_factory(host, port)`` makes; ``stop()`` frees the port."""
    return LessonServer(module, host, port, site_url, server_factory)
