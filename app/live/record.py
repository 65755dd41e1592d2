"""The session recording: a ring buffer of the last 30 s, sampled at 100 Hz, and its CSV export.

One entry per recorded control instant (every ``DECIMATION``-th control step), read back as a
vpp.records.RunResult (named fields: t, q, qd, p, pd, rho, s, Fc, u, Fc split by source; e = p - pd,
x = e / rho and the mode derived on read) or, one instant, a vpp.records.Record. How an entry is laid
out in the ring's array is this module's own business. Fc is the force the robot exerts on the
environment (vpp.disturbances); the force *on* the robot is -Fc.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vpp.records import FORCE_KINDS, Record, RunResult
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
"""The CSV's recorded columns (e, x and the mode follow them: CSV_HEADER)."""
_T, _Q, _P, _PD, _RHO, _FC, _U, _SPLIT = 0, 1, 4, 7, 10, 11, 14, 17  # the ring's array: COLUMNS, then qd and s
_QD, _S = len(COLUMNS), len(COLUMNS) + 3
_NCOL = len(COLUMNS) + 6

CSV_HEADER = COLUMNS + [f"e_{a}" for a in "xyz"] + [f"x_{a}" for a in "xyz"] + [f"contact_{a}" for a in "xyz"]
CSV_UNITS = (
    "units: t [s], q [rad], p/pd/e/rho [m] (metres here; the page shows e and rho in mm), "
    "fc [N] (force of the robot on the environment; the robot feels -fc), u [N m], x = e/rho [-]"
)
_ZERO = (0.0, 0.0, 0.0)
_NAN3 = (float("nan"),) * 3


def _row(rec: Record) -> list[float]:
    """The ring's entry of one simulation record (Fc split by kind as the simulation recorded it)."""
    parts = rec.fc_by_kind
    split: list[float] = []
    for kind in FORCE_KINDS:
        split += parts.get(kind, _ZERO)
    s = _NAN3 if rec.s is None else rec.s
    return [rec.t, *rec.q.tolist(), *rec.p, *rec.pd, rec.rho, *rec.fc, *rec.u, *split, *rec.v.tolist(), *s]


def _record(row: NDArray[np.float64]) -> Record:
    """One ring entry as a vpp.records.Record (what a frame draws; made straight from the entry, every frame)."""
    r = row.tolist()
    s = r[_S : _S + 3]
    split = {k: r[_SPLIT + 3 * i : _SPLIT + 3 * i + 3] for i, k in enumerate(FORCE_KINDS)}
    return Record(
        r[_T],
        row[_Q : _Q + 3].copy(),
        row[_QD : _QD + 3].copy(),
        r[_P : _P + 3],
        r[_PD : _PD + 3],
        r[_RHO],
        None if s[0] != s[0] else s,  # NaN: a law without s
        r[_FC : _FC + 3],
        r[_U : _U + 3],
        {k: f for k, f in split.items() if f != [0.0, 0.0, 0.0]},
    )


def _run(rows: NDArray[np.float64]) -> RunResult:
    """Ring entries as a run (views into ``rows``)."""
    split = {k: rows[:, _SPLIT + 3 * i : _SPLIT + 3 * i + 3] for i, k in enumerate(FORCE_KINDS)}
    return RunResult.of(
        rows[:, _T],
        rows[:, _Q : _Q + 3],
        rows[:, _P : _P + 3],
        rows[:, _PD : _PD + 3],
        rows[:, _RHO],
        rows[:, _FC : _FC + 3],
        rows[:, _U : _U + 3],
        qd=rows[:, _QD : _QD + 3],
        s=rows[:, _S : _S + 3],
        fc_by_kind=split,
    )


