"""The "Real arm" folder of the control panel: a real implementation's effects (vpp.effects) on the live arm.

Closed by default. Five widgets, each with its unit: the computation delay [control periods], the noise on the
measured joint speeds [rad/s], a velocity filter's cut-off [Hz], an unmodelled payload [kg] and a torque limit
[N m]. Every edit goes to :meth:`app.live.session.Session.set_effects` (vpp validates it), which applies the same
effects to both laws while Compare is on; Reset keeps them (a task rebuilt too).

Its readout gives the critical control rate of the chosen law's linearised loop for the current delay and filter
(:func:`vpp.sampling.zoh_stability`, estimated) and warns when the control rate is below it. That figure comes from
the session's checks (app.live.checks: one bounded pool per worker, the latest values only, computed in a child
process and paid by the tab whose edit asked for it); with no delay and no filter it is the readout's own figure.
Per frame the folder only compares keys. In shared mode the folder is part of the teacher's panel: a watcher's copy is shown
read-only like every other widget (app.page.shared), so only the teacher sets the effects.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import Any

import numpy as np
from viser import uplot

from app.live.checks import Key, key_of
from app.live.session import Session, Snapshot
from vpp.effects import Effects
from vpp.sampling import Stability

FOLDER = "Real arm"
"""The folder's label."""

WIDGETS: dict[str, tuple[str, float, float, float, str]] = {
    "delay_periods": ("computation delay [periods]", 0, 3, 1, "the torque computed at t_k acts from t_(k+d) on (d control periods)"),
    "noise_v": ("noise on q' [rad/s]", 0.0, 0.2, 0.005, "std of white noise on each measured joint speed (seeded)"),
    "velocity_filter_hz": ("velocity filter [Hz]", 0.0, 500.0, 10.0, "first-order low-pass on the measured speeds, cut-off (0: none)"),
    "payload_kg": ("unmodelled payload [kg]", 0.0, 2.0, 0.05, "a point mass at the end effector the controller does not know"),
    "torque_limit": ("torque limit [N m]", 0.0, 160.0, 1.0, "|u_i| at most this per joint (0: no limit)"),
}
"""Effects field -> (label with its unit, min, max, step, hint)."""
SETTERS: dict[str, Callable[[Session, float], Effects]] = {
    "delay_periods": lambda s, v: s.set_effects(delay_periods=int(round(v))),
    "noise_v": lambda s, v: s.set_effects(noise_v=v),
    "velocity_filter_hz": lambda s, v: s.set_effects(velocity_filter_hz=v),
    "payload_kg": lambda s, v: s.set_effects(payload_kg=v),
    "torque_limit": lambda s, v: s.set_effects(torque_limit=v),
}
"""Effects field -> how its widget's value reaches the session (typed keywords: app.live.session.Session.set_effects)."""

TORQUE_WINDOW_S = 5.0
"""The torque plot's window [s] (the x plot's)."""
TORQUE_POINTS = 150
TORQUE_EVERY_S = 0.2
"""The torque plot is redrawn at most this often [s] (wall clock)."""
JOINT_RGB = ("#d62728", "#2ca02c", "#1f77b4")


def stability_key(snap: Snapshot, session: Session) -> Key:
    """What the folder's critical rate depends on: the law, the robot, the gains, the funnel, the rate, the delay, the
    filter (with no delay and no filter, the readout's own key: one figure for both)."""
    fx = session.effects
    return key_of(
        snap.controller, snap.task.robot_name, snap.gains, snap.performance, snap.control_hz, fx.delay_periods, fx.velocity_filter_hz
    )


def readout_text(st: Stability | None, effects_label: str) -> str:
    """The folder's readout: the effects on, the critical control rate for the delay, and a warning below it."""
    if st is None:
        return f"{effects_label}; critical control rate: computing ..."
    crit = st.critical_rate_hz
    delay = f"{st.delay_periods} period(s) of delay" if st.delay_periods else "no delay"
    filt = f", a {st.velocity_filter_hz:g} Hz velocity filter" if st.velocity_filter_hz else ""
    if crit is None or not math.isfinite(crit):
        return f"{effects_label}  \nthe linearised loop has no stable control rate with {delay}{filt}"
    line = f"{effects_label}  \ncritical control rate with {delay}{filt}: **{crit:.0f} Hz** (linearised loop, estimated)"
    if not st.stable:
        line += f"  \n**⚠ the control rate {st.control_rate:g} Hz is below it: the loop is unstable, the arm oscillates**"
    else:
        line += f"; the control rate {st.control_rate:g} Hz is above it"
    return line


