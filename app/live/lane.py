"""One law's run inside a session: a vpp.Simulation at the law's own control rate, and its recording.

A session has one lane (the chosen law) and, while "Compare" is on, a second
lane running another law on the same task; every disturbance is given to
both (each lane its own copy: an obstacle latches its contact point per run).
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import numpy as np

from app.live.record import RECORD_HZ, Ring
from vpp.controllers import VPPGains
from vpp.disturbances import Disturbance
from vpp.laws import law, make_controller
from vpp.performance import Performance
from vpp.robot import fresh_robot
from vpp.sampling import control_rate
from vpp.simulation import SimConfig, Simulation
from vpp.trajectory import Quintic


def law_label(name: str) -> str:
    """What the page calls a law (vpp.laws is the one table of labels)."""
    return law(name).label


def ring_copy(ring: Ring) -> Ring:
    """A copy of a ring (its arrays copied): what a CSV is made from outside the session's lock."""
    return copy.deepcopy(ring)


class Since(NamedTuple):
    """One law's response since the last disturbance began: peak |Fc| [N] and largest |e| [m]."""

    law: str
    peak_force: float
    max_error: float


class Lane:
    """A vpp.Simulation of one law on one task, recorded at RECORD_HZ into a Ring (no locking: the Session locks).

    The gains and the funnel are the session's: it passes them to every call that needs them (the lane
    keeps no copy; the simulation's controller holds what it runs with).
    """

    def __init__(
        self, robot_name: str, controller: str, gains: VPPGains, delay: float, performance: Performance, trajectory: Quintic
    ) -> None:
        self.robot_name = robot_name
        self.controller_name = controller
        rate = self.rate_for(gains, performance)
        self.sim = Simulation(
            fresh_robot(robot_name),
            make_controller(controller, gains, delay),
            performance,
            trajectory,
            config=SimConfig(control_dt=1.0 / rate),
            record=True,
        )
        self.ring = Ring()
        self.carry = 0.0
        self.fault: str | None = None  # why this lane stopped (its law failed), None while it runs
        self._since: tuple[float, Since] | None = None  # (t0, the largest figures seen since t0): kept once t0 leaves the ring
        self.restart()

    @property
    def control_hz(self) -> float:
        return float(self.sim.control_rate)

    @property
    def label(self) -> str:
        return law_label(self.controller_name)

    def restart(self) -> None:
        self.fault = None
        self._since = None
        self.sim.reset()
        self.sim.drain()
        self.ring.clear()
        self.carry = 0.0
        self.ring.push(self.sim.latest_record)  # after a reset: probed at the current state

    def set_controller(self, name: str, gains: VPPGains, delay: float, performance: Performance) -> None:
        """Switch the law; the control rate follows (vpp.sampling.control_rate), the simulated time is kept."""
        self.sim.set_controller(make_controller(name, gains, delay))
        self.controller_name = name
        self._follow_rate(gains, performance)

    def set_gains(self, gains: VPPGains, performance: Performance, rate: float | None = None) -> None:
        """New gains (``rate``: the control rate they need, if the caller computed it: :func:`control_rate`)."""
        if law(self.controller_name).takes_vpp_gains:
            self.sim.set_gains(gains)
            self._follow_rate(gains, performance, rate)

    def set_performance(self, gains: VPPGains, performance: Performance, rate: float | None = None) -> None:
        self.sim.set_performance(performance)
        self._follow_rate(gains, performance, rate)

    def rate_for(self, gains: VPPGains, performance: Performance) -> float:
        """The control rate this lane's law needs with these gains and funnel (vpp.sampling.control_rate: in closed form
        for the laws taking VPP's gains, so no edit waits on it; the impedance laws have gains of their own). No lock
        needed: it reads only names, on a robot of its own."""
        if not law(self.controller_name).takes_vpp_gains:  # one figure per law and robot: vpp remembers it
            return control_rate(self.controller_name, fresh_robot(self.robot_name))
        return control_rate(self.controller_name, fresh_robot(self.robot_name), gains, performance)

    def _follow_rate(self, gains: VPPGains, performance: Performance, rate: float | None = None) -> None:
        self.sim.set_control_rate(rate if rate is not None else self.rate_for(gains, performance))

    def since(self, t0: float) -> Since:
        """Peak |Fc| and largest |e| recorded since t0 (measured). The ring keeps the last 30 s only: the largest
        figures seen since t0 are kept, so a disturbance that aged out of the ring still counts (a page asks
        several times a second)."""
        t = self.sim.t
        w = self.ring.window(t, t - t0, 10**6)
        f = float(np.linalg.norm(w.fc, axis=1).max(initial=0.0))
        e = float(np.linalg.norm(w.e, axis=1).max(initial=0.0))
        if self._since is not None and self._since[0] == t0:
            f, e = max(f, self._since[1].peak_force), max(e, self._since[1].max_error)
        out = Since(self.label, f, e)
        self._since = (t0, out)
        return out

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
        last = self.ring.last_t()
        for rec in recs[first::every]:
            if last is None or rec.t > last:  # the instant a restart recorded comes again as the first step's record
                self.ring.push(rec)
