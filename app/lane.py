"""One law's run inside a session: a vpp.Simulation at the law's own control rate, and its recording.

A session has one lane (the chosen law) and, while "Compare" is on, a second
lane running another law on the same task; every disturbance is given to
both (each lane its own copy: an obstacle latches its contact point per run).
"""

from __future__ import annotations

import copy
import threading
from dataclasses import replace
from typing import Any

import numpy as np

from app.record import RECORD_HZ, Ring
from vpp.controllers import STIFF, VPPGains, make_controller
from vpp.disturbances import Disturbance, Pulse, SpringObstacle, UserSpring
from vpp.performance import Performance
from vpp.robot import Robot, load
from vpp.sampling import impedance_sampling_ratio
from vpp.simulation import SimConfig, Simulation
from vpp.trajectory import Quintic

VPP_FAMILY = ("vpp", "ppc")
"""Controllers that take VPPGains (and to which Theorem 1 applies: vpp)."""

CONTROL_RATES = (1000.0, 2000.0, 5000.0, 10000.0)
"""Control rates tried in order for the stiff impedance laws [Hz]."""

ZOH_STABLE_RATIO = 1.5
"""Largest Kd dt / lambda_min(Mp) accepted (a 1-step ZOH loop is unstable above 2)."""

_robots: dict[str, Robot] = {}
_robots_lock = threading.Lock()
_rates: dict[tuple[str, str], float] = {}


def fresh_robot(name: str) -> Robot:
    """A Robot of its own (own Pinocchio data) sharing the read-only models of one cached load."""
    with _robots_lock:
        proto = _robots.get(name)
        if proto is None:
            proto = _robots[name] = load(name)
    r = copy.copy(proto)
    r.data = proto.model.createData()
    return r


def control_rate(name: str, robot_name: str) -> float:
    """1 kHz, or the first rate of CONTROL_RATES at which the stiff impedance's ZOH loop is stable."""
    if name not in ("impedance", "switched"):
        return CONTROL_RATES[0]
    key = (name, robot_name)
    if key not in _rates:
        rate = CONTROL_RATES[-1]
        for r in CONTROL_RATES:
            if impedance_sampling_ratio(fresh_robot(robot_name), STIFF.kd, 1.0 / r) < ZOH_STABLE_RATIO:
                rate = r
                break
        _rates[key] = rate
    return _rates[key]


def _row(sim: Simulation, rec: tuple[Any, ...]) -> list[float]:
    t, q, _v, p, pd, rho, _s, fc, u = rec
    by_kind = {Pulse: [0.0, 0.0, 0.0], SpringObstacle: [0.0, 0.0, 0.0], UserSpring: [0.0, 0.0, 0.0]}
    for d in sim.disturbances:
        acc = by_kind.get(type(d))
        if acc is not None:
            f = d.force(t, p, [0.0, 0.0, 0.0])  # the drag spring has no damping, so the velocity is not needed
            acc[0] += f[0]
            acc[1] += f[1]
            acc[2] += f[2]
    return [t, *q.tolist(), *p, *pd, rho, *fc, *u, *by_kind[Pulse], *by_kind[SpringObstacle], *by_kind[UserSpring]]


class Lane:
    """A vpp.Simulation of one law on one task, recorded at RECORD_HZ into a Ring (no locking: the Session locks)."""

    def __init__(
        self, robot_name: str, controller: str, gains: VPPGains, delay: float, performance: Performance, trajectory: Quintic
    ) -> None:
        self.robot_name = robot_name
        self.controller_name = controller
        rate = control_rate(controller, robot_name)
        law = make_controller(controller, gains, delay)
        self.sim = Simulation(fresh_robot(robot_name), law, performance, trajectory, config=SimConfig(control_dt=1.0 / rate), record=True)
        self.ring = Ring()
        self.carry = 0.0
        self.restart()

    @property
    def control_hz(self) -> float:
        return 1.0 / self.sim.config.control_dt

    def restart(self) -> None:
        self.sim.reset()
        self.sim.history.clear()
        self.ring.clear()
        self.carry = 0.0
        s = self.sim.latest  # after a reset: probed at the current state
        self.ring.push(_row(self.sim, (s.t, np.asarray(s.q), None, s.p, s.pd, s.rho, s.s, s.fc, s.u)))

    def set_controller(self, name: str, gains: VPPGains, delay: float) -> None:
        """Switch the law; the control rate follows (see control_rate), the simulated time is kept."""
        law = make_controller(name, gains, delay)
        self.controller_name = name
        self.sim.set_controller(law)
        rate = control_rate(name, self.robot_name)
        if rate != self.control_hz:
            t = self.sim.t
            self.sim.config = replace(self.sim.config, control_dt=1.0 / rate)
            self.sim.k = int(round(t * rate))

    def set_gains(self, gains: VPPGains) -> None:
        if self.controller_name in VPP_FAMILY:
            self.sim.set_gains(gains)

    def add(self, d: Disturbance) -> Disturbance:
        """Add a copy of d (a copy of its own per lane) and return it."""
        mine = copy.copy(d)
        self.sim.add_disturbance(mine)
        return mine

    def steps_for(self, want: float) -> int:
        """Control steps covering ``want`` seconds plus the carry (the remainder is carried on)."""
        dt = self.sim.config.control_dt
        want += self.carry
        n = int(want / dt + 1e-6)  # no step lost to rounding
        self.carry = want - n * dt
        return n

    def steps_to(self, t: float) -> int:
        """Control steps to reach simulated time t (a lane following another one)."""
        return max(0, int(round((t - self.sim.t) / self.sim.config.control_dt)))

    def step(self, n: int) -> None:
        """n control steps, recorded; a VppError propagates (the state is the last good step, recorded)."""
        if n <= 0:
            return
        k0 = self.sim.k
        try:
            self.sim.step(n)
        finally:
            self._drain(k0)

    def _drain(self, k0: int) -> None:
        """Move the simulation's per-step records into the ring, one every 1/RECORD_HZ s."""
        recs = self.sim.history
        self.sim.history = []
        every = max(1, int(round(self.control_hz / RECORD_HZ)))
        first = (-k0) % every
        for rec in recs[first::every]:
            self.ring.push(_row(self.sim, rec))
