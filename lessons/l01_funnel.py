"""Lesson 1 — The funnel: prescribed performance rho(t), the modulated error x = e/rho, nominal vs contact reaction."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import brentq

from lessons.exercises import Exercise
from lessons.kit import Claims, Page, lesson_main
from vpp.controllers import VPPGains
from vpp.errors import InvalidParameter
from vpp.experiments import paper_pulse, pulse_experiment, threshold
from vpp.invariant_set import max_disturbance_with_ks
from vpp.performance import Performance
from vpp.robot import load
from vpp.simulation import SimConfig
from vpp.theorem2 import force_level_estimate, initial_error

if TYPE_CHECKING:
    from lessons.shown import Replay

NUMBER = 1
TITLE = "The funnel"
CONTINUOUS = SimConfig(control_dt=2.5e-4, substeps=1, integrator="rk4", continuous=True)
"""Continuous-time control: the law re-evaluated at every RK4 stage of a 0.25 ms step (the reference lesson 7 uses for (36))."""
MARKDOWN = "01_funnel.md"


EXERCISES = (
    Exercise(
        "l01_design_l",
        "The smallest funnel rate l [1/s] for which rho(0.95 s) <= 1.1 rho_inf, with rho0 = 20 mm, rho_inf = 1 mm:",
        lambda: brentq(lambda l: Performance(l=l).rho(0.95) - 1.1 * Performance().rho_inf, 0.1, 100.0, xtol=1e-12),
        tol=0.02,
        unit="1/s",
        hint="(rho0 - rho_inf) exp(-0.95 l) = 0.1 rho_inf",
    ),
    Exercise(
        "l01_rho_01",
        "rho(0.1 s) [mm] of the paper's funnel (rho0 = 20 mm, rho_inf = 1 mm, l = 20 1/s):",
        lambda: 1e3 * float(Performance().rho(0.1)),
        tol=0.01,
        unit="mm",
        hint="rho(t) = (rho0 - rho_inf) exp(-l t) + rho_inf",
    ),
)


def design_l(perf: Performance, within: float, by: float) -> float:
    """Exercise 3: the smallest l with rho(by) <= (1 + within) rho_inf: l = ln((rho0 - rho_inf) / (within rho_inf)) / by."""
    return math.log((perf.rho0 - perf.rho_inf) / (within * perf.rho_inf)) / by


def check() -> list[str]:
    c = Claims("lesson 1")
    perf = Performance()  # the paper's rho0 = 0.02 m, rho_inf = 1e-3 m, l = 20 1/s
    t = np.linspace(0.0, 1.0, 1001)  # beyond ~1.5 s rho - rho_inf is below double precision
    rho = perf.rho(t)
    c.claim(bool(np.all(np.diff(rho) < 0.0)) and abs(float(perf.rho(2.0)) - perf.rho_inf) < 1e-12, "rho(t) decreases strictly to rho_inf")
    # alpha = -rho'/rho against a central finite difference of the library's rho (not the formula for alpha)
    d = 1e-6
    tt = t[1:-1]
    fd = -(perf.rho(tt + d) - perf.rho(tt - d)) / (2 * d) / perf.rho(tt)
    alpha = perf.alpha(tt)
    c.claim(
        float(np.max(np.abs(alpha - fd))) < 1e-6 and bool(np.all(alpha > 0.0) and np.all(np.diff(alpha) < 0.0)),
        f"alpha = -rho'/rho (finite difference, max deviation {float(np.max(np.abs(alpha - fd))):.1e} 1/s) is positive and decreasing",
    )
    try:
        Performance(rho0=1e-3, rho_inf=2e-3)
        c.claim(False, "a growing funnel (rho_inf >= rho0) is rejected")
    except InvalidParameter:
        c.claim(True, "a growing funnel (rho_inf >= rho0) is rejected with InvalidParameter")
    # exercise 3 (design): l so that the funnel is within 10 % of rho_inf when the pulse comes (t = 0.95 s)
    l_min = design_l(perf, 0.1, 0.95)
    designed = Performance(rho0=perf.rho0, rho_inf=perf.rho_inf, l=l_min)
    t_10 = brentq(lambda s: float(designed.rho(s)) - 1.1 * perf.rho_inf, 0.0, 5.0, xtol=1e-12)
    c.claim(
        abs(t_10 - 0.95) < 1e-6,
        f"design: l = ln(190)/0.95 s = {l_min:.3f} 1/s; the library's rho reaches 1.1 rho_inf at t = {t_10:.6f} s (brentq)",
    )
    c.value("l_design", l_min, "{:.2f}")
    c.value("t_design", t_10, "{:.3f}")
    robot = load("paper")
    e0 = initial_error(robot)
    m10, r10 = pulse_experiment(10.0, robot=robot)
    c.claim(
        bool(np.allclose(r10.e[0], e0, atol=1e-12)),
        f"the run starts off the path by the task's initial error: e(0) = {1e3 * r10.e[0, 0]:.3f} mm per axis (measured p(0) - p_d(0))",
    )
    c.value("x0", float(e0[0]) / perf.rho0, "{:.2f}")
    inside = bool(np.all(np.abs(r10.e) < r10.rho[:, None]))
    c.claim(m10.nominal and inside, f"10 N pulse: |e_i(t)| < rho(t) at every sample, max|x| = {max(m10.max_abs_x):.3f} < 1")
    c.value("x10", max(m10.max_abs_x), "{:.2f}")
    after = r10.t >= paper_pulse(10.0).start
    c.value("e10_um", 1e6 * float(np.max(np.abs(r10.e[after, 0]))), "{:.0f}")
    m40, r40 = pulse_experiment(40.0, robot=robot)
    e40 = 1e3 * m40.max_abs_error_m[0]
    c.claim(
        not m40.nominal and m40.max_abs_x[0] > 1.0,
        f"40 N pulse: contact reaction, max|x_x| = {m40.max_abs_x[0]:.1f} > 1, max|e_x| = {e40:.1f} mm",
    )
    c.value("x40", m40.max_abs_x[0], "{:.0f}")
    c.value("e40_mm", e40, "{:.0f}")
    back = m40.back_to_nominal_s
    back_txt = f"{back:.3f} s" if back is not None else "never"
    c.claim(back is not None and 0.0 < back < 1.5 and not bool(r40.mode[-1].any()), f"... and back to nominal {back_txt} after the pulse")
    c.value("back40", back if back is not None else float("nan"), "{:.2f}")
    # the 40 N figures are 1 kHz numbers (zero-order hold): continuous-time control yields a little less
    m40c, _ = pulse_experiment(40.0, robot=robot, config=CONTINUOUS)
    drop = 1.0 - m40c.max_abs_x[0] / m40.max_abs_x[0]
    c.claim(
        0.0 < drop < 0.05,
        f"40 N with continuous-time control (law at every RK4 stage, 0.25 ms): max|x_x| = {m40c.max_abs_x[0]:.1f},"
        f" {100 * drop:.1f} % below the 1 kHz run's {m40.max_abs_x[0]:.1f}",
    )
    c.value("x40_ct", m40c.max_abs_x[0], "{:.1f}")
    c.value("x40_1k", m40.max_abs_x[0], "{:.1f}")
    c.value("x40_drop_pct", 100 * drop, "{:.1f}")
    th = threshold(robot=robot, tol=0.01)
    lo, hi = th.bracket_n
    c.claim(
        10.0 < lo < hi < 12.0, f"measured threshold of the paper's 0.1 s tanh pulse (bisection): nominal at {lo:.3f} N, not at {hi:.3f} N"
    )
    c.value("threshold_lo", lo, "{:.2f}")
    c.value("threshold_hi", hi, "{:.2f}")
    loose = Performance(rho_inf=5e-3)
    th5 = threshold(robot=robot, performance=loose, tol=0.01)
    g = VPPGains()
    sustained = {r: g.kv * max_disturbance_with_ks(g.k, g.ks, r) for r in (1e-3, 5e-3)}
    c.claim(
        th5.bracket_n[0] > hi and sustained[5e-3] > sustained[1e-3] > force_level_estimate(g),
        f"rho_inf = 5 mm: the pulse threshold moves to {th5.bracket_n[0]:.2f}-{th5.bracket_n[1]:.2f} N; the sustained-force estimate"
        f" Kv max(k h + ks rho_inf x) moves only from {sustained[1e-3]:.2f} to {sustained[5e-3]:.2f} N",
    )
    c.value("threshold5_lo", th5.bracket_n[0], "{:.2f}")
    c.value("threshold5_hi", th5.bracket_n[1], "{:.2f}")
    c.value("sustained1", sustained[1e-3], "{:.2f}")
    c.value("sustained5", sustained[5e-3], "{:.2f}")
    c.value("kv_pi_k_4", force_level_estimate(g), "{:.2f}")
    m11, _ = pulse_experiment(11.0, robot=robot, performance=loose)
    m12, _ = pulse_experiment(12.0, robot=robot, performance=loose)
    m11_tight, _ = pulse_experiment(11.0, robot=robot)
    c.claim(
        m11.nominal and not m12.nominal and not m11_tight.nominal,
        "rho_inf = 5 mm: 11 N stays nominal (it leaves with rho_inf = 1 mm), 12 N does not: the threshold moves, far from fivefold",
    )
    for ex in EXERCISES:  # the exercises' answers, which the text's answers quote
        c.value(ex.key, ex.value, "{:.4g}")
    return c.done()


def build(page: Page) -> None:
    robot = load("paper")
    gui = page.gui
    with page.folder("Funnel rho(t) = (rho0 - rho_inf) exp(-l t) + rho_inf"):
        rho0 = gui.add_slider("ρ0 [mm]", min=2.0, max=50.0, step=0.5, initial_value=20.0)
        rho_inf = gui.add_slider("ρ∞ [mm]", min=0.2, max=10.0, step=0.1, initial_value=1.0)
        rate = gui.add_slider("l [1/s]", min=1.0, max=60.0, step=1.0, initial_value=20.0)
    with page.folder("Disturbance: tanh pulse along x at t = 0.95 s"):
        amp = gui.add_slider("FE [N]", min=0.0, max=60.0, step=0.5, initial_value=10.0)
    readout = page.readout()
    p_e = page.plot("e_x and the funnel +-rho [mm]", ["e_x", "+rho", "-rho"])
    p_x = page.plot("modulated error x = e/rho (nominal while |x| < 1)", ["x_x", "x_y", "x_z"])
    arm = page.arm(robot)
    arm.show(robot.ik(robot.spec.start))

    def update() -> None:
        perf = Performance(rho0=rho0.value * 1e-3, rho_inf=rho_inf.value * 1e-3, l=rate.value)
        m, res = pulse_experiment(amp.value, robot=robot, performance=perf)
        p_e.update(res.t, 1e3 * res.e[:, 0], 1e3 * res.rho, -1e3 * res.rho)
        p_x.update(res.t, np.clip(res.x[:, 0], -5, 5), np.clip(res.x[:, 1], -5, 5), np.clip(res.x[:, 2], -5, 5))
        if m.nominal:
            mode = "**nominal** throughout (|x| < 1)"
        elif m.back_to_nominal_s is None:
            mode = "**contact reaction**, not back in the funnel by the end of the run"
        else:
            mode = f"**contact reaction**, back to nominal {m.back_to_nominal_s:.3f} s after the pulse"
        after = res.t >= paper_pulse(float(amp.value)).start
        push_e = 1e3 * float(np.max(np.abs(res.e[after, 0])))
        push_x = float(np.max(np.abs(res.x[after, 0])))
        readout.content = (
            f"FE = {amp.value:.1f} N: {mode}; the push moves the arm by max|e_x| = {push_e:.2f} mm, "
            f"max|x_x| = {push_x:.2f} (from t = 0.95 s on; x clipped to +-5 in the plot)"
        )
        arm.play(res.t, res.q)

    page.recompute(update, [rho0, rho_inf, rate, amp])


def replays() -> tuple[Replay, ...]:
    """What the static site replays beside this text: the paper's 10 N and 40 N pulse runs (lessons.reproduction)."""
    from lessons.reproduction import FIG4, FIG5

    return (FIG4, FIG5)


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
