"""The session recording: a ring buffer of the last 30 s, sampled at 100 Hz, and its CSV export.

One entry per recorded control instant (every ``DECIMATION``-th control step), read back as a
vpp.records.RunResult (named fields: t, q, qd, p, pd, rho, s, Fc, u, Fc split by source; e = p - pd,
x = e / rho and the mode derived on read) or, one instant, a vpp.records.Record. An entry is laid out
as :data:`LAYOUT` says, quantity after quantity of vpp.columns (in SI units); the CSV's columns are that
table's too (each in its display unit, the unit in its name). Fc is the force the robot exerts on the
environment (vpp.disturbances); the force *on* the robot is -Fc.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from vpp import columns as C
from vpp.records import Record, RunResult
from vpp.tables import csv_text

RECORD_HZ = 100.0
"""Rows per simulated second."""
SPAN_S = 30.0
"""Length of the ring [s]."""

LAYOUT = (*C.RECORDED, C.QD, C.S)
"""The ring's entry, quantity after quantity (vpp.columns), SI units."""


def _slices(layout: tuple[C.Quantity, ...]) -> dict[str, slice]:
    """Each quantity's columns in an entry of ``layout``."""
    at, out = 0, {}
    for q in layout:
        out[q.name] = slice(at, at + q.width)
        at += q.width
    return out


AT = _slices(LAYOUT)
"""Where each quantity of LAYOUT sits in a ring entry (a slice of its columns)."""
_NCOL = sum(q.width for q in LAYOUT)
_T, _RHO = AT["t"].start, AT["rho"].start
_P, _PD = AT["p"], AT["pd"]
_SPLIT = tuple((kind, AT[q.name]) for kind, q in C.FC_BY_KIND.items())
_KINDS = np.concatenate([np.arange(at.start, at.stop) for _, at in _SPLIT])  # the columns of every kind's Fc

CSV_HEADER = C.csv_header()
"""The CSV's columns (vpp.columns: the recorded quantities, then e, x and the mode), each in its display unit."""
CSV_UNITS = C.units_note()
_ZERO = (0.0, 0.0, 0.0)
_NAN3 = (float("nan"),) * 3


def _row(rec: Record) -> list[float]:
    """The ring's entry of one simulation record (LAYOUT; Fc split by kind as the simulation recorded it)."""
    parts = rec.fc_by_kind
    by: dict[str, Sequence[float]] = {"t": (rec.t,), "q": rec.q.tolist(), "qd": rec.v.tolist(), "p": rec.p, "pd": rec.pd, "rho": (rec.rho,)}
    by |= {"fc": rec.fc, "u": rec.u, "s": _NAN3 if rec.s is None else rec.s}
    by |= {q.name: parts.get(kind, _ZERO) for kind, q in C.FC_BY_KIND.items()}
    return [float(v) for q in LAYOUT for v in by[q.name]]


def _record(row: NDArray[np.float64]) -> Record:
    """One ring entry as a vpp.records.Record (what a frame draws; made straight from the entry, every frame)."""
    r = row.tolist()
    s = r[AT["s"]]
    split = {kind: r[at] for kind, at in _SPLIT}
    return Record(
        r[_T],
        row[AT["q"]].copy(),
        row[AT["qd"]].copy(),
        r[_P],
        r[_PD],
        r[_RHO],
        None if s[0] != s[0] else s,  # NaN: a law without s
        r[AT["fc"]],
        r[AT["u"]],
        {k: f for k, f in split.items() if f != [0.0, 0.0, 0.0]},
    )


def _run(rows: NDArray[np.float64]) -> RunResult:
    """Ring entries as a run (views into ``rows``)."""
    return RunResult.of(
        rows[:, _T],
        rows[:, AT["q"]],
        rows[:, _P],
        rows[:, _PD],
        rows[:, _RHO],
        rows[:, AT["fc"]],
        rows[:, AT["u"]],
        qd=rows[:, AT["qd"]],
        s=rows[:, AT["s"]],
        fc_by_kind={kind: rows[:, at] for kind, at in _SPLIT},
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

    def peaks(self, t_from: float, t_to: float) -> dict[str, list[float]]:
        """For each kind of force (vpp.columns.FORCE_KINDS) that acted at an instant of t_from < t <= t_to, its Fc
        of largest magnitude there [N]: what the frames drawn at t_from and t_to did not show of it (a push that
        came and went between two frames, or its peak)."""
        if not t_to > t_from:
            return {}
        rows = self._recent(t_to, t_to - t_from)
        t = rows[:, _T]
        rows = rows[int(np.searchsorted(t, t_from, side="right")) : int(np.searchsorted(t, t_to, side="right"))]
        out: dict[str, list[float]] = {}
        if rows.shape[0] == 0 or not rows[:, _KINDS].any():  # no force at all: nearly every frame of every tab
            return out
        for kind, at in _SPLIT:
            f = rows[:, at]
            mag = np.einsum("ij,ij->i", f, f)
            i = int(np.argmax(mag))
            if mag[i] > 0.0:
                out[kind] = f[i].tolist()
        return out

    def trail(self, t_end: float, length: float, points: int) -> NDArray[np.float64]:
        """End-effector positions (points, 3) over [t_end - length, t_end], evenly thinned, the newest last."""
        rows = self._recent(t_end, length)
        t = rows[:, _T]
        rows = rows[int(np.searchsorted(t, t_end - length, side="left")) : int(np.searchsorted(t, t_end, side="right"))]
        stride = max(1, -(-rows.shape[0] // points))
        return rows[(rows.shape[0] - 1) % stride :: stride, _P] if rows.shape[0] else rows[:, _P]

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
    """A run's columns of CSV_HEADER (vpp.columns.CSV_QUANTITIES), each in its display unit."""
    n = len(w)
    return np.hstack([q.show(w.series(q)).reshape(n, q.width) for q in C.CSV_QUANTITIES])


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
    x = np.abs(head[:, _P] - head[:, _PD]) / np.where(rho > 0.0, rho, np.inf)
    pick = np.argmax(x.max(axis=1).reshape(-1, stride), axis=1) + np.arange(0, m, stride)
    return np.vstack([head[pick], rows[-1:]])
