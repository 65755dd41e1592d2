"""One live simulation and everything a person can do to it (no viser here).

A :class:`Session` wraps a :class:`vpp.Simulation` with the settings the page
edits (controller, gains, funnel, task, pulse), steps it against the wall
clock, records it into a :class:`~app.record.Ring`, and turns every fault of
the simulation into a message plus a reset. All control math is vpp's.

Rules for edits: controller, gains and funnel apply live (``dataclasses.replace``
on vpp's frozen parameter types, which validate themselves); task changes
(robot, target, loop) restart the run at t = 0. A refused edit raises
:class:`vpp.InvalidParameter` (or another :class:`vpp.VppError`) and leaves the
session as it was.
"""

from __future__ import annotations

import math
import threading
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.record import RECORD_HZ, Ring
from vpp.controllers import STIFF, VPPGains
from vpp.disturbances import Pulse, SpringObstacle, UserSpring, unit
from vpp.errors import InvalidParameter, VppError, check_finite, check_positive, check_vector3
from vpp.laws import make_controller
from vpp.performance import Performance
from vpp.robot import Robot, load
from vpp.sampling import impedance_sampling_ratio
from vpp.simulation import SimConfig, Simulation
from vpp.trajectory import Quintic

CONTROLLERS: dict[str, str] = {
    "VPP (proposed)": "vpp",
    "stiff impedance": "impedance",
    "compliant impedance": "compliant",
    "switched impedance": "switched",
    "classical PPC": "ppc",
}
"""Dropdown label -> vpp.make_controller name."""

VPP_FAMILY = ("vpp", "ppc")
"""Controllers that take VPPGains (and to which Theorem 1 applies: vpp)."""

CONTROL_RATES = (1000.0, 2000.0, 5000.0, 10000.0)
"""Control rates tried in order for the stiff impedance laws [Hz]."""

ZOH_STABLE_RATIO = 1.5
"""Largest Kd dt / lambda_min(Mp) accepted (a 1-step ZOH loop is unstable above 2)."""

MAX_FRAME_S = 0.1
"""Longest wall-clock gap integrated in one advance [s]; beyond it the simulation slows down."""

STEP_S = 0.01
"""Simulated time of the single-step button [s]."""

TRAJECTORY_T = 3.0
"""Duration of one leg of the quintic [s] (SPEC §3)."""

OBSTACLE = {"duration": 0.5, "stiffness": 1000.0}
"""The spring obstacle of SPEC §3: 0.5 s, K_env = 1000 N/m."""

_robots: dict[str, Robot] = {}
_robots_lock = threading.Lock()


def fresh_robot(name: str) -> Robot:
    """A Robot of its own (own Pinocchio data) sharing the read-only models of one cached load."""
    with _robots_lock:
        proto = _robots.get(name)
        if proto is None:
            proto = _robots[name] = load(name)
    return proto.clone()


def control_rate(name: str, robot_name: str) -> float:
    """1 kHz, or the first rate of CONTROL_RATES at which the stiff impedance's ZOH loop is stable."""
    if name not in ("impedance", "switched"):
        return CONTROL_RATES[0]
    for rate in CONTROL_RATES:
        if impedance_sampling_ratio(fresh_robot(robot_name), STIFF.kd, 1.0 / rate) < ZOH_STABLE_RATIO:
            return rate
    return CONTROL_RATES[-1]


