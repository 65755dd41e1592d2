"""The session recording: a ring buffer of the last 30 s, sampled at 100 Hz, and its CSV export.

One row per recorded control instant (every ``DECIMATION``-th control step):
time, joint angles, end-effector and desired positions, rho, the total Fc,
the torques, and Fc split by source (pulse, obstacle, drag). Fc is the force
the robot exerts on the environment (vpp.disturbances); the force *on* the robot is -Fc.
Derived quantities (e = p - pd, x = e / rho, the mode) are computed on read.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from vpp.tables import csv_text

RECORD_HZ = 100.0
"""Rows per simulated second."""
SPAN_S = 30.0
"""Length of the ring [s]."""

COLUMNS = (
    ["t"]
    + [f"q{i + 1}" for i in range(3)]
    + [f"p_{a}" for a in "xyz"]
    + [f"pd_{a}" for a in "xyz"]
    + ["rho"]
    + [f"fc_{a}" for a in "xyz"]
    + [f"u{i + 1}" for i in range(3)]
    + [f"fc_pulse_{a}" for a in "xyz"]
    + [f"fc_obstacle_{a}" for a in "xyz"]
    + [f"fc_drag_{a}" for a in "xyz"]
)
T, Q, P, PD, RHO, FC, U, F_PULSE, F_OBSTACLE, F_DRAG = 0, 1, 4, 7, 10, 11, 14, 17, 20, 23
FORCE_KINDS = ("pulse", "obstacle", "drag")
"""The kinds of disturbance (vpp.disturbances' ``kind``) recorded apart, in the order of their columns F_PULSE, F_OBSTACLE, F_DRAG."""
NCOL = len(COLUMNS)

CSV_HEADER = COLUMNS + [f"e_{a}" for a in "xyz"] + [f"x_{a}" for a in "xyz"] + [f"contact_{a}" for a in "xyz"]
CSV_UNITS = (
    "units: t [s], q [rad], p/pd/e/rho [m], fc [N] (force of the robot on the environment; the robot feels -fc), u [N m], x = e/rho [-]"
)


class Window(NamedTuple):
    """Rows of the ring, oldest first, with the derived e, x (n, 3) and mode (n, 3) bool."""

    rows: NDArray[np.float64]  # (n, NCOL)
    e: NDArray[np.float64]
    x: NDArray[np.float64]
    mode: NDArray[np.bool_]

    @property
    def t(self) -> NDArray[np.float64]:
        return self.rows[:, T]


class Ring:
    """Fixed-capacity ring of rows (``capacity`` = SPAN_S * RECORD_HZ by default)."""

    def __init__(self, capacity: int = int(SPAN_S * RECORD_HZ)) -> None:
        self.capacity = int(capacity)
        self._a = np.zeros((self.capacity, NCOL))
        self._n = 0  # rows written in total since the last clear

    def clear(self) -> None:
        self._n = 0

    def __len__(self) -> int:
        return min(self._n, self.capacity)

    def push(self, row: list[float]) -> None:
        self._a[self._n % self.capacity] = row
        self._n += 1

    def last(self) -> NDArray[np.float64] | None:
        """The newest row (a copy), or None if empty."""
        if self._n == 0:
            return None
        return self._a[(self._n - 1) % self.capacity].copy()

    def rows(self, n: int | None = None) -> NDArray[np.float64]:
        """The newest ``n`` rows (all if None), oldest first (a copy)."""
        size = len(self)
        n = size if n is None else max(0, min(int(n), size))
        end = self._n % self.capacity if self._n else 0
        start = end - n
        if start >= 0:
            return self._a[start:end].copy()
        return np.concatenate([self._a[start:], self._a[:end]])

    def span(self) -> tuple[float, float] | None:
        """(oldest t, newest t) or None if empty."""
        if self._n == 0:
            return None
        return float(self._a[(self._n - len(self)) % self.capacity, T]), float(self._a[(self._n - 1) % self.capacity, T])

    def at(self, t: float) -> NDArray[np.float64] | None:
        """The newest row with time <= t (the oldest row if t is before it)."""
        rows = self.rows()
        if rows.shape[0] == 0:
            return None
        i = int(np.searchsorted(rows[:, T], t, side="right")) - 1
        return rows[max(i, 0)].copy()

    def window(self, t_end: float, length: float, max_points: int) -> Window:
        """Rows with t_end - length <= t <= t_end, thinned to at most ``max_points`` (see :func:`thin`)."""
        rows = self._recent(t_end, length)
        t = rows[:, T]
        lo = int(np.searchsorted(t, t_end - length, side="left"))
        hi = int(np.searchsorted(t, t_end, side="right"))
        return derive(thin(rows[lo:hi], max_points))

    def _recent(self, t_end: float, length: float) -> NDArray[np.float64]:
        """The newest rows enough to cover [t_end - length, t_end] when t_end is recent (else all rows)."""
        last = self.last()
        if last is None:
            return self.rows()
        n = int((last[T] - t_end + length) * RECORD_HZ * 1.25) + 4  # rows are RECORD_HZ apart in time
        return self.rows(n)

    def trail(self, t_end: float, length: float, points: int) -> NDArray[np.float64]:
        """End-effector positions (points, 3) over [t_end - length, t_end], evenly thinned, the newest last."""
        rows = self._recent(t_end, length)
        t = rows[:, T]
        rows = rows[int(np.searchsorted(t, t_end - length, side="left")) : int(np.searchsorted(t, t_end, side="right"))]
        stride = max(1, -(-rows.shape[0] // points))
        return rows[(rows.shape[0] - 1) % stride :: stride, P : P + 3] if rows.shape[0] else rows[:, P : P + 3]

    def sample(self, ts: NDArray[np.float64]) -> Window:
        """For each time of ts, the newest row at or before it (the oldest row before the ring's start)."""
        rows = self._recent(float(ts[-1]), float(ts[-1] - ts[0])) if len(ts) else self.rows()
        if rows.shape[0] == 0:
            return derive(np.zeros((0, NCOL)))
        i = np.searchsorted(rows[:, T], ts, side="right") - 1
        return derive(rows[np.clip(i, 0, rows.shape[0] - 1)])

    def csv(self, law: str = "", other: tuple[str, Ring] | None = None) -> bytes:
        """The whole ring as CSV (vpp.tables: comment lines, a header, one line per row).

        ``other`` = (its law, its ring): a comparison lane, its columns (prefixed ``cmp_``) sampled at this
        ring's times (its newest row at or before each)."""
        w = derive(self.rows())
        columns = dict(zip(CSV_HEADER, _table(w).T, strict=True))
        comments = [CSV_UNITS, *([f"law: {law}"] if law else [])]
        if other is not None and w.rows.shape[0]:
            columns |= {f"cmp_{name}": col for name, col in zip(CSV_HEADER, _table(other[1].sample(w.t)).T, strict=True)}
            comments.append(f"cmp_ columns: the comparison, {other[0]}, at the same instants")
        return csv_text(columns, comments=tuple(comments)).encode()


def _table(w: Window) -> NDArray[np.float64]:
    """A window's rows with e, x and the mode (as 0/1) beside them: the columns of CSV_HEADER."""
    return np.hstack([w.rows, w.e, w.x, w.mode.astype(float)])


def thin(rows: NDArray[np.float64], max_points: int) -> NDArray[np.float64]:
    """At most ``max_points`` rows: the rows in stretches of equal count, from each the one of largest max_i |x_i|.

    The newest row is always kept (it is the live instant), and a short peak
    (a 0.1 s pulse in a 5 s window) is not stepped over as a fixed stride would.
    """
    n = rows.shape[0]
    if n <= max_points:
        return rows
    stride = -(-(n - 1) // (max_points - 1))
    body = rows[: n - 1]
    m = body.shape[0] // stride * stride
    head = body[body.shape[0] - m :]  # whole stretches, ending just before the newest row
    rho = head[:, RHO : RHO + 1]
    x = np.abs(head[:, P : P + 3] - head[:, PD : PD + 3]) / np.where(rho > 0.0, rho, np.inf)
    pick = np.argmax(x.max(axis=1).reshape(-1, stride), axis=1) + np.arange(0, m, stride)
    return np.vstack([head[pick], rows[-1:]])


def derive(rows: NDArray[np.float64]) -> Window:
    """Add e = p - pd, x = e / rho and the mode (|x| >= 1, contact reaction) to rows."""
    e = rows[:, P : P + 3] - rows[:, PD : PD + 3]
    rho = rows[:, RHO : RHO + 1]
    x = e / np.where(rho > 0.0, rho, np.inf)
    return Window(rows, e, x, np.abs(x) >= 1.0)
