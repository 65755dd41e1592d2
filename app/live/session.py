"""One live simulation and everything a person can do to it (no viser here).

A :class:`Session` runs the chosen law as a :class:`~app.live.lane.Lane` (a
:class:`vpp.Simulation` and its recording) and, while "Compare" is on, a
second lane running another law on the same task; it steps them against the
wall clock (the second one follows the first in simulated time, each at its
own control rate), gives every disturbance to both, and turns a fault of the
chosen law's simulation into a message plus a reset; a fault of the comparison
stops that lane alone (its ``fault`` says why) until the next restart. All
control math is vpp's.

The page reads a session only through :meth:`Session.snapshot`: one immutable
:class:`Snapshot` per frame, taken under the lock, with what the view draws and
the readout prints (and :class:`Task`, what changes only when the task is
rebuilt). It changes a session only through its methods.

Rules for edits: controller, gains and funnel apply live (``dataclasses.replace``
on vpp's frozen parameter types, which validate themselves); the gains and the
funnel are kept here once and passed to the lanes; task changes (robot,
target, loop, compare, scenario) restart the run at t = 0. A refused edit
raises :class:`vpp.InvalidParameter` (or another :class:`vpp.VppError`) and
leaves the session as it was.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.live.lane import Lane, Since, Warmer, law_label, ring_copy
from app.live.record import Ring
from app.live.scenarios import ScenarioRun
from vpp import theorem2
from vpp.controllers import VPPGains
from vpp.disturbances import Disturbance, Pulse, SpringObstacle, UserSpring, unit
from vpp.errors import InvalidParameter, VppError, check_finite, check_positive, check_vector3
from vpp.experiments import paper_obstacle
from vpp.laws import law, make_controller
from vpp.performance import Performance
from vpp.records import Record, Recording, RunResult
from vpp.robot import fresh_robot
from vpp.scenarios import PULSE_N
from vpp.trajectory import Quintic

MAX_FRAME_S = 0.1
"""Wall-clock time stepped in one piece [s]: a longer advance is stepped in pieces of this length (a scenario
looks at the run after each piece, the comparison follows after each)."""
CATCH_UP_S = 1.0
"""Longest wall-clock gap one advance catches up on [s]; beyond it the simulation slows down."""

STEP_S = 0.01
"""Simulated time of the single-step button [s]."""

TRAJECTORY_T = 3.0
"""Duration of one leg of the quintic [s] (the paper's)."""

PATH_POINTS = 60
"""Points of the desired path a Task carries."""

_mp_ranges: dict[tuple[Any, ...], tuple[float, float]] = {}
_mp_lock = threading.Lock()


def mp_range(robot_name: str, robot: Any, traj: Quintic) -> tuple[float, float]:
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


@dataclass(frozen=True)
class Wants:
    """What a page asks of this frame's snapshot beyond the state (each is a pass over a ring).

    revision: the task the page has drawn (a snapshot of another one carries its windows and trail);
    plot: a plot tick: the plot windows (window_s long, at most points) if the shown instant is not
    plotted_t (while paused: on every frame until it is); trail: the end-effector trail (trail_s, trail_points);
    text: the readout's figures (since, twin_stopped_at).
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


@dataclass(frozen=True)
class Snapshot:
    """The session at one instant, as the page shows it (immutable; arrays are copies).

    row, twin_row: the shown recorded instant of each lane (vpp.records.Record): the scrubbed instant while
    paused, else the newest (the comparison's at the same instant); window, twin_window, trail: as asked
    (:class:`Wants`), else None; since: per lane, peak |Fc| and largest |e| since the last disturbance
    began (measured; asked with ``text``); span: (oldest, newest) t of the chosen law's recording;
    twin_fault: why the comparison stopped; twin_stopped_at: when (asked with ``text``).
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
    caption: str | None
    result: str | None
    twin_fault: str | None
    twin_stopped_at: float | None
    span: tuple[float, float] | None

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


class Session:
    """A simulation stepped in real time, its settings, its recording and its faults.

    Every public method takes ``lock``; callers from other threads need not.
    """

    def __init__(self, robot: str = "paper", loop: bool = True) -> None:
        self.lock = threading.RLock()
        self.gains = VPPGains()
        self.performance = Performance()
        self.controller_name = "vpp"
        self.compare: str | None = None  # the comparison lane's law, None: off
        self.delay = 0.2
        self.loop = bool(loop)
        self.speed = 1.0
        self.playing = True
        self.wants_play = True  # the play state the person chose (a scenario's end pauses without changing it)
        self.pulse_amplitude = PULSE_N["fig4"]  # [N]: the default scenario's pulse (Fig. 4, nominal)
        self.pulse_width = 0.1  # [s]
        self.drag_stiffness = 200.0  # [N/m]
        self.scrub_t: float | None = None
        self.faults: list[str] = []
        self.revision = 0  # bumped when the task (robot, trajectory, lanes) is rebuilt
        self.scenario: ScenarioRun | None = None
        self.last_disturbance_t: float | None = None
        self._drags: list[tuple[Lane, UserSpring]] = []
        self.twin: Lane | None = None
        self._warmer = Warmer()  # the readout's figures for new gains, computed outside the lock
        self._csv: tuple[tuple[Any, ...], bytes] | None = None  # (the recording's state, its CSV): built once per state
        self._task: Task | None = None  # the task's facts, computed once per revision (by the first snapshot)
        self._build(robot, None)

    # ------------------------------------------------------------------ build
    def _build(self, robot_name: str, target: Any) -> None:
        robot = fresh_robot(robot_name)
        spec = robot.spec
        pf = spec.target if target is None else check_vector3("target", target)
        if target is not None:
            robot.ik(pf)  # UnreachableTarget / SingularConfiguration: refused
        self.trajectory = Quintic(spec.desired_start, pf, TRAJECTORY_T, loop=self.loop)
        self.lane = Lane(robot_name, self.controller_name, self.gains, self.delay, self.performance, self.trajectory)
        self.twin = self._twin(robot_name)
        self.robot_name = robot_name
        self.target = pf
        self._restart()
        self.revision += 1

    def _twin(self, robot_name: str) -> Lane | None:
        if self.compare is None:
            return None
        return Lane(robot_name, self.compare, self.gains, self.delay, self.performance, self.trajectory)

    def _restart(self, scenario: ScenarioRun | None = None) -> None:
        for lane in self.lanes:
            lane.restart()
        self._drags = []
        self.scrub_t = None
        self.last_disturbance_t = None
        self.scenario = scenario
        self.playing = self.wants_play  # a restart keeps the play state the person chose (not a scenario's end pause)

    @property
    def lanes(self) -> list[Lane]:
        return [self.lane] if self.twin is None else [self.lane, self.twin]

    @property
    def sim(self) -> Any:
        """The chosen law's vpp.Simulation (for tests and benchmarks; the page reads snapshots)."""
        return self.lane.sim

    @property
    def twin_fault(self) -> str | None:
        """Why the comparison lane stopped (its law failed), None while it runs or without one."""
        return None if self.twin is None else self.twin.fault

    @property
    def ring(self) -> Ring:
        return self.lane.ring

    @property
    def control_hz(self) -> float:
        return self.lane.control_hz

    @property
    def t(self) -> float:
        return float(self.lane.sim.t)

    # ------------------------------------------------------------------ stepping
    def advance(self, wall_dt: float) -> str | None:
        """Advance by wall_dt (at most CATCH_UP_S) times speed if playing, in pieces of MAX_FRAME_S; returns a
        fault message (the session was reset) or None."""
        with self.lock:
            left = min(max(wall_dt, 0.0), CATCH_UP_S)
            fault = None
            while self.playing and fault is None and left > 0.0:
                fault = self._step(self.lane.steps_for(min(left, MAX_FRAME_S) * self.speed))
                left -= MAX_FRAME_S
            return fault

    def step_once(self) -> str | None:
        """Advance STEP_S of simulated time (the single-step button), playing or not."""
        with self.lock:
            self.scrub_t = None
            return self._step(int(round(STEP_S * self.lane.sim.control_rate)))

    def _step(self, n: int) -> str | None:
        if self.scenario is not None:
            n = self.scenario.clamp(self.lane, n)
        if n <= 0:
            return None
        lane = self.lane
        try:
            lane.step(n)
        except VppError as exc:
            message = self._fault(lane, exc)
            kept = self.scenario.faulted(self, 0, lane.sim.t) if self.scenario is not None else None
            self._restart(kept)  # a finished ramp keeps its result on the page
            return message
        twin = self.twin
        if twin is not None and twin.fault is None:
            try:
                twin.step(twin.steps_to(lane.sim.t))
            except VppError as exc:  # the comparison stops where its law failed; the chosen law runs on
                twin.fault = self._fault(twin, exc)
                if self.scenario is not None:
                    self.scenario.faulted(self, 1, twin.sim.t)
        if self.scenario is not None:
            self.scenario.after_step(self)
        return None

    def _fault(self, lane: Lane, exc: VppError) -> str:
        message = f"{lane.label}: {type(exc).__name__} at t = {lane.sim.t:.3f} s: {exc}"
        self.faults.append(message)
        return message

    # ------------------------------------------------------------------ controller, gains, funnel (live)
    def set_gains(self, **changes: float) -> VPPGains:
        """Replace k, ks and/or kv (VPPGains validates them). The control rate they need is found outside the lock,
        and so are the readout's sampled-data figures (Warmer: the latest values only), so the ticker never waits."""
        with self.lock:
            gains, perf = replace(self.gains, **changes), self.performance
            plan = [(lane, lane.controller_name) for lane in self.lanes]
        rates = {(id(lane), name): lane.rate_for(gains, perf) for lane, name in plan}
        with self.lock:
            same, perf = self.performance is perf, self.performance  # another edit of the funnel meanwhile: rates again
            self.gains = gains
            for lane in self.lanes:
                lane.set_gains(gains, perf, rates.get((id(lane), lane.controller_name)) if same else None)
            warm = (self.controller_name, self.robot_name, gains, perf, self.lane.control_hz)
        self._warmer.want(*warm)
        return gains

    def set_performance(self, **changes: float) -> Performance:
        """Replace rho0, rho_inf and/or l (Performance refuses rho_inf >= rho0); as set_gains, nothing costly under the lock."""
        with self.lock:
            gains, perf = self.gains, replace(self.performance, **changes)
            plan = [(lane, lane.controller_name) for lane in self.lanes]
        rates = {(id(lane), name): lane.rate_for(gains, perf) for lane, name in plan}
        with self.lock:
            same = self.gains is gains
            self.performance = perf
            for lane in self.lanes:
                lane.set_performance(self.gains, perf, rates.get((id(lane), lane.controller_name)) if same else None)
            warm = (self.controller_name, self.robot_name, self.gains, perf, self.lane.control_hz)
        self._warmer.want(*warm)
        return perf

    def set_controller(self, name: str, delay: float | None = None) -> None:
        """Switch the law (a vpp.make_controller name); the control rate follows (see control_rate)."""
        with self.lock:
            if delay is not None:
                delay = check_finite("delay", delay)
            d = self.delay if delay is None else delay
            make_controller(name, self.gains, d)  # refuse before changing anything
            self.lane.set_controller(name, self.gains, d, self.performance)
            self.controller_name = name
            self.delay = d
            if self.twin is not None and law(self.twin.controller_name).switches:
                self.twin.set_controller("switched", self.gains, d, self.performance)

    def set_compare(self, name: str | None) -> None:
        """Run a second law (a make_controller name) beside the chosen one, or stop (None); restarts the run."""
        with self.lock:
            if name is not None:
                make_controller(name, self.gains, self.delay)
            self.compare = name
            self.twin = self._twin(self.robot_name)
            self._restart()
            self.revision += 1

    # ------------------------------------------------------------------ task (restarts)
    def set_robot(self, name: str) -> None:
        with self.lock:
            self._build(name, None)

    def set_target(self, target: Any) -> None:
        """A new p_df, refused (UnreachableTarget, SingularConfiguration) if IK finds no pose."""
        with self.lock:
            self._build(self.robot_name, target)

    def set_loop(self, loop: bool) -> None:
        with self.lock:
            self.loop = bool(loop)
            self._build(self.robot_name, self.target)

    def reset(self) -> None:
        with self.lock:
            self._restart()

    def run_scenario(self, name: str) -> ScenarioRun:
        """Restart and perform one of the paper's experiments (app.live.scenarios.SCENARIO_LABELS) on every lane."""
        with self.lock:
            run = ScenarioRun(name)
            self._restart(run)
            run.start(self)
            self._play()
            return run

    # ------------------------------------------------------------------ disturbances (to every lane)
    def disturb(self, d: Disturbance, start: float) -> None:
        """Give d (a copy each) to every lane; ``start``: when it begins (the readout's 'since')."""
        for lane in self.lanes:
            lane.add(d)
        self.last_disturbance_t = start
        self.scrub_t = None

    def push(self, direction: Any, amplitude: float | None = None, width: float | None = None) -> Pulse:
        """Inject the tanh pulse now, pushing the end effector along ``direction`` (so Fc = -A n)."""
        with self.lock:
            n = unit("direction", direction)
            a = check_finite("amplitude", self.pulse_amplitude if amplitude is None else amplitude)
            w = check_positive("width", self.pulse_width if width is None else width)
            pulse = Pulse.now(self.t, amplitude=a, direction=(-n[0], -n[1], -n[2]), width=w)
            self.disturb(pulse, self.t)
            self._play()  # a push on a paused run plays it (else it would wait, unseen, at the paused instant)
            return pulse

    def add_obstacle(self) -> SpringObstacle:
        """The paper's spring obstacle (vpp.experiments), appearing now where each arm is, across the desired motion."""
        with self.lock:
            t = self.t
            vd = self.trajectory(t)[1]
            speed = math.sqrt(vd[0] ** 2 + vd[1] ** 2 + vd[2] ** 2)
            normal = (vd[0] / speed, vd[1] / speed, vd[2] / speed) if speed > 1e-9 else self.trajectory.direction
            obstacle = paper_obstacle(self.lane.sim.robot, t_contact=t, normal=normal)
            self.disturb(obstacle, t)
            self._play()
            return obstacle

    def set_push(self, amplitude: float | None = None, width: float | None = None) -> None:
        """The pulse the Push buttons inject: amplitude [N] (any finite value) and duration [s] (> 0)."""
        with self.lock:
            if amplitude is not None:
                self.pulse_amplitude = check_finite("amplitude", amplitude)
            if width is not None:
                self.pulse_width = check_positive("width", width)

    def set_drag_stiffness(self, stiffness: float) -> None:
        """The stiffness [N/m] of the spring a drag of the gizmo pulls with (> 0)."""
        with self.lock:
            self.drag_stiffness = check_positive("drag stiffness", stiffness)

    def drag(self, anchor: Any | None) -> None:
        """Pull each end effector toward ``anchor`` with a spring of drag_stiffness (None: let go)."""
        with self.lock:
            spring = None if anchor is None else UserSpring(anchor=check_vector3("anchor", anchor), stiffness=self.drag_stiffness)
            starting = not self._drags
            for lane, d in self._drags:
                lane.sim.remove_disturbance(d)
            self._drags = []
            if spring is not None:
                self._drags = [(lane, spring) for lane in self.lanes]
                for lane in self.lanes:
                    lane.sim.add_disturbance(spring)  # stateless: one object for every lane
                if starting:
                    self.last_disturbance_t = self.t

    # ------------------------------------------------------------------ simple settings
    def set_speed(self, speed: float) -> None:
        with self.lock:
            speed = check_positive("speed", speed)
            if not 0.1 <= speed <= 2.0:
                raise InvalidParameter(f"speed must be between 0.1 and 2, got {speed}")
            self.speed = speed

    def set_playing(self, playing: bool) -> None:
        """Play or pause (the person's choice: a restart keeps it)."""
        with self.lock:
            self.wants_play = bool(playing)
            self.playing = bool(playing)
            self.scrub_t = None
            self.lane.carry = 0.0

    def _play(self) -> None:
        """Play (a push, an obstacle or a scenario on a paused run): the person's play state becomes playing."""
        if not self.playing:
            self.set_playing(True)
        self.wants_play = True

    def end_scenario(self) -> None:
        """A scenario reached its end: pause, keeping the person's play state for the next restart."""
        with self.lock:
            self.playing = False
            self.scrub_t = None
            self.lane.carry = 0.0

    def playing_and_span(self) -> tuple[bool, tuple[float, float] | None]:
        """(playing, the recording's (oldest, newest) t): what the run buttons and the timeline show."""
        with self.lock:
            return self.playing, self.lane.ring.span()

    def scrub(self, t: float | None) -> None:
        """Show the recorded instant t (only while paused); None shows the latest."""
        with self.lock:
            self.scrub_t = None if (t is None or self.playing) else float(t)

    # ------------------------------------------------------------------ reading
    def snapshot(self, wants: Wants = Wants()) -> Snapshot:
        """The session now, as the page shows it, with what ``wants`` asks for (one pass under the lock)."""
        with self.lock:
            task = self._task
            if task is None or task.revision != self.revision:
                task = self._task = self._task_facts()
            twin = self.twin
            row = self.shown_row()
            twin_row = self.shown_row(twin) if twin is not None else None
            t = row.t
            rebuilt = task.revision != wants.revision
            plot = (rebuilt or t != wants.plotted_t) and (rebuilt or wants.plot or not self.playing)
            window = self.lane.ring.window(t, wants.window_s, wants.points) if plot else None
            twin_window = twin.ring.sample(window.t) if window is not None and twin is not None else None
            trail = self.lane.ring.trail(t, wants.trail_s, wants.trail_points) if wants.trail or rebuilt else None
            text = wants.text or rebuilt
            fault = self.twin_fault
            return Snapshot(
                task=task,
                t=t,
                row=row,
                twin_row=twin_row,
                window=window,
                twin_window=twin_window,
                trail=trail,
                gains=self.gains,
                performance=self.performance,
                controller=self.controller_name,
                compare=self.compare,
                playing=self.playing,
                speed=self.speed,
                control_hz=self.lane.control_hz,
                since=tuple(self.since_disturbance()) if text else (),
                since_t=self.last_disturbance_t,
                caption=None if self.scenario is None else self.scenario.caption,
                result=None if self.scenario is None else self.scenario.result,
                twin_fault=fault,
                twin_stopped_at=float(twin.sim.t) if text and twin is not None and fault is not None else None,
                span=self.lane.ring.span(),
            )

    def _task_facts(self) -> Task:
        robot, traj = self.lane.sim.robot, self.trajectory
        target = self.target
        return Task(
            revision=self.revision,
            robot_name=self.robot_name,
            target=(float(target[0]), float(target[1]), float(target[2])),
            path=self.path(PATH_POINTS),
            mp_range=mp_range(self.robot_name, robot, traj),
            initial_error=float(np.max(np.abs(theorem2.initial_error(robot, traj)))),
            twin_label=None if self.twin is None else self.twin.label,
        )

    def shown_row(self, lane: Lane | None = None) -> Record:
        """The recorded instant the page shows: the scrubbed one while paused, else the newest (of ``lane``, default the chosen law's)."""
        with self.lock:
            ring = (lane or self.lane).ring
            if self.scrub_t is not None:
                row = ring.at(self.scrub_t)
            elif lane is None or lane is self.lane:
                row = ring.last()
            else:
                row = ring.at(self.lane.ring.last_t())  # type: ignore[arg-type]
            assert row is not None  # a restart records the t = 0 row
            return row

    def since_disturbance(self) -> list[Since]:
        """For each lane: peak |Fc| and largest |e| since the last disturbance began (empty if none yet)."""
        with self.lock:
            t0 = self.last_disturbance_t
            return [] if t0 is None else [lane.since(t0) for lane in self.lanes]

    def path(self, n: int = 60) -> NDArray[np.float64]:
        """Points of the desired path p_d over one leg (n, 3)."""
        with self.lock:
            traj = self.trajectory
            ts = np.linspace(0.0, traj.T, n)
            return np.array([traj(float(t))[0] for t in ts])

    def recording(self) -> Recording:
        """The recording as a replay shows it (copies): the robot, the chosen law's run and label, the
        comparison's (None without one) and when its law failed (None if it runs), the desired path, rho_inf
        [m], and the law's gains as the replay's subtitle."""
        with self.lock:
            twin = self.twin
            label = self.lane.label
            g, perf = self.gains, self.performance
            gains = f"k {g.k:g} m/s, ks {g.ks:g} 1/s, Kv {g.kv:g} N s/m, ρ0 {perf.rho0 * 1e3:g} mm, ρ∞ {perf.rho_inf * 1e3:g} mm"
            return Recording(
                robot=self.robot_name,
                run=self.lane.ring.run(),
                label=label,
                rho_inf=float(perf.rho_inf),
                twin=None if twin is None else twin.ring.run(),
                twin_label=None if twin is None else twin.label,
                twin_stopped_at=float(twin.sim.t) if twin is not None and twin.fault is not None else None,
                path=self.path(PATH_POINTS),
                title=f"vpp replay: {label}" + (f" vs {twin.label}" if twin is not None else "") + f" on the {self.robot_name} arm",
                gains=gains if law(self.controller_name).takes_vpp_gains else f"ρ0 {perf.rho0 * 1e3:g} mm, ρ∞ {perf.rho_inf * 1e3:g} mm",
            )

    def csv(self) -> bytes:
        """The recording of the chosen law, and the comparison's beside it (cmp_ columns) while it runs."""
        with self.lock:  # the rings copied under the lock, the text made outside it, once per recording state
            lane, twin = self.lane, self.twin
            theirs = None if twin is None else (twin.label, twin.ring.last_t())
            state = (self.revision, id(lane), lane.ring.last_t(), len(lane.ring), theirs)
            if self._csv is not None and self._csv[0] == state:
                return self._csv[1]
            ring, label = ring_copy(lane.ring), lane.label
            other = None if twin is None else (twin.label, ring_copy(twin.ring))
        text = ring.csv(label, other)
        with self.lock:
            self._csv = (state, text)
        return text
