"""The plant between control instants: its state after every plant step, with the control held (not in the paper).

A sampled loop can oscillate with a period of two control periods while the samples hide it: read at the
control instants the error stays small, between them it does not. A :class:`PlantTrace` is what a
simulation with ``trace_plant=True`` records: the state after each of the ``substeps`` plant steps of every
control period (so the control instants are among its samples), with e = p - p_d and x = e / rho at each.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vpp.performance import Performance
from vpp.robot import Robot
from vpp.trajectory import Quintic


@dataclass(frozen=True)
class PlantTrace:
    """M plant states, oldest first: t (M,) [s]; q [rad], v [rad/s], p [m], p_dot [m/s], pd [m], e [m], x (M, 3); rho (M,) [m]."""

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    p: NDArray[np.float64]
    p_dot: NDArray[np.float64]
    pd: NDArray[np.float64]
    e: NDArray[np.float64]
    rho: NDArray[np.float64]
    x: NDArray[np.float64]

    @classmethod
    def of(
        cls,
        robot: Robot,
        trajectory: Quintic,
        performance: Performance,
        states: Sequence[tuple[float, Sequence[float], Sequence[float]]],
    ) -> PlantTrace:
        """The trace of (t, q, v) states: forward kinematics, p_d(t) and rho(t) at each."""
        n = len(states)
        t = np.fromiter((s[0] for s in states), float, n)
        q = np.array([s[1] for s in states], dtype=float).reshape(n, 3)
        v = np.array([s[2] for s in states], dtype=float).reshape(n, 3)
        p = np.empty((n, 3))
        p_dot = np.empty((n, 3))
        for i in range(n):
            pos, J = robot.position_and_jacobian(q[i])
            p[i] = pos
            p_dot[i] = np.asarray(J) @ v[i]
        pd = np.array([trajectory(float(ti))[0] for ti in t], dtype=float).reshape(n, 3)
        rho = np.fromiter((performance.terms(float(ti))[0] for ti in t), float, n)
        e = p - pd
        return cls(t, q, v, p, p_dot, pd, e, rho, e / rho[:, None])

    @property
    def max_abs_x(self) -> tuple[float, float, float]:
        """max_t |x_i(t)| over every plant step, per axis."""
        m = np.max(np.abs(self.x), axis=0)
        return float(m[0]), float(m[1]), float(m[2])

    @property
    def max_norm_x(self) -> float:
        """max_t |x(t)| (Euclidean) over every plant step."""
        return float(np.max(np.linalg.norm(self.x, axis=1)))

    @property
    def max_speed_m_per_s(self) -> float:
        """max_t |p'(t)| of the end effector over every plant step [m/s]."""
        return float(np.max(np.linalg.norm(self.p_dot, axis=1)))
