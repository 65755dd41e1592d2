"""Matplotlib (Agg) figures of Section IV, each drawn from one table that is also its CSV.

A table is ``dict[column name -> 1-D array]``. Every data curve is drawn from
two columns of its table, and carries ``gid = "<table>.csv:<x column>:<y column>"``,
so a test can check that the CSV holds exactly the plotted numbers.
Reference lines (±1, ±varsigma2, thresholds) are constants quoted in summary.json.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from vpp.columns import XYZ  # noqa: E402
from vpp.reproduce.tables import ERRORS, FUNNEL, NEG_FUNNEL, TIME, force_column, funnel_column, wall_column  # noqa: E402
from vpp.tables import Table  # noqa: E402


def _curve(ax: Axes, table_name: str, table: Table, xcol: str, ycol: str, **kw: Any) -> None:
    (line,) = ax.plot(table[xcol], table[ycol], **kw)
    line.set_gid(f"{table_name}.csv:{xcol}:{ycol}")


def errors_figure(name: str, table: Table, title: str, axis: str = "x") -> Figure:
    """Fig. 4 / Fig. 5: e1, e2, e3 [mm] inside ±rho(t), and the pulse force (along ``axis``)."""
    fig, axes = plt.subplots(4, 1, figsize=(7.5, 8.5), sharex=True)
    for i, ax in enumerate(axes[:3]):
        _curve(ax, name, table, TIME, ERRORS[i], color="k", lw=1.2, label=f"$e_{i + 1}$")
        _curve(ax, name, table, TIME, FUNNEL, color="r", ls="--", lw=1.0, label=r"$\pm\rho(t)$")
        _curve(ax, name, table, TIME, NEG_FUNNEL, color="r", ls="--", lw=1.0)
        ax.set_ylabel(f"$e_{i + 1}$ [mm]")
        # the error, not the 20 mm start of the funnel, sets the scale (the funnel's start is clipped)
        late = table[TIME] >= 0.3
        span = max(float(np.max(np.abs(table[ERRORS[i]]))), float(table[FUNNEL][late].max()) if late.any() else 0.0)
        ax.set_ylim(-1.25 * span, 1.25 * span)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    _curve(axes[3], name, table, TIME, force_column(axis), color="b", lw=1.2, label=f"$F_{{c,{axis}}}$")
    axes[3].set_ylabel("pulse force [N]")
    axes[3].set_xlabel("t [s]")
    axes[3].grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def stiffness_figure(table: Table, threshold_n: float, paper_threshold_n: float, title: str) -> Figure:
    """Fig. 6: K_stiff against FE, nominal vs contact reaction, threshold marked, zoom on the low cluster."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax in (a, b):
        dots: dict[str, Any] = dict(ls="", ms=5, xcol="amplitude_n")
        _curve(ax, "fig6", table, ycol="stiffness_nominal_n_per_m", marker="o", color="tab:blue", label="nominal mode", **dots)
        _curve(ax, "fig6", table, ycol="stiffness_contact_n_per_m", marker="s", color="tab:orange", label="contact reaction", **dots)
        ax.axvline(threshold_n, color="k", ls="--", lw=1, label=f"measured threshold {threshold_n:.2f} N")
        ax.axvline(paper_threshold_n, color="gray", ls=":", lw=1, label=f"paper: approx. {paper_threshold_n:g} N")
        ax.set_xlabel("pulse amplitude $F_E$ [N]")
        ax.set_ylabel("apparent stiffness $K_{stiff}$ [N/m]")
        ax.grid(alpha=0.3)
    a.set_title("all amplitudes", fontsize=9)
    a.legend(fontsize=8, loc="center right")
    con = table["stiffness_contact_n_per_m"]
    amp = table["amplitude_n"]
    ok = np.isfinite(con)
    if ok.any():
        lo, hi = float(con[ok].min()), float(con[ok].max())
        pad = 0.08 * max(hi - lo, 1.0)
        b.set_ylim(lo - pad, hi + pad)
        b.set_xlim(min(float(amp[ok].min()), threshold_n) - 1.0, float(amp[ok].max()) + 1.0)
    b.set_title("zoom: contact-reaction cluster (low stiffness)", fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


WALL_STYLE = {
    wall_column("vpp"): dict(color="k", ls="-", label="proposed law (VPP)"),
    wall_column("impedance"): dict(color="r", ls="-", label="high-stiffness impedance"),
    wall_column("switched_200ms"): dict(color="b", ls="-", label="switched impedance, 0.2 s delay"),
    wall_column("switched_1ms"): dict(color="b", ls="--", label="switched impedance, 0.001 s delay"),
}


def wall_figure(table: Table, title: str, t_contact: float, duration: float) -> Figure:
    """Fig. 7: interaction force |Fc| against time in the spring-obstacle experiment."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.axvspan(t_contact, t_contact + duration, color="0.92", label="obstacle present")
    for col, style in WALL_STYLE.items():
        _curve(ax, "fig7", table, TIME, col, lw=1.3, **style)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("interaction force $|F_c|$ [N]")
    ax.set_xlim(t_contact - 0.1, t_contact + duration + 0.3)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def funnel_figure(table: Table, varsigma2: dict[str, float | None], deltas: dict[str, float], delta_max: float, title: str) -> Figure:
    """Modulated errors x_i = e_i / rho against the funnel ±1 and the invariant-set bound ±varsigma2 (Theorem 1)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, tag, force in ((axes[0], "10n", "10 N"), (axes[1], "40n", "40 N")):
        for i, (a, color) in enumerate(zip(XYZ, ("k", "tab:green", "tab:purple"), strict=True)):
            _curve(ax, "funnel", table, TIME, funnel_column(a, tag), color=color, lw=1.1, label=f"$x_{i + 1}$")
        ax.axhline(1.0, color="r", lw=1)
        ax.axhline(-1.0, color="r", lw=1, label=r"$\pm 1$ (funnel)")
        s2 = varsigma2[tag]
        d = deltas[tag]
        if s2 is not None:
            ax.axhline(s2, color="tab:blue", ls="--", lw=1)
            ax.axhline(-s2, color="tab:blue", ls="--", lw=1, label=rf"$\pm\varsigma_2$ = ±{s2:.3f} ($\Delta$ = max$|s_x|$ = {d:.3f} m/s)")
        else:
            ax.plot([], [], " ", label=rf"no $D_0$: $\Delta$ = max$|s_x|$ = {d:.3f} > $\pi k/4$ = {delta_max:.3f}")
        if tag == "40n":
            ax.set_yscale("symlog", linthresh=1.0)
        ax.set_title(f"$F_E$ = {force}" + (" (symmetric log scale beyond ±1)" if tag == "40n" else ""), fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(r"$x_i = e_i/\rho$")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right" if tag == "10n" else "upper right")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def potential_figure(table: Table, level: float, varsigma1: float | None, varsigma2: float | None, h_m: float, title: str) -> Figure:
    """The paper's Fig. 3: V(x) (8), |h(x)| (13) and the invariant set D0 (23) for the level Delta/k."""
    fig, ax = plt.subplots(figsize=(9.5, 4.5))
    _curve(ax, "potential", table, "x", "V", color="k", lw=1.5, label="$V(x)$ (8)")
    _curve(ax, "potential", table, "x", "abs_h", color="tab:blue", lw=1.5, label="$|h(x)|$ (13)")
    ax.axhline(h_m, color="tab:blue", ls=":", lw=1, label=r"$h_M = \pi/4$")
    ax.axhline(level, color="tab:orange", ls="--", lw=1, label=rf"$\Delta/k$ = {level:.3f}")
    if varsigma2 is not None:
        ax.axvspan(-varsigma2, varsigma2, color="tab:green", alpha=0.12, label=rf"$D_0$: $|x| \leq \varsigma_2$ = {varsigma2:.3f}")
    if varsigma1 is not None:
        ax.axvline(-varsigma1, color="tab:green", ls=":", lw=1)
        ax.axvline(varsigma1, color="tab:green", ls=":", lw=1, label=rf"$\pm\varsigma_1$ = ±{varsigma1:.3f}")
    ax.axvline(-1.0, color="r", lw=1)
    ax.axvline(1.0, color="r", lw=1, label="$|x| = 1$ (funnel)")
    ax.set_xlabel("$x$")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def save(fig: Figure, path: Path) -> None:
    fig.savefig(path, dpi=110)
    plt.close(fig)