class Ring:
    """Fixed-capacity ring of recorded instants (``capacity`` = SPAN_S * RECORD_HZ by default)."""

    def __init__(self, capacity: int = int(SPAN_S * RECORD_HZ)) -> None:
        self.capacity = int(capacity)
        self._a = np.zeros((self.capacity, _NCOL))
        self._n = 0  # entries written in total since the last clear

    def clear(self) -> None:
        self._n = 0

    def __len__(self) -> int:
        return min(self._n, self.capacity)

    def push(self, rec: Record) -> None:
        self._a[self._n % self.capacity] = _row(rec)
        self._n += 1

    def last_t(self) -> float | None:
        """The newest instant's time [s], or None if empty."""
        return None if self._n == 0 else float(self._a[(self._n - 1) % self.capacity, _T])

    def last(self) -> Record | None:
        """The newest instant, or None if empty."""
        if self._n == 0:
            return None
        return _record(self._a[(self._n - 1) % self.capacity])

    def _rows(self, n: int | None = None) -> NDArray[np.float64]:
        """The newest ``n`` entries (all if None), oldest first (a copy)."""
        size = len(self)
        n = size if n is None else max(0, min(int(n), size))
        end = self._n % self.capacity if self._n else 0
        start = end - n
        if start >= 0:
            return self._a[start:end].copy()
        return np.concatenate([self._a[start:], self._a[:end]])

    def run(self, n: int | None = None) -> RunResult:
        """The newest ``n`` instants (all if None), oldest first, as a run (copies)."""
        return _run(self._rows(n))

    def span(self) -> tuple[float, float] | None:
        """(oldest t, newest t) or None if empty."""
        if self._n == 0:
            return None
        return float(self._a[(self._n - len(self)) % self.capacity, _T]), float(self._a[(self._n - 1) % self.capacity, _T])

    def at(self, t: float) -> Record | None:
        """The newest instant with time <= t (the oldest one if t is before it)."""
        rows = self._rows()
        if rows.shape[0] == 0:
            return None
        i = int(np.searchsorted(rows[:, _T], t, side="right")) - 1
        return _record(rows[max(i, 0)])

    def window(self, t_end: float, length: float, max_points: int) -> RunResult:
        """Instants with t_end - length <= t <= t_end, thinned to at most ``max_points`` (see :func:`_thin`)."""
        rows = self._recent(t_end, length)
        t = rows[:, _T]
        lo = int(np.searchsorted(t, t_end - length, side="left"))
        hi = int(np.searchsorted(t, t_end, side="right"))
        return _run(_thin(rows[lo:hi], max_points))

    def _recent(self, t_end: float, length: float) -> NDArray[np.float64]:
        """The newest entries enough to cover [t_end - length, t_end] when t_end is recent (else all)."""
        last = self.last_t()
        if last is None:
            return self._rows()
        n = int((last - t_end + length) * RECORD_HZ * 1.25) + 4  # entries are RECORD_HZ apart in time
        return self._rows(n)

    def trail(self, t_end: float, length: float, points: int) -> NDArray[np.float64]:
        """End-effector positions (points, 3) over [t_end - length, t_end], evenly thinned, the newest last."""
        rows = self._recent(t_end, length)
        t = rows[:, _T]
        rows = rows[int(np.searchsorted(t, t_end - length, side="left")) : int(np.searchsorted(t, t_end, side="right"))]
        stride = max(1, -(-rows.shape[0] // points))
        return rows[(rows.shape[0] - 1) % stride :: stride, _P : _P + 3] if rows.shape[0] else rows[:, _P : _P + 3]

    def sample(self, ts: NDArray[np.float64]) -> RunResult:
        """For each time of ts, the newest instant at or before it (the oldest one before the ring's start)."""
        rows = self._recent(float(ts[-1]), float(ts[-1] - ts[0])) if len(ts) else self._rows()
        if rows.shape[0] == 0:
            return _run(np.zeros((0, _NCOL)))
        i = np.searchsorted(rows[:, _T], ts, side="right") - 1
        return _run(rows[np.clip(i, 0, rows.shape[0] - 1)])

    def csv(self, law: str = "", other: tuple[str, Ring] | None = None) -> bytes:
        """The whole ring as CSV (vpp.tables: comment lines, a header, one line per instant).

        ``other`` = (its law, its ring): a comparison lane, its columns (prefixed ``cmp_``) sampled at this
        ring's times (its newest instant at or before each)."""
        w = self.run()
        columns = dict(zip(CSV_HEADER, _table(w).T, strict=True))
        comments = [CSV_UNITS, *([f"law: {law}"] if law else [])]
        if other is not None and len(w):
            columns |= {f"cmp_{name}": col for name, col in zip(CSV_HEADER, _table(other[1].sample(w.t)).T, strict=True)}
            comments.append(f"cmp_ columns: the comparison, {other[0]}, at the same instants")
        return csv_text(columns, comments=tuple(comments)).encode()


def _table(w: RunResult) -> NDArray[np.float64]:
    """A run's columns of CSV_HEADER: the recorded ones, then e, x and the mode (as 0/1)."""
    split = [w.force(k) for k in FORCE_KINDS]
    return np.hstack([w.t[:, None], w.q, w.p, w.pd, w.rho[:, None], w.fc, w.u, *split, w.e, w.x, w.mode.astype(float)])


def _thin(rows: NDArray[np.float64], max_points: int) -> NDArray[np.float64]:
    """At most ``max_points`` entries: the entries in stretches of equal count, from each the one of largest max_i |x_i|.

    The newest entry is always kept (it is the live instant), and a short peak
    (a 0.1 s pulse in a 5 s window) is not stepped over as a fixed stride would.
    """
    n = rows.shape[0]
    if n <= max_points:
        return rows
    stride = -(-(n - 1) // (max_points - 1))
    body = rows[: n - 1]
    m = body.shape[0] // stride * stride
    head = body[body.shape[0] - m :]  # whole stretches, ending just before the newest entry
    rho = head[:, _RHO : _RHO + 1]
    x = np.abs(head[:, _P : _P + 3] - head[:, _PD : _PD + 3]) / np.where(rho > 0.0, rho, np.inf)
    pick = np.argmax(x.max(axis=1).reshape(-1, stride), axis=1) + np.arange(0, m, stride)
    return np.vstack([head[pick], rows[-1:]])
