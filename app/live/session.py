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

Rules for edits: controller, gains and funnel apply live (new values of vpp's
frozen parameter types, which validate themselves); the gains and the
funnel are kept here once and passed to the lanes; task changes (robot,
target, loop, compare, scenario) restart the run at t = 0. A refused edit
raises :class:`vpp.InvalidParameter` (or another :class:`vpp.VppError`) and
leaves the session as it was.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.live import costs, export
from app.live.checks import Key, StabilityChecks, key_of
from app.live.lane import Lane, Since, ring_copy
from app.live.record import Ring
from app.live.scenarios import ScenarioRun
from app.live.snapshot import PATH_POINTS, Snapshot, Task, Wants, desired_path, pushes
from vpp.controllers import SWITCH_DELAY_S, VPPGains
from vpp.disturbances import PAPER_PULSE_S, Disturbance, Pulse, SpringObstacle, UserSpring, unit
from vpp.effects import IDEAL, Effects
from vpp.errors import InvalidParameter, VppError, check_finite, check_positive, check_vector3
from vpp.experiments import paper_obstacle
from vpp.laws import law, make_controller
from vpp.performance import Performance
from vpp.records import Record, Recording
from vpp.robot import fresh_robot
from vpp.sampling import Stability
from vpp.scenarios import PULSE_N
from vpp.simulation import Simulation
from vpp.trajectory import Quintic

MAX_FRAME_S = 0.1
"""Wall-clock time stepped in one piece [s]: a longer advance is stepped in pieces of this length (a scenario
looks at the run after each piece, the comparison follows after each)."""
CATCH_UP_S = 1.0
"""Longest wall-clock gap one advance catches up on [s]; beyond it the simulation slows down."""

PLAIN = Wants()
"""A snapshot's default asks: the state only (and what a task rebuilt carries)."""

STEP_S = 0.01
"""Simulated time of the single-step button [s]."""

