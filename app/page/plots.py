"""The four live plots (viser's uPlot, typed with viser.uplot): x_i(t) against ±1, V(x) with D0,
e_i(t) against ±ρ, and |F|(t) against the force levels.

Time axes are simulated seconds (uPlot's time scale is off, so no clock
dates), over a rolling window of the last WINDOW_S seconds thinned to at most
POINTS points (keeping each stretch's largest |x|, so a 0.1 s pulse keeps its
peak). Data go out as float32. With a comparison lane the time plots overlay
its series dashed, sampled at the same instants; the plots are rebuilt when
the comparison is switched on or off.

Each push stays marked on every time plot while it is in the window: a
"push" series (magenta, the pulse arrows' colour) drawn where a pulse acts
(a bar at the top of the x and e plots, on a fixed scale of its own; |F| of
the pulse on the force plot), and a line under the x plot names each push in
the window with its amplitude and time ("push 40 N at t = 1.23 s"; measured
on the recording). The series' labels never change: a new label rebuilds a
uPlot in the browser, which then loses its rolling time range.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import viser
from numpy.typing import NDArray
from viser import uplot

from app.live.snapshot import PUSH_MIN_N, pushes
from app.page.theory import X_RANGE, potential_series
from viewer.viser_private import send_plot_data
from vpp.columns import FC_NORM, RHO, E, T, X
from vpp.invariant_set import InvariantSet
from vpp.records import RunResult

WINDOW_S = 5.0
POINTS = 120
AXIS_RGB = ("#d62728", "#2ca02c", "#1f77b4")  # x, y, z
TWIN_DASH = (6.0, 4.0)
X_TITLE = f"modulated error {X.symbol} = {E.symbol}/{RHO.symbol} (contact reaction beyond ±1; clipped at ±3)"
X_CLIP = 3.0
"""The x plot's y range is ±X_CLIP, so ±1 stays readable after a large excursion (e(t) shows it whole)."""
_LIMIT = uplot.Series(stroke="#888888", width=1, dash=(2.0, 3.0))
_T_SCALE = {"x": uplot.Scale(time=False)}
_PUSH_SCALE = {"push": uplot.Scale(auto=False, range=(0.0, 1.0))}
"""The push bars' own scale (NaN away from a push; the y scale's automatic range never sees them)."""
PUSH_BAR = 0.95
"""Height of the push bars on their scale (near the plot's top)."""
_X_SCALES = {**_T_SCALE, "y": uplot.Scale(auto=False, range=(-X_CLIP, X_CLIP)), **_PUSH_SCALE}
_LEGEND = uplot.Legend(show=True, live=False)
_F32 = np.float32
PUSH_RGB = "#dc0096"
"""The push marks' colour (the pulse arrows' in the scene, viewer.arm.FORCES)."""


def _line(label: str, stroke: str, twin: bool = False) -> uplot.Series:
    s = uplot.Series(label=label, stroke=stroke, width=1.5)
    if twin:
        s["dash"] = TWIN_DASH
        s["width"] = 1.2
    return s


def _limit(label: str) -> uplot.Series:
    return uplot.Series(label=label, **_LIMIT)


def _axes(x_label: str, y_label: str, scale: float = 1.0) -> tuple[uplot.Axis, uplot.Axis]:
    """The two axes; ``scale``: the projector option's (uPlot draws their text in the canvas: no style sheet reaches it)."""
    if scale == 1.0:
        return (uplot.Axis(label=x_label), uplot.Axis(label=y_label, size=48))
    font, bold = f"{12 * scale:g}px system-ui, sans-serif", f"bold {12 * scale:g}px system-ui, sans-serif"
    return (
        uplot.Axis(label=x_label, font=font, labelFont=bold, size=int(50 * scale), labelSize=int(30 * scale)),
        uplot.Axis(label=y_label, font=font, labelFont=bold, size=int(48 * scale), labelSize=int(30 * scale)),
    )


X_SPLITS = (-2.0, -1.0, 0.0, 1.0, 2.0)
"""Where the x plots' y axis is ticked: the funnel's edges ±1 among them (uPlot's own ticks fall at 0 and ±2)."""


def _x_axes(scale: float, splits: tuple[float, ...]) -> tuple[uplot.Axis, uplot.Axis]:
    """An x(t) plot's axes, its y axis ticked at ``splits`` (the phone's 150 px plot: ±1 and 0 only; ±X_CLIP, at the
    plot's edges, would be cut)."""
    t, x = _axes(T.label, X.label, scale)
    return t, uplot.Axis(**{**x, "splits": splits})


