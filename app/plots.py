"""The four live plots (viser's uPlot): x_i(t) against +-1, e_i(t) against +-rho, |F|(t), and V(x) with D0.

Time axes are simulated seconds (uPlot's time scale is off, so no clock
dates), over a rolling window of the last WINDOW_S seconds thinned to at
most POINTS points per series.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from app import record as R
from app.theory import X_RANGE, potential_series
from vpp.invariant_set import InvariantSet

WINDOW_S = 5.0
POINTS = 250
AXIS_RGB = ("#d62728", "#2ca02c", "#1f77b4")  # x, y, z
_LIMIT = {"stroke": "#888888", "width": 1, "dash": [4, 4]}


def _series(label: str, stroke: str, **extra: Any) -> dict[str, Any]:
    return {"label": label, "stroke": stroke, "width": 1.5, **extra}


def _time_axes(y_label: str) -> tuple[dict[str, Any], ...]:
    return ({"label": "t [s]"}, {"label": y_label})


class Plots:
    """The uPlot handles of one view."""

    def __init__(self, gui: Any) -> None:
        z2 = (np.zeros(2),)
        t_scale = {"x": {"time": False}}
        self.x = gui.add_uplot(
            z2 * 6,
            (
                {"label": "t [s]"},
                *(_series(f"x_{a}", c) for a, c in zip("xyz", AXIS_RGB, strict=True)),
                {"label": "+1", **_LIMIT},
                {"label": "−1", **_LIMIT},
            ),
            title="modulated error x = e/ρ (contact reaction beyond ±1)",
            scales=t_scale,
            axes=_time_axes("x [-]"),
            aspect=1.8,
        )
        self.e = gui.add_uplot(
            z2 * 6,
            (
                {"label": "t [s]"},
                *(_series(f"e_{a}", c) for a, c in zip("xyz", AXIS_RGB, strict=True)),
                {"label": "+ρ", **_LIMIT},
                {"label": "−ρ", **_LIMIT},
            ),
            title="error e = p − pd and the funnel ±ρ(t) [mm]",
            scales=t_scale,
            axes=_time_axes("e [mm]"),
            aspect=1.8,
        )
        self.f = gui.add_uplot(
            z2 * 3,
            ({"label": "t [s]"}, _series("|F| on the end effector", "#ff7f0e"), {"label": "Kv·πk/4", **_LIMIT}),
            title="contact / applied force [N]",
            scales=t_scale,
            axes=_time_axes("|F| [N]"),
            aspect=1.8,
        )
        marker = {"width": 0, "points": {"show": True, "size": 9}}
        self.v = gui.add_uplot(
            potential_series(np.zeros(3), None),
            (
                {"label": "x"},
                _series("V(x)", "#444444"),
                {"label": "D0", "stroke": "rgba(40,170,90,0.6)", "fill": "rgba(40,170,90,0.18)", "width": 1},
                *(
                    {"label": f"x_{a}", "stroke": c, **marker, "points": {"show": True, "size": 9, "fill": c}}
                    for a, c in zip("xyz", AXIS_RGB, strict=True)
                ),
            ),
            title="potential V(x) and the invariant set D0 = [−ς2, ς2]",
            scales={"x": {"time": False, "range": [-X_RANGE, X_RANGE]}, "y": {"range": [0.0, 1.1]}},
            axes=({"label": "x [-]"}, {"label": "V [-]"}),
            aspect=1.8,
        )

    def update(self, w: R.Window, force_limit: float) -> None:
        """The three time plots from a ring window."""
        t = w.t
        rho_mm = w.rows[:, R.RHO] * 1e3
        ones = np.ones_like(t)
        self.x.data = (t, w.x[:, 0], w.x[:, 1], w.x[:, 2], ones, -ones)
        e_mm = w.e * 1e3
        self.e.data = (t, e_mm[:, 0], e_mm[:, 1], e_mm[:, 2], rho_mm, -rho_mm)
        f = np.linalg.norm(w.rows[:, R.FC : R.FC + 3], axis=1)
        self.f.data = (t, f, force_limit * ones)

    def update_potential(self, x: NDArray[np.float64], d0: InvariantSet | None) -> None:
        self.v.data = potential_series(x, d0)
