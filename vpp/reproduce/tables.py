"""The table behind every figure of ``vpp figures``.

Each figure is drawn from one table (:mod:`vpp.tables`), and the CSV file of the
same name is that table, column for column, written by :func:`vpp.tables.write_csv`
(:mod:`vpp.reproduce.plots` tags every curve with its columns). The columns of recorded quantities are named
and scaled by :mod:`vpp.columns` (the unit in the name, the values in it), as the live page's CSV is.
"""

from __future__ import annotations

import numpy as np

from vpp.columns import FC, FC_NORM, RHO, E, T, X
from vpp.experiments import WALL_CASES
from vpp.reproduce.measure import Raw
from vpp.reproduce.summary import Summary
from vpp.tables import Table
from vpp.transformation import V, h

TIME = T.column().csv()
"""The time column of every time table (``t_s``)."""
ERRORS = tuple(c.csv() for c in E.columns)
"""Fig. 4/5: the error's columns, one per axis (``e_x_mm``, ...)."""
FUNNEL = RHO.column().csv()
"""Fig. 4/5: ρ(t) (``rho_mm``); ``neg_`` before it: -ρ(t)."""
NEG_FUNNEL = f"neg_{FUNNEL}"


def force_column(axis: str) -> str:
    """Fig. 4/5: the pulse axis' Fc (``fc_x_n``)."""
    return FC.column(axis).csv()


def wall_column(key: str) -> str:
    """Fig. 7: |Fc| of one law's run (``fc_norm_vpp_n``; ``key``: vpp.experiments.WALL_CASES)."""
    return FC_NORM.column().csv(key)


def funnel_column(axis: str, tag: str) -> str:
    """funnel: x on one axis in one pulse run (``x_x_10n``; ``tag``: ``10n`` or ``40n``)."""
    return X.column(axis).csv(tag)


def tables(summary: Summary, raw: Raw) -> dict[str, Table]:
    """The tables of fig4-fig7, funnel and potential."""
    out: dict[str, Table] = {}
    axis = summary.setup.axis
    i = "xyz".index(axis)
    for name, res in (("fig4", raw.res10), ("fig5", raw.res40)):
        rho = RHO.show(res.rho)
        out[name] = {
            TIME: res.t,
            **{col: E.show(res.e[:, j]) for j, col in enumerate(ERRORS)},
            FUNNEL: rho,
            NEG_FUNNEL: -rho,
            force_column(axis): res.fc[:, i],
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
    out["fig7"] = {TIME: t, **{wall_column(w.key): FC_NORM.show(r[2]) for w, r in zip(WALL_CASES, raw.wall, strict=True)}}
    r10, r40 = raw.res10, raw.res40
    runs = (("10n", r10), ("40n", r40))
    out["funnel"] = {TIME: r10.t, **{funnel_column(a, tag): X.show(r.x[:, j]) for tag, r in runs for j, a in enumerate(X.axes)}}
    x = np.linspace(-1.5, 1.5, 601)
    out["potential"] = {"x": x, "V": V(x), "h": h(x), "abs_h": np.abs(h(x))}
    return out
