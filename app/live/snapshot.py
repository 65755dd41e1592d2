"""What the page reads of a session: one immutable :class:`Snapshot` per frame, the :class:`Task` facts it carries
(computed once per rebuild of the task: :meth:`Task.of`), and :class:`Wants`, what a frame asks for beyond the state.

app.live.session.Session.snapshot builds a snapshot under the session's lock; the page reads a session through it
(no reach into lanes, rings or simulations).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.live.lane import Since, law_label
from vpp import theorem2
from vpp.controllers import VPPGains
from vpp.performance import Performance
from vpp.records import Record, RunResult
from vpp.robot import Robot
from vpp.trajectory import Quintic

PATH_POINTS = 60
"""Points of the desired path a Task carries."""
PUSH_MIN_N = 0.05
"""A pulse force below this is no push [N] (viewer.arm.MIN_FORCE)."""


def pushes(w: RunResult) -> list[tuple[float, float]]:
    """The pushes (pulses) of a window: (when it began [s], its peak |F| [N]) of each stretch of rows where a pulse acts.

    A stretch that the window's first row already cuts (the push began before the window) is left out: its start
    is not in the window, and its peak may not be either."""
    f = np.linalg.norm(w.force("pulse"), axis=1)
    on = f >= PUSH_MIN_N
    if not on.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate([[False], on, [False]]).astype(int)))
    return [(float(w.t[a]), float(f[a:b].max())) for a, b in zip(edges[::2], edges[1::2], strict=True) if a > 0 or w.t[0] <= 0.0]


_mp_ranges: dict[tuple[object, ...], tuple[float, float]] = {}
_mp_lock = threading.Lock()


def mp_range(robot_name: str, robot: Robot, traj: Quintic) -> tuple[float, float]:
    """theorem2.mp_eigen_range of a task, remembered per process by robot name and trajectory (the app's robots
    are unmodified copies of their model, so one name is one inertia; its inverse kinematics along the path is
    a fifth of a UR5 rebuild otherwise)."""
    key = (robot_name, tuple(traj.p0), tuple(traj.pf), traj.T, traj.loop)
    with _mp_lock:
        hit = _mp_ranges.get(key)
    if hit is None:
        hit = theorem2.mp_eigen_range(robot, traj)
        with _mp_lock:
            if len(_mp_ranges) > 256:
                _mp_ranges.clear()
            _mp_ranges[key] = hit
    return hit


@dataclass(frozen=True)
class Task:
    """What a snapshot carries that changes only when the task is rebuilt (``revision`` counts the rebuilds).

    robot_name: the arm (the page loads its own copy: app.live.lane.fresh_robot); target: p_df [m];
    path: the desired path over one leg (n, 3) [m]; mp_range: (lam_min, lam_max) of Mp over the task's poses [kg]
    (vpp.theorem2); initial_error: |e(0)|, the largest offset of the start pose from the path's start [m];
    twin_label: the comparison law's label, None without one.
    """

    revision: int
    robot_name: str
    target: tuple[float, float, float]
    path: NDArray[np.float64]
    mp_range: tuple[float, float]
    initial_error: float
    twin_label: str | None

    @classmethod
    def of(cls, revision: int, robot_name: str, robot: Robot, trajectory: Quintic, twin_label: str | None) -> Task:
        """The facts of a task: the arm (``robot``: the chosen lane's, read under the session's lock) along
        ``trajectory`` (its final point: the target p_df)."""
        return cls(
            revision=revision,
            robot_name=robot_name,
            target=(float(trajectory.pf[0]), float(trajectory.pf[1]), float(trajectory.pf[2])),
            path=desired_path(trajectory, PATH_POINTS),
            mp_range=mp_range(robot_name, robot, trajectory),
            initial_error=float(np.max(np.abs(theorem2.initial_error(robot, trajectory)))),
            twin_label=twin_label,
        )


def desired_path(trajectory: Quintic, n: int = PATH_POINTS) -> NDArray[np.float64]:
    """Points of the desired path p_d over one leg (n, 3) [m]."""
    ts = np.linspace(0.0, trajectory.T, n)
    return np.array([trajectory(float(t))[0] for t in ts])


@dataclass(frozen=True)
class Wants:
    """What a page asks of this frame's snapshot beyond the state (each is a pass over a ring).

    revision: the task the page has drawn (a snapshot of another one carries its windows and trail);
    plot: a plot tick: the plot windows (window_s long, at most points) if the shown instant is not
    plotted_t (while paused: on every frame until it is); trail: the end-effector trail (trail_s, trail_points);
    text: the readout's figures (since, twin_stopped_at); shown_t: the instant the page drew last (the forces recorded
    since then, ``peaks``).
    """

    revision: int = -1
    plot: bool = False
    plotted_t: float | None = None
    window_s: float = 5.0
    points: int = 120
    trail: bool = False
    trail_s: float = 1.0
    trail_points: int = 20
    text: bool = False
    shown_t: float | None = None


@dataclass(frozen=True)
class Snapshot:
    """The session at one instant, as the page shows it (immutable; arrays are copies).

    row, twin_row: the shown recorded instant of each lane (vpp.records.Record): the scrubbed instant while
    paused, else the newest (the comparison's at the same instant); window, twin_window, trail: as asked
    (:class:`Wants`), else None; since: per lane, peak |Fc| and largest |e| since the last disturbance
    began (measured; asked with ``text``), since_t and since_kind: when it began and its source's kind; span:
    (oldest, newest) t of the chosen law's recording;
    twin_fault: why the comparison stopped; twin_stopped_at: when (asked with ``text``); marks: the pushes of the
    plot window (:func:`pushes` over every recorded instant of it, not the thinned ``window``: the same push reads
    the same from frame to frame), with ``window``; peaks, twin_peaks: each lane's forces recorded after the
    instant the page drew last (app.live.record.Ring.peaks; None if the time went back or none was drawn).
    """

    task: Task
    t: float
    row: Record
    twin_row: Record | None
    window: RunResult | None
    twin_window: RunResult | None
    trail: NDArray[np.float64] | None
    gains: VPPGains
    performance: Performance
    controller: str
    compare: str | None
    playing: bool
    speed: float
    control_hz: float
    since: tuple[Since, ...]
    since_t: float | None
    since_kind: str | None
    caption: str | None
    result: str | None
    twin_fault: str | None
    twin_stopped_at: float | None
    span: tuple[float, float] | None
    marks: tuple[tuple[float, float], ...] | None = None
    peaks: dict[str, list[float]] | None = None
    twin_peaks: dict[str, list[float]] | None = None

    @property
    def label(self) -> str:
        """The chosen law's label."""
        return law_label(self.controller)

    @property
    def x(self) -> NDArray[np.float64]:
        """The shown instant's modulated error x = e / rho (3,)."""
        r = self.row
        return (np.asarray(r.p) - np.asarray(r.pd)) / r.rho

    @property
    def fc(self) -> NDArray[np.float64]:
        """The shown instant's total Fc (3,) [N]."""
        return np.asarray(self.row.fc)