def _time() -> uplot.Series:
    """The time series of a time plot, named by vpp.columns (``t [s]``)."""
    return uplot.Series(label=T.label)


def _f32(*arrays: NDArray[np.float64]) -> tuple[NDArray[np.float32], ...]:
    return tuple(np.ascontiguousarray(a, dtype=_F32) for a in arrays)


def _push_series(label: str = "push", bar: bool = True) -> uplot.Series:
    """The push marks: a bar at the top on the push scale, or (``bar`` False) the pulse's |F| on the plot's y scale."""
    s = uplot.Series(label=label, stroke=PUSH_RGB, width=4 if bar else 2, points=uplot.Series_Points(show=bar, size=6, fill=PUSH_RGB))
    if bar:
        s["scale"] = "push"
    return s


def push_label(found: list[tuple[float, float]]) -> str:
    """The line under the x plot: each push of the window, its amplitude and when it began."""
    if not found:
        return f"_Push marks (magenta on every plot): none in the last {WINDOW_S:g} s._"
    return "**Push marks** (magenta on every plot): " + ", ".join(f"**{a:.3g} N** at t = {t:.2f} s" for t, a in found)


def send(handle: viser.GuiUplotHandle, arrays: tuple[NDArray[np.float64], ...]) -> None:
    """Replace a uPlot's data, sent as float32 (half the bytes of float64; viser's own setter casts to float64,
    so the update goes through viewer.viser_private)."""
    send_plot_data(handle, _f32(*arrays))


