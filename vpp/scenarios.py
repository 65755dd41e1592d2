"""The paper's Section IV experiments as schedules of disturbances for a live run, and a pulse ramp.

A scenario restarts a run at t = 0 and adds the experiment's disturbances at
the paper's instants (vpp.experiments defines them):

* ``fig4``: the tanh pulse of 10 N along x at 0.95 s, 0.1 s wide (nominal mode, Fig. 4);
* ``fig5``: the same pulse at 40 N (contact reaction, then the return, Fig. 5);
* ``fig7``: the spring obstacle, K = 1000 N/m for 0.5 s from t = 1 s, across
  the desired motion (Fig. 7).

:class:`Ramp` is the "find the threshold" experiment done live: pulses of the
paper's shape, one every ``period`` seconds with amplitudes start, start + step,
...; the first one after which some |x_i| >= 1 is the measured threshold of
this ramp (an upper bound on the largest nominal pulse at that instant of the
motion; vpp.experiments.threshold bisects it offline on fresh runs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from vpp.disturbances import AXES, Disturbance, Pulse
from vpp.errors import InvalidParameter, check_finite, check_positive
from vpp.experiments import PAPER_DURATION, paper_obstacle, paper_pulse
from vpp.robot import Robot
from vpp.trajectory import Quintic

SCENARIOS = ("fig4", "fig5", "fig7")
"""Names of the fixed scenarios, in menu order (the ramp is :class:`Ramp`)."""

PULSE_N = {"fig4": 10.0, "fig5": 40.0}
"""Pulse amplitude of the pulse scenarios [N] (the paper's Fig. 4 and Fig. 5)."""


def scenario_disturbances(name: str, robot: Robot, trajectory: Quintic | None = None) -> list[Disturbance]:
    """The disturbances of scenario ``name`` for a run starting at t = 0.

    ``trajectory``: the run's desired motion (the obstacle blocks its direction);
    default the paper's.
    """
    if name in PULSE_N:
        return [paper_pulse(PULSE_N[name], "x")]
    if name == "fig7":
        normal = trajectory.direction if trajectory is not None and any(trajectory.direction) else None
        return [paper_obstacle(robot, normal=normal)]
    raise InvalidParameter(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")


def scenario_duration(name: str) -> float:
    """How long the scenario's run lasts [s] (the paper's runs: 3 s)."""
    if name not in SCENARIOS:
        raise InvalidParameter(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    return PAPER_DURATION


@dataclass(frozen=True)
class Ramp:
    """Pulses of the paper's shape and width along ``axis``, the i-th (i = 0, 1, ...) of
    amplitude start + i step at first + i period; at most ``count`` of them."""

    start: float = 1.0
    step: float = 1.0
    period: float = 0.5
    first: float = 0.95
    count: int = 100
    axis: str = "x"

    def __post_init__(self) -> None:
        check_finite("start", self.start)
        check_positive("step", self.step)
        check_positive("period", self.period)
        check_finite("first", self.first)
        if self.axis not in AXES:
            raise InvalidParameter(f"axis must be one of x, y, z, got {self.axis!r}")
        if not isinstance(self.count, int) or self.count < 1:
            raise InvalidParameter(f"count must be an integer >= 1, got {self.count!r}")
        width = paper_pulse(1.0).width
        if self.period <= width:
            raise InvalidParameter(f"period must exceed the pulse width {width} s, got {self.period}")

    def amplitude(self, i: int) -> float:
        return self.start + i * self.step

    def pulse(self, i: int) -> Pulse:
        """The i-th pulse of the ramp."""
        if not 0 <= i < self.count:
            raise InvalidParameter(f"the ramp has pulses 0..{self.count - 1}, got {i}")
        shape = paper_pulse(self.amplitude(i), self.axis)
        return replace(shape, start=self.first + i * self.period)

    def index_at(self, t: float) -> int | None:
        """The last pulse started at or before t (None before the first)."""
        if t < self.first:
            return None
        return min(int(math.floor((t - self.first) / self.period + 1e-9)), self.count - 1)

    @property
    def end(self) -> float:
        """When the last pulse's window is over [s]."""
        return self.first + self.count * self.period
