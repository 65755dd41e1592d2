"""What a simulation records at each control instant, and the time series of a run.

* :class:`Record` is the raw per-instant record (what ``Simulation.drain()`` hands out);
* :class:`Sample` adds the derived per-axis quantities e = p - p_d, x = e / rho and the mode;
* :class:`RunResult` stacks the records of a whole run into arrays (named fields, one row per instant);
* :class:`Recording` is what a replay shows: the run of one law (and of a comparison beside it) on a robot.

The mode of an axis is contact reaction iff |x_i| >= 1 (outside the region D of the paper's Section II).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from vpp.columns import FORCE_KINDS, Quantity

__all__ = ["FORCE_KINDS", "NO_FORCES", "Record", "Recording", "RunResult", "Sample"]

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
    """Time series of one run, sampled at the control instants (N samples, oldest first).

    t (N,); q, qd, p, pd, e, x, s, fc, u (N, 3); rho (N,); mode (N, 3) bool,
    True = contact reaction (|x_i| >= 1). s is NaN for laws without one.
    fc_by_kind: Fc split by the kind of its source (:data:`FORCE_KINDS`), (N, 3) each, the kinds that were
    present only (:meth:`force` gives zeros for the others).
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
    fc_by_kind: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)  # a dict: a run is pickled by the worker pool
    effects: Mapping[str, float] = field(default_factory=dict)  # vpp.effects.Effects.as_json() of a run with effects; {}: ideal
    saturated_s: float = 0.0  # time some applied torque was at its limit [s] (vpp.effects)

    @classmethod
    def of(
        cls,
        t: NDArray[np.float64],
        q: NDArray[np.float64],
        p: NDArray[np.float64],
        pd: NDArray[np.float64],
        rho: NDArray[np.float64],
        fc: NDArray[np.float64],
        u: NDArray[np.float64],
        *,
        qd: NDArray[np.float64] | None = None,
        s: NDArray[np.float64] | None = None,
        fc_by_kind: Mapping[str, NDArray[np.float64]] | None = None,
        wall_s: float = math.nan,
    ) -> RunResult:
        """A run from its recorded arrays; e = p - pd, x = e / rho and the mode are derived (x = 0 where rho = 0,
        a row never written). qd and s, when not recorded, are NaN."""
        nan = np.full_like(p, math.nan)
        e = p - pd
        x = e / np.where(rho > 0.0, rho, np.inf)[:, None]
        split = dict(fc_by_kind or {})
        return cls(t, q, nan if qd is None else qd, p, pd, e, rho, x, nan if s is None else s, fc, u, np.abs(x) >= 1.0, wall_s, split)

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
        kinds = {k for r in recs for k in r.fc_by_kind}
        split = {k: rows([r.fc_by_kind.get(k, _ZERO) for r in recs]) for k in FORCE_KINDS if k in kinds}
        return cls(t, q, qd, p, pd, e, rho, x, s, fc, u, np.abs(x) >= 1.0, wall_s, split)

    @property
    def steps(self) -> int:
        return int(self.t.size - 1)

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def duration(self) -> float:
        """Recorded time from the first instant to the last [s]."""
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    def force(self, kind: str) -> NDArray[np.float64]:
        """The share of Fc of one kind of source (N, 3) [N] (zeros if none was present)."""
        if kind not in FORCE_KINDS:
            raise ValueError(f"kind must be one of {', '.join(FORCE_KINDS)}, got {kind!r}")
        f = self.fc_by_kind.get(kind)
        return np.zeros_like(self.fc) if f is None else f

    def series(self, q: Quantity) -> NDArray[np.float64]:
        """The SI values of a quantity of vpp.columns (N,) or (N, 3): a field, a share of Fc (``fc_pulse``),
        |Fc| (``fc_norm``) or the mode as 0/1 (``contact``)."""
        if q.name == "fc_norm":
            return np.linalg.norm(self.fc, axis=1)
        if q.name == "contact":
            return self.mode.astype(float)
        if q.name.startswith("fc_") and q.name[3:] in FORCE_KINDS:
            return self.force(q.name[3:])
        return np.asarray(getattr(self, q.name), dtype=float)

    def take(self, idx: NDArray[np.int64] | slice) -> RunResult:
        """The instants ``idx`` (indices in time order, or a slice) as a run of their own."""
        split = {k: f[idx] for k, f in self.fc_by_kind.items()}
        t, q, qd, p, pd, e, rho = self.t[idx], self.q[idx], self.qd[idx], self.p[idx], self.pd[idx], self.e[idx], self.rho[idx]
        x, s, fc, u, mode = self.x[idx], self.s[idx], self.fc[idx], self.u[idx], self.mode[idx]
        return RunResult(t, q, qd, p, pd, e, rho, x, s, fc, u, mode, self.wall_s, split, self.effects, self.saturated_s)

    def record(self, i: int) -> Record:
        """Instant ``i`` as a :class:`Record` (what a scene draws)."""
        s = None if math.isnan(self.s[i, 0]) else self.s[i].tolist()
        split = {k: f[i].tolist() for k, f in self.fc_by_kind.items()}
        return Record(
            float(self.t[i]),
            self.q[i].copy(),
            self.qd[i].copy(),
            self.p[i].tolist(),
            self.pd[i].tolist(),
            float(self.rho[i]),
            s,
            self.fc[i].tolist(),
            self.u[i].tolist(),
            split,
        )

    def at(self, ts: NDArray[np.float64]) -> NDArray[np.int64]:
        """For each time of ``ts``, the index of the newest instant at or before it (the first instant before the run)."""
        i = np.searchsorted(self.t, ts + 1e-9, side="right") - 1
        return np.clip(i, 0, max(self.t.size - 1, 0))


_ZERO = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Recording:
    """What a replay shows: the recorded run of one law on a robot, and of a comparison beside it.

    robot: the arm's name (vpp.robot.load); run: the chosen law's run; label: its law's label;
    rho_inf: the funnel's final half-width [m]; twin, twin_label: the comparison's run (its own instants) and
    its label, or None; twin_stopped_at: when the comparison's law failed (its arm holds its last pose from
    then on), None if it ran on; path: the desired path (m, 3) [m], None: read off the recorded p_d;
    title: what the replay is called; gains: a line naming the law's gains (the replay's subtitle), or "".
    """

    robot: str
    run: RunResult
    label: str
    rho_inf: float
    twin: RunResult | None = None
    twin_label: str | None = None
    twin_stopped_at: float | None = None
    path: NDArray[np.float64] | None = None
    title: str = "vpp replay"
    gains: str = ""

    def __post_init__(self) -> None:
        for name, run in (("run", self.run), ("twin", self.twin)):
            if run is not None and len(run) == 0:
                raise ValueError(f"{name} must hold at least one instant")
        if (self.twin is None) != (self.twin_label is None):
            raise ValueError("twin and twin_label go together")
        if not (math.isfinite(self.rho_inf) and self.rho_inf > 0.0):
            raise ValueError(f"rho_inf must be a positive length [m], got {self.rho_inf}")

    @property
    def duration(self) -> float:
        """Recorded simulated time [s]."""
        return self.run.duration