class Session:
    """A simulation stepped in real time, its settings, its recording and its faults.

    Every public method takes ``lock``; callers from other threads need not.
    """

    def __init__(self, robot: str = "paper", loop: bool = True) -> None:
        self.lock = threading.RLock()
        self.gains = VPPGains()
        self.performance = Performance()
        self.controller_name = "vpp"
        self.delay = 0.2
        self.loop = bool(loop)
        self.speed = 1.0
        self.playing = True
        self.pulse_amplitude = 40.0  # [N], the paper's contact-reaction run
        self.pulse_width = 0.1  # [s]
        self.drag_stiffness = 200.0  # [N/m]
        self.scrub_t: float | None = None
        self.ring = Ring()
        self.faults: list[str] = []
        self.revision = 0  # bumped when the task (robot, trajectory) is rebuilt
        self._carry = 0.0
        self._drag: UserSpring | None = None
        self._build(robot, None)

    # ------------------------------------------------------------------ build
    def _build(self, robot_name: str, target: Any) -> None:
        robot = fresh_robot(robot_name)
        spec = robot.spec
        pf = spec.target if target is None else check_vector3("target", target)
        if target is not None:
            robot.ik(pf)  # UnreachableTarget / SingularConfiguration: refused
        trajectory = Quintic(spec.desired_start, pf, TRAJECTORY_T, loop=self.loop)
        rate = control_rate(self.controller_name, robot_name)
        controller = make_controller(self.controller_name, self.gains, self.delay)
        self.sim = Simulation(robot, controller, self.performance, trajectory, config=SimConfig(control_dt=1.0 / rate), record=True)
        self.robot_name = robot_name
        self.target = pf
        self._restart()
        self.revision += 1

    def _restart(self) -> None:
        self.sim.reset()
        self.ring.clear()
        self._carry = 0.0
        self._drag = None
        self.scrub_t = None
        self._record_now()

    @property
    def control_hz(self) -> float:
        return 1.0 / self.sim.config.control_dt

    @property
    def t(self) -> float:
        return self.sim.t

    # ------------------------------------------------------------------ stepping
    def advance(self, wall_dt: float) -> str | None:
        """Advance by wall_dt * speed if playing; returns a fault message (the session was reset) or None."""
        with self.lock:
            if not self.playing:
                return None
            want = min(max(wall_dt, 0.0), MAX_FRAME_S) * self.speed + self._carry
            dt = self.sim.config.control_dt
            n = int(want / dt + 1e-6)  # no step lost to rounding
            self._carry = want - n * dt
            return self._step(n)

    def step_once(self) -> str | None:
        """Advance STEP_S of simulated time (the single-step button), playing or not."""
        with self.lock:
            self.scrub_t = None
            return self._step(int(round(STEP_S / self.sim.config.control_dt)))

    def _step(self, n: int) -> str | None:
        if n <= 0:
            return None
        sim = self.sim
        k0 = sim.steps
        try:
            sim.step(n)
        except VppError as exc:
            self._drain(k0)
            message = f"{type(exc).__name__} at t = {sim.t:.3f} s: {exc}"
            self.faults.append(message)
            self._restart()
            return message
        self._drain(k0)
        return None

    def _drain(self, k0: int) -> None:
        """Move the simulation's per-step records into the ring, one every 1/RECORD_HZ s."""
        recs = self.sim.drain()
        every = max(1, int(round(self.control_hz / RECORD_HZ)))
        first = (-k0) % every
        for rec in recs[first::every]:
            self.ring.push(self._row(rec))

    def _record_now(self) -> None:
        """Record the current state (after a restart: the t = 0 row)."""
        self.ring.push(self._row(self.sim.latest_record))

    def _row(self, rec: tuple[Any, ...]) -> list[float]:
        t, q, _v, p, pd, rho, _s, fc, u = rec
        by_kind = {Pulse: [0.0, 0.0, 0.0], SpringObstacle: [0.0, 0.0, 0.0], UserSpring: [0.0, 0.0, 0.0]}
        for d in self.sim.disturbances:
            acc = by_kind.get(type(d))
            if acc is not None:
                # the drag spring has no damping, so the velocity is not needed
                f = d.force(t, p, [0.0, 0.0, 0.0])
                acc[0] += f[0]
                acc[1] += f[1]
                acc[2] += f[2]
        return [t, *q.tolist(), *p, *pd, rho, *fc, *u, *by_kind[Pulse], *by_kind[SpringObstacle], *by_kind[UserSpring]]

    # ------------------------------------------------------------------ controller, gains, funnel (live)
    def set_gains(self, **changes: float) -> VPPGains:
        """Replace k, ks and/or kv (VPPGains validates them)."""
        with self.lock:
            gains = replace(self.gains, **changes)
            self.gains = gains
            if self.controller_name in VPP_FAMILY:
                self.sim.set_gains(gains)
            return gains

    def set_performance(self, **changes: float) -> Performance:
        """Replace rho0, rho_inf and/or l (Performance refuses rho_inf >= rho0)."""
        with self.lock:
            perf = replace(self.performance, **changes)
            self.performance = perf
            self.sim.set_performance(perf)
            return perf

    def set_controller(self, name: str, delay: float | None = None) -> None:
        """Switch the law (a vpp.make_controller name); the control rate follows (see control_rate)."""
        with self.lock:
            if delay is not None:
                delay = check_finite("delay", delay)
            controller = make_controller(name, self.gains, self.delay if delay is None else delay)
            self.controller_name = name
            if delay is not None:
                self.delay = delay
            self.sim.set_controller(controller)
            self._set_rate(control_rate(name, self.robot_name))

    def _set_rate(self, rate: float) -> None:
        """Change the control period keeping the simulated time (t = k dt)."""
        sim = self.sim
        if rate == self.control_hz:
            return
        sim.set_control_rate(rate)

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

    # ------------------------------------------------------------------ disturbances
    def push(self, direction: Any, amplitude: float | None = None, width: float | None = None) -> Pulse:
        """Inject the tanh pulse now, pushing the end effector along ``direction`` (so Fc = -A n)."""
        with self.lock:
            n = unit("direction", direction)
            a = check_finite("amplitude", self.pulse_amplitude if amplitude is None else amplitude)
            w = check_positive("width", self.pulse_width if width is None else width)
            pulse = Pulse.now(self.sim.t, amplitude=a, direction=(-n[0], -n[1], -n[2]), width=w)
            self.sim.add_disturbance(pulse)
            self.scrub_t = None
            return pulse

    def add_obstacle(self) -> SpringObstacle:
        """The spring obstacle of SPEC §3, appearing now where the end effector is, across the desired motion."""
        with self.lock:
            t = self.sim.t
            vd = self.sim.trajectory(t)[1]
            speed = math.sqrt(vd[0] ** 2 + vd[1] ** 2 + vd[2] ** 2)
            normal = tuple(c / speed for c in vd) if speed > 1e-9 else self.sim.trajectory.direction
            obstacle = SpringObstacle(normal=normal, t_contact=t, **OBSTACLE)  # type: ignore[arg-type]
            self.sim.add_disturbance(obstacle)
            return obstacle

    def drag(self, anchor: Any | None) -> None:
        """Pull the end effector toward ``anchor`` with a spring of drag_stiffness (None: let go)."""
        with self.lock:
            if self._drag is not None:
                self.sim.remove_disturbance(self._drag)
                self._drag = None
            if anchor is not None:
                self._drag = UserSpring(anchor=check_vector3("anchor", anchor), stiffness=self.drag_stiffness)
                self.sim.add_disturbance(self._drag)

    # ------------------------------------------------------------------ simple settings
    def set_speed(self, speed: float) -> None:
        with self.lock:
            speed = check_positive("speed", speed)
            if not 0.1 <= speed <= 2.0:
                raise InvalidParameter(f"speed must be between 0.1 and 2, got {speed}")
            self.speed = speed

    def set_playing(self, playing: bool) -> None:
        with self.lock:
            self.playing = bool(playing)
            self.scrub_t = None
            self._carry = 0.0

    def scrub(self, t: float | None) -> None:
        """Show the recorded instant t (only while paused); None shows the latest."""
        with self.lock:
            self.scrub_t = None if (t is None or self.playing) else float(t)

    # ------------------------------------------------------------------ reading
    def shown_row(self) -> NDArray[np.float64]:
        """The ring row the page shows: the scrubbed instant while paused, else the newest."""
        with self.lock:
            row = self.ring.at(self.scrub_t) if self.scrub_t is not None else self.ring.last()
            assert row is not None  # a restart records the t = 0 row
            return row

    def path(self, n: int = 60) -> NDArray[np.float64]:
        """Points of the desired path p_d over one leg (n, 3)."""
        with self.lock:
            traj = self.sim.trajectory
            ts = np.linspace(0.0, traj.T, n)
            return np.array([traj(float(t))[0] for t in ts])

    def csv(self) -> bytes:
        with self.lock:
            return self.ring.csv()