TRAJECTORY_T = 3.0
"""Duration of one leg of the quintic [s] (the paper's)."""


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
        self.delay = SWITCH_DELAY_S
        self.loop = bool(loop)
        self.speed = 1.0
        self.playing = True
        self.wants_play = True  # the play state the person chose (a scenario's end pauses without changing it)
        self.pulse_amplitude = PULSE_N["fig4"]  # [N]: the default scenario's pulse (Fig. 4, nominal)
        self.pulse_width = PAPER_PULSE_S  # [s]
        self.drag_stiffness = 200.0  # [N/m]
        self.scrub_t: float | None = None
        self.faults: list[str] = []
        self.revision = 0  # bumped when the task (robot, trajectory, lanes) is rebuilt
        self.scenario: ScenarioRun | None = None
        self.last_disturbance_t: float | None = None
        self.last_disturbance_kind: str | None = None  # its source's kind (vpp.disturbances: "pulse", "obstacle", "drag")
        self._drags: list[tuple[Lane, UserSpring]] = []
        self.twin: Lane | None = None
        self.checks = StabilityChecks()  # the readout's sampled-data figures, checked in a bounded pool (latest values only)
        self._csv = export.CsvCache()  # the recording's CSV, built once per recording state
        self._task: Task | None = None  # the task's facts, computed once per revision (by the first snapshot)
        self.effects: Effects = IDEAL  # a real arm's effects (vpp.effects) on every lane; Reset and a new task keep them
        self._build(robot, None)

    # ------------------------------------------------------------------ build
    def _build(self, robot_name: str, target: ArrayLike | None) -> None:
        robot = fresh_robot(robot_name)
        spec = robot.spec
        pf = spec.target if target is None else check_vector3("target", target)
        if target is not None:
            robot.ik(pf)  # UnreachableTarget / SingularConfiguration: refused
        self.trajectory = Quintic(spec.desired_start, pf, TRAJECTORY_T, loop=self.loop)
        self.lane = Lane(robot_name, self.controller_name, self.gains, self.delay, self.performance, self.trajectory)
        self.twin = self._twin(robot_name)
        self._give_effects()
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
        self.last_disturbance_kind = None
        self.scenario = scenario
        self.playing = self.wants_play  # a restart keeps the play state the person chose (not a scenario's end pause)

    @property
    def lanes(self) -> list[Lane]:
        return [self.lane] if self.twin is None else [self.lane, self.twin]

    @property
    def sim(self) -> Simulation:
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
    def set_gains(self, *, k: float | None = None, ks: float | None = None, kv: float | None = None) -> VPPGains:
        """Replace k [m/s], ks [1/s] and/or kv [N s/m] (None: kept; VPPGains validates them). The control rate they
        need is found outside the lock, and the readout's sampled-data figures are asked of the bounded check pool
        (app.live.checks: the latest values only, paid by the edit's payer), so neither the ticker nor the edit waits
        on them."""
        with self.lock:
            g = self.gains
            gains = VPPGains(k=g.k if k is None else k, ks=g.ks if ks is None else ks, kv=g.kv if kv is None else kv)
            perf = self.performance
            plan = [(lane, lane.controller_name) for lane in self.lanes]
        rates = {(id(lane), name): lane.rate_for(gains, perf) for lane, name in plan}
        with self.lock:
            same, perf = self.performance is perf, self.performance  # another edit of the funnel meanwhile: rates again
            self.gains = gains
            for lane in self.lanes:
                lane.set_gains(gains, perf, rates.get((id(lane), lane.controller_name)) if same else None)
            key = key_of(self.controller_name, self.robot_name, gains, perf, self.lane.control_hz)
        self.checks.want(key, costs.payer())
        return gains

    def set_performance(self, *, rho0: float | None = None, rho_inf: float | None = None, l: float | None = None) -> Performance:
        """Replace rho0 [m], rho_inf [m] and/or l [1/s] (None: kept; Performance refuses rho_inf >= rho0); as set_gains,
        nothing costly under the lock."""
        with self.lock:
            f = self.performance
            gains = self.gains
            perf = Performance(
                rho0=f.rho0 if rho0 is None else rho0, rho_inf=f.rho_inf if rho_inf is None else rho_inf, l=f.l if l is None else l
            )
            plan = [(lane, lane.controller_name) for lane in self.lanes]
        rates = {(id(lane), name): lane.rate_for(gains, perf) for lane, name in plan}
        with self.lock:
            same = self.gains is gains
            self.performance = perf
            for lane in self.lanes:
                lane.set_performance(self.gains, perf, rates.get((id(lane), lane.controller_name)) if same else None)
            key = key_of(self.controller_name, self.robot_name, self.gains, perf, self.lane.control_hz)
        self.checks.want(key, costs.payer())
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
            key = key_of(name, self.robot_name, self.gains, self.performance, self.lane.control_hz)
        self.checks.want(key, costs.payer())  # the readout's figures for the new law, paid by who switched

    def set_compare(self, name: str | None) -> None:
        """Run a second law (a make_controller name) beside the chosen one, or stop (None); restarts the run."""
        with self.lock:
            if name is not None:
                make_controller(name, self.gains, self.delay)
            self.compare = name
            self.twin = self._twin(self.robot_name)
            self._give_effects()
            self._restart()
            self.revision += 1

    def set_effects(
        self,
        *,
        delay_periods: int | None = None,
        noise_v: float | None = None,
        velocity_filter_hz: float | None = None,
        payload_kg: float | None = None,
        torque_limit: float | None = None,
    ) -> Effects:
        """Replace the real-arm effects the page sets (None: kept; vpp.effects.Effects validates them): the delay
        [control periods], the noise on the measured joint speeds [rad/s], the velocity filter's cut-off [Hz], the
        unmodelled payload [kg] and the torque limit [N m], on both laws' simulations."""
        with self.lock:
            old = self.effects
            fx = Effects(
                delay_periods=old.delay_periods if delay_periods is None else delay_periods,
                noise_q=old.noise_q,
                noise_v=old.noise_v if noise_v is None else noise_v,
                velocity_filter_hz=old.velocity_filter_hz if velocity_filter_hz is None else velocity_filter_hz,
                payload_kg=old.payload_kg if payload_kg is None else payload_kg,
                torque_limit=old.torque_limit if torque_limit is None else torque_limit,
                seed=old.seed,
            )
            self.effects = fx
            self._give_effects()
            return fx

    def _give_effects(self) -> None:
        for lane in self.lanes:
            lane.sim.set_effects(self.effects)

    # ------------------------------------------------------------------ task (restarts)
    def set_robot(self, name: str) -> None:
        with self.lock:
            self._build(name, None)

    def set_target(self, target: ArrayLike) -> None:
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
        self.last_disturbance_kind = getattr(d, "kind", None)
        self.scrub_t = None

    def push(self, direction: ArrayLike, amplitude: float | None = None, width: float | None = None) -> Pulse:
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

    def drag(self, anchor: ArrayLike | None) -> None:
        """Pull each end effector toward ``anchor`` with a spring of drag_stiffness (None: let go).

        A drag that starts on a paused run plays it, as a push does: a spring held on a still run would pull nothing,
        and be gone by the time Play is pressed."""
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
                    self.last_disturbance_kind = UserSpring.kind
                    self._play()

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
    def snapshot(self, wants: Wants = PLAIN) -> Snapshot:
        """The session now, as the page shows it, with what ``wants`` asks for (one pass under the lock)."""
        with self.lock:
            task = self._task
            if task is None or task.revision != self.revision:
                twin_label = None if self.twin is None else self.twin.label
                task = self._task = Task.of(self.revision, self.robot_name, self.lane.sim.robot, self.trajectory, twin_label)
            lane, twin = self.lane, self.twin
            row = self.shown_row()
            twin_row = self.shown_row(twin) if twin is not None else None
            t = row.t
            rebuilt = task.revision != wants.revision
            plot = (rebuilt or t != wants.plotted_t) and (rebuilt or wants.plot or not self.playing)
            window = lane.ring.window(t, wants.window_s, wants.points) if plot else None
            twin_window = twin.ring.sample(window.t) if window is not None and twin is not None else None
            trail = lane.ring.trail(t, wants.trail_s, wants.trail_points) if wants.trail or rebuilt else None
            text = wants.text or rebuilt
            shown = wants.shown_t if not rebuilt and wants.shown_t is not None and wants.shown_t < t else None
            fault = self.twin_fault
            scenario = self.scenario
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
                control_hz=lane.control_hz,
                since=tuple(self.since_disturbance()) if text else (),
                since_t=self.last_disturbance_t,
                since_kind=self.last_disturbance_kind,
                caption=None if scenario is None else scenario.caption,
                result=None if scenario is None else scenario.result,
                twin_fault=fault,
                twin_stopped_at=float(twin.sim.t) if text and twin is not None and fault is not None else None,
                span=lane.ring.span(),
                marks=tuple(pushes(lane.ring.window(t, wants.window_s, 10**6))) if window is not None else None,
                peaks=lane.ring.peaks(shown, t) if shown is not None else None,
                twin_peaks=twin.ring.peaks(shown, t) if shown is not None and twin is not None else None,
            )

    def stability_key(self, snap: Snapshot) -> Key:
        """What the sampled-data figures of ``snap``'s loop depend on (app.live.checks)."""
        return key_of(snap.controller, snap.task.robot_name, snap.gains, snap.performance, snap.control_hz)

    def stability(self, snap: Snapshot) -> Stability | None:
        """vpp.sampling.zoh_stability of ``snap``'s loop if it is known, else None (it is being checked: the readout
        says so); never computed here (app.live.checks)."""
        return self.checks.get(self.stability_key(snap))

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

    def path(self, n: int = PATH_POINTS) -> NDArray[np.float64]:
        """Points of the desired path p_d over one leg (n, 3)."""
        with self.lock:
            return desired_path(self.trajectory, n)

    def recording_state(self) -> export.State:
        """What the recording's content depends on now (equal states: equal exports): the task's revision, the
        chosen law's lane and its newest instant and length, the comparison's label, newest instant and whether it
        failed, the gains and the funnel (a replay's subtitle), and the real-arm effects (its title)."""
        with self.lock:
            lane, twin = self.lane, self.twin
            theirs = None if twin is None else (twin.label, twin.ring.last_t(), twin.fault is not None)
            state = (self.revision, id(lane), lane.label, lane.ring.last_t(), len(lane.ring), theirs, self.gains, self.performance)
            return (*state, lane.sim.effects)

    def recording(self) -> Recording:
        """The recording as a replay shows it (copies): the robot, the chosen law's run and label, the comparison's
        (None without one) and when its law failed (None if it runs), the desired path, rho_inf [m], and the law's
        gains as the replay's subtitle (app.live.export.subtitle)."""
        with self.lock:
            twin, label, name = self.twin, self.lane.label, self.robot_name
            fx = self.lane.sim.effects  # a real arm's effects (vpp.effects): named in the title unless ideal
            return Recording(
                robot=name,
                run=self.lane.ring.run(),
                label=label,
                rho_inf=float(self.performance.rho_inf),
                twin=None if twin is None else twin.ring.run(),
                twin_label=None if twin is None else twin.label,
                twin_stopped_at=float(twin.sim.t) if twin is not None and twin.fault is not None else None,
                path=self.path(PATH_POINTS),
                title=f"vpp replay: {label}"
                + (f" vs {twin.label}" if twin is not None else "")
                + f" on the {name} arm"
                + ("" if fx.ideal else f" ({fx.label()})"),
                gains=export.subtitle(self.controller_name, self.gains, self.performance),
            )

    def recording_and_state(self) -> tuple[Recording, export.State]:
        """The recording and the state it is of, read in one hold of the lock (equal states: equal replays)."""
        with self.lock:
            return self.recording(), self.recording_state()

    def csv(self) -> bytes:
        """The recording of the chosen law, and the comparison's beside it (cmp_ columns) while it runs: made outside
        the lock, once per recording state (app.live.export.CsvCache)."""
        return self._csv.csv(self.lock, self.recording_state, self._csv_rings)

    def _csv_rings(self) -> export.Rings:
        """Copies of what a CSV is made of (under the lock): the chosen law's ring and label, the comparison's."""
        lane, twin = self.lane, self.twin
        fx = lane.sim.effects
        label = lane.label + ("" if fx.ideal else f"; {fx.label()}")  # the CSV's "law:" line names the effects
        return ring_copy(lane.ring), label, None if twin is None else (twin.label, ring_copy(twin.ring))
