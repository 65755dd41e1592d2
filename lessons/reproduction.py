"""The paper's runs the site replays (Fig. 4, 5 and 7): declared here once, shown on the reproduction page and by the
lessons that discuss them (a lesson's ``replays()`` returns these declarations; lessons.site builds each once)."""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import numpy as np

from lessons.shown import Replay, Shown, SitePlot, paper_robot, single, thin, x_plot
from vpp.columns import RHO, E, T
from vpp.records import Recording, RunResult


@cache
def pulse_run(fe: float) -> RunResult:
    """The paper's pulse run (0.1 s tanh pulse along x at t = 0.95 s), VPP at 1 kHz."""
    from vpp.experiments import pulse_experiment

    return pulse_experiment(fe, robot=paper_robot())[1]


def _fig4() -> Shown:
    res = pulse_run(10.0)

    def e_plot(ax: Any) -> None:
        sl = thin(res.t.size)
        rho = E.show(res.rho[sl])  # ρ bounds e: in e's unit (vpp.columns)
        ax.plot(res.t[sl], E.show(res.e[sl, 0]), lw=1.3, label=E.column("x").symbol)
        ax.plot(res.t[sl], rho, "k:", lw=0.9, label=f"±{RHO.symbol}")
        ax.plot(res.t[sl], -rho, "k:", lw=0.9)
        ax.set_xlabel(T.label)
        ax.set_ylabel(f"[{E.unit}]")

    return Shown(
        single(res, "vpp replay: the 10 N pulse (Fig. 4)"),
        (x_plot("fig4-x.svg", [("", res)]), SitePlot("fig4-e.svg", f"The error e_x and the funnel ±ρ(t) [{E.unit}] (measured).", e_plot)),
    )


def _fig5() -> Shown:
    from vpp.controllers import VPPGains

    res = pulse_run(40.0)
    ks = VPPGains().ks
    f = np.linalg.norm(res.fc, axis=1)
    peak = int(np.argmax(f))
    off = peak + int(np.argmax(f[peak:] < 0.01 * f[peak]))  # the push has ended: below 1 % of its peak
    t_off, x_off = float(res.t[off]), float(abs(res.x[off, 0]))

    def ln_plot(ax: Any) -> None:
        sl = thin(res.t.size)
        ax.plot(res.t[sl], np.log(np.maximum(np.abs(res.x[sl, 0]), 1e-6)), lw=1.3, label="ln|x_x| (measured)")
        t = res.t[res.t >= t_off]
        line = math.log(x_off) - ks * (t - t_off)
        keep = line >= -1.0
        ax.plot(t[keep], line[keep], "r--", lw=1.0, label=f"ln|x_x(t_off)| − k_s (t − t_off), k_s = {ks:g} 1/s")
        ax.axhline(0.0, color="k", lw=0.8, ls=":")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("ln|x_x|")

    return Shown(
        single(res, "vpp replay: the 40 N pulse (Fig. 5)"),
        (
            x_plot("fig5-x.svg", [("", res)]),
            SitePlot(
                "fig5-ln.svg",
                f"ln|x_x| after the pulse, and Remark 2's line from t_off = {t_off:.3f} s, when the push has ended "
                "(below 1 % of its peak): the way back to the funnel's edge, ln 1 = 0.",
                ln_plot,
            ),
        ),
    )


def _fig7() -> Shown:
    from vpp.experiments import wall_experiment
    from vpp.laws import law
    from vpp.sampling import control_rate
    from vpp.simulation import SimConfig

    runs = []
    for name in ("vpp", "impedance"):  # at the rates the app runs them (vpp.sampling.control_rate)
        config = SimConfig(control_dt=1.0 / control_rate(name, paper_robot()))
        runs.append((law(name).label, wall_experiment(name, robot=paper_robot(), config=config)[1]))
    (main_label, vpp), (twin_label, imp) = runs

    def f_plot(ax: Any) -> None:
        for k, (label, res) in enumerate(runs):
            sl = thin(res.t.size)
            ax.plot(res.t[sl], np.linalg.norm(res.fc[sl], axis=1), ("-", "--")[k], lw=1.3, label=label)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("|Fc| [N]")

    title = "vpp replay: the spring obstacle (Fig. 7), VPP and the stiff impedance"
    return Shown(
        Recording("paper", vpp, main_label, 1e-3, twin=imp, twin_label=twin_label, title=title),
        (
            x_plot("fig7-x.svg", runs, note="; solid VPP, dashed the stiff impedance"),
            SitePlot("fig7-f.svg", "The interaction force |Fc| against the spring obstacle (1000 N/m from t = 1 s for 0.5 s) [N].", f_plot),
        ),
    )


FIG4 = Replay(
    "fig4", "Fig. 4: a 10 N pulse", "The paper's 10 N tanh pulse along x at t = 0.95 s (0.1 s): the arm stays in its funnel.", _fig4
)
FIG5 = Replay("fig5", "Fig. 5: a 40 N pulse", "The paper's 40 N pulse: the arm yields (contact reaction) and returns to its funnel.", _fig5)
FIG7 = Replay(
    "fig7",
    "Fig. 7: the spring obstacle",
    "A 1000 N/m spring obstacle across the motion from t = 1 s for 0.5 s: VPP (solid, 1 kHz) and the stiff impedance "
    "(translucent, 2 kHz), side by side as the app's Compare draws them.",
    _fig7,
)


def replays() -> tuple[Replay, ...]:
    """The replays of the reproduction page, in the paper's order."""
    return (FIG4, FIG5, FIG7)
