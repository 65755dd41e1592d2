"""Lesson 5 — After the push: Remark 2 (ISS in contact reaction, return time ln|x(te)|/ks) and Remark 1 (choosing rho0)."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence

import numpy as np

from lessons._page import Claims, Page, lesson_main
from vpp.controllers import VPPGains
from vpp.experiments import paper_pulse, pulse_experiment
from vpp.invariant_set import invariant_set, min_rho0, return_time
from vpp.performance import Performance
from vpp.robot import load
from vpp.scalar import ScalarRun, simulate_scalar

NUMBER = 5
TITLE = "After the push"
MARKDOWN = "05_after_push.md"

K = 0.4
FUNNEL = Performance()
T0, TE = 0.3, 0.4  # the scalar push: d = A on [T0, TE), 0 otherwise


def push(amplitude: float, t0: float = T0, te: float = TE) -> Callable[[float], float]:
    return lambda t: amplitude if t0 <= t < te else 0.0


def after_push(amplitude: float, ks: float, te: float = TE) -> tuple[ScalarRun, float, float, float]:
    """Scalar run with a rectangular push; (run, x(te), measured return time, predicted ln|x(te)|/ks)."""
    t_end = te + 0.3 + math.log(1.0 + amplitude / (ks * FUNNEL.rho_inf)) / ks
    n = int(round(t_end / 2e-4)) + 1  # output every 0.2 ms
    run = simulate_scalar(push(amplitude, T0, te), 0.0, t_end, FUNNEL, k=K, ks=ks, max_step=1e-3, n_out=n)
    i_te = int(np.searchsorted(run.t, te - 1e-12))
    x_te = float(run.x[i_te])
    after = np.flatnonzero((run.t > te) & (np.abs(run.x) < 1.0))
    measured = float(run.t[after[0]] - te) if after.size else math.nan
    predicted = return_time(x_te, ks) if abs(x_te) >= 1.0 else 0.0
    return run, x_te, measured, predicted


def check() -> list[str]:
    c = Claims("lesson 5")
    worst_dt = 0.0
    worst_shape = 0.0
    worst_iss = -math.inf
    cases = []
    for amplitude in (0.5, 2.0):
        for ks in (2.0, 5.0, 10.0):
            run, x_te, measured, predicted = after_push(amplitude, ks)
            cases.append((amplitude, ks, x_te, measured, predicted))
            worst_dt = max(worst_dt, abs(measured - predicted))
            # shape: from t1 = te + 2 ms on (clear of the solver step that straddles the jump of d at te)
            i1 = int(np.searchsorted(run.t, TE + 2e-3))
            t1, x1 = float(run.t[i1]), float(run.x[i1])
            decay = (run.t >= t1) & (np.abs(run.x) >= 1.0)
            pred = x1 * np.exp(-ks * (run.t[decay] - t1))
            worst_shape = max(worst_shape, float(np.max(np.abs(run.x[decay] / pred - 1.0))))
            worst_iss = max(worst_iss, float(np.max(np.abs(run.x))) - max(1.0, amplitude / (ks * FUNNEL.rho_inf)))
    c.claim(
        all(abs(x) >= 1.0 for _, _, x, _, _ in cases),
        "every push leaves the funnel: |x(te)| = " + ", ".join(f"{x:.0f}" for _, _, x, _, _ in cases),
    )
    c.claim(
        worst_shape < 1e-5,
        f"Remark 2: after te, x(t) = x(te) exp(-ks (t - te)) exactly while |x| >= 1 (max relative deviation {worst_shape:.1e})",
    )
    c.claim(
        worst_dt < 1e-3,
        "Remark 2: return time = ln|x(te)|/ks: "
        + "; ".join(f"A={a:g}, ks={k:g}: {m * 1e3:.1f} vs {p * 1e3:.1f} ms" for a, k, _, m, p in cases)
        + f" (max deviation {worst_dt * 1e3:.2f} ms)",
    )
    c.value("dt_ms", worst_dt * 1e3, "{:.1f}")
    c.value("shape", worst_shape, "{:.0e}")
    c.claim(worst_iss <= 1e-9, "ISS in contact reaction: |x(t)| <= max(1, A / (ks rho_inf)) throughout")
    _, x_small, _, _ = after_push(0.3, 5.0)
    c.claim(abs(x_small) < 1.0, f"a push A = 0.3 m/s <= pi k/4 stays in the funnel: |x(te)| = {abs(x_small):.2f}")
    # Remark 1: choosing rho0 for a start e(0) under a disturbance bound Delta
    e0, delta = 0.01, 0.25
    s2 = invariant_set(delta, K).varsigma2
    r0 = min_rho0(e0, delta, K)
    c.claim(abs(r0 - e0 / s2) < 1e-15, f"Remark 1: rho0 >= |e(0)|/varsigma2 = {1e3 * e0:.0f} mm / {s2:.4f} = {1e3 * r0:.2f} mm")
    c.value("s2", s2, "{:.4f}")
    c.value("r0_mm", 1e3 * r0, "{:.2f}")
    good = simulate_scalar(lambda t: delta, e0, 1.0, Performance(rho0=r0, rho_inf=1e-3, l=20.0), k=K, ks=5.0, n_out=1001)
    c.claim(
        float(np.max(np.abs(good.x))) <= s2 + 1e-9,
        f"... with rho0 = {1e3 * r0:.2f} mm and d = +Delta, max|x| = {np.max(np.abs(good.x)):.4f} <= varsigma2",
    )
    bad = simulate_scalar(lambda t: delta, e0, 1.0, Performance(rho0=1.001 * e0, rho_inf=1e-3, l=20.0), k=K, ks=5.0, n_out=1001)
    c.claim(
        float(np.max(np.abs(bad.x))) >= 1.0,
        f"... while rho0 = 1.001 |e(0)| (inside, but outside D0) leaves the funnel: max|x| = {np.max(np.abs(bad.x)):.1f}",
    )
    c.value("bad_x", float(np.max(np.abs(bad.x))), "{:.0f}")
    # the robot: the same law per axis; s lags the reference, so the formula is approximate there
    metrics, res = pulse_experiment(40.0)
    pulse = paper_pulse(40.0)
    i = int(np.searchsorted(res.t, pulse.end - 1e-12))
    x_te = float(abs(res.x[i, 0]))
    t_pred = return_time(x_te, VPPGains().ks)
    back = metrics.back_to_nominal_s
    c.claim(
        back is not None and abs(back - t_pred) < 0.15 * t_pred,
        f"robot, 40 N pulse: |x_x(te)| = {x_te:.1f}, predicted ln|x(te)|/ks = {t_pred:.3f} s,"
        f" measured {back if back is not None else math.nan:.3f} s (within 15 %)",
    )
    c.value("x_te", x_te, "{:.1f}")
    c.value("t_pred", t_pred, "{:.3f}")
    c.value("t_meas", back if back is not None else math.nan, "{:.3f}")
    c.value("lag_pct", 100.0 * ((back or math.nan) / t_pred - 1.0), "{:.0f}")
    return c.done()


def build(page: Page) -> None:
    gui = page.gui
    robot = load("paper")
    with page.folder("Scalar system: a push d = A for 0.3 <= t < te"):
        amp = gui.add_slider("A [m/s]", min=0.0, max=3.0, step=0.05, initial_value=1.0)
        te_s = gui.add_slider("te [s]", min=0.32, max=0.6, step=0.01, initial_value=0.4)
        ks_s = gui.add_slider("ks [1/s]", min=1.0, max=20.0, step=0.5, initial_value=5.0)
        readout = page.readout()
    p_s = page.plot("ln|x|: after te it falls on the line ln|x(te)| - ks (t - te)", ["ln|x|", "prediction", "ln 1 = 0 (edge of D)"])

    def update_scalar() -> None:
        a, te, ks = float(amp.value), float(te_s.value), float(ks_s.value)
        t_end = te + 0.3 + math.log(1.0 + a / (ks * FUNNEL.rho_inf)) / ks
        run = simulate_scalar(push(a, T0, te), 0.0, t_end, FUNNEL, k=K, ks=ks, max_step=1e-3, n_out=int(t_end / 1e-3) + 1)
        i = int(np.searchsorted(run.t, te - 1e-12))
        x_te = float(run.x[i])
        lnx = np.log(np.maximum(np.abs(run.x), 1e-6))
        if abs(x_te) >= 1.0:
            pred = np.where(run.t >= te, math.log(abs(x_te)) - ks * (run.t - te), np.nan)
            after = np.flatnonzero((run.t > te) & (np.abs(run.x) < 1.0))
            measured = f"{1e3 * (run.t[after[0]] - te):.0f} ms" if after.size else "later than the plot"
            readout.content = (
                f"|x(te)| = {abs(x_te):.1f}: back in the funnel after {measured}; ln|x(te)|/ks = {1e3 * return_time(x_te, ks):.0f} ms"
            )
        else:
            pred = np.full(run.t.size, np.nan)
            readout.content = (
                f"|x(te)| = {abs(x_te):.2f} < 1: the push did not leave the funnel (A <= pi k/4 = {math.pi * K / 4:.3f} m/s holds it)"
            )
        p_s.update(run.t, lnx, pred, np.zeros(run.t.size))

    page.recompute(update_scalar, [amp, te_s, ks_s])

    with page.folder("The robot: the paper's pulse along x"):
        fe = gui.add_slider("FE [N]", min=5.0, max=80.0, step=1.0, initial_value=40.0)
        robot_readout = page.readout()
    p_r = page.plot("robot: ln|x_x| and the scalar prediction", ["ln|x_x|", "prediction"])
    arm = page.arm(robot)
    arm.show(robot.ik(robot.spec.start))

    def update_robot() -> None:
        m, res = pulse_experiment(float(fe.value), robot=robot)
        pulse = paper_pulse(float(fe.value))
        i = int(np.searchsorted(res.t, pulse.end - 1e-12))
        x_te = float(abs(res.x[i, 0]))
        lnx = np.log(np.maximum(np.abs(res.x[:, 0]), 1e-6))
        if x_te >= 1.0:
            pred = np.where(res.t >= pulse.end, math.log(x_te) - 5.0 * (res.t - pulse.end), np.nan)
            robot_readout.content = f"|x_x(te)| = {x_te:.1f}: predicted return {return_time(x_te, 5.0):.3f} s, measured " + (
                f"{m.back_to_nominal_s:.3f} s after the pulse" if m.back_to_nominal_s is not None else "not back by the end of the run"
            )
        else:
            pred = np.full(res.t.size, np.nan)
            robot_readout.content = f"|x_x(te)| = {x_te:.2f}: " + (
                "nominal throughout" if m.nominal else "left and came back during the pulse"
            )
        p_r.update(res.t, lnx, pred)
        arm.play(res.t, res.q)

    page.recompute(update_robot, [fe])


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
