"""Shared machinery of the lessons: the viser page, coalesced recomputation, plots, the arm, the CLI.

A lesson module defines NUMBER, TITLE, MARKDOWN (a file name next to it),
``check() -> list[str]`` (raises :class:`CheckFailed`) and ``build(page)``
(adds its widgets to a :class:`Page`). :func:`lesson_main` turns that into
``python -m lessons.lNN_name [--check] [--port N] [--host H]``.
"""

from __future__ import annotations

import argparse
import signal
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

from viewer.scene import plain_lighting
from lessons._text import render_html

COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#7f7f7f")
MAX_POINTS = 600
"""Plots are downsampled to at most this many points (each update is sent to every browser)."""


class CheckFailed(AssertionError):
    """A lesson's claim did not hold; the message says which and by how much."""


class Lines(list[str]):
    """What a check returns: its claims, one line each; ``values``: the numbers its text quotes, as formatted;
    ``raw``: the same numbers unformatted (where they are numbers), which the text must match to its own precision."""

    values: dict[str, str]
    raw: dict[str, float]


class Claims:
    """Collects the numerical claims of one lesson's check: ``claim(ok, text)``, ``value(key, v, fmt)``, then ``done()``."""

    def __init__(self, lesson: str) -> None:
        self.lesson = lesson
        self.lines: list[str] = []
        self.failures: list[str] = []
        self.values: dict[str, str] = {}
        self.raw: dict[str, float] = {}

    def value(self, key: str, v: float, fmt: str = "{:.2f}") -> str:
        """Record a number under ``key`` (the text quotes it as ``N<!--=key-->``); returns it formatted."""
        text = fmt.format(v)
        self.values[key] = text
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            self.raw[key] = float(v)
        return text

    def claim(self, ok: object, text: str) -> bool:
        ok = bool(ok)
        self.lines.append(("ok    " if ok else "FAIL  ") + text)
        if not ok:
            self.failures.append(text)
        return ok

    def note(self, text: str) -> None:
        self.lines.append("      " + text)

    def done(self) -> Lines:
        if self.failures:
            raise CheckFailed(f"{self.lesson}: {len(self.failures)} claim(s) failed:\n  " + "\n  ".join(self.failures))
        out = Lines(self.lines)
        out.values = dict(self.values)
        out.raw = dict(self.raw)
        return out


def markdown_text(module: ModuleType) -> str:
    """The lesson's Markdown, read as package data next to its module."""
    return resources.files("lessons").joinpath(module.MARKDOWN).read_text(encoding="utf-8")


def downsample(n: int, max_points: int = MAX_POINTS) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / max_points))))


class Plot:
    """A uPlot chart in the control panel; ``update(x, *ys)`` replaces its data (downsampled)."""

    def __init__(self, server: viser.ViserServer, title: str, labels: Sequence[str], x_label: str = "t [s]", height: int = 220) -> None:
        series = [uplot.Series(label=x_label)]
        for i, lab in enumerate(labels):
            series.append(uplot.Series(label=lab, stroke=COLORS[i % len(COLORS)], width=1.5))
        self.n = len(labels)
        empty = tuple(np.zeros(2) for _ in range(self.n + 1))
        self.handle = server.gui.add_uplot(
            data=empty,
            series=tuple(series),
            title=title,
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

    So a dragged slider triggers at most one recomputation at a time and
    always ends with one for its final value (no busy loop, no queue).
    """

    def __init__(self, fn: Callable[[], None], on_error: Callable[[BaseException], None], lock: threading.Lock | None = None) -> None:
        self.fn = fn
        self.on_error = on_error
        self.lock = lock if lock is not None else threading.Lock()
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
                with self.lock:
                    self.fn()
            except Exception as exc:  # shown on the page, the page keeps serving
                self.on_error(exc)
            time.sleep(0.05)  # pace: at most ~20 recomputations per second

    def stop(self) -> None:
        self._stop = True
        self._event.set()
        self._thread.join(timeout=5.0)


class ArmView:
    """The robot in the scene, replaying a run at 30 Hz: the app's arm (app.page.arm.ScopedVisualizer, Pinocchio's
    ViserVisualizer with its joints nested as the kinematic tree and only moved poses sent) on the page's server."""

    FPS = 30.0

    def __init__(self, server: viser.ViserServer, robot: Any) -> None:
        import pinocchio as pin

        from viewer.arm import ScopedVisualizer

        self.server = server
        self.viz = ScopedVisualizer(robot.model, pin.GeometryModel(), robot.visual_model)
        self.viz.initViewer(server)
        self.viz.loadViewerModel(rootNodeName="/arm")
        server.initial_camera.position = (1.6, 1.2, 1.1)
        server.initial_camera.look_at = (0.3, 0.3, 0.35)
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
        """Replay the run (t (N,), q (N, nq)) in a loop at real time while a browser is connected."""
        with self._lock:
            self._t = np.asarray(t, dtype=float)
            self._q = np.asarray(q, dtype=float)
        if self._thread is None:
            self._thread = threading.Thread(target=self._loop, daemon=True, name="lesson-arm")
            self._thread.start()

    def _loop(self) -> None:
        start = time.perf_counter()
        while not self._stop.wait(1.0 / self.FPS):
            if not self.server.get_clients():
                continue
            with self._lock:
                t, q = self._t, self._q
            if t.size < 2:
                continue
            span = float(t[-1] - t[0]) + 1.0  # a 1 s pause at the end of each replay
            now = (time.perf_counter() - start) % span + float(t[0])
            i = min(int(np.searchsorted(t, now)), t.size - 1)
            self.viz.display(q[i])

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)


