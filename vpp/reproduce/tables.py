"""The table behind every figure, and the one CSV format of the project.

A table is ``dict[column name -> 1-D array]``. Each figure of ``vpp figures`` is
drawn from one table, and the CSV file of the same name is that table, column
for column (:mod:`vpp.reproduce.plots` tags every curve with its columns).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from vpp.reproduce.jobs import WALLS
from vpp.reproduce.measure import Raw
from vpp.reproduce.summary import Summary
from vpp.transformation import V, h

Table = dict[str, np.ndarray]
CSV_FORMAT = ".10g"
"""Ten significant digits for every number written as CSV (NaN as 'nan')."""


def csv_text(table: Table) -> str:
    """One header row of column names, then one row per sample."""
    cols = list(table)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for i in range(len(table[cols[0]]) if cols else 0):
        w.writerow([format(float(table[c][i]), CSV_FORMAT) for c in cols])
    return buf.getvalue()


def write_csv(path: Path, table: Table) -> None:
    Path(path).write_text(csv_text(table), encoding="utf-8")


def read_csv(path: Path) -> Table:
    """Inverse of :func:`write_csv`."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    return {c: np.array([float(r[j]) for r in body]) for j, c in enumerate(head)}


def tables(summary: Summary, raw: Raw) -> dict[str, Table]:
    """The tables of fig4-fig7, funnel and potential."""
    out: dict[str, Table] = {}
    i = "xyz".index(summary.setup.axis)
    for name, res in (("fig4", raw.res10), ("fig5", raw.res40)):
        out[name] = {
            "t_s": res.t,
            "e1_mm": 1e3 * res.e[:, 0],
            "e2_mm": 1e3 * res.e[:, 1],
            "e3_mm": 1e3 * res.e[:, 2],
            "rho_mm": 1e3 * res.rho,
            "neg_rho_mm": -1e3 * res.rho,
            "fc_x_n": res.fc[:, i],
        }
    sw = raw.sweep
    k_stiff = np.array(sw.stiffness)
    nominal = np.array([p.nominal for p in sw.points])
    out["fig6"] = {
        "amplitude_n": np.array(sw.amplitudes),
        "stiffness_n_per_m": k_stiff,
        "nominal": nominal.astype(float),
        "max_abs_x": np.array([p.max_abs_x for p in sw.points]),
        "stiffness_nominal_n_per_m": np.where(nominal, k_stiff, np.nan),
        "stiffness_contact_n_per_m": np.where(nominal, np.nan, k_stiff),
    }
    t = raw.wall[0][1]
    out["fig7"] = {"t_s": t, **{f"fc_{name}_n": r[2] for (_, _, name), r in zip(WALLS, raw.wall, strict=True)}}
    r10, r40 = raw.res10, raw.res40
    out["funnel"] = {"t_s": r10.t, **{f"x{j + 1}_10n": r10.x[:, j] for j in range(3)}, **{f"x{j + 1}_40n": r40.x[:, j] for j in range(3)}}
    x = np.linspace(-1.5, 1.5, 601)
    out["potential"] = {"x": x, "V": V(x), "h": h(x), "abs_h": np.abs(h(x))}
    return out
