"""Column tables and their CSV form: the one CSV writer of the project (figures and the app's recording).

A table is a dict of equal-length 1-D arrays, column name -> values. Its CSV (RFC 4180, CRLF line ends) is
optional ``# comment`` lines, a header row of column names, then one row per
sample with every value written to ``PRECISION`` significant digits (NaN as 'nan').
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vpp.errors import InvalidParameter

Table = dict[str, NDArray[np.float64]]

PRECISION = 10
"""Significant digits of every CSV value (float64 carries about 16; 10 keeps files small and exact to 1e-10)."""


def csv_text(table: Table, comments: tuple[str, ...] = ()) -> str:
    """The CSV text of ``table`` (see the module docstring)."""
    cols = list(table)
    sizes = {len(np.asarray(table[c])) for c in cols}
    if len(sizes) > 1:
        raise InvalidParameter(f"table columns must have equal lengths, got {sorted(sizes)}")
    buf = io.StringIO()
    for line in comments:
        buf.write(f"# {line}\r\n")
    w = csv.writer(buf)  # RFC 4180 line ends (CRLF)
    w.writerow(cols)
    data = np.column_stack([np.asarray(table[c], dtype=float) for c in cols]) if cols else np.empty((0, 0))
    fmt = f".{PRECISION}g"
    for row in data:
        w.writerow([format(float(v), fmt) for v in row])
    return buf.getvalue()


def write_csv(path: Path | str, table: Table, comments: tuple[str, ...] = ()) -> None:
    """Write :func:`csv_text` of the table to ``path``."""
    Path(path).write_text(csv_text(table, comments), encoding="utf-8")


def read_csv(path: Path | str) -> Table:
    """Inverse of :func:`write_csv` (comment lines skipped)."""
    lines = [ln for ln in Path(path).read_text(encoding="utf-8").splitlines() if not ln.startswith("#")]
    rows = list(csv.reader(lines))
    head, body = rows[0], rows[1:]
    return {c: np.array([float(r[j]) for r in body]) for j, c in enumerate(head)}