class Page:
    """One lesson's viser page: its text in a panel docked left, its widgets in the control panel on the right."""

    def __init__(self, module: ModuleType, host: str = "127.0.0.1", port: int = 8080) -> None:
        self.module = module
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.gui.configure_theme(control_width="large", show_share_button=False)
        plain_lighting(self.server.scene)
        self.server.gui.set_panel_label(f"Lesson {module.NUMBER}: {module.TITLE}")
        self.text_panel = self.server.gui.add_panel()
        with self.text_panel.add_tab(f"Lesson {module.NUMBER}"):
            self.text = self.server.gui.add_html(render_html(markdown_text(module)))
        self.text_panel.dock_left()
        self.text_panel.set_width(480)
        self.server.gui.main_panel.dock_right()
        self.status = self.server.gui.add_markdown("")
        self._workers: list[Worker] = []
        self._arms: list[ArmView] = []
        # one computation at a time per page: the workers share the Robot (Pinocchio model + data are not thread-safe)
        self._compute_lock = threading.Lock()

    @property
    def gui(self) -> Any:
        return self.server.gui

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @contextmanager
    def folder(self, label: str) -> Iterator[None]:
        with self.server.gui.add_folder(label):
            yield

    def plot(self, title: str, labels: Sequence[str], x_label: str = "t [s]", height: int = 220) -> Plot:
        return Plot(self.server, title, labels, x_label, height)

    def readout(self, text: str = "") -> Any:
        """A Markdown element for computed numbers."""
        return self.server.gui.add_markdown(text)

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

    def _show_error(self, exc: BaseException) -> None:
        self.status.content = f"**{type(exc).__name__}:** {exc}"

    def stop(self) -> None:
        for w in self._workers:
            w.stop()
        for a in self._arms:
            a.stop()
        self.server.stop()


def start_page(module: ModuleType, host: str = "127.0.0.1", port: int = 8080) -> Page:
    """Build and serve the lesson's page (non-blocking); call ``page.stop()`` to free the port."""
    page = Page(module, host, port)
    try:
        module.build(page)
    except BaseException:
        page.stop()
        raise
    return page


def run_check(module: ModuleType) -> int:
    """Run the lesson's check, print its claims; 0 if all hold, 1 otherwise."""
    name = f"lesson {module.NUMBER:02d} ({module.TITLE})"
    t0 = time.perf_counter()
    try:
        lines = module.check()
    except CheckFailed as exc:
        print(f"{name}: FAILED\n{exc}")
        return 1
    for line in lines:
        print(line)
    print(f"{name}: all claims hold ({time.perf_counter() - t0:.1f} s)")
    return 0


def lesson_main(module: ModuleType, argv: Sequence[str] | None = None) -> int:
    """``python -m lessons.lNN_name [--check] [--port N] [--host H]``."""
    parser = argparse.ArgumentParser(prog=f"python -m {module.__name__}", description=f"Lesson {module.NUMBER}: {module.TITLE}")
    parser.add_argument("--check", action="store_true", help="run the lesson's experiment headless and assert its claims")
    parser.add_argument("--port", type=int, default=8080, help="port of the lesson page (default 8080)")
    parser.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    args = parser.parse_args(argv)
    if args.check:
        return run_check(module)
    page = start_page(module, args.host, args.port)
    print(f"Lesson {module.NUMBER}: {module.TITLE} -> http://{args.host}:{page.port}  (Ctrl-C to stop)", flush=True)

    def _terminate(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _terminate)  # stop cleanly under a process manager too
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        page.stop()
    return 0
