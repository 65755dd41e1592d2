"""One law's run inside a session: a vpp.Simulation at the law's own control rate, and its recording.

A session has one lane (the chosen law) and, while "Compare" is on, a second
lane running another law on the same task; every disturbance is given to
both (each lane its own copy: an obstacle latches its contact point per run).
"""

from __future__ import annotations

import copy
import threading
from typing import Any, NamedTuple

import numpy as np

from app import record as R
from app.record import RECORD_HZ, Ring
from vpp.controllers import VPPGains
from vpp.disturbances import Disturbance, Pulse, SpringObstacle, UserSpring
from vpp.laws import LAWS, law, make_controller
from vpp.performance import Performance
from vpp.records import Record
from vpp.robot import Robot, load
from vpp.sampling import control_rate as _control_rate
from vpp.simulation import SimConfig, Simulation
from vpp.trajectory import Quintic

_robots: dict[str, Robot] = {}
_robots_lock = threading.Lock()
_rates: dict[tuple[Any, ...], float] = {}
_RATES_KEPT = 256


def fresh_robot(name: str) -> Robot:
    """A Robot of its own (own Pinocchio data) sharing the read-only models of one cached load."""
    with _robots_lock:
        proto = _robots.get(name)
        if proto is None:
            proto = _robots[name] = load(name)
    return proto.clone()


def control_rate(name: str, robot_name: str, gains: VPPGains | None = None, performance: Performance | None = None) -> float:
    """vpp.sampling.control_rate for the named robot (remembered: the impedance laws' check solves an IK)."""
    own = law(name).takes_vpp_gains  # the impedance laws have gains of their own
    key = (name, robot_name, gains if own else None, performance if own else None)
    rate = _rates.get(key)
    if rate is None:
        rate = _control_rate(name, fresh_robot(robot_name), gains if own else None, performance if own else None)
        if len(_rates) >= _RATES_KEPT:
            _rates.clear()
        _rates[key] = rate
    return rate


CONTROLLERS: dict[str, str] = {entry.label: name for name, entry in LAWS.items()}
"""Dropdown label -> vpp.laws name, in the registry's menu order."""

COMPARE_WITH = {label: name for label, name in CONTROLLERS.items() if name != "vpp"}
"""The laws the comparison lane offers."""

LABELS = {name: label for label, name in CONTROLLERS.items()}


class Since(NamedTuple):
    """One law's response since the last disturbance began: peak |Fc| [N] and largest |e| [m]."""

    law: str
    peak_force: float
    max_error: float


KINDS = (Pulse, SpringObstacle, UserSpring)
"""The disturbance kinds recorded apart (columns F_PULSE, F_OBSTACLE, F_DRAG of app.record)."""


def _row(sim: Simulation, rec: Record) -> list[float]:
    t, q, _v, p, pd, rho, _s, fc, u = rec
    split: list[float] = []
    for kind in KINDS:  # the drag spring has no damping, so the velocity is not needed
        split += sim.disturbances.force_of(kind, t, p, [0.0, 0.0, 0.0]) if sim.disturbances else [0.0, 0.0, 0.0]
    return [t, *q.tolist(), *p, *pd, rho, *fc, *u, *split]


class Lane:
    """A vpp.Simulation of one law on one task, recorded at RECORD_HZ into a Ring (no locking: the Session locks)."""

    def __init__(
        self, robot_name: str, controller: str, gains: VPPGains, delay: float, performance: Performance, trajectory: Quintic
    ) -> None:
        self.robot_name = robot_name
        self.controller_name = controller
        self.gains, self.performance = gains, performance
        rate = control_rate(controller, robot_name, gains, performance)
        controller_ = make_controller(controller, gains, delay)
        self.sim = Simulation(
            fresh_robot(robot_name), controller_, performance, trajectory, config=SimConfig(control_dt=1.0 / rate), record=True
        )
        self.ring = Ring()
        self.carry = 0.0
        self.restart()

    @property
    def control_hz(self) -> float:
        return float(self.sim.control_rate)

    @property
    def label(self) -> str:
        return law(self.controller_name).label

    def restart(self) -> None:
        self.sim.reset()
        self.sim.drain()
        self.ring.clear()
        self.carry = 0.0
        self.ring.push(_row(self.sim, self.sim.latest_record))  # after a reset: probed at the current state

    def set_controller(self, name: str, gains: VPPGains, delay: float) -> None:
        """Switch the law; the control rate follows (vpp.sampling.control_rate), the simulated time is kept."""
        self.sim.set_controller(make_controller(name, gains, delay))
        self.controller_name = name
        self._follow_rate()

    def set_gains(self, gains: VPPGains) -> None:
        self.gains = gains
        if law(self.controller_name).takes_vpp_gains:
            self.sim.set_gains(gains)
            self._follow_rate()

    def set_performance(self, performance: Performance) -> None:
        self.performance = performance
        self.sim.set_performance(performance)
        self._follow_rate()

    def _follow_rate(self) -> None:
        self.sim.set_control_rate(control_rate(self.controller_name, self.robot_name, self.gains, self.performance))

    def since(self, t0: float) -> Since:
        """Peak |Fc| and largest |e| recorded since t0 (measured)."""
        t = self.sim.t
        w = self.ring.window(t, t - t0, 10**6)
        f = np.linalg.norm(w.rows[:, R.FC : R.FC + 3], axis=1)
        e = np.linalg.norm(w.e, axis=1)
        return Since(self.label, float(f.max(initial=0.0)), float(e.max(initial=0.0)))

    def add(self, d: Disturbance) -> Disturbance:
        """Add a copy of d (a copy of its own per lane) and return it."""
        mine = copy.copy(d)
        self.sim.add_disturbance(mine)
        return mine

    def steps_for(self, want: float) -> int:
        """Control steps covering ``want`` seconds plus the carry (the remainder is carried on)."""
        dt = 1.0 / self.sim.control_rate
        want += self.carry
        n = int(want / dt + 1e-6)  # no step lost to rounding
        self.carry = want - n * dt
        return n

    def steps_to(self, t: float) -> int:
        """Control steps to reach simulated time t (a lane following another one)."""
        return max(0, int(round((t - self.sim.t) * self.sim.control_rate)))

    def step(self, n: int) -> None:
        """n control steps, recorded; a VppError propagates (the state is the last good step, recorded)."""
        if n <= 0:
            return
        k0 = self.sim.steps
        try:
            self.sim.step(n)
        finally:
            self._drain(k0)

    def _drain(self, k0: int) -> None:
        """Move the simulation's per-step records into the ring, one every 1/RECORD_HZ s."""
        recs = self.sim.drain()
        every = max(1, int(round(self.control_hz / RECORD_HZ)))
        first = (-k0) % every
        for rec in recs[first::every]:
            self.ring.push(_row(self.sim, rec))
