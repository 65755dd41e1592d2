"""What a simulation records at each control instant, and the time series of a run.

* :class:`Record` is the raw per-instant record (what ``Simulation.drain()`` hands out);
* :class:`Sample` adds the derived per-axis quantities e = p - p_d, x = e / rho and the mode;
* :class:`RunResult` stacks the records of a whole run into arrays.

The mode of an axis is contact reaction iff |x_i| >= 1 (outside the region D of the paper's Section II).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

NO_FORCES: Mapping[str, list[float]] = MappingProxyType({})
"""The split of Fc when no disturbance is present (read-only)."""


class Record(NamedTuple):
    """The state of a simulation at one control instant t (all vectors have 3 entries, plain floats).

    q, v:  joint angles [rad] and speeds [rad/s] (numpy (3,))
    p, pd: end-effector and desired position [m]
    rho:   the performance function rho(t) [m]
    s:     the sliding variable s = p' - p_r' [m/s] (None for laws without one)
    fc:    the contact force Fc the robot exerts [N]
    u:     the joint torques [N m], held until the next instant (zero-order hold)
    fc_by_kind: Fc split by the kind of its source (vpp.disturbances: "pulse", "obstacle", "drag"), the kinds
           present only; empty when no disturbance is present
    """

    t: float
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    p: list[float]
    pd: list[float]
    rho: float
    s: list[float] | None
    fc: list[float]
    u: list[float]
    fc_by_kind: Mapping[str, list[float]] = NO_FORCES


class Sample(NamedTuple):
    """A :class:`Record` with the derived tracking error e, modulated error x = e / rho and mode per axis."""

    t: float
    q: list[float]
    v: list[float]
    p: list[float]
    pd: list[float]
    e: list[float]
    rho: float
    x: list[float]
    s: list[float] | None
    fc: list[float]
    u: list[float]
    mode: tuple[bool, bool, bool]  # True = contact reaction (|x_i| >= 1)

    @property
    def nominal(self) -> bool:
        return not any(self.mode)

    @classmethod
    def of(cls, r: Record) -> Sample:
        e = [r.p[i] - r.pd[i] for i in range(3)]
        x = [ei / r.rho for ei in e]
        mode = (abs(x[0]) >= 1.0, abs(x[1]) >= 1.0, abs(x[2]) >= 1.0)
        return cls(r.t, r.q.tolist(), r.v.tolist(), list(r.p), list(r.pd), e, r.rho, x, r.s, list(r.fc), list(r.u), mode)


@dataclass(frozen=True)
class RunResult:
    """Time series of one run, sampled at the control instants (N samples).

    t (N,); q, qd, p, pd, e, x, s, fc, u (N, 3); rho (N,); mode (N, 3) bool,
    True = contact reaction (|x_i| >= 1). s is NaN for laws without one.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    p: NDArray[np.float64]
    pd: NDArray[np.float64]
    e: NDArray[np.float64]
    rho: NDArray[np.float64]
    x: NDArray[np.float64]
    s: NDArray[np.float64]
    fc: NDArray[np.float64]
    u: NDArray[np.float64]
    mode: NDArray[np.bool_]
    wall_s: float

    @classmethod
    def from_records(cls, recs: Sequence[Record], wall_s: float) -> RunResult:
        n = len(recs)

        def rows(values: object) -> NDArray[np.float64]:
            return np.array(values, dtype=float).reshape(n, 3)

        t = np.fromiter((r.t for r in recs), float, n)
        rho = np.fromiter((r.rho for r in recs), float, n)
        p, pd = rows([r.p for r in recs]), rows([r.pd for r in recs])
        s = rows([r.s if r.s is not None else (math.nan,) * 3 for r in recs])
        e = p - pd
        x = e / rho[:, None]
        q, qd = rows([r.q for r in recs]), rows([r.v for r in recs])
        fc, u = rows([r.fc for r in recs]), rows([r.u for r in recs])
        return cls(t, q, qd, p, pd, e, rho, x, s, fc, u, np.abs(x) >= 1.0, wall_s)

    @property
    def steps(self) -> int:
        return int(self.t.size - 1)