class RealArmFolder:
    """The folder's widgets on one panel's gui, bound through ``bind`` (the panel's guarded binding)."""

    def __init__(
        self,
        gui: Any,
        session: Session,
        bind: Callable[[Any, Callable[[Any], Any]], None],
        quiet: Callable[[], AbstractContextManager[None]],
    ) -> None:
        """``bind``: the panel's guarded binding (a refused value is reported and undone); ``quiet``: its context in which
        setting a widget from the server does not act on it."""
        self.session = session
        self._quiet = quiet
        fx = session.effects
        with gui.add_folder(FOLDER, expand_by_default=False):
            self.widgets: dict[str, Any] = {}
            for name, (label, lo, hi, step, hint) in WIDGETS.items():
                s = gui.add_slider(label, min=lo, max=hi, step=step, initial_value=getattr(fx, name), hint=hint)
                bind(s, self._setter(name))
                self.widgets[name] = s
            self.readout = gui.add_markdown(readout_text(None, fx.label()))
            self.torques = self._torque_plot(gui, limited=False)  # no limit: no limit lines (all-NaN series break uPlot's range)
            self.torques_limited = self._torque_plot(gui, limited=True)
            self.torques_limited.visible = False
        self._drawn = 0.0
        self._shown: tuple[Key, str, int | None] | None = None  # what the readout shows: the key, the effects, the result

    def _setter(self, name: str) -> Callable[[float], Effects]:
        def apply(value: float) -> Effects:
            return SETTERS[name](self.session, float(value))

        return apply

    def show(self, snap: Snapshot) -> None:
        """Per frame: the widgets follow the session's effects (another tab's edit), and the readout its critical rate."""
        fx = self.session.effects
        for name, handle in self.widgets.items():
            want = getattr(fx, name)
            if handle.value != want:
                with self._quiet():
                    handle.value = want
        key = stability_key(snap, self.session)
        st = self.session.checks.get(key)  # asked for if unknown: the session's bounded, coalesced check pool
        self._draw_torques(fx.torque_limit)
        shown = (key, fx.label(), None if st is None else id(st))
        if shown != self._shown:
            self._shown = shown
            self.readout.content = readout_text(st, fx.label())

    @staticmethod
    def _torque_plot(gui: Any, limited: bool) -> Any:
        n2 = np.zeros(2, dtype=np.float32)
        limit = uplot.Series(stroke="#888888", width=1, dash=(2.0, 3.0))
        lines = (uplot.Series(label="+τmax", **limit), uplot.Series(label="−τmax", **limit)) if limited else ()
        return gui.add_uplot(
            (n2,) * (4 + len(lines)),
            (
                uplot.Series(label="t [s]"),
                *(uplot.Series(label=f"u_{j + 1} [N m]", stroke=c, width=1.5) for j, c in enumerate(JOINT_RGB)),
                *lines,
            ),
            title="applied joint torques u_i [N m]" + (" and the limit ±τmax" if limited else ""),
            scales={"x": uplot.Scale(time=False)},
            axes=(uplot.Axis(label="t [s]"), uplot.Axis(label="u [N m]", size=48)),
            legend=uplot.Legend(show=True, live=False),
            aspect=2.0,
        )

    def _draw_torques(self, limit: float) -> None:
        """The applied torques of the last TORQUE_WINDOW_S s (the chosen law), at most every TORQUE_EVERY_S s."""
        now = time.monotonic()
        if now - self._drawn < TORQUE_EVERY_S:
            return
        self._drawn = now
        s = self.session
        with s.lock:
            last = s.lane.ring.last_t()
            if last is None:
                return
            w = s.lane.ring.window(last, TORQUE_WINDOW_S, TORQUE_POINTS)
        f32 = np.float32
        series = (w.t.astype(f32), *(w.u[:, j].astype(f32) for j in range(3)))
        limited = limit > 0.0
        if self.torques_limited.visible != limited:
            self.torques_limited.visible, self.torques.visible = limited, not limited
        if limited:
            lim = np.full(w.t.size, limit, dtype=f32)
            self.torques_limited.data = (*series, lim, -lim)
        else:
            self.torques.data = series
