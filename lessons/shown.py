"""What the static site shows of a run: a lesson (or the reproduction) declares it, lessons.site collects and renders it.

A lesson module may define ``replays() -> tuple[Replay, ...]``: the runs its page performs at its defaults, made
with the lesson's own set-up (its constants and functions), each a 3D replay with the same run's plots. The
paper's Fig. 4, 5 and 7 runs are declared once, in lessons.reproduction; a lesson that shows one returns that
declaration. The helpers below are the plots and recordings those declarations share.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np

from lessons._page import downsample
from vpp.records import Recording, RunResult

PLOT_POINTS = 600
"""Points of a curve in a site plot (the run's rows thinned evenly)."""
X_CLIP = 3.0
"""x(t) is drawn within ±X_CLIP (as the app clips its error dot and plot)."""


@dataclass(frozen=True)
class SitePlot:
    """One plot of a run on the site (an SVG file): its file name, caption, and what it draws on one matplotlib Axes."""

    name: str
    caption: str
    draw: Callable[[Any], None]  # Any: a matplotlib Axes (matplotlib is imported only when the site is built)


@dataclass(frozen=True)
class Shown:
    """What a replay shows: the recording the 3D replay plays and the same run's plots."""

    recording: Recording
    plots: tuple[SitePlot, ...]


@dataclass(frozen=True)
class Replay:
    """A run replayed on the site: its file name (replays/NAME.html), title, what it is (one sentence), how to make it."""

    name: str
    title: str
    caption: str
    make: Callable[[], Shown] = field(repr=False, compare=False)


@cache
def paper_robot() -> Any:
    """The paper's arm (one model for every declaration)."""
    from vpp.robot import load

    return load("paper")


def thin(n: int) -> slice:
    """Every k-th row of n so that at most PLOT_POINTS remain."""
    return downsample(n, PLOT_POINTS)


def x_plot(name: str, runs: Sequence[tuple[str, RunResult]], axes: str = "xyz", note: str = "") -> SitePlot:
    """x_i(t) = e_i / rho against ±1 (the funnel), clipped at ±X_CLIP; the first run solid, the second dashed."""

    def draw(ax: Any) -> None:
        for k, (label, res) in enumerate(runs):
            sl = thin(res.t.size)
            for i, a in enumerate("xyz"):
                if a in axes:
                    ax.plot(res.t[sl], np.clip(res.x[sl, i], -X_CLIP, X_CLIP), ("-", "--")[k % 2], lw=1.3, label=f"x_{a} {label}".strip())
        for y in (-1.0, 1.0):
            ax.axhline(y, color="k", lw=0.8, ls=":")
        ax.set_ylim(-X_CLIP * 1.05, X_CLIP * 1.05)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("x = e/ρ")

    return SitePlot(name, f"The modulated error x(t) = e/ρ against ±1, the funnel (clipped at ±{X_CLIP:g}){note}.", draw)


def u_plot(name: str, runs: Sequence[tuple[str, RunResult]], caption: str, log: bool = False) -> SitePlot:
    """|u(t)| [N m] of two runs (solid, dashed), on a log scale if ``log`` (a law that blows up)."""

    def draw(ax: Any) -> None:
        for k, (label, res) in enumerate(runs):
            sl = thin(res.t.size)
            u = np.linalg.norm(res.u[sl], axis=1)
            if log:
                ax.semilogy(res.t[sl], np.maximum(u, 1e-3), ("-", "--")[k], lw=1.3, label=label)
            else:
                ax.plot(res.t[sl], u, ("-", "--")[k], lw=1.3, label=label)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("|u| [N m] (log scale)" if log else "|u| [N m]")

    return SitePlot(name, caption, draw)


def single(res: RunResult, title: str, label: str = "VPP (proposed)") -> Recording:
    """The replay of one run of the paper's arm (its funnel drawn with rho_inf = 1 mm)."""
    return Recording("paper", res, label, 1e-3, title=title)


def pair(runs: Sequence[tuple[str, RunResult]], stopped: float | None, title: str) -> Recording:
    """The replay of two runs of the paper's arm (its funnel, rho_inf = 1 mm), the second translucent, stopped where it failed."""
    (label, main), (twin_label, twin) = runs
    return Recording("paper", main, label, 1e-3, twin=twin, twin_label=twin_label, twin_stopped_at=stopped, title=title)


def stopped_at(res: RunResult, failure: str | None) -> float | None:
    """Where a run that failed stopped (its last recorded time), None if it ran to its end."""
    return None if failure is None else float(res.t[-1])
