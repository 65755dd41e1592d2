"""Desired end-effector trajectories p_d(t) with their first two derivatives (Section IV).

Quintic: p_d(t) = p0 + (pf - p0) (10 tau^3 - 15 tau^4 + 6 tau^5), tau = t / T, held at pf after T.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from vpp.errors import check_positive, check_vector3

if TYPE_CHECKING:
    from vpp.robot import Robot

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Quintic:
    """Rest-to-rest fifth-order polynomial from p0 to pf in T seconds, held at pf afterwards.

    With ``loop=True`` it goes out and back forever (period 2T): a demo that never stops.
    """

    p0: Vec3
    pf: Vec3
    T: float = 3.0
    loop: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "p0", check_vector3("p0", self.p0))
        object.__setattr__(self, "pf", check_vector3("pf", self.pf))
        object.__setattr__(self, "T", check_positive("T", self.T))

    def __call__(self, t: float) -> tuple[list[float], list[float], list[float]]:
        """(p_d, p_d', p_d'') at time t, as lists of 3 floats."""
        T = self.T
        a, b = self.p0, self.pf
        if self.loop:
            phase = t % (2.0 * T)
            if phase >= T:
                a, b = b, a
                phase -= T
            tau = phase / T
        else:
            tau = t / T
            if tau >= 1.0:
                return [b[0], b[1], b[2]], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
            if tau <= 0.0:
                return [a[0], a[1], a[2]], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        t2 = tau * tau
        t3 = t2 * tau
        s = t3 * (10.0 - 15.0 * tau + 6.0 * t2)
        sd = 30.0 * t2 * (1.0 - 2.0 * tau + t2) / T
        sdd = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / (T * T)
        d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        return (
            [a[0] + d0 * s, a[1] + d1 * s, a[2] + d2 * s],
            [d0 * sd, d1 * sd, d2 * sd],
            [d0 * sdd, d1 * sdd, d2 * sdd],
        )

    @property
    def direction(self) -> Vec3:
        """Unit vector from p0 to pf (the direction of motion)."""
        d = [self.pf[i] - self.p0[i] for i in range(3)]
        n = sum(c * c for c in d) ** 0.5
        if n == 0.0:
            return (0.0, 0.0, 0.0)
        return (d[0] / n, d[1] / n, d[2] / n)


def paper_trajectory(robot: Robot, loop: bool = False, T: float = 3.0) -> Quintic:
    """The task of docs/model.md §3: quintic from p_d0 = p_e(0) - 1 mm to p_df in T = 3 s."""
    spec = robot.spec
    return Quintic(spec.desired_start, spec.target, T, loop=loop)
