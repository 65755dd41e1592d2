"""The table behind every figure of ``vpp figures``.

Each figure is drawn from one table (:mod:`vpp.tables`), and the CSV file of the
same name is that table, column for column, written by :func:`vpp.tables.write_csv`
(:mod:`vpp.reproduce.plots` tags every curve with its columns).
"""

from __future__ import annotations

import numpy as np

from vpp.experiments import WALL_CASES
from vpp.reproduce.measure import Raw
from vpp.reproduce.summary import Summary
from vpp.tables import Table
from vpp.transformation import V, h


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
    out["fig7"] = {"t_s": t, **{f"fc_{w.key}_n": r[2] for w, r in zip(WALL_CASES, raw.wall, strict=True)}}
    r10, r40 = raw.res10, raw.res40
    out["funnel"] = {"t_s": r10.t, **{f"x{j + 1}_10n": r10.x[:, j] for j in range(3)}, **{f"x{j + 1}_40n": r40.x[:, j] for j in range(3)}}
    x = np.linspace(-1.5, 1.5, 601)
    out["potential"] = {"x": x, "V": V(x), "h": h(x), "abs_h": np.abs(h(x))}
    return out