class Plots:
    """The uPlot handles of one view, built into the current GUI container."""

    def __init__(self, gui: viser.GuiApi, twin: str | None = None) -> None:
        self.gui = gui
        self.handles: list[viser.GuiUplotHandle] = []
        self.twin: str | None = None
        self.marks: Any = None  # the push marks' markdown (a viser.GuiMarkdownHandle once built)
        self._push_label = ""
        self.scale = 1.0  # the projector option's (app.page.panel): the axes' fonts
        self.build(twin)

    def build(self, twin: str | None) -> None:
        """(Re)build the plots; ``twin``: the comparison law's label (its series dashed), None without."""
        for h in self.handles:
            h.remove()
        self.twin = twin
        gui, n2 = self.gui, np.zeros(2, dtype=_F32)
        if self.marks is None:
            self.marks = gui.add_markdown(push_label([]), order=1.5)
            self._push_label = push_label([])
        xyz = tuple(zip("xyz", AXIS_RGB, strict=True))
        ntw = 3 if twin else 0
        push = _push_series()
        self.x = gui.add_uplot(
            (n2,) * (7 + ntw),
            (_time(), *(_line(X.column(a).symbol, c) for a, c in xyz), _limit("+1"), _limit("−1"),
             *(_line(f"{X.column(a).symbol} ({twin})", c, twin=True) for a, c in xyz if twin), push),
            title=X_TITLE, scales=_X_SCALES, axes=_x_axes(self.scale, X_SPLITS), legend=_LEGEND, aspect=2.0, order=1.0,
        )  # fmt: skip
        marker = uplot.Series_Points(show=True, size=9)
        self.v = gui.add_uplot(
            _f32(*potential_series(np.zeros(3), None)),
            (
                uplot.Series(label=X.symbol),
                _line("V(x)", "#444444"),
                uplot.Series(label="D0", stroke="rgba(40,170,90,0.6)", fill="rgba(40,170,90,0.18)", width=1),
                *(uplot.Series(label=X.column(a).symbol, stroke=c, width=0, points=uplot.Series_Points(**marker, fill=c)) for a, c in xyz),
            ),
            title="potential V(x), invariant set D0 = [−ς2, ς2], live x_i",
            scales={"x": uplot.Scale(time=False, range=(-X_RANGE, X_RANGE)), "y": uplot.Scale(range=(0.0, 1.1))},
            axes=_axes(X.label, "V [-]", self.scale), legend=_LEGEND, aspect=2.4, order=2.0,
        )  # fmt: skip
        self.e = gui.add_uplot(
            (n2,) * (7 + ntw),
            (_time(), *(_line(E.column(a).symbol, c) for a, c in xyz), _limit(f"+{RHO.symbol}"), _limit(f"−{RHO.symbol}"),
             *(_line(f"{E.column(a).symbol} ({twin})", c, twin=True) for a, c in xyz if twin), push),
            title=f"error {E.symbol} = p − pd and the funnel ±{RHO.symbol}(t) [{E.unit}]",
            scales={**_T_SCALE, **_PUSH_SCALE}, axes=_axes(T.label, E.label, self.scale), legend=_LEGEND, aspect=2.0, order=4.0,
        )  # fmt: skip
        self.f = gui.add_uplot(
            (n2,) * (4 + (1 if twin else 0)),
            (_time(), _line(FC_NORM.symbol, "#ff7f0e"), _limit("Kv·πk/4 (estimate)"),
             *((_line(f"{FC_NORM.symbol} ({twin})", "#ff7f0e", twin=True),) if twin else ()), _push_series("push |F|", bar=False)),
            title=f"contact / applied force {FC_NORM.label}",
            scales=_T_SCALE, axes=_axes(T.label, FC_NORM.label, self.scale), legend=_LEGEND, aspect=2.0, order=5.0,
        )  # fmt: skip
        self.handles = [self.x, self.v, self.e, self.f]

    def update(
        self, w: RunResult, force_level: float, tw: RunResult | None = None, marks: tuple[tuple[float, float], ...] | None = None
    ) -> None:
        """The three time plots from a window of the recording (and the comparison's at the same instants); ``marks``:
        the pushes of the window measured on every recorded instant (Snapshot.marks), else read off ``w`` (thinned)."""
        t = w.t
        rho = RHO.show(w.rho)  # the plot's units (vpp.columns), as its axis says
        ones = np.ones_like(t)
        f = w.series(FC_NORM)
        xs: tuple[NDArray[np.float64], ...] = (t, *w.x.T, ones, -ones)
        es: tuple[NDArray[np.float64], ...] = (t, *E.show(w.e).T, rho, -rho)
        fs: tuple[NDArray[np.float64], ...] = (t, f, force_level * ones)
        if self.twin is not None:
            twin_ok = tw is not None and len(tw.t) == len(t)
            nan = np.full_like(t, np.nan)
            xs += tuple(tw.x.T) if twin_ok and tw is not None else (nan,) * 3
            es += tuple(E.show(tw.e).T) if twin_ok and tw is not None else (nan,) * 3
            fs += (tw.series(FC_NORM) if twin_ok and tw is not None else nan,)
        pulse = np.linalg.norm(w.force("pulse"), axis=1)
        bar = np.where(pulse >= PUSH_MIN_N, PUSH_BAR, np.nan)
        xs += (bar,)
        es += (bar,)
        fs += (pulse,)
        label = push_label(list(marks) if marks is not None else pushes(w))
        if label != self._push_label:  # a push entered or left the window
            self._push_label = label
            self.marks.content = label
        send(self.x, xs)
        send(self.e, es)
        send(self.f, fs)

    def update_potential(self, x: NDArray[np.float64], d0: InvariantSet | None) -> None:
        send(self.v, potential_series(x, d0))


class PhonePlot:
    """A compact x(t) plot in the control panel, shown on a phone only (a tab narrower than tall): there the docked
    plots are a folded section at the bottom of the sheet, and the arm, the Push buttons and this plot are on
    screen together. It is sent data only while shown."""

    HEIGHT = 150
    """Its height [px]."""

    def __init__(self, gui: viser.GuiApi) -> None:
        n2 = np.zeros(2, dtype=_F32)
        xyz = tuple(zip("xyz", AXIS_RGB, strict=True))
        self.handle = gui.add_uplot(
            (n2,) * 7,
            (_time(), *(_line(X.column(a).symbol, c) for a, c in xyz), _limit("+1"), _limit("−1"), _push_series()),
            title=f"{X.symbol} = {E.symbol}/{RHO.symbol} against ±1 (live)", scales=_X_SCALES, axes=_x_axes(1.0, (-1.0, 0.0, 1.0)),
            legend=_LEGEND, height=self.HEIGHT, visible=False,
        )  # fmt: skip
        self.shown = False

    def show(self, shown: bool) -> None:
        if shown != self.shown:
            self.handle.visible = shown
            self.shown = shown

    def update(self, w: RunResult) -> None:
        """The last seconds of x from a window of the recording (nothing while hidden)."""
        if not self.shown:
            return
        t = w.t
        ones = np.ones_like(t)
        on = np.linalg.norm(w.force("pulse"), axis=1) >= PUSH_MIN_N
        send(self.handle, (t, *w.x.T, ones, -ones, np.where(on, PUSH_BAR, np.nan)))
