"""The four live plots (viser's uPlot, typed with viser.uplot): x_i(t) against ±1, V(x) with D0,
e_i(t) against ±ρ, and |F|(t) against the force levels.

Time axes are simulated seconds (uPlot's time scale is off, so no clock
dates), over a rolling window of the last WINDOW_S seconds thinned to at most
POINTS points (keeping each stretch's largest |x|, so a 0.1 s pulse keeps its
peak). Data go out as float32. With a comparison lane the time plots overlay
its series dashed, sampled at the same instants; the plots are rebuilt when
the comparison is switched on or off.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from viser import uplot

from app.page.theory import X_RANGE, potential_series
from viewer.viser_private import send_plot_data
from vpp.invariant_set import InvariantSet
from vpp.records import RunResult

WINDOW_S = 5.0
POINTS = 120
AXIS_RGB = ("#d62728", "#2ca02c", "#1f77b4")  # x, y, z
TWIN_DASH = (6.0, 4.0)
X_TITLE = "modulated error x = e/ρ (contact reaction beyond ±1; clipped at ±3)"
X_CLIP = 3.0
"""The x plot's y range is ±X_CLIP, so ±1 stays readable after a large excursion (e(t) shows it whole)."""
_LIMIT = uplot.Series(stroke="#888888", width=1, dash=(2.0, 3.0))
_T_SCALE = {"x": uplot.Scale(time=False)}
_X_SCALES = {**_T_SCALE, "y": uplot.Scale(auto=False, range=(-X_CLIP, X_CLIP))}
_LEGEND = uplot.Legend(show=True, live=False)
_F32 = np.float32


def _line(label: str, stroke: str, twin: bool = False) -> uplot.Series:
    s = uplot.Series(label=label, stroke=stroke, width=1.5)
    if twin:
        s["dash"] = TWIN_DASH
        s["width"] = 1.2
    return s


def _limit(label: str) -> uplot.Series:
    return uplot.Series(label=label, **_LIMIT)


def _axes(x_label: str, y_label: str) -> tuple[uplot.Axis, uplot.Axis]:
    return (uplot.Axis(label=x_label), uplot.Axis(label=y_label, size=48))


def _f32(*arrays: NDArray[np.float64]) -> tuple[NDArray[np.float32], ...]:
    return tuple(np.ascontiguousarray(a, dtype=_F32) for a in arrays)


def send(handle: Any, arrays: tuple[NDArray[np.float64], ...]) -> None:
    """Replace a uPlot's data, sent as float32 (half the bytes of float64; viser's own setter casts to float64,
    so the update goes through app.viser_private)."""
    send_plot_data(handle, _f32(*arrays))


class Plots:
    """The uPlot handles of one view, built into the current GUI container."""

    def __init__(self, gui: Any, twin: str | None = None) -> None:
        self.gui = gui
        self.handles: list[Any] = []
        self.twin: str | None = None
        self.build(twin)

    def build(self, twin: str | None) -> None:
        """(Re)build the plots; ``twin``: the comparison law's label (its series dashed), None without."""
        for h in self.handles:
            h.remove()
        self.twin = twin
        gui, n2 = self.gui, np.zeros(2, dtype=_F32)
        xyz = tuple(zip("xyz", AXIS_RGB, strict=True))
        dashed = tuple(_line(f"{a} ({twin})", c, twin=True) for a, c in xyz) if twin else ()
        ntw = len(dashed)
        self.x = gui.add_uplot(
            (n2,) * (6 + ntw),
            (uplot.Series(label="t [s]"), *(_line(f"x_{a}", c) for a, c in xyz), _limit("+1"), _limit("−1"), *dashed),
            title=X_TITLE, scales=_X_SCALES, axes=_axes("t [s]", "x [-]"), legend=_LEGEND, aspect=2.0, order=1.0,
        )  # fmt: skip
        marker = uplot.Series_Points(show=True, size=9)
        self.v = gui.add_uplot(
            _f32(*potential_series(np.zeros(3), None)),
            (
                uplot.Series(label="x"),
                _line("V(x)", "#444444"),
                uplot.Series(label="D0", stroke="rgba(40,170,90,0.6)", fill="rgba(40,170,90,0.18)", width=1),
                *(uplot.Series(label=f"x_{a}", stroke=c, width=0, points=uplot.Series_Points(**marker, fill=c)) for a, c in xyz),
            ),
            title="potential V(x), invariant set D0 = [−ς2, ς2], live x_i",
            scales={"x": uplot.Scale(time=False, range=(-X_RANGE, X_RANGE)), "y": uplot.Scale(range=(0.0, 1.1))},
            axes=_axes("x [-]", "V [-]"), legend=_LEGEND, aspect=2.4, order=2.0,
        )  # fmt: skip
        self.e = gui.add_uplot(
            (n2,) * (6 + ntw),
            (uplot.Series(label="t [s]"), *(_line(f"e_{a}", c) for a, c in xyz), _limit("+ρ"), _limit("−ρ"),
             *(_line(f"{a} ({twin})", c, twin=True) for a, c in xyz if twin)),
            title="error e = p − pd and the funnel ±ρ(t) [mm]",
            scales=_T_SCALE, axes=_axes("t [s]", "e [mm]"), legend=_LEGEND, aspect=2.0, order=4.0,
        )  # fmt: skip
        self.f = gui.add_uplot(
            (n2,) * (3 + (1 if twin else 0)),
            (uplot.Series(label="t [s]"), _line("|Fc|", "#ff7f0e"), _limit("Kv·πk/4 (estimate)"),
             *((_line(f"|Fc| ({twin})", "#ff7f0e", twin=True),) if twin else ())),
            title="contact / applied force |Fc| [N]",
            scales=_T_SCALE, axes=_axes("t [s]", "|Fc| [N]"), legend=_LEGEND, aspect=2.0, order=5.0,
        )  # fmt: skip
        self.handles = [self.x, self.v, self.e, self.f]

    def update(self, w: RunResult, force_level: float, tw: RunResult | None = None) -> None:
        """The three time plots from a window of the recording (and the comparison's at the same instants)."""
        t = w.t
        rho_mm = w.rho * 1e3
        ones = np.ones_like(t)
        e_mm = w.e * 1e3
        f = np.linalg.norm(w.fc, axis=1)
        xs: tuple[NDArray[np.float64], ...] = (t, *w.x.T, ones, -ones)
        es: tuple[NDArray[np.float64], ...] = (t, *e_mm.T, rho_mm, -rho_mm)
        fs: tuple[NDArray[np.float64], ...] = (t, f, force_level * ones)
        if self.twin is not None and tw is not None:
            xs += tuple(tw.x.T)
            es += tuple((tw.e * 1e3).T)
            fs += (np.linalg.norm(tw.fc, axis=1),)
        send(self.x, xs)
        send(self.e, es)
        send(self.f, fs)

    def update_potential(self, x: NDArray[np.float64], d0: InvariantSet | None) -> None:
        send(self.v, potential_series(x, d0))
